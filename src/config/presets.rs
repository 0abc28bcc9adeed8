//! The named recipes ([`Preset`]) and the configuration each gives for a preset field.

use super::{
    AvoidanceRamp, Config, GainRamp, ProblemConfig, SamplingConfig, TrainingConfig, VehicleConfig,
};
use crate::model::disturbance::{Disturbance, DisturbanceName};
use crate::model::problem::TrainingObjective;
use serde::{Deserialize, Serialize};

/// Named recipes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// The default: a short recipe that trains in about 3-4 minutes per disturbance on two
    /// cores and beats the baseline: 1,000 + 1,000 points resampled every 10 steps, 10% of the
    /// interior positions in the 2 m disc around the target, 36,000 Adam steps, at learning
    /// rate 1e-3 for 28,000 and then decaying exponentially to 1e-4, the model the moving
    /// average of the iterates (decay 0.999), and with obstacles their terms brought in after
    /// 6,000 steps over 10,000 (see `docs/lab/recipes.md` for how it was found, `docs/missions.md`
    /// for the obstacles).
    Quick,
    /// The authors' full recipe: 10^4 resamplings x 10 Adam steps at lr 1e-4, 10^4 + 10^4 points.
    Paper,
    /// The recipe closest to the optimum: `quick` run for 80,000 steps with the velocities of
    /// the near-target points drawn in the 1 m/s disc (the slow states of holding position),
    /// 80% of the interior points on the closed-loop trajectories of the network being
    /// trained, the learning rate 1e-3 for 60,000 steps and then decaying exponentially to
    /// 1e-4, and the sharper training cost `tanh(k (d - 0.5)) + 0.1 tanh(d - 0.5)` reached by
    /// continuation from `k = 1` over 40,000 steps; about 7 minutes per disturbance on two
    /// cores (see `docs/lab/recipes.md`).
    Best,
    /// The minimum-time recipe: the network trained to be the reach value
    /// ([`TrainingObjective::Reach`]: `W(t, s) = min (d(T) - r)`, no running cost, `W(T, s) =
    /// d - r`) and driven by its level-set controller (eq. 15 at the first zero of `W` in the
    /// time to go: the minimum time), on `quick`'s sampling and schedule run for 72,000 steps
    /// (108,000 on swirl; the learning rate decaying from 1e-3 to 1e-4 over the last 16,000);
    /// about 8-12 minutes per disturbance on two cores (see `docs/lab/recipes.md`, N).
    MinTime,
    /// The surrogate recipe: the `best` recipe's sampling and schedule on the authors' own
    /// cost `tanh(d - 0.5)` (no sharper gain, no blend), for the surrogate optimum itself
    /// (see `docs/lab/recipes.md`, M).
    Surrogate,
}

impl Preset {
    /// Every preset.
    pub const ALL: [Preset; 5] = [
        Preset::Quick,
        Preset::Paper,
        Preset::Best,
        Preset::MinTime,
        Preset::Surrogate,
    ];

    /// The preset of a name as the command line spells it ([`Preset::as_str`]).
    pub fn named(name: &str) -> Option<Preset> {
        Self::ALL.into_iter().find(|p| p.as_str() == name)
    }

    /// The preset of a name as the command line spells it, `min_time` taken for `min-time`;
    /// the error lists the names.
    pub fn parse(name: &str) -> crate::Result<Preset> {
        Self::named(&name.replace('_', "-")).ok_or_else(|| {
            crate::Error::invalid(
                "preset",
                format!(
                    "unknown preset `{name}`; expected one of quick, best, paper, min-time, surrogate"
                ),
            )
        })
    }

    /// Lower-case name, as the command line spells it.
    pub fn as_str(self) -> &'static str {
        match self {
            Preset::Quick => "quick",
            Preset::Paper => "paper",
            Preset::Best => "best",
            Preset::MinTime => "min-time",
            Preset::Surrogate => "surrogate",
        }
    }

    /// The path of its shipped network for `field` inside the repository:
    /// `models/{preset}_{field}.safetensors`, the preset's name with `_` for `-`
    /// (`models/min_time_swirl.safetensors`).
    pub fn shipped_model(self, field: DisturbanceName) -> String {
        format!(
            "models/{}_{field}.safetensors",
            self.as_str().replace('-', "_")
        )
    }
}

impl Config {
    /// The configuration of a preset for a named disturbance.
    pub fn preset(preset: Preset, disturbance: DisturbanceName) -> Self {
        let mut c = Config {
            seed: 0,
            vehicle: VehicleConfig::default(),
            disturbance: Disturbance::preset(disturbance),
            problem: ProblemConfig::default(),
            controller: super::ControllerConfig::default(),
            network: super::NetworkConfig::default(),
            sampling: SamplingConfig::default(),
            training: TrainingConfig::default(),
        };
        match preset {
            Preset::Paper => {}
            Preset::Quick => {
                c.sampling.interior_points = 1_000;
                c.sampling.terminal_points = 1_000;
                c.sampling.resample_every = 10;
                c.sampling.near_target_fraction = 0.1;
                c.sampling.near_target_radius = 2.0;
                c.training.steps = 36_000;
                c.training.learning_rate = 1e-3;
                c.training.final_learning_rate = Some(1e-4);
                c.training.decay_start = 28_000;
                c.training.average_decay = Some(0.999);
                c.training.checkpoint_every = 2_000;
                // With obstacles: the obstacle-free value first, then the penalty brought in
                // over the next 10,000 steps (docs/lab/missions.md: without it two of
                // four training seeds arrived later than the baseline).
                c.training.avoidance_ramp = Some(AvoidanceRamp {
                    start: 6_000,
                    steps: 10_000,
                });
            }
            Preset::Best => {
                c = Config::preset(Preset::Quick, disturbance);
                c.sampling.near_target_speed = Some(1.0);
                // Most interior points on the closed-loop trajectories of the network being
                // trained; the rest near the target (10%) and in the whole box (10%).
                c.sampling.trajectory_fraction = 0.8;
                c.training.steps = 80_000;
                c.training.decay_start = 60_000;
                c.training.checkpoint_every = 20_000;
                // A sharper training cost, `tanh(k (d - 0.5)) + 0.1 tanh(d - 0.5)`, a closer
                // stand-in for minimum time (evaluation keeps the authors' `tanh(d - 0.5)`): the sharp term for an early arrival, the small smooth one
                // to keep the pull towards the centre that holding station needs. Its gain is
                // reached by continuation from `k = 1` over the first 40,000 steps; `k` per
                // field, the gain whose network arrived within 1.5% of the minimum time on the
                // reference and seed-7 states with the most margin while closing >= 75% (a
                // seed-8 set as a check; docs/lab/recipes.md, K and L).
                c.problem.cost_gain = Self::best_cost_gain(disturbance);
                c.problem.cost_blend = 0.1;
                c.training.cost_gain_ramp = Some(GainRamp {
                    from: 1.0,
                    steps: 40_000,
                });
            }
            Preset::Surrogate => {
                c = Config::preset(Preset::Best, disturbance);
                c.problem.cost_gain = 1.0;
                c.problem.cost_blend = 0.0;
                c.training.cost_gain_ramp = None;
            }
            Preset::MinTime => {
                c = Config::preset(Preset::Quick, disturbance);
                c.problem.objective = TrainingObjective::Reach;
                // Two or three times `quick`'s steps, the decay over the last 16,000 (the
                // swirl at 36,000 steps 3.7% above the minimum time on the reference states,
                // at 72,000 0.56%, at 108,000 0.41%; docs/lab/recipes.md, N).
                c.training.steps = Self::min_time_steps(disturbance);
                c.training.decay_start = c.training.steps - 16_000;
            }
        }
        c
    }

    /// The `min-time` recipe's steps for a field (docs/lab/recipes.md, N): 108,000 on swirl, 72,000
    /// elsewhere (at 72,000 the swirl arrives 0.56-0.62% after the minimum time, the current and
    /// constant fields 0.07-0.22%).
    pub fn min_time_steps(disturbance: DisturbanceName) -> u64 {
        match disturbance {
            DisturbanceName::Swirl => 108_000,
            _ => 72_000,
        }
    }

    /// The `best` recipe's training-cost gain for a field (docs/lab/recipes.md, K and L): 20 on
    /// swirl and on the constant field, 5 on the current; 10 for a field without a measured
    /// choice.
    pub fn best_cost_gain(disturbance: DisturbanceName) -> f64 {
        match disturbance {
            DisturbanceName::Swirl | DisturbanceName::Constant => 20.0,
            DisturbanceName::Current => 5.0,
            DisturbanceName::None => 10.0,
        }
    }
}

impl super::TrainingConfig {
    /// The fine-tuning schedule of a run warm-started from another model (`train --init`): a
    /// sixth of the steps (at least 1,000; checkpoints every `checkpoint_every` steps or at the
    /// end), the learning rate from `min(lr, 3 final)` decaying to `final` (`lr / 10` without a
    /// decay) over the run, no continuation ramps (the network already carries the final
    /// cost's gain and the obstacles), the same averaging. For the `quick` preset: 6,000 steps
    /// from 3e-4 to 1e-4.
    pub fn fine_tuning(&self) -> Self {
        let last = self
            .final_learning_rate
            .unwrap_or(self.learning_rate / 10.0);
        let steps = (self.steps / 6).max(1_000);
        super::TrainingConfig {
            steps,
            learning_rate: self.learning_rate.min(3.0 * last),
            final_learning_rate: Some(last),
            decay_start: 0,
            checkpoint_every: self.checkpoint_every.min(steps),
            cost_gain_ramp: None,
            avoidance_ramp: None,
            ..*self
        }
    }
}
