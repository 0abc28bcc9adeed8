//! A model file loaded for control: the policy its network and configuration make, and the
//! problem it is scored on, in its own field or one asked for (what `evaluate`, `plan`,
//! `optimal --model` and the Python bindings run).

use crate::checkpoint::load;
use crate::config::Config;
use crate::control::policy::DgmPolicy;
use crate::control::protocol::Protocol;
use crate::model::disturbance::{Disturbance, DisturbanceName};
use crate::model::vehicle::Dynamics;
use crate::{Error, Result};
use std::path::Path;

/// A network file loaded for control.
#[derive(Debug, Clone)]
pub struct LoadedModel {
    /// Its feedback policy (in the units of its problem).
    pub policy: DgmPolicy,
    /// The dynamics it is run in: those it was trained for, or the field asked for.
    pub dynamics: Dynamics,
    /// The problem it is scored on: its own (target, radius, horizon, time step, vehicle,
    /// obstacles) with these dynamics; the paper's for a file without metadata.
    pub protocol: Protocol,
    /// The configuration it was trained with (`None` for foreign files such as the authors').
    pub config: Option<Config>,
    /// Set when the field asked for is not the one it was trained for.
    pub warning: Option<String>,
}

/// Loads the network at `path` with the dynamics it is meant for: those of its metadata, or
/// the preset field `disturbance` when given (needed for files whose metadata names none).
pub fn load_model(path: &Path, disturbance: Option<DisturbanceName>) -> Result<LoadedModel> {
    load_model_with(path, disturbance, None)
}

/// [`load_model`]; a model trained in a gridded field reads its forecast file (the path its
/// metadata records, or `current_file`, a moved copy) and refuses one whose data differs from
/// the data it was trained on (the recorded checksum).
pub fn load_model_with(
    path: &Path,
    disturbance: Option<DisturbanceName>,
    current_file: Option<&Path>,
) -> Result<LoadedModel> {
    let mut loaded = load(path)?;
    if let Some(c) = loaded.info.config.as_mut() {
        c.disturbance.load_data(Path::new("."), current_file)?;
        c.validate()?;
    }
    let mut warning = None;
    let dynamics = match (&loaded.info.config, disturbance) {
        (Some(c), None) => c.dynamics(),
        (Some(c), Some(d)) => {
            if c.disturbance != Disturbance::preset(d) {
                let trained = match &c.disturbance {
                    Disturbance::Gridded { file, .. } => {
                        format!("the gridded forecast {}", file.display())
                    }
                    other => format!("{other:?}"),
                };
                warning = Some(format!(
                    "{} was trained for {trained}; evaluating it in the `{d}` field as asked",
                    path.display()
                ));
            }
            Dynamics {
                disturbance: Disturbance::preset(d),
                ..c.dynamics()
            }
        }
        (None, Some(d)) => Dynamics::new(Disturbance::preset(d)),
        (None, None) => {
            return Err(Error::checkpoint(
                path,
                "the file's metadata names no disturbance (an authors' network?); pass --disturbance swirl|current|constant|none",
            ));
        }
    };
    let (policy, protocol) = match &loaded.info.config {
        Some(c) => (
            DgmPolicy::trained(loaded.net, "DGM", c),
            Protocol {
                dynamics: dynamics.clone(),
                ..Protocol::of(c)
            },
        ),
        None => (
            DgmPolicy::new(loaded.net, "DGM"),
            Protocol::paper(dynamics.clone()),
        ),
    };
    Ok(LoadedModel {
        policy,
        protocol,
        dynamics,
        config: loaded.info.config,
        warning,
    })
}
