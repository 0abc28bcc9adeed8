//! Gridded, time-varying water velocity from a CF-NetCDF forecast (Copernicus Marine, HYCOM,
//! ROMS models such as NorKyst-800): the water velocity `w(x, y, t)` on a rectilinear grid in
//! the problem's plane (metres, east and north or the file's projected axes), linear in time
//! and bilinear in space, with its derivatives, and the file's land cells.
//!
//! Reading ([`read`]) finds the velocity by CF `standard_name`
//! (`x_/y_sea_water_velocity`, `eastward_/northward_sea_water_velocity`), then by the common
//! names `uo/vo`, `water_u/water_v`, `u/v` (or takes the names given); applies `_FillValue`,
//! `missing_value`, `valid_*`, `scale_factor` and `add_offset` (the `netcdf-reader` crate, pure
//! Rust, NetCDF-3 and NetCDF-4); turns CF time units into seconds since the mission's
//! `start_time`; takes projected `x/y` coordinates in m or km as they are, and
//! longitude/latitude grids into local metres by the equirectangular projection about the
//! grid's centre ([`Projection::Equirectangular`]).

pub mod land;
pub mod time;

use crate::{Error, Result};
use netcdf_reader::{NcAttrValue, NcFile, NcVariable};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The mean Earth radius (IUGG, m) of the equirectangular projection.
pub const EARTH_RADIUS: f64 = 6_371_008.8;

/// How the file's horizontal coordinates became the problem's metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Projection {
    /// Projected coordinates (`projection_x/y_coordinate`), multiplied by `unit` (1 for m,
    /// 1000 for km).
    Projected {
        /// Metres per coordinate unit.
        unit: f64,
    },
    /// Longitude/latitude (degrees) to local metres:
    /// `x = R cos(lat0) (lon - lon0) pi / 180`, `y = R (lat - lat0) pi / 180` with
    /// `R` = [`EARTH_RADIUS`] and `(lon0, lat0)` the grid's centre; longitudes in either
    /// convention (-180..180 or 0..360), taken relative to `lon0`. Lengths are true on the
    /// centre's parallel and along meridians; east-west lengths at latitude `lat` are off by
    /// the factor `cos(lat) / cos(lat0)` (0.6% over 0.4 degrees at 60 N).
    Equirectangular {
        /// Longitude of the origin (degrees east, as the file writes it).
        lon0: f64,
        /// Latitude of the origin (degrees north).
        lat0: f64,
    },
}

/// What to read from a forecast file.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ReadOptions {
    /// `[u, v]` variable names; `None`: found by standard name, then common names.
    pub variables: Option<[String; 2]>,
    /// Depth level; `None`: the surface (the level with the smallest |depth|, or the first).
    pub depth_index: Option<usize>,
    /// The instant of `t = 0` (ISO 8601, e.g. `2015-11-16T06:00:00Z`).
    pub start_time: String,
}

/// Water velocity on a grid, in the problem's units: `u, v` (m/s) at node `(k, j, i)` of
/// times `times[k]` (s after the start time), `y[j]`, `x[i]` (m), row-major; land nodes hold
/// 0 and are flagged in `land`.
#[derive(Debug, Clone, PartialEq)]
pub struct GriddedCurrent {
    /// Node x coordinates (m), increasing.
    pub x: Vec<f64>,
    /// Node y coordinates (m), increasing.
    pub y: Vec<f64>,
    /// Node times (s after `start_time`), increasing.
    pub times: Vec<f64>,
    /// East (x) component at `(k * ny + j) * nx + i`.
    pub u: Vec<f32>,
    /// North (y) component, same layout.
    pub v: Vec<f32>,
    /// Land at `j * nx + i`.
    pub land: Vec<bool>,
    /// How the coordinates became metres.
    pub projection: Projection,
    /// The variables read, `[u, v]`.
    pub variables: [String; 2],
    /// The depth level read (`None`: the file has no depth dimension).
    pub depth_index: Option<usize>,
    /// FNV-1a 64-bit hash of the decoded grid (coordinates, times, velocities, land), in hex:
    /// the same data gives the same checksum whatever its file's name or format.
    pub checksum: String,
}

/// The velocity of a [`GriddedCurrent`] at one point and its derivatives.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CurrentSample {
    /// `w = (u, v)` (m/s).
    pub w: [f64; 2],
    /// `dw/dx` (1/s).
    pub dx: [f64; 2],
    /// `dw/dy` (1/s).
    pub dy: [f64; 2],
    /// `dw/dt` (m/s^2).
    pub dt: [f64; 2],
}

/// The interval `[a[i], a[i + 1]]` holding `v` (clamped to the ends) and the weight of
/// `a[i + 1]`; uniform grids are found by division, others by bisection. `d` is `1 / (a[i + 1]
/// - a[i])` inside and 0 outside (the field is held constant beyond the grid).
pub(crate) fn locate(a: &[f64], v: f64) -> (usize, f64, f64) {
    let n = a.len();
    if n == 1 {
        return (0, 0.0, 0.0);
    }
    if v <= a[0] {
        return (0, 0.0, 0.0);
    }
    if v >= a[n - 1] {
        return (n - 2, 1.0, 0.0);
    }
    let step = (a[n - 1] - a[0]) / (n - 1) as f64;
    let mut i = (((v - a[0]) / step) as usize).min(n - 2);
    if !(a[i] <= v && v <= a[i + 1]) {
        i = a.partition_point(|&q| q <= v).saturating_sub(1).min(n - 2);
    }
    let h = a[i + 1] - a[i];
    (i, (v - a[i]) / h, 1.0 / h)
}

/// The index of the node of the increasing axis `a` nearest to `v` (the lower one at a tie;
/// beyond the axis, its end): the nearest-cell rule of land.
pub(crate) fn nearest_node(a: &[f64], v: f64) -> usize {
    let (i, w, _) = locate(a, v);
    if w > 0.5 { (i + 1).min(a.len() - 1) } else { i }
}

impl GriddedCurrent {
    /// Grid size `(nt, ny, nx)`.
    pub fn shape(&self) -> (usize, usize, usize) {
        (self.times.len(), self.y.len(), self.x.len())
    }

    /// `w(x, y, t)` and its derivatives: bilinear in `(x, y)` within a cell, linear in `t`
    /// between the two nodes around it; held constant beyond the grid and the time range (the
    /// derivatives there are 0). With `a, b` the cell's weights and `c` the time weight:
    /// `w = sum (1-c|c) (1-a|a) (1-b|b) w_node`, `dw/dx = sum (1-c|c) (1-b|b) (w_{i+1} - w_i) / hx`.
    pub fn sample(&self, x: f64, y: f64, t: f64) -> CurrentSample {
        let (nt, ny, nx) = self.shape();
        let (i, a, dxi) = locate(&self.x, x);
        let (j, b, dyi) = locate(&self.y, y);
        let (k, c, dti) = locate(&self.times, t);
        let (i1, j1, k1) = (
            (i + 1).min(nx - 1),
            (j + 1).min(ny - 1),
            (k + 1).min(nt - 1),
        );
        let mut out = CurrentSample::default();
        for (comp, field) in [&self.u, &self.v].into_iter().enumerate() {
            let at = |kk: usize, jj: usize, ii: usize| field[(kk * ny + jj) * nx + ii] as f64;
            let mut w_t = [0.0; 2];
            let mut dx_t = [0.0; 2];
            let mut dy_t = [0.0; 2];
            for (s, kk) in [k, k1].into_iter().enumerate() {
                let (w00, w10, w01, w11) =
                    (at(kk, j, i), at(kk, j, i1), at(kk, j1, i), at(kk, j1, i1));
                w_t[s] = (1.0 - b) * ((1.0 - a) * w00 + a * w10) + b * ((1.0 - a) * w01 + a * w11);
                dx_t[s] = ((1.0 - b) * (w10 - w00) + b * (w11 - w01)) * dxi;
                dy_t[s] = ((1.0 - a) * (w01 - w00) + a * (w11 - w10)) * dyi;
            }
            out.w[comp] = (1.0 - c) * w_t[0] + c * w_t[1];
            out.dx[comp] = (1.0 - c) * dx_t[0] + c * dx_t[1];
            out.dy[comp] = (1.0 - c) * dy_t[0] + c * dy_t[1];
            out.dt[comp] = (w_t[1] - w_t[0]) * dti;
        }
        out
    }

    /// Whether `(x, y)` is on land: the grid cell nearest to it (its node, in x and y
    /// separately; beyond the grid, the edge's) is masked.
    pub fn is_land(&self, x: f64, y: f64) -> bool {
        self.land[nearest_node(&self.y, y) * self.x.len() + nearest_node(&self.x, x)]
    }

    /// The share of land cells.
    pub fn land_fraction(&self) -> f64 {
        self.land.iter().filter(|&&l| l).count() as f64 / self.land.len() as f64
    }

    /// Refuses a grid whose time range does not hold `[0, horizon]` (s after the start).
    pub fn check_covers_horizon(&self, horizon: f64, path: &Path) -> Result<()> {
        let (first, last) = (self.times[0], *self.times.last().unwrap_or(&self.times[0]));
        if first > 1e-9 || last < horizon - 1e-9 {
            return Err(forecast(
                path,
                format!(
                    "the time range is {first:.0} s to {last:.0} s after the start time, which does not cover the horizon [0, {horizon}] s: move disturbance.start_time or shorten problem.horizon"
                ),
            ));
        }
        Ok(())
    }

    /// Refuses a grid that does not hold the box `[x0, x1] x [y0, y1]` (m).
    pub fn check_covers_box(&self, xr: [f64; 2], yr: [f64; 2], path: &Path) -> Result<()> {
        let (gx, gy) = (
            [self.x[0], self.x[self.x.len() - 1]],
            [self.y[0], self.y[self.y.len() - 1]],
        );
        if xr[0] < gx[0] || xr[1] > gx[1] || yr[0] < gy[0] || yr[1] > gy[1] {
            return Err(forecast(
                path,
                format!(
                    "the grid covers x {:.0}..{:.0} m, y {:.0}..{:.0} m, which does not hold the sampling box x {:.0}..{:.0} m, y {:.0}..{:.0} m: set sampling.position_x and position_y inside the grid",
                    gx[0], gx[1], gy[0], gy[1], xr[0], xr[1], yr[0], yr[1]
                ),
            ));
        }
        Ok(())
    }
}

/// Shorthand for [`Error::Forecast`].
fn forecast(path: &Path, message: impl Into<String>) -> Error {
    Error::Forecast {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// A text attribute of a variable, trimmed.
fn text_attr(var: &NcVariable, name: &str) -> Option<String> {
    match &var.attribute(name)?.value {
        NcAttrValue::Chars(s) => Some(s.trim_matches(char::from(0)).trim().to_string()),
        NcAttrValue::Strings(v) => v.first().map(|s| s.trim().to_string()),
        _ => None,
    }
}

/// The role of a coordinate.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Axis {
    Time,
    Depth,
    Y,
    X,
}

/// The role of a dimension from its coordinate variable (`axis`, `standard_name`, `units`),
/// `None` when it says nothing.
fn axis_of(var: &NcVariable) -> Option<Axis> {
    let sn = text_attr(var, "standard_name")
        .unwrap_or_default()
        .to_ascii_lowercase();
    let units = text_attr(var, "units")
        .unwrap_or_default()
        .to_ascii_lowercase();
    let axis = text_attr(var, "axis")
        .unwrap_or_default()
        .to_ascii_uppercase();
    if sn == "time" || axis == "T" || units.contains(" since ") {
        Some(Axis::Time)
    } else if sn == "depth"
        || sn == "altitude"
        || axis == "Z"
        || text_attr(var, "positive").is_some()
    {
        Some(Axis::Depth)
    } else if sn == "latitude"
        || sn == "projection_y_coordinate"
        || sn == "grid_latitude"
        || axis == "Y"
        || units.starts_with("degrees_n")
        || units.starts_with("degree_n")
    {
        Some(Axis::Y)
    } else if sn == "longitude"
        || sn == "projection_x_coordinate"
        || sn == "grid_longitude"
        || axis == "X"
        || units.starts_with("degrees_e")
        || units.starts_with("degree_e")
    {
        Some(Axis::X)
    } else {
        None
    }
}

/// Metres per unit of a length unit (`m`, `meter(s)`, `metre(s)`, `km`, `kilometer(s)`, ...).
fn length_unit(units: &str) -> Option<f64> {
    match units.trim().to_ascii_lowercase().as_str() {
        "m" | "meter" | "meters" | "metre" | "metres" => Some(1.0),
        "km" | "kilometer" | "kilometers" | "kilometre" | "kilometres" => Some(1000.0),
        _ => None,
    }
}

/// Whether a unit is degrees (of longitude or latitude).
fn is_degrees(units: &str) -> bool {
    let u = units.trim().to_ascii_lowercase();
    u.starts_with("degree") || u == "deg"
}

/// Metres per second per unit of a velocity unit.
fn speed_unit(units: &str) -> Option<f64> {
    let u: String = units
        .trim()
        .to_ascii_lowercase()
        .chars()
        .filter(|c| !c.is_whitespace())
        .collect();
    match u.as_str() {
        "m/s" | "ms-1" | "m.s-1" | "ms^-1" | "meter/second" | "meters/second" | "metre/second"
        | "metres/second" | "meterssecond-1" | "metersecond-1" | "metresecond-1" | "m*s-1"
        | "m.s^-1" => Some(1.0),
        "cm/s" | "cms-1" | "cm.s-1" | "centimeter/second" | "centimeters/second" => Some(0.01),
        _ => None,
    }
}

/// The velocity variables: the names given, else by standard name, else common names.
fn find_velocity(file: &NcFile, options: &ReadOptions, path: &Path) -> Result<[String; 2]> {
    let vars = file
        .variables()
        .map_err(|e| forecast(path, format!("cannot list the variables: {e}")))?;
    let has = |n: &str| vars.iter().any(|v| v.name() == n);
    if let Some([u, v]) = &options.variables {
        for n in [u, v] {
            if !has(n) {
                let names: Vec<&str> = vars.iter().map(|v| v.name()).collect();
                return Err(forecast(
                    path,
                    format!(
                        "disturbance.variables names `{n}`, which the file does not have (its variables: {})",
                        names.join(", ")
                    ),
                ));
            }
        }
        return Ok([u.clone(), v.clone()]);
    }
    let by_standard = |sn: &str| {
        vars.iter()
            .find(|v| text_attr(v, "standard_name").as_deref() == Some(sn))
            .map(|v| v.name().to_string())
    };
    for (su, sv) in [
        ("x_sea_water_velocity", "y_sea_water_velocity"),
        (
            "eastward_sea_water_velocity",
            "northward_sea_water_velocity",
        ),
    ] {
        if let (Some(u), Some(v)) = (by_standard(su), by_standard(sv)) {
            return Ok([u, v]);
        }
    }
    for (u, v) in [("uo", "vo"), ("water_u", "water_v"), ("u", "v")] {
        if has(u) && has(v) {
            return Ok([u.to_string(), v.to_string()]);
        }
    }
    Err(forecast(
        path,
        "no water velocity found: no variables with standard_name x_/y_sea_water_velocity or eastward_/northward_sea_water_velocity, nor named uo/vo, water_u/water_v or u/v; name them with disturbance.variables = [\"u\", \"v\"]",
    ))
}

/// A 1-D coordinate variable read as f64, strictly increasing or decreasing.
fn coordinate(file: &NcFile, name: &str, path: &Path) -> Result<Vec<f64>> {
    let a = file
        .read_variable_unpacked(name)
        .map_err(|e| forecast(path, format!("cannot read coordinate `{name}`: {e}")))?;
    let v: Vec<f64> = a.iter().copied().collect();
    if v.is_empty() || v.iter().any(|x| !x.is_finite()) {
        return Err(forecast(
            path,
            format!("coordinate `{name}` is empty or holds non-finite values"),
        ));
    }
    let up = v.windows(2).all(|w| w[1] > w[0]);
    let down = v.windows(2).all(|w| w[1] < w[0]);
    if !(up || down) {
        return Err(forecast(
            path,
            format!("coordinate `{name}` is neither increasing nor decreasing"),
        ));
    }
    Ok(v)
}

/// FNV-1a over 64-bit words.
fn fnv1a(words: impl Iterator<Item = u64>) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for w in words {
        for b in w.to_le_bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

/// Runs a reader call, turning a panic inside the NetCDF crate (a malformed file it does not
/// guard against) into an error naming the file.
fn guarded<T>(path: &Path, f: impl FnOnce() -> Result<T>) -> Result<T> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).unwrap_or_else(|_| {
        Err(forecast(
            path,
            "the NetCDF reader failed on this file (malformed or truncated?)",
        ))
    })
}

/// Reads the surface (or `options.depth_index`) water velocity of a CF-NetCDF file
/// (NetCDF-3 or NetCDF-4). Errors name the variable or attribute that cannot serve.
pub fn read(path: &Path, options: &ReadOptions) -> Result<GriddedCurrent> {
    let start = time::parse_instant(&options.start_time)
        .map_err(|e| Error::invalid("disturbance.start_time", e))?;
    guarded(path, || read_inner(path, options, start))
}

fn read_inner(path: &Path, options: &ReadOptions, start: f64) -> Result<GriddedCurrent> {
    if !path.exists() {
        return Err(Error::io(
            path,
            std::io::Error::from(std::io::ErrorKind::NotFound),
        ));
    }
    let file = NcFile::open(path)
        .map_err(|e| forecast(path, format!("not a readable NetCDF file: {e}")))?;
    let [un, vn] = find_velocity(&file, options, path)?;
    let uvar = file
        .variable(&un)
        .map_err(|e| forecast(path, format!("variable `{un}`: {e}")))?
        .clone();
    let vvar = file
        .variable(&vn)
        .map_err(|e| forecast(path, format!("variable `{vn}`: {e}")))?
        .clone();
    let dims: Vec<String> = uvar.dimensions().iter().map(|d| d.name.clone()).collect();
    let vdims: Vec<String> = vvar.dimensions().iter().map(|d| d.name.clone()).collect();
    if dims != vdims {
        return Err(forecast(
            path,
            format!(
                "`{un}` has dimensions ({}) but `{vn}` has ({})",
                dims.join(", "),
                vdims.join(", ")
            ),
        ));
    }
    if !(3..=4).contains(&dims.len()) {
        return Err(forecast(
            path,
            format!(
                "`{un}` has dimensions ({}): expected (time, [depth,] y, x)",
                dims.join(", ")
            ),
        ));
    }
    // The role of each dimension: from its coordinate variable, else by position.
    let coord_var = |d: &str| file.variable(d).ok().filter(|v| v.ndim() == 1).cloned();
    let mut roles: Vec<Axis> = Vec::new();
    for (p, d) in dims.iter().enumerate() {
        let by_position = match (dims.len(), p) {
            (_, 0) => Axis::Time,
            (4, 1) => Axis::Depth,
            (n, q) if q == n - 2 => Axis::Y,
            _ => Axis::X,
        };
        roles.push(
            coord_var(d)
                .and_then(|v| axis_of(&v))
                .unwrap_or(by_position),
        );
    }
    let want: &[Axis] = if dims.len() == 4 {
        &[Axis::Time, Axis::Depth, Axis::Y, Axis::X]
    } else {
        &[Axis::Time, Axis::Y, Axis::X]
    };
    if roles != want {
        return Err(forecast(
            path,
            format!(
                "`{un}` has dimensions ({}) read as {roles:?}: expected the order (time, [depth,] y, x)",
                dims.join(", ")
            ),
        ));
    }
    let n = dims.len();
    let (tname, yname, xname) = (&dims[0], &dims[n - 2], &dims[n - 1]);
    // Time.
    let tvar = coord_var(tname).ok_or_else(|| {
        forecast(
            path,
            format!("dimension `{tname}` of `{un}` has no coordinate variable (times)"),
        )
    })?;
    let tunits = text_attr(&tvar, "units").ok_or_else(|| {
        forecast(
            path,
            format!("time variable `{tname}` has no `units` attribute"),
        )
    })?;
    if let Some(cal) = text_attr(&tvar, "calendar")
        && !time::calendar_is_gregorian(&cal)
    {
        return Err(forecast(
            path,
            format!(
                "`{tname}:calendar` is `{cal}`: only the standard (Gregorian) calendar is supported"
            ),
        ));
    }
    let (tscale, epoch) =
        time::parse_units(&tunits).map_err(|e| forecast(path, format!("`{tname}:units`: {e}")))?;
    let traw = coordinate(&file, tname, path)?;
    if traw.len() > 1 && traw[1] < traw[0] {
        return Err(forecast(path, format!("times `{tname}` decrease")));
    }
    let times: Vec<f64> = traw.iter().map(|t| epoch + t * tscale - start).collect();
    // Horizontal coordinates.
    let axis_units = |name: &str| -> Result<(Vec<f64>, String, String)> {
        let var = coord_var(name).ok_or_else(|| {
            forecast(
                path,
                format!("dimension `{name}` of `{un}` has no coordinate variable"),
            )
        })?;
        let units = text_attr(&var, "units").ok_or_else(|| {
            forecast(
                path,
                format!("coordinate `{name}` has no `units` attribute"),
            )
        })?;
        let sn = text_attr(&var, "standard_name").unwrap_or_default();
        Ok((coordinate(&file, name, path)?, units, sn))
    };
    let (xs, xu, _) = axis_units(xname)?;
    let (ys, yu, _) = axis_units(yname)?;
    let (mut x, mut y, projection) = if is_degrees(&xu) && is_degrees(&yu) {
        let lat0 = 0.5 * (ys[0] + ys[ys.len() - 1]);
        let lon0 = 0.5 * (xs[0] + xs[xs.len() - 1]);
        let rad = std::f64::consts::PI / 180.0;
        let wrap = |d: f64| (d + 540.0).rem_euclid(360.0) - 180.0;
        let x: Vec<f64> = xs
            .iter()
            .map(|lon| EARTH_RADIUS * (lat0 * rad).cos() * wrap(lon - lon0) * rad)
            .collect();
        let y: Vec<f64> = ys
            .iter()
            .map(|lat| EARTH_RADIUS * (lat - lat0) * rad)
            .collect();
        (x, y, Projection::Equirectangular { lon0, lat0 })
    } else {
        let ux = length_unit(&xu).ok_or_else(|| {
            forecast(
                path,
                format!("`{xname}:units` is `{xu}`: expected m, km or degrees_east"),
            )
        })?;
        let uy = length_unit(&yu).ok_or_else(|| {
            forecast(
                path,
                format!("`{yname}:units` is `{yu}`: expected m, km or degrees_north"),
            )
        })?;
        if ux != uy {
            return Err(forecast(
                path,
                format!("`{xname}` is in {xu} but `{yname}` in {yu}"),
            ));
        }
        (
            xs.iter().map(|v| v * ux).collect(),
            ys.iter().map(|v| v * uy).collect(),
            Projection::Projected { unit: ux },
        )
    };
    // Velocity units.
    for var in [&uvar, &vvar] {
        let units = text_attr(var, "units").ok_or_else(|| {
            forecast(
                path,
                format!("`{}` has no `units` attribute (expected m/s)", var.name()),
            )
        })?;
        if speed_unit(&units).is_none() {
            return Err(forecast(
                path,
                format!(
                    "`{}:units` is `{units}`: expected m/s (or cm/s)",
                    var.name()
                ),
            ));
        }
    }
    let uscale = speed_unit(&text_attr(&uvar, "units").unwrap_or_default()).unwrap_or(1.0);
    let vscale = speed_unit(&text_attr(&vvar, "units").unwrap_or_default()).unwrap_or(1.0);
    // Depth level.
    let (nt, ny, nx) = (times.len(), y.len(), x.len());
    let nz = if n == 4 {
        uvar.dimensions()[1].size as usize
    } else {
        1
    };
    let depth_index = if n == 4 {
        let k = match options.depth_index {
            Some(k) => k,
            None => match coord_var(&dims[1]) {
                Some(_) => {
                    let d = coordinate(&file, &dims[1], path)?;
                    (0..d.len())
                        .min_by(|&a, &b| d[a].abs().total_cmp(&d[b].abs()))
                        .unwrap_or(0)
                }
                None => 0,
            },
        };
        if k >= nz {
            return Err(forecast(
                path,
                format!(
                    "disturbance.depth_index is {k} but `{}` has {nz} levels (0 to {})",
                    dims[1],
                    nz - 1
                ),
            ));
        }
        Some(k)
    } else {
        if options.depth_index.is_some_and(|k| k > 0) {
            return Err(forecast(
                path,
                format!("disturbance.depth_index is set but `{un}` has no depth dimension"),
            ));
        }
        None
    };
    // The velocities, masked and unpacked.
    let read_level = |name: &str, scale: f64| -> Result<Vec<f64>> {
        let a = file
            .read_variable_unpacked_masked(name)
            .map_err(|e| forecast(path, format!("cannot read `{name}`: {e}")))?;
        let all: Vec<f64> = a.iter().copied().collect();
        let level = depth_index.unwrap_or(0);
        let mut out = Vec::with_capacity(nt * ny * nx);
        for k in 0..nt {
            let base = (k * nz + level) * ny * nx;
            out.extend(all[base..base + ny * nx].iter().map(|v| v * scale));
        }
        Ok(out)
    };
    let mut uu = read_level(&un, uscale)?;
    let mut vv = read_level(&vn, vscale)?;
    // Land: the mask variable if there is one, else cells without data at every time.
    let mask_var = file.variables().ok().and_then(|vars| {
        vars.iter()
            .find(|v| {
                let sn = text_attr(v, "standard_name").unwrap_or_default();
                let dn: Vec<&str> = v.dimensions().iter().map(|d| d.name.as_str()).collect();
                dn == [yname.as_str(), xname.as_str()]
                    && (sn == "area_type"
                        || sn == "land_binary_mask"
                        || sn == "sea_binary_mask"
                        || v.name() == "mask"
                        || v.name() == "mask_rho")
            })
            .cloned()
    });
    let cell_missing = |c: usize| {
        (0..nt)
            .map(move |k| k * ny * nx + c)
            .map(|q| !uu[q].is_finite() || !vv[q].is_finite())
    };
    let mut land = vec![false; ny * nx];
    match &mask_var {
        Some(m) => {
            let sn = text_attr(m, "standard_name").unwrap_or_default();
            let values: Vec<f64> = file
                .read_variable_unpacked(m.name())
                .map_err(|e| forecast(path, format!("cannot read mask `{}`: {e}", m.name())))?
                .iter()
                .copied()
                .collect();
            for (c, l) in land.iter_mut().enumerate() {
                *l = if sn == "land_binary_mask" {
                    values[c] > 0.5
                } else {
                    values[c] < 0.5
                };
            }
        }
        None => {
            for (c, l) in land.iter_mut().enumerate() {
                *l = cell_missing(c).all(|m| m);
            }
        }
    }
    // A cell of water with no data at some time cannot be interpolated.
    for c in 0..ny * nx {
        if land[c] {
            continue;
        }
        if let Some(k) = cell_missing(c).position(|m| m) {
            let (j, i) = (c / nx, c % nx);
            return Err(forecast(
                path,
                format!(
                    "`{un}`/`{vn}` have a fill value or NaN at time index {k}, {yname} {j}, {xname} {i}, a water cell{}: the file's data has a gap there",
                    if mask_var.is_some() {
                        " by the mask"
                    } else {
                        " at other times"
                    }
                ),
            ));
        }
    }
    for k in 0..nt {
        for c in 0..ny * nx {
            if land[c] {
                uu[k * ny * nx + c] = 0.0;
                vv[k * ny * nx + c] = 0.0;
            }
        }
    }
    // Increasing axes (flip a decreasing one and the data with it).
    let flip_x = x[0] > x[nx - 1];
    let flip_y = y[0] > y[ny - 1];
    let index = |k: usize, j: usize, i: usize| {
        let j = if flip_y { ny - 1 - j } else { j };
        let i = if flip_x { nx - 1 - i } else { i };
        (k * ny + j) * nx + i
    };
    let mut u = Vec::with_capacity(nt * ny * nx);
    let mut v = Vec::with_capacity(nt * ny * nx);
    for k in 0..nt {
        for j in 0..ny {
            for i in 0..nx {
                u.push(uu[index(k, j, i)] as f32);
                v.push(vv[index(k, j, i)] as f32);
            }
        }
    }
    let land: Vec<bool> = (0..ny * nx)
        .map(|c| land[index(0, c / nx, c % nx)])
        .collect();
    if flip_x {
        x.reverse();
    }
    if flip_y {
        y.reverse();
    }
    let checksum = format!(
        "{:016x}",
        fnv1a(
            x.iter()
                .chain(&y)
                .chain(&times)
                .map(|v| v.to_bits())
                .chain(u.iter().chain(&v).map(|q| q.to_bits() as u64))
                .chain(land.iter().map(|&l| l as u64))
        )
    );
    Ok(GriddedCurrent {
        x,
        y,
        times,
        u,
        v,
        land,
        projection,
        variables: [un, vn],
        depth_index,
        checksum,
    })
}

#[cfg(test)]
mod tests;
