//! `config`: the effective configuration of a mission, each value the file did not set
//! marked with where it came from.

use crate::config::{Config, Overrides, Preset};
use crate::model::disturbance::DisturbanceName;
use crate::{Error, Result};
use std::path::Path;

/// The annotated TOML of `mission` over `preset` in the preset field `disturbance`
/// ([`Config::explain`]).
pub fn show(mission: &Path, preset: Preset, disturbance: DisturbanceName) -> Result<String> {
    let text = std::fs::read_to_string(mission).map_err(|e| Error::io(mission, e))?;
    let base = Config::preset(preset, disturbance);
    let config = Config::assemble_text(&base, Some((&text, mission)), Overrides::default())?;
    config.explain(&base, preset, &text, mission, Overrides::default())
}
