//! `perturb`: a forecast made wrong on purpose (shifted in time, a smooth random error added),
//! written in its layout: a truth to sail a controller in.

use crate::Result;
use crate::fsutil::refuse_overwriting_inputs;
use crate::model::gridded::perturb::{Perturbation, perturb as make, write_cf};
use crate::model::gridded::{ReadOptions, read};
use std::path::PathBuf;

/// The settings of `perturb`.
#[derive(Debug, Clone)]
pub struct PerturbArgs {
    /// The forecast read.
    pub forecast: PathBuf,
    /// The field written (NetCDF-3).
    pub out: PathBuf,
    /// Depth level read (`None`: the surface).
    pub depth_index: Option<usize>,
    /// The time shift (h), the RMS (m/s), the correlation length (m), the time scale (s), the
    /// seed.
    pub perturbation: Perturbation,
}

/// The instant written as the time axis's origin (the times are read as seconds after it).
const EPOCH: &str = "1970-01-01T00:00:00Z";

/// Reads the forecast, perturbs it and writes it; returns the summary line.
pub fn perturb(args: &PerturbArgs) -> Result<String> {
    refuse_overwriting_inputs(&[("--out", &args.out)], &[("--forecast", &args.forecast)])?;
    let p = args.perturbation;
    p.validate()?;
    let grid = read(
        &args.forecast,
        &ReadOptions {
            depth_index: args.depth_index,
            start_time: EPOCH.into(),
            ..ReadOptions::default()
        },
    )?;
    let truth = make(&grid, &p)?;
    let history = format!(
        "auv-dgm perturb --forecast {} --time-shift {} --rms {} --length {} --period {} --seed {}{}",
        args.forecast.display(),
        p.time_shift / 3600.0,
        p.rms,
        p.length,
        p.period,
        p.seed,
        args.depth_index
            .map(|k| format!(" --depth-index {k}"))
            .unwrap_or_default(),
    );
    write_cf(&truth, EPOCH, &history, &args.out)?;
    let (nt, ny, nx) = truth.shape();
    Ok(format!(
        "perturbed {} ({nt} times x {ny} x {nx}): shifted {} h, RMS {} m/s over {} km and {} h, seed {} -> {}",
        args.forecast.display(),
        p.time_shift / 3600.0,
        p.rms,
        p.length / 1000.0,
        p.period / 3600.0,
        p.seed,
        args.out.display()
    ))
}
