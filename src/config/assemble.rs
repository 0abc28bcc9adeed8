//! A run's configuration put together: a preset, a TOML file laid over it (carried into the
//! file's units first), the command line's overrides, the forecast's defaults, checked once.

use super::{Config, Named, Overrides, Validated};
use crate::model::scales::Scales;
use crate::{Error, Result};
use std::path::Path;

impl Config {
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
        let (mut cfg, table) = Self::laid(base, file, overrides)?;
        let file = file.map(|(_, path)| path);
        cfg.adapt_to_forecast(Named {
            output: names(table.as_ref(), &["network", "output"]),
            land: names(table.as_ref(), &["problem", "avoidance", "land"]),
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

    /// `base` with the file laid over it and the overrides set, before the forecast rule
    /// ([`Config::adapt_to_forecast`]) and unchecked, with the file's own table; refuses
    /// dynamic-only keys for a kinematic vehicle ([`Config::DYNAMIC_ONLY`]).
    pub(super) fn laid(
        base: &Config,
        file: Option<(&str, &Path)>,
        overrides: Overrides,
    ) -> Result<(Config, Option<toml::Table>)> {
        let mut cfg = match file {
            Some((text, path)) => Self::merge_str(base, text, path)?,
            None => base.clone(),
        };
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
        let table: Option<toml::Table> = file.and_then(|(t, _)| toml::from_str(t).ok());
        if cfg.vehicle.kinematic_speed().is_some()
            && let (Some([section, key]), Some((_, path))) = (
                Config::DYNAMIC_ONLY
                    .iter()
                    .find(|[s, k]| names(table.as_ref(), &[s, k])),
                file,
            )
        {
            return Err(Error::config(
                path,
                format!(
                    "{section}.{key}: a kinematic vehicle does not use it (it moves at vehicle.speed through the water, and its state has no velocity); remove the key"
                ),
            ));
        }
        Ok((cfg, table))
    }

    /// `base` with the TOML text laid over it, unchecked: errors on syntax, types and unknown
    /// fields name `origin` and the line. The base is first carried into the units and target
    /// of the merged problem ([`Config::rescaled`]).
    fn merge_str(base: &Config, text: &str, origin: &Path) -> Result<Config> {
        let mut cfg = Self::merge_layers(base, text, origin)?;
        if let Some(region) = cfg.problem.target_region {
            // A conditioned network has no target of its own: the box's centre stands in for
            // it in training (the normalisation's and the reports' point).
            let file: Option<toml::Table> = toml::from_str(text).ok();
            if names(file.as_ref(), &["problem", "target"]) {
                return Err(Error::config(
                    origin,
                    "problem.target and problem.target_region: name one (with a region the target is chosen at use, --target X,Y)",
                ));
            }
            cfg.problem.target = region.centre();
        }
        Ok(cfg)
    }

    /// [`Config::merge_str`] before the target region's rule.
    fn merge_layers(base: &Config, text: &str, origin: &Path) -> Result<Config> {
        let text = &*super::geo::positions_in_metres(base, text, origin)?;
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
}

/// Whether the file's `table` names the key at this path of tables.
pub(super) fn names(table: Option<&toml::Table>, path: &[&str]) -> bool {
    let (key, sections) = path.split_last().expect("a key");
    let mut t = table;
    for s in sections {
        t = t.and_then(|t| t.get(*s)).and_then(|v| v.as_table());
    }
    t.is_some_and(|t| t.contains_key(*key))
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
