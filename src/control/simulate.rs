//! Closed-loop simulation: Euler steps of eq. (16) under a [`Policy`], in batch over many
//! initial states, in parallel.

use crate::control::policy::Policy;
use crate::model::vehicle::{Dynamics, State};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The evaluation time grid: step `k` starts at `t_k = t0 + k dt`, `k = 0..steps`; the horizon
/// is `horizon`. The authors: `t0 = 1e-10`, `dt = 0.01`, 1000 steps, `T = 10`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TimeGrid {
    /// Time of the first step.
    pub t0: f64,
    /// Step length (s).
    pub dt: f64,
    /// Number of Euler steps.
    pub steps: usize,
    /// End of the horizon (the last integration node).
    pub horizon: f64,
}

impl Default for TimeGrid {
    fn default() -> Self {
        TimeGrid {
            t0: 1e-10,
            dt: 0.01,
            steps: 1000,
            horizon: 10.0,
        }
    }
}

impl TimeGrid {
    /// Start time of step `k`.
    pub fn step_time(&self, k: usize) -> f64 {
        self.t0 + k as f64 * self.dt
    }

    /// The integration nodes: `t_0, ..., t_{steps-1}, horizon` (`steps + 1` values, one per
    /// state of a trajectory).
    pub fn nodes(&self) -> Vec<f64> {
        (0..self.steps)
            .map(|k| self.step_time(k))
            .chain([self.horizon])
            .collect()
    }
}

/// One simulated trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// `steps + 1` states: the initial one and one after each step.
    pub states: Vec<State>,
    /// The `steps` controls applied.
    pub controls: Vec<f64>,
}

/// Simulates `policy` from every initial state over `grid`. States are processed in parallel
/// chunks; within a chunk the policy is queried for all states of a step at once.
pub fn rollout(
    initial: &[State],
    dynamics: &Dynamics,
    policy: &dyn Policy,
    grid: &TimeGrid,
) -> Vec<Trajectory> {
    let threads = rayon::current_num_threads().max(1);
    let chunk = initial.len().div_ceil(2 * threads).max(1);
    initial
        .par_chunks(chunk)
        .flat_map_iter(|part| rollout_chunk(part, dynamics, policy, grid))
        .collect()
}

fn rollout_chunk(
    initial: &[State],
    dynamics: &Dynamics,
    policy: &dyn Policy,
    grid: &TimeGrid,
) -> Vec<Trajectory> {
    let n = initial.len();
    let mut trajs: Vec<Trajectory> = initial
        .iter()
        .map(|s| {
            let mut states = Vec::with_capacity(grid.steps + 1);
            states.push(*s);
            Trajectory {
                states,
                controls: Vec::with_capacity(grid.steps),
            }
        })
        .collect();
    let mut current: Vec<State> = initial.to_vec();
    let mut u = vec![0.0; n];
    for k in 0..grid.steps {
        policy.controls(&current, grid.step_time(k), &mut u);
        for i in 0..n {
            current[i] = dynamics.euler_step(&current[i], u[i], grid.dt);
            trajs[i].states.push(current[i]);
            trajs[i].controls.push(u[i]);
        }
    }
    trajs
}

/// Simulates one open-loop control sequence from `initial` (used by the optimiser and tests).
pub fn simulate_controls(
    initial: &State,
    controls: &[f64],
    dynamics: &Dynamics,
    dt: f64,
) -> Vec<State> {
    let mut states = Vec::with_capacity(controls.len() + 1);
    let mut s = *initial;
    states.push(s);
    for &u in controls {
        s = dynamics.euler_step(&s, u, dt);
        states.push(s);
    }
    states
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::policy::Baseline;
    use crate::model::disturbance::Disturbance;

    #[test]
    fn grid_matches_the_authors() {
        let g = TimeGrid::default();
        let n = g.nodes();
        assert_eq!(n.len(), 1001);
        assert_eq!(n[0], 1e-10);
        assert!((n[999] - 9.99).abs() < 1e-9);
        assert_eq!(n[1000], 10.0);
    }

    #[test]
    fn batch_rollout_equals_one_by_one() {
        let d = Dynamics::new(Disturbance::preset(
            crate::model::disturbance::DisturbanceName::Swirl,
        ));
        let init: Vec<State> = (0..13)
            .map(|i| [i as f64 - 6.0, 3.0 - i as f64 * 0.5, 0.1, -0.2])
            .collect();
        let g = TimeGrid {
            steps: 50,
            ..TimeGrid::default()
        };
        let all = rollout(&init, &d, &Baseline, &g);
        for (i, s) in init.iter().enumerate() {
            let one = rollout(&[*s], &d, &Baseline, &g);
            assert_eq!(one[0], all[i]);
            let again = simulate_controls(s, &all[i].controls, &d, g.dt);
            assert_eq!(again, all[i].states);
        }
    }
}
