//! `map`: a GeoJSON file of routes (as `plan`, `evaluate` and `study` write them, or any
//! `LineString`s in longitude/latitude) drawn over a mission's forecast: its land, its current
//! at `t = 0`, the target disc, a graticule and a scale bar.

use crate::config::{Config, Overrides, Preset};
use crate::control::protocol::Protocol;
use crate::fsutil::refuse_overwriting_inputs;
use crate::model::disturbance::DisturbanceName;
use crate::report::geojson::read_routes;
use crate::report::plots::{Scene, TrajectorySet, trajectory_figure};
use crate::{Error, Result};
use plotters::style::RGBColor;
use std::path::PathBuf;

/// The settings of `map`.
#[derive(Debug, Clone)]
pub struct MapArgs {
    /// The GeoJSON read.
    pub geojson: PathBuf,
    /// The mission whose forecast and target the routes are drawn over.
    pub config: PathBuf,
    /// The figure written: `out.png` and `out.svg`.
    pub out: PathBuf,
}

/// The colour of a set of routes by its name: the study's colours for `dgm`, `baseline` and
/// `optimal`, dark red for any other.
fn colour(name: &str) -> RGBColor {
    match name {
        "baseline" => RGBColor(30, 60, 210),
        "optimal" => RGBColor(20, 150, 60),
        _ => RGBColor(210, 30, 30),
    }
}

/// Draws the figure; returns the summary line.
pub fn map(args: &MapArgs) -> Result<String> {
    let (png, svg) = (
        args.out.with_extension("png"),
        args.out.with_extension("svg"),
    );
    refuse_overwriting_inputs(
        &[("--out", &png), ("--out", &svg)],
        &[("--geojson", &args.geojson), ("--config", &args.config)],
    )?;
    let text = std::fs::read_to_string(&args.config).map_err(|e| Error::io(&args.config, e))?;
    let base = Config::preset(Preset::Quick, DisturbanceName::Swirl);
    let cfg = Config::assemble_text(&base, Some((&text, &args.config)), Overrides::default())?
        .into_inner();
    let protocol = Protocol::of(&cfg);
    let geo = protocol.map().ok_or_else(|| {
        Error::config(
            &args.config,
            "the mission's field has no map projection (a forecast with a CF grid_mapping): a GeoJSON cannot be placed on it",
        )
    })?;
    let json = std::fs::read_to_string(&args.geojson).map_err(|e| Error::io(&args.geojson, e))?;
    let (groups, points) = read_routes(&json, geo)?;
    let mut framed: Vec<_> = points.clone();
    framed.extend(
        groups
            .iter()
            .flat_map(|(_, t)| t.iter().flat_map(|t| t.states.clone())),
    );
    let scene = Scene::of(&protocol, &framed);
    let sets: Vec<TrajectorySet<'_>> = groups
        .iter()
        .map(|(name, t)| TrajectorySet {
            label: name.clone(),
            color: colour(name),
            trajectories: t,
            switches: Vec::new(),
        })
        .collect();
    let routes: usize = groups.iter().map(|(_, t)| t.len()).sum();
    let title = format!(
        "{} over the forecast",
        args.geojson
            .file_name()
            .map_or("routes".into(), |n| n.to_string_lossy().to_string())
    );
    let [png, svg] = trajectory_figure(&cfg.disturbance, &sets, &scene, &title, &args.out)?;
    Ok(format!(
        "{routes} route(s) of {} -> {}, {}",
        args.geojson.display(),
        png.display(),
        svg.display()
    ))
}
