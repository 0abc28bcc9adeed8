//! `evaluate`: a network in closed loop against the baseline (Tables 1 and 2), optionally
//! with the optimum, written as JSON (and a per-state CSV).

use super::{ModelToRun, Warn, warn_outside};
use crate::control::evaluate::{evaluate as run_evaluation, per_state_csv};
use crate::control::optimal::add_optimum;
use crate::control::truth::{ScoredEvaluation, Truth, TruthResults, truth_results};
use crate::fsutil::{refuse_overwriting_inputs, write_atomic};
use crate::report::geojson::GeoFrame;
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
    /// Sail in this field instead of the forecast (the controller keeps the forecast).
    pub truth: Option<PathBuf>,
    /// Every trajectory (the DGM's and the baseline's) as one GeoJSON `FeatureCollection`.
    pub geojson: Option<PathBuf>,
}

/// The per-state CSV with the truth's columns: `scored_in` (the truth's file), then per route
/// `T_reach_forecast_<route>` and `collided_forecast_<route>`, then `T_reach_hindsight_grid`
/// (empty where the search finds no route).
fn with_truth_columns(csv: &str, t: &TruthResults) -> String {
    let file = t
        .scored_in
        .file
        .as_ref()
        .map(|f| f.display().to_string().replace(',', "_"))
        .unwrap_or_default();
    let mut out = String::new();
    for (i, line) in csv.lines().enumerate() {
        out.push_str(line);
        if i == 0 {
            out.push_str(",scored_in");
            for r in &t.forecast_routes {
                let name = serde_json::to_value(r.route)
                    .ok()
                    .and_then(|v| v.as_str().map(String::from))
                    .unwrap_or_default();
                out.push_str(&format!(
                    ",T_reach_forecast_{name},collided_forecast_{name}"
                ));
            }
            if t.hindsight_grid_search.is_some() {
                out.push_str(",T_reach_hindsight_grid");
            }
        } else {
            let k = i - 1;
            out.push_str(&format!(",{file}"));
            for r in &t.forecast_routes {
                out.push_str(&format!(",{},{}", r.reach_time[k], r.collided[k] as u8));
            }
            if let Some(h) = &t.hindsight_grid_search {
                out.push(',');
                if let Some(v) = h[k] {
                    out.push_str(&v.to_string());
                }
            }
        }
        out.push('\n');
    }
    out
}

/// The lines `evaluate` adds in a truth.
fn truth_summary(t: &TruthResults) -> String {
    let mut s = format!(
        "scored in the truth {} (the controller keeps its forecast)\n",
        t.scored_in
            .file
            .as_ref()
            .map(|f| f.display().to_string())
            .unwrap_or_default()
    );
    s.push_str(&t.findings().join("\n"));
    s
}

/// Evaluates and writes the files; returns the summary `evaluate` prints.
pub fn evaluate(args: &EvaluateArgs, warn: Warn<'_>) -> Result<String> {
    let mut outputs = vec![("--json", args.json.as_path())];
    outputs.extend(args.csv.as_deref().map(|c| ("--csv", c)));
    outputs.extend(args.geojson.as_deref().map(|c| ("--geojson", c)));
    let mut inputs = vec![
        ("--model", args.run.model.path.as_path()),
        ("--initial-states", args.initial_states.as_path()),
    ];
    inputs.extend(args.truth.as_deref().map(|t| ("--truth", t)));
    refuse_overwriting_inputs(&outputs, &inputs)?;
    let m = args.run.load(warn)?;
    let states = m.protocol.read_initial_states(&args.initial_states)?;
    let origin = args.initial_states.display().to_string();
    warn_outside(&states, m.config.as_ref(), &origin, warn);
    let (truth, scored) = Truth::scoring(args.truth.as_deref(), &m.protocol, &states)?;
    let frame = match &args.geojson {
        Some(_) => Some(GeoFrame::of(&m.protocol, "--geojson")?),
        None => None,
    };
    let run = run_evaluation(&states, &scored, &m.policy);
    if let (Some(f), Some(path)) = (&frame, &args.geojson) {
        let sets = [("dgm", &run.policy[..]), ("baseline", &run.baseline[..])];
        let text = f.evaluation(&scored, &sets, &scored.grid.nodes())?;
        write_atomic(path, text.as_bytes())?;
    }
    let ev = if args.optimal {
        add_optimum(&run, &states, &scored, &[], true).0
    } else {
        run.evaluation
    };
    let truth_results = truth
        .as_ref()
        .map(|t| truth_results(&states, &m.protocol, t, &m.policy, args.optimal, true));
    let file = ScoredEvaluation {
        evaluation: &ev,
        truth: truth_results.as_ref(),
    };
    let text = serde_json::to_string_pretty(&file)
        .map_err(|e| Error::invalid("--json", format!("cannot serialise the evaluation: {e}")))?;
    write_atomic(&args.json, text.as_bytes())?;
    if let Some(c) = &args.csv {
        let mut csv = per_state_csv(&states, &ev);
        if let Some(t) = &truth_results {
            csv = with_truth_columns(&csv, t);
        }
        write_atomic(c, csv.as_bytes())?;
    }
    let (mut summary, warnings) = ev.summary();
    if let Some(t) = &truth_results {
        summary.push_str(&truth_summary(t));
        summary.push('\n');
    }
    for w in warnings {
        warn(&w);
    }
    Ok(summary)
}
