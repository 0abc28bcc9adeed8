//! The subcommands' work, shared by the command line (`main.rs` only parses and prints) and
//! the Python bindings: each takes its settings as plain values, checks them, runs, and
//! returns the text the user sees. Warnings go to a sink as they arise (the command line
//! prints them, Python raises `UserWarning`s).

pub mod config;
pub mod evaluate;
pub mod optimal;
pub mod plan;
pub mod sample;
pub mod train;

use crate::control::loaded::{LoadedModel, load_model_with};
use crate::control::policy::Capture;
use crate::model::disturbance::DisturbanceName;
use crate::{Error, Result};
use std::path::Path;

/// The most worker threads `--threads` (and `auv_dgm.set_threads`) may ask for.
pub const MAX_THREADS: usize = 1024;

/// Where warnings go as they arise.
pub type Warn<'a> = &'a mut dyn FnMut(&str);

/// Sets the global worker pool to `threads` threads (1 to [`MAX_THREADS`]); only the first
/// call of a process takes effect.
pub fn set_threads(threads: usize) -> Result<()> {
    if !(1..=MAX_THREADS).contains(&threads) {
        return Err(Error::invalid(
            "threads",
            format!("must be between 1 and {MAX_THREADS}, got {threads}"),
        ));
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .map_err(|e| Error::invalid("threads", format!("cannot set up {threads} threads: {e}")))
}

/// Controller settings given on the command line in place of the model's own: terminal
/// guidance within `capture_radius` m of the target and the obstacle guard's look-ahead
/// `guard_lookahead` s (0 switches either off; `None` keeps the model's).
#[derive(Debug, Clone, Copy, Default)]
pub struct Guidance {
    /// `--capture-radius` (m).
    pub capture_radius: Option<f64>,
    /// `--guard-lookahead` (s).
    pub guard_lookahead: Option<f64>,
}

impl Guidance {
    /// `m` with these settings in place of its own, each checked to be finite and `>= 0`.
    pub fn apply(self, mut m: LoadedModel) -> Result<LoadedModel> {
        if let Some(r) = self.capture_radius {
            if !(r.is_finite() && r >= 0.0) {
                return Err(Error::invalid(
                    "--capture-radius",
                    format!(
                        "{}: expected a finite distance >= 0 m (0: no terminal guidance)",
                        crate::error::short(r)
                    ),
                ));
            }
            let capture = (r > 0.0).then_some(Capture {
                target: m.protocol.target,
                radius: r,
            });
            m.policy = m.policy.with_capture(capture);
        }
        if let Some(h) = self.guard_lookahead {
            if !(h.is_finite() && h >= 0.0) {
                return Err(Error::invalid(
                    "--guard-lookahead",
                    format!(
                        "{}: expected a finite time >= 0 s (0: no obstacle guard)",
                        crate::error::short(h)
                    ),
                ));
            }
            let guard = m.protocol.guard(h);
            m.policy = m.policy.with_guard(guard);
        }
        Ok(m)
    }
}

/// Loads a model for control in the field `disturbance` (its own if `None`), its forecast
/// from `current_file` if moved, passing its warning (another field) to `warn`.
pub fn load_model(
    model: &Path,
    disturbance: Option<DisturbanceName>,
    current_file: Option<&Path>,
    warn: Warn<'_>,
) -> Result<LoadedModel> {
    let m = load_model_with(model, disturbance, current_file)?;
    if let Some(w) = &m.warning {
        warn(w);
    }
    Ok(m)
}

/// [`load_model`] with the controller settings `guidance` in place of the model's own.
fn load_guided(
    model: &Path,
    disturbance: Option<DisturbanceName>,
    current_file: Option<&Path>,
    guidance: Guidance,
    warn: Warn<'_>,
) -> Result<LoadedModel> {
    guidance.apply(load_model(model, disturbance, current_file, warn)?)
}

/// Passes the warning for states outside the network's training box to `warn`.
fn warn_outside(
    states: &[crate::model::vehicle::State],
    config: Option<&crate::config::Config>,
    origin: &str,
    warn: Warn<'_>,
) {
    if let Some(w) = crate::control::states_csv::outside_domain_warning(states, config, origin) {
        warn(&w);
    }
}
