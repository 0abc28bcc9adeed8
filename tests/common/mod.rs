//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// The authors' reference files: the repository's `reference/`, or `$AUV_DGM_REFERENCE`
/// ([`auv_dgm::reference::dir`]).
pub fn reference_dir() -> PathBuf {
    let dir = auv_dgm::reference::dir();
    assert!(
        dir.join("authors_dgm_swirl.safetensors").exists(),
        "the authors' reference data is not at {}",
        dir.display()
    );
    dir
}

/// Reads a numeric CSV with a header; returns the rows.
pub fn read_csv(path: &std::path::Path) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            l.split(',')
                .map(|v| v.trim().parse::<f64>().unwrap())
                .collect()
        })
        .collect()
}

/// A fresh temporary directory.
pub fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("auv_it_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The repository's root (missions, models, data).
pub fn repo_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Runs the command line with `args`.
pub fn auv(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_auv-dgm"))
        .args(args)
        .output()
        .expect("the binary runs")
}

/// The output of a run that must succeed (stdout, then stderr).
pub fn ok(o: &std::process::Output) -> String {
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(
        o.status.success(),
        "failed: {err}\n{}",
        String::from_utf8_lossy(&o.stdout)
    );
    String::from_utf8_lossy(&o.stdout).to_string() + &err
}

/// The standard error of a run that must fail without a panic.
pub fn fails(o: &std::process::Output) -> String {
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(!o.status.success(), "should have failed: {err}");
    assert!(!err.contains("panicked"), "panicked: {err}");
    err
}

/// A path as a string argument.
pub fn s(p: &std::path::Path) -> String {
    p.display().to_string()
}

/// A JSON file, parsed.
pub fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// The mission `missions/NAME` with its forecast named by its absolute path and 64 + 32
/// training points (tiny settings).
pub fn tiny_mission(name: &str) -> String {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(repo.join("missions").join(name))
        .unwrap()
        .replace(
            "../data/norkyst800_subset_16Nov2015.nc",
            &s(&repo.join("data/norkyst800_subset_16Nov2015.nc")),
        )
        .replace(
            "[sampling]\n",
            "[sampling]\ninterior_points = 64\nterminal_points = 32\n",
        )
}

/// `auv-dgm train --config CONFIG --steps STEPS --out RUN --quiet`, which must succeed; the
/// model file.
pub fn train_quietly(config: &Path, steps: usize, run: &Path) -> PathBuf {
    ok(&auv(&[
        "train",
        "--config",
        &s(config),
        "--steps",
        &steps.to_string(),
        "--out",
        &s(run),
        "--quiet",
    ]));
    run.join("model.safetensors")
}

/// The kinematic NorKyst mission at tiny settings in `dir` (its forecast copied beside it),
/// four starts, and a tiny run of it.
pub fn mission(dir: &Path, width: usize) -> (PathBuf, PathBuf, PathBuf, PathBuf) {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    let forecast = dir.join("forecast.nc");
    std::fs::copy(repo.join("data/norkyst800_subset_16Nov2015.nc"), &forecast).unwrap();
    let text = std::fs::read_to_string(repo.join("missions/norkyst_kinematic.toml"))
        .unwrap()
        .replace("../data/norkyst800_subset_16Nov2015.nc", "forecast.nc")
        .replace(
            "[sampling]\n",
            "[sampling]\ninterior_points = 64\nterminal_points = 32\n",
        );
    let config = dir.join("mission.toml");
    std::fs::write(
        &config,
        format!("{text}[network]\nwidth = {width}\nlayers = 1\n[training]\ncheckpoint_every = 2\n"),
    )
    .unwrap();
    let states = dir.join("s.csv");
    ok(&auv(&[
        "sample-states",
        "--config",
        &s(&config),
        "--distance",
        "15000,30000",
        "--count",
        "4",
        "--seed",
        "5",
        "--out",
        &s(&states),
    ]));
    let model = train_quietly(&config, 2, &dir.join("run"));
    (config, states, forecast, model)
}
