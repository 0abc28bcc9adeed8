//! `sample-states`: fresh initial states into a CSV (`x,y` for a kinematic vehicle).

use crate::control::states::{StateDraw, check_count, draw_config, parse_distance, sample_states};
use crate::control::states_csv::{lonlat_csv, positions_csv, states_csv};
use crate::fsutil::{refuse_overwriting_inputs, write_atomic};
use crate::{Error, Result};
use std::path::PathBuf;

/// The settings of `sample-states`.
#[derive(Debug, Clone)]
pub struct SampleArgs {
    /// Number of states.
    pub count: usize,
    /// Seed.
    pub seed: u64,
    /// The CSV written.
    pub out: PathBuf,
    /// A mission: its units, target and obstacles.
    pub config: Option<PathBuf>,
    /// With `config`: `LO,HI` (m), a ring about the target.
    pub distance: Option<String>,
    /// Write positions as `lon,lat` (a mission in a forecast with a map projection).
    pub lonlat: bool,
}

/// Draws the states and writes them; returns the summary line.
pub fn sample(args: &SampleArgs) -> Result<String> {
    check_count(args.count, "--count")?;
    if let Some(c) = &args.config {
        refuse_overwriting_inputs(&[("--out", &args.out)], &[("--config", c)])?;
    }
    let config = match &args.config {
        Some(c) => {
            let text = std::fs::read_to_string(c).map_err(|e| Error::io(c, e))?;
            Some(draw_config(&text, c)?)
        }
        None => None,
    };
    let draw = match (&config, &args.distance) {
        (Some(c), Some(d)) => StateDraw::Ring(c, parse_distance(d)?),
        (Some(c), None) => StateDraw::Problem(c),
        (None, None) => StateDraw::Paper,
        (None, Some(_)) => {
            return Err(Error::invalid(
                "--distance",
                "needs --config (the problem's target)",
            ));
        }
    };
    let states = sample_states(draw, args.count, args.seed)?;
    // A kinematic vehicle's states are positions: the columns x,y.
    let kinematic = config
        .as_ref()
        .is_some_and(|c| c.vehicle.kinematic_speed().is_some());
    let text = match (args.lonlat, &config) {
        (true, Some(c)) => {
            let map = c
                .disturbance
                .gridded()
                .ok_or_else(|| {
                    Error::invalid(
                        "--lonlat",
                        "needs a mission in a forecast ([disturbance] kind = \"gridded\")",
                    )
                })?
                .geo()?;
            lonlat_csv(&states, map, kinematic)?
        }
        (true, None) => {
            return Err(Error::invalid(
                "--lonlat",
                "needs --config (a mission in a forecast)",
            ));
        }
        (false, _) if kinematic => positions_csv(&states),
        (false, _) => states_csv(&states),
    };
    write_atomic(&args.out, text.as_bytes())?;
    Ok(format!(
        "{} states (seed {}) -> {}",
        args.count,
        args.seed,
        args.out.display()
    ))
}
