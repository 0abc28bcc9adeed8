//! `operate`: a mission sailed in the truth while forecasts arrive. Each start is steered at
//! every moment by the controller of the latest forecast ready by then; at each issue the
//! controller is re-trained from the previous one (`train --init`) and the wall time this takes
//! is charged to the mission (the previous controller steers meanwhile). Beside it, the same
//! starts steered by the first forecast's controller alone.

use crate::config::{Config, Overrides, Preset, Validated};
use crate::control::loaded::load_model_with;
use crate::control::policy::Policy;
use crate::control::simulate::Trajectory;
use crate::control::switching::Switching;
use crate::fsutil::{OutputDir, refuse_overwriting_inputs, write_atomic};
use crate::model::disturbance::DisturbanceName;
use crate::model::vehicle::State;
use crate::report::plots::{Scene, TrajectorySet, trajectory_figure};
use crate::train::{RunDir, RunOptions, train_to_dir};
use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The settings of `operate`.
#[derive(Debug, Clone)]
pub struct OperateArgs {
    /// The mission (its `[disturbance]` names the forecast's settings; the files are the
    /// forecasts').
    pub config: PathBuf,
    /// The recipe of the first controller (the others fine-tune it).
    pub preset: Preset,
    /// The starts.
    pub initial_states: PathBuf,
    /// The field sailed in.
    pub truth: PathBuf,
    /// `ISSUE=FILE`: the forecasts, with their issue times (s after the mission's `t = 0`).
    pub forecasts: Vec<String>,
    /// A controller already trained on the first forecast (else it is trained here).
    pub first_model: Option<PathBuf>,
    /// Adam steps of each re-training (`None`: the fine-tuning schedule's).
    pub retrain_steps: Option<u64>,
    /// The output folder, whether it may replace an earlier result, progress bars.
    pub output: OutputDir,
}

/// One forecast of the mission and its controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ForecastStage {
    /// Issue time (s after `t = 0`).
    pub issue: f64,
    /// The forecast file.
    pub file: PathBuf,
    /// When its controller took over (s): the issue time plus the re-training's wall time.
    pub ready: f64,
    /// The re-training's wall time (s; 0 for the first).
    pub retrain_seconds: f64,
    /// Its controller.
    pub model: PathBuf,
}

/// One start's voyage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Voyage {
    /// Arrival time (s): the reach time, the horizon's last step for a start that never arrives.
    pub arrival: f64,
    /// Whether it arrived.
    pub arrived: bool,
    /// Whether it ran aground before arriving.
    pub grounded: bool,
    /// Which controller steered from when: `(forecast index, from time (s))`, up to arrival.
    pub controllers: Vec<(usize, f64)>,
}

/// The voyages of one way of steering.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Voyages {
    /// Per start.
    pub per_start: Vec<Voyage>,
    /// Mean arrival time (s), the horizon counted for those that never arrive.
    pub mean_arrival: f64,
    /// How many ran aground.
    pub collisions: usize,
}

/// `DIR/results.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OperateResults {
    /// Re-planning at every forecast.
    pub operate: Voyages,
    /// The first forecast's controller alone.
    pub first_forecast: Voyages,
    /// The forecasts and their controllers.
    pub forecasts: Vec<ForecastStage>,
    /// The truth sailed in.
    pub truth: crate::control::truth::ScoredIn,
}

/// Parses `ISSUE=FILE` values: issue times finite, `>= 0`, distinct, the first at 0; sorted.
pub fn parse_forecasts(values: &[String]) -> Result<Vec<(f64, PathBuf)>> {
    let mut out = Vec::new();
    for v in values {
        let (t, f) = v.split_once('=').ok_or_else(|| {
            Error::invalid(
                "--forecast",
                format!("`{v}` is not ISSUE=FILE (issue time in s after t = 0, e.g. 21600=f1.nc)"),
            )
        })?;
        let t: f64 = t.trim().parse().map_err(|_| {
            Error::invalid(
                "--forecast",
                format!("`{v}`: the issue time `{t}` is not a number"),
            )
        })?;
        if !(t.is_finite() && t >= 0.0) {
            return Err(Error::invalid(
                "--forecast",
                format!("`{v}`: the issue time must be finite and >= 0"),
            ));
        }
        out.push((t, PathBuf::from(f)));
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    if out.first().is_none_or(|f| f.0 != 0.0) {
        return Err(Error::invalid(
            "--forecast",
            "give the forecast the mission starts with as 0=FILE (and later ones as ISSUE=FILE)",
        ));
    }
    if out.windows(2).any(|w| w[0].0 == w[1].0) {
        return Err(Error::invalid(
            "--forecast",
            "two forecasts have the same issue time",
        ));
    }
    Ok(out)
}

/// The voyages of trajectories steered by `stages` (ready times; one stage: the first alone).
pub fn voyages(
    trajectories: &[Trajectory],
    ready: &[f64],
    protocol: &crate::control::protocol::Protocol,
) -> Voyages {
    let per_start: Vec<Voyage> = trajectories
        .iter()
        .map(|t| {
            let (arrival, arrived, grounded) = crate::control::truth::arrival(t, protocol);
            let controllers = ready
                .iter()
                .enumerate()
                .filter(|&(i, &r)| i == 0 || r <= arrival)
                .map(|(i, &r)| (i, if i == 0 { 0.0 } else { r }))
                .collect();
            Voyage {
                arrival,
                arrived,
                grounded,
                controllers,
            }
        })
        .collect();
    Voyages {
        mean_arrival: per_start.iter().map(|v| v.arrival).sum::<f64>()
            / per_start.len().max(1) as f64,
        collisions: per_start.iter().filter(|v| v.grounded).count(),
        per_start,
    }
}

/// The mission's configuration in forecast `file`: `training` the first controller's recipe or
/// the fine-tuning one, `steps` in place of its length.
fn mission_in(
    args: &OperateArgs,
    file: &Path,
    fine_tune: bool,
    steps: Option<u64>,
) -> Result<Validated> {
    let mut base = Config::preset(args.preset, DisturbanceName::Swirl);
    if fine_tune {
        base.training = base.training.fine_tuning();
    }
    let mission = Config::assemble(&base, Some(&args.config), Overrides::default())?;
    let forecast = mission
        .disturbance
        .with_file(&std::path::absolute(file).map_err(|e| Error::io(file, e))?)
        .ok_or_else(|| {
            Error::config(
                &args.config,
                "operate needs a mission in a forecast ([disturbance] kind = \"gridded\")",
            )
        })?;
    Config::assemble(
        &base,
        Some(&args.config),
        Overrides {
            steps,
            disturbance: Some(forecast),
            ..Overrides::default()
        },
    )
}

/// Runs the mission; returns the summary line.
pub fn operate(args: &OperateArgs) -> Result<String> {
    let forecasts = parse_forecasts(&args.forecasts)?;
    let results = args.output.dir.join("results.json");
    let mut inputs = vec![
        ("--config", args.config.as_path()),
        ("--initial-states", args.initial_states.as_path()),
        ("--truth", args.truth.as_path()),
    ];
    inputs.extend(forecasts.iter().map(|(_, f)| ("--forecast", f.as_path())));
    refuse_overwriting_inputs(&[("--out", results.as_path())], &inputs)?;
    args.output.prepare(&results, "a result")?;
    let mut stages: Vec<ForecastStage> = Vec::new();
    for (i, (issue, file)) in forecasts.iter().enumerate() {
        let dir = RunDir {
            dir: args.output.dir.join(format!("forecast_{i}")),
        };
        let options = RunOptions {
            progress: args.output.progress,
            force: true,
            init: stages.last().map(|s| s.model.clone()),
            ..RunOptions::default()
        };
        let (model, seconds) = match (i, &args.first_model) {
            (0, Some(m)) => {
                // The given controller must be the first forecast's (its recorded checksum).
                load_model_with(m, None, Some(file), None)?;
                (m.clone(), 0.0)
            }
            _ => {
                let config = mission_in(
                    args,
                    file,
                    i > 0,
                    if i > 0 { args.retrain_steps } else { None },
                )?;
                let clock = Instant::now();
                train_to_dir(&config, &dir.dir, options)?;
                (dir.model(), clock.elapsed().as_secs_f64())
            }
        };
        let retrain = if i == 0 { 0.0 } else { seconds };
        stages.push(ForecastStage {
            issue: *issue,
            file: file.clone(),
            ready: issue + retrain,
            retrain_seconds: retrain,
            model,
        });
    }
    let loaded: Vec<_> = stages
        .iter()
        .map(|s| load_model_with(&s.model, None, Some(&s.file), None))
        .collect::<Result<_>>()?;
    let first = &loaded[0];
    let states = first.protocol.read_initial_states(&args.initial_states)?;
    let truth = crate::control::truth::Truth::for_protocol(&args.truth, &first.protocol, &states)?;
    let sailed = truth.protocol(&first.protocol);
    let ready: Vec<f64> = stages.iter().map(|s| s.ready).collect();
    let switching = Switching::new(
        loaded
            .iter()
            .zip(&ready)
            .map(|(m, &r)| (r, &m.policy as &dyn Policy))
            .collect(),
    );
    let operated = sailed.rollout(&states, &switching);
    let alone = sailed.rollout(&states, &first.policy);
    let out = OperateResults {
        operate: voyages(&operated, &ready, &sailed),
        first_forecast: voyages(&alone, &ready[..1], &sailed),
        forecasts: stages,
        truth: truth.scored_in(),
    };
    let figures = report(
        &out,
        &operated,
        &alone,
        &states,
        &sailed,
        &truth,
        &args.output.dir,
    )?;
    let text = serde_json::to_string_pretty(&out)
        .map_err(|e| Error::invalid("--out", format!("cannot serialise the results: {e}")))?;
    write_atomic(&results, text.as_bytes())?;
    Ok(format!(
        "operate: mean arrival {:.0} s, aground {} of {}; first forecast alone: {:.0} s, aground {} -> {} ({})",
        out.operate.mean_arrival,
        out.operate.collisions,
        states.len(),
        out.first_forecast.mean_arrival,
        out.first_forecast.collisions,
        results.display(),
        figures.display()
    ))
}

/// The report: `report.md` with the table and the map of the truth, the trajectories and the
/// switch points (PNG and SVG); returns its path.
fn report(
    out: &OperateResults,
    operated: &[Trajectory],
    alone: &[Trajectory],
    states: &[State],
    sailed: &crate::control::protocol::Protocol,
    truth: &crate::control::truth::Truth,
    dir: &Path,
) -> Result<PathBuf> {
    let k = states.len().min(10);
    let switches: Vec<usize> = out.forecasts[1..]
        .iter()
        .map(|s| {
            ((s.ready - sailed.grid.t0) / sailed.grid.dt)
                .ceil()
                .max(0.0) as usize
        })
        .collect();
    // The first forecast's drawn first: the re-planned trajectories on top where they agree.
    let sets = [
        TrajectorySet {
            label: "first forecast only".into(),
            color: plotters::style::RGBColor(30, 60, 210),
            trajectories: &alone[..k],
            switches: Vec::new(),
        },
        TrajectorySet {
            label: "re-planning at every forecast".into(),
            color: plotters::style::RGBColor(210, 30, 30),
            trajectories: &operated[..k],
            switches,
        },
    ];
    let scene = Scene::of(sailed, &states[..k]);
    let stem = dir.join("figures").join("operate");
    std::fs::create_dir_all(dir.join("figures")).map_err(|e| Error::io(dir, e))?;
    trajectory_figure(
        &truth.disturbance,
        &sets,
        &scene,
        "Sailed in the truth: re-planning vs first forecast",
        &stem,
    )?;
    let mut md = String::from("# Re-planning as forecasts arrive\n\n");
    md.push_str(&format!(
        "Sailed in the truth `{}`; each start steered by the controller of the latest forecast ready (re-trained from the previous one, its wall time charged to the mission).\n\n",
        truth.path.display()
    ));
    md.push_str("| forecast | issued (s) | controller ready (s) | re-training (s) | file |\n|---|---|---|---|---|\n");
    for (i, s) in out.forecasts.iter().enumerate() {
        md.push_str(&format!(
            "| {i} | {:.0} | {:.0} | {:.1} | `{}` |\n",
            s.issue,
            s.ready,
            s.retrain_seconds,
            s.file.display()
        ));
    }
    md.push_str("\n| steering | mean arrival (s) | aground |\n|---|---|---|\n");
    for (name, v) in [
        ("re-planning at every forecast", &out.operate),
        ("first forecast only", &out.first_forecast),
    ] {
        md.push_str(&format!(
            "| {name} | {:.0} | {} of {} |\n",
            v.mean_arrival,
            v.collisions,
            v.per_start.len()
        ));
    }
    md.push_str(&format!(
        "\n![trajectories](figures/operate.png)\n\n*The first {k} starts over the truth's current at t = 0; triangles: where the controller switched; crosses: aground.*\n"
    ));
    let path = dir.join("report.md");
    write_atomic(&path, md.as_bytes())?;
    Ok(path)
}
