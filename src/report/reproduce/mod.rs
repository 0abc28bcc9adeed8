//! `reproduce`: the paper's whole study from one command, written up as `report.md` with
//! Tables 1 and 2 beside the paper's own numbers, the figures, the settings and the timings.

mod writeup;

use super::{fields, plots};
use crate::checkpoint;
use crate::config::{Config, Overrides, Preset};
use crate::control::policy::DgmPolicy;
use crate::control::{
    evaluate::evaluate, protocol::Protocol, score::Evaluation, states_csv::read_initial_states,
};
use crate::fsutil::{OutputDir, write_atomic};
use crate::model::disturbance::{Disturbance, DisturbanceName};
use crate::model::vehicle::Dynamics;
use crate::train::RunDir;
use crate::train::observers::LossCurve;
use crate::{Error, Result};
use plots::TrajectorySet;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;
use writeup::write_report;

/// Options of [`reproduce`] (the `reproduce` subcommand's arguments).
#[derive(Debug, Clone)]
pub struct ReproduceOptions {
    /// Recipe for training.
    pub preset: Preset,
    /// Use the authors' networks (`authors_dgm_{field}.safetensors`) from this directory
    /// instead of training.
    pub authors: Option<PathBuf>,
    /// Initial states (default: the `initial_states.csv` beside --authors' networks, else the
    /// paper's 100 reference states, compiled in).
    pub initial_states: Option<PathBuf>,
    /// Seed of the training runs.
    pub seed: u64,
    /// TOML file laid over the preset for every disturbance (its [disturbance] is ignored).
    pub config: Option<PathBuf>,
    /// Compute the true optimum of both problems and the gaps to it.
    pub optimal: bool,
    /// Where the report goes, whether it may replace an earlier one, progress bars.
    pub output: OutputDir,
}

struct Entry {
    name: DisturbanceName,
    evaluation: Evaluation,
    /// Other networks on the same states against the same optimum (when ours were trained
    /// here): the authors', and the shipped networks of the other presets; with their labels.
    beside: Vec<(String, Evaluation)>,
    /// Mean reach time of the surrogate-optimal trajectories (with the optimum).
    surrogate_reach: Option<f64>,
    train_seconds: Option<f64>,
    eval_seconds: f64,
    optimal_seconds: Option<f64>,
    config: Option<Config>,
    losses: Option<LossCurve>,
    figures: Vec<PathBuf>,
}

/// Runs the study and writes `out/report.md`, `out/results.json` and the figures; returns the
/// report's path.
pub fn reproduce(opts: &ReproduceOptions) -> Result<PathBuf> {
    let out = &opts.output.dir;
    let report = out.join("report.md");
    opts.output.prepare(&report, "a report")?;
    let (states, states_origin) = match (&opts.initial_states, &opts.authors) {
        (Some(p), _) => (read_initial_states(p)?, p.display().to_string()),
        (None, Some(dir)) if dir.join("initial_states.csv").exists() => {
            let p = dir.join("initial_states.csv");
            (read_initial_states(&p)?, p.display().to_string())
        }
        (None, _) => (
            crate::reference::initial_states(),
            crate::reference::INITIAL_STATES_ORIGIN.to_string(),
        ),
    };
    let figdir = out.join("figures");
    let mut entries = Vec::new();
    let per_field: &[&'static str] = if opts.authors.is_some() {
        &["evaluation"]
    } else {
        &["training", "evaluation"]
    };
    let mut stages = crate::progress::Stages::new(
        opts.output.progress,
        DisturbanceName::PAPER
            .iter()
            .flat_map(|_| per_field.iter().copied())
            .collect(),
    );
    for name in DisturbanceName::PAPER {
        let (net, config, losses, train_seconds) = match &opts.authors {
            Some(dir) => {
                let p = dir.join(format!("authors_dgm_{name}.safetensors"));
                (checkpoint::load(&p)?.net, None, None, None)
            }
            None => {
                let cfg = Config::assemble(
                    &Config::preset(opts.preset, name),
                    opts.config.as_deref(),
                    Overrides {
                        seed: Some(opts.seed),
                        disturbance: Some(Disturbance::preset(name)),
                        ..Overrides::default()
                    },
                )?;
                let run = RunDir {
                    dir: out.join(format!("train_{name}")),
                };
                stages.next(&format!(
                    "training {name} ({} preset, seed {})",
                    opts.preset.as_str(),
                    opts.seed
                ));
                let result = crate::train::reuse_or_train(&cfg, &run.dir, opts.output.progress)?;
                // The trained model also goes to OUT/models/{preset}_{name}.safetensors, named
                // as the shipped ones (its metadata carries the whole configuration, seed and
                // training time).
                let models = out.join("models");
                std::fs::create_dir_all(&models).map_err(|e| Error::io(&models, e))?;
                let bytes = std::fs::read(run.model()).map_err(|e| Error::io(run.model(), e))?;
                write_atomic(&out.join(opts.preset.shipped_model(name)), &bytes)?;
                let net = checkpoint::load(&run.model())?.net;
                let curve = crate::train::observers::read_losses(
                    &run.losses(),
                    &format!("{name}: training losses"),
                )?;
                (
                    net,
                    Some(cfg.into_inner()),
                    Some(curve),
                    Some(result.seconds),
                )
            }
        };
        let dynamics = config.as_ref().map_or_else(
            || Dynamics::new(Disturbance::preset(name)),
            |c| c.dynamics(),
        );
        let policy = match &config {
            Some(c) => DgmPolicy::trained(net, "DGM", c),
            None => DgmPolicy::new(net, "DGM"),
        };
        stages.next(&format!(
            "evaluating {name}{}",
            if opts.optimal { " and its optimum" } else { "" }
        ));
        let te = Instant::now();
        let protocol = config
            .as_ref()
            .map_or_else(|| Protocol::paper(dynamics.clone()), Protocol::of);
        let mut run = evaluate(&states, &protocol, &policy);
        let eval_seconds = te.elapsed().as_secs_f64();
        // Beside networks trained here: the authors' network for the same field and, for the
        // same problem, the shipped networks of the other presets, on the same states.
        let mut beside_policies = Vec::new();
        if opts.authors.is_none() {
            if let Some(net) = crate::reference::authors_network(name).transpose()? {
                beside_policies.push(DgmPolicy::new(net, "authors' DGM"));
            }
            for n in crate::shipped::networks(name)? {
                // Only on the problem it was trained for (a --config may change it).
                if n.preset != opts.preset && Protocol::of(&n.config) == protocol {
                    let label = format!("shipped {}", n.preset.as_str());
                    beside_policies.push(DgmPolicy::trained(n.net, label, &n.config));
                }
            }
        }
        let beside_runs: Vec<_> = beside_policies
            .iter()
            .map(|p| evaluate(&states, &protocol, p))
            .collect();
        let mut beside: Vec<(String, Evaluation)> = (beside_policies.iter())
            .zip(&beside_runs)
            .map(|(p, r)| (p.label.clone(), r.evaluation.clone()))
            .collect();
        let to = Instant::now();
        let mut optimal_trajectories = Vec::new();
        let mut optimal_seconds = None;
        let mut surrogate_reach = None;
        if opts.optimal {
            let more: Vec<&[crate::control::simulate::Trajectory]> =
                beside_runs.iter().map(|r| &r.policy[..]).collect();
            let (ev, per_state) = crate::control::optimal::add_optimum(
                &run,
                &states,
                &protocol,
                &more,
                opts.output.progress,
            );
            let n = per_state.len().max(1) as f64;
            surrogate_reach = Some(
                per_state
                    .iter()
                    .map(|o| o.surrogate_reach_time)
                    .sum::<f64>()
                    / n,
            );
            for (_, b) in beside.iter_mut() {
                b.surrogate = (b.surrogate.clone())
                    .with_optimal(ev.surrogate.J_optimal.clone().unwrap_or_default());
                b.original = (b.original.clone())
                    .with_optimal(ev.original.J_optimal.clone().unwrap_or_default());
            }
            run.evaluation = ev;
            optimal_trajectories =
                crate::control::optimal::surrogate_trajectories(&per_state, &states, &protocol);
            optimal_seconds = Some(to.elapsed().as_secs_f64());
        }
        let mut figures = Vec::new();
        let scene = plots::Scene::paper(10.0);
        // The paper's horizon, T = 10 s.
        let named = Some(name.as_str());
        for maps in fields::network_maps(&policy, &scene, 10.0, false, named, &figdir)? {
            figures.extend(maps);
        }
        let k = states.len().min(8);
        let sets = TrajectorySet::comparison(&run.policy, &run.baseline, &optimal_trajectories, k);
        figures.extend(plots::trajectory_figure(
            &dynamics.disturbance,
            &sets,
            &scene,
            &format!("Trajectories, {name} (first {k} initial states)"),
            &figdir.join(format!("trajectories_{name}")),
        )?);
        figures.extend(plots::histogram_figure(
            &[
                (
                    format!("{name}: surrogate cost"),
                    run.evaluation.surrogate.differences(),
                ),
                (
                    format!("{name}: reach time (s)"),
                    run.evaluation.original.differences(),
                ),
            ],
            &figdir.join(format!("differences_{name}")),
        )?);
        entries.push(Entry {
            name,
            evaluation: run.evaluation,
            beside,
            surrogate_reach,
            train_seconds,
            eval_seconds,
            optimal_seconds,
            config,
            losses,
            figures,
        });
    }
    stages.end();
    let curves: Vec<LossCurve> = entries.iter().filter_map(|e| e.losses.clone()).collect();
    let loss_fig = if curves.is_empty() {
        None
    } else {
        Some(plots::losses_figure(&curves, &figdir.join("losses"))?)
    };
    let results: BTreeMap<String, &Evaluation> = entries
        .iter()
        .map(|e| (e.name.as_str().to_string(), &e.evaluation))
        .collect();
    let json = serde_json::to_string_pretty(&results)
        .map_err(|e| Error::invalid("results", e.to_string()))?;
    write_atomic(&out.join("results.json"), json.as_bytes())?;
    let report = write_report(opts, &entries, &states_origin, loss_fig.as_ref(), out)?;
    Ok(report)
}
