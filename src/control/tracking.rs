//! The tracking law (`[controller] law = "tracking"`): a dynamic vehicle steered by the value
//! of the kinematic vehicle of its still-water speed.
//!
//! The kinematic value asks for the heading `theta_k(t, x, y)` (eq. 15 on `V(t, x, y)`, its
//! terminal guidance and obstacle guard included), and so for the velocity over ground
//! `v* = w(x, y, t) + S e(theta_k)`, with `w` the forecast's current, `S = a / kf` the dynamic
//! vehicle's still-water speed and `e(theta) = (cos theta, sin theta)`. The dynamic vehicle,
//! `dv/dt = a e(theta) - kf (v - w)` (eq. 1 with the current as a water velocity), thrusts along
//!
//! `u = a e(theta_k) + lambda (v* - v)`, `theta = atan2(u_y, u_x)`,
//!
//! with the tracking gain `lambda = kf`: the first term is the thrust that holds `v*` once it
//! is reached (`a e(theta_k) = kf (v* - w)`), the second pulls the velocity onto `v*` where it
//! lags. At `v = v*` the law gives `theta = theta_k`, so `v*` is the closed loop's steady state.

use crate::model::vehicle::{Dynamics, State};

/// The tracking law of a dynamic vehicle (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Tracking {
    /// The dynamic vehicle steered, in the field the controller knows (the forecast).
    pub vehicle: Dynamics,
}

impl Tracking {
    /// The law for the dynamic vehicle `vehicle`.
    pub fn of(vehicle: Dynamics) -> Self {
        Tracking { vehicle }
    }

    /// The kinematic vehicle of the still-water speed `S = a / kf`, in the same field: the
    /// vehicle whose value the law follows.
    pub fn value(&self) -> Dynamics {
        Dynamics::kinematic(
            self.vehicle.still_water_speed(),
            self.vehicle.disturbance.clone(),
        )
    }

    /// The tracking gain `lambda` (1/s): the vehicle's friction `kf`.
    pub fn gain(&self) -> f64 {
        self.vehicle.friction
    }

    /// The thrust direction `theta` at `state` and `time` for the kinematic heading
    /// `heading` (`theta_k`): `atan2(u_y, u_x)` with `u = a e(theta_k) + lambda (w + S
    /// e(theta_k) - v)`.
    pub fn thrust_heading(&self, state: &State, time: f64, heading: f64) -> f64 {
        let [x, y, vx, vy] = *state;
        let w = self.vehicle.disturbance.at(x, y, time);
        let (a, s, lambda) = (
            self.vehicle.thrust,
            self.vehicle.still_water_speed(),
            self.gain(),
        );
        let (c, sn) = (heading.cos(), heading.sin());
        // v* = w + S e(theta_k) ([`Dynamics::steady_velocity`] of the heading, in a forecast).
        let ux = a * c + lambda * (w[0] + s * c - vx);
        let uy = a * sn + lambda * (w[1] + s * sn - vy);
        uy.atan2(ux)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::gridded::fixtures::{forecast_field, uniform};
    use crate::model::vehicle::VehicleKind;

    /// The paper's vehicle in a uniform forecast current `w` (land in the highest corner).
    fn vehicle(current: [f32; 2]) -> Dynamics {
        Dynamics {
            friction: 0.01,
            thrust: 0.02,
            disturbance: forecast_field(uniform(current, 3, 1)),
            kind: VehicleKind::Dynamic,
        }
    }

    #[test]
    fn the_thrust_of_a_worked_example() {
        // w = (0.5, 0), a = 0.02, kf = lambda = 0.01, S = 2, theta_k = pi/2, v = 0:
        // v* = (0.5, 2), u = 0.02 (0, 1) + 0.01 (0.5, 2) = (0.005, 0.04).
        let t = Tracking::of(vehicle([0.5, 0.0]));
        assert_eq!(t.value().still_water_speed(), 2.0);
        assert!(t.value().is_kinematic());
        let theta = t.thrust_heading(&[0.0, 0.0, 0.0, 0.0], 0.0, std::f64::consts::FRAC_PI_2);
        assert!((theta - 0.04f64.atan2(0.005)).abs() < 1e-12, "{theta}");
    }

    #[test]
    fn on_the_asked_velocity_it_thrusts_along_the_heading() {
        let t = Tracking::of(vehicle([0.25, -0.125]));
        let h = 2.1f64;
        let v = [0.25 + 2.0 * h.cos(), -0.125 + 2.0 * h.sin()];
        let theta = t.thrust_heading(&[10.0, 20.0, v[0], v[1]], 5.0, h);
        assert!((theta - h).abs() < 1e-12, "{theta}");
    }

    #[test]
    fn the_closed_loop_velocity_settles_on_the_asked_one() {
        // From rest, with the heading held, the dynamic vehicle's velocity converges to
        // v* = w + S e(theta_k): within 1e-6 m/s after 30 time constants, and its thrust onto
        // the heading.
        let d = vehicle([0.375, 0.125]);
        let t = Tracking::of(d.clone());
        let h = -0.7f64;
        let want = [0.375 + 2.0 * h.cos(), 0.125 + 2.0 * h.sin()];
        let mut s = [0.0; 4];
        let dt = 1.0;
        for k in 0..3000 {
            let time = k as f64 * dt;
            s = d.euler_step(&s, time, t.thrust_heading(&s, time, h), dt);
            // Positions are held inside the grid: only the velocity is under test.
            s[0] = 0.0;
            s[1] = 0.0;
        }
        assert!((s[2] - want[0]).hypot(s[3] - want[1]) < 1e-6, "{s:?}");
        assert!((t.thrust_heading(&s, 0.0, h) - h).abs() < 1e-6);
    }
}
