//! The write-up of `reproduce`: Tables 1 and 2 beside the paper's numbers and the other
//! networks, the figures, the settings and the timings, as Markdown.

use super::{Entry, ReproduceOptions};
use crate::Result;
use crate::config::Preset;
use crate::control::score::Evaluation;
use crate::fsutil::write_atomic;
use crate::report::PAPER_TABLES;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Ours, the other networks (the authors', the other presets' shipped ones), the baseline and
/// the optimum side by side (both problems).
fn write_beside_others(r: &mut String, entries: &[Entry], preset: Preset) {
    if entries.iter().all(|e| e.beside.is_empty()) {
        return;
    }
    let _ = writeln!(
        r,
        "\n## Beside the other networks and the optimum (same states, same protocol)\n"
    );
    let _ = writeln!(
        r,
        "| Disturbance | problem | network | mean J | above optimal | gap closed |\n|---|---|---|---|---|---|"
    );
    let pct = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{:.1}%", 100.0 * v));
    let ours = format!("ours ({})", preset.as_str());
    for e in entries {
        if e.beside.is_empty() {
            continue;
        }
        for (label, part) in [
            (
                "surrogate",
                (|v: &Evaluation| &v.surrogate) as fn(&Evaluation) -> &_,
            ),
            ("reach time", |v: &Evaluation| &v.original),
        ] {
            let mine = part(&e.evaluation);
            let rows = std::iter::once((ours.as_str(), mine))
                .chain(e.beside.iter().map(|(n, v)| (n.as_str(), part(v))));
            for (network, c) in rows {
                let _ = writeln!(
                    r,
                    "| {} | {label} | {network} | {:.3} | {} | {} |",
                    e.name,
                    c.mean_J_dgm,
                    pct(c.relative_gap_dgm),
                    pct(c.gap_closed_dgm),
                );
            }
            let above = mine
                .mean_J_optimal
                .map(|o| (mine.mean_J_baseline - o) / o.abs().max(1e-12));
            let _ = writeln!(
                r,
                "| {} | {label} | baseline | {:.3} | {} | 0.0% |",
                e.name,
                mine.mean_J_baseline,
                pct(above),
            );
            if let Some(o) = mine.mean_J_optimal {
                let _ = writeln!(
                    r,
                    "| {} | {label} | optimum | {o:.3} | 0.0% | 100.0% |",
                    e.name
                );
            }
        }
    }
    let _ = writeln!(
        r,
        "\nThe authors' networks are those of the reference directory, the shipped ones those of `models/` (compiled in); the optimum used every network's closed-loop controls as warm starts. \"above optimal\": the mean cost's excess over the optimum's, relative to it; \"gap closed\": the share of the baseline's mean-cost gap to the optimum that the network closes."
    );
}

fn rel(p: &Path, base: &Path) -> String {
    p.strip_prefix(base).unwrap_or(p).display().to_string()
}

pub(super) fn write_report(
    opts: &ReproduceOptions,
    entries: &[Entry],
    states_origin: &str,
    loss_fig: Option<&[PathBuf; 2]>,
    out: &Path,
) -> Result<PathBuf> {
    let mut r = String::new();
    let source = match &opts.authors {
        Some(d) => format!("the authors' trained networks from `{}`", d.display()),
        None => format!(
            "networks trained here with the `{}` preset, seed {}",
            opts.preset.as_str(),
            opts.seed
        ),
    };
    let _ = writeln!(
        r,
        "# Reproduction of Parras et al. (2021), Tables 1–2 and Figures 2–5\n"
    );
    let _ = writeln!(
        r,
        "Networks: {source}. Initial states: {states_origin} ({} states).",
        entries
            .first()
            .map_or(0, |e| e.evaluation.surrogate.J_dgm.len())
    );
    let changes: Vec<String> = entries
        .iter()
        .filter_map(|e| {
            let c = e.config.as_ref()?.training_cost_change()?;
            Some(format!("{}: {c}", e.name))
        })
        .collect();
    if !changes.is_empty() {
        let _ = writeln!(
            r,
            "Training objective (changed from the authors' `tanh(d - 0.5)`, for a closer approach to the minimum time): {}. Every score below uses the authors' cost and reach time.\n",
            changes.join("; ")
        );
    }
    let _ = writeln!(
        r,
        "Evaluation: the authors' protocol (Euler dt = 0.01 s, kf = 0.5, 1000 steps from t = 1e-10, surrogate cost tanh(d - 0.5) by Simpson's rule, reach time of d < 0.5 m, 9.99 s when never reached).\n"
    );
    let _ = writeln!(r, "## Verdict\n");
    for e in entries {
        let (s, o) = (&e.evaluation.surrogate, &e.evaluation.original);
        let beat = |c: &crate::control::score::Comparison| c.e < 0.0;
        let _ = writeln!(
            r,
            "- **{}**: DGM {} the baseline on the surrogate cost (e = {:+.3}, improvement proportion {:.2}) and {} it on the reach time (e = {:+.3} s, proportion {:.2}).",
            e.name,
            if beat(s) { "beats" } else { "does NOT beat" },
            s.e,
            s.improvement_proportion,
            if beat(o) { "beats" } else { "does NOT beat" },
            o.e,
            o.improvement_proportion
        );
    }
    for (title, pick, idx) in [
        (
            "Table 1: surrogate problem (ours, paper in parentheses)",
            0usize,
            1usize,
        ),
        (
            "Table 2: original minimum-time problem (ours, paper in parentheses)",
            1,
            2,
        ),
    ] {
        let _ = writeln!(r, "\n## {title}\n");
        let scored = |e| scored(e, pick);
        let _ = writeln!(
            r,
            "| Disturbance | {} |",
            entries
                .iter()
                .map(|e| e.name.as_str())
                .collect::<Vec<_>>()
                .join(" | ")
        );
        let _ = writeln!(r, "|---|{}", "---|".repeat(entries.len()));
        let rows = [
            "Average J DGM",
            "Average J baseline",
            "e",
            "Improvement proportion",
        ];
        type Getter = fn(&crate::control::score::Comparison) -> Option<f64>;
        let optimal_rows: [(&str, Getter); 4] = [
            ("Average J optimal", |c| c.mean_J_optimal),
            ("DGM above optimal", |c| c.relative_gap_dgm),
            ("baseline above optimal", |c| c.relative_gap_baseline),
            ("share of the baseline's gap DGM closes", |c| {
                c.gap_closed_dgm
            }),
        ];
        for (k, row) in rows.iter().enumerate() {
            let cells: Vec<String> = entries
                .iter()
                .map(|e| {
                    let c = scored(e);
                    let ours = [
                        c.mean_J_dgm,
                        c.mean_J_baseline,
                        c.e,
                        c.improvement_proportion,
                    ][k];
                    let paper = PAPER_TABLES
                        .iter()
                        .find(|p| p.0 == e.name)
                        .map(|p| if idx == 1 { p.1[k] } else { p.2[k] });
                    match paper {
                        Some(p) => format!("{ours:.2} ({p:.2})"),
                        None => format!("{ours:.2}"),
                    }
                })
                .collect();
            let _ = writeln!(r, "| {row} | {} |", cells.join(" | "));
        }
        for (k, (row, get)) in optimal_rows.iter().enumerate() {
            let cells: Vec<String> = entries
                .iter()
                .filter_map(|e| get(scored(e)))
                .map(|v| {
                    if k == 0 {
                        format!("{v:.2}")
                    } else {
                        format!("{:.1}%", 100.0 * v)
                    }
                })
                .collect();
            if cells.len() == entries.len() {
                let _ = writeln!(r, "| {row} | {} |", cells.join(" | "));
            }
        }
        if pick == 1 && entries.iter().all(|e| e.surrogate_reach.is_some()) {
            let cells: Vec<String> = entries
                .iter()
                .map(|e| {
                    let t = e.surrogate_reach.unwrap_or(f64::NAN);
                    let m = e.evaluation.original.mean_J_optimal.unwrap_or(f64::NAN);
                    format!("{t:.3} (+{:.1}%)", 100.0 * (t / m - 1.0))
                })
                .collect();
            let _ = writeln!(
                r,
                "| Average reach time of the surrogate-optimal controls | {} |",
                cells.join(" | ")
            );
        }
        let missed: Vec<String> = entries
            .iter()
            .filter_map(|e| {
                scored(e)
                    .lower_bound_violations
                    .as_ref()
                    .filter(|v| !v.is_empty())
                    .map(|v| format!("{}: states {v:?}", e.name))
            })
            .collect();
        if !missed.is_empty() {
            let _ = writeln!(
                r,
                "\n**The optimiser missed the optimum** (a policy did better) at {}.",
                missed.join("; ")
            );
        }
    }
    if entries
        .iter()
        .any(|e| e.evaluation.surrogate.mean_J_optimal.is_some())
    {
        let _ = writeln!(
            r,
            "\nThe optimum is computed per state by differential dynamic programming over all 1000 controls (the minimum time first, then the surrogate cost; starts from every network's and the baseline's closed loop, full thrust at the target's bearing and a perturbed baseline; a certificate per state in `optimal --json`): `auv-dgm optimal`, docs/optimum.md."
        );
    }
    write_beside_others(&mut r, entries, opts.preset);
    let _ = writeln!(r, "\n## Timings\n");
    let _ = writeln!(
        r,
        "| Disturbance | training (s) | evaluation (s) | optimum (s) |\n|---|---|---|---|"
    );
    for e in entries {
        let _ = writeln!(
            r,
            "| {} | {} | {:.1} | {} |",
            e.name,
            e.train_seconds
                .map_or("— (loaded)".into(), |s| format!("{s:.1}")),
            e.eval_seconds,
            e.optimal_seconds.map_or("—".into(), |s| format!("{s:.1}"))
        );
    }
    let _ = writeln!(r, "\nMachine: {} threads.", rayon::current_num_threads());
    let _ = writeln!(r, "\n## Figures\n");
    if let Some(f) = loss_fig {
        let _ = writeln!(
            r,
            "Figure 2 (training losses): ![losses]({})\n",
            rel(&f[0], out)
        );
    }
    for e in entries {
        let _ = writeln!(r, "### {}\n", e.name);
        for f in e
            .figures
            .iter()
            .filter(|p| p.extension().is_some_and(|x| x == "png"))
        {
            let _ = writeln!(
                r,
                "![{}]({})\n",
                f.file_stem().unwrap_or_default().to_string_lossy(),
                rel(f, out)
            );
        }
    }
    let _ = writeln!(
        r,
        "All figures are also in SVG beside the PNG files. Per-state costs: `results.json` (the shape of `authors_results.json`).\n"
    );
    let _ = writeln!(r, "## Settings and seeds\n");
    for e in entries {
        match &e.config {
            Some(c) => {
                let _ = writeln!(r, "### {}\n\n```toml\n{}```\n", e.name, c.to_toml());
            }
            None => {
                let _ = writeln!(
                    r,
                    "### {}\n\nThe authors' network (their settings: `reference/README.md`).\n",
                    e.name
                );
            }
        }
    }
    let path = out.join("report.md");
    write_atomic(&path, r.as_bytes())?;
    Ok(path)
}

/// An entry's scores on the surrogate problem (`pick` 0) or on the minimum-time problem.
fn scored(e: &Entry, pick: usize) -> &crate::control::score::Comparison {
    if pick == 0 {
        &e.evaluation.surrogate
    } else {
        &e.evaluation.original
    }
}
