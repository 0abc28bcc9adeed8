//! The problem's own units: a time, a speed and a length derived from the horizon and the
//! vehicle, so that one recipe fits a problem written in any units (metres and seconds or
//! kilometres and hours of travel). For the paper's problem (`T = 10 s`, `a = 1 m/s^2`,
//! `kf = 0.5 1/s`) all three are 1, so its numbers are unchanged.
//!
//! - time `tau = T / 10`;
//! - speed `V = a min(tau, 1 / kf)`: the speed the thrust gives in one time unit, or the top
//!   speed `a / kf` when friction caps it sooner (`1 / kf` is infinite without friction);
//! - length `L = V tau`;
//! - for a kinematic vehicle, `V` is its speed through the water;
//! - value `tau` (the running cost is of order 1 per second, so the value of order `tau`).
//!
//! Rescaling lengths by `l` and times by `s` (so speeds by `l / s`, accelerations by `l / s^2`,
//! friction by `1 / s`) rescales `tau` by `s`, `V` by `l / s` and `L` by `l`: the scales are
//! covariant, and a problem and its rescaled copy look the same in them.

use crate::model::vehicle::{Dynamics, VehicleKind};
use serde::{Deserialize, Serialize};

/// A problem's units (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Scales {
    /// Time `tau = T / 10` (s).
    pub time: f64,
    /// Speed `V = a min(tau, 1 / kf)` (m/s).
    pub speed: f64,
    /// Length `L = V tau` (m).
    pub length: f64,
}

impl Scales {
    /// The paper's units: all 1.
    pub const UNIT: Scales = Scales {
        time: 1.0,
        speed: 1.0,
        length: 1.0,
    };

    /// The scales of a problem with horizon `horizon` (s) for the vehicle of `dynamics`.
    pub fn of(horizon: f64, dynamics: &Dynamics) -> Scales {
        match dynamics.kind {
            VehicleKind::Dynamic => Self::from_parts(horizon, dynamics.thrust, dynamics.friction),
            VehicleKind::Kinematic { speed } => Self::kinematic(horizon, speed),
        }
    }

    /// The scales of a kinematic vehicle of speed `speed` (m/s): `tau = T / 10`,
    /// `V = speed`, `L = V tau`.
    pub fn kinematic(horizon: f64, speed: f64) -> Scales {
        let time = horizon / 10.0;
        Scales {
            time,
            speed,
            length: speed * time,
        }
    }

    /// The scales from the horizon (s), the thrust (m/s^2) and the friction (1/s).
    pub fn from_parts(horizon: f64, thrust: f64, friction: f64) -> Scales {
        let time = horizon / 10.0;
        let cap = if friction > 0.0 {
            time.min(1.0 / friction)
        } else {
            time
        };
        let speed = thrust * cap;
        Scales {
            time,
            speed,
            length: speed * time,
        }
    }

    /// The value scale: `tau`.
    pub fn value(&self) -> f64 {
        self.time
    }

    /// The ratios `(length, speed, time)` of `to` over `self`: what a quantity in these units
    /// is multiplied by to be the same quantity in `to`'s.
    pub fn ratios(&self, to: &Scales) -> (f64, f64, f64) {
        (
            to.length / self.length,
            to.speed / self.speed,
            to.time / self.time,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scales_by_hand() {
        // The paper: tau = 1, V = 1 * min(1, 2) = 1, L = 1.
        assert_eq!(Scales::from_parts(10.0, 1.0, 0.5), Scales::UNIT);
        // Lengths x100, times x100: a = 0.01, kf = 0.005, T = 1000: tau = 100,
        // V = 0.01 min(100, 200) = 1, L = 100.
        let s = Scales::from_parts(1000.0, 0.01, 0.005);
        assert_eq!((s.time, s.speed, s.length), (100.0, 1.0, 100.0));
        // Friction-dominated: T = 3 h, a = 0.15, kf = 0.1: tau = 1080, V = a / kf = 1.5 m/s,
        // L = 1620 m.
        let s = Scales::from_parts(10_800.0, 0.15, 0.1);
        assert!((s.time - 1080.0).abs() < 1e-12);
        assert!((s.speed - 1.5).abs() < 1e-12 && (s.length - 1620.0).abs() < 1e-9);
        // No friction: V = a tau.
        let s = Scales::from_parts(20.0, 2.0, 0.0);
        assert_eq!((s.time, s.speed, s.length), (2.0, 4.0, 8.0));
        // Kinematic, speed 2 m/s over 8 h: tau = 2880 s, V = 2 m/s, L = 5760 m.
        let k = Dynamics::kinematic(2.0, crate::model::disturbance::Disturbance::None);
        let s = Scales::of(28_800.0, &k);
        assert_eq!((s.time, s.speed, s.length), (2880.0, 2.0, 5760.0));
    }

    #[test]
    fn scales_are_covariant() {
        let (l, t) = (37.0, 4.5);
        let a = Scales::from_parts(10.0, 1.0, 0.5);
        let b = Scales::from_parts(10.0 * t, l / (t * t), 0.5 / t);
        let (rl, rv, rt) = a.ratios(&b);
        assert!((rl - l).abs() < 1e-12 && (rv - l / t).abs() < 1e-12 && (rt - t).abs() < 1e-12);
    }
}
