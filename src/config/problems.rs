//! The optimal control problems a configuration describes: its dynamics, the surrogate problem
//! trained on, the minimum-time problem scored, and the training cost in words.

use super::{Config, VehicleConfig, VehicleModel};
use crate::model::problem::{MinimumTimeProblem, RunningCost, SurrogateProblem, TrainingObjective};
use crate::model::vehicle::{Dynamics, VehicleKind};

impl Config {
    /// The vehicle dynamics.
    pub fn dynamics(&self) -> Dynamics {
        match self.vehicle.kinematic_speed() {
            Some(speed) => Dynamics::kinematic(speed, self.disturbance.clone()),
            None => Dynamics {
                friction: self.vehicle.friction,
                thrust: self.vehicle.thrust,
                disturbance: self.disturbance.clone(),
                kind: VehicleKind::Dynamic,
            },
        }
    }

    /// The configuration of the problem the value network is trained on: this one, or under
    /// the tracking law ([`super::ControlLaw::Tracking`]) the same mission for the kinematic
    /// vehicle of the dynamic vehicle's still-water speed `S = a / kf`, the law left out and
    /// the dynamic-only settings at their defaults ([`Config::DYNAMIC_ONLY`]).
    pub fn value_config(&self) -> Config {
        if !self.controller.tracks() || self.vehicle.kinematic_speed().is_some() {
            return self.clone();
        }
        let mut c = self.clone();
        c.vehicle = VehicleConfig {
            kind: VehicleModel::Kinematic,
            speed: Some(self.dynamics().still_water_speed()),
            ..VehicleConfig::default()
        };
        c.controller.law = None;
        c.without_unused()
    }

    /// The surrogate problem the network is trained on.
    pub fn surrogate(&self) -> SurrogateProblem {
        SurrogateProblem {
            dynamics: self.dynamics(),
            cost: RunningCost {
                gain: self.problem.cost_gain,
                threshold: self.problem.distance_threshold,
                blend: self.problem.cost_blend,
            },
            horizon: self.problem.horizon,
            target: self.problem.target,
            obstacles: self.obstacles(),
            avoidance: self.problem.avoidance,
            objective: self.problem.objective,
            radius: self.problem.target_radius,
        }
    }

    /// The running cost a run trains on, in words, when it is not the authors' `tanh(d - 0.5)`
    /// from the first step (`None` when it is): the report says what was changed.
    pub fn training_cost_change(&self) -> Option<String> {
        let (k, th) = (self.problem.cost_gain, self.problem.distance_threshold);
        let b = self.problem.cost_blend;
        let ramp = self.training.cost_gain_ramp.filter(|r| r.from != k);
        if self.problem.objective == TrainingObjective::Reach {
            return Some(format!(
                "the reach value W(t, s) = min (d(T) - r) (no running cost, W(T, s) = d - r; the {} s horizon), its controller at the first zero of W in the time to go: the minimum time",
                self.problem.horizon
            ));
        }
        if k == 1.0 && th == 0.5 && b == 0.0 && ramp.is_none() {
            return None;
        }
        let mut text = if k == 1.0 {
            format!("tanh(d - {th})")
        } else {
            format!("tanh({k} (d - {th}))")
        };
        if b != 0.0 {
            text.push_str(&format!(" + {b} tanh(d - {th})"));
        }
        if let Some(r) = ramp {
            text.push_str(&format!(
                ", its gain rising geometrically from {} to {k} over the first {} steps",
                r.from, r.steps
            ));
        }
        Some(text)
    }

    /// The minimum-time problem.
    pub fn minimum_time(&self) -> MinimumTimeProblem {
        MinimumTimeProblem {
            dynamics: self.dynamics(),
            target: self.problem.target,
            radius: self.problem.target_radius,
        }
    }
}
