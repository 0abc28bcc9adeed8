//! The planar AUV model (paper eq. 1) and its Euler discretisation (eq. 16).
//!
//! Following `hj_reachability`, the dynamics only state a *drift* and a *control effect*:
//! `ds/dt = f(s) + B u(theta)` with `f(s) = (vx, vy, p_x - kf vx, p_y - kf vy)`,
//! `B u = a (0, 0, cos theta, sin theta)` (thrust `a`; the paper's `a = 1 m/s^2`). The Hamiltonian and the optimal control are derived from
//! these once, in [`crate::model::problem`].

use crate::model::disturbance::Disturbance;
use serde::{Deserialize, Serialize};

fn unit_thrust() -> f64 {
    1.0
}

/// A vehicle state `(x, y, vx, vy)`: position (m) and velocity (m/s).
pub type State = [f64; 4];

/// The AUV with its thrust and friction and the disturbance it moves in.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Dynamics {
    /// Friction coefficient `kf` (1/s); the paper and the authors use 0.5.
    pub friction: f64,
    /// Thrust `a` (m/s^2): the acceleration the control gives; the paper's is 1.
    #[serde(default = "unit_thrust")]
    pub thrust: f64,
    /// The disturbance field acting on the acceleration.
    pub disturbance: Disturbance,
}

impl Dynamics {
    /// Dynamics with the authors' friction `kf = 0.5` and thrust `a = 1`.
    pub fn new(disturbance: Disturbance) -> Self {
        Dynamics {
            friction: 0.5,
            thrust: 1.0,
            disturbance,
        }
    }

    /// Drift `f(s, t) = (vx, vy, p_x(x, y, t) - kf vx, p_y(x, y, t) - kf vy)`, eq. (1) without
    /// the control (the paper's fields do not depend on `t`).
    pub fn drift(&self, state: &State, time: f64) -> State {
        let [x, y, vx, vy] = *state;
        let [px, py] = self.disturbance_at(x, y, time);
        [vx, vy, px - self.friction * vx, py - self.friction * vy]
    }

    /// The field's acceleration `p(x, y, t)`: the paper's fields as they are, a water velocity
    /// `w` through the drag, `p = kf w` (so `dv/dt = a u - kf (v - w)`).
    pub fn disturbance_at(&self, x: f64, y: f64, time: f64) -> [f64; 2] {
        let p = self.disturbance.at(x, y, time);
        if self.disturbance.is_water_velocity() {
            [self.friction * p[0], self.friction * p[1]]
        } else {
            p
        }
    }

    /// The Jacobian of [`Dynamics::disturbance_at`] in `(x, y)`:
    /// `[[dp_x/dx, dp_x/dy], [dp_y/dx, dp_y/dy]]`.
    pub fn disturbance_jacobian(&self, x: f64, y: f64, time: f64) -> [[f64; 2]; 2] {
        let j = self.disturbance.jacobian(x, y, time);
        if self.disturbance.is_water_velocity() {
            let k = self.friction;
            [[k * j[0][0], k * j[0][1]], [k * j[1][0], k * j[1][1]]]
        } else {
            j
        }
    }

    /// Control effect `B u(theta) = a (0, 0, cos theta, sin theta)`: the thrust along `theta`.
    pub fn control_effect(&self, theta: f64) -> State {
        [
            0.0,
            0.0,
            self.thrust * theta.cos(),
            self.thrust * theta.sin(),
        ]
    }

    /// Time derivative `ds/dt = f(s, t) + B u(theta)`, eq. (1).
    pub fn derivative(&self, state: &State, time: f64, theta: f64) -> State {
        let f = self.drift(state, time);
        let b = self.control_effect(theta);
        [f[0] + b[0], f[1] + b[1], f[2] + b[2], f[3] + b[3]]
    }

    /// One explicit Euler step of length `dt` from time `time`, eq. (16):
    /// `s_{n+1} = s_n + dt (f(s_n, t_n) + B u(theta_n))`.
    pub fn euler_step(&self, state: &State, time: f64, theta: f64, dt: f64) -> State {
        let d = self.derivative(state, time, theta);
        [
            state[0] + dt * d[0],
            state[1] + dt * d[1],
            state[2] + dt * d[2],
            state[3] + dt * d[3],
        ]
    }
}

/// Distance of a state's position to the origin, `d = sqrt(x^2 + y^2)`.
pub fn distance(state: &State) -> f64 {
    state[0].hypot(state[1])
}

/// Distance of a state's position to a target point, `d = |(x, y) - target|`.
pub fn distance_to(state: &State, target: [f64; 2]) -> f64 {
    (state[0] - target[0]).hypot(state[1] - target[1])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::disturbance::DisturbanceName;

    #[test]
    fn euler_step_by_hand() {
        // Swirl at (8, 5): p = (0.4, -0.3) (see disturbance tests). State (8, 5, 1, -2), theta = 0,
        // dt = 0.01, kf = 0.5:
        // x' = 8 + 0.01*1 = 8.01; y' = 5 + 0.01*(-2) = 4.98;
        // vx' = 1 + 0.01*(1 + 0.4 - 0.5) = 1.009; vy' = -2 + 0.01*(0 - 0.3 + 1.0) = -1.993.
        let dyn_ = Dynamics::new(Disturbance::preset(DisturbanceName::Swirl));
        let s = dyn_.euler_step(&[8.0, 5.0, 1.0, -2.0], 0.0, 0.0, 0.01);
        let want = [8.01, 4.98, 1.009, -1.993];
        for i in 0..4 {
            assert!((s[i] - want[i]).abs() < 1e-13, "{s:?}");
        }
        // theta = pi/2 accelerates along +y.
        let s = Dynamics::new(Disturbance::None).euler_step(
            &[0.0, 0.0, 0.0, 0.0],
            0.0,
            std::f64::consts::FRAC_PI_2,
            0.1,
        );
        assert!((s[3] - 0.1).abs() < 1e-15 && s[2].abs() < 1e-15);
    }

    #[test]
    fn thrust_scales_the_control_effect() {
        // a = 0.25: from rest at theta = 0, vx' = 0.1 * 0.25 = 0.025; the terminal speed a / kf.
        let d = Dynamics {
            thrust: 0.25,
            ..Dynamics::new(Disturbance::None)
        };
        let s = d.euler_step(&[0.0; 4], 0.0, 0.0, 0.1);
        assert_eq!(s, [0.0, 0.0, 0.025, 0.0]);
        let mut s = [0.0; 4];
        for _ in 0..10_000 {
            s = d.euler_step(&s, 0.0, 0.0, 0.01);
        }
        assert!((s[2] - 0.5).abs() < 1e-9, "{s:?}");
        assert!((distance_to(&[4.0, 6.0, 0.0, 0.0], [1.0, 2.0]) - 5.0).abs() < 1e-15);
    }

    #[test]
    fn terminal_speed_is_one_over_friction() {
        // Without disturbance, full thrust along x converges to vx = 1 / kf = 2.
        let d = Dynamics::new(Disturbance::None);
        let mut s = [0.0; 4];
        for _ in 0..10_000 {
            s = d.euler_step(&s, 0.0, 0.0, 0.01);
        }
        assert!((s[2] - 2.0).abs() < 1e-9, "{s:?}");
    }
}
