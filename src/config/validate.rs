//! The checks of a whole configuration: each section's own, then what ties them together.

use super::Config;
use super::OutputForm;
use crate::model::disturbance::Disturbance;
use crate::model::obstacle::LandTreatment;
use crate::model::obstacle::containing;
use crate::model::problem::TrainingObjective;
use crate::{Error, Result};

impl Config {
    /// Checks every section ([`VehicleConfig::validate`], ..., each naming its fields), then
    /// what ties the sections together; the error names the field.
    pub fn validate(&self) -> Result<()> {
        self.vehicle.validate()?;
        self.disturbance.validate()?;
        self.problem.validate()?;
        self.controller.validate()?;
        self.architecture().validate()?;
        self.sampling.validate()?;
        self.training.validate()?;
        self.validate_links()
    }

    /// The checks across sections: the output form against the terminal points and the
    /// horizon, the trajectory refresh against the checkpoint interval.
    fn validate_links(&self) -> Result<()> {
        if self.controller.tracks() {
            if self.vehicle.kinematic_speed().is_some() {
                return Err(Error::invalid(
                    "controller.law",
                    "is \"tracking\", which steers a dynamic vehicle by the kinematic value, but the vehicle is kinematic: remove the key",
                ));
            }
            if !self.disturbance.is_water_velocity() {
                return Err(Error::invalid(
                    "controller.law",
                    "is \"tracking\", which needs a forecast's water velocity (`[disturbance] kind = \"gridded\"`), but this field is an acceleration: use \"value\" or remove the key",
                ));
            }
        }
        let s = &self.sampling;
        match self.network.output.kind {
            OutputForm::Value if s.terminal_points == 0 => {
                return Err(Error::invalid(
                    "sampling.terminal_points",
                    "must be at least 1 with network.output.kind = \"value\" (the terminal \
                     condition is learnt from them); set it, or use kind = \"time_to_go\"",
                ));
            }
            _ => {}
        }
        let [[x0, x1], [y0, y1]] = s.position_box();
        if let (Some(g), Disturbance::Gridded { file, .. }) =
            (self.disturbance.gridded(), &self.disturbance)
        {
            g.check_covers_horizon(self.problem.horizon, file)?;
            g.check_covers_box([x0, x1], [y0, y1], file)?;
        }
        let [tx, ty] = self.problem.target;
        if let Some(region) = &self.problem.target_region {
            self.validate_target_region(region)?;
        } else if !(x0 <= tx && tx <= x1 && y0 <= ty && ty <= y1) {
            return Err(Error::invalid(
                "problem.target",
                format!(
                    "{:?} lies outside the sampling box x in [{x0}, {x1}], y in [{y0}, {y1}] (sampling.position_x, position_y): the network would never see it; move the box or the target",
                    self.problem.target
                ),
            ));
        }
        self.validate_obstacles()?;
        if self.problem.objective == TrainingObjective::Reach {
            if self.disturbance.varies_in_time() {
                return Err(Error::invalid(
                    "problem.objective",
                    "\"reach\" needs a field that does not change with time (its level-set controller reads the value at the time to go, not at the clock's time); use \"surrogate\" in a forecast",
                ));
            }
            if !self.obstacles().is_empty() {
                return Err(Error::invalid(
                    "problem.objective",
                    "\"reach\" has no running cost, so no obstacle penalty to keep the vehicle off obstacles; remove [[problem.obstacles]] or use \"surrogate\"",
                ));
            }
            if s.trajectory_fraction > 0.0 {
                return Err(Error::invalid(
                    "sampling.trajectory_fraction",
                    "must be 0 with problem.objective = \"reach\": its controller reads the value at each state's time to go, not at the trajectory's clock (on-policy points placed there measured far worse: docs/lab/recipes.md, N)",
                ));
            }
            if self.network.output.kind != OutputForm::Value {
                return Err(Error::invalid(
                    "network.output.kind",
                    "must be \"value\" with problem.objective = \"reach\" (its terminal value d - r is learnt from the terminal points)",
                ));
            }
        }
        let [t_low, t_high] = s.time;
        if !(t_low <= 0.0 && t_high >= self.problem.horizon) {
            return Err(Error::invalid(
                "sampling.time",
                format!(
                    "must cover [0, problem.horizon] = [0, {}] (the times the policy is used at), got {}",
                    crate::error::Num(self.problem.horizon),
                    crate::error::Nums(&s.time)
                ),
            ));
        }
        if s.trajectory_fraction > 0.0
            && !self
                .training
                .checkpoint_every
                .is_multiple_of(s.trajectory_refresh)
        {
            return Err(Error::invalid(
                "sampling.trajectory_refresh",
                format!(
                    "training.checkpoint_every ({}) must be a multiple of it ({}), so that a resumed run rebuilds the same trajectories",
                    self.training.checkpoint_every, s.trajectory_refresh
                ),
            ));
        }
        Ok(())
    }

    /// The obstacles against the target and the sampling box: the target (and its disc) must
    /// be free, and some of the box must be.
    fn validate_obstacles(&self) -> Result<()> {
        let obstacles = &self.obstacles();
        if obstacles.is_empty() {
            return Ok(());
        }
        // Some of the box must be free: a grid of 64 x 64 cell centres.
        let [[x0, x1], [y0, y1]] = self.sampling.position_box();
        let n = 64;
        let free = (0..n * n).any(|k| {
            let p = [
                x0 + (x1 - x0) * ((k % n) as f64 + 0.5) / n as f64,
                y0 + (y1 - y0) * ((k / n) as f64 + 0.5) / n as f64,
            ];
            containing(obstacles, p).is_none()
        });
        if !free {
            return Err(Error::invalid(
                "problem.obstacles",
                format!(
                    "cover the whole sampling box x in [{x0}, {x1}], y in [{y0}, {y1}]: nothing is left to move in"
                ),
            ));
        }
        if self.problem.avoidance.land == LandTreatment::Guard
            && crate::model::obstacle::land(obstacles).is_some()
            && !self.controller.guards()
        {
            return Err(Error::invalid(
                "problem.avoidance.land",
                "is \"guard\", which leaves the land to the controller's obstacle guard, but \
                 the guard is off: set controller.guard_lookahead (s, > 0), or land = \"boundary\"",
            ));
        }
        if self.problem.target_region.is_none() {
            self.validate_target()?;
        }
        Ok(())
    }

    /// The name of obstacle `i` of [`Config::obstacles`] in messages: its table, or the
    /// forecast's land.
    pub(super) fn obstacle_name(&self, i: usize) -> String {
        if i < self.problem.obstacles.len() {
            format!("problem.obstacles[{i}]")
        } else {
            "disturbance.file (the forecast's land)".to_string()
        }
    }

    /// The target against the obstacles: off all of them, and no obstacle of the
    /// configuration within its disc (a coast may come within it: the reach rule still holds).
    pub(super) fn validate_target(&self) -> Result<()> {
        let obstacles = &self.obstacles();
        let target = self.problem.target;
        if let Some(i) = containing(obstacles, target) {
            return Err(Error::invalid(
                self.obstacle_name(i),
                format!("holds the target {target:?}: it could never be reached; move one of them"),
            ));
        }
        if let Some(i) = self
            .problem
            .obstacles
            .iter()
            .position(|o| o.signed_distance(target) < self.problem.target_radius)
        {
            return Err(Error::invalid(
                self.obstacle_name(i),
                format!(
                    "reaches into the target disc (radius problem.target_radius = {} around {target:?}): keep obstacles clear of it",
                    self.problem.target_radius
                ),
            ));
        }
        Ok(())
    }
}
