//! `auv-dgm`: train DGM value networks for AUV motion planning, evaluate them in closed loop,
//! plan trajectories and reproduce the paper's study.

use anyhow::{Context, Result, bail};
use auv_dgm::config::{Config, Overrides, Preset};
use auv_dgm::control::evaluate::{
    Protocol, evaluate, outside_domain, per_state_csv, read_initial_states, surrogate_cost,
};
use auv_dgm::control::policy::DgmPolicy;
use auv_dgm::control::simulate::rollout;
use auv_dgm::fsutil::write_atomic;
use auv_dgm::model::disturbance::{Disturbance, DisturbanceName};
use auv_dgm::model::vehicle::Dynamics;
use auv_dgm::train::checkpoint;
use auv_dgm::train::{RunOptions, resume_dir, train_to_dir};
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};

#[derive(Parser)]
#[command(
    name = "auv-dgm",
    version,
    about = "Optimal AUV motion planning in ocean disturbances with the Deep Galerkin Method"
)]
struct Cli {
    /// Worker threads (default: all cores).
    #[arg(long, global = true)]
    threads: Option<usize>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Train a DGM value network on the surrogate problem.
    Train {
        /// Disturbance field (a [disturbance] table in --config replaces it).
        #[arg(long, value_enum, default_value_t = DisturbanceName::Swirl)]
        disturbance: DisturbanceName,
        /// Recipe: `quick` (default, minutes) or `paper` (the authors' full recipe).
        #[arg(long, value_enum, default_value_t = Preset::Quick)]
        preset: Preset,
        /// TOML file laid over the preset (only the fields it names change); with --resume,
        /// laid over the run's own configuration, and only its [training] table may change
        /// (for example a late learning-rate decay).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Total Adam steps (overrides preset and config).
        #[arg(long)]
        steps: Option<u64>,
        /// Seed of every random choice (overrides preset and config).
        #[arg(long)]
        seed: Option<u64>,
        /// Output directory: model.safetensors, checkpoint.safetensors, losses.csv, config.toml.
        #[arg(long, required_unless_present = "resume")]
        out: Option<PathBuf>,
        /// Continue the run in this directory from its checkpoint.
        #[arg(long, conflicts_with_all = ["out", "seed", "preset"])]
        resume: Option<PathBuf>,
        /// Replace an existing run in --out.
        #[arg(long)]
        force: bool,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Evaluate a network in closed loop against the baseline (the paper's Tables 1 and 2).
    Evaluate {
        /// Network file (ours or the authors').
        #[arg(long)]
        model: PathBuf,
        /// CSV of initial states with columns x,y,vx,vy.
        #[arg(long)]
        initial_states: PathBuf,
        /// Disturbance, needed for networks whose metadata names none (the authors').
        #[arg(long, value_enum)]
        disturbance: Option<DisturbanceName>,
        /// Output JSON (the shape of one entry of authors_results.json).
        #[arg(long)]
        json: PathBuf,
        /// Optional per-state CSV.
        #[arg(long)]
        csv: Option<PathBuf>,
        /// Also compute the true optimum of both problems and the gaps to it.
        #[arg(long)]
        optimal: bool,
    },
    /// The true optimum of both problems for each initial state, by direct optimisation over the
    /// whole control sequence (adjoint gradients, L-BFGS, multi-start).
    Optimal {
        /// Disturbance field.
        #[arg(long, value_enum)]
        disturbance: DisturbanceName,
        /// CSV of initial states (x,y,vx,vy).
        #[arg(long)]
        initial_states: PathBuf,
        /// Output JSON: surrogate and original, each with J_optimal and controls.
        #[arg(long)]
        json: PathBuf,
        /// A network whose closed-loop controls serve as an extra warm start.
        #[arg(long)]
        model: Option<PathBuf>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Plan one DGM trajectory from a state: time, state, control and cost so far.
    Plan {
        /// Network file.
        #[arg(long)]
        model: PathBuf,
        /// Start state `x,y,vx,vy`.
        #[arg(long, allow_hyphen_values = true)]
        from: String,
        /// Disturbance, for networks whose metadata names none.
        #[arg(long, value_enum)]
        disturbance: Option<DisturbanceName>,
        /// Write the trajectory here instead of printing it.
        #[arg(long)]
        csv: Option<PathBuf>,
    },
    /// Train (or load the authors' networks for) all three disturbances, evaluate, draw every
    /// figure and write DIR/report.md.
    Reproduce {
        /// Recipe for training.
        #[arg(long, value_enum, default_value_t = Preset::Quick)]
        preset: Preset,
        /// Use the authors' networks from this directory instead of training.
        #[arg(long)]
        authors: Option<PathBuf>,
        /// Initial states (default: the reference states beside the authors' networks, or
        /// ../shared/reference/initial_states.csv).
        #[arg(long)]
        initial_states: Option<PathBuf>,
        /// Seed of the training runs.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// TOML file laid over the preset for every disturbance (its [disturbance] is ignored).
        #[arg(long, conflicts_with = "authors")]
        config: Option<PathBuf>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// No progress bars.
        #[arg(long)]
        quiet: bool,
        /// Compute the true optimum of both problems and the gaps to it (the default).
        #[arg(long, overrides_with = "no_optimal")]
        optimal: bool,
        /// Skip the true optimum.
        #[arg(long, overrides_with = "optimal")]
        no_optimal: bool,
    },
    /// Draw initial states as the paper does (x, y ~ U[-8, 8] m, vx, vy ~ U[-2, 2] m/s) into a CSV.
    SampleStates {
        /// Number of states.
        #[arg(long, default_value_t = 100)]
        count: usize,
        /// Seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output CSV (columns x,y,vx,vy).
        #[arg(long)]
        out: PathBuf,
    },
    /// Time full training steps (forward, derivatives, loss, gradients, Adam).
    Bench {
        /// Interior points (and as many terminal points).
        #[arg(long, default_value_t = 10_000)]
        points: usize,
        /// Timed steps (after one warm-up step).
        #[arg(long, default_value_t = 10)]
        steps: usize,
        /// Precision.
        #[arg(long, value_enum, default_value_t = auv_dgm::config::Precision::F32)]
        precision: auv_dgm::config::Precision,
        /// Time control queries (one state; a batch of 10^4) instead of training steps.
        #[arg(long)]
        inference: bool,
    },
}

fn main() {
    // Output piped into a reader that stops early (`auv-dgm ... | head -1`) ends the process
    // quietly, as for any Unix tool, instead of a panic on the broken pipe: Rust ignores
    // SIGPIPE by default, so every `println!` after the reader left would fail.
    #[cfg(unix)]
    // SAFETY: restores the default action of one signal before any other thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    if let Some(t) = cli.threads
        && let Err(e) = rayon::ThreadPoolBuilder::new()
            .num_threads(t.max(1))
            .build_global()
    {
        eprintln!("error: cannot set up {t} threads: {e}");
        std::process::exit(2);
    }
    if let Err(e) = run(cli.command) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

/// The network of a model file, with the dynamics it is meant for.
fn load_model(
    model: &Path,
    disturbance: Option<DisturbanceName>,
) -> Result<(DgmPolicy, Dynamics, Option<Config>)> {
    let loaded = checkpoint::load(model)?;
    let label = "DGM".to_string();
    let dynamics = match (&loaded.info.config, disturbance) {
        (Some(c), None) => c.dynamics(),
        (Some(c), Some(d)) => {
            if c.disturbance != Disturbance::preset(d) {
                eprintln!(
                    "warning: {} was trained for {:?}; evaluating it in the `{d}` field as asked",
                    model.display(),
                    c.disturbance
                );
            }
            Dynamics {
                friction: c.vehicle.friction,
                disturbance: Disturbance::preset(d),
            }
        }
        (None, Some(d)) => Dynamics::new(Disturbance::preset(d)),
        (None, None) => bail!(
            "{}: the file's metadata names no disturbance (an authors' network?); pass --disturbance swirl|current|constant|none",
            model.display()
        ),
    };
    Ok((
        DgmPolicy::new(loaded.net, label),
        dynamics,
        loaded.info.config,
    ))
}

fn warn_outside(states: &[auv_dgm::model::vehicle::State], config: Option<&Config>, path: &Path) {
    let s = config.map(|c| c.sampling).unwrap_or_default();
    let out = outside_domain(states, s.position, s.velocity);
    if !out.is_empty() {
        let list: Vec<String> = out
            .iter()
            .take(10)
            .map(|i| format!("#{i} (line {})", i + 2))
            .collect();
        eprintln!(
            "warning: {}: {} state(s) lie outside the training domain x,y in {:?}, vx,vy in {:?}: {}{}; the network was not trained there",
            path.display(),
            out.len(),
            s.position,
            s.velocity,
            list.join(", "),
            if out.len() > 10 { ", ..." } else { "" }
        );
    }
}

fn run(command: Command) -> Result<()> {
    match command {
        Command::Train {
            disturbance,
            preset,
            config,
            steps,
            seed,
            out,
            resume,
            force,
            quiet,
        } => {
            let options = RunOptions {
                progress: !quiet,
                force,
            };
            let (result, dir) = if let Some(dir) = resume {
                (resume_dir(&dir, steps, config.as_deref(), options)?, dir)
            } else {
                let cfg = Config::assemble(
                    &Config::preset(preset, disturbance),
                    config.as_deref(),
                    Overrides {
                        steps,
                        seed,
                        ..Overrides::default()
                    },
                )?;
                let dir = out.expect("clap requires --out without --resume");
                (train_to_dir(&cfg, &dir, options)?, dir)
            };
            println!(
                "trained {} steps in {:.1} s: loss {:.4e} (interior {:.4e}, terminal {:.4e}) -> {}",
                result.steps,
                result.seconds,
                result.last.total(),
                result.last.interior,
                result.last.terminal,
                dir.join("model.safetensors").display()
            );
            Ok(())
        }
        Command::Evaluate {
            model,
            initial_states,
            disturbance,
            json,
            csv,
            optimal,
        } => {
            let (policy, dynamics, cfg) = load_model(&model, disturbance)?;
            let states = read_initial_states(&initial_states)?;
            warn_outside(&states, cfg.as_ref(), &initial_states);
            let protocol = Protocol::paper(dynamics);
            let run = evaluate(&states, &protocol, &policy);
            let ev = if optimal {
                auv_dgm::control::optimal::add_optimum(
                    run.evaluation,
                    &states,
                    &protocol,
                    &[&policy],
                    true,
                )
                .0
            } else {
                run.evaluation
            };
            let ev = &ev;
            let text = serde_json::to_string_pretty(ev).context("serialising the evaluation")?;
            write_atomic(&json, text.as_bytes())?;
            if let Some(c) = csv {
                write_atomic(&c, per_state_csv(&states, ev).as_bytes())?;
            }
            for (name, c) in [
                ("surrogate (Table 1)", &ev.surrogate),
                ("original (Table 2)", &ev.original),
            ] {
                println!(
                    "{name}: mean J DGM {:.4}, baseline {:.4}, e {:.4}, improvement proportion {:.2}",
                    c.mean_J_dgm, c.mean_J_baseline, c.e, c.improvement_proportion
                );
                if let (Some(mo), Some(gd), Some(gb), Some(cl), Some(v)) = (
                    c.mean_J_optimal,
                    c.relative_gap_dgm,
                    c.relative_gap_baseline,
                    c.gap_closed_dgm,
                    &c.lower_bound_violations,
                ) {
                    println!(
                        "  optimum {mo:.4}: DGM {:+.1}% above it, baseline {:+.1}%, DGM closes {:.0}% of the baseline's gap",
                        100.0 * gd,
                        100.0 * gb,
                        100.0 * cl
                    );
                    if !v.is_empty() {
                        eprintln!(
                            "warning: {name}: the optimiser missed the optimum at states {v:?} (a policy did better)"
                        );
                    }
                    let all = c.largest_shortfalls(usize::MAX);
                    let total: f64 = all.iter().map(|g| g.1).sum();
                    if total > 0.0 {
                        let list: Vec<String> = all[..all.len().min(3)]
                            .iter()
                            .map(|&(i, g)| format!("{i} (+{g:.3}, {:.0}%)", 100.0 * g / total))
                            .collect();
                        println!(
                            "  largest shortfalls against the optimum (state, excess, share of all excess): {}",
                            list.join(", ")
                        );
                    }
                }
            }
            Ok(())
        }
        Command::Optimal {
            disturbance,
            initial_states,
            json,
            model,
            quiet,
        } => {
            let states = read_initial_states(&initial_states)?;
            let protocol = Protocol::paper(Dynamics::new(Disturbance::preset(disturbance)));
            let policies: Vec<DgmPolicy> = match &model {
                Some(m) => vec![load_model(m, Some(disturbance))?.0],
                None => vec![],
            };
            let refs: Vec<&dyn auv_dgm::control::policy::Policy> = policies
                .iter()
                .map(|p| p as &dyn auv_dgm::control::policy::Policy)
                .collect();
            let bar = (!quiet).then(|| indicatif::ProgressBar::new(states.len() as u64));
            let tick = || {
                if let Some(b) = &bar {
                    b.inc(1);
                }
            };
            let t = std::time::Instant::now();
            let opt = auv_dgm::control::optimal::optimise(
                &states,
                &protocol,
                &refs,
                &Default::default(),
                &tick,
            );
            if let Some(b) = &bar {
                b.finish_and_clear();
            }
            let o = auv_dgm::control::optimal::Optimum::from_states(&opt);
            write_atomic(
                &json,
                serde_json::to_string(&o)
                    .context("serialising the optimum")?
                    .as_bytes(),
            )?;
            let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
            let min_reach = mean(&o.original.J_optimal);
            let surrogate_reach = mean(o.surrogate.reach_time.as_deref().unwrap_or_default());
            println!(
                "{} states in {:.1} s: mean optimal surrogate cost {:.4}, mean minimum reach time {:.4} s (the surrogate-optimal controls reach in {:.4} s, {:+.2}%) -> {}",
                states.len(),
                t.elapsed().as_secs_f64(),
                mean(&o.surrogate.J_optimal),
                min_reach,
                surrogate_reach,
                100.0 * (surrogate_reach / min_reach - 1.0),
                json.display()
            );
            Ok(())
        }
        Command::Plan {
            model,
            from,
            disturbance,
            csv,
        } => {
            let vals: Vec<f64> = from
                .split(',')
                .map(|v| v.trim().parse::<f64>())
                .collect::<std::result::Result<_, _>>()
                .with_context(|| format!("--from `{from}`: expected four numbers x,y,vx,vy"))?;
            if vals.len() != 4 || vals.iter().any(|v| !v.is_finite()) {
                bail!("--from `{from}`: expected four finite numbers x,y,vx,vy");
            }
            let s0 = [vals[0], vals[1], vals[2], vals[3]];
            let (policy, dynamics, cfg) = load_model(&model, disturbance)?;
            warn_outside(&[s0], cfg.as_ref(), Path::new("--from"));
            let protocol = Protocol::paper(dynamics);
            let traj = rollout(&[s0], &protocol.dynamics, &policy, &protocol.grid).remove(0);
            let nodes = protocol.grid.nodes();
            let mut out = String::from("t,x,y,vx,vy,theta,distance,cost_so_far\n");
            let mut acc = 0.0;
            for (k, s) in traj.states.iter().enumerate() {
                if k > 0 {
                    let (a, b) = (protocol.cost.at(&traj.states[k - 1]), protocol.cost.at(s));
                    acc += 0.5 * (a + b) * (nodes[k] - nodes[k - 1]);
                }
                let th = traj
                    .controls
                    .get(k)
                    .map_or(String::new(), |u| format!("{u:.6}"));
                out.push_str(&format!(
                    "{:.10},{:.6},{:.6},{:.6},{:.6},{th},{:.6},{acc:.6}\n",
                    nodes[k],
                    s[0],
                    s[1],
                    s[2],
                    s[3],
                    auv_dgm::model::vehicle::distance(s)
                ));
            }
            let j = surrogate_cost(&traj, &protocol.cost, &protocol.grid);
            let reached = traj.states[1..]
                .iter()
                .position(|s| protocol.minimum_time().reached(s));
            let summary = match reached {
                Some(k) => format!(
                    "reaches d < {} m at t = {:.2} s",
                    protocol.radius,
                    protocol.grid.step_time(k)
                ),
                None => format!(
                    "does not reach d < {} m within {} s",
                    protocol.radius, protocol.grid.horizon
                ),
            };
            match csv {
                Some(p) => {
                    write_atomic(&p, out.as_bytes())?;
                    println!(
                        "{summary}; surrogate cost {j:.4} (Simpson); trajectory -> {}",
                        p.display()
                    );
                }
                None => {
                    print!("{out}");
                    eprintln!(
                        "{summary}; surrogate cost {j:.4} (Simpson; cost_so_far is the trapezoid running sum)"
                    );
                }
            }
            Ok(())
        }
        Command::Reproduce {
            preset,
            authors,
            initial_states,
            seed,
            config,
            out,
            quiet,
            optimal: _,
            no_optimal,
        } => {
            let opts = auv_dgm::report::ReproduceOptions {
                preset,
                authors,
                initial_states,
                seed,
                config,
                out,
                progress: !quiet,
                optimal: !no_optimal,
            };
            let report = auv_dgm::report::reproduce(&opts)?;
            println!("report -> {}", report.display());
            Ok(())
        }
        Command::SampleStates { count, seed, out } => {
            if count == 0 {
                bail!("--count must be at least 1");
            }
            let mut text = String::from("x,y,vx,vy\n");
            for st in auv_dgm::report::paper_initial_states(count, seed) {
                text.push_str(&format!(
                    "{:.17},{:.17},{:.17},{:.17}\n",
                    st[0], st[1], st[2], st[3]
                ));
            }
            write_atomic(&out, text.as_bytes())?;
            println!("{count} states (seed {seed}) -> {}", out.display());
            Ok(())
        }
        Command::Bench {
            points,
            steps,
            precision,
            inference,
        } => {
            if inference {
                let t = auv_dgm::bench::control_queries(10_000);
                let threads = rayon::current_num_threads();
                println!(
                    "bench: control query, one state: median {:.2} us ({} kernel, 1 thread); through the policy: {:.2} us",
                    t.single * 1e6,
                    auv_dgm::net::query::kernel_name(),
                    t.single_policy * 1e6,
                );
                println!(
                    "batch of 10000 states ({threads} threads): f64 policy path median {:.2} ms; f32 lane engine ({} build) median {:.2} ms; f32 row engine ({} GEMM, reference) median {:.2} ms; lanes / rows {:.3}",
                    t.batch_f64 * 1e3,
                    auv_dgm::net::lanes::LaneNet::kernel_name(),
                    t.batch_lanes * 1e3,
                    auv_dgm::net::gemm::kernel_name(),
                    t.batch_rows * 1e3,
                    t.batch_lanes / t.batch_rows
                );
                let q = 10_000.0 * auv_dgm::bench::lane_query_flops(&Default::default());
                match auv_dgm::bench::peak_f32_gflops() {
                    Some((peak, unit)) => println!(
                        "lane engine: {:.2} GFLOP per batch (counted), {:.0} GFLOP/s; this machine's f32 peak {peak:.0} GFLOP/s ({unit} FMA, {threads} threads): at peak the batch would take {:.2} ms",
                        q / 1e9,
                        q / t.batch_lanes / 1e9,
                        q / peak / 1e6
                    ),
                    None => println!("lane engine: {:.2} GFLOP per batch (counted)", q / 1e9),
                }
                return Ok(());
            }
            let line = auv_dgm::bench::training_step(points, steps.max(1), precision)?;
            println!("{line}");
            Ok(())
        }
    }
}
