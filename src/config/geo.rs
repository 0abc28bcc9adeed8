//! Positions given in longitude/latitude: `target = { lon = 4.685, lat = 60.698 }`, an
//! obstacle's `centre` and `vertices` likewise, a target region as `{ lon = [a, b], lat = [c,
//! d] }` (the smallest box of the plane that holds it), turned into the problem's metres through the
//! forecast's own map ([`crate::model::gridded::GeoMapping`]) before the file is read, on the
//! same line of the text (so every later error still names the line the user wrote).

use super::Config;
use crate::model::disturbance::Disturbance;
use crate::model::gridded::GeoMapping;
use crate::{Error, Result};
use serde::Deserialize;
use std::borrow::Cow;
use std::path::Path;
use toml::{Spanned, Value};

/// The positions of a mission file, with where they stand in its text (every key optional).
#[derive(Deserialize, Default)]
#[serde(default)]
struct Positions {
    problem: ProblemPositions,
    disturbance: Option<Value>,
}

/// `[problem]`'s positions.
#[derive(Deserialize, Default)]
#[serde(default)]
struct ProblemPositions {
    target: Option<Spanned<Value>>,
    target_region: Option<Spanned<Value>>,
    obstacles: Vec<ObstaclePositions>,
}

/// An obstacle's positions.
#[derive(Deserialize, Default)]
#[serde(default)]
struct ObstaclePositions {
    centre: Option<Spanned<Value>>,
    vertices: Vec<Spanned<Value>>,
}

/// The 1-based line of byte `at` in `text`.
fn line_of(text: &str, at: usize) -> usize {
    text[..at.min(text.len())].matches('\n').count() + 1
}

/// `(lon, lat)` of a `{ lon = .., lat = .. }` table, `None` for any other value (metres are
/// read as they are); a table with other keys is refused naming them.
fn lonlat(field: &str, v: &Value) -> std::result::Result<Option<[f64; 2]>, String> {
    let Value::Table(t) = v else {
        return Ok(None);
    };
    let number = |key: &str| match t.get(key) {
        Some(Value::Float(f)) => Ok(*f),
        Some(Value::Integer(i)) => Ok(*i as f64),
        Some(other) => Err(format!(
            "{field}.{key} must be a number of degrees, got {other}"
        )),
        None => Err(format!(
            "{field} must be [x, y] (m) or {{ lon = .., lat = .. }} (degrees): `{key}` is missing"
        )),
    };
    if let Some(k) = t.keys().find(|k| *k != "lon" && *k != "lat") {
        return Err(format!(
            "{field} has the key `{k}`: a position is [x, y] (m) or {{ lon = .., lat = .. }} (degrees)"
        ));
    }
    Ok(Some([number("lon")?, number("lat")?]))
}

/// The forecast's map for a file that gives positions in lon/lat: its `[disturbance]` (or the
/// base's), read from the file's folder.
fn forecast_map(base: &Config, file: &Positions, origin: &Path) -> Result<GeoMapping> {
    let mut d: Disturbance = match &file.disturbance {
        Some(v) => v
            .clone()
            .try_into()
            .map_err(|e: toml::de::Error| Error::config(origin, e))?,
        None => base.disturbance.clone(),
    };
    if !d.is_water_velocity() {
        return Err(Error::config(
            origin,
            "positions in longitude/latitude need a forecast ([disturbance] kind = \"gridded\") whose map projection turns them into metres; give them as [x, y] (m) for this field",
        ));
    }
    let folder = Some(origin)
        .filter(|p| p.is_file())
        .and_then(|p| p.parent())
        .unwrap_or(Path::new("."));
    d.load_data(folder, None)?;
    let grid = d
        .gridded()
        .expect("a gridded field holds its data once loaded");
    grid.geo().cloned().map_err(|e| Error::config(origin, e))
}

/// `text` with every position given as `{ lon, lat }` replaced, on its line, by `[x, y]` (m)
/// in the forecast's plane; unchanged (borrowed) when it gives none.
pub(super) fn positions_in_metres<'a>(
    base: &Config,
    text: &'a str,
    origin: &Path,
) -> Result<Cow<'a, str>> {
    if !text.contains("lon") {
        return Ok(Cow::Borrowed(text));
    }
    // A file that does not parse is refused by the reader that follows, with its line.
    let Ok(file) = toml::from_str::<Positions>(text) else {
        return Ok(Cow::Borrowed(text));
    };
    let mut found: Vec<(String, &Spanned<Value>)> = Vec::new();
    let p = &file.problem;
    found.extend(p.target.iter().map(|t| ("problem.target".to_string(), t)));
    for (i, o) in p.obstacles.iter().enumerate() {
        let name = format!("problem.obstacles[{i}]");
        found.extend(o.centre.iter().map(|c| (format!("{name}.centre"), c)));
        for (k, v) in o.vertices.iter().enumerate() {
            found.push((format!("{name}.vertices[{k}]"), v));
        }
    }
    let mut region = None;
    if let Some(r) = &p.target_region {
        let at = r.span();
        let here =
            |m: String| Error::config(origin, format!("line {}: {m}", line_of(text, at.start)));
        if let Some(b) = lonlat_box(r.get_ref()).map_err(here)? {
            if !text[at.clone()].starts_with('{') {
                return Err(here(
                    "write problem.target_region inline, `{ lon = [..], lat = [..] }`".into(),
                ));
            }
            region = Some((at, b));
        }
    }
    let mut geo: Vec<(std::ops::Range<usize>, String, [f64; 2])> = Vec::new();
    for (field, value) in found {
        let at = value.span();
        let here =
            |m: String| Error::config(origin, format!("line {}: {m}", line_of(text, at.start)));
        if let Some(p) = lonlat(&field, value.get_ref()).map_err(here)? {
            if !text[at.clone()].starts_with('{') {
                return Err(here(format!(
                    "write {field} inline, `{{ lon = {}, lat = {} }}`",
                    p[0], p[1]
                )));
            }
            geo.push((at, field, p));
        }
    }
    if geo.is_empty() && region.is_none() {
        return Ok(Cow::Borrowed(text));
    }
    let map = forecast_map(base, &file, origin)?;
    let mut edits: Vec<(std::ops::Range<usize>, String)> = Vec::new();
    for (at, field, [lon, lat]) in geo {
        let [x, y] = map.to_plane(lon, lat).map_err(|e| {
            Error::config(
                origin,
                format!("line {}: {field}: {e}", line_of(text, at.start)),
            )
        })?;
        edits.push((at, format!("[{x:?}, {y:?}]")));
    }
    if let Some((at, b)) = region {
        let table = b.in_plane(&map).map_err(|e| {
            Error::config(
                origin,
                format!(
                    "line {}: problem.target_region: {e}",
                    line_of(text, at.start)
                ),
            )
        })?;
        edits.push((at, table));
    }
    let mut out = text.to_string();
    edits.sort_by_key(|(at, _)| std::cmp::Reverse(at.start));
    for (at, with) in edits {
        out.replace_range(at, &with);
    }
    Ok(Cow::Owned(out))
}

/// A target region given as `{ lon = [a, b], lat = [c, d], ... }` (degrees), with its other
/// keys as written.
struct LonLatBox {
    lon: [f64; 2],
    lat: [f64; 2],
    rest: Vec<(String, Value)>,
}

/// The region's longitude/latitude box, `None` for one given in metres (`x`, `y`); a table
/// that mixes the two, or whose ranges are not two increasing numbers, is refused.
fn lonlat_box(v: &Value) -> std::result::Result<Option<LonLatBox>, String> {
    let Value::Table(t) = v else {
        return Ok(None);
    };
    let has = |k: &str| t.contains_key(k);
    if !has("lon") && !has("lat") {
        return Ok(None);
    }
    if has("x") || has("y") || !has("lon") || !has("lat") {
        return Err(
            "problem.target_region takes either x and y (m) or lon and lat (degrees), each a range [lo, hi]".into(),
        );
    }
    let range = |k: &str| -> std::result::Result<[f64; 2], String> {
        let bad = || format!("problem.target_region.{k} must be [lo, hi] in degrees with lo < hi");
        let Some(Value::Array(a)) = t.get(k) else {
            return Err(bad());
        };
        let n: Vec<f64> = a
            .iter()
            .map(|v| match v {
                Value::Float(f) => Some(*f),
                Value::Integer(i) => Some(*i as f64),
                _ => None,
            })
            .collect::<Option<_>>()
            .ok_or_else(bad)?;
        match n[..] {
            [lo, hi] if lo < hi => Ok([lo, hi]),
            _ => Err(bad()),
        }
    };
    Ok(Some(LonLatBox {
        lon: range("lon")?,
        lat: range("lat")?,
        rest: t
            .iter()
            .filter(|(k, _)| *k != "lon" && *k != "lat")
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect(),
    }))
}

impl LonLatBox {
    /// Points sampled along each edge of the box.
    const EDGE_POINTS: usize = 65;

    /// The region in the plane, as TOML: `{ x = [..], y = [..], ... }`, the smallest box that
    /// holds the longitude/latitude box's edges (each sampled at [`Self::EDGE_POINTS`] points:
    /// a parallel is a curve in the plane), then the other keys as written.
    fn in_plane(&self, map: &GeoMapping) -> Result<String> {
        let ([a, b], [c, d]) = (self.lon, self.lat);
        let n = Self::EDGE_POINTS;
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for k in 0..n {
            let f = k as f64 / (n - 1) as f64;
            let (lon, lat) = (a + f * (b - a), c + f * (d - c));
            for (x, y) in [(lon, c), (lon, d), (a, lat), (b, lat)] {
                let p = map.to_plane(x, y)?;
                for i in 0..2 {
                    lo[i] = lo[i].min(p[i]);
                    hi[i] = hi[i].max(p[i]);
                }
            }
        }
        let mut parts = vec![
            format!("x = [{:?}, {:?}]", lo[0], hi[0]),
            format!("y = [{:?}, {:?}]", lo[1], hi[1]),
        ];
        parts.extend(self.rest.iter().map(|(k, v)| format!("{k} = {v}")));
        Ok(format!("{{ {} }}", parts.join(", ")))
    }
}

#[cfg(test)]
mod tests;
