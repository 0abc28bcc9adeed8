//! The library's layers import one way (`src/lib.rs` states them): each module of `src/` may
//! name `crate::M` only for modules `M` of its own layer or below. A test rather than a
//! convention, so an upward import fails CI with the file and line that made it.

use std::path::{Path, PathBuf};

/// The layers from the bottom up; a module not listed is an error of this test.
const LAYERS: &[&[&str]] = &[
    // Infrastructure every layer may use (and the crate root's `Error`, `Result`).
    &["error", "fsutil", "progress"],
    &["model"],
    &["net"],
    &["config"],
    &["checkpoint", "shipped"],
    &["control"],
    &["train", "reference"],
    &["report", "bench"],
    &["commands"],
];

fn layer_of(module: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&module))
}

/// Every `.rs` file under `dir`.
fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.is_dir() {
            sources(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The top-level modules a line of code names through `crate::` (a path `crate::m::...` or a
/// group `crate::{m::..., n}`); comments are left out.
fn named_modules(line: &str) -> Vec<String> {
    let code = match line.find("//") {
        Some(i) => &line[..i],
        None => line,
    };
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        rest = &rest[i + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            // Top-level items of the group: identifiers at depth 0 before `::`, `,` or `}`.
            let mut depth = 0;
            let mut item = String::new();
            for c in group.chars() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        out.push(std::mem::take(&mut item));
                        continue;
                    }
                    _ => {}
                }
                if depth == 0 && (c.is_alphanumeric() || c == '_' || c == ':') {
                    item.push(c);
                } else if depth == 0 && c.is_whitespace() && !item.is_empty() {
                    item.push(' ');
                }
            }
            out.push(item);
        } else {
            let name: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            out.push(name);
        }
    }
    out.into_iter()
        .map(|s| s.trim().split("::").next().unwrap_or("").trim().to_string())
        .filter(|s| !s.is_empty() && s.chars().next().is_some_and(|c| c.is_lowercase()))
        .collect()
}

#[test]
fn every_module_imports_only_its_own_layer_and_below() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    sources(&src, &mut files);
    files.sort();
    let mut upward = Vec::new();
    let mut checked = 0;
    for file in &files {
        let rel = file.strip_prefix(&src).unwrap();
        let top = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy();
        let module = top.trim_end_matches(".rs");
        // The crate root and the binary's own files (the command line) sit above every layer.
        if ["lib", "main", "cli"].contains(&module) {
            continue;
        }
        let own = layer_of(module)
            .unwrap_or_else(|| panic!("{}: module `{module}` is in no layer", rel.display()));
        let text = std::fs::read_to_string(file).unwrap();
        for (n, line) in text.lines().enumerate() {
            if line.trim_start().starts_with("//") {
                continue;
            }
            for m in named_modules(line) {
                checked += 1;
                let theirs = layer_of(&m).unwrap_or_else(|| {
                    panic!("{}:{}: `crate::{m}` is in no layer", rel.display(), n + 1)
                });
                if theirs > own {
                    upward.push(format!(
                        "{}:{}: `{module}` imports `crate::{m}` from a layer above it",
                        rel.display(),
                        n + 1
                    ));
                }
            }
        }
    }
    assert!(
        checked > 200,
        "only {checked} imports found: the parser is broken"
    );
    assert!(upward.is_empty(), "upward imports:\n{}", upward.join("\n"));
}

#[test]
fn the_parser_finds_paths_and_groups_and_skips_comments() {
    assert_eq!(
        named_modules("use crate::control::policy::Policy;"),
        ["control"]
    );
    assert_eq!(
        named_modules("use crate::{Error, Result, model::vehicle::State, net::{A, B}};"),
        ["model", "net"]
    );
    assert_eq!(
        named_modules("let x = crate::train::sampling::f(crate::config::g()); // crate::report"),
        ["train", "config"]
    );
    assert!(named_modules("/// see [`crate::report::study`]").is_empty());
}
