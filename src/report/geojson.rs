//! Routes a pilot can load: GeoJSON (RFC 7946: a `FeatureCollection` in longitude/latitude,
//! WGS 84 order `[lon, lat]`, exterior rings counter-clockwise) and waypoint CSVs, from
//! trajectories in the problem's plane through the forecast's map
//! ([`crate::model::gridded::GeoMapping`]).

use crate::control::protocol::Protocol;
use crate::control::simulate::Trajectory;
use crate::model::gridded::GeoMapping;
use crate::model::gridded::time::{format_instant, parse_instant};
use crate::model::vehicle::State;
use crate::{Error, Result};
use serde_json::{Value, json};

/// Where a problem's plane lies on the Earth and when its `t = 0` is.
#[derive(Debug, Clone)]
pub struct GeoFrame {
    /// The forecast's map.
    pub map: GeoMapping,
    /// `t = 0` in seconds since 1970-01-01T00:00:00Z (the forecast's `start_time`).
    pub start: Option<f64>,
}

impl GeoFrame {
    /// The frame of `protocol`'s forecast; refused, naming `option`, for a problem without a
    /// map (the paper's fields, a forecast file without a CF `grid_mapping`).
    pub fn of(protocol: &Protocol, option: &str) -> Result<GeoFrame> {
        let d = &protocol.dynamics.disturbance;
        let grid = d.gridded().ok_or_else(|| {
            Error::invalid(
                option,
                "longitude/latitude output needs a model trained in a forecast (the paper's fields have no place on the Earth)",
            )
        })?;
        let map = grid
            .geo()
            .map_err(|e| Error::invalid(option, e.to_string()))?;
        Ok(GeoFrame {
            map: map.clone(),
            start: d.start_time().and_then(|s| parse_instant(s).ok()),
        })
    }

    /// `[lon, lat]` of the plane's point `p`, to 1e-7 degrees (about 1 cm).
    fn position(&self, p: [f64; 2]) -> Result<Value> {
        let [lon, lat] = self.map.to_lonlat(p[0], p[1])?;
        let round = |v: f64| (v * 1e7).round() / 1e7;
        Ok(json!([round(lon), round(lat)]))
    }

    /// The ISO 8601 instant of time `t` (s after `t = 0`), if the start is known.
    fn instant(&self, t: f64) -> Option<String> {
        self.start.map(|s| format_instant(s + t))
    }

    /// A `LineString` through `states` at `times`, with the times as the properties
    /// `times` (s after `t = 0`) and, when the start is known, `coordTimes` (ISO 8601).
    pub fn route(&self, states: &[State], times: &[f64], mut properties: Value) -> Result<Value> {
        let coordinates = states
            .iter()
            .map(|s| self.position([s[0], s[1]]))
            .collect::<Result<Vec<_>>>()?;
        properties["times"] = json!(times);
        if self.start.is_some() {
            let iso: Vec<Option<String>> = times.iter().map(|&t| self.instant(t)).collect();
            properties["coordTimes"] = json!(iso);
        }
        Ok(feature(
            json!({"type": "LineString", "coordinates": coordinates}),
            properties,
        ))
    }

    /// The target disc (radius `radius` m about `target`) as a 72-sided `Polygon`.
    pub fn target(&self, target: [f64; 2], radius: f64) -> Result<Value> {
        let ring = (0..=72)
            .map(|k| {
                let a = std::f64::consts::TAU * (k % 72) as f64 / 72.0;
                self.position([target[0] + radius * a.cos(), target[1] + radius * a.sin()])
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(feature(
            json!({"type": "Polygon", "coordinates": [ring]}),
            json!({"name": "target", "radius_m": radius}),
        ))
    }

    /// A `Point` at `p` with `properties`.
    pub fn point(&self, p: [f64; 2], properties: Value) -> Result<Value> {
        Ok(feature(
            json!({"type": "Point", "coordinates": self.position(p)?}),
            properties,
        ))
    }

    /// Waypoints every `every` seconds along the route `states` at `times` (and its last
    /// point), as CSV: `time_s` (after `t = 0`), `time` (ISO 8601, when the start is known),
    /// `lon`, `lat` (degrees), `heading_deg` (the initial great-circle bearing to the next
    /// waypoint, clockwise from true north; empty at the last) and `distance_to_go_m` (along
    /// the route to its end, in the forecast's plane).
    pub fn waypoints(&self, states: &[State], times: &[f64], every: f64) -> Result<String> {
        if !(every.is_finite() && every > 0.0) {
            return Err(Error::invalid(
                "--every",
                format!("must be a time > 0 s, got {}", crate::error::Num(every)),
            ));
        }
        let n = states.len();
        let mut picks = vec![0];
        let mut next = times[0] + every;
        for k in 1..n {
            if times[k] >= next - 1e-9 {
                picks.push(k);
                while next <= times[k] + 1e-9 {
                    next += every;
                }
            }
        }
        if picks.last() != Some(&(n - 1)) {
            picks.push(n - 1);
        }
        let mut to_go = vec![0.0; n];
        for k in (0..n - 1).rev() {
            let (a, b) = (states[k], states[k + 1]);
            to_go[k] = to_go[k + 1] + (b[0] - a[0]).hypot(b[1] - a[1]);
        }
        let lonlat: Vec<[f64; 2]> = picks
            .iter()
            .map(|&k| self.map.to_lonlat(states[k][0], states[k][1]))
            .collect::<Result<_>>()?;
        let mut out = String::from("time_s,time,lon,lat,heading_deg,distance_to_go_m\n");
        for (w, &k) in picks.iter().enumerate() {
            let heading = lonlat
                .get(w + 1)
                .map_or(String::new(), |b| format!("{:.1}", bearing(lonlat[w], *b)));
            out.push_str(&format!(
                "{:.1},{},{:.7},{:.7},{heading},{:.1}\n",
                times[k],
                self.instant(times[k]).unwrap_or_default(),
                lonlat[w][0],
                lonlat[w][1],
                to_go[k]
            ));
        }
        Ok(out)
    }

    /// Every trajectory of an evaluation as one `FeatureCollection`: the target disc, then per
    /// start its `Point` and, for each named set (`("dgm", trajectories)`, ...), its route up to
    /// arrival or grounding with the properties `start`, `controller`, `reach_time_s` (`null`:
    /// not reached) and `aground`.
    pub fn evaluation(
        &self,
        protocol: &Protocol,
        sets: &[(&str, &[Trajectory])],
        times: &[f64],
    ) -> Result<String> {
        let mut features = vec![self.target(protocol.target, protocol.radius)?];
        let starts = sets.first().map_or(0, |(_, t)| t.len());
        for i in 0..starts {
            let s = sets[0].1[i].states[0];
            features.push(self.point([s[0], s[1]], json!({"name": "start", "start": i}))?);
            for (name, trajectories) in sets {
                let tr = &trajectories[i];
                let end = route_end(tr, protocol);
                let reach = (end.1).then(|| times[end.0]);
                features.push(self.route(
                    &tr.states[..=end.0],
                    &times[..=end.0],
                    json!({"start": i, "controller": name, "reach_time_s": reach, "aground": tr.collision.is_some()}),
                )?);
            }
        }
        Ok(collection(features))
    }
}

impl GeoFrame {
    /// The DGM's waypoints of every start ([`GeoFrame::waypoints`] every `every` seconds up to
    /// arrival or grounding) as one CSV with a leading column `start` (its row in the states
    /// file, from 0).
    pub fn all_waypoints(
        &self,
        protocol: &Protocol,
        trajectories: &[Trajectory],
        times: &[f64],
        every: f64,
    ) -> Result<String> {
        let mut out = String::from("start,time_s,time,lon,lat,heading_deg,distance_to_go_m\n");
        for (i, tr) in trajectories.iter().enumerate() {
            let (end, _) = route_end(tr, protocol);
            let csv = self.waypoints(&tr.states[..=end], &times[..=end], every)?;
            for line in csv.lines().skip(1) {
                out.push_str(&format!("{i},{line}\n"));
            }
        }
        Ok(out)
    }
}

/// The routes of a GeoJSON `FeatureCollection` in the plane of `map`: each `LineString`
/// feature's positions as a trajectory (at rest: positions only), grouped by its `controller`
/// property (else `name`, else `route`) in the order first seen; the `Point` features'
/// positions beside them. Errors name the feature and what is wrong.
pub fn read_routes(text: &str, map: &GeoMapping) -> Result<(RouteGroups, Vec<State>)> {
    let bad = |m: String| Error::invalid("--geojson", m);
    let v: Value = serde_json::from_str(text).map_err(|e| bad(format!("not JSON: {e}")))?;
    let features = v["features"]
        .as_array()
        .ok_or_else(|| bad("not a FeatureCollection (no `features` array)".into()))?;
    let mut groups: RouteGroups = Vec::new();
    let mut points = Vec::new();
    let position = |i: usize, p: &Value| -> Result<State> {
        let (Some(lon), Some(lat)) = (p[0].as_f64(), p[1].as_f64()) else {
            return Err(bad(format!(
                "feature {i}: a position is not [lon, lat]: {p}"
            )));
        };
        let [x, y] = map.to_plane(lon, lat)?;
        Ok([x, y, 0.0, 0.0])
    };
    for (i, f) in features.iter().enumerate() {
        let g = &f["geometry"];
        match g["type"].as_str() {
            Some("LineString") => {
                let states = g["coordinates"]
                    .as_array()
                    .ok_or_else(|| bad(format!("feature {i}: a LineString without coordinates")))?
                    .iter()
                    .map(|p| position(i, p))
                    .collect::<Result<Vec<_>>>()?;
                let p = &f["properties"];
                let name = p["controller"]
                    .as_str()
                    .or(p["name"].as_str())
                    .unwrap_or("route")
                    .to_string();
                let tr = Trajectory {
                    controls: vec![0.0; states.len().saturating_sub(1)],
                    states,
                    collision: None,
                };
                match groups.iter_mut().find(|(n, _)| *n == name) {
                    Some((_, set)) => set.push(tr),
                    None => groups.push((name, vec![tr])),
                }
            }
            Some("Point") => points.push(position(i, &g["coordinates"])?),
            _ => {}
        }
    }
    if groups.is_empty() {
        return Err(bad("holds no LineString (no route to draw)".into()));
    }
    Ok((groups, points))
}

/// Routes by name, in the order first seen.
pub type RouteGroups = Vec<(String, Vec<Trajectory>)>;

/// The index of a trajectory's last point worth drawing: the first state in the target disc
/// (and `true`), else the point of contact with an obstacle, else the last state.
pub fn route_end(tr: &Trajectory, protocol: &Protocol) -> (usize, bool) {
    let reach = protocol.minimum_time();
    if let Some(k) = tr.states.iter().position(|s| reach.reached(s)) {
        return (k, true);
    }
    (tr.contact_index().unwrap_or(tr.states.len() - 1), false)
}

/// The initial great-circle bearing (degrees clockwise from north, in `[0, 360)`) from `a` to
/// `b` (`[lon, lat]`, degrees): `atan2(sin dl cos p2, cos p1 sin p2 - sin p1 cos p2 cos dl)`.
pub fn bearing(a: [f64; 2], b: [f64; 2]) -> f64 {
    let (p1, p2) = (a[1].to_radians(), b[1].to_radians());
    let dl = (b[0] - a[0]).to_radians();
    let y = dl.sin() * p2.cos();
    let x = p1.cos() * p2.sin() - p1.sin() * p2.cos() * dl.cos();
    y.atan2(x).to_degrees().rem_euclid(360.0)
}

fn feature(geometry: Value, properties: Value) -> Value {
    json!({"type": "Feature", "geometry": geometry, "properties": properties})
}

/// `features` as a GeoJSON `FeatureCollection`, pretty-printed.
pub fn collection(features: Vec<Value>) -> String {
    let fc = json!({"type": "FeatureCollection", "features": features});
    serde_json::to_string_pretty(&fc).expect("JSON values serialise")
}

#[cfg(test)]
mod tests;
