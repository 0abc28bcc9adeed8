//! A run started from another model's weights (`train --init`): the network carried over
//! as it is, or, from a network conditioned on the target into a run of one target,
//! rewritten exactly for that target ([`crate::net::DgmNet::reexpressed`]); and the run's record of it.

use super::Trainer;
use super::adam::AdamState;
use super::run_dir::RunDir;
use crate::config::{Config, Validated};
use crate::net::{Normalisation, Real};
use crate::{Error, Result};
use std::path::Path;

impl<T: Real> Trainer<T> {
    /// A fresh run that starts from the weights of the model at `from` (`train --init`),
    /// with fresh Adam moments: the network must have the run's width, layers and output form.
    /// Its weights are taken as they are (the value relative to the target carries over to
    /// another target), except that a network conditioned on the target starting a run of
    /// one target is rewritten, exactly, for that target in the run's units
    /// ([`crate::net::DgmNet::reexpressed`]): the run starts from the conditioned network's controller for
    /// its target, which must be one the model serves.
    pub fn warm(config: Validated, from: &Path) -> Result<Self> {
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
                loaded.net.reexpressed(&at, &config.normalisation())?
            }
            _ => loaded.net,
        };
        let mut net = net.cast::<T>();
        net.arch = want;
        let fresh = AdamState::zeros(net.params.len());
        Ok(Self::resume(config, net, fresh, 0, 0.0))
    }
}

/// Writes `init.json` in the run: the model whose weights started it and the FNV-1a 64-bit hash
/// of that file's bytes, and for a conditioned model starting a run of one target, that
/// target (`rewritten_for_target`, [`Trainer::warm`]).
pub(super) fn record_init(run: &RunDir, from: &Path, config: &Config) -> Result<()> {
    let bytes = std::fs::read(from).map_err(|e| Error::io(from, e))?;
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    let path = std::fs::canonicalize(from).unwrap_or_else(|_| from.to_path_buf());
    let mut text = serde_json::json!({"init": path, "fnv1a64": format!("{h:016x}")});
    let conditioned = crate::checkpoint::load(from)?
        .info
        .config
        .is_some_and(|c| c.problem.target_region.is_some());
    if conditioned && config.problem.target_region.is_none() {
        text["rewritten_for_target"] = serde_json::json!(config.problem.target);
    }
    crate::fsutil::write_atomic(&run.dir.join("init.json"), format!("{text:#}\n").as_bytes())
}

#[cfg(test)]
mod tests;
