//! The paper's scores (Section 4 and the authors' code, `reference/README.md`): the surrogate
//! cost by Simpson's rule, the reach time, collisions, and the comparison of a policy with the
//! baseline (Tables 1 and 2), with the optimum's gaps when there is one.

use crate::control::simulate::{TimeGrid, Trajectory};
use crate::model::obstacle::Point;
use crate::model::problem::RunningCost;
use crate::model::vehicle::distance_to;
use serde::{Deserialize, Serialize};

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
#[cfg(test)]
mod tests;
