//! Run configuration (TOML), presets, and the problem it describes.
//!
//! Every setting of the authors' recipe (`reference/README.md`) is here, with their
//! values as the [`Preset::Paper`] defaults. A configuration file only needs the fields it
//! changes: it is laid over the chosen preset ([`Config::assemble`]).

use crate::model::disturbance::{Disturbance, DisturbanceName};
use crate::model::scales::Scales;
use crate::net::Normalisation;
use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

mod assemble;
mod controller;
mod explain;
mod forecast;
mod geo;
mod network;
mod presets;
mod problems;
mod section_checks;
mod sections;
pub(crate) mod target_region;
mod units;
mod validate;

pub use controller::{ControlLaw, ControllerConfig};
pub use forecast::{FORECAST_CAPTURE_RADII, FORECAST_GUARD_DRIFT, FORECAST_GUARD_LOOKAHEAD, Named};
pub use network::{NetworkConfig, OutputForm, OutputTable};
pub use presets::Preset;
pub use section_checks::{MAX_OBSTACLES, MAX_POINTS, MAX_STEPS, MAX_TIME_STEPS, MAX_TRAJECTORIES};
pub use sections::{
    AvoidanceRamp, GainRamp, Precision, ProblemConfig, SamplingConfig, TargetRegion,
    TrainingConfig, VehicleConfig, VehicleModel,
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
    /// How the value becomes a control: terminal guidance, the obstacle guard.
    #[serde(default, skip_serializing_if = "ControllerConfig::is_unset")]
    pub controller: ControllerConfig,
    /// Network size.
    #[serde(default)]
    pub network: NetworkConfig,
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

/// A training recipe as `train` and `study` name it: a preset for a field, a mission file laid
/// over it (a `[disturbance]` there replaces the field, the preset's recipe for it stays), and a
/// seed and step count that override both.
#[derive(Debug, Clone)]
pub struct Recipe {
    /// The recipe.
    pub preset: Preset,
    /// The preset's field.
    pub disturbance: DisturbanceName,
    /// The mission file laid over the preset.
    pub config: Option<std::path::PathBuf>,
    /// Total Adam steps (over preset and file).
    pub steps: Option<u64>,
    /// Seed of every random choice (over the file).
    pub seed: Option<u64>,
}

impl Recipe {
    /// The preset in its field, before the file is laid over it.
    pub fn base(&self) -> Config {
        Config::preset(self.preset, self.disturbance)
    }

    /// The seed and step count that override the file.
    pub fn overrides(&self) -> Overrides {
        Overrides {
            steps: self.steps,
            seed: self.seed,
            disturbance: None,
        }
    }
}

fn default_disturbance() -> Disturbance {
    Disturbance::preset(DisturbanceName::Swirl)
}

impl Config {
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
        match &self.problem.target_region {
            Some(r) => Normalisation::conditioned(&self.scales(), r, self.problem.target),
            None => Normalisation::of(&self.scales(), self.problem.target),
        }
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
        Ok(Validated(self.without_unused()))
    }

    /// The settings that only a dynamic vehicle uses, as `[section, key]`: a kinematic
    /// vehicle's configuration has none of them (it moves at its speed through the water, and
    /// its state has no velocity).
    pub const DYNAMIC_ONLY: [[&'static str; 2]; 4] = [
        ["vehicle", "friction"],
        ["vehicle", "thrust"],
        ["sampling", "velocity"],
        ["sampling", "near_target_speed"],
    ];

    /// This configuration with the settings its vehicle does not use at their defaults (for a
    /// kinematic vehicle, [`Config::DYNAMIC_ONLY`]), so that equal problems compare equal.
    fn without_unused(&self) -> Config {
        let mut c = self.clone();
        if c.vehicle.kinematic_speed().is_some() {
            let (v, s) = (VehicleConfig::default(), SamplingConfig::default());
            c.vehicle.friction = v.friction;
            c.vehicle.thrust = v.thrust;
            c.sampling.velocity = s.velocity;
            c.sampling.near_target_speed = s.near_target_speed;
        }
        c
    }

    /// The configuration as TOML text (a kinematic vehicle's without [`Config::DYNAMIC_ONLY`]).
    pub fn to_toml(&self) -> String {
        if self.vehicle.kinematic_speed().is_none() {
            return toml::to_string_pretty(self).expect("a Config always serialises");
        }
        let mut table = toml::Table::try_from(self).expect("a Config always serialises");
        for [section, key] in Self::DYNAMIC_ONLY {
            if let Some(toml::Value::Table(t)) = table.get_mut(section) {
                t.remove(key);
            }
        }
        toml::to_string_pretty(&table).expect("a Config always serialises")
    }

    /// Parses a whole configuration from TOML text (as stored in checkpoints).
    /// Files written before `[controller]` existed are read as they were meant: their
    /// `[problem] capture_radius` and `guard_lookahead` are the controller's, and their
    /// `[network.output] horizon` (always the problem's) is dropped.
    pub fn from_toml(text: &str, origin: &Path) -> Result<Config> {
        let mut table: toml::Table = toml::from_str(text).map_err(|e| Error::config(origin, e))?;
        upgrade_stored(&mut table);
        let cfg: Config = table.try_into().map_err(|e| Error::config(origin, e))?;
        cfg.validate().map_err(|e| Error::config(origin, e))?;
        Ok(cfg)
    }
}

/// Moves the keys of a stored configuration's older layout to where they are now (see
/// [`Config::from_toml`]).
fn upgrade_stored(table: &mut toml::Table) {
    let moved: Vec<(String, toml::Value)> = match table.get_mut("problem") {
        Some(toml::Value::Table(p)) => ["capture_radius", "guard_lookahead"]
            .iter()
            .filter_map(|k| p.remove(*k).map(|v| (k.to_string(), v)))
            .collect(),
        _ => Vec::new(),
    };
    if !moved.is_empty() {
        let c = table
            .entry("controller")
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if let toml::Value::Table(c) = c {
            for (k, v) in moved {
                c.entry(k).or_insert(v);
            }
        }
    }
    if let Some(toml::Value::Table(n)) = table.get_mut("network")
        && let Some(toml::Value::Table(o)) = n.get_mut("output")
    {
        o.remove("horizon");
    }
}

#[cfg(test)]
mod tests;
