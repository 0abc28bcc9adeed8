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
use std::path::{Path, PathBuf};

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

/// A network file to load for control, and a moved copy of its forecast where the file's
/// metadata names another place (the data must be the same: the model records its checksum).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ModelFile {
    /// The network file (`--model`).
    pub path: PathBuf,
    /// A moved copy of its forecast file (`--current-file`).
    pub current_file: Option<PathBuf>,
}

impl ModelFile {
    /// [`load_model_with`] on this file: in the field `disturbance` (its own if `None`),
    /// steering for `target` (a network conditioned on the target).
    pub fn load(
        &self,
        disturbance: Option<DisturbanceName>,
        target: Option<crate::model::gridded::Position>,
    ) -> Result<LoadedModel> {
        load_model_with(
            &self.path,
            disturbance,
            self.current_file.as_deref(),
            target,
        )
    }
}

/// Loads the network at `path` with the dynamics it is meant for: those of its metadata, or
/// the preset field `disturbance` when given (needed for files whose metadata names none).
pub fn load_model(path: &Path, disturbance: Option<DisturbanceName>) -> Result<LoadedModel> {
    load_model_with(path, disturbance, None, None)
}

/// [`load_model`]; a model trained in a gridded field reads its forecast file (the path its
/// metadata records, or `current_file`, a moved copy) and refuses one whose data differs from
/// the data it was trained on (the recorded checksum). A network conditioned on the target
/// steers for `target` (refused without one, and a network of one target refuses one:
/// [`Config::with_target`]).
pub fn load_model_with(
    path: &Path,
    disturbance: Option<DisturbanceName>,
    current_file: Option<&Path>,
    target: Option<crate::model::gridded::Position>,
) -> Result<LoadedModel> {
    let mut loaded = load(path)?;
    if let Some(c) = loaded.info.config.as_mut() {
        c.disturbance.load_data(Path::new("."), current_file)?;
        c.validate()?;
        *c = c.with_target(target)?;
    } else if target.is_some() {
        return Err(Error::invalid(
            "--target",
            format!(
                "{} has no metadata of ours (an authors' network?): it steers for the paper's target; leave --target out",
                path.display()
            ),
        ));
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
        Some(c) => controller_and_problem(loaded.net, c, &dynamics),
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

/// The policy of `net` trained with `config`, and the problem it is scored on (the
/// configuration's, in `dynamics`).
fn controller_and_problem(
    net: crate::net::DgmNet<f64>,
    config: &Config,
    dynamics: &Dynamics,
) -> (DgmPolicy, Protocol) {
    (
        DgmPolicy::trained(net, "DGM", config),
        Protocol {
            dynamics: dynamics.clone(),
            ..Protocol::of(config)
        },
    )
}

impl LoadedModel {
    /// The model steering for `target`: a network conditioned on the target
    /// ([`Config::with_target`] checks it), its policy and problem made again for it (the
    /// controller settings of its configuration, the dynamics it is run in kept).
    pub fn towards(&self, target: [f64; 2]) -> Result<LoadedModel> {
        let config = self.config.as_ref().ok_or_else(|| {
            Error::invalid(
                "target",
                "the model has no metadata of ours (an authors' network?): it steers for the paper's target",
            )
        })?;
        let config = config.with_target(Some(crate::model::gridded::Position::Plane(target)))?;
        let (policy, protocol) =
            controller_and_problem(self.policy.net().clone(), &config, &self.dynamics);
        Ok(LoadedModel {
            policy,
            protocol,
            dynamics: self.dynamics.clone(),
            config: Some(config),
            warning: self.warning.clone(),
        })
    }
}
