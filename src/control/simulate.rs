//! Closed-loop simulation: Euler steps of eq. (16) under a [`Policy`], in batch over many
//! initial states, in parallel, stopped where a step touches an obstacle.

use crate::control::policy::{Memory, Policy};
use crate::model::obstacle::{Obstacle, first_contact};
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

impl TimeGrid {
    /// The grid of a horizon `horizon` in steps of `dt` (`horizon / dt` of them, rounded),
    /// starting at the authors' `t0 = 1e-10`.
    pub fn of(horizon: f64, dt: f64) -> Self {
        TimeGrid {
            t0: 1e-10,
            dt,
            steps: (horizon / dt).round() as usize,
            horizon,
        }
    }
}

/// One simulated trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// `steps + 1` states: the initial one and one after each step.
    pub states: Vec<State>,
    /// The `steps` controls applied.
    pub controls: Vec<f64>,
    /// The step `k` whose segment from `states[k]` touched an obstacle: the vehicle stopped
    /// there, `states[k + 1..]` are the point of contact at rest, and `controls[k..]` repeat
    /// the control it had (none: no collision).
    pub collision: Option<usize>,
}

impl Trajectory {
    /// A trajectory at `initial`, with room for the steps of `grid`.
    fn start(initial: &State, grid: &TimeGrid) -> Trajectory {
        let mut states = Vec::with_capacity(grid.steps + 1);
        states.push(*initial);
        Trajectory {
            states,
            controls: Vec::with_capacity(grid.steps),
            collision: None,
        }
    }

    /// The index of the first state at which the vehicle is stopped by a collision (the point
    /// of contact).
    pub fn contact_index(&self) -> Option<usize> {
        self.collision.map(|k| k + 1)
    }
}

/// Simulates `policy` from every initial state over `grid`, among `obstacles`: a step whose
/// segment touches one is a collision, and the vehicle stays at the point of contact (see
/// [`Trajectory::collision`]). Each vehicle carries its controller's [`Memory`] from step to
/// step ([`Policy::controls_with`]). States are processed in parallel chunks; within a
/// chunk the policy is queried for all states of a step at once.
pub fn rollout(
    initial: &[State],
    dynamics: &Dynamics,
    obstacles: &[Obstacle],
    policy: &dyn Policy,
    grid: &TimeGrid,
) -> Vec<Trajectory> {
    let threads = rayon::current_num_threads().max(1);
    let chunk = initial.len().div_ceil(2 * threads).max(1);
    initial
        .par_chunks(chunk)
        .flat_map_iter(|part| {
            let mut trajs: Vec<Trajectory> =
                part.iter().map(|s| Trajectory::start(s, grid)).collect();
            let mut current: Vec<State> = part.to_vec();
            let mut u = vec![0.0; part.len()];
            let mut memory = vec![Memory::default(); part.len()];
            for k in 0..grid.steps {
                policy.controls_with(&current, grid.step_time(k), &mut memory, &mut u);
                for ((tr, s), &u) in trajs.iter_mut().zip(current.iter_mut()).zip(&u) {
                    if let Some(c) = tr.collision {
                        tr.states.push(*s);
                        tr.controls.push(tr.controls[c]);
                        continue;
                    }
                    let next = dynamics.euler_step(s, grid.step_time(k), u, grid.dt);
                    let (next, hit) = step_or_contact(obstacles, s, next);
                    *s = next;
                    tr.states.push(next);
                    tr.controls.push(u);
                    if hit {
                        tr.collision = Some(k);
                    }
                }
            }
            trajs
        })
        .collect()
}

/// The state after the step from `from` to `to` among `obstacles`: `to` itself, or the point of
/// contact at rest (and `true`) when the step's segment touches one.
pub fn step_or_contact(obstacles: &[Obstacle], from: &State, to: State) -> (State, bool) {
    if obstacles.is_empty() {
        return (to, false);
    }
    match first_contact(obstacles, [from[0], from[1]], [to[0], to[1]]) {
        None => (to, false),
        Some(s) => (
            [
                from[0] + s * (to[0] - from[0]),
                from[1] + s * (to[1] - from[1]),
                0.0,
                0.0,
            ],
            true,
        ),
    }
}

/// The trajectory of the open-loop `controls` from `initial` as [`rollout`] simulates it among
/// `obstacles`: stopped at the first contact (see [`Trajectory::collision`]).
pub fn simulate_controls_among(
    initial: &State,
    controls: &[f64],
    dynamics: &Dynamics,
    obstacles: &[Obstacle],
    t0: f64,
    dt: f64,
) -> Trajectory {
    let mut states = Vec::with_capacity(controls.len() + 1);
    let mut s = *initial;
    states.push(s);
    let mut collision = None;
    for (k, &u) in controls.iter().enumerate() {
        if collision.is_none() {
            let t = t0 + k as f64 * dt;
            let (next, hit) = step_or_contact(obstacles, &s, dynamics.euler_step(&s, t, u, dt));
            s = next;
            if hit {
                collision = Some(k);
            }
        }
        states.push(s);
    }
    Trajectory {
        states,
        controls: controls.to_vec(),
        collision,
    }
}

/// Simulates one open-loop control sequence from `initial`, without obstacles (what the
/// optimiser's adjoint differentiates; used by tests).
pub fn simulate_controls(
    initial: &State,
    controls: &[f64],
    dynamics: &Dynamics,
    t0: f64,
    dt: f64,
) -> Vec<State> {
    let mut states = Vec::with_capacity(controls.len() + 1);
    let mut s = *initial;
    states.push(s);
    for (k, &u) in controls.iter().enumerate() {
        s = dynamics.euler_step(&s, t0 + k as f64 * dt, u, dt);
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
        let all = rollout(&init, &d, &[], &Baseline::default(), &g);
        for (i, s) in init.iter().enumerate() {
            let one = rollout(&[*s], &d, &[], &Baseline::default(), &g);
            assert_eq!(one[0], all[i]);
            let again = simulate_controls(s, &all[i].controls, &d, g.t0, g.dt);
            assert_eq!(again, all[i].states);
        }
    }

    /// A policy that counts its calls in each vehicle's memory: its `k`-th control is `k`
    /// when the memory is carried from step to step, always 0 when it is not.
    struct Counter;
    impl Policy for Counter {
        fn name(&self) -> &str {
            "counter"
        }
        fn controls(&self, states: &[State], time: f64, out: &mut [f64]) {
            let mut fresh = vec![Memory::default(); states.len()];
            self.controls_with(states, time, &mut fresh, out);
        }
        fn controls_with(&self, _: &[State], _: f64, memory: &mut [Memory], out: &mut [f64]) {
            for (o, m) in out.iter_mut().zip(memory) {
                *o = m.deflected.unwrap_or(0.0);
                m.deflected = Some(*o + 1.0);
            }
        }
    }

    /// Each vehicle of a rollout carries its own memory from its first step to its last, in
    /// every chunk of the batch.
    #[test]
    fn every_vehicle_carries_its_memory_through_the_rollout() {
        let d = Dynamics::new(Disturbance::None);
        let g = TimeGrid {
            steps: 30,
            ..TimeGrid::default()
        };
        let init: Vec<State> = (0..9).map(|i| [i as f64, 1.0, 0.0, 0.0]).collect();
        let counted: Vec<f64> = (0..30).map(f64::from).collect();
        for tr in rollout(&init, &d, &[], &Counter, &g) {
            assert_eq!(tr.controls, counted);
        }
        let mut out = [1.0; 2];
        Counter.controls(&init[..2], 0.0, &mut out);
        assert_eq!(out, [0.0; 2]);
    }

    /// A trajectory that crosses an obstacle stops at the point of contact and stays there; one
    /// that passes beside it is the trajectory without obstacles.
    #[test]
    fn a_collision_stops_the_trajectory_at_the_contact() {
        let d = Dynamics::new(Disturbance::None);
        let wall = Obstacle::Polygon {
            vertices: vec![[-3.0, -0.5], [-2.9, -0.5], [-2.9, 0.5], [-3.0, 0.5]],
        };
        let g = TimeGrid {
            steps: 400,
            ..TimeGrid::default()
        };
        // From (-6, 0) towards the origin: through the wall. From (-6, 3): beside it.
        let init = [[-6.0, 0.0, 0.0, 0.0], [-6.0, 3.0, 0.0, 0.0]];
        let free = rollout(&init, &d, &[], &Baseline::default(), &g);
        let run = rollout(
            &init,
            &d,
            std::slice::from_ref(&wall),
            &Baseline::default(),
            &g,
        );
        assert_eq!(run[1], free[1]);
        let k = run[0].collision.expect("through the wall");
        // The free trajectory's step k crosses x = -3; the ones before do not.
        assert!(free[0].states[k][0] < -3.0 && free[0].states[k + 1][0] >= -3.0);
        let c = run[0].states[k + 1];
        assert!((c[0] + 3.0).abs() < 1e-12 && c[1].abs() < 1e-12 && c[2] == 0.0 && c[3] == 0.0);
        assert!(run[0].states[k + 1..].iter().all(|s| *s == c));
        assert_eq!(run[0].states.len(), 401);
        assert_eq!(run[0].states[..=k], free[0].states[..=k]);
        assert_eq!(run[0].contact_index(), Some(k + 1));
    }
}
