//! The write-up of `study`: the problem, the results against the baseline and the optimum,
//! the figures, the timings and the settings, as Markdown.

use super::{StudyController, StudyOptions};
use crate::config::Config;
use crate::control::{protocol::Protocol, score::EvaluationRun};
use crate::model::obstacle::{LandTreatment, Obstacle};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

pub(super) struct Report<'a> {
    pub(super) opts: &'a StudyOptions,
    pub(super) config: &'a Config,
    pub(super) protocol: &'a Protocol,
    pub(super) run: &'a EvaluationRun,
    pub(super) model: &'a Path,
    pub(super) states: usize,
    pub(super) outside: Option<String>,
    pub(super) surrogate_reach: Option<f64>,
    /// Training, evaluation, optimum (s).
    pub(super) seconds: [Option<f64>; 3],
    pub(super) figures: &'a [(String, PathBuf)],
    /// The configuration as TOML (from a mission: each value the file did not set marked
    /// with where it came from, [`Config::explain`]).
    pub(super) settings: String,
    /// Sailed in a truth: what scored and the forecast's routes there.
    pub(super) truth: Option<&'a crate::control::truth::TruthResults>,
    /// The trajectories in longitude/latitude, when the mission's forecast has a map.
    pub(super) geojson: Option<std::path::PathBuf>,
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
                depth_average,
                shallow,
                ..
            },
            Some(g),
        ) => {
            let (nt, ny, nx) = g.shape();
            let level = match (depth_average, g.depth_index) {
                (Some([a, b]), _) => format!(
                    ", averaged over {a}-{b} m depth (shallower water: {})",
                    match shallow {
                        crate::model::gridded::Shallow::Obstacle => "an obstacle",
                        crate::model::gridded::Shallow::Surface => "its own mean",
                    }
                ),
                (None, Some(k)) => format!(", depth level {k}"),
                (None, None) => String::new(),
            };
            format!(
                "water velocity `{}`/`{}` of `{}` (t = 0 at {start_time}; {nt} times, {ny} x {nx} cells{}; data checksum {}), {}",
                g.variables[0],
                g.variables[1],
                file.display(),
                level,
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
    pub(super) fn markdown(&self) -> String {
        let (c, p, ev) = (self.config, self.protocol, &self.run.evaluation);
        let sc = c.scales();
        let mut r = String::new();
        let _ = writeln!(
            r,
            "# Study: DGM controller against the baseline and the optimum\n"
        );
        let source = match &self.opts.controller {
            StudyController::Train(recipe) => format!(
                "trained here: the `{}` preset with `{}` laid over it, seed {}; model `{}`",
                recipe.preset.as_str(),
                (recipe.config.as_deref()).map_or("-".into(), |f| f.display().to_string()),
                c.seed,
                self.model.display()
            ),
            StudyController::Model(_) => format!(
                "`{}` (its own problem), seed {}",
                self.model.display(),
                c.seed
            ),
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
        if let Some(t) = self.truth {
            let _ = writeln!(
                r,
                "**Sailed in the truth** `{}` (checksum {}): the controller keeps its forecast; the vehicle, its groundings, the baseline, the optimum and the figures are the truth's.\n",
                t.scored_in
                    .file
                    .as_deref()
                    .map_or("-".into(), |f| f.display().to_string()),
                t.scored_in.checksum.as_deref().unwrap_or("-")
            );
            for line in t.findings() {
                let _ = writeln!(r, "- {line}");
            }
            let _ = writeln!(r);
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
        if c.controller.tracks() {
            let _ = writeln!(
                r,
                "| control law | tracking: the value is the kinematic vehicle's at the still-water speed {} m/s, and the thrust tracks the velocity its heading asks for, u = a e(θk) + kf (w + {} e(θk) - v) |",
                p.dynamics.still_water_speed(),
                p.dynamics.still_water_speed()
            );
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
        // One row: the DGM's cell, the baseline's and (when computed) the optimum's.
        let row = |name: &str, dgm: String, baseline: String, optimal: Option<String>| {
            let optimal = optimal.map_or(String::new(), |o| format!(" {o} |"));
            format!("| {name} | {dgm} | {baseline} |{optimal}")
        };
        let has_optimum = ev.surrogate.mean_J_optimal.is_some();
        let (optimum, rule) = if has_optimum {
            (" optimum |", "---|")
        } else {
            ("", "")
        };
        let _ = writeln!(r, "| | DGM | baseline |{optimum}\n|---|---|---|{rule}");
        for (name, cmp, unit) in [
            ("mean surrogate cost (Table 1)", &ev.surrogate, ""),
            ("mean reach time (Table 2)", &ev.original, " s"),
        ] {
            let cell = |v: f64| format!("{v:.4}{unit}");
            let line = row(
                name,
                cell(cmp.mean_J_dgm),
                cell(cmp.mean_J_baseline),
                cmp.mean_J_optimal.map(cell),
            );
            let _ = writeln!(r, "{line}");
        }
        let line = row(
            "collisions",
            col.dgm.to_string(),
            col.baseline.to_string(),
            col.optimal.map(|n| format!("{n} (unavoidable)")),
        );
        let _ = writeln!(r, "{line}");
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
            let rel = png.strip_prefix(&self.opts.output.dir).unwrap_or(png);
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
        let geo = if self.geojson.is_some() {
            ", `trajectories.geojson` (every trajectory in longitude/latitude, for a map), `waypoints.csv` (the DGM's waypoints of each start every 600 s: start, time, lon, lat, heading, distance to go)"
        } else {
            ""
        };
        let _ = writeln!(
            r,
            "\nFiles: `results.json` (both comparisons with per-state costs, collisions), `per_state.csv`{geo}.\n"
        );
        let _ = writeln!(r, "## Settings\n\n```toml\n{}```", self.settings);
        r
    }
}
