//! The authors' trained networks load, and our forward pass and control reproduce their own
//! TensorFlow outputs (`shared/reference/authors_values_*.csv`, `authors_controls_*.csv`).

mod common;

use auv_dgm::checkpoint;
use auv_dgm::problem::optimal_control;

#[test]
fn forward_pass_reproduces_authors_values() {
    let dir = common::reference_dir();
    for name in ["swirl", "current", "constant"] {
        let net = checkpoint::load(&dir.join(format!("authors_dgm_{name}.safetensors"))).unwrap().net;
        assert_eq!(net.arch, auv_dgm::net::Architecture::default());
        let rows = common::read_csv(&dir.join(format!("authors_values_{name}.csv")));
        assert!(rows.len() > 7000);
        let mut worst = 0.0f64;
        for r in &rows {
            let v = net.value(r[0], &[r[1], r[2], 0.0, 0.0]);
            worst = worst.max((v - r[3]).abs());
        }
        println!("{name}: max |V_ours - V_authors| = {worst:.2e} over {} points", rows.len());
        assert!(worst < 1e-5, "{name}: worst value error {worst}");
    }
}

#[test]
fn control_reproduces_authors_controls() {
    let dir = common::reference_dir();
    for name in ["swirl", "current", "constant"] {
        let net = checkpoint::load(&dir.join(format!("authors_dgm_{name}.safetensors"))).unwrap().net;
        let rows = common::read_csv(&dir.join(format!("authors_controls_{name}.csv")));
        assert_eq!(rows.len(), 4400);
        let (mut worst, mut checked) = (0.0f64, 0);
        for r in &rows {
            let (_, g) = net.value_and_gradient(r[0], &[r[1], r[2], 0.0, 0.0]);
            if g[3].hypot(g[4]) < 1e-4 {
                continue;
            }
            checked += 1;
            let th = optimal_control(g[3], g[4]);
            let d = (th - r[3]).rem_euclid(std::f64::consts::TAU);
            let d = d.min(std::f64::consts::TAU - d);
            worst = worst.max(d);
        }
        println!("{name}: max angle error {worst:.2e} rad over {checked} points");
        assert!(checked > 4000, "{name}: only {checked} points well conditioned");
        assert!(worst < 1e-3, "{name}: worst control error {worst}");
    }
}
