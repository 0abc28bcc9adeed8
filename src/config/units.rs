//! A configuration carried into other units ([`Scales`]) and another target radius, so that a
//! preset written for the paper's problem is the same recipe for the same problem at any scale.

use super::Config;
use crate::model::scales::Scales;

impl Config {
    /// The problem's scales and target.
    pub(super) fn units(&self) -> (Scales, [f64; 2]) {
        (self.scales(), self.problem.target)
    }

    /// This configuration with its lengths, speeds, times and per-length gains carried from
    /// its own units and target into `scales` and `target` (the horizon, the vehicle and the
    /// disturbance, which define the problem, are kept): with the ratios `l`, `v`, `s` of length,
    /// speed and time scales, lengths are multiplied by `l` (positions about the target: the
    /// sampling box becomes `target + l (box - old target)`), speeds by `v`, times by `s`, the
    /// cost gains (1/m) divided by `l`. The running cost, the penalty weight and every count
    /// and share are dimensionless and kept.
    pub fn rescaled(&self, scales: Scales, target: [f64; 2]) -> Config {
        let (l, v, t) = self.scales().ratios(&scales);
        let old = self.problem.target;
        let mut c = self.clone();
        let p = &mut c.problem;
        p.target = target;
        p.cost_gain /= l;
        p.distance_threshold *= l;
        p.target_radius *= l;
        p.time_step *= t;
        p.avoidance.margin *= l;
        p.avoidance.smoothing *= l;
        let k = &mut c.controller;
        k.capture_radius = k.capture_radius.map(|r| r * l);
        k.guard_lookahead = k.guard_lookahead.map(|h| h * t);
        k.guard_drift = k.guard_drift.map(|c| c * l / t);
        let s = &mut c.sampling;
        s.time = s.time.map(|x| x * t);
        let [bx, by] = self.sampling.position_box();
        let about = |r: [f64; 2], k: usize| r.map(|x| target[k] + l * (x - old[k]));
        s.position_x = Some(about(bx, 0));
        s.position_y = Some(about(by, 1));
        s.position = s.position.map(|x| x * l);
        s.velocity = s.velocity.map(|x| x * v);
        s.near_target_radius *= l;
        s.near_target_speed = s.near_target_speed.map(|x| x * v);
        s.obstacle_band *= l;
        if let Some(r) = &mut c.training.cost_gain_ramp {
            r.from /= l;
        }
        c
    }

    /// This configuration for the target radius `radius`: the lengths of the running cost
    /// about the target scaled by `rho = radius / problem.target_radius`, so that they keep
    /// their proportion to the target as in the paper (`d_th = r`, `k = 0.5 / r`, the
    /// near-target disc `4 r`, with `r = 0.5`): the threshold `d_th` and the near-target disc
    /// multiplied by `rho`, the cost gains (1/m, a gain ramp's start included) divided by it.
    /// A preset carried into a mission whose target is small against its length scale (a
    /// 500 m disc in a forecast 110 km across) thus keeps a cost that changes across the
    /// target's own size, and its controller homes in on the disc.
    pub fn with_target_radius(&self, radius: f64) -> Config {
        let rho = radius / self.problem.target_radius;
        let mut c = self.clone();
        let p = &mut c.problem;
        p.target_radius = radius;
        p.distance_threshold *= rho;
        p.cost_gain /= rho;
        c.sampling.near_target_radius *= rho;
        if let Some(r) = &mut c.training.cost_gain_ramp {
            r.from /= rho;
        }
        c
    }
}
