//! Evaluation as in the paper's Section 4 and the authors' code (`reference/README.md`):
//! closed-loop costs of a policy and of the baseline on many initial states, on the surrogate
//! problem (Table 1) and on the original minimum-time problem (Table 2).

use crate::control::policy::{Baseline, Policy};
use crate::control::simulate::{TimeGrid, Trajectory, rollout};
use crate::model::obstacle::{Obstacle, Point, containing};
use crate::model::problem::{MinimumTimeProblem, RunningCost};
use crate::model::vehicle::{Dynamics, State, distance_to};
use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Weights `w` of composite Simpson's rule on possibly uneven nodes `x` (as
/// `scipy.integrate.simpson`), so that the integral of samples `y` is `sum_k w_k y_k`: each pair
/// of intervals `h0, h1` contributes `(h0 + h1)/6 [(2 - h1/h0) y0 + (h0 + h1)^2/(h0 h1) y1 +
/// (2 - h0/h1) y2]`; an odd last interval is integrated with the parabola through the last three
/// nodes.
pub fn simpson_weights(x: &[f64]) -> Vec<f64> {
    let n = x.len();
    let mut w = vec![0.0; n];
    if n < 2 {
        return w;
    }
    if n == 2 {
        w[0] = 0.5 * (x[1] - x[0]);
        w[1] = w[0];
        return w;
    }
    let intervals = n - 1;
    let even_end = if intervals.is_multiple_of(2) {
        n - 1
    } else {
        n - 2
    };
    let mut i = 0;
    while i + 2 <= even_end {
        let (h0, h1) = (x[i + 1] - x[i], x[i + 2] - x[i + 1]);
        let hs = h0 + h1;
        w[i] += hs / 6.0 * (2.0 - h1 / h0);
        w[i + 1] += hs / 6.0 * hs * hs / (h0 * h1);
        w[i + 2] += hs / 6.0 * (2.0 - h0 / h1);
        i += 2;
    }
    if !intervals.is_multiple_of(2) {
        let (h0, h1) = (x[n - 2] - x[n - 3], x[n - 1] - x[n - 2]);
        w[n - 1] += (2.0 * h1 * h1 + 3.0 * h0 * h1) / (6.0 * (h0 + h1));
        w[n - 2] += (h1 * h1 + 3.0 * h0 * h1) / (6.0 * h0);
        w[n - 3] -= h1 * h1 * h1 / (6.0 * h0 * (h0 + h1));
    }
    w
}

/// Composite Simpson's rule: `sum_k w_k y_k` with [`simpson_weights`].
pub fn simpson(y: &[f64], x: &[f64]) -> f64 {
    assert_eq!(y.len(), x.len(), "simpson: y and x differ in length");
    simpson_weights(x).iter().zip(y).map(|(w, v)| w * v).sum()
}

/// Surrogate cost of a trajectory (Table 1): `L` (distance to `target`) at the initial state
/// and after each step, integrated with Simpson's rule over the grid's nodes. After a collision
/// (from the node after the point of contact on) `L` counts its supremum `1 + b` (`1` for the
/// evaluation's cost): a vehicle stopped on an obstacle is scored as one that never arrives.
pub fn surrogate_cost(
    trajectory: &Trajectory,
    cost: &RunningCost,
    target: Point,
    grid: &TimeGrid,
) -> f64 {
    let stop = trajectory.contact_index().unwrap_or(usize::MAX);
    let y: Vec<f64> = (trajectory.states.iter().enumerate())
        .map(|(k, s)| {
            if k > stop {
                cost.supremum()
            } else {
                cost.at(s, target)
            }
        })
        .collect();
    simpson(&y, &grid.nodes())
}

/// Reach time (Table 2): the start time `t_k` of the first step after which `d < radius`
/// (`d` the distance to `target`); `t_{steps-1}` (9.99 for the authors' grid) when that never
/// happens, a collision first included (the vehicle then rests on the obstacle, outside the
/// target disc).
pub fn reach_time(trajectory: &Trajectory, target: Point, radius: f64, grid: &TimeGrid) -> f64 {
    let k = trajectory.states[1..]
        .iter()
        .position(|s| distance_to(s, target) < radius)
        .unwrap_or(grid.steps - 1);
    grid.step_time(k)
}

/// How many trajectories of each policy hit an obstacle, and which.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Collisions {
    /// Collisions of the DGM policy.
    pub dgm: usize,
    /// Collisions of the baseline.
    pub baseline: usize,
    /// The states (indices in input order) whose DGM trajectory collided.
    #[serde(default)]
    pub dgm_states: Vec<usize>,
    /// The states whose baseline trajectory collided.
    #[serde(default)]
    pub baseline_states: Vec<usize>,
    /// With the optimum: how many of its surrogate-optimal trajectories collide (states from
    /// which the optimiser finds no way around: unavoidable collisions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub optimal: Option<usize>,
    /// Those states.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub optimal_states: Option<Vec<usize>>,
}

impl Collisions {
    /// The DGM collisions from states where the optimum avoids the obstacles (all of them
    /// without the optimum).
    pub fn avoidable_dgm(&self) -> usize {
        match &self.optimal_states {
            Some(u) => self.dgm_states.iter().filter(|i| !u.contains(i)).count(),
            None => self.dgm,
        }
    }
}

impl Collisions {
    /// Counts the collided trajectories of both policies.
    pub fn of(dgm: &[Trajectory], baseline: &[Trajectory]) -> Self {
        let which = |t: &[Trajectory]| -> Vec<usize> {
            (0..t.len()).filter(|&i| t[i].collision.is_some()).collect()
        };
        let (d, b) = (which(dgm), which(baseline));
        Collisions {
            dgm: d.len(),
            baseline: b.len(),
            dgm_states: d,
            baseline_states: b,
            optimal: None,
            optimal_states: None,
        }
    }
}

/// One table column: a policy against the baseline on one problem. Field names are those of
/// `authors_results.json`.
#[allow(non_snake_case)]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    /// Mean cost of the DGM policy.
    pub mean_J_dgm: f64,
    /// Mean cost of the baseline.
    pub mean_J_baseline: f64,
    /// `e`: mean over states of `J_dgm - J_baseline` (eq. 18, averaged).
    pub e: f64,
    /// Share of states with `J_dgm - J_baseline <= 0` (ties count).
    pub improvement_proportion: f64,
    /// Per-state costs of the DGM policy, in input order.
    pub J_dgm: Vec<f64>,
    /// Per-state costs of the baseline.
    pub J_baseline: Vec<f64>,
    /// Mean optimal cost (with `--optimal`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_J_optimal: Option<f64>,
    /// Per-state optimal costs (with `--optimal`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub J_optimal: Option<Vec<f64>>,
    /// `mean J_dgm - mean J_optimal` (with `--optimal`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gap_dgm: Option<f64>,
    /// `gap_dgm / |mean J_optimal|`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relative_gap_dgm: Option<f64>,
    /// `mean J_baseline - mean J_optimal`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gap_baseline: Option<f64>,
    /// `gap_baseline / |mean J_optimal|`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relative_gap_baseline: Option<f64>,
    /// Share of the baseline's gap that DGM closes:
    /// `(mean J_baseline - mean J_dgm) / (mean J_baseline - mean J_optimal)`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gap_closed_dgm: Option<f64>,
    /// States where the optimum is worse than a policy by more than 1e-6 (a missed optimum;
    /// reported, not hidden).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lower_bound_violations: Option<Vec<usize>>,
}

#[allow(non_snake_case)]
impl Comparison {
    /// The statistics of two per-state cost lists.
    pub fn new(J_dgm: Vec<f64>, J_baseline: Vec<f64>) -> Self {
        let n = J_dgm.len().max(1) as f64;
        let mean = |v: &[f64]| v.iter().sum::<f64>() / n;
        let mut c = Comparison {
            mean_J_dgm: mean(&J_dgm),
            mean_J_baseline: mean(&J_baseline),
            e: 0.0,
            improvement_proportion: 0.0,
            J_dgm,
            J_baseline,
            mean_J_optimal: None,
            J_optimal: None,
            gap_dgm: None,
            relative_gap_dgm: None,
            gap_baseline: None,
            relative_gap_baseline: None,
            gap_closed_dgm: None,
            lower_bound_violations: None,
        };
        let diffs = c.differences();
        c.e = mean(&diffs);
        c.improvement_proportion = diffs.iter().filter(|d| **d <= 0.0).count() as f64 / n;
        c
    }

    /// Per-state differences `J_dgm - J_baseline` (eq. 18; negative: DGM better).
    pub fn differences(&self) -> Vec<f64> {
        (self.J_dgm.iter().zip(&self.J_baseline))
            .map(|(a, b)| a - b)
            .collect()
    }

    /// Adds the optimum's statistics.
    pub fn with_optimal(mut self, J_optimal: Vec<f64>) -> Self {
        let n = J_optimal.len().max(1) as f64;
        let mo = J_optimal.iter().sum::<f64>() / n;
        let violations: Vec<usize> = (0..J_optimal.len())
            .filter(|&i| J_optimal[i] > self.J_dgm[i].min(self.J_baseline[i]) + 1e-6)
            .collect();
        self.mean_J_optimal = Some(mo);
        self.gap_dgm = Some(self.mean_J_dgm - mo);
        self.gap_baseline = Some(self.mean_J_baseline - mo);
        self.relative_gap_dgm = Some((self.mean_J_dgm - mo) / mo.abs());
        self.relative_gap_baseline = Some((self.mean_J_baseline - mo) / mo.abs());
        self.gap_closed_dgm =
            Some((self.mean_J_baseline - self.mean_J_dgm) / (self.mean_J_baseline - mo));
        self.lower_bound_violations = Some(violations);
        self.J_optimal = Some(J_optimal);
        self
    }

    /// The `n` states where the DGM policy is furthest above the optimum, largest first: pairs
    /// `(index, J_dgm[i] - J_optimal[i])` with a positive shortfall only; empty without the
    /// optimum. On the reach time one state that misses the target disc by a little can carry
    /// a large share of the mean's gap (the mean gap is `sum of shortfalls / states`).
    pub fn largest_shortfalls(&self, n: usize) -> Vec<(usize, f64)> {
        let Some(opt) = &self.J_optimal else {
            return Vec::new();
        };
        let mut gaps: Vec<(usize, f64)> = self
            .J_dgm
            .iter()
            .zip(opt)
            .map(|(d, o)| d - o)
            .enumerate()
            .filter(|(_, g)| *g > 0.0)
            .collect();
        gaps.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        gaps.truncate(n);
        gaps
    }
}

/// The result of [`evaluate`], shaped like one disturbance entry of `authors_results.json`
/// (with the collisions beside them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// Table 1: the surrogate problem.
    pub surrogate: Comparison,
    /// Table 2: the original minimum-time problem.
    pub original: Comparison,
    /// Trajectories that touched an obstacle (none without obstacles).
    #[serde(default)]
    pub collisions: Collisions,
    /// With the optimum: the optimiser's certificate per state (how far its optimum can be
    /// trusted; [`crate::control::optimal::Certificate`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub certificates: Option<Vec<crate::control::optimal::Certificate>>,
}

/// Closed-loop trajectories of the policy and of the baseline.
#[derive(Debug, Clone)]
pub struct EvaluationRun {
    /// The scores.
    pub evaluation: Evaluation,
    /// Trajectories under the policy.
    pub policy: Vec<Trajectory>,
    /// Trajectories under the baseline.
    pub baseline: Vec<Trajectory>,
}

/// What an evaluation scores: the problem's reach rule and the authors' surrogate cost in the
/// problem's units, `tanh((d - d_th) / L)` with `L` the problem's length scale
/// ([`crate::model::scales::Scales`]) and `d` the distance to the target, whatever cost the
/// network was trained on (so results stay comparable with the paper's tables, where `L = 1 m`,
/// `d_th = 0.5 m`), on the problem's dynamics, obstacles and time grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Protocol {
    /// Vehicle and disturbance.
    pub dynamics: Dynamics,
    /// The target point (m).
    pub target: Point,
    /// Running cost of the score (the authors': `k = 1`, `d_th = 0.5`).
    pub cost: RunningCost,
    /// Target radius of the reach rule (0.5 m).
    pub radius: f64,
    /// Time grid.
    pub grid: TimeGrid,
    /// Regions a trajectory may not touch.
    pub obstacles: Vec<Obstacle>,
}

impl Protocol {
    /// The forecast's land among the obstacles, if any.
    pub fn land(&self) -> Option<&crate::model::gridded::land::LandMap> {
        crate::model::obstacle::land(&self.obstacles)
    }

    /// The authors' protocol for the given dynamics.
    pub fn paper(dynamics: Dynamics) -> Self {
        Protocol {
            dynamics,
            target: [0.0, 0.0],
            cost: RunningCost::default(),
            radius: 0.5,
            grid: TimeGrid::default(),
            obstacles: Vec::new(),
        }
    }

    /// The protocol of a run's problem: its dynamics, target and radius, its time step and
    /// horizon, its obstacles, and the score `tanh((d - d_th) / L)`.
    pub fn of(config: &crate::config::Config) -> Self {
        let p = &config.problem;
        Protocol {
            dynamics: config.dynamics(),
            target: p.target,
            cost: RunningCost {
                gain: 1.0 / config.scales().length,
                threshold: p.distance_threshold,
                blend: 0.0,
            },
            radius: p.target_radius,
            grid: TimeGrid::of(p.horizon, p.time_step),
            obstacles: config.obstacles(),
        }
    }

    /// The problem's length scale `L` (m): the score's cost is `tanh((d - d_th) / L)`.
    pub fn length_scale(&self) -> f64 {
        1.0 / self.cost.gain
    }

    /// The obstacle guard of this problem with look-ahead `lookahead` (s) among its obstacles,
    /// on its grid's time step and horizon; `None` without obstacles or look-ahead
    /// ([`crate::control::guard::ObstacleGuard::new`]).
    pub fn guard(&self, lookahead: f64) -> Option<crate::control::guard::ObstacleGuard> {
        crate::control::guard::ObstacleGuard::new(
            self.dynamics.clone(),
            self.obstacles.clone(),
            self.target,
            lookahead,
            self.grid.dt,
            self.grid.horizon,
        )
    }

    /// The baseline of this problem: accelerate towards its target.
    pub fn baseline(&self) -> Baseline {
        Baseline::towards(self.target)
    }

    /// Closed-loop trajectories of `policy` from every initial state, on this problem's grid,
    /// among its obstacles.
    pub fn rollout(&self, initial: &[State], policy: &dyn Policy) -> Vec<Trajectory> {
        rollout(initial, &self.dynamics, &self.obstacles, policy, &self.grid)
    }

    /// The minimum-time problem scored.
    pub fn minimum_time(&self) -> MinimumTimeProblem {
        MinimumTimeProblem {
            dynamics: self.dynamics.clone(),
            target: self.target,
            radius: self.radius,
        }
    }

    /// Surrogate cost and reach time of one trajectory.
    pub fn score(&self, trajectory: &Trajectory) -> (f64, f64) {
        (
            surrogate_cost(trajectory, &self.cost, self.target, &self.grid),
            reach_time(trajectory, self.target, self.radius, &self.grid),
        )
    }

    /// Surrogate costs and reach times of trajectories.
    pub fn scores(&self, trajectories: &[Trajectory]) -> (Vec<f64>, Vec<f64>) {
        trajectories.iter().map(|t| self.score(t)).unzip()
    }

    /// Refuses initial states inside an obstacle, naming their CSV lines (`lines[i]` is state
    /// `i`'s line in `origin`).
    pub fn check_initial_states(
        &self,
        states: &[State],
        lines: &[usize],
        origin: &Path,
    ) -> Result<()> {
        if self.dynamics.is_kinematic()
            && let Some(i) = states.iter().position(|s| s[2] != 0.0 || s[3] != 0.0)
        {
            return Err(Error::Csv {
                path: origin.to_path_buf(),
                line: lines.get(i).copied().unwrap_or(i + 2),
                message: "the state has a velocity (vx, vy), but the model's vehicle is kinematic: its state is (x, y); give a file with the columns x,y (or vx = vy = 0)".into(),
            });
        }
        let inside: Vec<(usize, usize)> = states
            .iter()
            .enumerate()
            .filter_map(|(i, s)| containing(&self.obstacles, [s[0], s[1]]).map(|o| (i, o)))
            .collect();
        let Some(&(first, _)) = inside.first() else {
            return Ok(());
        };
        let list: Vec<String> = inside
            .iter()
            .take(10)
            .map(|&(i, o)| {
                format!(
                    "line {} (in obstacle {o})",
                    lines.get(i).copied().unwrap_or(i + 2)
                )
            })
            .collect();
        Err(Error::Csv {
            path: origin.to_path_buf(),
            line: lines.get(first).copied().unwrap_or(first + 2),
            message: format!(
                "{} initial state(s) lie inside an obstacle (problem.obstacles): {}{}; remove or move them",
                inside.len(),
                list.join(", "),
                if inside.len() > 10 { ", ..." } else { "" }
            ),
        })
    }
}

/// Evaluates `policy` against the baseline from every initial state.
pub fn evaluate(initial: &[State], protocol: &Protocol, policy: &dyn Policy) -> EvaluationRun {
    let p = protocol.rollout(initial, policy);
    let b = protocol.rollout(initial, &protocol.baseline());
    let (sp, op) = protocol.scores(&p);
    let (sb, ob) = protocol.scores(&b);
    EvaluationRun {
        evaluation: Evaluation {
            surrogate: Comparison::new(sp, sb),
            original: Comparison::new(op, ob),
            collisions: Collisions::of(&p, &b),
            certificates: None,
        },
        policy: p,
        baseline: b,
    }
}

/// The most states a CSV may hold (an evaluation keeps two trajectories of 80 kB per state).
pub const MAX_STATES: usize = 100_000;
/// The largest magnitude of a state's coordinate (m) or velocity (m/s) in a CSV: 10^8 m, more
/// than any projected coordinate on Earth (forecast grids such as NorKyst-800 place their
/// nodes millions of metres from the projection's origin).
pub const MAX_STATE_MAGNITUDE: f64 = 1e8;
/// The largest states CSV read (1 GiB).
pub const MAX_CSV_BYTES: u64 = 1 << 30;

/// Reads initial states from a CSV with a header naming the columns `x,y,vx,vy` (any order;
/// without `vx,vy`, velocities 0: a kinematic vehicle's `x,y`; other columns allowed, each named once; every row as many fields as the header; a leading
/// byte-order mark ignored). Limits: [`MAX_CSV_BYTES`], [`MAX_STATES`],
/// [`MAX_STATE_MAGNITUDE`]. Errors name the file, the line and the column.
pub fn read_initial_states(path: &Path) -> Result<Vec<State>> {
    Ok(read_initial_states_with_lines(path)?.0)
}

/// As [`read_initial_states`], with the line number of each state.
pub fn read_initial_states_with_lines(path: &Path) -> Result<(Vec<State>, Vec<usize>)> {
    let size = std::fs::metadata(path)
        .map_err(|e| Error::io(path, e))?
        .len();
    if size > MAX_CSV_BYTES {
        return Err(Error::Csv {
            path: path.to_path_buf(),
            line: 1,
            message: format!(
                "the file is {size} bytes, more than the {MAX_CSV_BYTES} a states file may have"
            ),
        });
    }
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse_initial_states_with_lines(&text, path)
}

/// As [`read_initial_states`], from text; `origin` names the source in errors.
pub fn parse_initial_states(text: &str, origin: &Path) -> Result<Vec<State>> {
    Ok(parse_initial_states_with_lines(text, origin)?.0)
}

/// As [`parse_initial_states`], with the line number of each state.
pub fn parse_initial_states_with_lines(
    text: &str,
    origin: &Path,
) -> Result<(Vec<State>, Vec<usize>)> {
    let err = |line: usize, message: String| Error::Csv {
        path: origin.to_path_buf(),
        line,
        message,
    };
    // A byte-order mark (as some spreadsheet programs write) is not part of the header.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines
        .next()
        .ok_or_else(|| err(1, "empty file: expected a header `x,y,vx,vy`".into()))?;
    let names: Vec<&str> = header.split(',').map(|s| s.trim()).collect();
    if let Some((k, n)) = names
        .iter()
        .enumerate()
        .find(|(k, n)| names[..*k].contains(n))
    {
        return Err(err(
            1,
            format!(
                "column `{n}` appears twice in the header (fields {} and {})",
                names.iter().position(|m| m == n).unwrap_or(0) + 1,
                k + 1
            ),
        ));
    }
    // Positions are required; the velocity columns come as a pair or not at all (a
    // kinematic vehicle's states, or a dynamic vehicle at rest).
    let position_only = !names.contains(&"vx") && !names.contains(&"vy");
    let wanted: &[&str] = if position_only {
        &["x", "y"]
    } else {
        &["x", "y", "vx", "vy"]
    };
    let mut cols = [0usize; 4];
    for (k, want) in wanted.iter().enumerate() {
        cols[k] = names.iter().position(|n| n == want).ok_or_else(|| {
            err(
                1,
                format!(
                    "missing column `{want}` in header `{header}` (expected columns x,y,vx,vy, or x,y for a kinematic vehicle)"
                ),
            )
        })?;
    }
    let mut states = Vec::new();
    let mut numbers = Vec::new();
    for (i, line) in lines {
        let fields: Vec<&str> = line.split(',').map(|s| s.trim()).collect();
        if states.len() >= MAX_STATES {
            return Err(err(i + 1, format!("more than {MAX_STATES} states")));
        }
        let mut s = [0.0; 4];
        for (k, name) in wanted.iter().enumerate() {
            let raw = fields.get(cols[k]).ok_or_else(|| {
                err(
                    i + 1,
                    format!(
                        "column `{name}` is missing: the row has {} fields",
                        fields.len()
                    ),
                )
            })?;
            let v: f64 = raw
                .parse()
                .map_err(|_| err(i + 1, format!("column `{name}`: `{raw}` is not a number")))?;
            if !(v.is_finite() && v.abs() <= MAX_STATE_MAGNITUDE) {
                return Err(err(
                    i + 1,
                    format!(
                        "column `{name}`: `{raw}` is not a finite number within ±{MAX_STATE_MAGNITUDE:e} (m, m/s)"
                    ),
                ));
            }
            s[k] = v;
        }
        if fields.len() != names.len() {
            return Err(err(
                i + 1,
                format!(
                    "the row has {} fields but the header names {} columns",
                    fields.len(),
                    names.len()
                ),
            ));
        }
        states.push(s);
        numbers.push(i + 1);
    }
    if states.is_empty() {
        return Err(err(2, "no states after the header".into()));
    }
    Ok((states, numbers))
}

/// Indices of states outside a training box (positions in `position`, `[[x_lo, x_hi],
/// [y_lo, y_hi]]`, velocities in `velocity`).
pub fn outside_domain(states: &[State], position: [[f64; 2]; 2], velocity: [f64; 2]) -> Vec<usize> {
    let inside = |v: f64, r: [f64; 2]| v >= r[0] && v <= r[1];
    states
        .iter()
        .enumerate()
        .filter(|(_, s)| {
            !(inside(s[0], position[0])
                && inside(s[1], position[1])
                && inside(s[2], velocity)
                && inside(s[3], velocity))
        })
        .map(|(i, _)| i)
        .collect()
}

/// A warning naming the states (index and CSV line) that lie outside the box the network was
/// trained on (`config`'s sampling box, the authors' when `None`); `None` when all lie inside.
pub fn outside_domain_warning(
    states: &[State],
    config: Option<&crate::config::Config>,
    origin: &str,
) -> Option<String> {
    let s = config.map(|c| c.sampling).unwrap_or_default();
    let pos = s.position_box();
    let out = outside_domain(states, pos, s.velocity);
    if out.is_empty() {
        return None;
    }
    let list: Vec<String> = out
        .iter()
        .take(10)
        .map(|i| format!("#{i} (line {})", i + 2))
        .collect();
    Some(format!(
        "{origin}: {} state(s) lie outside the training domain x in {:?}, y in {:?}, vx,vy in {:?}: {}{}; the network was not trained there",
        out.len(),
        pos[0],
        pos[1],
        s.velocity,
        list.join(", "),
        if out.len() > 10 { ", ..." } else { "" }
    ))
}

/// Positions as CSV (`x,y`, full precision): a kinematic vehicle's initial states.
pub fn positions_csv(states: &[State]) -> String {
    let mut text = String::from("x,y\n");
    for st in states {
        text.push_str(&format!("{:.17},{:.17}\n", st[0], st[1]));
    }
    text
}

/// Initial states as CSV (`x,y,vx,vy`, full precision), as [`read_initial_states`] reads them.
pub fn states_csv(states: &[State]) -> String {
    let mut text = String::from("x,y,vx,vy\n");
    for st in states {
        text.push_str(&format!(
            "{:.17},{:.17},{:.17},{:.17}\n",
            st[0], st[1], st[2], st[3]
        ));
    }
    text
}

impl Evaluation {
    /// What `evaluate` prints: per problem the means, `e` and the improvement proportion and,
    /// with the optimum, the gaps to it and the states that carry most of the excess; second,
    /// warnings (states where a policy beat the optimiser).
    pub fn summary(&self) -> (String, Vec<String>) {
        let mut text = String::new();
        let mut warnings = Vec::new();
        for (name, c) in [
            ("surrogate (Table 1)", &self.surrogate),
            ("original (Table 2)", &self.original),
        ] {
            text.push_str(&format!(
                "{name}: mean J DGM {:.4}, baseline {:.4}, e {:.4}, improvement proportion {:.2}\n",
                c.mean_J_dgm, c.mean_J_baseline, c.e, c.improvement_proportion
            ));
            if let (Some(mo), Some(gd), Some(gb), Some(cl), Some(v)) = (
                c.mean_J_optimal,
                c.relative_gap_dgm,
                c.relative_gap_baseline,
                c.gap_closed_dgm,
                &c.lower_bound_violations,
            ) {
                text.push_str(&format!(
                    "  optimum {mo:.4}: DGM {:+.1}% above it, baseline {:+.1}%, DGM closes {:.0}% of the baseline's gap\n",
                    100.0 * gd,
                    100.0 * gb,
                    100.0 * cl
                ));
                if !v.is_empty() {
                    warnings.push(format!(
                        "{name}: the optimiser missed the optimum at states {v:?} (a policy did better)"
                    ));
                }
                let all = c.largest_shortfalls(usize::MAX);
                let total: f64 = all.iter().map(|g| g.1).sum();
                if total > 0.0 {
                    let list: Vec<String> = all[..all.len().min(3)]
                        .iter()
                        .map(|&(i, g)| format!("{i} (+{g:.3}, {:.0}%)", 100.0 * g / total))
                        .collect();
                    text.push_str(&format!(
                        "  largest shortfalls against the optimum (state, excess, share of all excess): {}\n",
                        list.join(", ")
                    ));
                }
            }
        }
        if let Some(c) = &self.certificates {
            text.push_str(&crate::control::optimal::Certificate::summary(c));
            text.push('\n');
        }
        let c = &self.collisions;
        if c.dgm + c.baseline > 0 {
            let unavoidable = c.optimal.map_or(String::new(), |n| {
                format!(
                    "; the optimum collides from {n} state(s) (unavoidable), DGM from {} where it need not",
                    c.avoidable_dgm()
                )
            });
            text.push_str(&format!(
                "collisions: DGM {}, baseline {}{unavoidable} (a collided trajectory stops there: it counts as never reaching, and pays the running cost's maximum from then on)\n",
                c.dgm, c.baseline
            ));
        }
        (text, warnings)
    }
}

/// Writes per-state results as CSV (`collided_dgm`, `collided_baseline`: 1 where the
/// trajectory touched an obstacle); with the optimum (`evaluate --optimal`) more columns,
/// `J_surrogate_optimal` and `T_reach_optimal`, and the optimiser's certificate
/// (`optimum_gradient_norm`, `optimum_starts`, `optimum_starts_agreeing`, `optimum_spread`,
/// `optimum_closest_one_step_sooner` in m, empty where there is no such check).
pub fn per_state_csv(initial: &[State], evaluation: &Evaluation) -> String {
    let (sur, ori) = (&evaluation.surrogate, &evaluation.original);
    let optimum = sur.J_optimal.as_ref().zip(ori.J_optimal.as_ref());
    let col = &evaluation.collisions;
    let mut out = String::from(
        "index,x,y,vx,vy,J_surrogate_dgm,J_surrogate_baseline,T_reach_dgm,T_reach_baseline,collided_dgm,collided_baseline",
    );
    if optimum.is_some() {
        out.push_str(",J_surrogate_optimal,T_reach_optimal");
    }
    let certificates = evaluation
        .certificates
        .as_ref()
        .filter(|_| optimum.is_some());
    if certificates.is_some() {
        out.push_str(",optimum_gradient_norm,optimum_starts,optimum_starts_agreeing,optimum_spread,optimum_closest_one_step_sooner");
    }
    out.push('\n');
    for (i, s) in initial.iter().enumerate() {
        out.push_str(&format!(
            "{i},{},{},{},{},{:.6},{:.6},{:.2},{:.2}",
            s[0],
            s[1],
            s[2],
            s[3],
            sur.J_dgm[i],
            sur.J_baseline[i],
            ori.J_dgm[i],
            ori.J_baseline[i]
        ));
        out.push_str(&format!(
            ",{},{}",
            u8::from(col.dgm_states.contains(&i)),
            u8::from(col.baseline_states.contains(&i))
        ));
        if let Some((js, jo)) = optimum {
            out.push_str(&format!(",{:.6},{:.2}", js[i], jo[i]));
        }
        if let Some(c) = certificates.and_then(|c| c.get(i)) {
            out.push_str(&format!(
                ",{:.3e},{},{},{:.6},{}",
                c.gradient_norm,
                c.starts,
                c.agreeing,
                c.spread,
                c.closest_one_step_sooner
                    .map_or(String::new(), |d| format!("{d:.4}"))
            ));
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simpson_is_exact_for_quadratics_on_uneven_grids_and_cubics_on_even_ones() {
        // Uneven nodes, even and odd numbers of intervals: int_0^2 (3 x^2 + 1) dx = 10.
        for n in [10, 9] {
            let x: Vec<f64> = (0..=n)
                .map(|i| 2.0 * (i as f64 / n as f64).powf(1.3))
                .collect();
            let y: Vec<f64> = x.iter().map(|v| 3.0 * v * v + 1.0).collect();
            assert!(
                (simpson(&y, &x) - 10.0).abs() < 1e-12,
                "{n}: {}",
                simpson(&y, &x)
            );
        }
        // Even spacing: exact for cubics, int_0^2 (x^3 - x + 1) dx = 4 - 2 + 2 = 4.
        let x: Vec<f64> = (0..=10).map(|i| i as f64 * 0.2).collect();
        let y: Vec<f64> = x.iter().map(|v| v * v * v - v + 1.0).collect();
        assert!((simpson(&y, &x) - 4.0).abs() < 1e-12);
        // The authors' grid: int of 1 over [1e-10, 10] = 10 - 1e-10.
        let g = TimeGrid::default().nodes();
        assert!((simpson(&vec![1.0; g.len()], &g) - (10.0 - 1e-10)).abs() < 1e-12);
    }

    #[test]
    fn reach_time_rule() {
        let g = TimeGrid {
            steps: 5,
            ..TimeGrid::default()
        };
        let far = [5.0, 0.0, 0.0, 0.0];
        let near = [0.1, 0.0, 0.0, 0.0];
        let t = Trajectory {
            states: vec![near, far, far, near, near, near],
            controls: vec![0.0; 5],
            collision: None,
        };
        let o = [0.0, 0.0];
        // The initial state does not count; the first state after a step inside is after step 2.
        assert!((reach_time(&t, o, 0.5, &g) - (1e-10 + 0.02)).abs() < 1e-15);
        let never = Trajectory {
            states: vec![far; 6],
            controls: vec![0.0; 5],
            collision: None,
        };
        assert!((reach_time(&never, o, 0.5, &g) - (1e-10 + 0.04)).abs() < 1e-15);
        // Measured to a target elsewhere: (5, 0) is inside the disc around (5.2, 0).
        assert!((reach_time(&never, [5.2, 0.0], 0.5, &g) - 1e-10).abs() < 1e-15);
    }

    /// A collided trajectory pays the running cost's supremum from the node after the contact
    /// on: by hand with the trapezoid-free case of constant costs.
    #[test]
    fn a_collision_costs_the_supremum_from_then_on() {
        let g = TimeGrid {
            steps: 4,
            horizon: 1e-10 + 0.04,
            ..TimeGrid::default()
        };
        let at = [0.5, 0.0, 0.0, 0.0];
        // L = tanh(0) = 0 at d = 0.5 on every node: cost 0 without a collision.
        let free = Trajectory {
            states: vec![at; 5],
            controls: vec![0.0; 4],
            collision: None,
        };
        let c = RunningCost::default();
        assert!(surrogate_cost(&free, &c, [0.0, 0.0], &g).abs() < 1e-15);
        // Collided in step 1: nodes 0..=2 pay 0, nodes 3 and 4 pay 1. Simpson on 5 even nodes
        // (h = 0.01): h/3 (0 + 4*0 + 2*0 + 4*1 + 1) = 0.05/3.
        let hit = Trajectory {
            collision: Some(1),
            ..free.clone()
        };
        let j = surrogate_cost(&hit, &c, [0.0, 0.0], &g);
        assert!((j - 0.05 / 3.0).abs() < 1e-12, "{j}");
        let n = Collisions::of(&[hit.clone(), free.clone()], &[hit.clone(), hit]);
        assert_eq!((n.dgm, n.baseline), (1, 2));
        assert_eq!((n.dgm_states, n.baseline_states), (vec![0], vec![0, 1]));
    }

    /// Initial states inside an obstacle are refused with their lines.
    #[test]
    fn initial_states_inside_obstacles_are_refused_by_line() {
        let mut p = Protocol::paper(Dynamics::new(crate::model::disturbance::Disturbance::None));
        p.obstacles = vec![Obstacle::Circle {
            centre: [3.0, 0.0],
            radius: 1.0,
        }];
        let (states, lines) = parse_initial_states_with_lines(
            "x,y,vx,vy\n0,0,0,0\n\n3.5,0,0,0\n",
            Path::new("s.csv"),
        )
        .unwrap();
        assert_eq!(lines, vec![2, 4]);
        let e = p
            .check_initial_states(&states, &lines, Path::new("s.csv"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("s.csv:4") && e.contains("line 4 (in obstacle 0)"),
            "{e}"
        );
        p.check_initial_states(&states[..1], &lines[..1], Path::new("s.csv"))
            .unwrap();
    }

    #[test]
    fn comparison_counts_ties_as_improvements() {
        let c = Comparison::new(vec![1.0, 2.0, 3.0, 4.0], vec![2.0, 2.0, 2.0, 2.0]);
        assert_eq!(c.improvement_proportion, 0.5);
        assert!((c.e - 0.5).abs() < 1e-15);
        assert!((c.mean_J_dgm - 2.5).abs() < 1e-15);
    }

    #[test]
    fn largest_shortfalls_are_the_biggest_positive_gaps_to_the_optimum() {
        let c = Comparison::new(vec![1.0, 5.0, 2.5, 2.0], vec![9.0; 4]);
        assert!(
            c.largest_shortfalls(3).is_empty(),
            "no optimum, no shortfalls"
        );
        // Gaps by hand: 0.5, 4.0, 0.5 (a tie, lower index first), -1.0 (not a shortfall).
        let c = c.with_optimal(vec![0.5, 1.0, 2.0, 3.0]);
        assert_eq!(c.largest_shortfalls(2), vec![(1, 4.0), (0, 0.5)]);
        assert_eq!(c.largest_shortfalls(9), vec![(1, 4.0), (0, 0.5), (2, 0.5)]);
    }

    #[test]
    fn per_state_csv_adds_the_optimum_when_there_is_one() {
        let states = [[1.0, 2.0, 3.0, 4.0]];
        let ev = Evaluation {
            surrogate: Comparison::new(vec![-0.5], vec![0.25]),
            original: Comparison::new(vec![3.0], vec![4.0]),
            collisions: Collisions {
                baseline: 1,
                baseline_states: vec![0],
                ..Collisions::default()
            },
            certificates: None,
        };
        let text = per_state_csv(&states, &ev);
        assert_eq!(
            text,
            "index,x,y,vx,vy,J_surrogate_dgm,J_surrogate_baseline,T_reach_dgm,T_reach_baseline,collided_dgm,collided_baseline\n\
             0,1,2,3,4,-0.500000,0.250000,3.00,4.00,0,1\n"
        );
        let ev = Evaluation {
            collisions: Collisions::default(),
            surrogate: ev.surrogate.with_optimal(vec![-0.75]),
            original: ev.original.with_optimal(vec![2.5]),
            certificates: Some(vec![crate::control::optimal::Certificate {
                gradient_norm: 1e-3,
                starts: 4,
                agreeing: 3,
                spread: 0.25,
                closest_one_step_sooner: Some(0.5004),
            }]),
        };
        let text = per_state_csv(&states, &ev);
        let lines: Vec<&str> = text.lines().collect();
        assert!(lines[0].ends_with(
            ",collided_baseline,J_surrogate_optimal,T_reach_optimal,optimum_gradient_norm,optimum_starts,optimum_starts_agreeing,optimum_spread,optimum_closest_one_step_sooner"
        ));
        assert_eq!(
            lines[1],
            "0,1,2,3,4,-0.500000,0.250000,3.00,4.00,0,0,-0.750000,2.50,1.000e-3,4,3,0.250000,0.5004"
        );
    }

    #[test]
    fn csv_errors_name_line_and_column() {
        let p = Path::new("s.csv");
        let e = parse_initial_states("x,y,vx\n1,2,3\n", p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("s.csv:1") && e.contains("`vy`"), "{e}");
        let e = parse_initial_states("x,y,vx,vy\n1,2,3,4\n1,abc,3,4\n", p)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("s.csv:3") && e.contains("`y`") && e.contains("abc"),
            "{e}"
        );
        let e = parse_initial_states("x,y,vx,vy\n1,2,NaN,4\n", p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("s.csv:2") && e.contains("`vx`"), "{e}");
        let e = parse_initial_states("x,y,vx,vy\n1,2,3\n", p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("s.csv:2") && e.contains("`vy`"), "{e}");
        let s = parse_initial_states("vy,vx,y,x,extra\n4,3,2,1,9\n", p).unwrap();
        assert_eq!(s, vec![[1.0, 2.0, 3.0, 4.0]]);
        assert_eq!(
            outside_domain(
                &[[1.0, 2.0, 3.0, 4.0], [25.0, 0.0, 0.0, 0.0]],
                [[-20.0, 20.0]; 2],
                [-4.0, 4.0]
            ),
            vec![1]
        );
    }

    /// Rows with a field too many, a header that names a column twice and coordinates far
    /// beyond any sea are refused by line and column; a byte-order mark is not part of the
    /// header.
    #[test]
    fn csv_shapes_and_magnitudes_are_checked() {
        let o = Path::new("s.csv");
        let bad = |text: &str| parse_initial_states(text, o).unwrap_err().to_string();
        let e = bad("x,y,vx,vy\n1,2,3,4,5\n");
        assert!(e.contains("s.csv:2") && e.contains("5 fields"), "{e}");
        let e = bad("x,y,vx,vy,x\n1,2,3,4,5\n");
        assert!(
            e.contains("s.csv:1") && e.contains("`x` appears twice"),
            "{e}"
        );
        let e = bad("x,y,vx,vy\n1e160,2,3,4\n");
        assert!(
            e.contains("s.csv:2") && e.contains("`x`") && e.contains("1e8"),
            "{e}"
        );
        let ok = parse_initial_states("\u{feff}x,y,vx,vy\n1,2,3,4\n", o).unwrap();
        assert_eq!(ok, vec![[1.0, 2.0, 3.0, 4.0]]);
        let extra = parse_initial_states("id,x,y,vx,vy\n7,1,2,3,4\n", o).unwrap();
        assert_eq!(extra, vec![[1.0, 2.0, 3.0, 4.0]]);
    }

    /// A kinematic vehicle's states: the columns `x,y` (velocities 0), written by
    /// [`positions_csv`] and read back; velocities in a file are refused for a kinematic model,
    /// naming the line; one velocity column without the other is still an error.
    #[test]
    fn position_only_states_for_the_kinematic_vehicle() {
        let o = Path::new("k.csv");
        let s = parse_initial_states("y,x\n2,1\n-4.5,3\n", o).unwrap();
        assert_eq!(s, vec![[1.0, 2.0, 0.0, 0.0], [3.0, -4.5, 0.0, 0.0]]);
        assert_eq!(parse_initial_states(&positions_csv(&s), o).unwrap(), s);
        let e = parse_initial_states("x,y,vy\n1,2,3\n", o)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`vx`") && e.contains("x,y for a kinematic"),
            "{e}"
        );
        let kin = Protocol {
            dynamics: Dynamics::kinematic(2.0, crate::model::disturbance::Disturbance::None),
            ..Protocol::paper(Dynamics::new(crate::model::disturbance::Disturbance::None))
        };
        let (states, lines) =
            parse_initial_states_with_lines("x,y,vx,vy\n1,2,0,0\n\n3,4,0.5,0\n", o).unwrap();
        let e = kin
            .check_initial_states(&states, &lines, o)
            .unwrap_err()
            .to_string();
        assert!(e.contains("k.csv:4") && e.contains("kinematic"), "{e}");
        kin.check_initial_states(&s, &[2, 3], o).unwrap();
    }
}
