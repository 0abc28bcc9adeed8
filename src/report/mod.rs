//! `reproduce`: the paper's whole study from one command, written up as `report.md` with
//! Tables 1 and 2 beside the paper's own numbers, the figures, the settings and the timings;
//! [`study`]: the same for any one problem.

pub mod fields;
pub mod plots;
pub mod study;

use crate::checkpoint;
use crate::config::{Config, Overrides, Preset};
use crate::control::policy::DgmPolicy;
use crate::control::{
    evaluate::evaluate, protocol::Protocol, score::Evaluation, states_csv::read_initial_states,
};
use crate::fsutil::write_atomic;
use crate::model::disturbance::{Disturbance, DisturbanceName};
use crate::model::vehicle::Dynamics;
use crate::train::observers::LossCurve;
use crate::train::{RunDir, RunOptions, extend_dir, train_to_dir};
use crate::{Error, Result};
use plots::TrajectorySet;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The paper's published Tables 1 and 2 (Parras et al. 2021, Section 4.3–4.4), per disturbance:
/// `[mean J DGM, mean J baseline, e, improvement proportion]`, surrogate then original.
pub const PAPER_TABLES: [(DisturbanceName, [f64; 4], [f64; 4]); 3] = [
    (
        DisturbanceName::Swirl,
        [5.26, 6.97, -1.70, 0.84],
        [5.45, 7.68, -2.25, 0.87],
    ),
    (
        DisturbanceName::Current,
        [4.26, 4.64, -0.38, 0.81],
        [4.75, 5.55, -0.80, 0.87],
    ),
    (
        DisturbanceName::Constant,
        [5.12, 6.95, -1.83, 0.83],
        [5.63, 7.81, -2.17, 0.87],
    ),
];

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
    /// Output directory.
    pub out: PathBuf,
    /// No progress bars.
    pub quiet: bool,
    /// Compute the true optimum of both problems and the gaps to it.
    pub optimal: bool,
    /// Replace an earlier report in `out`.
    pub force: bool,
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
    let out = &opts.out;
    let report = out.join("report.md");
    if !opts.force && report.exists() {
        return Err(Error::invalid(
            "--out",
            format!(
                "{} already holds a report ({}); give --force to replace it, or another --out",
                out.display(),
                report.display()
            ),
        ));
    }
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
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
                let options = RunOptions {
                    progress: !opts.quiet,
                    force: false,
                    interrupt: None,
                };
                if !opts.quiet {
                    eprintln!(
                        "training {name} ({} preset, seed {})",
                        opts.preset.as_str(),
                        opts.seed
                    );
                }
                // Reuse or continue an earlier run of the same configuration, or one that is
                // its beginning (an earlier, shorter schedule); replace others.
                let result = if let Some(r) = extend_dir(&run.dir, &cfg, options.clone())? {
                    r
                } else {
                    train_to_dir(
                        &cfg,
                        &run.dir,
                        RunOptions {
                            force: true,
                            ..options
                        },
                    )?
                };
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
            if !opts.quiet {
                eprintln!("optimum for {name}");
            }
            let more: Vec<&[crate::control::simulate::Trajectory]> =
                beside_runs.iter().map(|r| &r.policy[..]).collect();
            let (ev, per_state) =
                crate::control::optimal::add_optimum(&run, &states, &protocol, &more, !opts.quiet);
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
        let times = [1e-10, 2.5, 5.0, 7.5];
        let scene = plots::Scene::paper(10.0);
        figures.extend(plots::value_figure(
            &fields::value_grid(&policy, &times, &scene),
            &scene,
            &format!("Value function V(t, x, y, 0, 0), {name}"),
            &figdir.join(format!("value_{name}")),
        )?);
        let ctimes: Vec<f64> = (0..=10).map(|k| k as f64 * 0.99 + 1e-10).collect();
        figures.extend(plots::control_figure(
            &fields::control_field(&policy, &ctimes, &scene),
            &scene,
            &format!("DGM control at v = 0, {name}"),
            &figdir.join(format!("control_{name}")),
        )?);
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

/// Ours, the other networks (the authors', the other presets' shipped ones), the baseline and
/// the optimum side by side (both problems).
fn write_beside_others(r: &mut String, entries: &[Entry], preset: Preset) {
    if entries.iter().all(|e| e.beside.is_empty()) {
        return;
    }
    let _ = writeln!(
        r,
        "\n## Beside the other networks and the optimum (same states, same protocol)\n"
    );
    let _ = writeln!(
        r,
        "| Disturbance | problem | network | mean J | above optimal | gap closed |\n|---|---|---|---|---|---|"
    );
    let pct = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{:.1}%", 100.0 * v));
    let ours = format!("ours ({})", preset.as_str());
    for e in entries {
        if e.beside.is_empty() {
            continue;
        }
        for (label, part) in [
            (
                "surrogate",
                (|v: &Evaluation| &v.surrogate) as fn(&Evaluation) -> &_,
            ),
            ("reach time", |v: &Evaluation| &v.original),
        ] {
            let mine = part(&e.evaluation);
            let rows = std::iter::once((ours.as_str(), mine))
                .chain(e.beside.iter().map(|(n, v)| (n.as_str(), part(v))));
            for (network, c) in rows {
                let _ = writeln!(
                    r,
                    "| {} | {label} | {network} | {:.3} | {} | {} |",
                    e.name,
                    c.mean_J_dgm,
                    pct(c.relative_gap_dgm),
                    pct(c.gap_closed_dgm),
                );
            }
            let above = mine
                .mean_J_optimal
                .map(|o| (mine.mean_J_baseline - o) / o.abs().max(1e-12));
            let _ = writeln!(
                r,
                "| {} | {label} | baseline | {:.3} | {} | 0.0% |",
                e.name,
                mine.mean_J_baseline,
                pct(above),
            );
            if let Some(o) = mine.mean_J_optimal {
                let _ = writeln!(
                    r,
                    "| {} | {label} | optimum | {o:.3} | 0.0% | 100.0% |",
                    e.name
                );
            }
        }
    }
    let _ = writeln!(
        r,
        "\nThe authors' networks are those of the reference directory, the shipped ones those of `models/` (compiled in); the optimum used every network's closed-loop controls as warm starts. \"above optimal\": the mean cost's excess over the optimum's, relative to it; \"gap closed\": the share of the baseline's mean-cost gap to the optimum that the network closes."
    );
}

fn rel(p: &Path, base: &Path) -> String {
    p.strip_prefix(base).unwrap_or(p).display().to_string()
}

fn write_report(
    opts: &ReproduceOptions,
    entries: &[Entry],
    states_origin: &str,
    loss_fig: Option<&[PathBuf; 2]>,
    out: &Path,
) -> Result<PathBuf> {
    let mut r = String::new();
    let source = match &opts.authors {
        Some(d) => format!("the authors' trained networks from `{}`", d.display()),
        None => format!(
            "networks trained here with the `{}` preset, seed {}",
            opts.preset.as_str(),
            opts.seed
        ),
    };
    let _ = writeln!(
        r,
        "# Reproduction of Parras et al. (2021), Tables 1–2 and Figures 2–5\n"
    );
    let _ = writeln!(
        r,
        "Networks: {source}. Initial states: {states_origin} ({} states).",
        entries
            .first()
            .map_or(0, |e| e.evaluation.surrogate.J_dgm.len())
    );
    let changes: Vec<String> = entries
        .iter()
        .filter_map(|e| {
            let c = e.config.as_ref()?.training_cost_change()?;
            Some(format!("{}: {c}", e.name))
        })
        .collect();
    if !changes.is_empty() {
        let _ = writeln!(
            r,
            "Training objective (changed from the authors' `tanh(d - 0.5)`, for a closer approach to the minimum time): {}. Every score below uses the authors' cost and reach time.\n",
            changes.join("; ")
        );
    }
    let _ = writeln!(
        r,
        "Evaluation: the authors' protocol (Euler dt = 0.01 s, kf = 0.5, 1000 steps from t = 1e-10, surrogate cost tanh(d - 0.5) by Simpson's rule, reach time of d < 0.5 m, 9.99 s when never reached).\n"
    );
    let _ = writeln!(r, "## Verdict\n");
    for e in entries {
        let (s, o) = (&e.evaluation.surrogate, &e.evaluation.original);
        let beat = |c: &crate::control::score::Comparison| c.e < 0.0;
        let _ = writeln!(
            r,
            "- **{}**: DGM {} the baseline on the surrogate cost (e = {:+.3}, improvement proportion {:.2}) and {} it on the reach time (e = {:+.3} s, proportion {:.2}).",
            e.name,
            if beat(s) { "beats" } else { "does NOT beat" },
            s.e,
            s.improvement_proportion,
            if beat(o) { "beats" } else { "does NOT beat" },
            o.e,
            o.improvement_proportion
        );
    }
    for (title, pick, idx) in [
        (
            "Table 1: surrogate problem (ours, paper in parentheses)",
            0usize,
            1usize,
        ),
        (
            "Table 2: original minimum-time problem (ours, paper in parentheses)",
            1,
            2,
        ),
    ] {
        let _ = writeln!(r, "\n## {title}\n");
        let _ = writeln!(
            r,
            "| Disturbance | {} |",
            entries
                .iter()
                .map(|e| e.name.as_str())
                .collect::<Vec<_>>()
                .join(" | ")
        );
        let _ = writeln!(r, "|---|{}", "---|".repeat(entries.len()));
        let rows = [
            "Average J DGM",
            "Average J baseline",
            "e",
            "Improvement proportion",
        ];
        type Getter = fn(&crate::control::score::Comparison) -> Option<f64>;
        let optimal_rows: [(&str, Getter); 4] = [
            ("Average J optimal", |c| c.mean_J_optimal),
            ("DGM above optimal", |c| c.relative_gap_dgm),
            ("baseline above optimal", |c| c.relative_gap_baseline),
            ("share of the baseline's gap DGM closes", |c| {
                c.gap_closed_dgm
            }),
        ];
        for (k, row) in rows.iter().enumerate() {
            let cells: Vec<String> = entries
                .iter()
                .map(|e| {
                    let c = if pick == 0 {
                        &e.evaluation.surrogate
                    } else {
                        &e.evaluation.original
                    };
                    let ours = [
                        c.mean_J_dgm,
                        c.mean_J_baseline,
                        c.e,
                        c.improvement_proportion,
                    ][k];
                    let paper = PAPER_TABLES
                        .iter()
                        .find(|p| p.0 == e.name)
                        .map(|p| if idx == 1 { p.1[k] } else { p.2[k] });
                    match paper {
                        Some(p) => format!("{ours:.2} ({p:.2})"),
                        None => format!("{ours:.2}"),
                    }
                })
                .collect();
            let _ = writeln!(r, "| {row} | {} |", cells.join(" | "));
        }
        for (k, (row, get)) in optimal_rows.iter().enumerate() {
            let cells: Vec<String> = entries
                .iter()
                .filter_map(|e| {
                    get(if pick == 0 {
                        &e.evaluation.surrogate
                    } else {
                        &e.evaluation.original
                    })
                })
                .map(|v| {
                    if k == 0 {
                        format!("{v:.2}")
                    } else {
                        format!("{:.1}%", 100.0 * v)
                    }
                })
                .collect();
            if cells.len() == entries.len() {
                let _ = writeln!(r, "| {row} | {} |", cells.join(" | "));
            }
        }
        if pick == 1 && entries.iter().all(|e| e.surrogate_reach.is_some()) {
            let cells: Vec<String> = entries
                .iter()
                .map(|e| {
                    let t = e.surrogate_reach.unwrap_or(f64::NAN);
                    let m = e.evaluation.original.mean_J_optimal.unwrap_or(f64::NAN);
                    format!("{t:.3} (+{:.1}%)", 100.0 * (t / m - 1.0))
                })
                .collect();
            let _ = writeln!(
                r,
                "| Average reach time of the surrogate-optimal controls | {} |",
                cells.join(" | ")
            );
        }
        let missed: Vec<String> = entries
            .iter()
            .filter_map(|e| {
                let c = if pick == 0 {
                    &e.evaluation.surrogate
                } else {
                    &e.evaluation.original
                };
                c.lower_bound_violations
                    .as_ref()
                    .filter(|v| !v.is_empty())
                    .map(|v| format!("{}: states {v:?}", e.name))
            })
            .collect();
        if !missed.is_empty() {
            let _ = writeln!(
                r,
                "\n**The optimiser missed the optimum** (a policy did better) at {}.",
                missed.join("; ")
            );
        }
    }
    if entries
        .iter()
        .any(|e| e.evaluation.surrogate.mean_J_optimal.is_some())
    {
        let _ = writeln!(
            r,
            "\nThe optimum is computed per state by direct optimisation over all 1000 controls (exact adjoint gradients, L-BFGS, starts from the DGM, baseline and straight-line controls): `auv-dgm optimal`."
        );
    }
    write_beside_others(&mut r, entries, opts.preset);
    let _ = writeln!(r, "\n## Timings\n");
    let _ = writeln!(
        r,
        "| Disturbance | training (s) | evaluation (s) | optimum (s) |\n|---|---|---|---|"
    );
    for e in entries {
        let _ = writeln!(
            r,
            "| {} | {} | {:.1} | {} |",
            e.name,
            e.train_seconds
                .map_or("— (loaded)".into(), |s| format!("{s:.1}")),
            e.eval_seconds,
            e.optimal_seconds.map_or("—".into(), |s| format!("{s:.1}"))
        );
    }
    let _ = writeln!(r, "\nMachine: {} threads.", rayon::current_num_threads());
    let _ = writeln!(r, "\n## Figures\n");
    if let Some(f) = loss_fig {
        let _ = writeln!(
            r,
            "Figure 2 (training losses): ![losses]({})\n",
            rel(&f[0], out)
        );
    }
    for e in entries {
        let _ = writeln!(r, "### {}\n", e.name);
        for f in e
            .figures
            .iter()
            .filter(|p| p.extension().is_some_and(|x| x == "png"))
        {
            let _ = writeln!(
                r,
                "![{}]({})\n",
                f.file_stem().unwrap_or_default().to_string_lossy(),
                rel(f, out)
            );
        }
    }
    let _ = writeln!(
        r,
        "All figures are also in SVG beside the PNG files. Per-state costs: `results.json` (the shape of `authors_results.json`).\n"
    );
    let _ = writeln!(r, "## Settings and seeds\n");
    for e in entries {
        match &e.config {
            Some(c) => {
                let _ = writeln!(r, "### {}\n\n```toml\n{}```\n", e.name, c.to_toml());
            }
            None => {
                let _ = writeln!(
                    r,
                    "### {}\n\nThe authors' network (their settings: `reference/README.md`).\n",
                    e.name
                );
            }
        }
    }
    let path = out.join("report.md");
    write_atomic(&path, r.as_bytes())?;
    Ok(path)
}
