//! Optimal control problems: the surrogate fixed-horizon problem solved by DGM (eqs. 12–15) and
//! the original minimum-time problem (eq. 10) that the controller is judged on.

use crate::model::obstacle::{Avoidance, Obstacle, Point};
use crate::model::vehicle::{Dynamics, State, distance_to};
use serde::{Deserialize, Serialize};

/// The running cost of the surrogate problem: `L(s) = tanh(k (d - d_th)) + b tanh(d - d_th)`,
/// `d` the distance to the target (the origin in the paper). The paper's text (eq. 12) has `tanh(d)`; the authors' code, and so
/// their tables, use `k = 1`, `d_th = 0.5`, `b = 0`. A training cost may differ:
/// a sharp `k` for an earlier arrival, and a blend `b > 0` of the authors' smooth pull towards
/// the centre on top of it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunningCost {
    /// Gain `k` inside the tanh.
    pub gain: f64,
    /// Distance threshold `d_th` (m) at which the cost changes sign.
    pub threshold: f64,
    /// Weight `b` of the added smooth term `b tanh(d - d_th)` (0 in the authors' cost; absent
    /// in files written before it existed).
    #[serde(default)]
    pub blend: f64,
}

impl Default for RunningCost {
    fn default() -> Self {
        RunningCost {
            gain: 1.0,
            threshold: 0.5,
            blend: 0.0,
        }
    }
}

impl RunningCost {
    /// `L(s) = tanh(k (d - d_th)) + b tanh(d - d_th)` with `d` the distance to `target`.
    pub fn at(&self, state: &State, target: Point) -> f64 {
        self.of_distance(distance_to(state, target))
    }

    /// The least upper bound of `L`, `1 + b` (as `d` grows): what a collided trajectory pays
    /// from the collision on.
    pub fn supremum(&self) -> f64 {
        1.0 + self.blend
    }

    /// `L` as a function of the distance `d`.
    pub fn of_distance(&self, d: f64) -> f64 {
        let x = d - self.threshold;
        (self.gain * x).tanh() + self.blend * x.tanh()
    }

    /// `dL/dd = k (1 - tanh^2(k (d - d_th))) + b (1 - tanh^2(d - d_th))`.
    pub fn slope(&self, d: f64) -> f64 {
        self.derivatives(d)[1]
    }

    /// `[L(d), dL/dd, d^2L/dd^2]` from one evaluation of each `tanh`, the curvature
    /// `-2 k^2 tanh(k x) (1 - tanh^2(k x)) - 2 b tanh(x) (1 - tanh^2(x))` (`x = d - d_th`) for
    /// the optimiser's second-order steps.
    pub fn derivatives(&self, d: f64) -> [f64; 3] {
        let x = d - self.threshold;
        let sharp = (self.gain * x).tanh();
        // The authors' cost has no blend: one tanh.
        let smooth = if self.blend == 0.0 { 0.0 } else { x.tanh() };
        let (s2, m2) = (1.0 - sharp * sharp, 1.0 - smooth * smooth);
        [
            sharp + self.blend * smooth,
            self.gain * s2 + self.blend * m2,
            -2.0 * self.gain * self.gain * sharp * s2 - 2.0 * self.blend * smooth * m2,
        ]
    }
}

/// What the value network is trained to be.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrainingObjective {
    /// The surrogate cost-to-go of eq. (12), `V(t, s) = min int_t^T L(s) dt` (the paper).
    #[default]
    Surrogate,
    /// The reach value (a Mayer problem): `W(t, s) = min over controls of (d(T) - r)`, the
    /// smallest distance to the target disc's edge the vehicle can be at at the horizon
    /// (negative inside the disc). It solves `W_t + min_theta W_s . (f + B u) = 0` (no running
    /// cost) with `W(T, s) = d - r`: a terminal value that says where the target is at every
    /// point, no boundary, and a value as continuous as the dynamics (the minimum time has a
    /// jump at the disc for outward velocities). The minimum time to reach the disc from `s`
    /// is its first zero in the time to go, `tau(s) = min { h >= 0 : W(T - h, s) <= 0 }` (the
    /// disc can be reached within `h` exactly when some path is in it at `h`), and the
    /// time-optimal control at `s` is eq. (15) on `W`'s gradient at `(T - tau(s), s)`: the path
    /// that ends on the disc's edge at `T` from the time `T - tau`
    /// ([`crate::control::policy::DgmPolicy`]'s level-set controller).
    Reach,
}

/// The surrogate problem (eq. 12): minimise `J = int_t^T (L(s) + L_obs(s)) dt` with terminal
/// cost 0 over the fixed horizon `T`; `L_obs` is the obstacles' penalty ([`Avoidance`], 0
/// without obstacles). With [`TrainingObjective::Reach`] the same form serves the reach value:
/// no running cost, the terminal cost `d - r`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SurrogateProblem {
    /// Vehicle and disturbance.
    pub dynamics: Dynamics,
    /// Running cost `L`.
    pub cost: RunningCost,
    /// Horizon `T` (s); the authors use 10.
    pub horizon: f64,
    /// The target point (m) the distance `d` is measured to; the paper's is the origin.
    pub target: Point,
    /// Regions to keep out of.
    pub obstacles: Vec<Obstacle>,
    /// Their penalty in the running cost.
    pub avoidance: Avoidance,
    /// What the value is: the surrogate cost-to-go (the paper) or the reach value.
    #[serde(default)]
    pub objective: TrainingObjective,
    /// The target disc's radius (m): in the reach value's terminal cost `d - r`.
    #[serde(default = "default_radius")]
    pub radius: f64,
}

fn default_radius() -> f64 {
    0.5
}

/// The result of minimising the Hamiltonian over the control analytically.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HamiltonianMin {
    /// `min_theta [V_s . (f(s) + B u(theta))] + L(s)` (without `V_t`).
    pub value: f64,
    /// The minimiser `theta* = atan2(-V_vy, -V_vx)` (eq. 15).
    pub control: f64,
}

/// The optimal control for a value gradient, eq. (15): `theta* = atan2(-dV/dvy, -dV/dvx)`.
/// `min_theta a (V_vx cos theta + V_vy sin theta) = -a sqrt(V_vx^2 + V_vy^2)`, attained there
/// (eq. 14); the thrust `a > 0` does not move the minimiser.
pub fn optimal_control(dv_dvx: f64, dv_dvy: f64) -> f64 {
    (-dv_dvy).atan2(-dv_dvx)
}

impl SurrogateProblem {
    /// The authors' surrogate problem for the given dynamics (`k = 1`, `d_th = 0.5`, `T = 10`,
    /// the target at the origin, no obstacles).
    pub fn new(dynamics: Dynamics) -> Self {
        SurrogateProblem {
            dynamics,
            cost: RunningCost::default(),
            horizon: 10.0,
            target: [0.0, 0.0],
            obstacles: Vec::new(),
            avoidance: Avoidance::default(),
            objective: TrainingObjective::Surrogate,
            radius: 0.5,
        }
    }

    /// The running cost without the obstacles' penalty: `L(s)` for the surrogate, 0 for
    /// [`TrainingObjective::Reach`].
    pub fn objective_cost(&self, state: &State) -> f64 {
        self.objective_cost_to(state, self.target)
    }

    /// [`SurrogateProblem::objective_cost`] with the distance measured to `target` (a
    /// conditioned network's training point's own target).
    pub fn objective_cost_to(&self, state: &State, target: Point) -> f64 {
        match self.objective {
            TrainingObjective::Surrogate => self.cost.at(state, target),
            TrainingObjective::Reach => 0.0,
        }
    }

    /// The whole running cost `L(s) + L_obs(s)` (the penalty only with obstacles), `L` as in
    /// [`SurrogateProblem::objective_cost`].
    pub fn running_cost(&self, state: &State) -> f64 {
        self.running_cost_to(state, self.target)
    }

    /// [`SurrogateProblem::running_cost`] with `L` measured to `target`.
    pub fn running_cost_to(&self, state: &State, target: Point) -> f64 {
        let l = self.objective_cost_to(state, target);
        if self.obstacles.is_empty() {
            l
        } else {
            l + self
                .avoidance
                .penalty(&self.obstacles, [state[0], state[1]])
        }
    }

    /// Terminal cost `K(s)`: 0 for the surrogate (eq. 12), `d - r` for
    /// [`TrainingObjective::Reach`] (the distance to the disc's edge, negative inside).
    pub fn terminal_cost(&self, state: &State) -> f64 {
        match self.objective {
            TrainingObjective::Reach => distance_to(state, self.target) - self.radius,
            _ => 0.0,
        }
    }

    /// Minimum over `theta` of the Hamiltonian, eqs. (13)–(15):
    /// `H*(s, p) = p_s . f(s) - a sqrt(p_vx^2 + p_vy^2) + L(s) + L_obs(s)` with `p = dV/ds`;
    /// for a kinematic vehicle `H* = p_s . f(s) - speed sqrt(p_x^2 + p_y^2) + L + L_obs`,
    /// minimised at `theta* = atan2(-p_y, -p_x)` (the control's pair and gain:
    /// [`Dynamics::control_index`], [`Dynamics::control_gain`]).
    pub fn hamiltonian_min(&self, state: &State, time: f64, grad_state: &State) -> HamiltonianMin {
        let f = self.dynamics.drift(state, time);
        let drift: f64 = (0..4).map(|i| grad_state[i] * f[i]).sum();
        let i = self.dynamics.control_index();
        HamiltonianMin {
            value: drift - self.dynamics.control_gain() * grad_state[i].hypot(grad_state[i + 1])
                + self.running_cost(state),
            control: optimal_control(grad_state[i], grad_state[i + 1]),
        }
    }

    /// The HJB residual of eq. (13) at `(t, s)` for the gradient `(V_t, V_x, V_y, V_vx, V_vy)`:
    /// `V_t + V_s . f(s) - a |V_v| + L(s) + L_obs(s)`.
    pub fn hjb_residual(&self, state: &State, time: f64, grad: &[f64; 5]) -> f64 {
        grad[0]
            + self
                .hamiltonian_min(state, time, &[grad[1], grad[2], grad[3], grad[4]])
                .value
    }

    /// The residual written as `g . d - a |(g_j, g_{j+1})| + c` for the value's gradient
    /// `g = dV/d(t, x, y, vx, vy)`: returns the direction
    /// `d = (1, f(s, t))` (dynamic:
    /// `(1, vx, vy, p_x - kf vx, p_y - kf vy)`; kinematic: `(1, w_x, w_y, 0, 0)`) and the
    /// constant `c = L(s) + L_obs(s)`; the gain `a` is [`Dynamics::control_gain`] and the pair
    /// `j = 1 +` [`Dynamics::control_index`] (3 for the dynamic vehicle, 1 for the kinematic). The
    /// training engine uses this form, in the network's units
    /// ([`crate::net::Normalisation::residual_direction`]).
    pub fn residual_coefficients(&self, state: &State, time: f64) -> ([f64; 5], f64) {
        self.residual_coefficients_to(state, time, self.target)
    }

    /// [`SurrogateProblem::residual_coefficients`] with the running cost measured to `target`.
    pub fn residual_coefficients_to(
        &self,
        state: &State,
        time: f64,
        target: Point,
    ) -> ([f64; 5], f64) {
        let f = self.dynamics.drift(state, time);
        (
            [1.0, f[0], f[1], f[2], f[3]],
            self.running_cost_to(state, target),
        )
    }
}

/// The original problem (eq. 10): reach the target, `d < radius`, in minimum time, without
/// touching an obstacle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MinimumTimeProblem {
    /// Vehicle and disturbance.
    pub dynamics: Dynamics,
    /// The target point (m); the paper's is the origin.
    pub target: Point,
    /// Target radius (m): the target counts as reached when `d < radius` (the paper: 0.5).
    pub radius: f64,
}

impl MinimumTimeProblem {
    /// Whether a state is inside the target disc.
    pub fn reached(&self, state: &State) -> bool {
        distance_to(state, self.target) < self.radius
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::disturbance::{Disturbance, DisturbanceName};

    #[test]
    fn running_cost_by_hand() {
        let c = RunningCost::default();
        let o = [0.0, 0.0];
        // d = 5: tanh(4.5) = 0.99975321084802...
        assert!((c.at(&[3.0, 4.0, 0.0, 0.0], o) - 0.999_753_210_848_027_3).abs() < 1e-14);
        // d = 0.5: 0; d = 0: tanh(-0.5) = -0.46211715726000974
        assert!(c.at(&[0.3, 0.4, 1.0, 1.0], o).abs() < 1e-15);
        assert!((c.at(&[0.0; 4], o) + 0.462_117_157_260_009_74).abs() < 1e-15);
        // Measured to a target elsewhere: (4, 6) is 5 from (1, 2).
        assert!((c.at(&[4.0, 6.0, 0.0, 0.0], [1.0, 2.0]) - 0.999_753_210_848_027_3).abs() < 1e-14);
    }

    /// Forecasts (alone or in a sum) change with time; the paper's fields do not.
    #[test]
    fn forecasts_vary_in_time() {
        let forecast = Disturbance::unread_forecast();
        let sum = Disturbance::Sum {
            terms: vec![Disturbance::None, forecast.clone()],
        };
        assert!(forecast.varies_in_time() && sum.varies_in_time());
        assert!(!Disturbance::preset(DisturbanceName::Swirl).varies_in_time());
    }

    #[test]
    fn blended_cost_and_its_slope() {
        let c = RunningCost {
            gain: 14.0,
            threshold: 0.5,
            blend: 0.25,
        };
        // d = 0.6: tanh(1.4) + 0.25 tanh(0.1) = 0.8853516482022625 + 0.25 * 0.09966799462495582.
        let want = 0.885_351_648_202_262_5 + 0.25 * 0.099_667_994_624_955_82;
        assert!((c.at(&[0.36, 0.48, 0.0, 0.0], [0.0, 0.0]) - want).abs() < 1e-14);
        // The slope against central differences in f64, inside, at and outside the threshold.
        for d in [0.1, 0.45, 0.5, 0.55, 2.0] {
            let h = 1e-6;
            let fd = (c.of_distance(d + h) - c.of_distance(d - h)) / (2.0 * h);
            assert!(
                (c.slope(d) - fd).abs() < 1e-7,
                "d = {d}: {} vs {fd}",
                c.slope(d)
            );
            let fd2 = (c.slope(d + h) - c.slope(d - h)) / (2.0 * h);
            let curvature = c.derivatives(d)[2];
            assert!(
                (curvature - fd2).abs() < 1e-5 * (1.0 + fd2.abs()),
                "d = {d}: {curvature} vs {fd2}"
            );
        }
        // Without the blend it is the authors' shape.
        let plain = RunningCost { blend: 0.0, ..c };
        assert!((plain.of_distance(0.6) - 0.885_351_648_202_262_5).abs() < 1e-14);
    }

    #[test]
    fn analytic_minimum_matches_brute_force() {
        let p = SurrogateProblem::new(Dynamics::new(Disturbance::preset(DisturbanceName::Swirl)));
        let s = [2.0, -1.0, 0.5, 1.5];
        let g = [0.3, -0.7, 0.2, 1.1];
        let h = p.hamiltonian_min(&s, 0.0, &g);
        // Brute force over a fine grid of theta.
        let mut best = (f64::INFINITY, 0.0);
        for k in 0..200_000 {
            let th = -std::f64::consts::PI + 2.0 * std::f64::consts::PI * k as f64 / 200_000.0;
            let d = p.dynamics.derivative(&s, 0.0, th);
            let v: f64 = (0..4).map(|i| g[i] * d[i]).sum::<f64>() + p.running_cost(&s);
            if v < best.0 {
                best = (v, th);
            }
        }
        assert!((h.value - best.0).abs() < 1e-9, "{} vs {}", h.value, best.0);
        assert!(
            (h.control - best.1).abs() < 1e-4,
            "{} vs {}",
            h.control,
            best.1
        );
        // The minimiser points against (V_vx, V_vy) = (1.1... no: (g[2], g[3]) = (0.2, 1.1)).
        assert!((h.control - (-1.1f64).atan2(-0.2)).abs() < 1e-15);
    }

    /// With thrust `a`, a target elsewhere and an obstacle, the analytic minimum is still the
    /// brute-force one: `H* = p . f - a |p_v| + L + L_obs`, `L` measured to the target.
    #[test]
    fn thrust_target_and_obstacles_enter_the_hamiltonian() {
        let mut p =
            SurrogateProblem::new(Dynamics::new(Disturbance::preset(DisturbanceName::Current)));
        p.dynamics.thrust = 0.3;
        p.target = [2.0, -1.0];
        p.obstacles = vec![Obstacle::Circle {
            centre: [1.0, 1.0],
            radius: 0.5,
        }];
        let s = [1.2, 1.6, 0.5, -0.5];
        let g = [0.3, -0.7, 0.2, 1.1];
        let h = p.hamiltonian_min(&s, 0.0, &g);
        let mut best = f64::INFINITY;
        for k in 0..100_000 {
            let th = std::f64::consts::TAU * k as f64 / 100_000.0;
            let d = p.dynamics.derivative(&s, 0.0, th);
            best = best.min((0..4).map(|i| g[i] * d[i]).sum::<f64>() + p.running_cost(&s));
        }
        assert!((h.value - best).abs() < 1e-9, "{} vs {best}", h.value);
        // L measured to (2, -1): d = hypot(0.8, 2.6); the penalty at sd = |(0.2, 0.6)| - 0.5.
        let d = 0.8f64.hypot(2.6);
        let sd = 0.2f64.hypot(0.6) - 0.5;
        let av = p.avoidance;
        let pen = av.weight / (1.0 + (-(av.margin - sd) / av.smoothing).exp());
        assert!((p.running_cost(&s) - ((d - 0.5).tanh() + pen)).abs() < 1e-14);
        let target = MinimumTimeProblem {
            dynamics: p.dynamics.clone(),
            target: p.target,
            radius: 0.5,
        };
        assert!(target.reached(&[2.3, -1.3, 0.0, 0.0]) && !target.reached(&[0.0; 4]));
    }

    /// The kinematic vehicle's analytic minimum against brute force over the heading:
    /// `H* = p . w - speed |p_xy| + L`, at `theta* = atan2(-p_y, -p_x)`.
    #[test]
    fn kinematic_minimum_matches_brute_force() {
        let mut p = SurrogateProblem::new(Dynamics::kinematic(
            1.5,
            Disturbance::preset(DisturbanceName::Swirl),
        ));
        p.target = [1.0, 2.0];
        let s = [2.0, -1.0, 0.0, 0.0];
        let g = [0.3, -0.7, 0.2, 1.1];
        let h = p.hamiltonian_min(&s, 0.0, &g);
        let mut best = (f64::INFINITY, 0.0);
        for k in 0..200_000 {
            let th = -std::f64::consts::PI + std::f64::consts::TAU * k as f64 / 200_000.0;
            let d = p.dynamics.derivative(&s, 0.0, th);
            let v: f64 = (0..4).map(|i| g[i] * d[i]).sum::<f64>() + p.running_cost(&s);
            if v < best.0 {
                best = (v, th);
            }
        }
        assert!((h.value - best.0).abs() < 1e-9, "{} vs {}", h.value, best.0);
        assert!((h.control - 0.7f64.atan2(-0.3)).abs() < 1e-15);
        assert!((h.control - best.1).abs() < 1e-4);
        // The residual's coefficients: d = (1, w, 0, 0), the gain on (g_1, g_2).
        let (d, c) = p.residual_coefficients(&s, 0.0);
        let w = p.dynamics.disturbance.at(s[0], s[1], 0.0);
        assert_eq!(d, [1.0, w[0], w[1], 0.0, 0.0]);
        let grad = [0.1, 0.3, -0.7, 0.2, 1.1];
        let r: f64 = (0..5).map(|i| grad[i] * d[i]).sum::<f64>() - 1.5 * grad[1].hypot(grad[2]) + c;
        assert!((r - p.hjb_residual(&s, 0.0, &grad)).abs() < 1e-15);
    }

    #[test]
    fn residual_coefficients_reproduce_the_residual() {
        let p = SurrogateProblem::new(Dynamics::new(Disturbance::preset(DisturbanceName::Current)));
        let s = [1.0, 4.5, -0.5, 0.25];
        let grad = [0.1, 0.2, -0.3, 0.4, -0.5];
        let (d, c) = p.residual_coefficients(&s, 0.0);
        let r: f64 = (0..5).map(|i| grad[i] * d[i]).sum::<f64>()
            - p.dynamics.thrust * grad[3].hypot(grad[4])
            + c;
        assert!((r - p.hjb_residual(&s, 0.0, &grad)).abs() < 1e-15);
    }
}
