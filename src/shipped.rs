//! The networks shipped in `models/` (`{preset}_{field}.safetensors`), compiled in: what
//! `reproduce` sets beside the networks it trains, so that every preset's report shows the
//! other presets' networks on the same states against the same optimum.

use crate::Result;
use crate::config::{Config, Preset};
use crate::model::disturbance::DisturbanceName;
use crate::net::DgmNet;
use std::path::PathBuf;

/// The shipped files, by preset (in the order of [`Preset::ALL`]) and field.
const FILES: &[(Preset, DisturbanceName, &[u8])] = &[
    (
        Preset::Best,
        DisturbanceName::Swirl,
        include_bytes!("../models/best_swirl.safetensors"),
    ),
    (
        Preset::Best,
        DisturbanceName::Current,
        include_bytes!("../models/best_current.safetensors"),
    ),
    (
        Preset::Best,
        DisturbanceName::Constant,
        include_bytes!("../models/best_constant.safetensors"),
    ),
    (
        Preset::MinTime,
        DisturbanceName::Swirl,
        include_bytes!("../models/min_time_swirl.safetensors"),
    ),
    (
        Preset::MinTime,
        DisturbanceName::Current,
        include_bytes!("../models/min_time_current.safetensors"),
    ),
    (
        Preset::MinTime,
        DisturbanceName::Constant,
        include_bytes!("../models/min_time_constant.safetensors"),
    ),
    (
        Preset::Surrogate,
        DisturbanceName::Swirl,
        include_bytes!("../models/surrogate_swirl.safetensors"),
    ),
    (
        Preset::Surrogate,
        DisturbanceName::Current,
        include_bytes!("../models/surrogate_current.safetensors"),
    ),
    (
        Preset::Surrogate,
        DisturbanceName::Constant,
        include_bytes!("../models/surrogate_constant.safetensors"),
    ),
];

/// A shipped network with the configuration it was trained with (from its metadata).
#[derive(Debug, Clone)]
pub struct ShippedNetwork {
    /// The recipe it was trained with.
    pub preset: Preset,
    /// Its field.
    pub field: DisturbanceName,
    /// The network.
    pub net: DgmNet<f64>,
    /// Its training configuration.
    pub config: Config,
}

/// The shipped networks for `field`, in the order of [`Preset::ALL`].
pub fn networks(field: DisturbanceName) -> Result<Vec<ShippedNetwork>> {
    (FILES.iter().filter(|(_, f, _)| *f == field))
        .map(|&(preset, field, bytes)| {
            let origin = PathBuf::from(preset.shipped_model(field));
            let loaded = crate::checkpoint::load_bytes(bytes, &origin)?;
            let config = loaded.info.config.ok_or_else(|| {
                crate::Error::checkpoint(&origin, "a shipped model carries its configuration")
            })?;
            Ok(ShippedNetwork {
                preset,
                field,
                net: loaded.net,
                config,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every compiled-in file is the one in `models/`, carries its preset's recipe for its
    /// field, and every paper field has a `best` network.
    #[test]
    fn compiled_in_files_are_the_folder_and_their_recipes() {
        for field in [
            DisturbanceName::Swirl,
            DisturbanceName::Current,
            DisturbanceName::Constant,
        ] {
            let nets = networks(field).unwrap();
            assert!(nets.iter().any(|n| n.preset == Preset::Best), "{field}");
            for preset in [Preset::Surrogate, Preset::MinTime] {
                assert!(nets.iter().any(|n| n.preset == preset), "{field}");
            }
            for n in &nets {
                let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                    .join(n.preset.shipped_model(field));
                let on_disk = crate::checkpoint::load(&path).unwrap();
                assert_eq!(on_disk.net.params, n.net.params);
                let mut want = Config::preset(n.preset, field);
                want.seed = n.config.seed;
                // The penalty's ramp, added to the presets after these networks were trained,
                // changes nothing without obstacles (tests/training.rs,
                // `an_avoidance_ramp_is_inert_without_obstacles`).
                assert!(n.config.problem.obstacles.is_empty());
                want.training.avoidance_ramp = n.config.training.avoidance_ramp;
                assert_eq!(n.config, want, "{}_{field}", n.preset.as_str());
            }
        }
        assert!(networks(DisturbanceName::None).unwrap().is_empty());
    }
}
