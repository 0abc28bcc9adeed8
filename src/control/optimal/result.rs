//! What the optimiser finds: per state the optimum of both problems with its controls and
//! certificate, and the summary over many states (`optimal`'s JSON).

use serde::{Deserialize, Serialize};

/// The optimum for one initial state.
#[derive(Debug, Clone, PartialEq)]
pub struct StateOptimum {
    /// Optimal surrogate cost (as `evaluate` computes it for the returned controls).
    pub surrogate: f64,
    /// Its control sequence (`steps` values).
    pub surrogate_controls: Vec<f64>,
    /// Reach time of the surrogate-optimal trajectory: how good a stand-in for minimum time the
    /// surrogate is (never below `reach_time`, which also searches from these controls).
    pub surrogate_reach_time: f64,
    /// Minimum reach time (as `evaluate` computes it; `t_{steps-1}` when unreachable).
    pub reach_time: f64,
    /// Its control sequence (up to the reach).
    pub reach_controls: Vec<f64>,
    /// Whether the surrogate-optimal trajectory touches an obstacle: no control sequence the
    /// optimiser found avoids it (a collision from this state is unavoidable as far as it can
    /// tell, typically a start close to an obstacle at speed towards it).
    pub collided: bool,
    /// A vehicle among forecast land: the earliest arrival of the land-aware grid search
    /// ([`crate::control::grid_search`]; for a dynamic vehicle, of the kinematic vehicle of
    /// its still-water speed), whose route is one of the starts (`None` otherwise, or where
    /// it finds no route within the horizon).
    pub grid_search: Option<f64>,
    /// How far the optimiser can be trusted on this state.
    pub certificate: Certificate,
}

/// The evidence that a [`StateOptimum`] is the optimum of the discrete problem: a stationary
/// point that several starts agree on, and a minimum time that one step fewer cannot meet.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Certificate {
    /// The norm of the surrogate objective's gradient over all the controls at the reported
    /// optimum (unconstrained angles: the projected gradient; 0 at a stationary point).
    pub gradient_norm: f64,
    /// Starts minimised for the surrogate problem.
    pub starts: usize,
    /// How many of them ended within [`Certificate::AGREEMENT`] of the reported optimum.
    pub agreeing: usize,
    /// The spread of their final costs, worst minus best.
    pub spread: f64,
    /// The minimum time's check: the least distance (m) to the target after one step fewer
    /// than the reported minimum that any start reached, after a long minimisation of that
    /// distance (above the radius: that step count was not feasible for any start); `None`
    /// where the target is not reached, or is reached at the first step.
    pub closest_one_step_sooner: Option<f64>,
    /// The bound of the grid search's route on the minimum time, where it found one
    /// ([`RouteBound`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub route_bound: Option<RouteBound>,
}

/// The grid search's route as an upper bound on the minimum time: the route's kinematic
/// arrival `T_g` plus the time to accelerate, `T* <= T_g + 1 / kf` for a dynamic vehicle
/// (from rest, `v = v* (1 - exp(-kf t))` falls behind the route by `|v*| / kf`, i.e. `1 / kf`
/// of travel) and `T* <= T_g` for a kinematic one (the route's follower is one of the
/// optimiser's starts; the search is an upper estimate of the discrete optimum).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RouteBound {
    /// The route's kinematic arrival `T_g` (s).
    pub arrival: f64,
    /// The time to accelerate added (s): `1 / kf`, or 0 for a kinematic vehicle.
    pub acceleration: f64,
    /// The minimum time's excess over the bound, `T* - T_g - acceleration` (s; `<= 0`: met).
    pub excess: f64,
}

impl Certificate {
    /// The cost difference within which two starts agree.
    pub const AGREEMENT: f64 = 0.005;

    /// One line over many states: on how many all starts agree, the largest spread, the
    /// gradient norms, and on how many the minimum time was checked one step sooner.
    pub fn summary(certificates: &[Certificate]) -> String {
        let n = certificates.len();
        let agree = certificates
            .iter()
            .filter(|c| c.agreeing == c.starts)
            .count();
        let spread = certificates.iter().map(|c| c.spread).fold(0.0, f64::max);
        let mut norms: Vec<f64> = certificates.iter().map(|c| c.gradient_norm).collect();
        norms.sort_by(f64::total_cmp);
        let checked = certificates
            .iter()
            .filter(|c| c.closest_one_step_sooner.is_some())
            .count();
        let mut text = format!(
            "optimiser certificate: all surrogate starts end within {} of the optimum on {agree} of {n} states (largest spread {spread:.4}); gradient norm at the optimum median {:.1e}, largest {:.1e}; minimum time one step sooner not reached by any start on {checked} of {n} states (the others never reach or reach at once)",
            Self::AGREEMENT,
            norms.get(n / 2).copied().unwrap_or(0.0),
            norms.last().copied().unwrap_or(0.0),
        );
        let bounds: Vec<RouteBound> = certificates.iter().filter_map(|c| c.route_bound).collect();
        if let Some(b) = bounds.first() {
            let met = bounds.iter().filter(|b| b.excess <= 0.0).count();
            let worst = bounds
                .iter()
                .map(|b| b.excess)
                .fold(f64::NEG_INFINITY, f64::max);
            let bound = if b.acceleration > 0.0 {
                format!(
                    "the kinematic route (the grid search at the still-water speed) plus the time to accelerate, 1/kf = {:.0} s",
                    b.acceleration
                )
            } else {
                "the grid search's route".to_string()
            };
            text.push_str(&format!(
                "; minimum time within {bound} on {met} of {} states with a route (largest excess {worst:+.1} s)",
                bounds.len()
            ));
        }
        text
    }
}

/// Per-state optima of both problems, shaped for `optimal --json`.
#[allow(non_snake_case)]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OptimalPart {
    /// Optimal costs in the order of the initial states.
    pub J_optimal: Vec<f64>,
    /// The optimal control sequences.
    pub controls: Vec<Vec<f64>>,
    /// Surrogate part only: the reach time of each surrogate-optimal trajectory.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reach_time: Option<Vec<f64>>,
}

/// `optimal --json`: the surrogate and the original problem.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Optimum {
    /// Table 1's problem.
    pub surrogate: OptimalPart,
    /// Table 2's problem (minimum time).
    pub original: OptimalPart,
    /// The grid search's earliest arrival per state (a kinematic vehicle among forecast land;
    /// `null` where it found no route), beside the direct optimiser's `original`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grid_search: Option<Vec<Option<f64>>>,
    /// The optimiser's certificate per state.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub certificates: Vec<Certificate>,
}

impl Optimum {
    /// What `optimal` prints: the mean optimal surrogate cost and minimum reach time over the
    /// states, and how much later the surrogate-optimal controls reach.
    pub fn summary(&self) -> String {
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        let min_reach = mean(&self.original.J_optimal);
        let surrogate_reach = mean(self.surrogate.reach_time.as_deref().unwrap_or_default());
        let mut text = format!(
            "mean optimal surrogate cost {:.4}, mean minimum reach time {:.4} s (the surrogate-optimal controls reach in {:.4} s, {:+.2}%)",
            mean(&self.surrogate.J_optimal),
            min_reach,
            surrogate_reach,
            100.0 * (surrogate_reach / min_reach - 1.0),
        );
        if !self.certificates.is_empty() {
            text.push_str("; ");
            text.push_str(&Certificate::summary(&self.certificates));
        }
        text
    }

    /// Collects per-state optima.
    pub fn from_states(states: &[StateOptimum]) -> Self {
        Optimum {
            surrogate: OptimalPart {
                J_optimal: states.iter().map(|s| s.surrogate).collect(),
                controls: states
                    .iter()
                    .map(|s| s.surrogate_controls.clone())
                    .collect(),
                reach_time: Some(states.iter().map(|s| s.surrogate_reach_time).collect()),
            },
            original: OptimalPart {
                J_optimal: states.iter().map(|s| s.reach_time).collect(),
                controls: states.iter().map(|s| s.reach_controls.clone()).collect(),
                reach_time: None,
            },
            grid_search: states
                .iter()
                .any(|s| s.grid_search.is_some())
                .then(|| states.iter().map(|s| s.grid_search).collect()),
            certificates: states.iter().map(|s| s.certificate).collect(),
        }
    }
}
