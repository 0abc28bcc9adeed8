//! Run configuration (TOML), presets, and the problem it describes.
//!
//! Every setting of the authors' recipe (`shared/reference/README.md`) is here, with their
//! values as the [`Preset::Paper`] defaults. A configuration file only needs the fields it
//! changes: it is laid over the chosen preset.

use crate::model::disturbance::{Disturbance, DisturbanceName};
use crate::model::problem::{MinimumTimeProblem, RunningCost, SurrogateProblem};
use crate::model::vehicle::Dynamics;
use crate::net::{Architecture, Output};
use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Vehicle parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleConfig {
    /// Friction `kf` (1/s).
    pub friction: f64,
}

impl Default for VehicleConfig {
    fn default() -> Self {
        VehicleConfig { friction: 0.5 }
    }
}

/// The problems: surrogate running cost and horizon, and the minimum-time target radius.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProblemConfig {
    /// Gain `k` of the running cost `tanh(k (d - d_th))`.
    pub cost_gain: f64,
    /// Threshold `d_th` (m) of the running cost.
    pub distance_threshold: f64,
    /// Weight `b` of a smooth term `b tanh(d - d_th)` added to the running cost (0: the
    /// authors' shape; see [`RunningCost`]).
    pub cost_blend: f64,
    /// Horizon `T` (s).
    pub horizon: f64,
    /// Radius (m) of the target disc of the minimum-time problem.
    pub target_radius: f64,
}

impl Default for ProblemConfig {
    fn default() -> Self {
        ProblemConfig {
            cost_gain: 1.0,
            distance_threshold: 0.5,
            cost_blend: 0.0,
            horizon: 10.0,
            target_radius: 0.5,
        }
    }
}

/// Where and how many training points are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SamplingConfig {
    /// Interior (collocation) points per resampling.
    pub interior_points: usize,
    /// Terminal points (at `t = T`) per resampling.
    pub terminal_points: usize,
    /// Adam steps between resamplings.
    pub resample_every: u64,
    /// Interior time range `[t_min, t_max]` (the authors: `[1e-10 - 0.1 (T - 1e-10), T]` = `[-1, 10]`).
    pub time: [f64; 2],
    /// Range of `x` and of `y` (m).
    pub position: [f64; 2],
    /// Range of `vx` and of `vy` (m/s).
    pub velocity: [f64; 2],
    /// Share of interior points whose position is drawn uniformly in the disc of radius
    /// `near_target_radius` around the target instead of in the box (0: the authors' uniform
    /// sampling). Velocities and times are drawn as for the others.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub near_target_fraction: f64,
    /// Radius (m) of that disc.
    #[serde(default = "default_near_radius")]
    pub near_target_radius: f64,
    /// When set, the velocities of those near-target points are drawn uniformly in the disc of
    /// this radius (m/s) instead of the box: the slow states of holding position at the target.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub near_target_speed: Option<f64>,
    /// Share of the near-target points that get those slow velocities (the rest keep the box's
    /// velocities); only with `near_target_speed`.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub near_target_slow_share: f64,
    /// Share of interior points (after the near-target ones) whose position is drawn uniformly
    /// in the square `focus_position x focus_position` instead of the whole box: more points
    /// where the evaluated trajectories run, while the box still holds where they may go
    /// (0: none). Velocities and times are drawn as for the others.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub focus_fraction: f64,
    /// Range of `x` and of `y` (m) of those points.
    #[serde(default = "default_focus", skip_serializing_if = "is_default_focus")]
    pub focus_position: [f64; 2],
    /// Share of interior points (after the near-target and focus ones) drawn on the closed-loop
    /// trajectories of the network being trained (on-policy sampling): the time and state of a
    /// random step of one of [`SamplingConfig::trajectory_starts`] trajectories, moved by a
    /// uniform jitter of up to 0.25 m, 0.1 m/s and 0.05 s per coordinate (0: none). The
    /// trajectories start from states drawn as the paper's evaluation states are (`x, y` in
    /// `[-8, 8]`, `vx, vy` in `[-2, 2]`, fresh ones at every refresh, never the reference
    /// states) and run the evaluation grid (1000 steps of 0.01 s).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub trajectory_fraction: f64,
    /// Adam steps between refreshes of those trajectories from the current model (the moving
    /// average when one is kept). `training.checkpoint_every` must be a multiple of it, so a
    /// resumed run rebuilds exactly the trajectories the uninterrupted one used.
    #[serde(
        default = "default_trajectory_refresh",
        skip_serializing_if = "is_default_refresh"
    )]
    pub trajectory_refresh: u64,
    /// Trajectories per refresh.
    #[serde(
        default = "default_trajectory_starts",
        skip_serializing_if = "is_default_starts"
    )]
    pub trajectory_starts: usize,
}

fn default_trajectory_refresh() -> u64 {
    2_000
}

fn is_default_refresh(v: &u64) -> bool {
    *v == default_trajectory_refresh()
}

fn default_trajectory_starts() -> usize {
    64
}

fn is_default_starts(v: &usize) -> bool {
    *v == default_trajectory_starts()
}

fn default_focus() -> [f64; 2] {
    [-10.0, 10.0]
}

fn is_default_focus(v: &[f64; 2]) -> bool {
    *v == default_focus()
}

fn is_zero_u64(v: &u64) -> bool {
    *v == 0
}

fn one() -> f64 {
    1.0
}

fn is_one(v: &f64) -> bool {
    *v == 1.0
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

fn default_near_radius() -> f64 {
    5.0
}

impl Default for SamplingConfig {
    fn default() -> Self {
        SamplingConfig {
            interior_points: 10_000,
            terminal_points: 10_000,
            resample_every: 10,
            time: [1e-10 - 0.1 * (10.0 - 1e-10), 10.0],
            position: [-20.0, 20.0],
            velocity: [-4.0, 4.0],
            near_target_fraction: 0.0,
            near_target_radius: default_near_radius(),
            near_target_speed: None,
            near_target_slow_share: 1.0,
            focus_fraction: 0.0,
            focus_position: default_focus(),
            trajectory_fraction: 0.0,
            trajectory_refresh: default_trajectory_refresh(),
            trajectory_starts: default_trajectory_starts(),
        }
    }
}

/// Floating-point precision of training.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Precision {
    /// 32-bit (fast; the authors' TensorFlow precision).
    F32,
    /// 64-bit (for checks).
    F64,
}

/// Optimiser and run length.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainingConfig {
    /// Total Adam steps.
    pub steps: u64,
    /// Adam learning rate (at the first step).
    pub learning_rate: f64,
    /// Learning rate at the last step, reached by exponential decay
    /// `lr_k = lr (final / lr)^((k - k0) / (steps - 1 - k0))` for `k >= k0 = decay_start`
    /// (`lr` before it); absent: constant (the authors).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub final_learning_rate: Option<f64>,
    /// Step `k0` at which the decay to `final_learning_rate` starts (0: from the first step; a
    /// run of at most `k0 + 1` steps, `--steps` shortened, keeps the rate constant).
    #[serde(default, skip_serializing_if = "is_zero_u64")]
    pub decay_start: u64,
    /// Exponential moving average of the iterates, `a = decay a + (1 - decay) p` after every
    /// step (Polyak-Ruppert averaging in optax's `ema` form); the written model holds `a`.
    /// Absent: the last iterate (the authors).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub average_decay: Option<f64>,
    /// Adam `beta1`.
    pub beta1: f64,
    /// Adam `beta2`.
    pub beta2: f64,
    /// Adam `epsilon`.
    pub epsilon: f64,
    /// Precision of the training arithmetic.
    pub precision: Precision,
    /// Steps between checkpoints (a checkpoint is also written at the end).
    pub checkpoint_every: u64,
    /// Continuation in the running cost's gain: the batches of step `k` carry the cost
    /// `tanh(k_k (d - d_th))` with `k_k = from (k_final / from)^(min(k, steps) / steps)`, rising
    /// geometrically from `from` to `problem.cost_gain` over the first `steps` steps and held
    /// there (absent: `problem.cost_gain` from the first step). A sharp cost is hard to learn
    /// from scratch; starting from the smooth one lets the network follow it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cost_gain_ramp: Option<GainRamp>,
}

/// A geometric ramp of the running cost's gain (see [`TrainingConfig::cost_gain_ramp`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainRamp {
    /// Gain at step 0.
    pub from: f64,
    /// Steps over which the gain rises to `problem.cost_gain`.
    pub steps: u64,
}

impl Default for TrainingConfig {
    fn default() -> Self {
        TrainingConfig {
            steps: 100_000,
            learning_rate: 1e-4,
            final_learning_rate: None,
            decay_start: 0,
            average_decay: None,
            beta1: 0.9,
            beta2: 0.999,
            epsilon: 1e-8,
            precision: Precision::F32,
            checkpoint_every: 1000,
            cost_gain_ramp: None,
        }
    }
}

/// A whole run: problem, network, sampling, training and seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Seed of every random choice (initialisation and sampling).
    #[serde(default)]
    pub seed: u64,
    /// Vehicle parameters.
    #[serde(default)]
    pub vehicle: VehicleConfig,
    /// The disturbance field.
    #[serde(default = "default_disturbance")]
    pub disturbance: Disturbance,
    /// Problem parameters.
    #[serde(default)]
    pub problem: ProblemConfig,
    /// Network size.
    #[serde(default)]
    pub network: Architecture,
    /// Sampling of training points.
    #[serde(default)]
    pub sampling: SamplingConfig,
    /// Optimiser and run length.
    #[serde(default)]
    pub training: TrainingConfig,
}

fn default_disturbance() -> Disturbance {
    Disturbance::preset(DisturbanceName::Swirl)
}

/// Named recipes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// The default: a short recipe that trains in about 3-4 minutes per disturbance on two
    /// cores and beats the baseline: 1,000 + 1,000 points resampled every 10 steps, 10% of the
    /// interior positions in the 2 m disc around the target, 36,000 Adam steps, at learning
    /// rate 1e-3 for 28,000 and then decaying exponentially to 1e-4, the model the moving
    /// average of the iterates (decay 0.999) (see `docs/recipes.md` for how it was found).
    Quick,
    /// The authors' full recipe: 10^4 resamplings x 10 Adam steps at lr 1e-4, 10^4 + 10^4 points.
    Paper,
    /// The recipe closest to the optimum (issue #6): `quick` run for 240,000 steps, with the
    /// velocities of the near-target points drawn in the 1 m/s disc (the slow states of holding
    /// position), the learning rate 1e-3 for 200,000 steps and then decaying exponentially to
    /// 1e-4 at the last, checkpoints every 20,000 steps; about 20 minutes per disturbance on
    /// two cores (see `docs/recipes.md`).
    Best,
}

impl Preset {
    /// Lower-case name.
    pub fn as_str(self) -> &'static str {
        match self {
            Preset::Quick => "quick",
            Preset::Paper => "paper",
            Preset::Best => "best",
        }
    }
}

impl TrainingConfig {
    /// The learning rate of step `k` (0-based).
    pub fn learning_rate_at(&self, k: u64) -> f64 {
        match self.final_learning_rate {
            Some(f) if self.steps > self.decay_start + 1 && k >= self.decay_start => {
                let span = (self.steps - 1 - self.decay_start) as f64;
                self.learning_rate
                    * (f / self.learning_rate).powf((k - self.decay_start) as f64 / span)
            }
            _ => self.learning_rate,
        }
    }

    /// The running cost's gain for the batches of step `k` (0-based), `problem.cost_gain =
    /// target` at the end of [`TrainingConfig::cost_gain_ramp`].
    pub fn cost_gain_at(&self, k: u64, target: f64) -> f64 {
        match self.cost_gain_ramp {
            Some(r) if r.steps > 0 && k < r.steps => {
                r.from * (target / r.from).powf(k as f64 / r.steps as f64)
            }
            _ => target,
        }
    }

    /// Whether a run of `self` that has done `done` steps is also the first `done` steps of a
    /// run of `longer`: the same optimiser and precision and the same learning rate at every
    /// step so far, with at least as many steps in all (only the schedule ahead and the
    /// checkpoint interval may differ).
    pub fn is_prefix_of(&self, longer: &TrainingConfig, done: u64) -> bool {
        let same_optimiser = self.beta1 == longer.beta1
            && self.beta2 == longer.beta2
            && self.epsilon == longer.epsilon
            && self.average_decay == longer.average_decay
            && self.precision == longer.precision
            && self.cost_gain_ramp == longer.cost_gain_ramp;
        same_optimiser
            && done <= self.steps
            && done <= longer.steps
            && (0..done).all(|k| self.learning_rate_at(k) == longer.learning_rate_at(k))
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
            network: Architecture::default(),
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
            }
            Preset::Best => {
                c = Config::preset(Preset::Quick, disturbance);
                c.sampling.near_target_speed = Some(1.0);
                // Most interior points on the closed-loop trajectories of the network being
                // trained; the rest near the target (10%) and in the whole box (10%).
                c.sampling.trajectory_fraction = 0.8;
                c.training.steps = 80_000;
                c.training.final_learning_rate = Some(1e-4);
                c.training.decay_start = 60_000;
                c.training.checkpoint_every = 20_000;
                // A sharper training cost, `tanh(k (d - 0.5)) + 0.1 tanh(d - 0.5)`, a closer
                // stand-in for minimum time (issue #6.5; evaluation keeps the authors'
                // `tanh(d - 0.5)`): the sharp term for an early arrival, the small smooth one
                // to keep the pull towards the centre that holding station needs. Its gain is
                // reached by continuation from `k = 1` over the first 40,000 steps; `k` per
                // field, the gain whose network arrived within 1.5% of the minimum time on the
                // reference and seed-7 states with the most margin while closing >= 75% (a
                // seed-8 set as a check; docs/recipes.md, K and L).
                c.problem.cost_gain = Self::best_cost_gain(disturbance);
                c.problem.cost_blend = 0.1;
                c.training.cost_gain_ramp = Some(GainRamp {
                    from: 1.0,
                    steps: 40_000,
                });
            }
        }
        c
    }

    /// The `best` recipe's training-cost gain for a field (docs/recipes.md, K and L): 20 on
    /// swirl and on the constant field, 5 on the current; 10 for a field without a measured
    /// choice.
    pub fn best_cost_gain(disturbance: DisturbanceName) -> f64 {
        match disturbance {
            DisturbanceName::Swirl | DisturbanceName::Constant => 20.0,
            DisturbanceName::Current => 5.0,
            DisturbanceName::None => 10.0,
        }
    }

    /// Lays the TOML file at `path` over `base`: fields the file names replace those of `base`.
    /// Errors name the file, the line and the field.
    pub fn overlay_file(base: &Config, path: &Path) -> Result<Config> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::overlay_str(base, &text, path)
    }

    /// As [`Config::overlay_file`], from text; `origin` names the source in errors.
    pub fn overlay_str(base: &Config, text: &str, origin: &Path) -> Result<Config> {
        let cfg_err = |message: String| Error::Config {
            path: origin.to_path_buf(),
            message,
        };
        // First pass: the file alone, for line-accurate errors on unknown fields and types.
        let _: Config = toml::from_str(text).map_err(|e| cfg_err(e.to_string()))?;
        let file: toml::Table = toml::from_str(text).map_err(|e| cfg_err(e.to_string()))?;
        let mut merged = toml::Table::try_from(base).map_err(|e| cfg_err(e.to_string()))?;
        merge(&mut merged, file);
        let cfg: Config = merged
            .try_into()
            .map_err(|e: toml::de::Error| cfg_err(e.to_string()))?;
        cfg.validate().map_err(|e| cfg_err(e.to_string()))?;
        Ok(cfg)
    }

    /// The configuration as TOML text.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("a Config always serialises")
    }

    /// Parses a whole configuration from TOML text (as stored in checkpoints).
    pub fn from_toml(text: &str, origin: &Path) -> Result<Config> {
        let cfg: Config = toml::from_str(text).map_err(|e| Error::Config {
            path: origin.to_path_buf(),
            message: e.to_string(),
        })?;
        cfg.validate().map_err(|e| Error::Config {
            path: origin.to_path_buf(),
            message: e.to_string(),
        })?;
        Ok(cfg)
    }

    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<()> {
        self.surrogate().validate()?;
        self.network.validate()?;
        let s = &self.sampling;
        if s.interior_points == 0 {
            return Err(Error::invalid(
                "sampling.interior_points",
                "must be at least 1",
            ));
        }
        match self.network.output {
            Output::Value if s.terminal_points == 0 => {
                return Err(Error::invalid(
                    "sampling.terminal_points",
                    "must be at least 1 with network.output.kind = \"value\" (the terminal \
                     condition is learnt from them); set it, or use kind = \"time_to_go\"",
                ));
            }
            Output::TimeToGo { horizon } if horizon != self.problem.horizon => {
                return Err(Error::invalid(
                    "network.output.horizon",
                    format!(
                        "is {horizon} but problem.horizon is {}: they must be equal",
                        self.problem.horizon
                    ),
                ));
            }
            _ => {}
        }
        if let Some(d) = self.training.average_decay
            && !(d > 0.0 && d < 1.0)
        {
            return Err(Error::invalid(
                "training.average_decay",
                format!("must be in (0, 1), got {d}"),
            ));
        }
        if s.resample_every == 0 {
            return Err(Error::invalid(
                "sampling.resample_every",
                "must be at least 1",
            ));
        }
        for (name, r) in [
            ("sampling.time", s.time),
            ("sampling.position", s.position),
            ("sampling.velocity", s.velocity),
        ] {
            if !(r[0].is_finite() && r[1].is_finite() && r[0] < r[1]) {
                return Err(Error::invalid(
                    name,
                    format!("must be [low, high] with low < high, got {r:?}"),
                ));
            }
        }
        if !(0.0..=1.0).contains(&s.near_target_fraction) {
            return Err(Error::invalid(
                "sampling.near_target_fraction",
                format!("must be in [0, 1], got {}", s.near_target_fraction),
            ));
        }
        if let Some(v) = s.near_target_speed
            && !(v.is_finite() && v > 0.0)
        {
            return Err(Error::invalid(
                "sampling.near_target_speed",
                format!("must be > 0, got {v}"),
            ));
        }
        if !(0.0..=1.0).contains(&s.near_target_slow_share) {
            return Err(Error::invalid(
                "sampling.near_target_slow_share",
                format!("must be in [0, 1], got {}", s.near_target_slow_share),
            ));
        }
        if !(0.0..=1.0).contains(&s.focus_fraction)
            || s.focus_fraction + s.near_target_fraction > 1.0
        {
            return Err(Error::invalid(
                "sampling.focus_fraction",
                format!(
                    "must be in [0, 1] with focus_fraction + near_target_fraction <= 1, got {} (near_target_fraction {})",
                    s.focus_fraction, s.near_target_fraction
                ),
            ));
        }
        if !(0.0..=1.0).contains(&s.trajectory_fraction)
            || s.trajectory_fraction + s.focus_fraction + s.near_target_fraction > 1.0
        {
            return Err(Error::invalid(
                "sampling.trajectory_fraction",
                format!(
                    "must be in [0, 1] with trajectory_fraction + focus_fraction + near_target_fraction <= 1, got {} (focus {}, near target {})",
                    s.trajectory_fraction, s.focus_fraction, s.near_target_fraction
                ),
            ));
        }
        if s.trajectory_fraction > 0.0 {
            if s.trajectory_refresh == 0 || s.trajectory_starts == 0 {
                return Err(Error::invalid(
                    "sampling.trajectory_refresh",
                    format!(
                        "trajectory_refresh and trajectory_starts must be at least 1, got {} and {}",
                        s.trajectory_refresh, s.trajectory_starts
                    ),
                ));
            }
            if !self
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
        }
        let [flo, fhi] = s.focus_position;
        if !(flo.is_finite() && fhi.is_finite() && flo < fhi) {
            return Err(Error::invalid(
                "sampling.focus_position",
                format!("must be [lo, hi] with lo < hi, got [{flo}, {fhi}]"),
            ));
        }
        if !(s.near_target_radius.is_finite() && s.near_target_radius > 0.0) {
            return Err(Error::invalid(
                "sampling.near_target_radius",
                format!("must be > 0, got {}", s.near_target_radius),
            ));
        }
        let t = &self.training;
        if !(t.learning_rate.is_finite() && t.learning_rate > 0.0) {
            return Err(Error::invalid(
                "training.learning_rate",
                format!("must be > 0, got {}", t.learning_rate),
            ));
        }
        if let Some(f) = t.final_learning_rate
            && !(f.is_finite() && f > 0.0)
        {
            return Err(Error::invalid(
                "training.final_learning_rate",
                format!("must be > 0, got {f}"),
            ));
        }
        if t.decay_start > 0 && t.final_learning_rate.is_none() {
            return Err(Error::invalid(
                "training.decay_start",
                format!(
                    "is {} but no training.final_learning_rate is set to decay to",
                    t.decay_start
                ),
            ));
        }
        if let Some(r) = t.cost_gain_ramp {
            if !(r.from.is_finite() && r.from > 0.0) {
                return Err(Error::invalid(
                    "training.cost_gain_ramp.from",
                    format!("must be finite and > 0, got {}", r.from),
                ));
            }
            if r.steps == 0 {
                return Err(Error::invalid(
                    "training.cost_gain_ramp.steps",
                    "must be at least 1 (or leave cost_gain_ramp out for a fixed gain)",
                ));
            }
        }
        for (name, b) in [("training.beta1", t.beta1), ("training.beta2", t.beta2)] {
            if !(0.0..1.0).contains(&b) {
                return Err(Error::invalid(name, format!("must be in [0, 1), got {b}")));
            }
        }
        if !(t.epsilon.is_finite() && t.epsilon > 0.0) {
            return Err(Error::invalid(
                "training.epsilon",
                format!("must be > 0, got {}", t.epsilon),
            ));
        }
        if t.checkpoint_every == 0 {
            return Err(Error::invalid(
                "training.checkpoint_every",
                "must be at least 1",
            ));
        }
        if !(self.problem.target_radius.is_finite() && self.problem.target_radius > 0.0) {
            return Err(Error::invalid(
                "problem.target_radius",
                format!("must be > 0, got {}", self.problem.target_radius),
            ));
        }
        Ok(())
    }

    /// The vehicle dynamics.
    pub fn dynamics(&self) -> Dynamics {
        Dynamics {
            friction: self.vehicle.friction,
            disturbance: self.disturbance.clone(),
        }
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
        }
    }

    /// The running cost a run trains on, in words, when it is not the authors' `tanh(d - 0.5)`
    /// from the first step (`None` when it is): the report says what was changed (issue #6.5).
    pub fn training_cost_change(&self) -> Option<String> {
        let (k, th) = (self.problem.cost_gain, self.problem.distance_threshold);
        let b = self.problem.cost_blend;
        let ramp = self.training.cost_gain_ramp.filter(|r| r.from != k);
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
            radius: self.problem.target_radius,
        }
    }
}

fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            // A disturbance is replaced whole: its fields depend on its kind.
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) if k != "disturbance" => {
                merge(b, o)
            }
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The ramp's gains against values worked out by hand: `2 (8 / 2)^(k / 4)`.
    #[test]
    fn cost_gain_ramp_is_geometric_then_held() {
        let mut t = TrainingConfig {
            cost_gain_ramp: Some(GainRamp {
                from: 2.0,
                steps: 4,
            }),
            ..TrainingConfig::default()
        };
        let want = [
            2.0,
            2.0 * 2f64.sqrt(),
            4.0,
            4.0 * 2f64.sqrt(),
            8.0,
            8.0,
            8.0,
        ];
        for (k, w) in want.iter().enumerate() {
            let g = t.cost_gain_at(k as u64, 8.0);
            assert!((g - w).abs() < 1e-12, "step {k}: {g} vs {w}");
        }
        t.cost_gain_ramp = None;
        assert_eq!(t.cost_gain_at(0, 8.0), 8.0);
    }

    #[test]
    fn the_training_cost_is_described_when_changed() {
        let mut c = Config::preset(Preset::Quick, DisturbanceName::Current);
        assert_eq!(c.training_cost_change(), None);
        c.problem.cost_gain = 10.0;
        assert_eq!(
            c.training_cost_change().as_deref(),
            Some("tanh(10 (d - 0.5))")
        );
        c.training.cost_gain_ramp = Some(GainRamp {
            from: 1.0,
            steps: 40_000,
        });
        assert_eq!(
            c.training_cost_change().as_deref(),
            Some(
                "tanh(10 (d - 0.5)), its gain rising geometrically from 1 to 10 over the first 40000 steps"
            )
        );
        c.problem.cost_gain = 1.0;
        c.training.cost_gain_ramp = None;
        c.problem.distance_threshold = 0.3;
        assert_eq!(c.training_cost_change().as_deref(), Some("tanh(d - 0.3)"));
        c.problem.distance_threshold = 0.5;
        c.problem.cost_gain = 14.0;
        c.problem.cost_blend = 0.25;
        assert_eq!(
            c.training_cost_change().as_deref(),
            Some("tanh(14 (d - 0.5)) + 0.25 tanh(d - 0.5)")
        );
        assert_eq!(c.surrogate().cost.blend, 0.25);
    }

    #[test]
    fn cost_gain_and_blend_are_validated() {
        let mut c = Config::preset(Preset::Quick, DisturbanceName::Swirl);
        for (gain, blend, field) in [
            (0.0, 0.0, "problem.cost_gain"),
            (f64::NAN, 0.0, "problem.cost_gain"),
            (1.0, -0.5, "problem.cost_blend"),
            (1.0, f64::INFINITY, "problem.cost_blend"),
        ] {
            c.problem.cost_gain = gain;
            c.problem.cost_blend = blend;
            let e = c.validate().unwrap_err().to_string();
            assert!(e.contains(field), "{gain} {blend}: {e}");
        }
        c.problem.cost_gain = 14.0;
        c.problem.cost_blend = 0.5;
        c.validate().unwrap();
    }

    #[test]
    fn cost_gain_ramp_is_validated_and_part_of_the_resumable_prefix() {
        let mut c = Config::preset(Preset::Best, DisturbanceName::Swirl);
        c.training.cost_gain_ramp = Some(GainRamp {
            from: 0.0,
            steps: 10,
        });
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("training.cost_gain_ramp.from"), "{e}");
        c.training.cost_gain_ramp = Some(GainRamp {
            from: 1.0,
            steps: 0,
        });
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("training.cost_gain_ramp.steps"), "{e}");
        c.training.cost_gain_ramp = Some(GainRamp {
            from: 1.0,
            steps: 10,
        });
        c.validate().unwrap();
        let mut other = c.training;
        other.cost_gain_ramp = Some(GainRamp {
            from: 1.0,
            steps: 20,
        });
        assert!(
            !c.training.is_prefix_of(&other, 5),
            "another ramp is another run"
        );
        assert!(c.training.is_prefix_of(&c.training, 5));
        // From TOML, with an unknown field refused.
        let t: TrainingConfig =
            toml::from_str("[cost_gain_ramp]\nfrom = 1.0\nsteps = 40000\n").unwrap();
        assert_eq!(
            t.cost_gain_ramp,
            Some(GainRamp {
                from: 1.0,
                steps: 40_000
            })
        );
        assert!(
            toml::from_str::<TrainingConfig>("[cost_gain_ramp]\nfrom = 1.0\nstep = 4\n").is_err()
        );
    }

    #[test]
    fn overlay_changes_only_named_fields() {
        let base = Config::preset(Preset::Quick, DisturbanceName::Current);
        let c = Config::overlay_str(
            &base,
            "seed = 3\n[training]\nsteps = 17\n",
            Path::new("x.toml"),
        )
        .unwrap();
        assert_eq!(c.seed, 3);
        assert_eq!(c.training.steps, 17);
        assert_eq!(c.training.learning_rate, base.training.learning_rate);
        assert_eq!(c.disturbance, base.disturbance);
    }

    #[test]
    fn errors_name_file_line_and_field() {
        let base = Config::preset(Preset::Paper, DisturbanceName::Swirl);
        let e = Config::overlay_str(
            &base,
            "seed = 1\n[training]\nstepz = 3\n",
            Path::new("run.toml"),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("run.toml") && e.contains("line 3") && e.contains("stepz"),
            "{e}"
        );
        let e = Config::overlay_str(
            &base,
            "[training]\nsteps = \"many\"\n",
            Path::new("run.toml"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("line 2") && e.contains("steps"), "{e}");
        let e = Config::overlay_str(
            &base,
            "[training]\nlearning_rate = -1.0\n",
            Path::new("run.toml"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("training.learning_rate"), "{e}");
        let e = Config::overlay_str(
            &base,
            "[disturbance]\nkind = \"tornado\"\n",
            Path::new("run.toml"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("tornado") && e.contains("line"), "{e}");
    }

    #[test]
    fn output_form_terminal_points_and_averaging_are_checked() {
        let base = Config::preset(Preset::Quick, DisturbanceName::Swirl);
        let p = Path::new("r.toml");
        let tg = "[network.output]\nkind = \"time_to_go\"\nhorizon = 10.0\n";
        let c = Config::overlay_str(&base, &format!("{tg}[sampling]\nterminal_points = 0\n"), p)
            .unwrap();
        assert_eq!(c.network.output, Output::TimeToGo { horizon: 10.0 });
        assert_eq!((c.network.width, c.network.layers), (50, 3));
        // The plain value output needs terminal points.
        let e = Config::overlay_str(&base, "[sampling]\nterminal_points = 0\n", p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("sampling.terminal_points"), "{e}");
        // The output's horizon must be the problem's.
        let e = Config::overlay_str(&base, &format!("{tg}[problem]\nhorizon = 5.0\n"), p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("network.output.horizon"), "{e}");
        let e = Config::overlay_str(&base, "[training]\naverage_decay = 1.0\n", p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("training.average_decay"), "{e}");
        for (field, text) in [
            (
                "sampling.near_target_speed",
                "[sampling]\nnear_target_speed = 0.0\n",
            ),
            (
                "sampling.near_target_slow_share",
                "[sampling]\nnear_target_slow_share = 1.5\n",
            ),
            // The quick preset already puts 10% near the target.
            (
                "sampling.focus_fraction",
                "[sampling]\nfocus_fraction = 0.95\n",
            ),
            (
                "sampling.focus_position",
                "[sampling]\nfocus_fraction = 0.2\nfocus_position = [3.0, -3.0]\n",
            ),
            (
                "sampling.trajectory_fraction",
                "[sampling]\ntrajectory_fraction = 0.95\n",
            ),
            // The quick preset checkpoints every 2,000 steps: not a multiple of 3,000.
            (
                "sampling.trajectory_refresh",
                "[sampling]\ntrajectory_fraction = 0.2\ntrajectory_refresh = 3000\n",
            ),
            (
                "sampling.trajectory_refresh",
                "[sampling]\ntrajectory_fraction = 0.2\ntrajectory_starts = 0\n",
            ),
        ] {
            let e = Config::overlay_str(&base, text, p).unwrap_err().to_string();
            assert!(e.contains(field), "{e}");
        }
        let c = Config::overlay_str(&base, "[sampling]\ntrajectory_fraction = 0.2\n", p).unwrap();
        assert_eq!(c.sampling.trajectory_refresh, 2_000);
        // A decay start needs a rate to decay to (the paper's recipe has none).
        let paper = Config::preset(Preset::Paper, DisturbanceName::Swirl);
        let e = Config::overlay_str(&paper, "[training]\ndecay_start = 10\n", p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("training.decay_start"), "{e}");
    }

    #[test]
    fn best_preset_is_the_quick_recipe_longer_with_slow_near_target_and_on_policy_points_and_a_sharper_cost()
     {
        let q = Config::preset(Preset::Quick, DisturbanceName::Current);
        let b = Config::preset(Preset::Best, DisturbanceName::Current);
        assert_eq!(b.training.steps, 80_000);
        assert_eq!(b.training.final_learning_rate, Some(1e-4));
        assert_eq!(b.training.decay_start, 60_000);
        assert_eq!(b.sampling.near_target_speed, Some(1.0));
        assert_eq!(b.sampling.near_target_slow_share, 1.0);
        assert_eq!(b.sampling.trajectory_fraction, 0.8);
        assert_eq!(b.sampling.trajectory_refresh, 2_000);
        assert_eq!(b.sampling.trajectory_starts, 64);
        assert_eq!(b.problem.cost_gain, 5.0);
        assert_eq!(
            b.training.cost_gain_ramp,
            Some(GainRamp {
                from: 1.0,
                steps: 40_000
            })
        );
        for (name, k) in [
            (DisturbanceName::Swirl, 20.0),
            (DisturbanceName::Current, 5.0),
            (DisturbanceName::Constant, 20.0),
        ] {
            let p = Config::preset(Preset::Best, name).problem;
            assert_eq!((p.cost_gain, p.cost_blend), (k, 0.1), "{name}");
        }
        // Everything else is the quick preset's.
        let mut same = b.clone();
        same.problem.cost_gain = 1.0;
        same.problem.cost_blend = 0.0;
        same.training.cost_gain_ramp = None;
        same.training.steps = q.training.steps;
        same.training.checkpoint_every = q.training.checkpoint_every;
        same.training.final_learning_rate = q.training.final_learning_rate;
        same.training.decay_start = q.training.decay_start;
        same.sampling.near_target_speed = None;
        same.sampling.trajectory_fraction = 0.0;
        assert_eq!(same, q);
        assert_eq!(Config::from_toml(&b.to_toml(), Path::new("m")).unwrap(), b);
    }

    #[test]
    fn learning_rate_decays_exponentially_to_its_final_value() {
        let mut t = TrainingConfig {
            steps: 101,
            learning_rate: 1e-2,
            ..TrainingConfig::default()
        };
        assert_eq!(t.learning_rate_at(50), 1e-2);
        t.final_learning_rate = Some(1e-4);
        assert!((t.learning_rate_at(0) - 1e-2).abs() < 1e-15);
        assert!((t.learning_rate_at(50) - 1e-3).abs() < 1e-12);
        assert!((t.learning_rate_at(100) - 1e-4).abs() < 1e-15);
        // A late decay: constant up to step 60, then 1e-2 -> 1e-4 over steps 60..=100.
        t.decay_start = 60;
        assert_eq!(t.learning_rate_at(59), 1e-2);
        assert!((t.learning_rate_at(60) - 1e-2).abs() < 1e-15);
        assert!((t.learning_rate_at(80) - 1e-3).abs() < 1e-12);
        assert!((t.learning_rate_at(100) - 1e-4).abs() < 1e-15);
        // A constant-rate run of 60 steps is the start of that one, at any point, but not of
        // a run that decays from the start, nor of one with another optimiser.
        let constant = TrainingConfig {
            steps: 60,
            learning_rate: 1e-2,
            ..TrainingConfig::default()
        };
        assert!(constant.is_prefix_of(&t, 60));
        assert!(constant.is_prefix_of(&t, 10));
        assert!(!t.is_prefix_of(&constant, 61));
        let mut early = t;
        early.decay_start = 0;
        assert!(!constant.is_prefix_of(&early, 60));
        assert!(constant.is_prefix_of(&early, 1));
        let mut other = t;
        other.beta2 = 0.99;
        assert!(!constant.is_prefix_of(&other, 60));
    }

    #[test]
    fn round_trips_through_toml() {
        let c = Config::preset(Preset::Quick, DisturbanceName::Constant);
        assert_eq!(Config::from_toml(&c.to_toml(), Path::new("m")).unwrap(), c);
    }

    #[test]
    fn paper_preset_is_the_authors_recipe() {
        let c = Config::preset(Preset::Paper, DisturbanceName::Swirl);
        assert_eq!(c.training.steps, 100_000);
        assert_eq!(c.sampling.interior_points, 10_000);
        assert_eq!(c.sampling.resample_every, 10);
        assert!((c.sampling.time[0] + 1.0).abs() < 1e-9);
        assert_eq!(c.sampling.position, [-20.0, 20.0]);
        assert_eq!(c.sampling.velocity, [-4.0, 4.0]);
        assert_eq!(c.training.learning_rate, 1e-4);
    }
}
