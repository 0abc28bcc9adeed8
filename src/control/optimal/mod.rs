//! The true optimum of exactly the problems that `evaluate` scores, by direct optimisation over
//! the whole control sequence: the oracle every policy is measured against.
//!
//! - **Minimum time** (`min_time.rs`): the fewest steps `M` after which some control sequence
//!   has `d < r` (reach time `t_{M-1}`, the evaluation's rule): from the fewest any start
//!   reaches in, counts 1, 2, 4, ... fewer until one is infeasible, then bisection; each count
//!   decided by minimising the final squared distance `|p_M - p_T|^2` by DDP (`ddp.rs`) until it
//!   falls below `r^2`.
//! - **Surrogate optimum**: `min over theta_0..theta_{N-1}` of `sum_k w_k L(s_k)` (Simpson
//!   weights `w` over the evaluation grid, `s_{k+1}` the Euler step of eq. 16) by DDP, from the
//!   starts and the minimum time's controls completed by the baseline; the certificate's
//!   gradient is the exact one of the discrete adjoint
//!   `lambda_N = w_N dL/ds(s_N)`, `lambda_k = w_k dL/ds(s_k) + (I + dt df/ds(s_k))^T lambda_{k+1}`,
//!   `dJ/dtheta_k = dt lambda_{k+1} . dB u/dtheta = dt g (-lambda_j sin theta_k + lambda_{j+1} cos theta_k)`
//!   (`g`, `j`: the control's gain and pair, [`crate::model::vehicle::Dynamics::control_gain`],
//!   [`crate::model::vehicle::Dynamics::control_index`]; the dynamic vehicle's `(0, 0, -a sin, a cos)`).
//!
//! Both are multi-start: the closed-loop control sequences of the baseline and of every given
//! policy, the open-loop "full thrust at the initial bearing of the target", and the
//! baseline's controls perturbed by `0.05 sin(0.013 k + 0.5)` rad (from a state at rest on a
//! line of symmetry through the target the baseline's controls are a critical point, where
//! a descent does not move); the best is kept.
//!
//! **Obstacles** are state constraints: both objectives get the exterior penalty
//! `P = mu dt sum_k sum_j max(0, m - sd_j(p_k))^2` (margin `m = 0.05 L`, `mu = 10 / m^2` per
//! second, `L` the problem's length scale), whose adjoint adds `dP/dp_k = -2 mu dt
//! max(0, m - sd_j) grad sd_j` at each node; the controls found are then scored as `evaluate`
//! scores them, collisions included, so the optimum never counts a trajectory through an
//! obstacle as free. Around obstacles the multi-start adds, for each obstacle, the closed-loop
//! "accelerate towards a waypoint beside the obstacle, then towards the target" through each

mod adjoint;
mod ddp;
mod min_time;
mod result;
mod starts;
#[cfg(test)]
mod tests;

pub use adjoint::{Barrier, ControlProblem, Minimised, Objective};
pub use ddp::Descended;
pub use result::{Certificate, OptimalPart, Optimum, RouteBound, StateOptimum};

use crate::control::policy::Policy;
use crate::control::simulate::Trajectory;
use crate::control::{
    protocol::Protocol,
    score::{Evaluation, EvaluationRun, simpson_weights, surrogate_cost},
};
use crate::model::vehicle::State;
use adjoint::norm;
use rayon::prelude::*;
use starts::detour_starts;

/// Settings of the optimiser (DDP iterations: accepted steps).
#[derive(Debug, Clone, Copy)]
pub struct OptimiserSettings {
    /// Iterations per start, surrogate problem.
    pub surrogate_iters: u64,
    /// Iterations per start and step count, minimum time, during the search.
    pub reach_iters: u64,
    /// Iterations per start for the final check of the minimum time: one step fewer than the
    /// search's answer is tried again with these (and taken when it succeeds).
    pub polish_iters: u64,
}

impl Default for OptimiserSettings {
    fn default() -> Self {
        OptimiserSettings {
            surrogate_iters: 125,
            reach_iters: 30,
            polish_iters: 100,
        }
    }
}

/// The optimum of both problems for one state, from the given starting control sequences:
/// the minimum time ([`min_time::minimum_time`]), then the surrogate optimum
/// ([`surrogate_optimum`]) from the same starts and the minimum time's controls completed by
/// the baseline (a time-optimal path lies in the surrogate optimum's basin more often than the
/// starts do); the minimum time is searched again from the surrogate's controls when they
/// reach sooner.
pub fn optimise_state(
    initial: &State,
    starts: &[Vec<f64>],
    protocol: &Protocol,
    settings: &OptimiserSettings,
) -> StateOptimum {
    let first = min_time::minimum_time(initial, starts, protocol, settings, &starts[0]);
    let mut pool: Vec<Vec<f64>> = starts.to_vec();
    pool.push(completed(initial, &first.controls, protocol));
    let sur = surrogate_optimum(initial, &pool, protocol, settings);
    let grid = &protocol.grid;
    let best = protocol.open_loop(initial, &sur.controls);
    let surrogate_reach_time =
        crate::control::score::reach_time(&best, protocol.target, protocol.radius, grid);
    let reach = if surrogate_reach_time < first.time {
        pool.push(sur.controls.clone());
        min_time::minimum_time(initial, &pool, protocol, settings, &sur.controls)
    } else {
        first
    };
    let worst = sur.finals.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    StateOptimum {
        surrogate: sur.cost,
        surrogate_controls: sur.controls,
        surrogate_reach_time,
        reach_time: reach.time,
        reach_controls: reach.controls,
        collided: best.collision.is_some(),
        grid_search: None,
        certificate: Certificate {
            gradient_norm: sur.gradient_norm,
            starts: sur.finals.len(),
            agreeing: sur
                .finals
                .iter()
                .filter(|&&j| j <= sur.cost + Certificate::AGREEMENT)
                .count(),
            spread: worst - sur.cost,
            closest_one_step_sooner: reach.closest_one_step_sooner,
            route_bound: None,
        },
    }
}

/// `controls`, then the baseline's closed loop from where they end, to the horizon.
fn completed(initial: &State, controls: &[f64], protocol: &Protocol) -> Vec<f64> {
    let grid = &protocol.grid;
    let states = crate::control::simulate::simulate_controls(
        initial,
        controls,
        &protocol.dynamics,
        grid.t0,
        grid.dt,
    );
    let mut s = *states.last().expect("the initial state");
    let mut u = controls[..controls.len().min(grid.steps)].to_vec();
    let baseline = protocol.baseline();
    while u.len() < grid.steps {
        let c = baseline.control(&s);
        s = protocol
            .dynamics
            .euler_step(&s, grid.step_time(u.len()), c, grid.dt);
        u.push(c);
    }
    u
}

/// The surrogate optimum of one state: the best scored controls over the starts.
struct SurrogateOptimum {
    /// The controls.
    controls: Vec<f64>,
    /// Their cost, scored as `evaluate` scores (collisions included).
    cost: f64,
    /// The best cost each start reached (its minimised controls or itself).
    finals: Vec<f64>,
    /// The penalised objective's gradient norm at the controls.
    gradient_norm: f64,
}

/// `min sum_k w_k L(s_k)` from each start in turn (DDP on the penalised objective), each
/// result and each start itself scored as `evaluate` scores them; the best is kept.
fn surrogate_optimum(
    initial: &State,
    starts: &[Vec<f64>],
    protocol: &Protocol,
    settings: &OptimiserSettings,
) -> SurrogateOptimum {
    let grid = &protocol.grid;
    let score = |u: &[f64]| {
        surrogate_cost(
            &protocol.open_loop(initial, u),
            &protocol.cost,
            protocol.target,
            grid,
        )
    };
    let sp = ControlProblem::of(
        protocol,
        initial,
        Objective::Surrogate {
            weights: simpson_weights(&grid.nodes()),
            cost: protocol.cost,
        },
    );
    let mut best: Option<(Vec<f64>, f64)> = None;
    let mut finals = Vec::with_capacity(starts.len());
    for s in starts {
        let u = sp.minimise_ddp(s, settings.surrogate_iters, None).controls;
        // The start itself competes: with obstacles the penalised minimum may score worse.
        let mut end = f64::INFINITY;
        for u in [u, s.clone()] {
            let j = score(&u);
            end = end.min(j);
            if best.as_ref().is_none_or(|b| j < b.1) {
                best = Some((u, j));
            }
        }
        finals.push(end);
    }
    let (controls, cost) = best.expect("at least one start");
    let gradient_norm = norm(&sp.cost_and_gradient(&controls).1);
    SurrogateOptimum {
        controls,
        cost,
        finals,
        gradient_norm,
    }
}

/// Optima for many states, in parallel; `policies` supply warm starts (their closed-loop control
/// sequences), the baseline always does; with the tool's progress bar when `progress`.
pub fn optimise(
    initial: &[State],
    protocol: &Protocol,
    policies: &[&dyn Policy],
    settings: &OptimiserSettings,
    progress: bool,
) -> Vec<StateOptimum> {
    let mut runs: Vec<Vec<Trajectory>> = vec![protocol.rollout(initial, &protocol.baseline())];
    for p in policies {
        runs.push(protocol.rollout(initial, *p));
    }
    let warm: Vec<&[Trajectory]> = runs.iter().map(|r| &r[..]).collect();
    optimise_warm(initial, protocol, &warm, settings, progress)
}

/// Optima for many states, in parallel, from closed-loop trajectories already simulated:
/// `warm[j][i]` is start `j`'s trajectory from state `i` (its controls are the start; the
/// baseline's should be among them), followed by full thrust at the initial bearing of the
/// target and, with obstacles, the waypoint detours (see the module docs); with the tool's
/// progress bar when `progress`.
pub fn optimise_warm(
    initial: &[State],
    protocol: &Protocol,
    warm: &[&[Trajectory]],
    settings: &OptimiserSettings,
    progress: bool,
) -> Vec<StateOptimum> {
    assert!(
        warm.iter().all(|w| w.len() == initial.len()),
        "one warm-start trajectory per state"
    );
    let bar = crate::progress::bar(progress, "optimum ", initial.len() as u64, 0, "states");
    let states = initial
        .par_iter()
        .enumerate()
        .map(|(i, s)| {
            let mut starts: Vec<Vec<f64>> = warm.iter().map(|t| t[i].controls.clone()).collect();
            starts.push(vec![protocol.baseline().control(s); protocol.grid.steps]);
            // The first start (the baseline's), perturbed: from a symmetric state (at rest on
            // a line of symmetry through the target) the baseline's controls are a critical
            // point where the gradient vanishes, and L-BFGS would not move.
            if let Some(first) = starts.first() {
                let nudged: Vec<f64> = (first.iter().enumerate())
                    .map(|(k, u)| u + 0.05 * (0.013 * k as f64 + 0.5).sin())
                    .collect();
                starts.push(nudged);
            }
            starts.extend(detour_starts(s, protocol, 2));
            // Among forecast land: the grid search's route (the kinematic one of the still-water
            // speed, tracked, for a dynamic vehicle), and its bound on the minimum time.
            let route = crate::control::grid_search::kinematic_route(s, protocol);
            if let Some(r) = &route {
                starts.push(crate::control::grid_search::route_controls(s, r, protocol));
            }
            let mut o = optimise_state(s, &starts, protocol, settings);
            o.grid_search = route.as_ref().map(|r| r.arrival);
            let acceleration = if protocol.dynamics.is_kinematic() {
                0.0
            } else {
                1.0 / protocol.dynamics.friction
            };
            o.certificate.route_bound = route.map(|r| RouteBound {
                arrival: r.arrival,
                acceleration,
                excess: o.reach_time - r.arrival - acceleration,
            });
            if let Some(b) = &bar {
                b.inc(1);
            }
            o
        })
        .collect();
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    states
}

/// The optimum for the states of `run`, warm-started from the closed-loop trajectories it
/// already holds (the baseline's, then the policy's, then those of `more`), added to its
/// evaluation; with a progress bar when `progress`.
pub fn add_optimum(
    run: &EvaluationRun,
    initial: &[State],
    protocol: &Protocol,
    more: &[&[Trajectory]],
    progress: bool,
) -> (Evaluation, Vec<StateOptimum>) {
    let mut warm: Vec<&[Trajectory]> = vec![&run.baseline, &run.policy];
    warm.extend_from_slice(more);
    let states = optimise_warm(
        initial,
        protocol,
        &warm,
        &OptimiserSettings::default(),
        progress,
    );
    let o = Optimum::from_states(&states);
    let unavoidable: Vec<usize> = (0..states.len()).filter(|&i| states[i].collided).collect();
    let ev = Evaluation {
        collisions: crate::control::score::Collisions {
            optimal: Some(unavoidable.len()),
            optimal_states: Some(unavoidable),
            ..run.evaluation.collisions.clone()
        },
        surrogate: run
            .evaluation
            .surrogate
            .clone()
            .with_optimal(o.surrogate.J_optimal),
        original: run
            .evaluation
            .original
            .clone()
            .with_optimal(o.original.J_optimal),
        certificates: Some(o.certificates),
    };
    (ev, states)
}

/// The surrogate-optimal trajectories of `per_state` (from `initial`, in order) as `evaluate`
/// simulates them, stopped at a collision.
pub fn surrogate_trajectories(
    per_state: &[StateOptimum],
    initial: &[State],
    protocol: &Protocol,
) -> Vec<Trajectory> {
    per_state
        .iter()
        .zip(initial)
        .map(|(o, s)| protocol.open_loop(s, &o.surrogate_controls))
        .collect()
}
