//! `evaluate`: a network in closed loop against the baseline (Tables 1 and 2), optionally
//! with the optimum, written as JSON (and a per-state CSV).

use super::{ModelToRun, Warn, warn_outside};
use crate::control::evaluate::{evaluate as run_evaluation, per_state_csv};
use crate::control::optimal::add_optimum;
use crate::control::states_csv::read_initial_states_with_lines;
use crate::fsutil::{refuse_overwriting_inputs, write_atomic};
use crate::{Error, Result};
use std::path::PathBuf;

/// The settings of `evaluate`.
#[derive(Debug, Clone)]
pub struct EvaluateArgs {
    /// The network and how to run it.
    pub run: ModelToRun,
    /// The states CSV.
    pub initial_states: PathBuf,
    /// The JSON written.
    pub json: PathBuf,
    /// The per-state CSV written, if any.
    pub csv: Option<PathBuf>,
    /// Add the optimum and the gaps to it.
    pub optimal: bool,
}

/// Evaluates and writes the files; returns the summary `evaluate` prints.
pub fn evaluate(args: &EvaluateArgs, warn: Warn<'_>) -> Result<String> {
    let mut outputs = vec![("--json", args.json.as_path())];
    outputs.extend(args.csv.as_deref().map(|c| ("--csv", c)));
    let inputs = [
        ("--model", args.run.model.as_path()),
        ("--initial-states", args.initial_states.as_path()),
    ];
    refuse_overwriting_inputs(&outputs, &inputs)?;
    let m = args.run.load(warn)?;
    let (states, lines) = read_initial_states_with_lines(&args.initial_states)?;
    m.protocol
        .check_initial_states(&states, &lines, &args.initial_states)?;
    let origin = args.initial_states.display().to_string();
    warn_outside(&states, m.config.as_ref(), &origin, warn);
    let run = run_evaluation(&states, &m.protocol, &m.policy);
    let ev = if args.optimal {
        add_optimum(&run, &states, &m.protocol, &[], true).0
    } else {
        run.evaluation
    };
    let text = serde_json::to_string_pretty(&ev)
        .map_err(|e| Error::invalid("--json", format!("cannot serialise the evaluation: {e}")))?;
    write_atomic(&args.json, text.as_bytes())?;
    if let Some(c) = &args.csv {
        write_atomic(c, per_state_csv(&states, &ev).as_bytes())?;
    }
    let (summary, warnings) = ev.summary();
    for w in warnings {
        warn(&w);
    }
    Ok(summary)
}
