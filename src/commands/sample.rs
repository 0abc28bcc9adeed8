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
    /// With `config` conditioned on the target: the target the states are drawn about.
    pub target: Option<crate::model::gridded::Position>,
    /// With `config` conditioned on the target: draw targets of its region (`x,y`) instead of
    /// states, as training draws them ([`crate::config::TargetRegion::draw`]).
    pub targets: bool,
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
            let config = draw_config(&text, c)?;
            // Targets are drawn from the region; states about the target asked for.
            Some(if args.targets {
                config
            } else {
                config.with_target(args.target)?
            })
        }
        None if args.target.is_some() => {
            return Err(Error::invalid(
                "--target",
                "needs --config (a mission conditioned on the target)",
            ));
        }
        None => None,
    };
    if args.targets {
        return sample_targets(args, config.as_ref());
    }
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

/// `sample-states --targets`: `count` targets of the mission's region from a ChaCha8 stream of
/// the seed, written as `x,y`.
fn sample_targets(args: &SampleArgs, config: Option<&crate::config::Config>) -> Result<String> {
    use rand::SeedableRng;
    let region = config
        .and_then(|c| c.problem.target_region)
        .ok_or_else(|| {
            Error::invalid(
                "--targets",
                "needs --config with problem.target_region (a mission conditioned on the target)",
            )
        })?;
    if args.distance.is_some() || args.target.is_some() {
        return Err(Error::invalid(
            "--targets",
            "draws targets, not states about one: leave out --distance and --target",
        ));
    }
    let obstacles = config.map(|c| c.obstacles()).unwrap_or_default();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(args.seed);
    let targets: Vec<_> = (0..args.count)
        .map(|_| {
            let [x, y] = region.draw(&obstacles, &mut rng);
            [x, y, 0.0, 0.0]
        })
        .collect();
    write_atomic(&args.out, positions_csv(&targets).as_bytes())?;
    Ok(format!(
        "{} targets (seed {}) -> {}",
        args.count,
        args.seed,
        args.out.display()
    ))
}
