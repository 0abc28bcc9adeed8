//! `auv-dgm`: train DGM value networks for AUV motion planning, evaluate them in closed loop,
//! plan trajectories and reproduce the paper's study.

use anyhow::{Context, Result, bail};
use auv_dgm::cli::{Cli, Command};
use auv_dgm::config::{Config, Overrides, Preset};
use auv_dgm::control::evaluate::{
    Protocol, evaluate, outside_domain_warning, per_state_csv, read_initial_states_with_lines,
    states_csv,
};
use auv_dgm::control::optimal::{OptimiserSettings, Optimum, add_optimum, optimise};
use auv_dgm::control::plan::plan;
use auv_dgm::control::policy::{Capture, Policy};
use auv_dgm::fsutil::{refuse_overwriting_inputs, write_atomic};
use auv_dgm::model::disturbance::{Disturbance, DisturbanceName};
use auv_dgm::model::vehicle::{Dynamics, State};
use auv_dgm::train::checkpoint::{LoadedModel, load_model_with};
use auv_dgm::train::{RunDir, RunOptions, resume_dir, train_to_dir};
use clap::Parser;
use std::path::Path;

/// The most worker threads `--threads` may ask for.
const MAX_THREADS: usize = 1024;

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
    if let Some(t) = cli.threads {
        if !(1..=MAX_THREADS).contains(&t) {
            eprintln!("error: --threads must be between 1 and {MAX_THREADS}, got {t}");
            std::process::exit(2);
        }
        if let Err(e) = rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build_global()
        {
            eprintln!("error: cannot set up {t} threads: {e}");
            std::process::exit(2);
        }
    }
    if let Err(e) = run(cli.command) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

/// Loads a model for control, printing its warning if any.
fn load(
    model: &Path,
    disturbance: Option<DisturbanceName>,
    current_file: Option<&Path>,
) -> Result<LoadedModel> {
    let m = load_model_with(model, disturbance, current_file)?;
    if let Some(w) = &m.warning {
        eprintln!("warning: {w}");
    }
    Ok(m)
}

/// `m` with the terminal guidance of `--capture-radius` (0: none) and the obstacle guard of
/// `--guard-lookahead` (0: none; among the protocol's obstacles, in its dynamics) in place of
/// its own.
fn with_guidance(
    mut m: LoadedModel,
    radius: Option<f64>,
    lookahead: Option<f64>,
) -> Result<LoadedModel> {
    if let Some(r) = radius {
        if !(r.is_finite() && r >= 0.0) {
            bail!(
                "--capture-radius {r}: expected a finite distance >= 0 m (0: no terminal guidance)"
            );
        }
        let capture = (r > 0.0).then_some(Capture {
            target: m.protocol.target,
            radius: r,
        });
        m.policy = m.policy.with_capture(capture);
    }
    if let Some(h) = lookahead {
        if !(h.is_finite() && h >= 0.0) {
            bail!("--guard-lookahead {h}: expected a finite time >= 0 s (0: no obstacle guard)");
        }
        let guard = m.protocol.guard(h);
        m.policy = m.policy.with_guard(guard);
    }
    Ok(m)
}

/// Prints a warning when states lie outside the network's training box.
fn warn_outside(states: &[State], config: Option<&Config>, origin: &str) {
    if let Some(w) = outside_domain_warning(states, config, origin) {
        eprintln!("warning: {w}");
    }
}

/// `println!` that returns an error instead of panicking when standard output cannot be
/// written (a full disk, a closed file).
macro_rules! say {
    ($($t:tt)*) => {
        say_raw!("{}\n", format_args!($($t)*))
    };
}

/// `print!` that returns an error instead of panicking.
macro_rules! say_raw {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let mut out = std::io::stdout().lock();
        out.write_fmt(format_args!($($t)*))
            .and_then(|()| out.flush())
            .context("cannot write to standard output")?;
    }};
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
                interrupt: None,
            };
            // The run rewrites its own files: none of them may be the --config read.
            if let (Some(c), Some(dir)) = (&config, resume.as_ref().or(out.as_ref())) {
                RunDir { dir: dir.clone() }.refuse_overwriting("--config", c)?;
            }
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
            say!("{}", result.summary(&dir.join("model.safetensors")));
            Ok(())
        }
        Command::Evaluate {
            model,
            initial_states,
            disturbance,
            json,
            csv,
            optimal,
            current_file,
            capture_radius,
            guard_lookahead,
        } => {
            let mut outputs = vec![("--json", json.as_path())];
            outputs.extend(csv.as_deref().map(|c| ("--csv", c)));
            let inputs = [
                ("--model", model.as_path()),
                ("--initial-states", &initial_states),
            ];
            refuse_overwriting_inputs(&outputs, &inputs)?;
            let m = with_guidance(
                load(&model, disturbance, current_file.as_deref())?,
                capture_radius,
                guard_lookahead,
            )?;
            let (states, lines) = read_initial_states_with_lines(&initial_states)?;
            m.protocol
                .check_initial_states(&states, &lines, &initial_states)?;
            warn_outside(
                &states,
                m.config.as_ref(),
                &initial_states.display().to_string(),
            );
            let protocol = m.protocol;
            let run = evaluate(&states, &protocol, &m.policy);
            let ev = if optimal {
                add_optimum(&run, &states, &protocol, &[], true).0
            } else {
                run.evaluation
            };
            let text = serde_json::to_string_pretty(&ev).context("serialising the evaluation")?;
            write_atomic(&json, text.as_bytes())?;
            if let Some(c) = csv {
                write_atomic(&c, per_state_csv(&states, &ev).as_bytes())?;
            }
            let (summary, warnings) = ev.summary();
            say_raw!("{summary}");
            for w in warnings {
                eprintln!("warning: {w}");
            }
            Ok(())
        }
        Command::Optimal {
            disturbance,
            initial_states,
            json,
            model,
            current_file,
            quiet,
            grid_search,
        } => {
            let mut inputs = vec![("--initial-states", initial_states.as_path())];
            inputs.extend(model.as_deref().map(|m| ("--model", m)));
            refuse_overwriting_inputs(&[("--json", &json)], &inputs)?;
            let (states, lines) = read_initial_states_with_lines(&initial_states)?;
            // With a model, its problem in the field asked for; without, the paper's.
            let (protocol, policies) = match &model {
                Some(m) => {
                    let m = load(m, disturbance, current_file.as_deref())?;
                    (m.protocol, vec![m.policy])
                }
                None => (
                    Protocol::paper(Dynamics::new(Disturbance::preset(
                        disturbance.context("--disturbance is required without --model")?,
                    ))),
                    vec![],
                ),
            };
            protocol.check_initial_states(&states, &lines, &initial_states)?;
            let t = std::time::Instant::now();
            // The grid search alone (a kinematic vehicle among land), or the direct optimiser.
            let (text, summary) = if grid_search {
                if !protocol.dynamics.is_kinematic() || protocol.land().is_none() {
                    bail!(
                        "--grid-search: the search is for a kinematic vehicle in a gridded forecast; the model's problem has {}",
                        if protocol.dynamics.is_kinematic() {
                            "no forecast land"
                        } else {
                            "a dynamic vehicle"
                        }
                    );
                }
                let arrivals = auv_dgm::control::grid_search::earliest_arrivals(&states, &protocol);
                let found: Vec<f64> = arrivals.iter().flatten().copied().collect();
                (
                    serde_json::to_string(&serde_json::json!({ "grid_search": arrivals })),
                    format!(
                        "the grid search reaches from {}, mean earliest arrival {:.1} s",
                        found.len(),
                        found.iter().sum::<f64>() / found.len().max(1) as f64
                    ),
                )
            } else {
                let refs: Vec<&dyn Policy> = policies.iter().map(|p| p as &dyn Policy).collect();
                let settings = OptimiserSettings::default();
                let o =
                    Optimum::from_states(&optimise(&states, &protocol, &refs, &settings, !quiet));
                (serde_json::to_string(&o), o.summary())
            };
            let text = text.context("serialising the optimum")?;
            write_atomic(&json, text.as_bytes())?;
            say!(
                "{} states in {:.1} s: {summary} -> {}",
                states.len(),
                t.elapsed().as_secs_f64(),
                json.display()
            );
            Ok(())
        }
        Command::Plan {
            model,
            from,
            disturbance,
            csv,
            current_file,
            capture_radius,
            guard_lookahead,
        } => {
            let vals: Vec<f64> = from
                .split(',')
                .map(|v| v.trim().parse::<f64>())
                .collect::<std::result::Result<_, _>>()
                .with_context(|| {
                    format!("--from `{from}`: expected four numbers x,y,vx,vy (or x,y)")
                })?;
            let bound = auv_dgm::control::evaluate::MAX_STATE_MAGNITUDE;
            if !matches!(vals.len(), 2 | 4)
                || vals.iter().any(|v| !(v.is_finite() && v.abs() <= bound))
            {
                bail!(
                    "--from `{from}`: expected four finite numbers x,y,vx,vy (or two, x,y: at rest, or a kinematic vehicle's position) within ±{bound:e}"
                );
            }
            let s0 = match vals[..] {
                [x, y] => [x, y, 0.0, 0.0],
                _ => [vals[0], vals[1], vals[2], vals[3]],
            };
            if let Some(c) = &csv {
                refuse_overwriting_inputs(&[("--csv", c)], &[("--model", &model)])?;
            }
            let m = with_guidance(
                load(&model, disturbance, current_file.as_deref())?,
                capture_radius,
                guard_lookahead,
            )?;
            if let Some(i) =
                auv_dgm::model::obstacle::containing(&m.protocol.obstacles, [s0[0], s0[1]])
            {
                bail!(
                    "--from `{from}`: the position lies inside obstacle {i} of the model's problem (problem.obstacles[{i}])"
                );
            }
            if m.protocol.dynamics.is_kinematic() && (s0[2] != 0.0 || s0[3] != 0.0) {
                bail!(
                    "--from `{from}`: the model's vehicle is kinematic, its state is the position: give x,y"
                );
            }
            warn_outside(&[s0], m.config.as_ref(), "--from");
            let p = plan(&s0, &m.protocol, &m.policy);
            match csv {
                Some(path) => {
                    write_atomic(&path, p.csv().as_bytes())?;
                    say!("{}; trajectory -> {}", p.summary(), path.display());
                }
                None => {
                    say_raw!("{}", p.csv());
                    eprintln!("{} (cost_so_far is the trapezoid running sum)", p.summary());
                }
            }
            Ok(())
        }
        Command::Study(opts) => {
            let mut inputs = vec![("--initial-states", opts.initial_states.as_path())];
            inputs.extend(opts.config.as_deref().map(|c| ("--config", c)));
            inputs.extend(opts.model.as_deref().map(|m| ("--model", m)));
            let outputs = [
                ("report", opts.out.join("report.md")),
                ("results", opts.out.join("results.json")),
                ("per-state CSV", opts.out.join("per_state.csv")),
            ];
            let outs: Vec<(&str, &std::path::Path)> =
                outputs.iter().map(|(n, p)| (*n, p.as_path())).collect();
            refuse_overwriting_inputs(&outs, &inputs)?;
            let report = auv_dgm::report::study::study(&opts)?;
            say!("report -> {}", report.display());
            Ok(())
        }
        Command::Reproduce(opts) => {
            let report = auv_dgm::report::reproduce(&opts)?;
            say!("report -> {}", report.display());
            Ok(())
        }
        Command::SampleStates {
            count,
            seed,
            out,
            config,
            distance,
        } => {
            if !(1..=auv_dgm::config::MAX_POINTS).contains(&count) {
                bail!(
                    "--count must be between 1 and {}, got {count}",
                    auv_dgm::config::MAX_POINTS
                );
            }
            if let Some(c) = &config {
                refuse_overwriting_inputs(&[("--out", &out)], &[("--config", c)])?;
            }
            let mut kinematic = false;
            let states = match &config {
                Some(c) => {
                    let cfg = Config::assemble(
                        &Config::preset(Preset::Quick, DisturbanceName::None),
                        Some(c),
                        Overrides::default(),
                    )?;
                    kinematic = cfg.vehicle.kinematic_speed().is_some();
                    match &distance {
                        Some(d) => {
                            let r: Vec<f64> = d
                                .split(',')
                                .map(|v| v.trim().parse::<f64>())
                                .collect::<std::result::Result<_, _>>()
                                .ok()
                                .filter(|r: &Vec<f64>| {
                                    r.len() == 2 && r.iter().all(|v| v.is_finite()) && 0.0 <= r[0] && r[0] < r[1]
                                })
                                .with_context(|| {
                                    format!("--distance `{d}`: expected two distances LO,HI (m) with 0 <= LO < HI")
                                })?;
                            let mut rng =
                                <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(seed);
                            auv_dgm::train::sampling::ring_states(
                                &cfg,
                                count,
                                [r[0], r[1]],
                                &mut rng,
                            )?
                        }
                        None => auv_dgm::report::problem_initial_states(&cfg, count, seed)?,
                    }
                }
                None => auv_dgm::report::paper_initial_states(count, seed),
            };
            // A kinematic vehicle's states are positions: the columns x,y.
            let text = if kinematic {
                auv_dgm::control::evaluate::positions_csv(&states)
            } else {
                states_csv(&states)
            };
            write_atomic(&out, text.as_bytes())?;
            say!("{count} states (seed {seed}) -> {}", out.display());
            Ok(())
        }
        Command::Bench {
            points,
            steps,
            precision,
            inference,
            obstacles,
            gridded,
        } => {
            if let Some(mission) = gridded {
                if !(1..=10_000).contains(&steps) {
                    bail!("--steps must be 1 to 10000");
                }
                say!(
                    "{}",
                    auv_dgm::bench::gridded_step_cost(&mission, points, steps, 5)?
                );
                return Ok(());
            }
            if let Some(repeats) = obstacles {
                if !(1..=100).contains(&repeats) || !(1..=10_000).contains(&steps) {
                    bail!("--obstacles must be 1 to 100 repetitions and --steps 1 to 10000");
                }
                say!(
                    "{}",
                    auv_dgm::bench::obstacle_step_cost(points, steps, repeats)?
                );
                return Ok(());
            }
            if inference {
                say!("{}", auv_dgm::bench::inference_report());
                return Ok(());
            }
            let line = auv_dgm::bench::training_step(points, steps, precision)?;
            say!("{line}");
            Ok(())
        }
    }
}
