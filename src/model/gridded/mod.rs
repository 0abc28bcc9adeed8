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

mod cf;
pub mod depth;
#[cfg(test)]
pub(crate) mod fixtures;
pub mod land;
pub mod mapping;
pub mod perturb;
mod read;
pub mod time;
pub mod write;

pub use depth::Shallow;
pub use mapping::{GeoMapping, Position};
pub use read::read;

use crate::{Error, Result};
use cf::forecast;
use netcdf_reader::NcFile;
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
    /// For a longitude/latitude grid, the projection's origin `(lon0, lat0)` (degrees) in
    /// place of the grid's centre: a second file (a truth) read into its forecast's plane.
    pub origin: Option<[f64; 2]>,
    /// The range of depths `[top, bottom]` (m) to average over ([`depth`]) in place of one
    /// level.
    pub depth_average: Option<[f64; 2]>,
    /// What the average does where the water is shallower than the range's bottom.
    pub shallow: Shallow,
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
    /// How the plane maps to longitude/latitude, or why it does not (a projected grid without
    /// a usable CF `grid_mapping`).
    pub mapping: std::result::Result<GeoMapping, String>,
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
#[inline]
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

/// The nodes of the increasing axis `a` that [`locate`] may give for any `v` in `[lo, hi]`,
/// both ends of its interval, with one more on each side (a value at a node may be given
/// either interval): the nodes any interpolation over the range can read.
pub(crate) fn nodes_around(a: &[f64], [lo, hi]: [f64; 2]) -> std::ops::RangeInclusive<usize> {
    let first = locate(a, lo).0.saturating_sub(1);
    first..=(locate(a, hi).0 + 2).min(a.len() - 1).max(first)
}

/// The index of the node of the increasing axis `a` nearest to `v` (the lower one at a tie;
/// beyond the axis, its end): the nearest-cell rule of land.
pub(crate) fn nearest_node(a: &[f64], v: f64) -> usize {
    let (i, w, _) = locate(a, v);
    nearest_of_cell(i, w, a.len())
}

/// The node nearest to a value in the cell `i` of an axis of `n` nodes at the weight `w` of
/// the cell's second node ([`locate`]'s): the second where `w > 0.5`, else the first.
#[inline(always)]
pub(crate) fn nearest_of_cell(i: usize, w: f64, n: usize) -> usize {
    if w > 0.5 { (i + 1).min(n - 1) } else { i }
}

/// The bilinear interpolant `(1 - b) ((1 - a) w00 + a w10) + b ((1 - a) w01 + a w11)` of a
/// cell's corners `[w00, w10, w01, w11]` at the weights `a` (x) and `b` (y).
#[inline(always)]
pub(crate) fn bilinear(a: f64, b: f64, [w00, w10, w01, w11]: [f64; 4]) -> f64 {
    (1.0 - b) * ((1.0 - a) * w00 + a * w10) + b * ((1.0 - a) * w01 + a * w11)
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
    #[inline]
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
                w_t[s] = bilinear(a, b, [w00, w10, w01, w11]);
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

    /// A disc holding every velocity `w(x, y, t)` over the box `x in [x0, x1]`, `y in [y0, y1]`,
    /// `t in [t0, t1]`, as its centre `c` and radius `r` (m/s): `c` the middle of the range of
    /// the node velocities of every cell that [`GriddedCurrent::sample`] may use there (one node
    /// more on each side), `r = max |w_n - c|` (from its square, a few units in the last place
    /// over). The interpolated velocity is a convex
    /// combination of its cell's nodes, so `|w - c| <= r`. A node that is not finite gives no
    /// bound (`r` infinite).
    pub fn velocity_bound(&self, x: [f64; 2], y: [f64; 2], t: [f64; 2]) -> ([f64; 2], f64) {
        let (_, ny, nx) = self.shape();
        let ends = |r: std::ops::RangeInclusive<usize>| (*r.start(), *r.end());
        let ((i0, i1), (j0, j1), (k0, k1)) = (
            ends(nodes_around(&self.x, x)),
            ends(nodes_around(&self.y, y)),
            ends(nodes_around(&self.times, t)),
        );
        let nodes = || {
            (k0..=k1).flat_map(move |k| {
                (j0..=j1).flat_map(move |j| {
                    let row = (k * ny + j) * nx;
                    (row + i0..=row + i1).map(|c| [self.u[c] as f64, self.v[c] as f64])
                })
            })
        };
        let mut range = [[f64::INFINITY, f64::NEG_INFINITY]; 2];
        for w in nodes() {
            if !(w[0].is_finite() && w[1].is_finite()) {
                return ([0.0, 0.0], f64::INFINITY);
            }
            for (r, v) in range.iter_mut().zip(w) {
                *r = [r[0].min(v), r[1].max(v)];
            }
        }
        let centre = range.map(|r| 0.5 * (r[0] + r[1]));
        let squared = nodes()
            .map(|w| (w[0] - centre[0]).powi(2) + (w[1] - centre[1]).powi(2))
            .fold(0.0, f64::max);
        // The root of the largest square, widened by a few units in the last place so that the
        // rounding of the squares and the root cannot put a node outside.
        (centre, squared.sqrt() * (1.0 + 8.0 * f64::EPSILON))
    }

    /// Whether `(x, y)` is on land: the grid cell nearest to it (its node, in x and y
    /// separately; beyond the grid, the edge's) is masked.
    pub fn is_land(&self, x: f64, y: f64) -> bool {
        self.land[nearest_node(&self.y, y) * self.x.len() + nearest_node(&self.x, x)]
    }

    /// The grid's longitude/latitude mapping; refused, naming what the file lacks, where it
    /// has none.
    pub fn geo(&self) -> Result<&GeoMapping> {
        self.mapping.as_ref().map_err(|why| {
            Error::invalid(
                "disturbance.file",
                format!(
                    "positions in longitude/latitude need the forecast's map projection: {why}"
                ),
            )
        })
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

#[cfg(test)]
mod tests;
