//! `study`: the general form of `reproduce` for one problem (any target, units, field and
//! obstacles): train (or take a model), evaluate against the baseline and the optimum, draw
//! every figure and write `report.md`, `results.json` and a per-state CSV.

use super::plots::{self, Scene, TrajectorySet};
use crate::config::{Config, Overrides, Preset};
use crate::control::loaded::load_model_with;
use crate::control::optimal::{add_optimum, surrogate_trajectories};
use crate::control::{
    evaluate::{evaluate, per_state_csv},
    protocol::Protocol,
    score::EvaluationRun,
    states_csv::{outside_domain_warning, read_initial_states_with_lines},
};
use crate::fsutil::{refuse_overwriting_inputs, write_atomic};
use crate::model::disturbance::DisturbanceName;
use crate::model::obstacle::{LandTreatment, Obstacle};
use crate::train::{RunDir, RunOptions, extend_dir, train_to_dir};
use crate::{Error, Result};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Options of [`study`] (the `study` subcommand's arguments).
#[derive(Debug, Clone)]
pub struct StudyOptions {
    /// The problem and recipe: a TOML file laid over --preset (its [problem], [vehicle] and
    /// [disturbance] describe the mission); required unless --model is given.
    pub config: Option<PathBuf>,
    /// Recipe the file is laid over.
    pub preset: Preset,
    /// The preset's field (as `train --disturbance`; a `[disturbance]` in the file replaces
    /// the field, the preset's recipe for it stays).
    pub disturbance: DisturbanceName,
    /// Seed of the training run (overrides the file).
    pub seed: Option<u64>,
    /// Total Adam steps (overrides preset and file).
    pub steps: Option<u64>,
    /// Evaluate this model (its own problem) instead of training; --config is then not used.
    pub model: Option<PathBuf>,
    /// With --model trained in a gridded field: its forecast file, moved (the data must be the
    /// same: its checksum is recorded in the model).
    pub current_file: Option<PathBuf>,
    /// Initial states (CSV with columns x,y,vx,vy).
    pub initial_states: PathBuf,
    /// Output directory.
    pub out: PathBuf,
    /// Compute the true optimum of both problems and the gaps to it.
    pub optimal: bool,
    /// No progress bars.
    pub quiet: bool,
    /// Replace an earlier study's report in `out`.
    pub force: bool,
}

/// Runs the study and writes `out/report.md`, `out/results.json`, `out/per_state.csv` and the
/// figures; returns the report's path.
pub fn study(opts: &StudyOptions) -> Result<PathBuf> {
    let out = &opts.out;
    let mut inputs = vec![("--initial-states", opts.initial_states.as_path())];
    inputs.extend(opts.config.as_deref().map(|c| ("--config", c)));
    inputs.extend(opts.model.as_deref().map(|m| ("--model", m)));
    let outputs = [
        ("report", out.join("report.md")),
        ("results", out.join("results.json")),
        ("per-state CSV", out.join("per_state.csv")),
    ];
    let outs: Vec<(&str, &Path)> = outputs.iter().map(|(n, p)| (*n, p.as_path())).collect();
    refuse_overwriting_inputs(&outs, &inputs)?;
    if !opts.force && outputs[0].1.exists() {
        return Err(Error::invalid(
            "--out",
            format!(
                "{} already holds a study ({}); give --force to replace it, or another --out",
                out.display(),
                outputs[0].1.display()
            ),
        ));
    }
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let (states, lines) = read_initial_states_with_lines(&opts.initial_states)?;
    let t_train = Instant::now();
    let mut settings = None;
    let (model_path, trained) = match &opts.model {
        Some(m) => (m.clone(), false),
        None => {
            let file = opts.config.as_deref().ok_or_else(|| {
                Error::invalid(
                    "--config",
                    "give the mission (or --model to evaluate a model)",
                )
            })?;
            // As `train` lays it: the preset in the preset field (a [disturbance] in the file
            // replaces the field, the preset's recipe for it stays).
            let base = Config::preset(opts.preset, opts.disturbance);
            let overrides = Overrides {
                steps: opts.steps,
                seed: opts.seed,
                disturbance: None,
            };
            let text = std::fs::read_to_string(file).map_err(|e| Error::io(file, e))?;
            let cfg = Config::assemble_text(&base, Some((&text, file)), overrides.clone())?;
            settings = Some(Config::explain(&base, opts.preset, &text, file, overrides)?);
            // Refuse bad states before minutes of training.
            Protocol::of(&cfg).check_initial_states(&states, &lines, &opts.initial_states)?;
            let run = RunDir {
                dir: out.join("train"),
            };
            let options = RunOptions {
                progress: !opts.quiet,
                force: false,
                interrupt: None,
            };
            if !opts.quiet {
                eprintln!(
                    "training ({} preset, seed {})",
                    opts.preset.as_str(),
                    cfg.seed
                );
            }
            if extend_dir(&run.dir, &cfg, options.clone())?.is_none() {
                train_to_dir(
                    &cfg,
                    &run.dir,
                    RunOptions {
                        force: true,
                        ..options
                    },
                )?;
            }
            (run.model(), true)
        }
    };
    let train_seconds = trained.then(|| t_train.elapsed().as_secs_f64());
    let m = load_model_with(&model_path, None, opts.current_file.as_deref())?;
    let config = m.config.clone().ok_or_else(|| {
        Error::checkpoint(
            &model_path,
            "the file carries no problem (an authors' network?): `study` needs a model trained by this tool; use `reproduce --authors` for the authors' networks",
        )
    })?;
    let protocol = m.protocol.clone();
    protocol.check_initial_states(&states, &lines, &opts.initial_states)?;
    let origin = opts.initial_states.display().to_string();
    let outside = outside_domain_warning(&states, Some(&config), &origin);
    if let Some(w) = &outside {
        eprintln!("warning: {w}");
    }
    let t_eval = Instant::now();
    let mut run = evaluate(&states, &protocol, &m.policy);
    let eval_seconds = t_eval.elapsed().as_secs_f64();
    let mut optimal_seconds = None;
    let mut optimal = Vec::new();
    let mut surrogate_reach = None;
    if opts.optimal {
        if !opts.quiet {
            eprintln!("optimum");
        }
        let t = Instant::now();
        let (ev, per_state) = add_optimum(&run, &states, &protocol, &[], !opts.quiet);
        run.evaluation = ev;
        surrogate_reach = Some(
            per_state
                .iter()
                .map(|o| o.surrogate_reach_time)
                .sum::<f64>()
                / per_state.len().max(1) as f64,
        );
        optimal = surrogate_trajectories(&per_state, &states, &protocol);
        optimal_seconds = Some(t.elapsed().as_secs_f64());
    }
    let figures = draw(
        &m.policy,
        &protocol,
        &states,
        &run,
        &optimal,
        out,
        &model_path,
    )?;
    let json = serde_json::to_string_pretty(&run.evaluation)
        .map_err(|e| Error::invalid("results", e.to_string()))?;
    write_atomic(&out.join("results.json"), json.as_bytes())?;
    write_atomic(
        &out.join("per_state.csv"),
        per_state_csv(&states, &run.evaluation).as_bytes(),
    )?;
    let report = Report {
        opts,
        config: &config,
        protocol: &protocol,
        run: &run,
        model: &model_path,
        trained,
        states: states.len(),
        outside,
        surrogate_reach,
        seconds: [train_seconds, Some(eval_seconds), optimal_seconds],
        figures: &figures,
        settings: settings.unwrap_or_else(|| config.to_toml()),
    };
    let path = out.join("report.md");
    write_atomic(&path, report.markdown().as_bytes())?;
    Ok(path)
}

/// Every figure of the study; returns `(caption, png path)` pairs (the SVG lies beside).
#[allow(clippy::too_many_arguments)]
fn draw(
    policy: &crate::control::policy::DgmPolicy,
    protocol: &Protocol,
    states: &[crate::model::vehicle::State],
    run: &EvaluationRun,
    optimal: &[crate::control::simulate::Trajectory],
    out: &Path,
    model: &Path,
) -> Result<Vec<(String, PathBuf)>> {
    let dir = out.join("figures");
    let scene = Scene::of(protocol, states);
    let horizon = protocol.grid.horizon;
    let mut figures = Vec::new();
    let k = states.len().min(12);
    let sets = TrajectorySet::comparison(&run.policy, &run.baseline, optimal, k);
    let [png, _] = plots::trajectory_figure(
        &protocol.dynamics.disturbance,
        &sets,
        &scene,
        &format!("Trajectories (first {k} initial states)"),
        &dir.join("trajectories"),
    )?;
    figures.push((
        "Closed-loop trajectories with the target disc, the obstacles and the field (a cross: a collision)".into(),
        png,
    ));
    // A time-varying field (a forecast): the current at four instants with the vehicles then.
    if protocol.dynamics.disturbance.gridded().is_some() {
        let times: Vec<f64> = [0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0]
            .iter()
            .map(|f| f * horizon)
            .collect();
        let [png, _] = plots::current_figure(
            &protocol.dynamics.disturbance,
            &times,
            protocol.grid.dt,
            &sets,
            &scene,
            "The current and the vehicles at four instants",
            &dir.join("current"),
        )?;
        figures.push((
            "The forecast's current at four instants, with land, the target and the trajectories up to each instant (a dot: where the vehicle is then)".into(),
            png,
        ));
    }
    let times: Vec<f64> = [1e-10, 0.25, 0.5, 0.75]
        .iter()
        .map(|f| f * horizon)
        .collect();
    // A kinematic vehicle's state is the position: its maps are of V(t, x, y) itself.
    let kinematic = protocol.dynamics.is_kinematic();
    let [png, _] = plots::value_figure(
        &super::fields::value_grid(policy, &times, &scene),
        &scene,
        if kinematic {
            "Value function V(t, x, y)"
        } else {
            "Value function V(t, x, y, 0, 0)"
        },
        &dir.join("value"),
    )?;
    figures.push((
        if kinematic {
            "Value function, four times"
        } else {
            "Value function at rest, four times"
        }
        .into(),
        png,
    ));
    let ctimes: Vec<f64> = (0..=10)
        .map(|j| j as f64 * 0.099 * horizon + 1e-10)
        .collect();
    let [png, _] = plots::control_figure(
        &super::fields::control_field(policy, &ctimes, &scene),
        &scene,
        if kinematic {
            "DGM heading"
        } else {
            "DGM control at v = 0"
        },
        &dir.join("control"),
    )?;
    figures.push((
        if kinematic {
            "DGM heading (grey: the baseline's)"
        } else {
            "DGM control direction at rest (grey: the baseline's)"
        }
        .into(),
        png,
    ));
    let [png, _] = plots::histogram_figure(
        &[
            (
                "surrogate cost".into(),
                run.evaluation.surrogate.differences(),
            ),
            (
                "reach time (s)".into(),
                run.evaluation.original.differences(),
            ),
        ],
        &dir.join("differences"),
    )?;
    figures.push(("Per-state differences DGM - baseline".into(), png));
    let losses = model.with_file_name("losses.csv");
    if losses.exists() {
        let curve = crate::train::observers::read_losses(&losses, "training losses")?;
        let [png, _] = plots::losses_figure(&[curve], &dir.join("losses"))?;
        figures.push(("Training losses".into(), png));
    }
    Ok(figures)
}

struct Report<'a> {
    opts: &'a StudyOptions,
    config: &'a Config,
    protocol: &'a Protocol,
    run: &'a EvaluationRun,
    model: &'a Path,
    trained: bool,
    states: usize,
    outside: Option<String>,
    surrogate_reach: Option<f64>,
    /// Training, evaluation, optimum (s).
    seconds: [Option<f64>; 3],
    figures: &'a [(String, PathBuf)],
    /// The configuration as TOML (from a mission: each value the file did not set marked
    /// with where it came from, [`Config::explain`]).
    settings: String,
}

/// The field in words: a forecast by its file, start time, variables, level and checksum;
/// a formula field as its settings.
fn describe_field(d: &crate::model::disturbance::Disturbance, kinematic: bool) -> String {
    use crate::model::disturbance::Disturbance;
    match (d, d.gridded()) {
        (
            Disturbance::Gridded {
                file,
                start_time,
                checksum,
                ..
            },
            Some(g),
        ) => {
            let (nt, ny, nx) = g.shape();
            format!(
                "water velocity `{}`/`{}` of `{}` (t = 0 at {start_time}; {nt} times, {ny} x {nx} cells{}; data checksum {}), {}",
                g.variables[0],
                g.variables[1],
                file.display(),
                g.depth_index
                    .map_or(String::new(), |k| format!(", depth level {k}")),
                checksum.as_deref().unwrap_or("-"),
                if kinematic {
                    "carrying the vehicle: dx/dt = speed u + w"
                } else {
                    "acting through the drag: dv/dt = a u - kf (v - w)"
                }
            )
        }
        _ => format!("{d:?}"),
    }
}

fn describe(o: &Obstacle) -> String {
    match o {
        Obstacle::Land { map } => format!(
            "land of the forecast: {} of its {} cells",
            map.0.land.iter().filter(|&&l| l).count(),
            map.0.land.len()
        ),
        Obstacle::Circle { centre, radius } => {
            format!(
                "circle, centre ({}, {}) m, radius {radius} m",
                centre[0], centre[1]
            )
        }
        Obstacle::Polygon { vertices } => format!(
            "polygon, vertices {}",
            vertices
                .iter()
                .map(|v| format!("({}, {})", v[0], v[1]))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

impl Report<'_> {
    fn markdown(&self) -> String {
        let (c, p, ev) = (self.config, self.protocol, &self.run.evaluation);
        let sc = c.scales();
        let mut r = String::new();
        let _ = writeln!(
            r,
            "# Study: DGM controller against the baseline and the optimum\n"
        );
        let source = if self.trained {
            format!(
                "trained here: the `{}` preset with `{}` laid over it, seed {}; model `{}`",
                self.opts.preset.as_str(),
                self.opts
                    .config
                    .as_deref()
                    .map_or("-".into(), |f| f.display().to_string()),
                c.seed,
                self.model.display()
            )
        } else {
            format!(
                "`{}` (its own problem), seed {}",
                self.model.display(),
                c.seed
            )
        };
        let _ = writeln!(
            r,
            "Network: {source}. Initial states: `{}` ({} states).\n",
            self.opts.initial_states.display(),
            self.states
        );
        if let Some(w) = &self.outside {
            let _ = writeln!(r, "**Warning**: {w}.\n");
        }
        let _ = writeln!(r, "## Problem\n");
        let _ = writeln!(r, "| Setting | Value |\n|---|---|");
        let rows = [
            (
                "target",
                format!(
                    "({}, {}) m, reached when d < {} m",
                    p.target[0], p.target[1], p.radius
                ),
            ),
            (
                "horizon, time step",
                format!(
                    "{} s, {} s ({} Euler steps)",
                    p.grid.horizon, p.grid.dt, p.grid.steps
                ),
            ),
            (
                "vehicle",
                match c.vehicle.kinematic_speed() {
                    Some(v) => format!("kinematic, {v} m/s through the water"),
                    None => format!(
                        "thrust {} m/s², friction {} 1/s",
                        c.vehicle.thrust, c.vehicle.friction
                    ),
                },
            ),
            (
                "disturbance",
                describe_field(&p.dynamics.disturbance, p.dynamics.is_kinematic()),
            ),
            (
                "scales",
                format!(
                    "time {} s, speed {} m/s, length {} m",
                    sc.time, sc.speed, sc.length
                ),
            ),
            (
                "training cost",
                c.training_cost_change().unwrap_or_else(|| {
                    format!(
                        "tanh({} (d - {}))",
                        c.problem.cost_gain, c.problem.distance_threshold
                    )
                }),
            ),
            (
                "score (Table 1)",
                format!(
                    "tanh((d - {}) / {} m) by Simpson's rule over the grid",
                    p.cost.threshold, sc.length
                ),
            ),
        ];
        for (k, v) in rows {
            let _ = writeln!(r, "| {k} | {v} |");
        }
        if let Some(radius) = c.controller.capture() {
            let _ = writeln!(
                r,
                "| terminal guidance | within {radius} m of the target the DGM controller heads straight for it |"
            );
        }
        if let Some(h) = c.controller.lookahead()
            && !p.obstacles.is_empty()
        {
            let _ = writeln!(
                r,
                "| obstacle guard | a DGM control whose path, its heading held for {h} s, would touch an obstacle or land turns to the clear heading (of 72) whose path ends nearest the target |"
            );
        }
        if !p.obstacles.is_empty() {
            let a = &c.problem.avoidance;
            let _ = writeln!(r, "| obstacles | {} |", p.obstacles.len());
            let land = p.land().is_some();
            let others = p.obstacles.len() - usize::from(land);
            // The penalty's row where it acts on something: other obstacles, or the land.
            if others > 0 {
                let _ = writeln!(
                    r,
                    "| avoidance (training) | penalty {} per s within {} m of an obstacle{}, smoothed over {} m{} |",
                    a.weight,
                    a.margin,
                    if land { " other than land" } else { "" },
                    a.smoothing,
                    match c.training.avoidance_ramp {
                        Some(r) => format!(
                            "; none for the first {} steps, then rising linearly to it over {}",
                            r.start, r.steps
                        ),
                        None => String::new(),
                    }
                );
            }
            if land {
                let _ = writeln!(
                    r,
                    "| land (training) | {} |",
                    if a.land == LandTreatment::Guard {
                        "none: the value is that of open water; the obstacle guard keeps the controller off the land"
                    } else {
                        "a boundary condition: V(t, p) = (T - t) L(p) on land (run aground, stopped there), the HJB residual in the water"
                    }
                );
            }
            let _ = writeln!(r);
            for (i, o) in p.obstacles.iter().enumerate() {
                let _ = writeln!(r, "- obstacle {i}: {}", describe(o));
            }
            let _ = writeln!(
                r,
                "\nA trajectory that touches an obstacle is a **collision**: it stops at the point of contact, counts as not reached (reach time {:.2} s, the cap) and pays the running cost's maximum, 1, from then on (as a vehicle that never arrives).",
                p.grid.step_time(p.grid.steps - 1)
            );
        }
        let _ = writeln!(r, "\n## Results\n");
        let col = &ev.collisions;
        let _ = writeln!(
            r,
            "| | DGM | baseline |{}\n|---|---|---|{}",
            if ev.surrogate.mean_J_optimal.is_some() {
                " optimum |"
            } else {
                ""
            },
            if ev.surrogate.mean_J_optimal.is_some() {
                "---|"
            } else {
                ""
            }
        );
        for (name, cmp, unit) in [
            ("mean surrogate cost (Table 1)", &ev.surrogate, ""),
            ("mean reach time (Table 2)", &ev.original, " s"),
        ] {
            let _ = writeln!(
                r,
                "| {name} | {:.4}{unit} | {:.4}{unit} |{}",
                cmp.mean_J_dgm,
                cmp.mean_J_baseline,
                cmp.mean_J_optimal
                    .map_or(String::new(), |o| format!(" {o:.4}{unit} |"))
            );
        }
        let _ = writeln!(
            r,
            "| collisions | {} | {} |{}",
            col.dgm,
            col.baseline,
            col.optimal
                .map_or(String::new(), |n| format!(" {n} (unavoidable) |"))
        );
        let _ = writeln!(r);
        for (name, cmp) in [
            ("surrogate cost", &ev.surrogate),
            ("reach time", &ev.original),
        ] {
            let _ = writeln!(
                r,
                "- {name}: e = {:+.4}, improvement proportion {:.2}{}",
                cmp.e,
                cmp.improvement_proportion,
                match (cmp.relative_gap_dgm, cmp.gap_closed_dgm) {
                    (Some(g), Some(cl)) => format!(
                        "; DGM {:+.1}% above the optimum, closing {:.0}% of the baseline's gap",
                        100.0 * g,
                        100.0 * cl
                    ),
                    _ => String::new(),
                }
            );
        }
        if let Some(t) = self.surrogate_reach {
            let _ = writeln!(
                r,
                "- the surrogate-optimal controls reach in {t:.3} s on average"
            );
        }
        let _ = writeln!(r, "\n## Figures\n");
        for (caption, png) in self.figures {
            let rel = png.strip_prefix(&self.opts.out).unwrap_or(png);
            let _ = writeln!(
                r,
                "![{caption}]({})\n\n*{caption}* (SVG beside it).\n",
                rel.display()
            );
        }
        let _ = writeln!(r, "## Timings\n");
        for (name, s) in ["training", "evaluation", "optimum"]
            .iter()
            .zip(self.seconds)
        {
            if let Some(s) = s {
                let _ = writeln!(r, "- {name}: {s:.1} s");
            }
        }
        let _ = writeln!(
            r,
            "\nFiles: `results.json` (both comparisons with per-state costs, collisions), `per_state.csv`.\n"
        );
        let _ = writeln!(r, "## Settings\n\n```toml\n{}```", self.settings);
        r
    }
}
