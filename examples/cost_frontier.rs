//! Experiment: how good a stand-in for minimum time is the exact optimum of a training cost
//! `tanh(k (d - d_th))`? For each field and each `(k, d_th)`, the open-loop optimum of that cost
//! from every reference state, scored with the authors' surrogate cost (closure of the
//! baseline-optimum gap) and the reach time (above the minimum time).
//!
//! `cargo run --release --example cost_frontier -- MODEL_DIR|MODEL FIELD k:d_th[:b[:tau]] ...`
//! (the cost `tanh(k (d - d_th)) + b tanh(d - d_th)`, discounted by `exp(-t / tau)`; env
//! `STATES=file.csv` for other initial states, `TWO=1` for the two-phase bound)
use auv_dgm::control::optimal::{ControlProblem, Objective, optimise};
use auv_dgm::control::policy::DgmPolicy;
use auv_dgm::control::simulate::{Trajectory, simulate_controls};
use auv_dgm::control::{
    protocol::Protocol,
    score::{reach_time, surrogate_cost},
    states_csv::read_initial_states,
};
use auv_dgm::model::disturbance::{Disturbance, DisturbanceName};
use auv_dgm::model::problem::RunningCost;
use auv_dgm::model::vehicle::{Dynamics, State};
use rayon::prelude::*;
use std::path::Path;

/// The best of L-BFGS runs of `problem` from each start.
fn best_from(problem: &ControlProblem, starts: &[Vec<f64>]) -> Vec<f64> {
    starts
        .iter()
        .map(|st| problem.minimise(st, 300, None))
        .min_by(|a, b| a.cost.total_cmp(&b.cost))
        .expect("at least one start")
        .controls
}

/// The authors' surrogate cost and the reach time of `controls` from `initial`.
fn score(initial: &State, controls: Vec<f64>, protocol: &Protocol) -> (f64, f64) {
    let grid = &protocol.grid;
    let tr = Trajectory {
        states: simulate_controls(initial, &controls, &protocol.dynamics, grid.t0, grid.dt),
        controls,
        collision: None,
    };
    (
        surrogate_cost(&tr, &protocol.cost, protocol.target, grid),
        reach_time(&tr, protocol.target, protocol.radius, grid),
    )
}

/// Closure of the baseline's gap and reach time above the minimum, in percent, of the means.
fn summary(scores: &[(f64, f64)], j_base: f64, j_opt: f64, t_min: f64) -> (f64, f64) {
    let n = scores.len() as f64;
    let j = scores.iter().map(|r| r.0).sum::<f64>() / n;
    let t = scores.iter().map(|r| r.1).sum::<f64>() / n;
    (
        100.0 * (j_base - j) / (j_base - j_opt),
        100.0 * (t / t_min - 1.0),
    )
}

fn main() -> anyhow::Result<()> {
    use anyhow::{Context, bail};
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        bail!("usage: cost_frontier MODEL_DIR|MODEL swirl|current|constant [k:d_th ...]");
    }
    let model_dir = Path::new(&args[1]);
    let field = DisturbanceName::parse(&args[2])
        .map_err(|e| anyhow::anyhow!("field `{}`: {e}", args[2]))?;
    // `k:d_th[:b[:tau]]`: the cost `tanh(k (d - d_th)) + b tanh(d - d_th)`, discounted by
    // `exp(-t / tau)` when `tau` is given.
    let costs: Vec<(RunningCost, f64)> = args[3..]
        .iter()
        .map(|a| -> anyhow::Result<(RunningCost, f64)> {
            let parts: Vec<&str> = a.split(':').collect();
            if !(2..=4).contains(&parts.len()) {
                bail!("`{a}`: expected k:d_th[:b[:tau]], e.g. 10:0.5 or 14:0.5:0.25:5");
            }
            let num = |i: usize, what: &str| -> anyhow::Result<Option<f64>> {
                parts
                    .get(i)
                    .map(|v| v.parse().with_context(|| format!("`{a}`: {what}")))
                    .transpose()
            };
            let cost = RunningCost {
                gain: num(0, "gain")?.unwrap_or(1.0),
                threshold: num(1, "threshold")?.unwrap_or(0.5),
                blend: num(2, "blend")?.unwrap_or(0.0),
            };
            Ok((cost, num(3, "tau")?.unwrap_or(f64::INFINITY)))
        })
        .collect::<anyhow::Result<_>>()?;
    let states = match std::env::var("STATES") {
        Ok(path) => read_initial_states(Path::new(&path))?,
        Err(_) => auv_dgm::reference::initial_states(),
    };
    let protocol = Protocol::paper(Dynamics::new(Disturbance::preset(field)));
    let model = if model_dir.is_dir() {
        model_dir.join(format!("best_{field}.safetensors"))
    } else {
        model_dir.to_path_buf()
    };
    let loaded = auv_dgm::checkpoint::load(&model)?;
    let policy = DgmPolicy::new(loaded.net, "best");
    let t0 = std::time::Instant::now();
    let opt = optimise(&states, &protocol, &[&policy], &Default::default(), false);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let j_opt = mean(&opt.iter().map(|o| o.surrogate).collect::<Vec<_>>());
    let t_min = mean(&opt.iter().map(|o| o.reach_time).collect::<Vec<_>>());
    let base = protocol.rollout(&states, &protocol.baseline());
    let dgm = protocol.rollout(&states, &policy);
    let (jb, _) = protocol.scores(&base);
    let (jd, td) = protocol.scores(&dgm);
    let j_base = mean(&jb);
    println!(
        "{field}: optimum in {:.0} s; J_base {j_base:.4} J_opt {j_opt:.4} T_min {t_min:.4}; best net: closure {:.1}% reach {:+.2}%",
        t0.elapsed().as_secs_f64(),
        100.0 * (j_base - mean(&jd)) / (j_base - j_opt),
        100.0 * (mean(&td) / t_min - 1.0)
    );
    {
        let mut d: Vec<(usize, f64, f64, f64)> = (0..states.len())
            .map(|i| {
                (
                    i,
                    td[i] - opt[i].surrogate_reach_time,
                    jd[i] - opt[i].surrogate,
                    opt[i].reach_time,
                )
            })
            .collect();
        d.sort_by(|a, b| b.1.abs().partial_cmp(&a.1.abs()).unwrap());
        let tot: f64 = d.iter().map(|x| x.1).sum();
        println!("  DGM reach minus surrogate-optimum reach, total {tot:.3} s; largest:");
        for x in d.iter().take(12) {
            println!(
                "    state {:3} {:+.3} s (J {:+.3}, T_min {:.2}) {:?}",
                x.0, x.1, x.2, x.3, states[x.0]
            );
        }
    }
    if let Ok(i) = std::env::var("TRACE") {
        let i: usize = i.parse().context("TRACE: a state index")?;
        if i >= states.len() {
            bail!("TRACE={i}: there are {} states", states.len());
        }
        let opt_states = simulate_controls(
            &states[i],
            &opt[i].surrogate_controls,
            &protocol.dynamics,
            protocol.grid.t0,
            protocol.grid.dt,
        );
        let mt_states = simulate_controls(
            &states[i],
            &opt[i].reach_controls,
            &protocol.dynamics,
            protocol.grid.t0,
            protocol.grid.dt,
        );
        println!("  k    t   | DGM x y vx vy theta | optimum x y vx vy theta | min-time x y theta");
        for k in (0..protocol.grid.steps).step_by(25) {
            let a = dgm[i].states[k];
            let b = opt_states[k];
            let m = mt_states.get(k).copied().unwrap_or([f64::NAN; 4]);
            println!(
                "  {k:4} {:.2} | {:6.2} {:6.2} {:5.2} {:5.2} {:6.2} | {:6.2} {:6.2} {:5.2} {:5.2} {:6.2} | {:6.2} {:6.2} {:6.2}",
                k as f64 * protocol.grid.dt,
                a[0],
                a[1],
                a[2],
                a[3],
                dgm[i].controls[k],
                b[0],
                b[1],
                b[2],
                b[3],
                opt[i].surrogate_controls[k],
                m[0],
                m[1],
                opt[i].reach_controls.get(k).copied().unwrap_or(f64::NAN)
            );
        }
    }
    let grid = protocol.grid;
    let two_phase = std::env::var("TWO").is_ok();
    // Two phases: the minimum-time controls up to the reach, then the surrogate optimum over
    // the rest of the horizon from the state reached.
    let two: Vec<(f64, f64)> = states[..if two_phase { states.len() } else { 0 }]
        .par_iter()
        .enumerate()
        .map(|(i, s)| {
            let head = &opt[i].reach_controls;
            let m = head.len().min(grid.steps);
            let traj_head = simulate_controls(s, head, &protocol.dynamics, grid.t0, grid.dt);
            let s_m = traj_head[m];
            let rest = grid.steps - m;
            let mut u = head[..m].to_vec();
            if rest > 0 {
                let nodes: Vec<f64> = (0..=rest).map(|k| k as f64 * grid.dt).collect();
                let p = ControlProblem {
                    dynamics: protocol.dynamics.clone(),
                    initial: s_m,
                    t0: grid.step_time(m),
                    dt: grid.dt,
                    target: protocol.target,
                    barrier: Default::default(),
                    objective: Objective::Surrogate {
                        weights: auv_dgm::control::score::simpson_weights(&nodes),
                        cost: protocol.cost,
                    },
                };
                let starts = [
                    opt[i].surrogate_controls[grid.steps - rest..].to_vec(),
                    vec![(-s_m[1]).atan2(-s_m[0]); rest],
                    vec![(s_m[3]).atan2(s_m[2]) + std::f64::consts::PI; rest],
                ];
                u.extend(best_from(&p, &starts));
            }
            score(s, u, &protocol)
        })
        .collect();
    if two_phase {
        let (c, r) = summary(&two, j_base, j_opt, t_min);
        println!("  minimum time, then the surrogate optimum: closure {c:.1}%  reach {r:+.2}%");
    }
    for (cost, tau) in costs {
        let nodes = grid.nodes();
        let weights: Vec<f64> = auv_dgm::control::score::simpson_weights(&nodes)
            .iter()
            .zip(&nodes)
            .map(|(w, t)| w * (-t / tau).exp())
            .collect();
        let res: Vec<(f64, f64)> = states
            .par_iter()
            .enumerate()
            .map(|(i, s)| {
                let p = ControlProblem {
                    dynamics: protocol.dynamics.clone(),
                    initial: *s,
                    t0: grid.t0,
                    dt: grid.dt,
                    target: protocol.target,
                    barrier: Default::default(),
                    objective: Objective::Surrogate {
                        weights: weights.clone(),
                        cost,
                    },
                };
                let starts = [
                    opt[i].surrogate_controls.clone(),
                    dgm[i].controls.clone(),
                    base[i].controls.clone(),
                ];
                score(s, best_from(&p, &starts), &protocol)
            })
            .collect();
        let (c, r) = summary(&res, j_base, j_opt, t_min);
        let (k, d, b) = (cost.gain, cost.threshold, cost.blend);
        println!(
            "  exp(-t / {tau}) [tanh({k} (d - {d})) + {b} tanh(d - {d})]: closure {c:.1}%  reach {r:+.2}%"
        );
    }
    Ok(())
}
