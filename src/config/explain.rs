//! The effective configuration of a mission as TOML, each value the file did not set marked
//! with where it came from: the preset, the preset carried into the mission's units and
//! target ([`Config::rescaled`]), or the forecast rule ([`Config::adapt_to_forecast`]).

use super::assemble::names;
use super::{Config, Overrides, Preset};
use crate::Result;
use std::path::Path;

/// Where a value of the effective configuration came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Origin {
    /// The mission file (or the command line's overrides).
    File,
    /// The preset, as written for the paper's problem.
    Preset,
    /// The preset, carried into the mission's units, target or target radius.
    Carried,
    /// The defaults a mission in a forecast gets.
    ForecastRule,
    /// The centre of `problem.target_region`: a conditioned network's stand-in target.
    RegionCentre,
    /// The default of a table the file replaces whole (the disturbance's other keys; a
    /// forecast's checksum, written when it is read).
    Default,
}

/// The value at a dotted path of a TOML table (`None` where absent or inside an array).
fn at<'a>(table: &'a toml::Table, path: &[&str]) -> Option<&'a toml::Value> {
    let (key, sections) = path.split_last()?;
    let mut t = table;
    for s in sections {
        t = t.get(*s)?.as_table()?;
    }
    t.get(*key)
}

impl Config {
    /// This configuration, assembled ([`Config::assemble_text`]) from the file `origin` (TOML
    /// `text`) laid over `base` (the recipe `preset`) with `overrides`, as TOML (what
    /// [`Config::to_toml`] writes), each `key = value` line that the file does not set
    /// followed by a comment naming its [`Origin`]. The disturbance and obstacles are the
    /// file's whole when it names them.
    pub fn explain(
        &self,
        base: &Config,
        preset: Preset,
        text: &str,
        origin: &Path,
        overrides: Overrides,
    ) -> Result<String> {
        let after = self;
        let (before, file) = Config::laid(base, Some((text, origin)), overrides.clone())?;
        let file = file.unwrap_or_default();
        let table = |c: &Config| toml::Table::try_from(c).expect("a Config always serialises");
        let (t_base, t_before) = (table(base), table(&before));
        let t_after: toml::Table = toml::from_str(&after.to_toml()).expect("written by to_toml");
        let overridden = |path: &[&str]| match path {
            ["seed"] => overrides.seed.is_some(),
            ["training", "steps"] => overrides.steps.is_some(),
            _ => false,
        };
        let origin_of = |path: &[&str]| {
            // A region given in lon/lat is the file's, though its x and y are written for it.
            let region =
                path.starts_with(&["problem", "target_region"]) && names(Some(&file), &path[..2]);
            if names(Some(&file), path) || overridden(path) || region {
                Origin::File
            } else if path == ["problem", "target"] && after.problem.target_region.is_some() {
                Origin::RegionCentre
            } else if path.first() == Some(&"disturbance") && file.contains_key("disturbance") {
                Origin::Default
            } else if at(&t_after, path) != at(&t_before, path) {
                Origin::ForecastRule
            } else if at(&t_base, path).is_some_and(|b| at(&t_before, path) != Some(b)) {
                Origin::Carried
            } else {
                Origin::Preset
            }
        };
        let name = preset.as_str();
        let mut out = format!(
            "# The configuration of {} over the `{name}` preset. Values without a comment are the file's.\n",
            origin.display()
        );
        let mut section: Vec<String> = Vec::new();
        let mut in_array_table = false;
        for line in after.to_toml().lines() {
            let trimmed = line.trim();
            if let Some(h) = trimmed
                .strip_prefix("[[")
                .and_then(|h| h.strip_suffix("]]"))
            {
                section = h.split('.').map(str::to_string).collect();
                in_array_table = true;
            } else if let Some(h) = trimmed.strip_prefix('[').and_then(|h| h.strip_suffix(']')) {
                section = h.split('.').map(str::to_string).collect();
                in_array_table = false;
            }
            out.push_str(line);
            let key = line.split_once(" = ").map(|(k, _)| k).filter(|k| {
                !k.is_empty() && k.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
            });
            if let (Some(key), false) = (key, in_array_table) {
                let mut path: Vec<&str> = section.iter().map(String::as_str).collect();
                path.push(key);
                let note = match origin_of(&path) {
                    Origin::File => None,
                    Origin::Preset => Some(format!("preset {name}")),
                    Origin::Carried => {
                        Some(format!("preset {name}, carried into the mission's units"))
                    }
                    Origin::ForecastRule => Some("forecast rule".to_string()),
                    Origin::RegionCentre => Some(
                        "the centre of problem.target_region (the target is chosen at use)"
                            .to_string(),
                    ),
                    Origin::Default => Some("default".to_string()),
                };
                if let Some(n) = note {
                    out.push_str("  # ");
                    out.push_str(&n);
                }
            }
            out.push('\n');
        }
        Ok(out)
    }
}
