//! `plan`: one closed-loop trajectory of a network from a start, as CSV.

use super::{ModelToRun, Warn, warn_outside};
use crate::Result;
use crate::control::plan::{Plan, plan as run_plan};
use crate::control::states::{check_start, parse_start};
use crate::fsutil::{refuse_overwriting_inputs, write_atomic};
use std::path::PathBuf;

/// The settings of `plan`.
#[derive(Debug, Clone)]
pub struct PlanArgs {
    /// The network and how to run it.
    pub run: ModelToRun,
    /// The start, `x,y,vx,vy` or `x,y`.
    pub from: String,
    /// The CSV written (else the trajectory is returned for printing).
    pub csv: Option<PathBuf>,
    /// Sail in this field instead of the forecast (the controller keeps the forecast).
    pub truth: Option<PathBuf>,
}

/// What `plan` shows: the trajectory's CSV when no file was asked for, and its summary.
#[derive(Debug, Clone)]
pub struct PlanOutput {
    /// The plan.
    pub plan: Plan,
    /// The summary line (naming the CSV written, if any).
    pub summary: String,
}

/// Plans from the start and writes the CSV if asked; returns the plan and its summary.
pub fn plan(args: &PlanArgs, warn: Warn<'_>) -> Result<PlanOutput> {
    let s0 = parse_start(&args.from)?;
    if let Some(c) = &args.csv {
        refuse_overwriting_inputs(&[("--csv", c)], &[("--model", &args.run.model)])?;
    }
    let m = args.run.load(warn)?;
    check_start(&s0, &m.protocol, &format!("--from `{}`", args.from))?;
    warn_outside(&[s0], m.config.as_ref(), "--from", warn);
    let (p, field) = match &args.truth {
        Some(t) => {
            let truth = crate::control::truth::Truth::for_protocol(t, &m.protocol, &[s0])?;
            let p = run_plan(&s0, &truth.protocol(&m.protocol), &m.policy);
            (p, format!("; sailed in the truth {}", t.display()))
        }
        None => (run_plan(&s0, &m.protocol, &m.policy), String::new()),
    };
    let summary = match &args.csv {
        Some(path) => {
            write_atomic(path, p.csv().as_bytes())?;
            format!("{}{field}; trajectory -> {}", p.summary(), path.display())
        }
        None => format!(
            "{}{field} (cost_so_far is the trapezoid running sum)",
            p.summary()
        ),
    };
    Ok(PlanOutput { plan: p, summary })
}
