//! Forecast errors on demand: a field made from a forecast by shifting it in time and adding a
//! smooth random perturbation, written in the forecast's layout (`auv-dgm perturb`). A stress
//! test of a controller's robustness to a wrong forecast, not a model of any forecast system's
//! errors.
//!
//! The perturbation is a sum of `M` random Fourier modes per component,
//! `du(x, y, t) = A sum_m cos(k_m . (x, y) + w_m t + phi_m)` with `k_m ~ N(0, I / L^2)`,
//! `w_m ~ N(0, 1 / P^2)` and `phi_m ~ U[0, 2 pi)` (and an independent draw for `dv`): as `M`
//! grows, a Gaussian field with covariance `exp(-r^2 / (2 L^2) - tau^2 / (2 P^2))` (Rahimi and
//! Recht's random features). `A` is then set so that the perturbation's RMS over the water
//! nodes of every time, `sqrt(mean(du^2 + dv^2))`, is exactly `R`.

use super::write::{Attr, Data, Var, write};
use super::{EARTH_RADIUS, GriddedCurrent, Projection};
use crate::{Error, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::path::Path;

/// Random modes per velocity component.
pub const MODES: usize = 64;

/// What `perturb` does to a forecast.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Perturbation {
    /// The time shift `H` (s): the new field at `t` is the forecast's at `t - H` (linear in
    /// time; held at the first and last times beyond the range).
    pub time_shift: f64,
    /// The perturbation's RMS `R` over the water (m/s; 0: none).
    pub rms: f64,
    /// Its correlation length `L` (m).
    pub length: f64,
    /// Its time scale `P` (s).
    pub period: f64,
    /// The seed of its modes.
    pub seed: u64,
}

impl Perturbation {
    /// Checks the settings; errors name the flag.
    pub fn validate(&self) -> Result<()> {
        let finite = |what: &str, v: f64, positive: bool| {
            let ok = v.is_finite() && if positive { v > 0.0 } else { v >= 0.0 };
            crate::error::ensure(
                ok,
                what,
                format!(
                    "must be finite and {}, got {}",
                    if positive { "> 0" } else { ">= 0" },
                    crate::error::Num(v)
                ),
            )
        };
        crate::error::ensure(
            self.time_shift.is_finite(),
            "--time-shift",
            format!("must be finite, got {}", crate::error::Num(self.time_shift)),
        )?;
        finite("--rms", self.rms, false)?;
        finite("--length", self.length, true)?;
        finite("--period", self.period, true)
    }
}

/// `forecast` shifted in time and perturbed as `p` says (same grid, times and land; land nodes
/// stay 0).
pub fn perturb(forecast: &GriddedCurrent, p: &Perturbation) -> Result<GriddedCurrent> {
    p.validate()?;
    let (nt, ny, nx) = forecast.shape();
    let plane = ny * nx;
    let mut u = vec![0f32; nt * plane];
    let mut v = vec![0f32; nt * plane];
    // The shifted field at the nodes: bilinear sampling at a node is the node's value.
    u.par_chunks_mut(plane)
        .zip(v.par_chunks_mut(plane))
        .enumerate()
        .for_each(|(k, (uk, vk))| {
            let t = forecast.times[k] - p.time_shift;
            for j in 0..ny {
                for i in 0..nx {
                    let w = forecast.sample(forecast.x[i], forecast.y[j], t).w;
                    uk[j * nx + i] = w[0] as f32;
                    vk[j * nx + i] = w[1] as f32;
                }
            }
        });
    if p.rms > 0.0 {
        let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
        let du = Modes::draw(&mut rng, p).field(forecast);
        let dv = Modes::draw(&mut rng, p).field(forecast);
        let water = |q: usize| !forecast.land[q % plane];
        let (sum, count) = (0..nt * plane)
            .filter(|&q| water(q))
            .fold((0.0f64, 0usize), |(s, c), q| {
                (s + du[q] * du[q] + dv[q] * dv[q], c + 1)
            });
        if count == 0 {
            return Err(Error::invalid(
                "--forecast",
                "the grid has no water node to perturb",
            ));
        }
        let scale = p.rms / (sum / count as f64).sqrt();
        for q in (0..nt * plane).filter(|&q| water(q)) {
            u[q] += (scale * du[q]) as f32;
            v[q] += (scale * dv[q]) as f32;
        }
    }
    Ok(GriddedCurrent {
        u,
        v,
        checksum: String::new(),
        ..forecast.clone()
    })
}

/// Two independent standard normal draws (Box-Muller: `sqrt(-2 ln u1) (cos, sin)(2 pi u2)`).
fn standard_normal_pair(rng: &mut ChaCha8Rng) -> (f64, f64) {
    let u1: f64 = 1.0 - rng.r#gen::<f64>();
    let u2: f64 = rng.r#gen::<f64>();
    let r = (-2.0 * u1.ln()).sqrt();
    let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
    (r * c, r * s)
}

/// The random modes of one component.
struct Modes {
    /// Per mode: `kx, ky` (1/m), `w` (1/s), `phi`.
    k: Vec<[f64; 4]>,
}

impl Modes {
    fn draw(rng: &mut ChaCha8Rng, p: &Perturbation) -> Modes {
        let k = (0..MODES)
            .map(|_| {
                let (a, b) = standard_normal_pair(rng);
                let (w, _) = standard_normal_pair(rng);
                let phi = rng.r#gen::<f64>() * std::f64::consts::TAU;
                [a / p.length, b / p.length, w / p.period, phi]
            })
            .collect();
        Modes { k }
    }

    /// `sum_m cos(kx x + ky y + w t + phi)` at every node, `(k * ny + j) * nx + i`, through
    /// `cos(a + b) = cos a cos b - sin a sin b` with `a = kx x`, `b = ky y + w t + phi`.
    fn field(&self, g: &GriddedCurrent) -> Vec<f64> {
        let (nt, ny, nx) = g.shape();
        let mut out = vec![0.0; nt * ny * nx];
        let ax: Vec<(f64, f64)> = (0..nx * MODES)
            .map(|q| (self.k[q % MODES][0] * g.x[q / MODES]).sin_cos())
            .collect();
        out.par_chunks_mut(nx).enumerate().for_each(|(row, o)| {
            let (k, j) = (row / ny, row % ny);
            let b: Vec<(f64, f64)> = self
                .k
                .iter()
                .map(|m| (m[1] * g.y[j] + m[2] * g.times[k] + m[3]).sin_cos())
                .collect();
            for (i, oi) in o.iter_mut().enumerate() {
                let a = &ax[i * MODES..(i + 1) * MODES];
                *oi = a
                    .iter()
                    .zip(&b)
                    .map(|(&(sa, ca), &(sb, cb))| ca * cb - sa * sb)
                    .sum();
            }
        });
        out
    }
}

/// Writes `g` as a CF-1.6 NetCDF-3 file at `path`: dimensions `time, y, x`, coordinates in
/// metres (`projection_x/y_coordinate`) or, for a longitude/latitude forecast, back in degrees
/// (the inverse of its projection); times in seconds since `epoch` (ISO 8601, the instant of
/// `g`'s `t = 0`); the velocity as `g`'s variable names (float32, m/s, `_FillValue` NaN on land);
/// `history` records how the file was made.
pub fn write_cf(g: &GriddedCurrent, epoch: &str, history: &str, path: &Path) -> Result<()> {
    let (nt, ny, nx) = g.shape();
    let text = |k: &str, v: &str| (k.to_string(), Attr::text(v));
    let (xs, ys, xattrs, yattrs, names) = match g.projection {
        Projection::Projected { .. } => (
            g.x.clone(),
            g.y.clone(),
            vec![
                text("units", "m"),
                text("standard_name", "projection_x_coordinate"),
                text("axis", "X"),
            ],
            vec![
                text("units", "m"),
                text("standard_name", "projection_y_coordinate"),
                text("axis", "Y"),
            ],
            ["x_sea_water_velocity", "y_sea_water_velocity"],
        ),
        Projection::Equirectangular { lon0, lat0 } => {
            let deg = 180.0 / std::f64::consts::PI;
            let c = (lat0 / deg).cos();
            (
                g.x.iter()
                    .map(|x| lon0 + x / (EARTH_RADIUS * c) * deg)
                    .collect(),
                g.y.iter().map(|y| lat0 + y / EARTH_RADIUS * deg).collect(),
                vec![
                    text("units", "degrees_east"),
                    text("standard_name", "longitude"),
                    text("axis", "X"),
                ],
                vec![
                    text("units", "degrees_north"),
                    text("standard_name", "latitude"),
                    text("axis", "Y"),
                ],
                [
                    "eastward_sea_water_velocity",
                    "northward_sea_water_velocity",
                ],
            )
        }
    };
    let velocity = |field: &[f32], name: &str, standard: &str| {
        let data = field
            .iter()
            .enumerate()
            .map(|(q, &w)| if g.land[q % (ny * nx)] { f32::NAN } else { w })
            .collect();
        Var {
            name: name.to_string(),
            dims: vec![0, 1, 2],
            attrs: vec![
                text("units", "m s-1"),
                text("standard_name", standard),
                ("_FillValue".into(), Attr::Float(f32::NAN)),
            ],
            data: Data::Float(data),
        }
    };
    let time_units = format!(
        "seconds since {}",
        epoch.trim_end_matches('Z').replace('T', " ")
    );
    let vars = vec![
        Var {
            name: "time".into(),
            dims: vec![0],
            attrs: vec![
                text("units", &time_units),
                text("standard_name", "time"),
                text("calendar", "standard"),
                text("axis", "T"),
            ],
            data: Data::Double(g.times.clone()),
        },
        Var {
            name: "y".into(),
            dims: vec![1],
            attrs: yattrs,
            data: Data::Double(ys),
        },
        Var {
            name: "x".into(),
            dims: vec![2],
            attrs: xattrs,
            data: Data::Double(xs),
        },
        velocity(&g.u, &g.variables[0], names[0]),
        velocity(&g.v, &g.variables[1], names[1]),
    ];
    write(
        path,
        &[("time".into(), nt), ("y".into(), ny), ("x".into(), nx)],
        &[text("Conventions", "CF-1.6"), text("history", history)],
        &vars,
    )
}

#[cfg(test)]
mod tests;
