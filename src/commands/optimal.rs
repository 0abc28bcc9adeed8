//! `optimal`: the true optimum of both problems per state (the direct optimiser), or for a
//! kinematic vehicle among forecast land the grid search's earliest arrivals alone.

use super::{Warn, load_model};
use crate::control::Protocol;
use crate::control::loaded::ModelFile;
use crate::control::optimal::{OptimiserSettings, Optimum, optimise};
use crate::control::policy::Policy;
use crate::fsutil::{refuse_overwriting_inputs, write_atomic};
use crate::model::disturbance::{Disturbance, DisturbanceName};
use crate::model::vehicle::Dynamics;
use crate::{Error, Result};
use std::path::PathBuf;

/// The settings of `optimal`.
#[derive(Debug, Clone)]
pub struct OptimalArgs {
    /// The field: the paper's problem in it, or with `model` the field replacing the model's.
    pub disturbance: Option<DisturbanceName>,
    /// The states CSV.
    pub initial_states: PathBuf,
    /// The JSON written.
    pub json: PathBuf,
    /// A model (and a moved copy of its forecast): its problem, and its closed-loop controls
    /// as a warm start.
    pub model: Option<ModelFile>,
    /// Show a progress bar.
    pub progress: bool,
    /// Only the land-aware grid search (a kinematic vehicle in a forecast).
    pub grid_search: bool,
    /// The target of a network conditioned on it (`--target`, with `model`).
    pub target: Option<crate::model::gridded::Position>,
}

/// Computes the optimum (or the grid search) and writes the JSON; returns the summary line.
pub fn optimal(args: &OptimalArgs, warn: Warn<'_>) -> Result<String> {
    let mut inputs = vec![("--initial-states", args.initial_states.as_path())];
    inputs.extend(args.model.as_ref().map(|m| ("--model", m.path.as_path())));
    refuse_overwriting_inputs(&[("--json", &args.json)], &inputs)?;
    // With a model, its problem in the field asked for; without, the paper's.
    let (protocol, policies) = match &args.model {
        Some(m) => {
            let m = load_model(m, args.disturbance, args.target, warn)?;
            (m.protocol, vec![m.policy])
        }
        None => {
            let field = args
                .disturbance
                .ok_or_else(|| Error::invalid("--disturbance", "is required without --model"))?;
            (
                Protocol::paper(Dynamics::new(Disturbance::preset(field))),
                vec![],
            )
        }
    };
    let states = protocol.read_initial_states(&args.initial_states)?;
    let t = std::time::Instant::now();
    let (text, summary) = if args.grid_search {
        if protocol.land().is_none() {
            return Err(Error::invalid(
                "--grid-search",
                "the search runs on a gridded forecast's land and water; the model's problem has no forecast land",
            ));
        }
        let arrivals = crate::control::grid_search::earliest_arrivals(&states, &protocol);
        let found: Vec<f64> = arrivals.iter().flatten().copied().collect();
        (
            serde_json::to_string(&serde_json::json!({ "grid_search": arrivals })),
            format!(
                "the grid search{} reaches from {}, mean earliest arrival {:.1} s",
                if protocol.dynamics.is_kinematic() {
                    String::new()
                } else {
                    format!(
                        " (the kinematic vehicle of the still-water speed, {} m/s)",
                        protocol.dynamics.still_water_speed()
                    )
                },
                found.len(),
                found.iter().sum::<f64>() / found.len().max(1) as f64
            ),
        )
    } else {
        let refs: Vec<&dyn Policy> = policies.iter().map(|p| p as &dyn Policy).collect();
        let settings = OptimiserSettings::default();
        let o = Optimum::from_states(&optimise(
            &states,
            &protocol,
            &refs,
            &settings,
            args.progress,
        ));
        (serde_json::to_string(&o), o.summary())
    };
    let text =
        text.map_err(|e| Error::invalid("--json", format!("cannot serialise the optimum: {e}")))?;
    write_atomic(&args.json, text.as_bytes())?;
    Ok(format!(
        "{} states in {:.1} s: {summary} -> {}",
        states.len(),
        t.elapsed().as_secs_f64(),
        args.json.display()
    ))
}
