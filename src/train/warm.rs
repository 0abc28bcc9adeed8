//! A run started from another model's weights (`train --init`): the network carried over
//! as it is, or, from a network conditioned on the target into a run of one target,
//! rewritten exactly for that target ([`DgmNet::reexpressed`]); and the run's record of it.

use super::Trainer;
use super::adam::AdamState;
use super::run_dir::RunDir;
use crate::config::{Config, Validated};
use crate::net::{DgmNet, Normalisation, Real};
use crate::{Error, Result};
use std::path::Path;

/// The network a warm-started run begins from, read once from the model file and checked
/// against the run ([`WarmStart::read`]).
#[derive(Debug, Clone)]
pub struct WarmStart {
    /// The model file.
    pub from: std::path::PathBuf,
    /// Its network, in the run's units.
    pub net: DgmNet<f64>,
    /// The target a conditioned network was rewritten for, `None` for weights taken as they are.
    pub rewritten_for: Option<[f64; 2]>,
}

impl WarmStart {
    /// The weights of the model at `from` (`train --init`) for a run of `config`: the network
    /// must have the run's width, layers and output form. They are taken as they are (the
    /// value relative to the target carries over to another target), except that a network
    /// conditioned on the target starting a run of one target is rewritten, exactly, for that
    /// target in the run's units ([`DgmNet::reexpressed`]): the run starts from the
    /// conditioned network's controller for its target, which must be one the model serves.
    pub fn read(config: &Config, from: &Path) -> Result<Self> {
        let loaded = crate::checkpoint::load(from)?;
        let (have, want) = (loaded.net.arch, config.architecture());
        if have.width != want.width
            || have.layers != want.layers
            || std::mem::discriminant(&have.output) != std::mem::discriminant(&want.output)
        {
            return Err(Error::invalid(
                "--init",
                format!(
                    "{} holds a network of width {}, {} layers, output {:?}, but this run's is width {}, {} layers, output {:?}: give a model of the same shape, or set [network] to its shape",
                    from.display(),
                    have.width,
                    have.layers,
                    have.output,
                    want.width,
                    want.layers,
                    want.output
                ),
            ));
        }
        let source = loaded.info.config.as_ref();
        let net = match source.and_then(|c| c.problem.target_region.map(|r| (c, r))) {
            Some((c, r)) if config.problem.target_region.is_none() => {
                let target = config.problem.target;
                if config.vehicle.kinematic_speed().is_none() {
                    return Err(Error::invalid(
                        "--init",
                        format!(
                            "{} is conditioned on the target, which only a kinematic vehicle's network is: give a model of this run's vehicle",
                            from.display()
                        ),
                    ));
                }
                if !r.serves(target, &config.obstacles()) {
                    return Err(Error::invalid(
                        "--init",
                        format!(
                            "{} serves the targets of x in {:?}, y in {:?} at least {} m from land, and this run's problem.target {target:?} is not one of them: pick a target it serves, or train without --init",
                            from.display(),
                            r.x,
                            r.y,
                            r.land_clearance
                        ),
                    ));
                }
                let at = Normalisation::conditioned(&c.scales(), &r, target);
                (
                    loaded.net.reexpressed(&at, &config.normalisation())?,
                    Some(target),
                )
            }
            _ => (loaded.net, None),
        };
        let (mut net, rewritten_for) = net;
        net.arch = want;
        Ok(WarmStart {
            from: from.to_path_buf(),
            net,
            rewritten_for,
        })
    }

    /// Writes `init.json` in the run: the model whose weights started it, the FNV-1a 64-bit
    /// hash of that file's bytes, and the target a conditioned model was rewritten for
    /// (`rewritten_for_target`).
    pub(super) fn record(&self, run: &RunDir) -> Result<()> {
        let from = &self.from;
        let bytes = std::fs::read(from).map_err(|e| Error::io(from, e))?;
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for b in bytes {
            h ^= b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
        let path = std::fs::canonicalize(from).unwrap_or_else(|_| from.to_path_buf());
        let mut text = serde_json::json!({"init": path, "fnv1a64": format!("{h:016x}")});
        if let Some(t) = self.rewritten_for {
            text["rewritten_for_target"] = serde_json::json!(t);
        }
        crate::fsutil::write_atomic(&run.dir.join("init.json"), format!("{text:#}\n").as_bytes())
    }
}

impl<T: Real> Trainer<T> {
    /// A fresh run that starts from the weights of the model at `from` (`train --init`), with
    /// fresh Adam moments ([`WarmStart::read`] says which weights).
    pub fn warm(config: Validated, from: &Path) -> Result<Self> {
        let start = WarmStart::read(&config, from)?;
        Ok(Self::started(config, &start))
    }

    /// A fresh run from `start`'s network, with fresh Adam moments.
    pub fn started(config: Validated, start: &WarmStart) -> Self {
        let net = start.net.cast::<T>();
        let fresh = AdamState::zeros(net.params.len());
        Self::resume(config, net, fresh, 0, 0.0)
    }
}

#[cfg(test)]
mod tests;
