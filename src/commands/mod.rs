//! The subcommands' work, shared by the command line (`main.rs` only parses and prints) and
//! the Python bindings: each takes its settings as plain values, checks them, runs, and
//! returns the text the user sees. Warnings go to a sink as they arise (the command line
//! prints them, Python raises `UserWarning`s).

pub mod config;
pub mod evaluate;
pub mod map;
pub mod operate;
pub mod optimal;
pub mod perturb;
pub mod plan;
pub mod sample;
pub mod train;

use crate::config::ControllerConfig;
use crate::control::loaded::{LoadedModel, ModelFile};
use crate::control::policy::Capture;
use crate::model::disturbance::DisturbanceName;
use crate::model::vehicle::Dynamics;
use crate::{Error, Result};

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

/// `m` with the controller settings `settings` (the command line's `--capture-radius` and
/// `--guard-lookahead`; `None` keeps the model's, 0 switches off) in place of its own, each
/// checked to be finite and `>= 0`.
fn override_controller(mut m: LoadedModel, settings: ControllerConfig) -> Result<LoadedModel> {
    settings.validate_as(["--capture-radius", "--guard-lookahead", "--guard-drift"])?;
    if let Some(r) = settings.capture_radius {
        let capture = (r > 0.0).then_some(Capture {
            target: m.protocol.target,
            radius: r,
        });
        m.policy = m.policy.with_capture(capture);
    }
    if settings.guard_lookahead.is_some() || settings.guard_drift.is_some() {
        let own = m.policy.guard();
        let h = settings
            .guard_lookahead
            .unwrap_or_else(|| own.map_or(0.0, |g| g.lookahead()));
        let c = settings
            .guard_drift
            .unwrap_or_else(|| own.map_or(0.0, |g| g.drift()));
        // Under the tracking law the guard holds the kinematic vehicle's heading, as the
        // model's own guard does.
        let guard = match m.policy.tracking() {
            Some(t) => crate::control::protocol::Protocol {
                dynamics: Dynamics {
                    disturbance: m.protocol.dynamics.disturbance.clone(),
                    ..t.value()
                },
                ..m.protocol.clone()
            }
            .guard(h, c),
            None => m.protocol.guard(h, c),
        };
        m.policy = m.policy.with_guard(guard);
    }
    Ok(m)
}

/// Loads a model for control in the field `disturbance` (its own if `None`), steering for
/// `target` (a network conditioned on the target), passing its warning (another field) to
/// `warn` ([`ModelFile::load`]).
pub fn load_model(
    model: &ModelFile,
    disturbance: Option<DisturbanceName>,
    target: Option<crate::model::gridded::Position>,
    warn: Warn<'_>,
) -> Result<LoadedModel> {
    let m = model.load(disturbance, target)?;
    if let Some(w) = &m.warning {
        warn(w);
    }
    Ok(m)
}

/// A network to control with: its file, the field to run it in and controller settings in
/// place of its own (what `evaluate` and `plan` share).
#[derive(Debug, Clone)]
pub struct ModelToRun {
    /// The network file (and a moved copy of its forecast).
    pub model: ModelFile,
    /// The field to run it in (needed for files that name none, the authors').
    pub disturbance: Option<DisturbanceName>,
    /// Controller settings in place of the model's (`None`: the model's own; 0: off).
    pub controller: ControllerConfig,
    /// The target of a network conditioned on it (`--target`).
    pub target: Option<crate::model::gridded::Position>,
}

impl ModelToRun {
    /// [`load_model`] with the controller settings in place of the model's own
    /// ([`override_controller`]).
    pub fn load(&self, warn: Warn<'_>) -> Result<LoadedModel> {
        override_controller(
            load_model(&self.model, self.disturbance, self.target, warn)?,
            self.controller,
        )
    }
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
