//! `study`: the general form of `reproduce` for one problem (any target, units, field and
//! obstacles): train (or take a model), evaluate against the baseline and the optimum, draw
//! every figure and write `report.md`, `results.json` and a per-state CSV.

mod writeup;

use super::plots::{self, Scene, TrajectorySet};
use crate::config::{Config, Recipe};
use crate::control::loaded::ModelFile;
use crate::control::optimal::{add_optimum, surrogate_trajectories};
use crate::control::truth::{ScoredEvaluation, Truth, truth_results};
use crate::control::{
    evaluate::{evaluate, per_state_csv},
    protocol::Protocol,
    score::EvaluationRun,
    states_csv::outside_domain_warning,
};
use crate::fsutil::{OutputDir, refuse_overwriting_inputs, write_atomic};
use crate::train::RunDir;
use crate::{Error, Result};
use std::path::{Path, PathBuf};
use std::time::Instant;
use writeup::Report;

/// Options of [`study`] (the `study` subcommand's arguments).
#[derive(Debug, Clone)]
pub struct StudyOptions {
    /// The controller: trained here, or a model evaluated on its own problem.
    pub controller: StudyController,
    /// Initial states (CSV with columns x,y,vx,vy).
    pub initial_states: PathBuf,
    /// Compute the true optimum of both problems and the gaps to it.
    pub optimal: bool,
    /// Where the report goes, whether it may replace an earlier study's, progress bars.
    pub output: OutputDir,
    /// Sail in this field instead of the forecast (the controller keeps the forecast).
    pub truth: Option<PathBuf>,
    /// The target of a network conditioned on it (`--target`).
    pub target: Option<crate::model::gridded::Position>,
}

/// Where a study's controller comes from.
#[derive(Debug, Clone)]
pub enum StudyController {
    /// Trained here from the mission and recipe, as `train` takes them: the file (its
    /// `[problem]`, `[vehicle]` and `[disturbance]` describe the mission) is required.
    Train(Recipe),
    /// This model, on its own problem.
    Model(ModelFile),
}

/// The mission file a study trains from (`--config`, required without `--model`).
fn mission_file(recipe: &Recipe) -> Result<&Path> {
    recipe.config.as_deref().ok_or_else(|| {
        Error::invalid(
            "--config",
            "give the mission (or --model to evaluate a model)",
        )
    })
}

/// Seconds between the waypoints `study` writes for each start (as `plan --every`'s default).
pub const STUDY_WAYPOINT_EVERY: f64 = 600.0;

/// Runs the study and writes `out/report.md`, `out/results.json`, `out/per_state.csv` and the
/// figures; returns the report's path.
pub fn study(opts: &StudyOptions) -> Result<PathBuf> {
    let out = &opts.output.dir;
    let mut inputs = vec![("--initial-states", opts.initial_states.as_path())];
    inputs.push(match &opts.controller {
        StudyController::Train(recipe) => ("--config", mission_file(recipe)?),
        StudyController::Model(m) => ("--model", m.path.as_path()),
    });
    inputs.extend(opts.truth.as_deref().map(|t| ("--truth", t)));
    let outputs = [
        ("report", out.join("report.md")),
        ("results", out.join("results.json")),
        ("per-state CSV", out.join("per_state.csv")),
    ];
    let outs: Vec<(&str, &Path)> = outputs.iter().map(|(n, p)| (*n, p.as_path())).collect();
    refuse_overwriting_inputs(&outs, &inputs)?;
    opts.output.prepare(&outputs[0].1, "a study")?;
    let t_train = Instant::now();
    let mut settings = None;
    let model = match &opts.controller {
        StudyController::Model(m) => m.clone(),
        StudyController::Train(recipe) => {
            let file = mission_file(recipe)?;
            // As `train` lays it: the preset in the preset field (a [disturbance] in the file
            // replaces the field, the preset's recipe for it stays).
            let base = recipe.base();
            let overrides = recipe.overrides();
            let text = std::fs::read_to_string(file).map_err(|e| Error::io(file, e))?;
            let cfg = Config::assemble_text(&base, Some((&text, file)), overrides.clone())?;
            settings = Some(cfg.explain(&base, recipe.preset, &text, file, overrides)?);
            // Refuse bad states and a bad target before minutes of training.
            Protocol::of(&cfg.with_target(opts.target)?)
                .read_initial_states(&opts.initial_states)?;
            let run = RunDir {
                dir: out.join("train"),
            };
            if opts.output.progress {
                eprintln!(
                    "training ({} preset, seed {})",
                    recipe.preset.as_str(),
                    cfg.seed
                );
            }
            crate::train::reuse_or_train(&cfg, &run.dir, opts.output.progress)?;
            ModelFile {
                path: run.model(),
                current_file: None,
            }
        }
    };
    let train_seconds = matches!(opts.controller, StudyController::Train(_))
        .then(|| t_train.elapsed().as_secs_f64());
    let m = model.load(None, opts.target)?;
    let model_path = &model.path;
    let config = m.config.clone().ok_or_else(|| {
        Error::checkpoint(
            model_path,
            "the file carries no problem (an authors' network?): `study` needs a model trained by this tool; use `reproduce --authors` for the authors' networks",
        )
    })?;
    let states = m.protocol.read_initial_states(&opts.initial_states)?;
    let (truth, protocol) = Truth::scoring(opts.truth.as_deref(), &m.protocol, &states)?;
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
        if opts.output.progress {
            eprintln!("optimum");
        }
        let t = Instant::now();
        let (ev, per_state) = add_optimum(&run, &states, &protocol, &[], opts.output.progress);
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
        &m.policy, &protocol, &states, &run, &optimal, out, model_path,
    )?;
    let truth_results = truth.as_ref().map(|t| {
        truth_results(
            &states,
            &m.protocol,
            t,
            &m.policy,
            opts.optimal,
            opts.output.progress,
        )
    });
    let json = serde_json::to_string_pretty(&ScoredEvaluation {
        evaluation: &run.evaluation,
        truth: truth_results.as_ref(),
    })
    .map_err(|e| Error::invalid("results", e.to_string()))?;
    write_atomic(&out.join("results.json"), json.as_bytes())?;
    write_atomic(
        &out.join("per_state.csv"),
        per_state_csv(&states, &run.evaluation).as_bytes(),
    )?;
    // A mission on the Earth: every trajectory in longitude/latitude for a pilot's map (the
    // forecast's map: a truth lies in the same plane).
    let geojson = match crate::report::geojson::GeoFrame::of(&m.protocol, "trajectories.geojson") {
        Ok(frame) => {
            let mut sets = vec![("dgm", &run.policy[..]), ("baseline", &run.baseline[..])];
            if !optimal.is_empty() {
                sets.push(("optimal", &optimal[..]));
            }
            let (path, nodes) = (out.join("trajectories.geojson"), protocol.grid.nodes());
            write_atomic(
                &path,
                frame.evaluation(&protocol, &sets, &nodes)?.as_bytes(),
            )?;
            let every = STUDY_WAYPOINT_EVERY;
            let waypoints = frame.all_waypoints(&protocol, &run.policy, &nodes, every)?;
            write_atomic(&out.join("waypoints.csv"), waypoints.as_bytes())?;
            Some(path)
        }
        Err(_) => None,
    };
    let report = Report {
        opts,
        config: &config,
        protocol: &protocol,
        run: &run,
        model: model_path,
        states: states.len(),
        outside,
        surrogate_reach,
        seconds: [train_seconds, Some(eval_seconds), optimal_seconds],
        figures: &figures,
        settings: settings.unwrap_or_else(|| config.to_toml()),
        truth: truth_results.as_ref(),
        geojson,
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
    // A kinematic vehicle's state is the position: its maps are of V(t, x, y) itself.
    let kinematic = protocol.dynamics.is_kinematic();
    let [[value, _], [control, _]] =
        super::fields::network_maps(policy, &scene, horizon, kinematic, None, &dir)?;
    figures.push((
        if kinematic {
            "Value function, four times"
        } else {
            "Value function at rest, four times"
        }
        .into(),
        value,
    ));
    figures.push((
        if kinematic {
            "DGM heading (grey: the baseline's)"
        } else {
            "DGM control direction at rest (grey: the baseline's)"
        }
        .into(),
        control,
    ));
    // A dynamic vehicle: its velocity against the steady velocity of its thrust along the
    // first start's routes.
    if !kinematic {
        let series: Vec<plots::SpeedSeries> = (sets.iter())
            .filter_map(|set| {
                let t = set.trajectories.first()?;
                Some(speed_series(set, t, protocol))
            })
            .collect();
        let [png, _] = plots::velocity_lag_figure(&series, &dir.join("velocity_lag"))?;
        figures.push((
            "The dynamic vehicle's speed over ground and velocity lag |v - v_s| (v_s: the velocity its thrust settles at, (a e(θ) + p) / kf) along the first start's routes, up to arrival".into(),
            png,
        ));
    }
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

/// The speed over ground and the velocity lag `|v - v_s(theta)|`
/// ([`crate::model::vehicle::Dynamics::steady_velocity`]) of trajectory `t` at each step, up
/// to its arrival in the target disc or its collision.
fn speed_series(
    set: &TrajectorySet<'_>,
    t: &crate::control::simulate::Trajectory,
    protocol: &Protocol,
) -> plots::SpeedSeries {
    let end = t.contact_index().unwrap_or(t.controls.len());
    let mut series = plots::SpeedSeries {
        label: set.label.clone(),
        color: set.color,
        lag: Vec::new(),
        speed: Vec::new(),
    };
    for (k, (s, theta)) in t.states[..end].iter().zip(&t.controls).enumerate() {
        let time = protocol.grid.step_time(k);
        let vs = protocol.dynamics.steady_velocity(s, time, *theta);
        series.lag.push((time, (s[2] - vs[0]).hypot(s[3] - vs[1])));
        series.speed.push((time, s[2].hypot(s[3])));
        let target = protocol.target;
        if (s[0] - target[0]).hypot(s[1] - target[1]) < protocol.radius {
            break;
        }
    }
    series
}
