//! The authors' trained networks load, and our forward pass and control reproduce their own
//! TensorFlow outputs (`reference/authors_values_*.csv`, `authors_controls_*.csv`).

mod common;

use auv_dgm::checkpoint;
use auv_dgm::model::problem::optimal_control;

#[test]
fn forward_pass_reproduces_authors_values() {
    let dir = common::reference_dir();
    for name in ["swirl", "current", "constant"] {
        let net = checkpoint::load(&dir.join(format!("authors_dgm_{name}.safetensors")))
            .unwrap()
            .net;
        assert_eq!(net.arch, auv_dgm::net::Architecture::default());
        let rows = common::read_csv(&dir.join(format!("authors_values_{name}.csv")));
        assert!(rows.len() > 7000);
        let mut worst = 0.0f64;
        for r in &rows {
            let v = net.value(&[r[1], r[2], 0.0, 0.0], r[0]);
            worst = worst.max((v - r[3]).abs());
        }
        println!(
            "{name}: max |V_ours - V_authors| = {worst:.2e} over {} points",
            rows.len()
        );
        assert!(worst < 1e-5, "{name}: worst value error {worst}");
    }
}

#[test]
fn control_reproduces_authors_controls() {
    let dir = common::reference_dir();
    for name in ["swirl", "current", "constant"] {
        let net = checkpoint::load(&dir.join(format!("authors_dgm_{name}.safetensors")))
            .unwrap()
            .net;
        let rows = common::read_csv(&dir.join(format!("authors_controls_{name}.csv")));
        assert_eq!(rows.len(), 4400);
        let (mut worst, mut checked) = (0.0f64, 0);
        for r in &rows {
            let (_, g) = net.value_and_gradient(&[r[1], r[2], 0.0, 0.0], r[0]);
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
        assert!(
            checked > 4000,
            "{name}: only {checked} points well conditioned"
        );
        assert!(worst < 1e-3, "{name}: worst control error {worst}");
    }
}

#[test]
fn authors_tables_reproduce() {
    use auv_dgm::control::policy::DgmPolicy;
    use auv_dgm::control::{
        evaluate::evaluate, protocol::Protocol, states_csv::read_initial_states,
    };
    use auv_dgm::model::vehicle::Dynamics;
    let dir = common::reference_dir();
    let states = read_initial_states(&dir.join("initial_states.csv")).unwrap();
    assert_eq!(states.len(), 100);
    let want: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("authors_results.json")).unwrap())
            .unwrap();
    for name in auv_dgm::model::disturbance::DisturbanceName::PAPER {
        let net = checkpoint::load(&dir.join(format!("authors_dgm_{name}.safetensors")))
            .unwrap()
            .net;
        let protocol = Protocol::paper(Dynamics::new(
            auv_dgm::model::disturbance::Disturbance::preset(name),
        ));
        let run = evaluate(&states, &protocol, &DgmPolicy::new(net, "dgm"));
        for (part, got) in [
            ("surrogate", &run.evaluation.surrogate),
            ("original", &run.evaluation.original),
        ] {
            let w = &want[name.as_str()][part];
            let f = |k: &str| w[k].as_f64().unwrap();
            let list = |k: &str| -> Vec<f64> {
                w[k].as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap())
                    .collect()
            };
            println!(
                "{name} {part}: J_dgm {:.4} (authors {:.4}), J_base {:.4} ({:.4}), e {:.4} ({:.4}), prop {:.2} ({:.2})",
                got.mean_J_dgm,
                f("mean_J_dgm"),
                got.mean_J_baseline,
                f("mean_J_baseline"),
                got.e,
                f("e"),
                got.improvement_proportion,
                f("improvement_proportion")
            );
            assert!(
                (got.mean_J_dgm - f("mean_J_dgm")).abs() < 0.01,
                "{name} {part} mean_J_dgm"
            );
            assert!(
                (got.mean_J_baseline - f("mean_J_baseline")).abs() < 0.01,
                "{name} {part} mean_J_baseline"
            );
            assert!((got.e - f("e")).abs() < 0.01, "{name} {part} e");
            assert!(
                (got.improvement_proportion - f("improvement_proportion")).abs() < 0.01 + 1e-12,
                "{name} {part} prop"
            );
            for (key, ours) in [("J_dgm", &got.J_dgm), ("J_baseline", &got.J_baseline)] {
                let theirs = list(key);
                let close = ours
                    .iter()
                    .zip(&theirs)
                    .filter(|(a, b)| (*a - *b).abs() <= 0.05)
                    .count();
                println!("  {key}: {close}/100 within 0.05");
                assert!(
                    close >= 97,
                    "{name} {part} {key}: only {close} of 100 per-state costs within 0.05"
                );
            }
        }
    }
}

/// The optimum is a lower bound for the baseline and the authors' networks on every reference
/// state (a violation would be a bug or a missed optimum), and it is well below both.
#[test]
fn optimum_bounds_the_authors_networks_and_the_baseline_on_the_reference_states() {
    use auv_dgm::control::policy::DgmPolicy;
    use auv_dgm::control::{
        evaluate::evaluate, protocol::Protocol, states_csv::read_initial_states,
    };
    use auv_dgm::model::vehicle::Dynamics;
    let dir = common::reference_dir();
    // All 100 (the optimum takes a fraction of a CPU-second per state).
    let states = read_initial_states(&dir.join("initial_states.csv")).unwrap();
    for name in auv_dgm::model::disturbance::DisturbanceName::PAPER {
        let net = checkpoint::load(&dir.join(format!("authors_dgm_{name}.safetensors")))
            .unwrap()
            .net;
        let protocol = Protocol::paper(Dynamics::new(
            auv_dgm::model::disturbance::Disturbance::preset(name),
        ));
        let policy = DgmPolicy::new(net, "dgm");
        let run = evaluate(&states, &protocol, &policy);
        let (ev, _) = auv_dgm::control::optimal::add_optimum(&run, &states, &protocol, &[], false);
        for (part, c) in [("surrogate", &ev.surrogate), ("original", &ev.original)] {
            let v = c.lower_bound_violations.as_ref().unwrap();
            println!(
                "{name} {part}: optimum {:.4}, DGM {:+.1}%, baseline {:+.1}%, closed {:.0}%",
                c.mean_J_optimal.unwrap(),
                100.0 * c.relative_gap_dgm.unwrap(),
                100.0 * c.relative_gap_baseline.unwrap(),
                100.0 * c.gap_closed_dgm.unwrap()
            );
            assert!(
                v.is_empty(),
                "{name} {part}: the optimum is above a policy at states {v:?}"
            );
            assert!(c.mean_J_optimal.unwrap() < c.mean_J_dgm, "{name} {part}");
        }
    }
}
