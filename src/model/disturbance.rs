//! Ocean disturbance fields `p(x, y, t) = (p_x, p_y)` acting on the vehicle's acceleration
//! (paper Section 2.2, eqs. 2–4), and gridded water velocities from forecasts
//! ([`Disturbance::Gridded`], acting through the drag: `p = kf w`).

use crate::model::gridded::land::LandMap;
use crate::model::gridded::{GriddedCurrent, ReadOptions, Shallow};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The data of a [`Disturbance::Gridded`] once read (shown by size). Two fields are equal when
/// their settings and recorded checksums are, read or not: the slot itself always compares
/// equal, so a model's stored configuration (not yet read) equals the one it was trained with.
#[derive(Clone, Default)]
pub struct LoadedCurrent(pub Option<Arc<GriddedCurrent>>, pub Option<Arc<LandMap>>);

impl std::fmt::Debug for LoadedCurrent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.0 {
            Some(g) => {
                let (nt, ny, nx) = g.shape();
                write!(f, "GriddedCurrent({nt} x {ny} x {nx})")
            }
            None => f.write_str("not read"),
        }
    }
}

impl PartialEq for LoadedCurrent {
    fn eq(&self, _other: &Self) -> bool {
        true
    }
}

/// Machine epsilon of f64, added in the swirl field exactly as the authors' code does
/// (`reference/README.md`).
pub const SWIRL_EPS: f64 = f64::EPSILON;

/// A disturbance field. Parameters are named for what they mean; the paper's symbols are given.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Disturbance {
    /// No disturbance: `p = 0`.
    None,
    /// Constant field, eq. (2): `p = a (cos alpha, sin alpha)`.
    Constant {
        /// Strength `a` (m/s^2).
        strength: f64,
        /// Direction `alpha` (rad, counter-clockwise from +x).
        direction: f64,
    },
    /// Swirl (vortex), eq. (3) with the authors' `eps`:
    /// `p_x = (b (y - y0) + eps) / r`, `p_y = -(b (x - x0) + eps) / r`,
    /// `r = sqrt((x - x0)^2 + (y - y0)^2 + eps)`.
    Swirl {
        /// Strength `b` (m/s^2); its sign sets the sense of rotation (positive: clockwise).
        strength: f64,
        /// Centre `(x0, y0)` of the vortex (m).
        centre: [f64; 2],
        /// Regulariser `eps` (default: f64 machine epsilon, as the authors).
        #[serde(default = "default_swirl_eps")]
        eps: f64,
    },
    /// Horizontal current, eq. (4): `p_x = c exp(-(y - y0)^2 / d^2)`, `p_y = 0`.
    Current {
        /// Strength `c` (m/s^2); its sign sets the direction along x.
        strength: f64,
        /// `y0`: the y coordinate of the current's axis (m).
        centre_y: f64,
        /// `d`: the breadth of the current (m); must be non-zero.
        width: f64,
    },
    /// Sum of several fields.
    Sum {
        /// The fields added together.
        terms: Vec<Disturbance>,
    },
    /// The water velocity `w(x, y, t)` of a CF-NetCDF forecast, acting through the drag:
    /// `dv/dt = a (cos theta, sin theta) - kf (v - w)`, i.e. the paper's field `p = kf w`
    /// ([`crate::model::vehicle::Dynamics::disturbance_at`]). Read by
    /// [`Disturbance::load_data`]; interpolated linearly in time and bilinearly in space.
    Gridded {
        /// The forecast file; a relative path resolves against the configuration file's
        /// folder, and the path stored with a model is the resolved one.
        file: PathBuf,
        /// The instant of `t = 0` (ISO 8601, e.g. `2015-11-16T06:00:00Z`).
        start_time: String,
        /// `[u, v]` variable names (default: found by standard name, then common names).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        variables: Option<[String; 2]>,
        /// Depth level (default: the surface).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        depth_index: Option<usize>,
        /// The range of depths `[top, bottom]` (m) whose thickness-weighted mean current the
        /// vehicle feels, in place of one level ([`crate::model::gridded::depth`]).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        depth_average: Option<[f64; 2]>,
        /// Where the water is shallower than `depth_average`'s bottom: an obstacle
        /// (`"obstacle"`, the default) or the mean over the water there is (`"surface"`).
        #[serde(default, skip_serializing_if = "Shallow::is_default")]
        shallow: Shallow,
        /// The checksum of the data read (written when it is read; a model checks that the
        /// file it is given holds the same data).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        checksum: Option<String>,
        /// The data, once read (not serialised).
        #[serde(skip)]
        data: LoadedCurrent,
    },
}

fn default_swirl_eps() -> f64 {
    SWIRL_EPS
}

/// The named disturbances of the paper, with the authors' parameters as defaults.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DisturbanceName {
    /// Swirl `(b, x0, y0) = (0.5, 5, 1)`.
    Swirl,
    /// Current `(c, y0, d) = (0.5, 5, 1)` (the published code; the text says `(1, 5, 3)`).
    Current,
    /// Constant field `(a, alpha) = (0.5, pi/4)`.
    Constant,
    /// No disturbance.
    None,
}

impl DisturbanceName {
    /// All named disturbances that the paper studies, in the paper's table order.
    pub const PAPER: [DisturbanceName; 3] = [
        DisturbanceName::Swirl,
        DisturbanceName::Current,
        DisturbanceName::Constant,
    ];

    /// The lower-case name (`swirl`, `current`, `constant`, `none`).
    pub fn as_str(self) -> &'static str {
        match self {
            DisturbanceName::Swirl => "swirl",
            DisturbanceName::Current => "current",
            DisturbanceName::Constant => "constant",
            DisturbanceName::None => "none",
        }
    }

    /// Parses a name; the error lists the valid names.
    pub fn parse(name: &str) -> crate::Result<Self> {
        match name {
            "swirl" => Ok(Self::Swirl),
            "current" => Ok(Self::Current),
            "constant" => Ok(Self::Constant),
            "none" => Ok(Self::None),
            other => Err(crate::Error::invalid(
                "disturbance",
                format!(
                    "unknown disturbance `{other}`; expected one of swirl, current, constant, none"
                ),
            )),
        }
    }
}

impl std::fmt::Display for DisturbanceName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl Disturbance {
    /// The authors' field for a named disturbance.
    pub fn preset(name: DisturbanceName) -> Self {
        match name {
            DisturbanceName::Swirl => Disturbance::Swirl {
                strength: 0.5,
                centre: [5.0, 1.0],
                eps: SWIRL_EPS,
            },
            DisturbanceName::Current => Disturbance::Current {
                strength: 0.5,
                centre_y: 5.0,
                width: 1.0,
            },
            DisturbanceName::Constant => Disturbance::Constant {
                strength: 0.5,
                direction: std::f64::consts::FRAC_PI_4,
            },
            DisturbanceName::None => Disturbance::None,
        }
    }

    /// Whether the field changes with time: a gridded forecast (or a sum holding one); the
    /// paper's fields do not.
    pub fn varies_in_time(&self) -> bool {
        match self {
            Disturbance::Gridded { .. } => true,
            Disturbance::Sum { terms } => terms.iter().any(Disturbance::varies_in_time),
            _ => false,
        }
    }

    /// A gridded forecast that has not been read (its data slot empty: the field is 0): for
    /// tests of what depends only on the field's kind.
    #[cfg(test)]
    pub(crate) fn unread_forecast() -> Self {
        Disturbance::Gridded {
            file: "f.nc".into(),
            start_time: "2015-11-16T06:00:00Z".into(),
            variables: None,
            depth_index: None,
            depth_average: None,
            shallow: Shallow::Obstacle,
            checksum: None,
            data: LoadedCurrent::default(),
        }
    }

    /// The field `(p_x, p_y)` at position `(x, y)` and time `time` (the paper's fields do not
    /// depend on the time).
    #[inline]
    pub fn at(&self, x: f64, y: f64, time: f64) -> [f64; 2] {
        self.with_jacobian(x, y, time).0
    }

    /// The Jacobian `[[dp_x/dx, dp_x/dy], [dp_y/dx, dp_y/dy]]` at `(x, y)`, used by the adjoint
    /// of the closed-loop dynamics.
    #[inline]
    pub fn jacobian(&self, x: f64, y: f64, time: f64) -> [[f64; 2]; 2] {
        self.with_jacobian(x, y, time).1
    }

    /// The field ([`Disturbance::at`]) and its Jacobian ([`Disturbance::jacobian`]) together,
    /// each kind's formula and its derivative in one place; a gridded field gives the water
    /// velocity (the dynamics multiply it by the friction).
    #[inline]
    pub fn with_jacobian(&self, x: f64, y: f64, time: f64) -> ([f64; 2], [[f64; 2]; 2]) {
        match self {
            Disturbance::None => ([0.0, 0.0], [[0.0; 2]; 2]),
            Disturbance::Constant {
                strength,
                direction,
            } => (
                [strength * direction.cos(), strength * direction.sin()],
                [[0.0; 2]; 2],
            ),
            Disturbance::Swirl {
                strength,
                centre,
                eps,
            } => swirl(*strength, *centre, *eps, x, y),
            Disturbance::Current {
                strength,
                centre_y,
                width,
            } => current(*strength, *centre_y, *width, y),
            Disturbance::Sum { terms } => {
                terms.iter().fold(([0.0, 0.0], [[0.0; 2]; 2]), |(p, j), d| {
                    let (q, k) = d.with_jacobian(x, y, time);
                    (
                        [p[0] + q[0], p[1] + q[1]],
                        [
                            [j[0][0] + k[0][0], j[0][1] + k[0][1]],
                            [j[1][0] + k[1][0], j[1][1] + k[1][1]],
                        ],
                    )
                })
            }
            Disturbance::Gridded { data, .. } => match &data.0 {
                Some(d) => {
                    let s = d.sample(x, y, time);
                    (s.w, [[s.dx[0], s.dy[0]], [s.dx[1], s.dy[1]]])
                }
                None => ([0.0, 0.0], [[0.0; 2]; 2]),
            },
        }
    }

    /// A disc `(c, r)` holding `p(x, y, t)` ([`Disturbance::at`]) over the box `x in [x0, x1]`,
    /// `y in [y0, y1]`, `t in [t0, t1]` (`|p - c| <= r`), where one is known: the point 0 for
    /// none, the field itself for the constant field, `((c/2, 0), |c|/2)` for the horizontal
    /// current (`p_x` between 0 and `c`), the sum of the terms' discs for a sum, the disc of the
    /// node velocities around the box for a forecast ([`GriddedCurrent::velocity_bound`]);
    /// `None` for the swirl and for a forecast not yet read.
    ///
    /// [`GriddedCurrent::velocity_bound`]: crate::model::gridded::GriddedCurrent::velocity_bound
    pub fn velocity_bound(&self, x: [f64; 2], y: [f64; 2], t: [f64; 2]) -> Option<([f64; 2], f64)> {
        match self {
            Disturbance::None => Some(([0.0, 0.0], 0.0)),
            Disturbance::Constant { .. } => Some((self.at(x[0], y[0], t[0]), 0.0)),
            Disturbance::Current { strength, .. } => {
                Some(([0.5 * strength, 0.0], 0.5 * strength.abs()))
            }
            Disturbance::Swirl { .. } => None,
            Disturbance::Sum { terms } => terms.iter().try_fold(([0.0, 0.0], 0.0), |(c, r), d| {
                let (e, q) = d.velocity_bound(x, y, t)?;
                Some(([c[0] + e[0], c[1] + e[1]], r + q))
            }),
            Disturbance::Gridded { data, .. } => data.0.as_ref().map(|g| g.velocity_bound(x, y, t)),
        }
    }

    /// The land of the gridded data, once read, as an obstacle (`None`: no land, or not a
    /// gridded field).
    pub fn land(&self) -> Option<crate::model::obstacle::Obstacle> {
        match self {
            Disturbance::Gridded { data, .. } => {
                data.1
                    .clone()
                    .map(|m| crate::model::obstacle::Obstacle::Land {
                        map: crate::model::obstacle::Land(m),
                    })
            }
            _ => None,
        }
    }

    /// A [`Disturbance::Gridded`] field's settings (start time, variables, depth level) with
    /// another file, not yet read; `None` for the other kinds.
    pub fn with_file(&self, other: &Path) -> Option<Disturbance> {
        let options = self.read_options(None)?;
        Some(Disturbance::Gridded {
            file: other.to_path_buf(),
            start_time: options.start_time,
            variables: options.variables,
            depth_index: options.depth_index,
            depth_average: options.depth_average,
            shallow: options.shallow,
            checksum: None,
            data: LoadedCurrent::default(),
        })
    }

    /// How a [`Disturbance::Gridded`] field's file is read (its start time, variables and
    /// depth), a longitude/latitude grid projected about `origin` when given (else about its
    /// own centre); `None` for the other kinds.
    pub fn read_options(&self, origin: Option<[f64; 2]>) -> Option<ReadOptions> {
        match self {
            Disturbance::Gridded {
                start_time,
                variables,
                depth_index,
                depth_average,
                shallow,
                ..
            } => Some(ReadOptions {
                variables: variables.clone(),
                depth_index: *depth_index,
                start_time: start_time.clone(),
                origin,
                depth_average: *depth_average,
                shallow: *shallow,
            }),
            _ => None,
        }
    }

    /// A forecast's `start_time` (the instant of `t = 0`), `None` for the other kinds.
    pub fn start_time(&self) -> Option<&str> {
        match self {
            Disturbance::Gridded { start_time, .. } => Some(start_time),
            _ => None,
        }
    }

    /// Whether the field is a water velocity that acts through the drag (`p = kf w`).
    pub fn is_water_velocity(&self) -> bool {
        matches!(self, Disturbance::Gridded { .. })
    }

    /// The gridded data, once read.
    pub fn gridded(&self) -> Option<&GriddedCurrent> {
        match self {
            Disturbance::Gridded { data, .. } => data.0.as_deref(),
            _ => None,
        }
    }

    /// Reads a [`Disturbance::Gridded`] field's file (no-op for the other kinds): the path
    /// resolved against `base` when relative, or `replacement` (a moved copy given on the
    /// command line) instead. With a recorded checksum (a model's field), the data read must
    /// match it; the resolved path and the checksum are recorded.
    pub fn load_data(&mut self, base: &Path, replacement: Option<&Path>) -> crate::Result<()> {
        let Some(options) = self.read_options(None) else {
            return Ok(());
        };
        let Disturbance::Gridded {
            file,
            checksum,
            data,
            ..
        } = self
        else {
            return Ok(());
        };
        let path = match replacement {
            Some(r) => r.to_path_buf(),
            None if file.is_relative() => base.join(&*file),
            None => file.clone(),
        };
        if checksum.is_some() && replacement.is_none() && !path.exists() {
            return Err(crate::Error::Forecast {
                path: path.clone(),
                message: "the forecast file this model was trained on is not there: give it (or a copy of it) with --current-file".into(),
            });
        }
        let grid = crate::model::gridded::read(&path, &options)?;
        if let Some(want) = checksum.as_ref()
            && *want != grid.checksum
        {
            return Err(crate::Error::Forecast {
                path: path.clone(),
                message: format!(
                    "holds other data (checksum {}) than the file the model was trained on (checksum {want}, {}): give that file, or a copy of it, with --current-file",
                    grid.checksum,
                    file.display()
                ),
            });
        }
        *checksum = Some(grid.checksum.clone());
        if replacement.is_none() {
            *file = std::fs::canonicalize(&path)
                .or_else(|_| std::path::absolute(&path))
                .unwrap_or(path);
        }
        let land = LandMap::of(&grid).map(Arc::new);
        *data = LoadedCurrent(Some(Arc::new(grid)), land);
        Ok(())
    }

    /// Checks the parameters; the error names the field.
    pub fn validate(&self) -> crate::Result<()> {
        let finite = |name: &str, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(crate::Error::invalid(
                    format!("disturbance.{name}"),
                    format!("must be a finite number, got {}", crate::error::Num(v)),
                ))
            }
        };
        match self {
            Disturbance::None => Ok(()),
            Disturbance::Constant {
                strength,
                direction,
            } => {
                finite("strength", *strength)?;
                finite("direction", *direction)
            }
            Disturbance::Swirl {
                strength,
                centre,
                eps,
            } => {
                finite("strength", *strength)?;
                finite("centre[0]", centre[0])?;
                finite("centre[1]", centre[1])?;
                if !(eps.is_finite() && *eps >= 0.0) {
                    return Err(crate::Error::invalid(
                        "disturbance.eps",
                        format!("must be finite and >= 0, got {}", crate::error::Num(*eps)),
                    ));
                }
                Ok(())
            }
            Disturbance::Current {
                strength,
                centre_y,
                width,
            } => {
                finite("strength", *strength)?;
                finite("centre_y", *centre_y)?;
                if !(width.is_finite() && *width != 0.0) {
                    return Err(crate::Error::invalid(
                        "disturbance.width",
                        format!("must be finite and non-zero, got {}", crate::error::Num(*width)),
                    ));
                }
                Ok(())
            }
            Disturbance::Sum { terms } if terms.is_empty() => Err(crate::Error::invalid(
                "disturbance.terms",
                "a sum needs at least one term (or use kind = \"none\")",
            )),
            Disturbance::Sum { terms } => terms.iter().try_for_each(|t| {
                if t.is_water_velocity() {
                    return Err(crate::Error::invalid(
                        "disturbance.terms",
                        "a gridded field cannot be a term of a sum (it is a water velocity, the others accelerations)",
                    ));
                }
                t.validate()
            }),
            Disturbance::Gridded {
                start_time, data, ..
            } => {
                crate::model::gridded::time::parse_instant(start_time)
                    .map_err(|e| crate::Error::invalid("disturbance.start_time", e))?;
                // The data is read where a configuration is assembled or a model loaded
                // (`load_data`); a model's stored configuration is checked without it.
                let _ = data;
                Ok(())
            }
        }
    }
}

/// The swirl (eq. 3) and its Jacobian at `(x, y)`: with `(dx, dy) = (x, y) - centre` and
/// `r = sqrt(dx^2 + dy^2 + eps)`, `p = ((k dy + eps) / r, -(k dx + eps) / r)`; each row of the
/// Jacobian is `dp_i = k e_i' / r - n_i (dx, dy) / r^3` (`n_i` the numerator of `p_i`).
fn swirl(strength: f64, centre: [f64; 2], eps: f64, x: f64, y: f64) -> ([f64; 2], [[f64; 2]; 2]) {
    let (dx, dy) = (x - centre[0], y - centre[1]);
    let r2 = dx * dx + dy * dy + eps;
    let r = r2.sqrt();
    let r3 = r2 * r;
    let nx = strength * dy + eps; // numerator of p_x
    let ny = -(strength * dx + eps); // numerator of p_y
    (
        [nx / r, ny / r],
        [
            [-nx * dx / r3, strength / r - nx * dy / r3],
            [-strength / r - ny * dx / r3, -ny * dy / r3],
        ],
    )
}

/// The current (eq. 4) and its Jacobian at height `y`: `p = (k exp(-u^2), 0)` with
/// `u = (y - centre_y) / width`, so `dp_x/dy = -2 u p_x / width`.
fn current(strength: f64, centre_y: f64, width: f64, y: f64) -> ([f64; 2], [[f64; 2]; 2]) {
    let u = (y - centre_y) / width;
    let px = strength * (-u * u).exp();
    ([px, 0.0], [[0.0, px * (-2.0 * u / width)], [0.0, 0.0]])
}

#[cfg(test)]
mod tests;
