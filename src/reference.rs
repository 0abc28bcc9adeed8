//! The authors' published material, shipped in the repository's `reference/` folder (their
//! three trained networks, the 100 evaluation states, their own forward-pass outputs and the
//! per-state results of their protocol; MIT licence, `reference/LICENSE`; provenance in
//! `reference/README.md`). The states and the networks are compiled into the binary, so that
//! `reproduce` needs nothing beside it; the tests read the folder ([`dir`]).

use crate::Result;
use crate::control::states_csv::parse_initial_states;
use crate::model::disturbance::DisturbanceName;
use crate::model::vehicle::State;
use crate::net::DgmNet;
use std::path::{Path, PathBuf};

/// `reference/initial_states.csv`: the paper's 100 evaluation states (Tables 1 and 2).
pub const INITIAL_STATES_CSV: &str = include_str!("../reference/initial_states.csv");

/// Where `reproduce` says its default states come from.
pub const INITIAL_STATES_ORIGIN: &str = "reference/initial_states.csv";

/// The paper's 100 evaluation states.
pub fn initial_states() -> Vec<State> {
    parse_initial_states(INITIAL_STATES_CSV, Path::new(INITIAL_STATES_ORIGIN))
        .expect("the shipped reference states parse (tested)")
}

/// The authors' trained network for a paper field (`None` for a field they did not train).
pub fn authors_network(name: DisturbanceName) -> Option<Result<DgmNet<f64>>> {
    let bytes: &[u8] = match name {
        DisturbanceName::Swirl => include_bytes!("../reference/authors_dgm_swirl.safetensors"),
        DisturbanceName::Current => include_bytes!("../reference/authors_dgm_current.safetensors"),
        DisturbanceName::Constant => {
            include_bytes!("../reference/authors_dgm_constant.safetensors")
        }
        DisturbanceName::None => return None,
    };
    let origin = PathBuf::from(format!("reference/authors_dgm_{name}.safetensors"));
    Some(crate::checkpoint::load_bytes(bytes, &origin).map(|l| l.net))
}

/// The folder of the reference files on disk: `$AUV_DGM_REFERENCE` when set (for example the
/// workspace's `../shared/reference`), else this source tree's `reference/`.
pub fn dir() -> PathBuf {
    std::env::var_os("AUV_DGM_REFERENCE")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("reference"))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The compiled-in copies are the files of the folder, and every paper field has its
    /// network (width 50, three layers: the authors' architecture).
    #[test]
    fn compiled_in_copies_load() {
        let states = initial_states();
        assert_eq!(states.len(), 100);
        for name in DisturbanceName::PAPER {
            let net = authors_network(name).expect("a paper field").unwrap();
            assert_eq!((net.arch.width, net.arch.layers), (50, 3), "{name}");
        }
        assert!(authors_network(DisturbanceName::None).is_none());
    }

    /// Where the workspace's shared reference folder sits beside the checkout, the shipped
    /// copy is byte for byte the same.
    #[test]
    fn shipped_copy_equals_the_shared_one_where_present() {
        let ours = Path::new(env!("CARGO_MANIFEST_DIR")).join("reference");
        let shared = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/reference");
        let mut compared = 0;
        for entry in std::fs::read_dir(&ours).unwrap() {
            let name = entry.unwrap().file_name();
            let theirs = shared.join(&name);
            if theirs.exists() {
                assert_eq!(
                    std::fs::read(ours.join(&name)).unwrap(),
                    std::fs::read(&theirs).unwrap(),
                    "{name:?} differs from ../shared/reference"
                );
                compared += 1;
            }
        }
        println!("{compared} files compared with ../shared/reference");
    }
}
