//! Longitude/latitude and the problem's metres: the forecast's own CF `grid_mapping`
//! (polar stereographic, Lambert conformal conic, Mercator, transverse Mercator, through the
//! pure-Rust `proj4rs`), or, for a longitude/latitude grid, the equirectangular plane the
//! reader puts it in ([`super::Projection::Equirectangular`]).

use super::cf::text_attr;
use super::{EARTH_RADIUS, Projection};
use crate::{Error, Result};
use netcdf_reader::{NcFile, NcVariable};
use proj4rs::Proj;
use serde::{Deserialize, Serialize};

/// How a forecast's plane maps to the Earth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum GeoMapping {
    /// A projected grid: the problem's metres are the projection's (`x = X * unit`), and the
    /// projection is the PROJ string made from the file's CF `grid_mapping` attributes.
    Projected {
        /// The PROJ string (`+proj=stere +lat_0=90 +lon_0=70 +lat_ts=60 +R=6371000 ...`).
        proj: String,
        /// The variable it was made from (`projection_stere`).
        variable: String,
    },
    /// A longitude/latitude grid in the equirectangular plane about `(lon0, lat0)`:
    /// `lon = lon0 + x / (R cos lat0)`, `lat = lat0 + y / R` (radians), `R` = [`EARTH_RADIUS`].
    Equirectangular {
        /// Longitude of the origin (degrees east).
        lon0: f64,
        /// Latitude of the origin (degrees north).
        lat0: f64,
    },
}

/// The parameters of a PROJ string that give the Earth's shape (`+a=`, `+b=`, `+R=`, `+rf=`,
/// `+ellps=`).
fn shape_of(proj: &str) -> Vec<&str> {
    proj.split_whitespace()
        .filter(|t| {
            ["+a=", "+b=", "+R=", "+rf=", "+ellps="]
                .iter()
                .any(|k| t.starts_with(k))
        })
        .collect()
}

/// The longitudes and latitudes of a PROJ `longlat` system on the same Earth as `proj`.
fn geographic(proj: &str) -> String {
    format!("+proj=longlat {}", shape_of(proj).join(" "))
}

fn build(proj: &str) -> Result<Proj> {
    Proj::from_proj_string(proj).map_err(|e| {
        Error::invalid(
            "disturbance.file",
            format!("the grid mapping `{proj}` is not usable: {e}"),
        )
    })
}

impl GeoMapping {
    /// The problem's `(x, y)` (m) of the point at longitude `lon`, latitude `lat` (degrees).
    pub fn to_plane(&self, lon: f64, lat: f64) -> Result<[f64; 2]> {
        check_lonlat(lon, lat)?;
        match self {
            GeoMapping::Equirectangular { lon0, lat0 } => {
                let rad = std::f64::consts::PI / 180.0;
                let dlon = (lon - lon0 + 540.0).rem_euclid(360.0) - 180.0;
                Ok([
                    EARTH_RADIUS * (lat0 * rad).cos() * dlon * rad,
                    EARTH_RADIUS * (lat - lat0) * rad,
                ])
            }
            GeoMapping::Projected { proj, .. } => {
                let (src, dst) = (build(&geographic(proj))?, build(proj)?);
                let mut p = (lon.to_radians(), lat.to_radians(), 0.0);
                proj4rs::transform::transform(&src, &dst, &mut p).map_err(|e| {
                    Error::invalid(
                        "position",
                        format!("({lon}, {lat}) cannot be projected: {e}"),
                    )
                })?;
                Ok([p.0, p.1])
            }
        }
    }

    /// The longitude and latitude (degrees; longitude in `[-180, 180)`) of the problem's
    /// point `(x, y)` (m): the inverse of [`GeoMapping::to_plane`].
    pub fn to_lonlat(&self, x: f64, y: f64) -> Result<[f64; 2]> {
        let wrap = |d: f64| (d + 540.0).rem_euclid(360.0) - 180.0;
        match self {
            GeoMapping::Equirectangular { lon0, lat0 } => {
                let rad = std::f64::consts::PI / 180.0;
                Ok([
                    wrap(lon0 + x / (EARTH_RADIUS * (lat0 * rad).cos()) / rad),
                    lat0 + y / EARTH_RADIUS / rad,
                ])
            }
            GeoMapping::Projected { proj, .. } => {
                let (src, dst) = (build(proj)?, build(&geographic(proj))?);
                let mut p = (x, y, 0.0);
                proj4rs::transform::transform(&src, &dst, &mut p).map_err(|e| {
                    Error::invalid(
                        "position",
                        format!("({x}, {y}) m has no longitude/latitude: {e}"),
                    )
                })?;
                Ok([wrap(p.0.to_degrees()), p.1.to_degrees()])
            }
        }
    }
}

/// A point as a user gives it: in the problem's plane `(x, y)` (m), or as longitude and
/// latitude (degrees), which the forecast's map turns into the plane's metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Position {
    /// `(x, y)` in metres.
    Plane([f64; 2]),
    /// `(lon, lat)` in degrees.
    LonLat([f64; 2]),
}

impl Position {
    /// The point in the plane (m): as given, or through `map` (the forecast's, or why it has
    /// none), refused naming `name` when there is no map.
    pub fn in_plane(self, map: Option<Result<&GeoMapping>>, name: &str) -> Result<[f64; 2]> {
        match self {
            Position::Plane(p) => Ok(p),
            Position::LonLat([lon, lat]) => {
                let map = map.ok_or_else(|| {
                    Error::invalid(
                        name,
                        format!(
                            "lon={lon},lat={lat}: a position in longitude/latitude needs a forecast with a map projection; give X,Y in metres for this field"
                        ),
                    )
                })?;
                let at = |e: Error| Error::invalid(name, format!("lon={lon},lat={lat}: {e}"));
                map.map_err(at)?.to_plane(lon, lat).map_err(at)
            }
        }
    }
}

/// Refuses a longitude outside `[-360, 360]` or a latitude outside `[-90, 90]`.
pub fn check_lonlat(lon: f64, lat: f64) -> Result<()> {
    for (name, value, limit, what) in [
        ("lon", lon, 360.0, "a longitude in degrees"),
        ("lat", lat, 90.0, "a latitude in [-90, 90] degrees"),
    ] {
        if !(value.is_finite() && value.abs() <= limit) {
            return Err(Error::invalid(
                name,
                format!("must be {what}, got {}", crate::error::Num(value)),
            ));
        }
    }
    Ok(())
}

/// A numeric attribute of `var`.
fn number(var: &NcVariable, name: &str) -> Option<f64> {
    var.attribute(name)?.value.as_f64()
}

/// The Earth of a CF grid mapping as PROJ parameters: `earth_radius`, or `semi_major_axis`
/// with `semi_minor_axis` or `inverse_flattening`; failing those, the shape in the file's own
/// PROJ string (`proj4`, `proj4_string`, `proj4text`); failing that, WGS 84.
fn earth(var: &NcVariable) -> String {
    if let Some(r) = number(var, "earth_radius") {
        return format!("+R={r}");
    }
    if let Some(a) = number(var, "semi_major_axis") {
        return match (
            number(var, "semi_minor_axis"),
            number(var, "inverse_flattening"),
        ) {
            (Some(b), _) => format!("+a={a} +b={b}"),
            (None, Some(rf)) if rf > 0.0 => format!("+a={a} +rf={rf}"),
            _ => format!("+R={a}"),
        };
    }
    for key in ["proj4", "proj4_string", "proj4text", "proj4_params"] {
        if let Some(text) = text_attr(var, key) {
            let shape = shape_of(&text);
            // `+e=0` with `+a` is a sphere of radius `a`.
            if !shape.is_empty() {
                let sphere = text.split_whitespace().any(|t| t == "+e=0" || t == "+es=0");
                return match (sphere, shape.as_slice()) {
                    (true, [a]) if a.starts_with("+a=") => format!("+R={}", &a[3..]),
                    _ => shape.join(" "),
                };
            }
        }
    }
    "+ellps=WGS84".into()
}

/// The PROJ string of a CF grid-mapping variable; `Err` names what is missing.
pub(super) fn proj_string(var: &NcVariable) -> std::result::Result<String, String> {
    let name = text_attr(var, "grid_mapping_name")
        .ok_or_else(|| format!("`{}` has no `grid_mapping_name`", var.name()))?;
    let need =
        |key: &str| number(var, key).ok_or_else(|| format!("`{}:{key}` is missing", var.name()));
    let offsets = format!(
        "+x_0={} +y_0={}",
        number(var, "false_easting").unwrap_or(0.0),
        number(var, "false_northing").unwrap_or(0.0)
    );
    let parallels = var
        .attribute("standard_parallel")
        .and_then(|a| a.value.as_f64_vec())
        .unwrap_or_default();
    let scale_or_parallel = |scale_key: &str| match (parallels.first(), number(var, scale_key)) {
        (Some(p), _) => Ok(format!("+lat_ts={p}")),
        (None, Some(k)) => Ok(format!("+k_0={k}")),
        (None, None) => Err(format!(
            "`{}` has neither `standard_parallel` nor `{scale_key}`",
            var.name()
        )),
    };
    let body = match name.as_str() {
        "polar_stereographic" => format!(
            "+proj=stere +lat_0={} +lon_0={} {}",
            need("latitude_of_projection_origin")?,
            need("straight_vertical_longitude_from_pole")
                .or_else(|_| need("longitude_of_projection_origin"))?,
            scale_or_parallel("scale_factor_at_projection_origin")?
        ),
        "lambert_conformal_conic" => {
            let (p1, p2) = match parallels.as_slice() {
                [p] => (*p, *p),
                [p1, p2, ..] => (*p1, *p2),
                [] => return Err(format!("`{}:standard_parallel` is missing", var.name())),
            };
            format!(
                "+proj=lcc +lat_1={p1} +lat_2={p2} +lat_0={} +lon_0={}",
                need("latitude_of_projection_origin")?,
                need("longitude_of_central_meridian")?
            )
        }
        "mercator" => format!(
            "+proj=merc +lon_0={} {}",
            need("longitude_of_projection_origin")?,
            scale_or_parallel("scale_factor_at_projection_origin")?
        ),
        "transverse_mercator" => format!(
            "+proj=tmerc +lat_0={} +lon_0={} +k_0={}",
            need("latitude_of_projection_origin")?,
            need("longitude_of_central_meridian")?,
            need("scale_factor_at_central_meridian")?
        ),
        other => {
            return Err(format!(
                "`{}:grid_mapping_name` is `{other}`, which this tool does not convert (polar_stereographic, lambert_conformal_conic, mercator and transverse_mercator are)",
                var.name()
            ));
        }
    };
    Ok(format!("{body} {offsets} {} +units=m", earth(var)))
}

/// The geographic mapping of a file read with `projection`, its velocity variable `velocity`:
/// `Ok(None)` for a projected grid without a usable `grid_mapping` (the reason, for lon/lat
/// input to name, is the `Err` of [`GeoMapping`]'s absence: see [`mapping_of`]).
pub(super) fn mapping_of(
    file: &NcFile,
    velocity: &NcVariable,
    projection: Projection,
) -> std::result::Result<GeoMapping, String> {
    match projection {
        Projection::Equirectangular { lon0, lat0 } => {
            Ok(GeoMapping::Equirectangular { lon0, lat0 })
        }
        Projection::Projected { .. } => {
            let name = text_attr(velocity, "grid_mapping").ok_or_else(|| {
                format!(
                    "`{}` has no `grid_mapping` attribute, so its projected x/y cannot be turned into longitude/latitude",
                    velocity.name()
                )
            })?;
            let var = file
                .variable(&name)
                .map_err(|_| format!("the grid mapping variable `{name}` is not in the file"))?;
            Ok(GeoMapping::Projected {
                proj: proj_string(var)?,
                variable: name,
            })
        }
    }
}

#[cfg(test)]
mod tests;
