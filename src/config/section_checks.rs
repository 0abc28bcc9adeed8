//! Each section's own checks ([`VehicleConfig::validate`], ...), each error naming its field.

use super::sections::*;
use crate::Result;
use crate::error::{Num, Nums, ensure};

/// The most points of each kind in one batch (`sampling.interior_points`, `terminal_points`).
pub const MAX_POINTS: usize = 10_000_000;
/// The most on-policy trajectories per refresh (`sampling.trajectory_starts`; 40 kB each).
pub const MAX_TRAJECTORIES: usize = 10_000;
/// The most Adam steps of one run (`training.steps`).
pub const MAX_STEPS: usize = 1_000_000_000;

/// A count no larger than `max` (the limit that keeps memory and time bounded).
fn at_most(what: &str, n: usize, max: usize) -> Result<()> {
    ensure(n <= max, what, format!("must be at most {max}, got {n}"))
}

use crate::error::ensure_positive as positive;

/// `v` finite and not below zero.
fn non_negative(what: &str, v: f64) -> Result<()> {
    crate::error::ensure_non_negative(what, v, "")
}

/// `v` a share, in `[0, 1]`.
fn share(what: &str, v: f64) -> Result<()> {
    ensure(
        (0.0..=1.0).contains(&v),
        what,
        format!("must be in [0, 1], got {}", Num(v)),
    )
}

/// A count of at least one.
fn at_least_one(what: &str, n: u64) -> Result<()> {
    ensure(n >= 1, what, "must be at least 1")
}

/// `[low, high]`, finite, with `low < high`.
fn interval(what: &str, r: [f64; 2]) -> Result<()> {
    ensure(
        r[0].is_finite() && r[1].is_finite() && r[0] < r[1],
        what,
        format!("must be [low, high] with low < high, got {}", Nums(&r)),
    )
}

impl VehicleConfig {
    /// Checks the vehicle's parameters.
    pub fn validate(&self) -> Result<()> {
        match (self.kind, self.speed) {
            (VehicleModel::Dynamic, None) => {
                non_negative("vehicle.friction", self.friction)?;
                positive("vehicle.thrust", self.thrust)
            }
            (VehicleModel::Dynamic, Some(_)) => Err(crate::Error::invalid(
                "vehicle.speed",
                "is the kinematic vehicle's: add kind = \"kinematic\" (a dynamic vehicle's top speed in still water is thrust / friction)",
            )),
            (VehicleModel::Kinematic, None) => Err(crate::Error::invalid(
                "vehicle.speed",
                "is missing: a kinematic vehicle needs its speed through the water (m/s)",
            )),
            (VehicleModel::Kinematic, Some(v)) => positive("vehicle.speed", v),
        }
    }

    /// The speed of a kinematic vehicle (`None` for the dynamic one).
    pub fn kinematic_speed(&self) -> Option<f64> {
        match self.kind {
            VehicleModel::Kinematic => self.speed,
            VehicleModel::Dynamic => None,
        }
    }
}

/// The most Euler steps over one horizon (`problem.horizon / problem.time_step`): an
/// evaluation keeps two trajectories of `32 (steps + 1)` bytes per state.
pub const MAX_TIME_STEPS: usize = 1_000_000;
/// The most obstacles of one problem.
pub const MAX_OBSTACLES: usize = 1_000;

impl ProblemConfig {
    /// The number of Euler steps over the horizon, `T / dt` (checked by [`ProblemConfig::validate`]
    /// to be a whole number).
    pub fn time_steps(&self) -> usize {
        (self.horizon / self.time_step).round() as usize
    }

    /// Checks the problems' parameters.
    pub fn validate(&self) -> Result<()> {
        ensure(
            self.target.iter().all(|v| v.is_finite()),
            "problem.target",
            format!(
                "must be two finite numbers [x, y], got {}",
                Nums(&self.target)
            ),
        )?;
        positive("problem.horizon", self.horizon)?;
        positive("problem.time_step", self.time_step)?;
        let n = self.horizon / self.time_step;
        ensure(
            n <= MAX_TIME_STEPS as f64,
            "problem.time_step",
            format!(
                "gives {n:.0} steps over problem.horizon = {}; at most {MAX_TIME_STEPS} are allowed: take a longer step",
                self.horizon
            ),
        )?;
        ensure(
            n >= 2.0 && (n - n.round()).abs() <= 1e-9 * n.max(1.0),
            "problem.time_step",
            format!(
                "must divide problem.horizon = {} into a whole number (at least 2) of steps, got {} ({} steps)",
                Num(self.horizon),
                Num(self.time_step),
                Num(n)
            ),
        )?;
        ensure(
            self.obstacles.len() <= MAX_OBSTACLES,
            "problem.obstacles",
            format!(
                "at most {MAX_OBSTACLES} obstacles, got {}",
                self.obstacles.len()
            ),
        )?;
        for (i, o) in self.obstacles.iter().enumerate() {
            o.validate(&format!("problem.obstacles[{i}]"))?;
        }
        self.avoidance.validate("problem.avoidance")?;
        positive("problem.cost_gain", self.cost_gain)?;
        non_negative("problem.distance_threshold", self.distance_threshold)?;
        crate::error::ensure_non_negative(
            "problem.cost_blend",
            self.cost_blend,
            " (0 leaves the cost tanh(k (d - d_th)))",
        )?;
        positive("problem.target_radius", self.target_radius)
    }
}

impl SamplingConfig {
    /// The box of training positions, `[[x_lo, x_hi], [y_lo, y_hi]]`.
    pub fn position_box(&self) -> [[f64; 2]; 2] {
        [
            self.position_x.unwrap_or(self.position),
            self.position_y.unwrap_or(self.position),
        ]
    }

    /// Checks the sampling section on its own (its consistency with the network and the
    /// training schedule is checked by [`super::Config::validate`]).
    pub fn validate(&self) -> Result<()> {
        let s = self;
        at_most("sampling.interior_points", s.interior_points, MAX_POINTS)?;
        at_most("sampling.terminal_points", s.terminal_points, MAX_POINTS)?;
        at_most(
            "sampling.trajectory_starts",
            s.trajectory_starts,
            MAX_TRAJECTORIES,
        )?;
        at_least_one("sampling.interior_points", s.interior_points as u64)?;
        at_least_one("sampling.resample_every", s.resample_every)?;
        interval("sampling.time", s.time)?;
        interval("sampling.position", s.position)?;
        if let Some(r) = s.position_x {
            interval("sampling.position_x", r)?;
        }
        if let Some(r) = s.position_y {
            interval("sampling.position_y", r)?;
        }
        interval("sampling.velocity", s.velocity)?;
        share("sampling.obstacle_fraction", s.obstacle_fraction)?;
        positive("sampling.obstacle_band", s.obstacle_band)?;
        share("sampling.near_target_fraction", s.near_target_fraction)?;
        positive("sampling.near_target_radius", s.near_target_radius)?;
        if let Some(v) = s.near_target_speed {
            positive("sampling.near_target_speed", v)?;
        }
        share("sampling.trajectory_fraction", s.trajectory_fraction)?;
        ensure(
            s.trajectory_fraction + s.near_target_fraction <= 1.0,
            "sampling.trajectory_fraction",
            format!(
                "trajectory_fraction + near_target_fraction must be <= 1, got {} + {}",
                s.trajectory_fraction, s.near_target_fraction
            ),
        )?;
        ensure(
            s.trajectory_fraction == 0.0 || (s.trajectory_refresh >= 1 && s.trajectory_starts >= 1),
            "sampling.trajectory_refresh",
            format!(
                "trajectory_refresh and trajectory_starts must be at least 1, got {} and {}",
                s.trajectory_refresh, s.trajectory_starts
            ),
        )
    }
}

impl TrainingConfig {
    /// Checks the optimiser and schedule settings.
    pub fn validate(&self) -> Result<()> {
        let t = self;
        at_least_one("training.steps", t.steps)?;
        at_most("training.steps", t.steps as usize, MAX_STEPS)?;
        positive("training.learning_rate", t.learning_rate)?;
        if let Some(f) = t.final_learning_rate {
            positive("training.final_learning_rate", f)?;
        }
        ensure(
            t.decay_start == 0 || t.final_learning_rate.is_some(),
            "training.decay_start",
            format!(
                "is {} but no training.final_learning_rate is set to decay to",
                t.decay_start
            ),
        )?;
        if let Some(d) = t.average_decay {
            ensure(
                d > 0.0 && d < 1.0,
                "training.average_decay",
                format!("must be in (0, 1), got {}", Num(d)),
            )?;
        }
        if let Some(r) = t.cost_gain_ramp {
            positive("training.cost_gain_ramp.from", r.from)?;
            ensure(
                r.steps >= 1,
                "training.cost_gain_ramp.steps",
                "must be at least 1 (or leave cost_gain_ramp out for a fixed gain)",
            )?;
        }
        for (name, b) in [("training.beta1", t.beta1), ("training.beta2", t.beta2)] {
            ensure(
                (0.0..1.0).contains(&b),
                name,
                format!("must be in [0, 1), got {}", Num(b)),
            )?;
        }
        positive("training.epsilon", t.epsilon)?;
        at_least_one("training.checkpoint_every", t.checkpoint_every)
    }
}

#[cfg(test)]
mod tests;
