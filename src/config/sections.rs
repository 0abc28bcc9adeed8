//! The sections of a run's configuration (`[vehicle]`, `[problem]`, `[sampling]`,
//! `[training]`), each with its defaults (the authors' values); their checks are in `section_checks`. The
//! `[disturbance]` and `[network]` sections are the model's [`crate::model::disturbance::Disturbance`]
//! and the network's [`crate::net::Architecture`], which check themselves too.

pub use super::target_region::TargetRegion;
use crate::model::obstacle::{Avoidance, Obstacle};
use crate::model::problem::TrainingObjective;
use serde::{Deserialize, Serialize};

/// The vehicle model of `[vehicle] kind` ([`crate::model::vehicle::VehicleKind`] with its
/// parameters in the section).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VehicleModel {
    /// `dv/dt = thrust (cos theta, sin theta) - friction v + p(x, y, t)` (the paper's).
    #[default]
    Dynamic,
    /// `dx/dt = speed (cos theta, sin theta) + w(x, y, t)`: state `(x, y)`.
    Kinematic,
}

fn is_dynamic(m: &VehicleModel) -> bool {
    *m == VehicleModel::Dynamic
}

/// Vehicle parameters: `dv/dt = thrust (cos theta, sin theta) - friction v + p(x, y)`, or for
/// `kind = "kinematic"` `dx/dt = speed (cos theta, sin theta) + w(x, y, t)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleConfig {
    /// The model: `"dynamic"` (default) or `"kinematic"`.
    #[serde(skip_serializing_if = "is_dynamic")]
    pub kind: VehicleModel,
    /// Friction `kf` (1/s; the dynamic vehicle).
    pub friction: f64,
    /// Thrust `a` (m/s^2): the acceleration of the control (the paper: 1; the dynamic vehicle).
    pub thrust: f64,
    /// Speed through the water (m/s; the kinematic vehicle, which needs it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub speed: Option<f64>,
}

impl Default for VehicleConfig {
    fn default() -> Self {
        VehicleConfig {
            kind: VehicleModel::Dynamic,
            friction: 0.5,
            thrust: 1.0,
            speed: None,
        }
    }
}

fn is_default_target(v: &[f64; 2]) -> bool {
    *v == [0.0, 0.0]
}

fn default_time_step() -> f64 {
    0.01
}

fn is_default_avoidance(a: &Avoidance) -> bool {
    *a == Avoidance::default()
}

/// The problems: target, horizon and time step, the surrogate running cost, the minimum-time
/// target radius, and the obstacles. Lengths in m, times in s.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProblemConfig {
    /// The target point `[x, y]` (m); the distance `d` of the running cost and of the reach
    /// rule is measured to it (the paper: the origin).
    #[serde(skip_serializing_if = "is_default_target")]
    pub target: [f64; 2],
    /// Gain `k` (1/m) of the running cost `tanh(k (d - d_th))`.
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
    /// The Euler step (s) of evaluation, planning, the optimum and on-policy trajectories; it
    /// must divide the horizon (the paper: 0.01).
    #[serde(default = "default_time_step")]
    pub time_step: f64,
    /// Regions to keep out of (`[[problem.obstacles]]` tables, `kind = "circle"` or
    /// `"polygon"`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub obstacles: Vec<Obstacle>,
    /// How the HJB problem penalises them (see [`Avoidance`]).
    #[serde(skip_serializing_if = "is_default_avoidance")]
    pub avoidance: Avoidance,
    /// What the network learns: `"surrogate"` (the paper's cost-to-go of the running cost
    /// above, the default) or `"reach"` (the reach value `min (d(T) - r)`, whose level set
    /// gives the minimum time; the running cost's gain, threshold and blend are then unused);
    /// see [`TrainingObjective`].
    #[serde(default, skip_serializing_if = "is_surrogate")]
    pub objective: TrainingObjective,
    /// A box of targets in place of one (`{ x = [..], y = [..], land_clearance = .. }`, m):
    /// the network takes the target as an input and serves every target in the box's water
    /// ([`TargetRegion`]); `target` is then the one asked for at use (`--target`), the box's
    /// centre in training.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_region: Option<TargetRegion>,
}

fn is_surrogate(o: &TrainingObjective) -> bool {
    *o == TrainingObjective::Surrogate
}

impl Default for ProblemConfig {
    fn default() -> Self {
        ProblemConfig {
            target: [0.0, 0.0],
            cost_gain: 1.0,
            distance_threshold: 0.5,
            cost_blend: 0.0,
            horizon: 10.0,
            target_radius: 0.5,
            time_step: default_time_step(),
            obstacles: Vec::new(),
            avoidance: Avoidance::default(),
            objective: TrainingObjective::Surrogate,
            target_region: None,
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
    /// Range of `x` and of `y` (m), where `position_x` / `position_y` are not given.
    pub position: [f64; 2],
    /// Range of `x` (m); absent: `position`. A preset's box is centred on the target.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position_x: Option<[f64; 2]>,
    /// Range of `y` (m); absent: `position`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position_y: Option<[f64; 2]>,
    /// Range of `vx` and of `vy` (m/s).
    pub velocity: [f64; 2],
    /// Share of the box's interior points (those not near the target or on-policy) drawn near the obstacles' boundaries instead, within `obstacle_band` of them
    /// inside or out (only with obstacles; every preset: 0.2).
    #[serde(skip_serializing_if = "is_default_obstacle_fraction")]
    pub obstacle_fraction: f64,
    /// Half-width (m) of that band.
    #[serde(skip_serializing_if = "is_default_band")]
    pub obstacle_band: f64,
    /// Share of interior points whose position is drawn uniformly in the disc of radius
    /// `near_target_radius` around the target instead of in the box (0: the authors' uniform
    /// sampling). Velocities and times are drawn as for the others.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub near_target_fraction: f64,
    /// Radius (m) of that disc.
    pub near_target_radius: f64,
    /// When set, the velocities of those near-target points are drawn uniformly in the disc of
    /// this radius (m/s) instead of the box: the slow states of holding position at the target.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub near_target_speed: Option<f64>,
    /// Share of interior points (after the near-target ones) drawn on the closed-loop
    /// trajectories of the network being trained (on-policy sampling): the time and state of a
    /// random step of one of [`SamplingConfig::trajectory_starts`] trajectories, moved by a
    /// uniform jitter of up to `0.25 L`, `0.1 V` and `0.05 tau` per coordinate (0: none; `L`,
    /// `V`, `tau` the problem's [`crate::model::scales::Scales`], 1 m, 1 m/s and 1 s in the
    /// paper's problem). The trajectories start from states drawn as the paper's evaluation
    /// states are (`x, y` within `8 L` of the target, `vx, vy` in `[-2 V, 2 V]`, outside the
    /// obstacles, fresh ones at every refresh, never the reference states) and run the
    /// evaluation grid (the horizon in steps of `problem.time_step`).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub trajectory_fraction: f64,
    /// Adam steps between refreshes of those trajectories from the current model (the moving
    /// average when one is kept). `training.checkpoint_every` must be a multiple of it, so a
    /// resumed run rebuilds exactly the trajectories the uninterrupted one used.
    #[serde(skip_serializing_if = "is_default_refresh")]
    pub trajectory_refresh: u64,
    /// Trajectories per refresh.
    #[serde(skip_serializing_if = "is_default_starts")]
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

fn is_zero_u64(v: &u64) -> bool {
    *v == 0
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

fn default_near_radius() -> f64 {
    5.0
}

fn default_obstacle_fraction() -> f64 {
    0.2
}

fn is_default_obstacle_fraction(v: &f64) -> bool {
    *v == default_obstacle_fraction()
}

fn default_obstacle_band() -> f64 {
    0.5
}

fn is_default_band(v: &f64) -> bool {
    *v == default_obstacle_band()
}

impl Default for SamplingConfig {
    fn default() -> Self {
        SamplingConfig {
            interior_points: 10_000,
            terminal_points: 10_000,
            resample_every: 10,
            time: [1e-10 - 0.1 * (10.0 - 1e-10), 10.0],
            position: [-20.0, 20.0],
            position_x: None,
            position_y: None,
            velocity: [-4.0, 4.0],
            obstacle_fraction: default_obstacle_fraction(),
            obstacle_band: default_obstacle_band(),
            near_target_fraction: 0.0,
            near_target_radius: default_near_radius(),
            near_target_speed: None,
            trajectory_fraction: 0.0,
            trajectory_refresh: default_trajectory_refresh(),
            trajectory_starts: default_trajectory_starts(),
        }
    }
}

/// Floating-point precision of training.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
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
    /// Continuation in the obstacles' penalty: the batches of step `k` carry the weight
    /// `w_k = w min(1, max(0, k - start) / steps)` (`w` = `problem.avoidance.weight`; `steps = 0`:
    /// `w` from step `start`), so that the network first learns the obstacle-free value, whose
    /// slope points to the target from everywhere, and then bends it around the obstacles
    /// (absent: `w` from the first step). No effect on a problem without penalised obstacles
    /// (a forecast's land as a boundary condition keeps it from the first step: a ramp of that
    /// boundary was tried and grounded more, docs/lab/currents.md); a run that stops before
    /// `start + steps` ends at a lower weight.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub avoidance_ramp: Option<AvoidanceRamp>,
}

/// A linear ramp of the obstacles' penalty weight (see [`TrainingConfig::avoidance_ramp`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AvoidanceRamp {
    /// Steps trained without the penalty.
    pub start: u64,
    /// Steps over which the weight then rises linearly to `problem.avoidance.weight`.
    pub steps: u64,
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
            avoidance_ramp: None,
        }
    }
}
