//! The planar AUV models and their Euler discretisation (eq. 16).
//!
//! Following `hj_reachability`, the dynamics only state a *drift* and a *control effect*:
//! `ds/dt = f(s, t) + B u(theta)`. Two vehicles ([`VehicleKind`]):
//! - **dynamic** (the paper's eq. 1): state `(x, y, vx, vy)`,
//!   `f = (vx, vy, p_x - kf vx, p_y - kf vy)`, `B u = a (0, 0, cos theta, sin theta)` (thrust
//!   `a`; the paper's `a = 1 m/s^2`);
//! - **kinematic** (what grid planners use for hours-long missions): state `(x, y)`, the
//!   vehicle moves at `speed` through the water, `f = (w_x, w_y)` with `w` the field read as a
//!   water velocity (m/s), `B u = speed (cos theta, sin theta)`. It is stored in the same
//!   four-slot [`State`] with the velocity slots held at 0 (they never change).
//!
//! The Hamiltonian and the optimal control are derived from these once, in
//! [`crate::model::problem`]: the control acts on the pair of state components
//! [`Dynamics::control_index`] with gain [`Dynamics::control_gain`].

use crate::model::disturbance::Disturbance;
use serde::{Deserialize, Serialize};

fn unit_thrust() -> f64 {
    1.0
}

/// A vehicle state `(x, y, vx, vy)`: position (m) and velocity (m/s); a kinematic vehicle's
/// state is `(x, y)`, with `vx = vy = 0` in the last two slots.
pub type State = [f64; 4];

/// Which model of the vehicle (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VehicleKind {
    /// The paper's vehicle: the control is an acceleration (`thrust`), against `friction`.
    #[default]
    Dynamic,
    /// A vehicle moving at `speed` (m/s) through the water along its heading: its velocity
    /// settles at once (the limit of a short velocity time constant).
    Kinematic {
        /// Speed through the water (m/s).
        speed: f64,
    },
}

fn is_dynamic(k: &VehicleKind) -> bool {
    *k == VehicleKind::Dynamic
}

/// The AUV with its thrust and friction and the disturbance it moves in.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Dynamics {
    /// Friction coefficient `kf` (1/s); the paper and the authors use 0.5 (unused by a
    /// kinematic vehicle).
    pub friction: f64,
    /// Thrust `a` (m/s^2): the acceleration the control gives; the paper's is 1 (unused by a
    /// kinematic vehicle).
    #[serde(default = "unit_thrust")]
    pub thrust: f64,
    /// The disturbance field acting on the acceleration (dynamic) or moving the vehicle
    /// (kinematic).
    pub disturbance: Disturbance,
    /// The vehicle model (absent in files written before it existed: dynamic).
    #[serde(default, skip_serializing_if = "is_dynamic")]
    pub kind: VehicleKind,
}

impl Dynamics {
    /// Dynamics with the authors' friction `kf = 0.5` and thrust `a = 1`.
    pub fn new(disturbance: Disturbance) -> Self {
        Dynamics {
            friction: 0.5,
            thrust: 1.0,
            disturbance,
            kind: VehicleKind::Dynamic,
        }
    }

    /// A kinematic vehicle moving at `speed` (m/s) through the water of `disturbance`.
    pub fn kinematic(speed: f64, disturbance: Disturbance) -> Self {
        Dynamics {
            friction: 0.0,
            thrust: 0.0,
            disturbance,
            kind: VehicleKind::Kinematic { speed },
        }
    }

    /// The vehicle's top speed through still water (m/s): `speed` for the kinematic vehicle,
    /// `a / kf` (the steady state of `dv/dt = a e - kf v`) for the dynamic one.
    pub fn still_water_speed(&self) -> f64 {
        match self.kind {
            VehicleKind::Kinematic { speed } => speed,
            VehicleKind::Dynamic => self.thrust / self.friction,
        }
    }

    /// Whether the vehicle is kinematic (state `(x, y)`).
    pub fn is_kinematic(&self) -> bool {
        matches!(self.kind, VehicleKind::Kinematic { .. })
    }

    /// The index `i` of the state pair `(s_i, s_{i+1})` the control drives: 2 (the velocity)
    /// for the dynamic vehicle, 0 (the position) for the kinematic one.
    pub fn control_index(&self) -> usize {
        match self.kind {
            VehicleKind::Dynamic => 2,
            VehicleKind::Kinematic { .. } => 0,
        }
    }

    /// The control's gain `g`, `B u = g (cos theta, sin theta)` on that pair: the thrust `a`
    /// (dynamic) or the speed (kinematic).
    pub fn control_gain(&self) -> f64 {
        match self.kind {
            VehicleKind::Dynamic => self.thrust,
            VehicleKind::Kinematic { speed } => speed,
        }
    }

    /// Drift `f(s, t)`: dynamic `(vx, vy, p_x(x, y, t) - kf vx, p_y(x, y, t) - kf vy)`, eq. (1)
    /// without the control; kinematic `(w_x(x, y, t), w_y(x, y, t), 0, 0)` (the paper's
    /// fields do not depend on `t`).
    pub fn drift(&self, state: &State, time: f64) -> State {
        let [x, y, vx, vy] = *state;
        if self.is_kinematic() {
            let [wx, wy] = self.disturbance.at(x, y, time);
            return [wx, wy, 0.0, 0.0];
        }
        let [px, py] = self.disturbance_at(x, y, time);
        [vx, vy, px - self.friction * vx, py - self.friction * vy]
    }

    /// The Jacobian `df/ds` of the drift (row `i`: the derivatives of `f_i`), what the
    /// optimiser's adjoint needs: dynamic `[[0, 0, 1, 0], [0, 0, 0, 1], [dp/dx, dp/dy, -kf, 0],
    /// [.., 0, -kf]]`; kinematic `[[dw_x/dx, dw_x/dy, 0, 0], [dw_y/dx, dw_y/dy, 0, 0], 0, 0]`.
    pub fn drift_jacobian(&self, state: &State, time: f64) -> [[f64; 4]; 4] {
        let [x, y, ..] = *state;
        if self.is_kinematic() {
            let j = self.disturbance.jacobian(x, y, time);
            return [
                [j[0][0], j[0][1], 0.0, 0.0],
                [j[1][0], j[1][1], 0.0, 0.0],
                [0.0; 4],
                [0.0; 4],
            ];
        }
        let j = self.disturbance_jacobian(x, y, time);
        let k = self.friction;
        [
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [j[0][0], j[0][1], -k, 0.0],
            [j[1][0], j[1][1], 0.0, -k],
        ]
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

    /// Control effect `B u(theta) = g (cos theta, sin theta)` on the pair
    /// [`Dynamics::control_index`]: `a (0, 0, cos theta, sin theta)` (dynamic),
    /// `speed (cos theta, sin theta, 0, 0)` (kinematic).
    pub fn control_effect(&self, theta: f64) -> State {
        let g = self.control_gain();
        let mut b = [0.0; 4];
        let i = self.control_index();
        b[i] = g * theta.cos();
        b[i + 1] = g * theta.sin();
        b
    }

    /// Time derivative `ds/dt = f(s, t) + B u(theta)`, eq. (1) (dynamic) or its kinematic form.
    pub fn derivative(&self, state: &State, time: f64, theta: f64) -> State {
        let f = self.drift(state, time);
        let b = self.control_effect(theta);
        [f[0] + b[0], f[1] + b[1], f[2] + b[2], f[3] + b[3]]
    }

    /// The velocity a dynamic vehicle settles at with the thrust direction `theta` held at the
    /// position and time of `state`: `v_s = (a e(theta) + p(x, y, t)) / kf`, where eq. (1)'s
    /// `dv/dt` vanishes (in a forecast, `p = kf w`: `v_s = w + (a / kf) e(theta)`). Its gap to
    /// the velocity, `|v - v_s|`, is the vehicle's velocity lag.
    pub fn steady_velocity(&self, state: &State, time: f64, theta: f64) -> [f64; 2] {
        let [px, py] = self.disturbance_at(state[0], state[1], time);
        let (a, k) = (self.thrust, self.friction);
        [(a * theta.cos() + px) / k, (a * theta.sin() + py) / k]
    }

    /// One explicit Euler step of length `dt` from time `time`, eq. (16):
    /// `s_{n+1} = s_n + dt (f(s_n, t_n) + B u(theta_n))`.
    pub fn euler_step(&self, state: &State, time: f64, theta: f64, dt: f64) -> State {
        self.euler_step_by(state, time, &self.control_effect(theta), dt)
    }

    /// [`Dynamics::euler_step`] with the control effect `b = B u(theta)` given
    /// ([`Dynamics::control_effect`]), for a heading held over many steps:
    /// `s_{n+1} = s_n + dt (f(s_n, t_n) + b)`.
    #[inline]
    pub fn euler_step_by(&self, state: &State, time: f64, effect: &State, dt: f64) -> State {
        let f = self.drift(state, time);
        [
            state[0] + dt * (f[0] + effect[0]),
            state[1] + dt * (f[1] + effect[1]),
            state[2] + dt * (f[2] + effect[2]),
            state[3] + dt * (f[3] + effect[3]),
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

    /// At the steady velocity the acceleration of eq. (1) vanishes: by hand for the constant
    /// field `p = 0.3 (cos 0.4, sin 0.4)`, `a = 1`, `kf = 0.5`, `theta = 2`:
    /// `v_s = (e(2) + p) / 0.5`.
    #[test]
    fn the_steady_velocity_zeroes_the_acceleration() {
        let d = Dynamics::new(Disturbance::Constant {
            strength: 0.3,
            direction: 0.4,
        });
        let v = d.steady_velocity(&[1.0, -2.0, 0.0, 0.0], 0.0, 2.0);
        let want = [
            (2.0f64.cos() + 0.3 * 0.4f64.cos()) / 0.5,
            (2.0f64.sin() + 0.3 * 0.4f64.sin()) / 0.5,
        ];
        assert!((v[0] - want[0]).abs() < 1e-15 && (v[1] - want[1]).abs() < 1e-15);
        let f = d.derivative(&[1.0, -2.0, v[0], v[1]], 0.0, 2.0);
        assert!(f[2].abs() < 1e-15 && f[3].abs() < 1e-15, "{f:?}");
    }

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
    fn kinematic_step_by_hand() {
        // Speed 2 in the constant field w = (0.2, 0) (read as a velocity): from (1, 1) heading
        // pi/2 for dt = 0.5: x' = 1 + 0.5 * (0 + 0.2) = 1.1, y' = 1 + 0.5 * 2 = 2; the velocity
        // slots stay 0.
        let field = Disturbance::Constant {
            strength: 0.2,
            direction: 0.0,
        };
        let d = Dynamics::kinematic(2.0, field);
        let s = d.euler_step(&[1.0, 1.0, 0.0, 0.0], 0.0, std::f64::consts::FRAC_PI_2, 0.5);
        let want = [1.1, 2.0, 0.0, 0.0];
        for i in 0..4 {
            assert!((s[i] - want[i]).abs() < 1e-15, "{s:?}");
        }
        assert_eq!((d.control_index(), d.control_gain()), (0, 2.0));
        assert!(d.is_kinematic() && !Dynamics::new(Disturbance::None).is_kinematic());
    }

    /// The drift's Jacobian against central differences (f64), both vehicles, in a field
    /// that varies in space.
    #[test]
    fn drift_jacobian_matches_finite_differences() {
        let swirl = Disturbance::preset(DisturbanceName::Swirl);
        for d in [
            Dynamics::new(swirl.clone()),
            Dynamics::kinematic(1.5, swirl.clone()),
        ] {
            let s = [2.0, -1.5, 0.3, -0.7];
            let j = d.drift_jacobian(&s, 0.0);
            for k in 0..4 {
                let h = 1e-6;
                let (mut a, mut b) = (s, s);
                a[k] += h;
                b[k] -= h;
                let (fa, fb) = (d.drift(&a, 0.0), d.drift(&b, 0.0));
                for i in 0..4 {
                    let fd = (fa[i] - fb[i]) / (2.0 * h);
                    assert!(
                        (fd - j[i][k]).abs() < 1e-8,
                        "{:?} f_{i}/s_{k}: {fd} vs {}",
                        d.kind,
                        j[i][k]
                    );
                }
            }
        }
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
