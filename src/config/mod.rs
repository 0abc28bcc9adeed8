//! Run configuration (TOML), presets, and the problem it describes.
//!
//! Every setting of the authors' recipe (`reference/README.md`) is here, with their
//! values as the [`Preset::Paper`] defaults. A configuration file only needs the fields it
//! changes: it is laid over the chosen preset.

use crate::model::disturbance::{Disturbance, DisturbanceName};
use crate::model::obstacle::{LandTreatment, containing};
use crate::model::problem::{MinimumTimeProblem, RunningCost, SurrogateProblem, TrainingObjective};
use crate::model::scales::Scales;
use crate::model::vehicle::{Dynamics, VehicleKind};
use crate::net::{Architecture, Normalisation, Output};
use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

mod sections;

/// The default capture radius of a mission in a forecast, in target radii
/// ([`Config::adapt_to_forecast`]): the network's value puts its minimum 600-700 m from a
/// 500 m target beside a coast (docs/currents.md), so the guidance takes over beyond that.
pub const FORECAST_CAPTURE_RADII: f64 = 3.0;
/// The default look-ahead (s) of the obstacle guard of a mission in a forecast
/// ([`Config::adapt_to_forecast`], [`crate::control::guard::ObstacleGuard`]): three time
/// constants of the paper's vehicle in the NorKyst mission (`1 / friction = 100 s`), 600 m at
/// 2 m/s, under one 800 m cell of the land map; chosen on one set of start states and
/// checked on another (docs/currents.md, session 21).
pub const FORECAST_GUARD_LOOKAHEAD: f64 = 300.0;

/// Which of the settings that [`Config::adapt_to_forecast`] adapts a configuration file names
/// (those it names are left as they are).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Named {
    /// `[problem] capture_radius`.
    pub capture_radius: bool,
    /// `[problem] guard_lookahead`.
    pub guard_lookahead: bool,
    /// `[network.output]`.
    pub output: bool,
    /// `[problem.avoidance] land`.
    pub land: bool,
}
pub use sections::{
    AvoidanceRamp, GainRamp, MAX_OBSTACLES, MAX_POINTS, MAX_STEPS, MAX_TIME_STEPS,
    MAX_TRAJECTORIES, Precision, ProblemConfig, SamplingConfig, TrainingConfig, VehicleConfig,
    VehicleModel,
};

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

/// A configuration that passed [`Config::validate`]. Training takes only these, so a run's
/// settings are checked once, where they are put together ([`Config::assemble`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Validated(Config);

impl std::ops::Deref for Validated {
    type Target = Config;
    fn deref(&self) -> &Config {
        &self.0
    }
}

impl Validated {
    /// The configuration itself.
    pub fn into_inner(self) -> Config {
        self.0
    }
}

/// Settings given on the command line, which replace the configuration's.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    /// Total Adam steps.
    pub steps: Option<u64>,
    /// Seed.
    pub seed: Option<u64>,
    /// The disturbance field (`reproduce` trains each paper field whatever the file says).
    pub disturbance: Option<Disturbance>,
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
    /// average of the iterates (decay 0.999), and with obstacles their terms brought in after
    /// 6,000 steps over 10,000 (see `docs/recipes.md` for how it was found, `docs/missions.md`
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
    /// cores (see `docs/recipes.md`).
    Best,
    /// The minimum-time recipe: the network trained to be the reach value
    /// ([`TrainingObjective::Reach`]: `W(t, s) = min (d(T) - r)`, no running cost, `W(T, s) =
    /// d - r`) and driven by its level-set controller (eq. 15 at the first zero of `W` in the
    /// time to go: the minimum time), on `quick`'s sampling and schedule run for 72,000 steps
    /// (108,000 on swirl; the learning rate decaying from 1e-3 to 1e-4 over the last 16,000);
    /// about 8-12 minutes per disturbance on two cores (see `docs/recipes.md`, N).
    MinTime,
    /// The surrogate recipe: the `best` recipe's sampling and schedule on the authors' own
    /// cost `tanh(d - 0.5)` (no sharper gain, no blend), for the surrogate optimum itself
    /// (see `docs/recipes.md`, M).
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
                // With obstacles: the obstacle-free value first, then the penalty brought in
                // over the next 10,000 steps (docs/missions.md, session 18: without it two of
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
                c.training.final_learning_rate = Some(1e-4);
                c.training.decay_start = 60_000;
                c.training.checkpoint_every = 20_000;
                // A sharper training cost, `tanh(k (d - 0.5)) + 0.1 tanh(d - 0.5)`, a closer
                // stand-in for minimum time (evaluation keeps the authors' `tanh(d - 0.5)`): the sharp term for an early arrival, the small smooth one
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
                // at 72,000 0.56%, at 108,000 0.41%; docs/recipes.md, N).
                c.training.steps = Self::min_time_steps(disturbance);
                c.training.decay_start = c.training.steps - 16_000;
            }
        }
        c
    }

    /// The `min-time` recipe's steps for a field (docs/recipes.md, N): 108,000 on swirl, 72,000
    /// elsewhere (at 72,000 the swirl arrives 0.56-0.62% after the minimum time, the current and
    /// constant fields 0.07-0.22%).
    pub fn min_time_steps(disturbance: DisturbanceName) -> u64 {
        match disturbance {
            DisturbanceName::Swirl => 108_000,
            _ => 72_000,
        }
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
    pub fn overlay_file(base: &Config, path: &Path) -> Result<Validated> {
        Self::assemble(base, Some(path), Overrides::default())
    }

    /// As [`Config::overlay_file`], from text; `origin` names the source in errors.
    pub fn overlay_str(base: &Config, text: &str, origin: &Path) -> Result<Validated> {
        Self::merge_str(base, text, origin)?
            .validated()
            .map_err(|e| Error::config(origin, e))
    }

    /// The configuration of a run: `base` with the TOML file `file` (if any) laid over it, then
    /// the command line's `overrides`, checked once. Errors name the file, the line and the
    /// field.
    ///
    /// When the file changes the problem's units ([`Scales`]: horizon, thrust, friction) or its
    /// target, every length, speed, time and per-length gain of `base` that the file does not
    /// set is carried over into the new units first ([`Config::rescaled`]): a preset's recipe,
    /// written for the paper's problem, is the same recipe for the same problem in other units.
    pub fn assemble(base: &Config, file: Option<&Path>, overrides: Overrides) -> Result<Validated> {
        match file {
            Some(path) => {
                let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
                Self::assemble_text(base, Some((&text, path)), overrides)
            }
            None => Self::assemble_text(base, None, overrides),
        }
    }

    /// [`Config::assemble`] with the file's text given (`text`, and `origin`, the name its
    /// errors give): for configurations that are not files, such as the Python bindings'
    /// strings and dictionaries.
    pub fn assemble_text(
        base: &Config,
        file: Option<(&str, &Path)>,
        overrides: Overrides,
    ) -> Result<Validated> {
        let mut cfg = match file {
            Some((text, path)) => Self::merge_str(base, text, path)?,
            None => base.clone(),
        };
        let text = file.map(|(text, _)| text);
        let file = file.map(|(_, path)| path);
        if let Some(s) = overrides.steps {
            cfg.training.steps = s;
        }
        if let Some(s) = overrides.seed {
            cfg.seed = s;
        }
        if let Some(d) = overrides.disturbance {
            cfg.disturbance = d;
        }
        // The file parsed (merge_str has already refused one that does not parse).
        let table: Option<toml::Table> = text.and_then(|t| toml::from_str(t).ok());
        // Whether the file names the key at this path of tables.
        let names = |path: &[&str]| {
            let (key, sections) = path.split_last().expect("a key");
            let mut t = table.as_ref();
            for s in sections {
                t = t.and_then(|t| t.get(*s)).and_then(|v| v.as_table());
            }
            t.is_some_and(|t| t.contains_key(*key))
        };
        cfg.adapt_to_forecast(Named {
            capture_radius: names(&["problem", "capture_radius"]),
            guard_lookahead: names(&["problem", "guard_lookahead"]),
            output: names(&["network", "output"]),
            land: names(&["problem", "avoidance", "land"]),
        });
        // A forecast file named relative to the configuration file is found beside it.
        let folder = file
            .filter(|p| p.is_file())
            .and_then(|p| p.parent())
            .unwrap_or(Path::new("."));
        cfg.disturbance.load_data(folder, None)?;
        match file {
            Some(path) => cfg.validated().map_err(|e| Error::config(path, e)),
            None => cfg.validated(),
        }
    }

    /// `base` with the TOML text laid over it, unchecked: errors on syntax, types and unknown
    /// fields name `origin` and the line. The base is first carried into the units and target
    /// of the merged problem ([`Config::rescaled`]).
    fn merge_str(base: &Config, text: &str, origin: &Path) -> Result<Config> {
        let cfg_err = |e: &dyn std::fmt::Display| Error::config(origin, e);
        // First pass: the file alone, for line-accurate errors on unknown fields and types.
        let _: Config = toml::from_str(text).map_err(|e| cfg_err(&e))?;
        let file: toml::Table = toml::from_str(text).map_err(|e| cfg_err(&e))?;
        let lay = |base: &Config| -> Result<Config> {
            let mut merged = toml::Table::try_from(base).map_err(|e| cfg_err(&e))?;
            merge(&mut merged, file.clone());
            merged.try_into().map_err(|e: toml::de::Error| cfg_err(&e))
        };
        let first = lay(base)?;
        let (from, to) = (base.units(), first.units());
        // Units that cannot be formed (a zero horizon or thrust) are left to validation.
        let usable = |s: &Scales| {
            [s.time, s.speed, s.length]
                .iter()
                .all(|v| v.is_finite() && *v > 0.0)
        };
        if !usable(&from.0) || !usable(&to.0) {
            return Ok(first);
        }
        let same_units = from == to;
        let mut moved = if same_units {
            base.clone()
        } else {
            base.rescaled(to.0, to.1)
        };
        // The lengths of the cost about the target follow the file's target radius.
        let ratio = first.problem.target_radius / moved.problem.target_radius;
        if ratio.is_finite() && ratio > 0.0 && ratio != 1.0 {
            moved = moved.with_target_radius(first.problem.target_radius);
        } else if same_units {
            return Ok(first);
        }
        let sampling = file.get("sampling").and_then(|v| v.as_table());
        if sampling.is_some_and(|t| t.contains_key("position")) {
            // The file's own `position` then applies to both axes.
            moved.sampling.position_x = None;
            moved.sampling.position_y = None;
        }
        lay(&moved)
    }

    /// The problem's scales and target.
    fn units(&self) -> (Scales, [f64; 2]) {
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
        p.kruzkov_time = p.kruzkov_time.map(|k| k * t);
        p.capture_radius = p.capture_radius.map(|r| r * l);
        p.guard_lookahead = p.guard_lookahead.map(|h| h * t);
        p.avoidance.margin *= l;
        p.avoidance.smoothing *= l;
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
        s.focus_position = s.focus_position.map(|x| x * l);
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

    /// The defaults that a mission in a time-varying forecast needs and the paper's problem
    /// does not (docs/currents.md, sessions 20-22), each unless the file names it (`named`):
    /// the controller heads straight for the target within `3 r` of it (`capture_radius`), the
    /// stretch beside a coast where the network does not resolve the value (without it the
    /// vehicles hover 600-700 m from a 500 m target, or pass it and drift onto the coast); the
    /// controller keeps off land with the obstacle guard's look-ahead of
    /// [`FORECAST_GUARD_LOOKAHEAD`] (`guard_lookahead`: the value smooths across thin land,
    /// and its gradient alone runs a quarter of the starts aground); and a kinematic vehicle's
    /// network gives the time-to-go form `V = (T - t) N` (`[network.output]`), which brings it
    /// in from more starts, sooner, and leaves the land to the guard
    /// (`[problem.avoidance] land = "guard"`): the open-water value routes through the
    /// currents within a few percent of the time-optimal arrival, where the land in the HJB
    /// blurred into detours. Other problems are left as they are.
    pub fn adapt_to_forecast(&mut self, named: Named) {
        if !self.disturbance.varies_in_time() {
            return;
        }
        if !named.capture_radius && self.problem.capture_radius.is_none() {
            self.problem.capture_radius = Some(FORECAST_CAPTURE_RADII * self.problem.target_radius);
        }
        if !named.guard_lookahead && self.problem.guard_lookahead.is_none() {
            self.problem.guard_lookahead = Some(FORECAST_GUARD_LOOKAHEAD);
        }
        if self.vehicle.kinematic_speed().is_none() {
            return;
        }
        if !named.output && self.network.output == Output::Value {
            self.network.output = Output::TimeToGo {
                horizon: self.normalisation().time(self.problem.horizon),
            };
        }
        if !named.land
            && self.problem.avoidance.land == LandTreatment::Boundary
            && self.problem.guards()
        {
            self.problem.avoidance.land = LandTreatment::Guard;
        }
    }

    /// The problem's units ([`Scales`]), from its horizon and vehicle.
    pub fn scales(&self) -> Scales {
        match self.vehicle.kinematic_speed() {
            Some(speed) => Scales::kinematic(self.problem.horizon, speed),
            None => Scales::from_parts(
                self.problem.horizon,
                self.vehicle.thrust,
                self.vehicle.friction,
            ),
        }
    }

    /// The network's units for this problem ([`Normalisation::of`] its scales and target).
    pub fn normalisation(&self) -> Normalisation {
        Normalisation::of(&self.scales(), self.problem.target)
    }

    /// Every region the vehicle must keep out of: `[[problem.obstacles]]`, then the land of a
    /// gridded forecast ([`crate::model::obstacle::Obstacle::Land`]).
    pub fn obstacles(&self) -> Vec<crate::model::obstacle::Obstacle> {
        let mut o = self.problem.obstacles.clone();
        o.extend(self.disturbance.land());
        o
    }

    /// This configuration, checked ([`Config::validate`]): what training takes.
    pub fn validated(&self) -> Result<Validated> {
        self.validate()?;
        if self.disturbance.is_water_velocity() && self.disturbance.gridded().is_none() {
            return Err(Error::invalid(
                "disturbance.file",
                "the forecast file has not been read (assemble the configuration with Config::assemble, which reads it)",
            ));
        }
        Ok(Validated(self.clone()))
    }

    /// The configuration as TOML text.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("a Config always serialises")
    }

    /// Parses a whole configuration from TOML text (as stored in checkpoints).
    pub fn from_toml(text: &str, origin: &Path) -> Result<Config> {
        let cfg: Config = toml::from_str(text).map_err(|e| Error::config(origin, e))?;
        cfg.validate().map_err(|e| Error::config(origin, e))?;
        Ok(cfg)
    }

    /// Checks every section ([`VehicleConfig::validate`], ..., each naming its fields), then
    /// what ties the sections together; the error names the field.
    pub fn validate(&self) -> Result<()> {
        self.vehicle.validate()?;
        self.disturbance.validate()?;
        self.problem.validate()?;
        self.network.validate()?;
        self.sampling.validate()?;
        self.training.validate()?;
        self.validate_links()
    }

    /// The checks across sections: the output form against the terminal points and the
    /// horizon, the trajectory refresh against the checkpoint interval.
    fn validate_links(&self) -> Result<()> {
        let s = &self.sampling;
        match self.network.output {
            Output::Value if s.terminal_points == 0 => {
                return Err(Error::invalid(
                    "sampling.terminal_points",
                    "must be at least 1 with network.output.kind = \"value\" (the terminal \
                     condition is learnt from them); set it, or use kind = \"time_to_go\"",
                ));
            }
            Output::TimeToGo { horizon }
                if horizon != self.normalisation().time(self.problem.horizon) =>
            {
                return Err(Error::invalid(
                    "network.output.horizon",
                    format!(
                        "is {horizon} but must be problem.horizon in the network's time unit, {} (problem.horizon {} over the time scale {})",
                        self.normalisation().time(self.problem.horizon),
                        self.problem.horizon,
                        self.scales().time
                    ),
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
        if !(x0 <= tx && tx <= x1 && y0 <= ty && ty <= y1) {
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
                    "must be 0 with problem.objective = \"reach\": its controller reads the value at each state's time to go, not at the trajectory's clock (on-policy points placed there measured far worse: docs/recipes.md, N)",
                ));
            }
            if self.network.output != Output::Value {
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
                    "must cover [0, problem.horizon] = [0, {}] (the times the policy is used at), got {:?}",
                    self.problem.horizon, s.time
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
            && !self.problem.guards()
        {
            return Err(Error::invalid(
                "problem.avoidance.land",
                "is \"guard\", which leaves the land to the controller's obstacle guard, but \
                 the guard is off: set problem.guard_lookahead (s, > 0), or land = \"boundary\"",
            ));
        }
        let target = self.problem.target;
        let name = |i: usize| {
            if i < self.problem.obstacles.len() {
                format!("problem.obstacles[{i}]")
            } else {
                "disturbance.file (the forecast's land)".to_string()
            }
        };
        if let Some(i) = containing(obstacles, target) {
            return Err(Error::invalid(
                name(i),
                format!("holds the target {target:?}: it could never be reached; move one of them"),
            ));
        }
        // A coast may come within the target disc (the reach rule still holds); an obstacle of
        // the configuration may not.
        if let Some(i) = self
            .problem
            .obstacles
            .iter()
            .position(|o| o.signed_distance(target) < self.problem.target_radius)
        {
            return Err(Error::invalid(
                name(i),
                format!(
                    "reaches into the target disc (radius problem.target_radius = {} around {target:?}): keep obstacles clear of it",
                    self.problem.target_radius
                ),
            ));
        }
        Ok(())
    }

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
            kruzkov_time: self
                .problem
                .kruzkov_time
                .unwrap_or(0.5 * self.problem.horizon),
        }
    }

    /// The running cost a run trains on, in words, when it is not the authors' `tanh(d - 0.5)`
    /// from the first step (`None` when it is): the report says what was changed.
    pub fn training_cost_change(&self) -> Option<String> {
        let (k, th) = (self.problem.cost_gain, self.problem.distance_threshold);
        let b = self.problem.cost_blend;
        let ramp = self.training.cost_gain_ramp.filter(|r| r.from != k);
        if self.problem.objective == TrainingObjective::Kruzkov {
            let p = self.surrogate();
            return Some(format!(
                "the time to reach the target disc through Kružkov's transform, U = tau_0 (1 - exp(-tau / tau_0)) with tau_0 = {} s ({}, running cost 1 and discount 1 / tau_0, the target circle a boundary with U = 0{})",
                p.kruzkov_time,
                if p.is_stationary() {
                    "the stationary HJB equation"
                } else {
                    "the HJB equation with its time derivative, the forecast changing with time"
                },
                if p.is_stationary() {
                    ", no terminal condition"
                } else {
                    "; at the horizon the still-water straight-line time, U(T, s) = tau_0 (1 - exp(-(d - r) / (V tau_0)))"
                }
            ));
        }
        if self.problem.objective == TrainingObjective::Reach {
            return Some(format!(
                "the reach value W(t, s) = min (d(T) - r) (no running cost, W(T, s) = d - r; the {} s horizon), its controller at the first zero of W in the time to go: the minimum time",
                self.problem.horizon
            ));
        }
        if self.problem.objective == TrainingObjective::MinimumTime {
            return Some(format!(
                "the time to reach the target disc (running cost 1, the disc a boundary with V = 0, capped at the {} s horizon)",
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
    fn cost_gain_ramp_is_validated() {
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

    /// `[training.avoidance_ramp]` from TOML, an unknown field refused.
    #[test]
    fn avoidance_ramp_reads_from_toml() {
        let t: TrainingConfig =
            toml::from_str("[avoidance_ramp]\nstart = 6000\nsteps = 10000\n").unwrap();
        assert_eq!(
            t.avoidance_ramp,
            Some(AvoidanceRamp {
                start: 6_000,
                steps: 10_000
            })
        );
        assert!(
            toml::from_str::<TrainingConfig>("[avoidance_ramp]\nstart = 1\nstep = 4\n").is_err()
        );
        assert_eq!(TrainingConfig::default().avoidance_ramp, None);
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
        // The output's horizon must be the problem's in the network's time unit, always 10; a
        // problem of another horizon carries it along.
        let e = Config::overlay_str(
            &base,
            "[network.output]\nkind = \"time_to_go\"\nhorizon = 5.0\n",
            p,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("network.output.horizon"), "{e}");
        Config::overlay_str(&base, &format!("{tg}[problem]\nhorizon = 5.0\n"), p).unwrap();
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

    /// A mission in a forecast (either vehicle) gets terminal guidance within `3 r`, the
    /// obstacle guard's look-ahead of 300 s, and a kinematic vehicle the time-to-go output,
    /// each unless the file names it; a steady field is left as it is, and so is the
    /// objective.
    #[test]
    fn a_mission_in_a_forecast_gets_terminal_guidance_and_a_guard() {
        let forecast = Disturbance::unread_forecast();
        let mut c = Config::preset(Preset::Quick, DisturbanceName::Swirl);
        c.problem.target_radius = 400.0;
        let mut kinematic = c.clone();
        kinematic.vehicle.kind = VehicleModel::Kinematic;
        kinematic.vehicle.speed = Some(2.0);
        for steady in [c.clone(), kinematic.clone()] {
            let is_kinematic = steady.vehicle.kinematic_speed().is_some();
            let mut same = steady.clone();
            same.adapt_to_forecast(Named::default());
            assert_eq!(same, steady);
            let mut k = steady.clone();
            k.disturbance = forecast.clone();
            let mut adapted = k.clone();
            adapted.adapt_to_forecast(Named::default());
            assert_eq!(adapted.problem.capture_radius, Some(1200.0));
            assert_eq!(adapted.problem.guard_lookahead, Some(300.0));
            assert_eq!(adapted.problem.objective, TrainingObjective::Surrogate);
            let expected = if is_kinematic {
                Output::TimeToGo { horizon: 10.0 }
            } else {
                Output::Value
            };
            assert_eq!(adapted.network.output, expected);
            let land = if is_kinematic {
                LandTreatment::Guard
            } else {
                LandTreatment::Boundary
            };
            assert_eq!(adapted.problem.avoidance.land, land);
            let mut named = k.clone();
            named.adapt_to_forecast(Named {
                capture_radius: true,
                guard_lookahead: true,
                output: true,
                land: true,
            });
            assert_eq!(named, k);
            k.problem.capture_radius = Some(700.0);
            k.problem.guard_lookahead = Some(0.0);
            let mut kept = k.clone();
            kept.adapt_to_forecast(Named {
                output: true,
                ..Named::default()
            });
            assert_eq!(kept, k);
        }
    }

    #[test]
    fn kruzkov_time_defaults_to_half_the_horizon_and_scales_with_time() {
        let base = Config::preset(Preset::Quick, DisturbanceName::Swirl);
        let c = Config::overlay_str(
            &base,
            "[problem]\nobjective = \"kruzkov\"\nhorizon = 12.0\n",
            Path::new("k.toml"),
        )
        .unwrap();
        assert_eq!(c.problem.objective, TrainingObjective::Kruzkov);
        assert_eq!(c.surrogate().kruzkov_time, 6.0);
        assert!(c.training_cost_change().unwrap().contains("Kružkov"));
        let set = Config::overlay_str(&c, "[problem]\nkruzkov_time = 2.5\n", Path::new("k.toml"))
            .unwrap();
        assert_eq!(set.surrogate().kruzkov_time, 2.5);
        assert!(set.to_toml().contains("kruzkov_time = 2.5"));
        // Times scaled by 100: tau_0 too.
        let sc = set.scales();
        let moved = set.rescaled(
            Scales {
                time: 100.0 * sc.time,
                speed: sc.speed,
                length: 100.0 * sc.length,
            },
            [0.0, 0.0],
        );
        assert!((moved.surrogate().kruzkov_time - 250.0).abs() < 1e-9);
        // Lengths by 100: the capture radius too, read from the file and written back.
        let guided = Config::overlay_str(
            &set,
            "[problem]\ncapture_radius = 1.5\n",
            Path::new("g.toml"),
        )
        .unwrap();
        assert!(guided.to_toml().contains("capture_radius = 1.5"));
        let moved = guided.rescaled(
            Scales {
                time: 100.0 * sc.time,
                speed: sc.speed,
                length: 100.0 * sc.length,
            },
            [0.0, 0.0],
        );
        assert!((moved.problem.capture_radius.unwrap() - 150.0).abs() < 1e-9);
        // Times by 100: the guard's look-ahead too, read from the file and written back.
        let guarded = Config::overlay_str(
            &set,
            "[problem]\nguard_lookahead = 3.0\n",
            Path::new("g.toml"),
        )
        .unwrap();
        assert!(guarded.to_toml().contains("guard_lookahead = 3.0"));
        let moved = guarded.rescaled(
            Scales {
                time: 100.0 * sc.time,
                speed: sc.speed,
                length: 100.0 * sc.length,
            },
            [0.0, 0.0],
        );
        assert!((moved.problem.guard_lookahead.unwrap() - 300.0).abs() < 1e-9);
    }

    /// The reach value is refused where its level-set controller or its missing running cost
    /// would be wrong (obstacles, on-policy points, the time-to-go output, a forecast), each
    /// error naming the field; the preset itself passes.
    #[test]
    fn reach_value_refuses_what_it_cannot_serve() {
        let m = Config::preset(Preset::MinTime, DisturbanceName::Swirl);
        m.validate().unwrap();
        let mut c = m.clone();
        c.problem.obstacles = vec![crate::model::obstacle::Obstacle::Circle {
            centre: [3.0, 3.0],
            radius: 1.0,
        }];
        let e = c.validate().unwrap_err().to_string();
        assert!(
            e.contains("problem.objective") && e.contains("obstacle"),
            "{e}"
        );
        let mut c = m.clone();
        c.sampling.trajectory_fraction = 0.2;
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("sampling.trajectory_fraction"), "{e}");
        let mut c = m.clone();
        c.network.output = Output::TimeToGo { horizon: 10.0 };
        c.sampling.terminal_points = 0;
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("network.output.kind"), "{e}");
        let mut c = m.clone();
        c.disturbance = Disturbance::unread_forecast();
        let e = c.validate().unwrap_err().to_string();
        assert!(
            e.contains("problem.objective") && e.contains("change with time"),
            "{e}"
        );
    }

    /// `surrogate` is `best` on the authors' cost; `min-time` is `quick` trained for the reach
    /// value, twice as long; both survive TOML and their problems carry the objective and the
    /// radius.
    #[test]
    fn surrogate_and_min_time_presets_are_best_on_other_objectives() {
        for name in [DisturbanceName::Swirl, DisturbanceName::Current] {
            let b = Config::preset(Preset::Best, name);
            let s = Config::preset(Preset::Surrogate, name);
            assert_eq!((s.problem.cost_gain, s.problem.cost_blend), (1.0, 0.0));
            assert_eq!(s.training.cost_gain_ramp, None);
            let mut same = s.clone();
            same.problem.cost_gain = b.problem.cost_gain;
            same.problem.cost_blend = b.problem.cost_blend;
            same.training.cost_gain_ramp = b.training.cost_gain_ramp;
            assert_eq!(same, b, "{name}");
            assert_eq!(s.surrogate().objective, TrainingObjective::Surrogate);
            let q = Config::preset(Preset::Quick, name);
            let m = Config::preset(Preset::MinTime, name);
            assert_eq!(m.problem.objective, TrainingObjective::Reach);
            let steps = if name == DisturbanceName::Swirl {
                108_000
            } else {
                72_000
            };
            assert_eq!(
                (m.training.steps, m.training.decay_start),
                (steps, steps - 16_000)
            );
            let mut same = m.clone();
            same.problem.objective = TrainingObjective::Surrogate;
            same.training.steps = q.training.steps;
            same.training.decay_start = q.training.decay_start;
            assert_eq!(same, q, "{name}");
            let problem = m.surrogate();
            assert_eq!(problem.objective, TrainingObjective::Reach);
            assert_eq!(problem.radius, m.problem.target_radius);
            let text = m.to_toml();
            assert!(text.contains("objective = \"reach\""), "{text}");
            assert_eq!(Config::from_toml(&text, Path::new("m")).unwrap(), m);
            // The surrogate's TOML names no objective (old models' metadata unchanged).
            assert!(!s.to_toml().contains("objective"));
        }
        for p in Preset::ALL {
            assert_eq!(Preset::named(p.as_str()), Some(p), "{}", p.as_str());
        }
        assert_eq!(Preset::named("min_time"), None);
    }

    /// The command line's settings win over the file's, and a value the checks refuse names
    /// the file and the field.
    #[test]
    fn assemble_lays_file_then_overrides_and_checks_once() {
        let dir = std::env::temp_dir().join(format!("auv_dgm_assemble_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("run.toml");
        std::fs::write(&file, "seed = 4\n[training]\nsteps = 17\n").unwrap();
        let base = Config::preset(Preset::Quick, DisturbanceName::Current);
        let c = Config::assemble(&base, Some(&file), Overrides::default()).unwrap();
        assert_eq!((c.seed, c.training.steps), (4, 17));
        let over = Overrides {
            steps: Some(5),
            seed: Some(9),
            disturbance: Some(Disturbance::preset(DisturbanceName::Swirl)),
        };
        let c = Config::assemble(&base, Some(&file), over).unwrap();
        assert_eq!((c.seed, c.training.steps), (9, 5));
        assert_eq!(c.disturbance, Disturbance::preset(DisturbanceName::Swirl));
        std::fs::write(&file, "[vehicle]\nfriction = -1.0\n").unwrap();
        let e = Config::assemble(&base, Some(&file), Overrides::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("run.toml") && e.contains("vehicle.friction"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// Sizes beyond the stated limits and settings that contradict each other are refused by
    /// field, before anything is allocated for them.
    #[test]
    fn limits_and_inconsistencies_are_refused_by_field() {
        let base = Config::preset(Preset::Quick, DisturbanceName::Swirl);
        let p = Path::new("r.toml");
        for (text, field, says) in [
            (
                "[sampling]\ninterior_points = 1000000000000\n",
                "sampling.interior_points",
                "at most 10000000",
            ),
            (
                "[sampling]\nterminal_points = 1000000000000\n",
                "sampling.terminal_points",
                "at most",
            ),
            (
                "[sampling]\ntrajectory_fraction = 0.2\ntrajectory_starts = 1000000000000\n",
                "sampling.trajectory_starts",
                "at most",
            ),
            ("[network]\nwidth = 4096\n", "network.width", "1024"),
            ("[network]\nlayers = 64\n", "network.layers", "16"),
            ("[training]\nsteps = 0\n", "training.steps", "at least 1"),
            (
                "[training]\ntime_curriculum = 0\n",
                "training.time_curriculum",
                "at least 1",
            ),
            (
                "[training]\nspace_curriculum = 0\n",
                "training.space_curriculum",
                "at least 1",
            ),
            (
                "[problem]\nobjective = \"kruzkov\"\nkruzkov_time = -1.0\n",
                "problem.kruzkov_time",
                "",
            ),
            (
                "[problem]\ncapture_radius = 0.0\n",
                "problem.capture_radius",
                "",
            ),
            (
                "[problem]\nguard_lookahead = -60.0\n",
                "problem.guard_lookahead",
                ">= 0 s",
            ),
            ("[sampling]\ntime = [-1.0, 5.0]\n", "sampling.time", "cover"),
            ("[sampling]\ntime = [1.0, 10.0]\n", "sampling.time", "cover"),
            (
                "[problem]\ndistance_threshold = -0.5\n",
                "problem.distance_threshold",
                ">= 0",
            ),
            (
                "[disturbance]\nkind = \"sum\"\nterms = []\n",
                "disturbance.terms",
                "at least one",
            ),
        ] {
            let e = Config::overlay_str(&base, text, p).unwrap_err().to_string();
            assert!(
                e.contains("r.toml") && e.contains(field) && e.contains(says),
                "{text}: {e}"
            );
        }
    }

    /// The cost's lengths about the target follow the file's target radius (`d_th = r`,
    /// `k = 0.5 / r`, near-target disc `4 r`, as the paper's with `r = 0.5`), after the
    /// preset is carried into the problem's units; values the file sets itself win; a problem
    /// with the paper's proportion (`r = 0.5 L`) is unchanged.
    #[test]
    fn the_cost_about_the_target_follows_the_target_radius() {
        let base = Config::preset(Preset::Best, DisturbanceName::Swirl);
        let at = |text: &str| {
            Config::assemble_text(
                &base,
                Some((text, Path::new("m.toml"))),
                Overrides::default(),
            )
            .unwrap()
            .into_inner()
        };
        // Paper units, a radius of 0.25: d_th 0.25, k doubled, disc 1 m, the ramp's start doubled.
        let c = at("[problem]\ntarget_radius = 0.25\n");
        assert_eq!(c.problem.distance_threshold, 0.25);
        assert_eq!(c.problem.cost_gain, 2.0 * base.problem.cost_gain);
        assert_eq!(c.sampling.near_target_radius, 1.0);
        let ramp = |c: &Config| c.training.cost_gain_ramp.unwrap().from;
        assert_eq!(ramp(&c), 2.0 * ramp(&base));
        // The file's own gain is kept.
        let c = at("[problem]\ntarget_radius = 0.25\ncost_gain = 3.0\n");
        assert_eq!(
            (c.problem.cost_gain, c.problem.distance_threshold),
            (3.0, 0.25)
        );
        // A kilometre-scale problem (L = 5760 m) with a 500 m disc.
        let c = at(
            "[vehicle]\nkind = \"kinematic\"\nspeed = 2.0\n[problem]\nhorizon = 28800.0\ntime_step = 10.0\ntarget_radius = 500.0\n",
        );
        assert_eq!(c.problem.distance_threshold, 500.0);
        assert!((c.problem.cost_gain - base.problem.cost_gain / 1000.0).abs() < 1e-15);
        assert!((c.sampling.near_target_radius - 2000.0).abs() < 1e-9);
        // The paper's proportion: only the units move.
        let c = at(
            "[problem]\nhorizon = 1000.0\ntime_step = 1.0\ntarget_radius = 50.0\n[vehicle]\nthrust = 0.01\nfriction = 0.005\n",
        );
        assert_eq!(c.problem.distance_threshold, 50.0);
        assert!((c.problem.cost_gain - base.problem.cost_gain / 100.0).abs() < 1e-15);
        assert!((c.sampling.near_target_radius - 200.0).abs() < 1e-9);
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
