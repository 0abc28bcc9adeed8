//! `plan`: one closed-loop trajectory of a network from a start, as CSV.

use super::{ModelToRun, Warn, warn_outside};
use crate::Result;
use crate::control::plan::{Plan, plan as run_plan};
use crate::control::states::{check_start, parse_start};
use crate::fsutil::{refuse_overwriting_inputs, write_atomic};
use crate::report::geojson::{GeoFrame, collection, route_end};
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
    /// The route as GeoJSON (longitude/latitude: the start, the target disc, the route up to
    /// arrival with its times).
    pub geojson: Option<PathBuf>,
    /// Waypoints as CSV, every `every` seconds along the route.
    pub waypoints: Option<PathBuf>,
    /// Seconds between waypoints.
    pub every: f64,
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
    let mut outputs: Vec<(&str, &std::path::Path)> = Vec::new();
    outputs.extend(args.csv.as_deref().map(|c| ("--csv", c)));
    outputs.extend(args.geojson.as_deref().map(|c| ("--geojson", c)));
    outputs.extend(args.waypoints.as_deref().map(|c| ("--waypoints", c)));
    refuse_overwriting_inputs(&outputs, &[("--model", &args.run.model.path)])?;
    // A start in metres is checked before the model is read; one in lon/lat needs its map.
    let metres = match args.from.contains('=') {
        false => Some(parse_start(&args.from, None)?),
        true => None,
    };
    let m = args.run.load(warn)?;
    let s0 = match metres {
        Some(s) => s,
        None => parse_start(&args.from, m.protocol.map())?,
    };
    let frame = match (&args.geojson, &args.waypoints) {
        (None, None) => None,
        (g, _) => Some(GeoFrame::of(
            &m.protocol,
            if g.is_some() {
                "--geojson"
            } else {
                "--waypoints"
            },
        )?),
    };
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
    let mut written = String::new();
    if let Some(f) = &frame {
        let (end, _) = route_end(&p.trajectory, &m.protocol);
        let (route, times) = (&p.trajectory.states[..=end], &p.times[..=end]);
        if let Some(path) = &args.geojson {
            let features = vec![
                f.point([s0[0], s0[1]], serde_json::json!({"name": "start"}))?,
                f.target(m.protocol.target, m.protocol.radius)?,
                f.route(
                    route,
                    times,
                    serde_json::json!({"name": "route", "reach_time_s": p.reach_time, "aground": p.trajectory.collision.is_some()}),
                )?,
            ];
            write_atomic(path, collection(features).as_bytes())?;
            written.push_str(&format!("; GeoJSON -> {}", path.display()));
        }
        if let Some(path) = &args.waypoints {
            write_atomic(path, f.waypoints(route, times, args.every)?.as_bytes())?;
            written.push_str(&format!("; waypoints -> {}", path.display()));
        }
    }
    let field = field + &written;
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
