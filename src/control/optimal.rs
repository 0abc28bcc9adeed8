//! The true optimum of exactly the problems that `evaluate` scores, by direct optimisation over
//! the whole control sequence: the oracle every policy is measured against.
//!
//! - **Surrogate optimum**: `min over theta_0..theta_{N-1}` of `sum_k w_k L(s_k)` (Simpson
//!   weights `w` over the evaluation grid, `s_{k+1}` the Euler step of eq. 16), with the exact
//!   gradient from the discrete adjoint
//!   `lambda_N = w_N dL/ds(s_N)`, `lambda_k = w_k dL/ds(s_k) + (I + dt df/ds(s_k))^T lambda_{k+1}`,
//!   `dJ/dtheta_k = dt lambda_{k+1} . dB u/dtheta = dt g (-lambda_j sin theta_k + lambda_{j+1} cos theta_k)`
//!   (`g`, `j`: the control's gain and pair, [`Dynamics::control_gain`],
//!   [`Dynamics::control_index`]; the dynamic vehicle's `(0, 0, -a sin, a cos)`), and L-BFGS (`argmin`).
//! - **Minimum time**: the fewest steps `M` after which some control sequence has `d < r`
//!   (reach time `t_{M-1}`, the evaluation's rule), found by bisection on `M` between an
//!   infeasible and a feasible count, each count decided by minimising the final squared
//!   distance `x_M^2 + y_M^2` with L-BFGS until it falls below `r^2`.
//!
//! Both are multi-start: the closed-loop control sequences of the baseline and of every given
//! policy, the open-loop "full thrust at the initial bearing of the target", and the
//! baseline's controls perturbed by `0.05 sin(0.013 k + 0.5)` rad (from a state at rest on a
//! line of symmetry through the target the baseline's controls are a critical point, where
//! L-BFGS does not move); the best is kept.
//!
//! **Obstacles** are state constraints: both objectives get the exterior penalty
//! `P = mu dt sum_k sum_j max(0, m - sd_j(p_k))^2` (margin `m = 0.05 L`, `mu = 10 / m^2` per
//! second, `L` the problem's length scale), whose adjoint adds `dP/dp_k = -2 mu dt
//! max(0, m - sd_j) grad sd_j` at each node; the controls found are then scored as `evaluate`
//! scores them, collisions included, so the optimum never counts a trajectory through an
//! obstacle as free. Around obstacles the multi-start adds, for each obstacle, the closed-loop
//! "accelerate towards a waypoint beside the obstacle, then towards the target" through each
//! corner of its bounding box widened by `L`, keeping the two that score best.

use crate::control::evaluate::{
    Evaluation, EvaluationRun, Protocol, reach_time, simpson_weights, surrogate_cost,
};
use crate::control::policy::Policy;
use crate::control::simulate::{Trajectory, simulate_controls, simulate_controls_among};
use crate::model::obstacle::{Obstacle, Point};
use crate::model::vehicle::{Dynamics, State};
use argmin::core::{CostFunction, Executor, Gradient, State as _};
use argmin::solver::linesearch::MoreThuenteLineSearch;
use argmin::solver::quasinewton::LBFGS;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// What is minimised over a control sequence.
#[derive(Debug, Clone)]
pub enum Objective {
    /// `sum_k w_k L(s_k)` over the `N + 1` states of `N` controls.
    Surrogate {
        /// Simpson weights of the `N + 1` nodes.
        weights: Vec<f64>,
        /// Running cost.
        cost: crate::model::problem::RunningCost,
    },
    /// `|p_M - target|^2` after the `M` controls given.
    FinalDistance,
}

/// The exterior penalty of the obstacles (see the module docs).
#[derive(Debug, Clone, Default)]
pub struct Barrier {
    /// The obstacles.
    pub obstacles: Vec<Obstacle>,
    /// Margin `m` (m).
    pub margin: f64,
    /// Weight `mu` (per s per m^2).
    pub weight: f64,
}

impl Barrier {
    /// The barrier of a protocol's obstacles: `m = 0.05 L`, `mu = 10 / m^2`.
    pub fn of(protocol: &Protocol) -> Self {
        let margin = 0.05 * protocol.length_scale();
        Barrier {
            obstacles: protocol.obstacles.clone(),
            margin,
            weight: 10.0 / (margin * margin),
        }
    }

    /// `(sum_j max(0, m - sd_j(p))^2 mu, its gradient in p)` (per second).
    fn at(&self, p: Point) -> (f64, [f64; 2]) {
        let mut v = 0.0;
        let mut g = [0.0; 2];
        for o in &self.obstacles {
            let (sd, gs) = o.signed_distance_and_gradient(p);
            let e = self.margin - sd;
            if e > 0.0 {
                v += self.weight * e * e;
                g[0] -= 2.0 * self.weight * e * gs[0];
                g[1] -= 2.0 * self.weight * e * gs[1];
            }
        }
        (v, g)
    }
}

/// An open-loop optimal control problem from one initial state.
#[derive(Debug, Clone)]
pub struct ControlProblem {
    /// Vehicle and disturbance.
    pub dynamics: Dynamics,
    /// Initial state.
    pub initial: State,
    /// Time of the first step (s).
    pub t0: f64,
    /// Euler step.
    pub dt: f64,
    /// The target point (m) distances are measured to.
    pub target: Point,
    /// The objective.
    pub objective: Objective,
    /// The obstacles' penalty (none: no obstacles).
    pub barrier: Barrier,
}

impl ControlProblem {
    /// Objective and its exact gradient by the discrete adjoint (see the module docs).
    pub fn cost_and_gradient(&self, controls: &[f64]) -> (f64, Vec<f64>) {
        let states = simulate_controls(&self.initial, controls, &self.dynamics, self.t0, self.dt);
        let n = controls.len();
        let [tx, ty] = self.target;
        let barrier = !self.barrier.obstacles.is_empty();
        // dJ/ds_k of the running part at node k.
        let local = |k: usize| -> (f64, [f64; 4]) {
            let s = &states[k];
            let (ex, ey) = (s[0] - tx, s[1] - ty);
            let (mut j, mut g) = match &self.objective {
                Objective::Surrogate { weights, cost } => {
                    let d = ex.hypot(ey);
                    let (l, slope) = cost.of_distance_and_slope(d);
                    // dL/dx = L'(d) (x - x_T) / d (and 0 at the target, where L is least).
                    let dl = if d > 0.0 { slope / d } else { 0.0 };
                    let w = weights[k];
                    (w * l, [w * dl * ex, w * dl * ey, 0.0, 0.0])
                }
                Objective::FinalDistance => {
                    if k == n {
                        (ex * ex + ey * ey, [2.0 * ex, 2.0 * ey, 0.0, 0.0])
                    } else {
                        (0.0, [0.0; 4])
                    }
                }
            };
            if barrier && k > 0 {
                let (b, gb) = self.barrier.at([s[0], s[1]]);
                j += self.dt * b;
                g[0] += self.dt * gb[0];
                g[1] += self.dt * gb[1];
            }
            (j, g)
        };
        let (mut j, mut lam) = local(n);
        let mut grad = vec![0.0; n];
        let (a, c) = (self.dynamics.control_gain(), self.dynamics.control_index());
        let dt = self.dt;
        for k in (0..n).rev() {
            let u = controls[k];
            grad[k] = dt * a * (-lam[c] * u.sin() + lam[c + 1] * u.cos());
            // lambda <- (I + dt df/ds)^T lambda (+ the local term below).
            let jac = self
                .dynamics
                .drift_jacobian(&states[k], self.t0 + k as f64 * dt);
            let back: [f64; 4] = std::array::from_fn(|i| {
                lam[i] + dt * (0..4).map(|r| jac[r][i] * lam[r]).sum::<f64>()
            });
            let (jk, gk) = local(k);
            j += jk;
            lam = [
                back[0] + gk[0],
                back[1] + gk[1],
                back[2] + gk[2],
                back[3] + gk[3],
            ];
        }
        (j, grad)
    }

    /// L-BFGS from `start` until it converges: the best controls found and their objective
    /// (never worse than `start`'s), with the gradient's norm there.
    ///
    /// One L-BFGS run can stop before the optimum (its line search fails, or its memory goes
    /// stale on a curved valley): the best point every run evaluated is kept, and L-BFGS is
    /// started again from it with fresh memory until a run improves the objective by less
    /// than `1e-12 (1 + |J|)`, the gradient's norm falls below `1e-9`, or `target` is
    /// reached; `max_iters` bounds the iterations of all runs together.
    pub fn minimise(&self, start: &[f64], max_iters: u64, target: Option<f64>) -> Minimised {
        self.minimise_blocks(start, 1, max_iters, target)
    }

    /// [`ControlProblem::minimise`] over piecewise-constant controls: the heading is held over
    /// blocks of `block` steps (`u_k = phi_{k / block}`), so `dJ/dphi_b = sum_{k in b} dJ/du_k`.
    /// The start is first averaged over each block (circular mean). A coarse block gives a
    /// short problem (an upper bound on the full problem's optimum, found from starts far
    /// from it); `block = 1` is the full problem.
    pub fn minimise_blocks(
        &self,
        start: &[f64],
        block: usize,
        max_iters: u64,
        target: Option<f64>,
    ) -> Minimised {
        let n = start.len();
        let block = block.max(1);
        let u0: Vec<f64> = start
            .chunks(block)
            .flat_map(|c| {
                let m = if c.len() == 1 {
                    c[0]
                } else {
                    let (sn, cs) = c
                        .iter()
                        .fold((0.0, 0.0), |a, u| (a.0 + u.sin(), a.1 + u.cos()));
                    // On the branch of the block's first heading (unwrapped sequences).
                    let m = sn.atan2(cs);
                    c[0] + (m - c[0] + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                        - std::f64::consts::PI
                };
                std::iter::repeat_n(m, c.len())
            })
            .collect();
        let best = std::sync::Mutex::new((u0.clone(), f64::INFINITY));
        let mut cost = f64::INFINITY;
        let mut left = max_iters;
        let mut runs = 0;
        loop {
            let origin = best.lock().expect("not poisoned").0.clone();
            let w = Wrapper {
                problem: self,
                block,
                blocks: n.div_ceil(block),
                origin,
                best: &best,
            };
            if runs == 0 {
                cost = w.evaluate(&vec![0.0; w.blocks]).0;
            }
            if left == 0 {
                break;
            }
            let solver = LBFGS::new(MoreThuenteLineSearch::new(), 10)
                .with_tolerance_grad(1e-12)
                .and_then(|s| s.with_tolerance_cost(1e-15));
            let Ok(solver) = solver else { break };
            let result = Executor::new(&w, solver)
                .configure(|s| {
                    let s = s.param(vec![0.0; w.blocks]).max_iters(left);
                    match target {
                        Some(t) => s.target_cost(t),
                        None => s,
                    }
                })
                .run();
            runs += 1;
            // A failed run (its line search) still evaluated points: its best is kept.
            let used = result.as_ref().map_or(10, |r| r.state().get_iter()).max(1);
            left = left.saturating_sub(used);
            let now = best.lock().expect("not poisoned").1;
            let gained = cost - now;
            cost = now;
            if target.is_some_and(|t| cost <= t) || gained <= 1e-12 * (1.0 + cost.abs()) {
                break;
            }
        }
        let (controls, cost) = best.into_inner().expect("not poisoned");
        Minimised {
            cost,
            gradient_norm: norm(&self.cost_and_gradient(&controls).1),
            runs,
            controls,
        }
    }
}

/// The Euclidean norm.
fn norm(v: &[f64]) -> f64 {
    v.iter().map(|g| g * g).sum::<f64>().sqrt()
}

/// The end of one [`ControlProblem::minimise`].
#[derive(Debug, Clone, PartialEq)]
pub struct Minimised {
    /// The best controls found (one per step).
    pub controls: Vec<f64>,
    /// Their objective.
    pub cost: f64,
    /// The norm of the objective's gradient over every step's control there (the controls are
    /// unconstrained angles, so this is the projected gradient of the discrete problem): 0 at
    /// a stationary point.
    pub gradient_norm: f64,
    /// L-BFGS runs it took (each restart from the best point with fresh memory).
    pub runs: usize,
}

/// The objective of one L-BFGS run for `argmin`, `u_k = origin_k + phi_{k / block}` (the
/// origin: the best controls so far), keeping the best controls evaluated.
struct Wrapper<'a> {
    problem: &'a ControlProblem,
    block: usize,
    blocks: usize,
    origin: Vec<f64>,
    best: &'a std::sync::Mutex<(Vec<f64>, f64)>,
}

impl Wrapper<'_> {
    /// Objective and gradient in the run's parameters; records the best controls.
    fn evaluate(&self, phi: &[f64]) -> (f64, Vec<f64>) {
        let u: Vec<f64> = (self.origin.iter().enumerate())
            .map(|(k, o)| o + phi[k / self.block])
            .collect();
        let (j, g) = self.problem.cost_and_gradient(&u);
        let mut gp = vec![0.0; phi.len()];
        for (k, gk) in g.iter().enumerate() {
            gp[k / self.block] += gk;
        }
        let mut best = self.best.lock().expect("not poisoned");
        if j < best.1 {
            *best = (u, j);
        }
        (j, gp)
    }
}

impl CostFunction for &Wrapper<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, p: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        Ok(self.evaluate(p).0)
    }
}

impl Gradient for &Wrapper<'_> {
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;
    fn gradient(&self, p: &Vec<f64>) -> Result<Vec<f64>, argmin::core::Error> {
        Ok(self.evaluate(p).1)
    }
}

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
    /// A kinematic vehicle among forecast land: the earliest arrival of the land-aware grid
    /// search ([`crate::control::grid_search`]), whose route is one of the starts (`None`
    /// otherwise, or where it finds no route within the horizon).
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
}

impl Certificate {
    /// The cost difference within which two starts agree (issue #20's tolerance).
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
        format!(
            "optimiser certificate: all surrogate starts end within {} of the optimum on {agree} of {n} states (largest spread {spread:.4}); gradient norm at the optimum median {:.1e}, largest {:.1e}; minimum time one step sooner not reached by any start on {checked} of {n} states (the others never reach or reach at once)",
            Self::AGREEMENT,
            norms.get(n / 2).copied().unwrap_or(0.0),
            norms.last().copied().unwrap_or(0.0),
        )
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

/// Settings of the optimiser.
#[derive(Debug, Clone, Copy)]
pub struct OptimiserSettings {
    /// L-BFGS iterations per start, surrogate problem.
    pub surrogate_iters: u64,
    /// L-BFGS iterations per start and step count, minimum time, during the bisection.
    pub reach_iters: u64,
    /// L-BFGS iterations per start for the final checks of the minimum time: one step fewer
    /// than the bisection's answer is tried again with these (and taken when it succeeds).
    pub polish_iters: u64,
}

impl Default for OptimiserSettings {
    fn default() -> Self {
        OptimiserSettings {
            surrogate_iters: 3000,
            reach_iters: 150,
            polish_iters: 2000,
        }
    }
}

/// The optimum of both problems for one state, from the given starting control sequences.
pub fn optimise_state(
    initial: &State,
    starts: &[Vec<f64>],
    protocol: &Protocol,
    settings: &OptimiserSettings,
) -> StateOptimum {
    let grid = &protocol.grid;
    let (t0, dt) = (grid.t0, grid.dt);
    let dynamics = &protocol.dynamics;
    let obstacles = &protocol.obstacles[..];
    let target = protocol.target;
    let barrier = Barrier::of(protocol);
    let score = |u: &[f64]| {
        surrogate_cost(
            &simulate_controls_among(initial, u, dynamics, obstacles, t0, dt),
            &protocol.cost,
            target,
            grid,
        )
    };
    // Surrogate problem.
    let sp = ControlProblem {
        dynamics: dynamics.clone(),
        initial: *initial,
        t0,
        dt,
        target,
        objective: Objective::Surrogate {
            weights: simpson_weights(&grid.nodes()),
            cost: protocol.cost,
        },
        barrier: barrier.clone(),
    };
    let mut best: Option<(Vec<f64>, f64)> = None;
    let mut finals = Vec::with_capacity(starts.len());
    for s in starts {
        let u = sp.minimise(s, settings.surrogate_iters, None).controls;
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
    let (surrogate_controls, surrogate) = best.expect("at least one start");
    let worst = finals.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let gradient_norm = norm(&sp.cost_and_gradient(&surrogate_controls).1);
    // Minimum time: M steps are feasible when some controls bring d(s_M) below the radius
    // before any collision.
    let r2 = protocol.radius * protocol.radius;
    let reach_steps = |u: &[f64]| -> Option<usize> {
        let t = simulate_controls_among(initial, u, dynamics, obstacles, t0, dt);
        let stop = t.contact_index().unwrap_or(usize::MAX);
        t.states[1..]
            .iter()
            .enumerate()
            .position(|(k, s)| {
                k + 1 < stop && (s[0] - target[0]).powi(2) + (s[1] - target[1]).powi(2) < r2
            })
            .map(|k| k + 1)
    };
    let mut pool: Vec<Vec<f64>> = starts.to_vec();
    pool.push(surrogate_controls.clone());
    let mut feasible: Option<(usize, Vec<f64>)> = pool
        .iter()
        .filter_map(|u| reach_steps(u).map(|m| (m, u[..m].to_vec())))
        .min_by_key(|(m, _)| *m);
    // Minimises the final distance after `m` steps from each start of `pool` in turn: the
    // first controls that reach within `m` steps, or the least final distance found.
    let try_steps = |m: usize, pool: &[Vec<f64>], iters: u64| -> Result<Vec<f64>, f64> {
        let p = ControlProblem {
            dynamics: dynamics.clone(),
            initial: *initial,
            t0,
            dt,
            target,
            objective: Objective::FinalDistance,
            barrier: barrier.clone(),
        };
        let mut closest = f64::INFINITY;
        for s in pool {
            let mut u: Vec<f64> = s.iter().take(m).cloned().collect();
            let last = u.last().copied().unwrap_or(0.0);
            u.resize(m, last);
            let found = p.minimise(&u, iters, Some(r2 * (1.0 - 1e-9)));
            if reach_steps(&found.controls).is_some_and(|k| k <= m) {
                return Ok(found.controls);
            }
            closest = closest.min(found.cost.sqrt());
        }
        Err(closest)
    };
    if feasible.is_none()
        && let Ok(u) = try_steps(grid.steps, &pool, settings.reach_iters)
    {
        let m = reach_steps(&u).expect("feasible");
        feasible = Some((m, u[..m].to_vec()));
    }
    let mut closest_one_step_sooner = None;
    let (reach_controls, reach) = match feasible {
        None => (surrogate_controls.clone(), grid.step_time(grid.steps - 1)),
        Some((mut hi, mut hu)) => {
            // Bisection on the number of steps: lo infeasible, hi feasible.
            let mut lo = 0usize;
            while hi - lo > 1 {
                let mid = (lo + hi) / 2;
                let mut p2 = vec![hu.clone()];
                p2.extend(pool.iter().cloned());
                match try_steps(mid, &p2, settings.reach_iters) {
                    Ok(u) => {
                        let m = reach_steps(&u).expect("feasible").min(mid);
                        hi = m;
                        hu = u[..m].to_vec();
                    }
                    Err(_) => lo = mid,
                }
            }
            // The check: one step fewer, from every start (the answer's own controls
            // first), minimised for longer; taken while it succeeds.
            while hi > 1 {
                let mut p2 = vec![hu.clone()];
                p2.extend(pool.iter().cloned());
                match try_steps(hi - 1, &p2, settings.polish_iters) {
                    Ok(u) => {
                        let m = reach_steps(&u).expect("feasible").min(hi - 1);
                        hi = m;
                        hu = u[..m].to_vec();
                    }
                    Err(d) => {
                        closest_one_step_sooner = Some(d);
                        break;
                    }
                }
            }
            let t = reach_time(
                &simulate_controls_among(initial, &hu, dynamics, obstacles, t0, dt),
                target,
                protocol.radius,
                &crate::control::simulate::TimeGrid {
                    steps: hu.len().max(1),
                    ..*grid
                },
            );
            (hu, t)
        }
    };
    let best = simulate_controls_among(initial, &surrogate_controls, dynamics, obstacles, t0, dt);
    let surrogate_reach_time =
        crate::control::evaluate::reach_time(&best, target, protocol.radius, grid);
    StateOptimum {
        surrogate,
        surrogate_controls,
        surrogate_reach_time,
        reach_time: reach,
        reach_controls,
        collided: best.collision.is_some(),
        grid_search: None,
        certificate: Certificate {
            gradient_norm,
            starts: finals.len(),
            agreeing: finals
                .iter()
                .filter(|&&j| j <= surrogate + Certificate::AGREEMENT)
                .count(),
            spread: worst - surrogate,
            closest_one_step_sooner,
        },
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
            // A kinematic vehicle among forecast land: the grid search's route.
            let route = crate::control::grid_search::kinematic_route(s, protocol);
            if let Some(r) = &route {
                starts.push(crate::control::grid_search::route_controls(s, r, protocol));
            }
            let mut o = optimise_state(s, &starts, protocol, settings);
            o.grid_search = route.map(|r| r.arrival);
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

/// Follows the waypoint `via` until within `reach` of it, then heads for the target.
struct ViaPoint {
    via: Point,
    reach: f64,
    target: Point,
}

/// The control sequences of the `keep` best-scoring waypoint detours from `initial` (see the
/// module docs); none without obstacles.
fn detour_starts(initial: &State, protocol: &Protocol, keep: usize) -> Vec<Vec<f64>> {
    if protocol.obstacles.is_empty() {
        return Vec::new();
    }
    let l = protocol.length_scale();
    let mut found: Vec<(f64, Vec<f64>)> = Vec::new();
    for o in &protocol.obstacles {
        let [[x0, x1], [y0, y1]] = o.bounding_box();
        for via in [
            [x0 - l, y0 - l],
            [x0 - l, y1 + l],
            [x1 + l, y0 - l],
            [x1 + l, y1 + l],
        ] {
            let p = ViaPoint {
                via,
                reach: l,
                target: protocol.target,
            };
            let (controls, t) = p.run(initial, protocol);
            if t.collision.is_none() {
                found.push((protocol.score(&t).0, controls));
            }
        }
    }
    found.sort_by(|a, b| a.0.total_cmp(&b.0));
    found.into_iter().take(keep).map(|f| f.1).collect()
}

impl ViaPoint {
    /// The closed-loop controls and trajectory on the protocol's grid.
    fn run(&self, initial: &State, protocol: &Protocol) -> (Vec<f64>, Trajectory) {
        let mut s = *initial;
        let mut passed = false;
        let mut controls = Vec::with_capacity(protocol.grid.steps);
        for k in 0..protocol.grid.steps {
            if !passed && (s[0] - self.via[0]).hypot(s[1] - self.via[1]) < self.reach {
                passed = true;
            }
            let aim = if passed { self.target } else { self.via };
            let u = (aim[1] - s[1]).atan2(aim[0] - s[0]);
            controls.push(u);
            s = protocol
                .dynamics
                .euler_step(&s, protocol.grid.step_time(k), u, protocol.grid.dt);
        }
        let t = simulate_controls_among(
            initial,
            &controls,
            &protocol.dynamics,
            &protocol.obstacles,
            protocol.grid.t0,
            protocol.grid.dt,
        );
        (controls, t)
    }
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
        .map(|(o, s)| {
            simulate_controls_among(
                s,
                &o.surrogate_controls,
                &protocol.dynamics,
                &protocol.obstacles,
                protocol.grid.t0,
                protocol.grid.dt,
            )
        })
        .collect()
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
        collisions: crate::control::evaluate::Collisions {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::disturbance::{Disturbance, DisturbanceName};

    #[test]
    fn adjoint_gradient_matches_finite_differences() {
        for name in [
            DisturbanceName::Swirl,
            DisturbanceName::Current,
            DisturbanceName::Constant,
        ] {
            for kinematic in [false, true] {
                let mut protocol = Protocol::paper(Dynamics::new(Disturbance::preset(name)));
                if kinematic {
                    // The kinematic vehicle in the same field (read as a water velocity).
                    protocol.dynamics = Dynamics::kinematic(0.8, Disturbance::preset(name));
                }
                let grid = protocol.grid;
                for objective in [
                    Objective::Surrogate {
                        weights: simpson_weights(&grid.nodes()),
                        cost: protocol.cost,
                    },
                    // A sharper training cost with the authors' smooth term blended in.
                    Objective::Surrogate {
                        weights: simpson_weights(&grid.nodes()),
                        cost: crate::model::problem::RunningCost {
                            gain: 5.0,
                            threshold: 0.5,
                            blend: 0.5,
                        },
                    },
                    Objective::FinalDistance,
                ] {
                    let p = ControlProblem {
                        dynamics: protocol.dynamics.clone(),
                        initial: if kinematic {
                            [1.5, 1.0, 0.0, 0.0]
                        } else {
                            [1.5, 1.0, 0.3, -0.2]
                        },
                        t0: 1e-10,
                        dt: 0.01,
                        target: [0.0, 0.0],
                        objective,
                        barrier: Barrier::default(),
                    };
                    // Roughly towards the origin, where L is not saturated and the gradient is large.
                    let u: Vec<f64> = (0..1000)
                        .map(|k| -2.55 + 0.3 * (0.01 * k as f64).sin())
                        .collect();
                    let (_, g) = p.cost_and_gradient(&u);
                    let scale = g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                    for k in [0, 1, 457, 998, 999] {
                        // Five-point stencil: truncation O(h^4) and round-off both far below 1e-6.
                        let h = 1e-3;
                        let at = |d: f64| {
                            let mut v = u.clone();
                            v[k] += d;
                            p.cost_and_gradient(&v).0
                        };
                        let fd =
                            (8.0 * (at(h) - at(-h)) - (at(2.0 * h) - at(-2.0 * h))) / (12.0 * h);
                        let err = (fd - g[k]).abs() / g[k].abs().max(1e-3 * scale);
                        assert!(
                            err < 1e-6,
                            "{name:?} kinematic {kinematic} step {k}: fd {fd} vs adjoint {}",
                            g[k]
                        );
                    }
                }
            }
        }
    }

    /// Closed form: no disturbance, zero initial velocity at distance D, full thrust towards
    /// the origin. With `v_{k+1} = (1 - kf dt) v_k + dt` and `d_{k+1} = d_k - dt v_k`, the first
    /// `M` with `d_M < 0.5` is the minimum (thrust along the line of sight is optimal for a
    /// double integrator with linear drag starting at rest).
    fn closed_form_steps(distance: f64, kf: f64, dt: f64) -> usize {
        let (mut d, mut v) = (distance, 0.0);
        let mut m = 0;
        while d >= 0.5 {
            d -= dt * v;
            v = (1.0 - kf * dt) * v + dt;
            m += 1;
        }
        m
    }

    #[test]
    fn minimum_time_matches_the_closed_form() {
        for kf in [0.5, 0.0] {
            let dynamics = Dynamics {
                friction: kf,
                ..Dynamics::new(Disturbance::None)
            };
            let protocol = Protocol::paper(dynamics);
            for s in [[4.0f64, 3.0, 0.0, 0.0], [-2.0, 0.5, 0.0, 0.0]] {
                let m = closed_form_steps(s[0].hypot(s[1]), kf, 0.01);
                let want = protocol.grid.step_time(m - 1);
                let o = optimise(&[s], &protocol, &[], &OptimiserSettings::default(), false);
                assert!(
                    (o[0].reach_time - want).abs() < 1e-9,
                    "kf {kf} {s:?}: {} vs closed form {want}",
                    o[0].reach_time
                );
                // One step sooner no start came within the radius.
                let closest = o[0].certificate.closest_one_step_sooner.unwrap();
                assert!((0.5..0.6).contains(&closest), "{closest}");
                let c = o[0].certificate;
                assert!(c.starts >= 1 && c.agreeing >= 1 && c.agreeing <= c.starts);
                assert!(c.spread >= 0.0 && c.gradient_norm.is_finite());
            }
        }
    }

    /// `minimise` returns the best point it evaluated (never worse than its start, its cost
    /// that of its controls), more iterations never end worse, and with the default budget it
    /// ends at a stationary point; blocks give piecewise-constant controls no better than the
    /// full problem's optimum.
    #[test]
    fn minimise_keeps_its_best_point_and_ends_stationary() {
        let protocol = Protocol::paper(Dynamics::new(Disturbance::preset(DisturbanceName::Swirl)));
        let grid = protocol.grid;
        let p = ControlProblem {
            dynamics: protocol.dynamics.clone(),
            initial: [6.0, 2.0, -1.0, 1.5],
            t0: 1e-10,
            dt: 0.01,
            target: [0.0, 0.0],
            objective: Objective::Surrogate {
                weights: simpson_weights(&grid.nodes()),
                cost: protocol.cost,
            },
            barrier: Barrier::default(),
        };
        // Towards the target's side, a poor start.
        let start = vec![std::f64::consts::PI; 1000];
        let j0 = p.cost_and_gradient(&start).0;
        let short = p.minimise(&start, 5, None);
        assert!(short.cost < j0 - 0.1, "{} vs {j0}", short.cost);
        assert_eq!(short.cost, p.cost_and_gradient(&short.controls).0);
        let long = p.minimise(&start, OptimiserSettings::default().surrogate_iters, None);
        assert!(long.cost <= short.cost);
        assert_eq!(long.cost, p.cost_and_gradient(&long.controls).0);
        // From J = 10.00 (driving away) to 4.36; the gradient's norm from 3.2e-2 after five
        // iterations to 9.1e-3.
        assert!(long.cost < 4.5, "{}", long.cost);
        assert!(long.gradient_norm < 0.5 * norm(&p.cost_and_gradient(&short.controls).1));
        assert!(long.gradient_norm < 2e-2, "{}", long.gradient_norm);
        let blocks = p.minimise_blocks(&start, 25, 500, None);
        assert!(
            blocks
                .controls
                .chunks(25)
                .all(|c| c.iter().all(|u| *u == c[0]))
        );
        assert!(blocks.cost >= long.cost - 1e-9);
        assert!(blocks.cost < j0);
        // A target stops it as soon as it is met.
        let met = p.minimise(&start, 3000, Some(j0 - 0.05));
        assert!(met.cost <= j0 - 0.05 && met.cost > long.cost);
    }

    /// The certificate's summary counts agreeing states, the largest spread, the median and
    /// the largest gradient norm, and the states whose minimum time was checked.
    #[test]
    fn certificate_summary_counts_by_hand() {
        let c = |agreeing, spread, gradient_norm, closest| Certificate {
            gradient_norm,
            starts: 3,
            agreeing,
            spread,
            closest_one_step_sooner: closest,
        };
        let s = Certificate::summary(&[
            c(3, 0.001, 1e-3, Some(0.52)),
            c(2, 0.02, 4e-3, None),
            c(3, 0.0, 2e-3, Some(0.6)),
        ]);
        assert!(
            s.contains("on 2 of 3 states (largest spread 0.0200)"),
            "{s}"
        );
        assert!(s.contains("median 2.0e-3, largest 4.0e-3"), "{s}");
        assert!(s.contains("on 2 of 3 states (the others"), "{s}");
    }

    #[test]
    fn optimum_is_no_worse_than_the_baseline() {
        let protocol = Protocol::paper(Dynamics::new(Disturbance::preset(DisturbanceName::Swirl)));
        let states = [[6.0, 2.0, -1.0, 1.5], [-3.0, -7.0, 0.5, 0.0]];
        let o = optimise(
            &states,
            &protocol,
            &[],
            &OptimiserSettings::default(),
            false,
        );
        let b = crate::control::evaluate::evaluate(&states, &protocol, &protocol.baseline());
        for i in 0..2 {
            assert!(o[i].surrogate <= b.evaluation.surrogate.J_baseline[i] + 1e-9);
            assert!(o[i].reach_time <= b.evaluation.original.J_baseline[i] + 1e-9);
            // The reach time of the surrogate-optimal controls, recomputed independently, is
            // what the optimum records, and the minimum reach time is no later.
            let t = crate::control::evaluate::reach_time(
                &simulate_controls_among(
                    &states[i],
                    &o[i].surrogate_controls,
                    &protocol.dynamics,
                    &[],
                    1e-10,
                    0.01,
                ),
                [0.0, 0.0],
                0.5,
                &protocol.grid,
            );
            assert_eq!(o[i].surrogate_reach_time, t);
            assert!(t > 0.5 && t < 9.99, "{t}");
            assert!(o[i].reach_time <= t + 1e-12);
            assert!(
                o[i].surrogate < b.evaluation.surrogate.J_baseline[i] - 0.01,
                "the optimiser should improve on the baseline"
            );
        }
    }

    /// A wall across the straight path: the optimum goes around it (no collision in either
    /// problem), arriving later than without the wall but within the horizon, and never worse
    /// than the baseline (which hits the wall).
    #[test]
    fn the_optimum_goes_around_an_obstacle() {
        let free = Protocol::paper(Dynamics::new(Disturbance::None));
        let mut walled = free.clone();
        walled.obstacles = vec![Obstacle::Polygon {
            vertices: vec![[2.0, -1.5], [2.3, -1.5], [2.3, 1.5], [2.0, 1.5]],
        }];
        let s = [[5.0, 0.0, 0.0, 0.0]];
        let settings = OptimiserSettings::default();
        let a = optimise(&s, &free, &[], &settings, false);
        let b = optimise(&s, &walled, &[], &settings, false);
        let base = crate::control::evaluate::evaluate(&s, &walled, &walled.baseline());
        assert_eq!(base.evaluation.collisions.baseline, 1);
        for u in [&b[0].surrogate_controls, &b[0].reach_controls] {
            let t =
                simulate_controls_among(&s[0], u, &walled.dynamics, &walled.obstacles, 1e-10, 0.01);
            assert_eq!(t.collision, None);
        }
        assert!(
            b[0].reach_time > a[0].reach_time + 0.1,
            "{} vs {}",
            b[0].reach_time,
            a[0].reach_time
        );
        assert!(b[0].reach_time < 9.0, "{}", b[0].reach_time);
        assert!(b[0].surrogate < base.evaluation.surrogate.J_baseline[0] - 0.1);
        assert!(
            b[0].surrogate > a[0].surrogate,
            "{} vs {}",
            b[0].surrogate,
            a[0].surrogate
        );
        // From rest on the line through the target the baseline's controls are a critical
        // point of the objective (the lateral gradient vanishes by symmetry); the perturbed
        // start leaves it.
        let free_base = crate::control::evaluate::evaluate(&s, &free, &free.baseline());
        assert!(
            a[0].surrogate < free_base.evaluation.surrogate.J_baseline[0] - 1.0,
            "{} vs baseline {}",
            a[0].surrogate,
            free_base.evaluation.surrogate.J_baseline[0]
        );
    }

    /// The barrier's part of the adjoint gradient against finite differences, for a
    /// trajectory that runs through the margin of a circle.
    #[test]
    fn barrier_gradient_matches_finite_differences() {
        let mut protocol =
            Protocol::paper(Dynamics::new(Disturbance::preset(DisturbanceName::Swirl)));
        let initial = [1.5, 1.0, 0.3, -0.2];
        let u: Vec<f64> = (0..150)
            .map(|k| -2.55 + 0.3 * (0.03 * k as f64).sin())
            .collect();
        // A circle whose edge passes 0.01 m from the middle of the trajectory (inside the
        // barrier's margin of 0.05 m).
        let mid = simulate_controls(&initial, &u, &protocol.dynamics, 1e-10, 0.01)[75];
        protocol.obstacles = vec![Obstacle::Circle {
            centre: [mid[0] + 0.31, mid[1]],
            radius: 0.3,
        }];
        let p = ControlProblem {
            dynamics: protocol.dynamics.clone(),
            initial,
            t0: 1e-10,
            dt: 0.01,
            target: [0.0, 0.0],
            objective: Objective::FinalDistance,
            barrier: Barrier::of(&protocol),
        };
        let states = simulate_controls(&p.initial, &u, &p.dynamics, 1e-10, 0.01);
        assert!(
            states
                .iter()
                .any(|s| protocol.obstacles[0].signed_distance([s[0], s[1]]) < p.barrier.margin),
            "the test trajectory must enter the barrier's margin"
        );
        let (_, g) = p.cost_and_gradient(&u);
        let scale = g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for k in [0, 40, 80, 120, 149] {
            let h = 1e-4;
            let at = |d: f64| {
                let mut v = u.clone();
                v[k] += d;
                p.cost_and_gradient(&v).0
            };
            let fd = (8.0 * (at(h) - at(-h)) - (at(2.0 * h) - at(-2.0 * h))) / (12.0 * h);
            let err = (fd - g[k]).abs() / g[k].abs().max(1e-3 * scale);
            assert!(err < 1e-5, "step {k}: fd {fd} vs adjoint {}", g[k]);
        }
    }
}
