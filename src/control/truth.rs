//! Sailing in the truth: a controller keeps the forecast it was trained on (its network, its
//! guard's held paths), while the vehicle, its collisions and its arrival are simulated in
//! another field, the truth (a hindcast, an analysis, or a forecast made wrong on purpose by
//! `perturb`), with the truth's land. The baseline and the optimum are then computed in the
//! truth as well: the optimum knows the truth (the hindsight bound).

use crate::control::protocol::Protocol;
use crate::model::disturbance::{Disturbance, LoadedCurrent};
use crate::model::gridded::land::LandMap;
use crate::model::gridded::{Projection, read};
use crate::model::obstacle::Obstacle;
use crate::model::vehicle::State;
use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The field an evaluation was scored in, as its JSON names it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScoredIn {
    /// `"forecast"` (the controller's own field) or `"truth"`.
    pub field: String,
    /// The truth's file (`None` for the forecast).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<PathBuf>,
    /// The checksum of the truth's decoded grid.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checksum: Option<String>,
}

/// A truth read for a forecast model.
#[derive(Debug, Clone)]
pub struct Truth {
    /// The file.
    pub path: PathBuf,
    /// The truth as a field (read, with its land).
    pub disturbance: Disturbance,
}

impl Truth {
    /// Reads `path` as the truth of the forecast field `forecast`: the same start time,
    /// variable names and depth level, on the truth's own grid and times, a longitude/latitude
    /// grid projected about the forecast's origin (so both share one plane). Refused: a model
    /// not trained in a forecast, a truth whose coordinates are of another kind than the
    /// forecast's, and one that does not cover `[0, horizon]` or the box `xr` x `yr`.
    pub fn read(
        path: &Path,
        forecast: &Disturbance,
        horizon: f64,
        xr: [f64; 2],
        yr: [f64; 2],
    ) -> Result<Truth> {
        let Some(grid) = forecast.gridded() else {
            return Err(Error::invalid(
                "--truth",
                "the model was not trained in a forecast file: a truth replaces a forecast (train with [disturbance] kind = \"gridded\")",
            ));
        };
        let origin = match grid.projection {
            Projection::Equirectangular { lon0, lat0 } => Some([lon0, lat0]),
            Projection::Projected { .. } => None,
        };
        let options = forecast
            .read_options(origin)
            .expect("a field with gridded data is a gridded field");
        let truth = read(path, &options)?;
        let same_kind = matches!(
            (&grid.projection, &truth.projection),
            (Projection::Projected { .. }, Projection::Projected { .. })
                | (
                    Projection::Equirectangular { .. },
                    Projection::Equirectangular { .. }
                )
        );
        if !same_kind {
            return Err(Error::Forecast {
                path: path.to_path_buf(),
                message: format!(
                    "its coordinates are {:?} but the forecast's are {:?}: a truth must be on projected x/y when the forecast is, on longitude/latitude when it is",
                    truth.projection, grid.projection
                ),
            });
        }
        truth.check_covers_horizon(horizon, path)?;
        truth.check_covers_box(xr, yr, path)?;
        let land = LandMap::of(&truth).map(Arc::new);
        let mut disturbance = forecast
            .with_file(path)
            .expect("a field with gridded data is a gridded field");
        if let Disturbance::Gridded { checksum, data, .. } = &mut disturbance {
            *checksum = Some(truth.checksum.clone());
            *data = LoadedCurrent(Some(Arc::new(truth)), land);
        }
        Ok(Truth {
            path: path.to_path_buf(),
            disturbance,
        })
    }

    /// The truth in `path`, if one is given ([`Truth::for_protocol`]), and the protocol that
    /// scores: the truth's ([`Truth::protocol`]) or, without one, `protocol` itself.
    pub fn scoring(
        path: Option<&Path>,
        protocol: &Protocol,
        starts: &[State],
    ) -> Result<(Option<Truth>, Protocol)> {
        match path {
            Some(p) => {
                let truth = Truth::for_protocol(p, protocol, starts)?;
                let scored = truth.protocol(protocol);
                Ok((Some(truth), scored))
            }
            None => Ok((None, protocol.clone())),
        }
    }

    /// [`Truth::read`] for the forecast problem `protocol` (its field and horizon), refusing a
    /// truth that does not cover the box around `starts` and its target.
    pub fn for_protocol(path: &Path, protocol: &Protocol, starts: &[State]) -> Result<Truth> {
        let target = protocol.target;
        let (mut xr, mut yr) = ([target[0]; 2], [target[1]; 2]);
        for s in starts {
            xr = [xr[0].min(s[0]), xr[1].max(s[0])];
            yr = [yr[0].min(s[1]), yr[1].max(s[1])];
        }
        Truth::read(
            path,
            &protocol.dynamics.disturbance,
            protocol.grid.horizon,
            xr,
            yr,
        )
    }

    /// What the JSON names as the field that scored.
    pub fn scored_in(&self) -> ScoredIn {
        ScoredIn {
            field: "truth".into(),
            file: Some(self.path.clone()),
            checksum: self.disturbance.gridded().map(|g| g.checksum.clone()),
        }
    }

    /// `protocol` (the forecast's) with the vehicle in the truth: the truth's current, and its
    /// land in place of the forecast's among the obstacles (the problem's own obstacles kept).
    pub fn protocol(&self, protocol: &Protocol) -> Protocol {
        let mut p = protocol.clone();
        p.dynamics.disturbance = self.disturbance.clone();
        p.obstacles.retain(|o| !matches!(o, Obstacle::Land { .. }));
        p.obstacles.extend(self.disturbance.land());
        p
    }
}

/// Open-loop control sequences (one per start, on the forecast protocol's grid) sailed in
/// `truth` (a protocol from [`Truth::protocol`]): per start, the reach time as
/// [`Protocol::score`] scores it, and whether the vehicle ran aground before arriving.
pub fn sail_open_loop(
    initial: &[State],
    controls: &[Vec<f64>],
    truth: &Protocol,
) -> Vec<(f64, bool)> {
    initial
        .iter()
        .zip(controls)
        .map(|(s, u)| {
            let t = truth.open_loop(s, u);
            let (reach, _, aground) = arrival(&t, truth);
            (reach, aground)
        })
        .collect()
}

/// A trajectory's reach time as [`Protocol::score`] scores it, whether it arrived, and whether
/// it ran aground before arriving (a route sailed on past the target may touch land later).
pub fn arrival(t: &crate::control::simulate::Trajectory, protocol: &Protocol) -> (f64, bool, bool) {
    let arrived = t.states[1..]
        .iter()
        .position(|s| crate::model::vehicle::distance_to(s, protocol.target) < protocol.radius);
    let aground = match (t.collision, arrived) {
        (Some(c), Some(a)) => c < a,
        (Some(_), None) => true,
        (None, _) => false,
    };
    (protocol.score(t).1, arrived.is_some() && !aground, aground)
}

/// Where the open-loop route sailed in the truth came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RouteSource {
    /// The direct optimiser's surrogate-optimal controls in the forecast (`--optimal`).
    Optimum,
    /// The land-aware grid search's route in the forecast, followed by its track headings
    /// (a kinematic vehicle among a forecast's land; [`crate::control::grid_search`]).
    GridSearch,
}

/// The forecast's own route, planned in the forecast and sailed open loop in the truth: what
/// an operator without feedback would get.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OpenLoopRoute {
    /// Where the route came from.
    pub route: RouteSource,
    /// Per start: its reach time in the truth (s; the cap when it never arrives).
    pub reach_time: Vec<f64>,
    /// Per start: whether it ran aground (or into an obstacle) in the truth before arriving.
    pub collided: Vec<bool>,
    /// The mean of `reach_time`.
    pub mean_reach_time: f64,
    /// How many ran aground.
    pub collisions: usize,
}

impl OpenLoopRoute {
    /// The route's results from [`sail_open_loop`]'s.
    pub fn new(route: RouteSource, sailed: &[(f64, bool)]) -> Self {
        let reach_time: Vec<f64> = sailed.iter().map(|s| s.0).collect();
        let collided: Vec<bool> = sailed.iter().map(|s| s.1).collect();
        OpenLoopRoute {
            route,
            mean_reach_time: reach_time.iter().sum::<f64>() / reach_time.len().max(1) as f64,
            collisions: collided.iter().filter(|&&c| c).count(),
            reach_time,
            collided,
        }
    }
}

/// What an evaluation in the truth adds to the JSON beside the scores (which are the truth's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthResults {
    /// The field that scored.
    pub scored_in: ScoredIn,
    /// The forecast's routes sailed open loop in the truth.
    pub forecast_routes: Vec<OpenLoopRoute>,
    /// A kinematic vehicle among land: the grid search's earliest arrival per start in the
    /// truth (the hindsight bound of the search; `None` where it finds no route).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hindsight_grid_search: Option<Vec<Option<f64>>>,
}

impl TruthResults {
    /// One sentence per route sailed open loop in the truth and for the hindsight grid search
    /// (what `evaluate` prints and the study report lists).
    pub fn findings(&self) -> Vec<String> {
        let mut lines: Vec<String> = self
            .forecast_routes
            .iter()
            .map(|r| {
                format!(
                    "The forecast's own route ({:?}) sailed open loop in the truth: mean reach time {:.1} s, aground before arriving from {} of {} starts.",
                    r.route,
                    r.mean_reach_time,
                    r.collisions,
                    r.reach_time.len()
                )
            })
            .collect();
        if let Some(h) = &self.hindsight_grid_search {
            let found: Vec<f64> = h.iter().flatten().copied().collect();
            lines.push(format!(
                "The hindsight grid search (the truth known): {} of {} reached, mean earliest arrival {:.1} s.",
                found.len(),
                h.len(),
                found.iter().sum::<f64>() / found.len().max(1) as f64
            ));
        }
        lines
    }
}

/// A kinematic vehicle among a forecast's land: the grid search's route in the `forecast`
/// protocol from each start, followed by its track headings (in the forecast), sailed open loop
/// in `truth`; `None` for other problems. Starts without a route head straight for the target.
pub fn grid_search_route_in_truth(
    initial: &[State],
    forecast: &Protocol,
    truth: &Protocol,
) -> Option<OpenLoopRoute> {
    use crate::control::grid_search::{kinematic_route, route_controls};
    use rayon::prelude::*;
    if !forecast.dynamics.is_kinematic() || forecast.land().is_none() {
        return None;
    }
    let controls: Vec<Vec<f64>> = initial
        .par_iter()
        .map(|s| match kinematic_route(s, forecast) {
            Some(r) => route_controls(s, &r, forecast),
            None => vec![forecast.baseline().control(s); forecast.grid.steps],
        })
        .collect();
    Some(OpenLoopRoute::new(
        RouteSource::GridSearch,
        &sail_open_loop(initial, &controls, truth),
    ))
}

/// What an evaluation in `truth` adds beside the scores: the field that scored, the forecast's
/// own routes sailed open loop there (the grid search's for a kinematic vehicle among land;
/// with `optimal`, the direct optimiser's surrogate-optimal controls in the forecast, warm-started
/// from `policy`), and for a kinematic vehicle among land the hindsight grid search.
pub fn truth_results(
    initial: &[State],
    forecast: &Protocol,
    truth: &Truth,
    policy: &dyn crate::control::policy::Policy,
    optimal: bool,
    progress: bool,
) -> TruthResults {
    let sailed = truth.protocol(forecast);
    let mut routes: Vec<OpenLoopRoute> = grid_search_route_in_truth(initial, forecast, &sailed)
        .into_iter()
        .collect();
    if optimal {
        let controls: Vec<Vec<f64>> = crate::control::optimal::optimise(
            initial,
            forecast,
            &[policy],
            &Default::default(),
            progress,
        )
        .into_iter()
        .map(|o| o.surrogate_controls)
        .collect();
        routes.push(OpenLoopRoute::new(
            RouteSource::Optimum,
            &sail_open_loop(initial, &controls, &sailed),
        ));
    }
    TruthResults {
        scored_in: truth.scored_in(),
        forecast_routes: routes,
        hindsight_grid_search: (forecast.dynamics.is_kinematic() && sailed.land().is_some())
            .then(|| crate::control::grid_search::earliest_arrivals(initial, &sailed)),
    }
}

/// An evaluation's JSON (`evaluate --json`, a study's `results.json`): the scores, and in a
/// truth what scored and the forecast's routes sailed open loop there.
#[derive(Debug, Serialize)]
pub struct ScoredEvaluation<'a> {
    /// The scores (those of the truth when there is one).
    #[serde(flatten)]
    pub evaluation: &'a crate::control::score::Evaluation,
    /// In a truth: [`truth_results`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub truth: Option<&'a TruthResults>,
}

#[cfg(test)]
mod tests;
