//! The control problem over a whole control sequence: its objective (the surrogate cost or
//! the final distance), the obstacles' exterior penalty, the cost and its exact gradient by
//! the discrete adjoint, and L-BFGS (`argmin`) on it (the examples' independent check; the
//! optimiser itself is DDP, `ddp.rs`).

use crate::control::protocol::Protocol;
use crate::control::simulate::simulate_controls;
use crate::model::obstacle::{Obstacle, Point};
use crate::model::vehicle::{Dynamics, State};
use argmin::core::{CostFunction, Executor, Gradient, State as _};
use argmin::solver::linesearch::MoreThuenteLineSearch;
use argmin::solver::quasinewton::LBFGS;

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

    /// `(sum_j max(0, m - sd_j(p))^2 mu, its gradient in p, its Gauss-Newton Hessian
    /// 2 mu sum_j grad sd_j grad sd_j^T over the active j)` (per second).
    fn at(&self, p: Point) -> (f64, [f64; 2], [[f64; 2]; 2]) {
        let mut v = 0.0;
        let mut g = [0.0; 2];
        let mut h = [[0.0; 2]; 2];
        for o in &self.obstacles {
            let (sd, gs) = o.signed_distance_and_gradient(p);
            let e = self.margin - sd;
            if e > 0.0 {
                v += self.weight * e * e;
                for i in 0..2 {
                    g[i] -= 2.0 * self.weight * e * gs[i];
                    for j in 0..2 {
                        h[i][j] += 2.0 * self.weight * gs[i] * gs[j];
                    }
                }
            }
        }
        (v, g, h)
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

/// One node's term of the objective: its value, gradient and Hessian in the state.
#[derive(Debug, Clone, Copy)]
pub(super) struct Node {
    /// The term.
    pub j: f64,
    /// Its gradient in `s_k`.
    pub g: [f64; 4],
    /// Its Hessian in `s_k`, convexified (positive semi-definite): the surrogate's radial
    /// curvature `max(L'', 0)`, the barrier's Gauss-Newton part.
    pub h: [[f64; 4]; 4],
}

impl ControlProblem {
    /// `objective` from `initial` on `protocol`'s dynamics, target and time grid, its obstacles
    /// penalised by [`Barrier::of`].
    pub fn of(protocol: &Protocol, initial: &State, objective: Objective) -> Self {
        ControlProblem {
            dynamics: protocol.dynamics.clone(),
            initial: *initial,
            t0: protocol.grid.t0,
            dt: protocol.grid.dt,
            target: protocol.target,
            objective,
            barrier: Barrier::of(protocol),
        }
    }

    /// Node `k`'s term of the objective at state `s` (`n` controls in all): the surrogate's
    /// `w_k L(d)` with gradient `w_k L'(d) e / d` and Hessian
    /// `w_k (max(L''(d), 0) e e^T / d^2 + L'(d) / d (I - e e^T / d^2))` (`e = p - p_T`; `L'' < 0`
    /// beyond the threshold, left out so that DDP's model stays convex), or at `k = n`
    /// the final distance `|e|^2` (gradient `2 e`, Hessian `2 I`); plus for `k > 0` the
    /// barrier `dt P(p)`.
    pub(super) fn node(&self, k: usize, s: &State, n: usize) -> Node {
        let (ex, ey) = (s[0] - self.target[0], s[1] - self.target[1]);
        let mut node = Node {
            j: 0.0,
            g: [0.0; 4],
            h: [[0.0; 4]; 4],
        };
        match &self.objective {
            Objective::Surrogate { weights, cost } => {
                let w = weights[k];
                let d = (ex * ex + ey * ey).sqrt();
                let [l, slope, curvature] = cost.derivatives(d);
                node.j = w * l;
                // dL/dx = L'(d) (x - x_T) / d (and 0 at the target, where L is least).
                if d > 0.0 {
                    let (ux, uy) = (ex / d, ey / d);
                    let (radial, tangential) = (w * curvature.max(0.0), w * slope / d);
                    node.g = [w * slope * ux, w * slope * uy, 0.0, 0.0];
                    node.h[0][0] = radial * ux * ux + tangential * (1.0 - ux * ux);
                    node.h[1][1] = radial * uy * uy + tangential * (1.0 - uy * uy);
                    node.h[0][1] = (radial - tangential) * ux * uy;
                    node.h[1][0] = node.h[0][1];
                }
            }
            Objective::FinalDistance => {
                if k == n {
                    node.j = ex * ex + ey * ey;
                    node.g = [2.0 * ex, 2.0 * ey, 0.0, 0.0];
                    node.h[0][0] = 2.0;
                    node.h[1][1] = 2.0;
                }
            }
        }
        if k > 0 && !self.barrier.obstacles.is_empty() {
            let (b, gb, hb) = self.barrier.at([s[0], s[1]]);
            node.j += self.dt * b;
            for i in 0..2 {
                node.g[i] += self.dt * gb[i];
                for j in 0..2 {
                    node.h[i][j] += self.dt * hb[i][j];
                }
            }
        }
        node
    }

    /// Objective and its exact gradient by the discrete adjoint (see the module docs).
    pub fn cost_and_gradient(&self, controls: &[f64]) -> (f64, Vec<f64>) {
        let states = simulate_controls(&self.initial, controls, &self.dynamics, self.t0, self.dt);
        let n = controls.len();
        let local = |k: usize| self.node(k, &states[k], n);
        let Node {
            mut j, g: mut lam, ..
        } = local(n);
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
            let Node { j: jk, g: gk, .. } = local(k);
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
pub(super) fn norm(v: &[f64]) -> f64 {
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
