//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::PathBuf;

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
