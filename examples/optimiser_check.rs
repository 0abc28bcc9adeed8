//! Check of `auv-dgm optimal` (issue #20.4): is the optimum it reports the optimum of the
//! discrete problem, or does some other start find a better one?
//!
//! For each state it runs `optimal`'s optimiser as the command does without a model (cold:
//! the baseline's starts), and an independent direct optimiser over a restricted control
//! parametrisation (the heading held over blocks of `BLOCK` steps, default 25, so an upper
//! bound on the discrete optimum) from 16 starts of its own: eight constant headings, the
//! baseline's controls, full thrust at the bearing of the target and six random smooth
//! sequences (seeded per state). With `MODEL=...` it also starts `optimal`'s full-resolution
//! minimiser from that network's closed-loop controls (the warm start of `evaluate --optimal`).
//! It prints the share of states where the reported optimum is more than 0.005 above the best
//! any of these found, and the certificate `optimal` reports beside it.
//!
//! `cargo run --release --example optimiser_check -- swirl|current|constant [STATES.csv]`
//! (default: the reference states; env `BLOCK`, `MODEL`, `LIMIT` for the first n states)
use auv_dgm::control::optimal::{Certificate, OptimiserSettings};
use auv_dgm::control::optimal::{ControlProblem, Objective, optimise};
use auv_dgm::control::policy::DgmPolicy;
use auv_dgm::control::simulate::{Trajectory, simulate_controls};
use auv_dgm::control::{
    protocol::Protocol, score::surrogate_cost, states_csv::read_initial_states,
};
use auv_dgm::model::disturbance::{Disturbance, DisturbanceName};
use auv_dgm::model::vehicle::Dynamics;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use std::path::Path;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let Some(field) = args.get(1) else {
        anyhow::bail!("usage: optimiser_check swirl|current|constant [STATES.csv]");
    };
    let field =
        DisturbanceName::parse(field).map_err(|e| anyhow::anyhow!("field `{field}`: {e}"))?;
    let mut states = match args.get(2) {
        Some(p) => read_initial_states(Path::new(p))?,
        None => auv_dgm::reference::initial_states(),
    };
    if let Ok(n) = std::env::var("LIMIT") {
        states.truncate(n.parse()?);
    }
    let block: usize = std::env::var("BLOCK").map_or(Ok(25), |b| b.parse())?;
    let protocol = Protocol::paper(Dynamics::new(Disturbance::preset(field)));
    let grid = protocol.grid;
    let t0 = std::time::Instant::now();
    let mut settings = OptimiserSettings::default();
    if let Ok(n) = std::env::var("ITERS") {
        settings.surrogate_iters = n.parse()?;
    }
    let reported = optimise(&states, &protocol, &[], &settings, false);
    let optimal_s = t0.elapsed().as_secs_f64();
    let warm = match std::env::var("MODEL") {
        Ok(m) => {
            let net = auv_dgm::checkpoint::load(Path::new(&m))?.net;
            Some(protocol.rollout(&states, &DgmPolicy::new(net, "model")))
        }
        Err(_) => None,
    };
    if std::env::var("ONLY").is_ok() {
        let mean = reported.iter().map(|o| o.surrogate).sum::<f64>() / states.len() as f64;
        println!("reported mean {mean:.5} in {optimal_s:.1} s");
        for o in reported.iter().take(8) {
            print!("{:.5} ", o.surrogate);
        }
        println!();
        return Ok(());
    }
    let t1 = std::time::Instant::now();
    let found: Vec<(f64, f64, bool)> = (0..states.len())
        .into_par_iter()
        .map(|i| {
            let s = &states[i];
            let problem = ControlProblem {
                dynamics: protocol.dynamics.clone(),
                initial: *s,
                t0: grid.t0,
                dt: grid.dt,
                target: protocol.target,
                objective: Objective::Surrogate {
                    weights: auv_dgm::control::score::simpson_weights(&grid.nodes()),
                    cost: protocol.cost,
                },
                barrier: Default::default(),
            };
            let score = |u: &[f64]| {
                let tr = Trajectory {
                    states: simulate_controls(s, u, &protocol.dynamics, grid.t0, grid.dt),
                    controls: u.to_vec(),
                    collision: None,
                };
                surrogate_cost(&tr, &protocol.cost, protocol.target, &grid)
            };
            let n = grid.steps;
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1000 + i as u64);
            let mut starts: Vec<Vec<f64>> = (0..8)
                .map(|h| vec![h as f64 * std::f64::consts::FRAC_PI_4; n])
                .collect();
            let base = protocol.baseline();
            starts.push(protocol.rollout(&[*s], &base)[0].controls.clone());
            starts.push(vec![base.control(s); n]);
            for _ in 0..6 {
                let (a, b, c) = (
                    rng.gen_range(-3.2..3.2),
                    rng.gen_range(-2.0..2.0),
                    rng.gen_range(0.5..3.0),
                );
                starts.push(
                    (0..n)
                        .map(|k| a + b * (c * k as f64 / n as f64).sin())
                        .collect(),
                );
            }
            let independent = starts
                .iter()
                .map(|u| score(&problem.minimise_blocks(u, block, 1000, None).controls))
                .fold(f64::INFINITY, f64::min);
            let warm = warm.as_ref().map_or(f64::INFINITY, |w| {
                score(&problem.minimise(&w[i].controls, 3000, None).controls)
            });
            // The minimum time: can any of these starts reach in one step fewer?
            let m = reported[i].reach_controls.len();
            let r = protocol.radius;
            let sooner = m > 1
                && reported[i].reach_time < grid.step_time(grid.steps - 1)
                && starts.iter().any(|u| {
                    let p = ControlProblem {
                        objective: Objective::FinalDistance,
                        ..problem.clone()
                    };
                    let coarse = p.minimise_blocks(&u[..m - 1], block, 500, Some(r * r));
                    let fine = p.minimise(&coarse.controls, 1000, Some(r * r));
                    let t =
                        simulate_controls(s, &fine.controls, &protocol.dynamics, grid.t0, grid.dt);
                    t[1..]
                        .iter()
                        .any(|q| (q[0] - protocol.target[0]).hypot(q[1] - protocol.target[1]) < r)
                });
            (independent, warm, sooner)
        })
        .collect();
    let check_s = t1.elapsed().as_secs_f64();
    let mut above = 0;
    let mut worst: (f64, usize) = (0.0, 0);
    let mut gaps = Vec::new();
    for (i, (o, (ind, w, _))) in reported.iter().zip(&found).enumerate() {
        let gap = o.surrogate - ind.min(*w);
        gaps.push(gap);
        if gap > 0.005 {
            above += 1;
        }
        if gap > worst.0 {
            worst = (gap, i);
        }
    }
    gaps.sort_by(f64::total_cmp);
    let n = states.len();
    println!(
        "{field}: {n} states; reported optimum more than 0.005 above another start's on {above} ({:.1}%); median gap {:+.5}, largest {:+.5} (state {}); optimal {optimal_s:.1} s, the check {check_s:.1} s",
        100.0 * above as f64 / n as f64,
        gaps[n / 2],
        worst.0,
        worst.1,
    );
    let sooner = found.iter().filter(|f| f.2).count();
    let certs: Vec<_> = reported.iter().map(|o| o.certificate).collect();
    let mut norms: Vec<f64> = certs.iter().map(|c| c.gradient_norm).collect();
    norms.sort_by(f64::total_cmp);
    println!(
        "  minimum time: one step sooner found by the check's starts on {sooner} states; certificates: gradient norm median {:.2e}, largest {:.2e}; all starts agree within {} on {} states, mean spread {:.4}",
        norms[n / 2],
        norms[n - 1],
        Certificate::AGREEMENT,
        certs.iter().filter(|c| c.agreeing == c.starts).count(),
        certs.iter().map(|c| c.spread).sum::<f64>() / n as f64,
    );
    let mean = |f: &dyn Fn(usize) -> f64| (0..n).map(f).sum::<f64>() / n as f64;
    println!(
        "  means: reported {:.5}, independent (blocks of {block}) {:.5}{}",
        mean(&|i| reported[i].surrogate),
        mean(&|i| found[i].0),
        if warm.is_some() {
            format!(", warm from the model {:.5}", mean(&|i| found[i].1))
        } else {
            String::new()
        }
    );
    Ok(())
}
