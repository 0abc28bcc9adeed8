//! The CF conventions as the reader applies them: text attributes, the role of a coordinate
//! (time, depth, y, x), length and speed units, and finding the velocity variables.

use super::ReadOptions;
use crate::{Error, Result};
use netcdf_reader::{NcAttrValue, NcFile, NcVariable};
use std::path::Path;

/// Shorthand for [`Error::Forecast`].
pub(super) fn forecast(path: &Path, message: impl Into<String>) -> Error {
    Error::Forecast {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// A text attribute of a variable, trimmed.
pub(super) fn text_attr(var: &NcVariable, name: &str) -> Option<String> {
    match &var.attribute(name)?.value {
        NcAttrValue::Chars(s) => Some(s.trim_matches(char::from(0)).trim().to_string()),
        NcAttrValue::Strings(v) => v.first().map(|s| s.trim().to_string()),
        _ => None,
    }
}

/// The role of a coordinate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Axis {
    Time,
    Depth,
    Y,
    X,
}

/// A horizontal axis named by `[name, letter, compass]` (`["latitude", "y", "n"]`): the
/// standard name `name`, `projection_{letter}_coordinate` or `grid_{name}`, the axis `LETTER`,
/// or units `degrees_{compass}...` / `degree_{compass}...`.
fn horizontal(sn: &str, axis: &str, units: &str, [name, letter, compass]: [&str; 3]) -> bool {
    sn == name
        || sn == format!("projection_{letter}_coordinate")
        || sn == format!("grid_{name}")
        || axis.eq_ignore_ascii_case(letter)
        || units.starts_with(&format!("degrees_{compass}"))
        || units.starts_with(&format!("degree_{compass}"))
}

/// The role of a dimension from its coordinate variable (`axis`, `standard_name`, `units`),
/// `None` when it says nothing.
pub(super) fn axis_of(var: &NcVariable) -> Option<Axis> {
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
    } else if horizontal(&sn, &axis, &units, ["latitude", "y", "n"]) {
        Some(Axis::Y)
    } else if horizontal(&sn, &axis, &units, ["longitude", "x", "e"]) {
        Some(Axis::X)
    } else {
        None
    }
}

/// Metres per unit of a length unit (`m`, `meter(s)`, `metre(s)`, `km`, `kilometer(s)`, ...).
pub(super) fn length_unit(units: &str) -> Option<f64> {
    match units.trim().to_ascii_lowercase().as_str() {
        "m" | "meter" | "meters" | "metre" | "metres" => Some(1.0),
        "km" | "kilometer" | "kilometers" | "kilometre" | "kilometres" => Some(1000.0),
        _ => None,
    }
}

/// Whether a unit is degrees (of longitude or latitude).
pub(super) fn is_degrees(units: &str) -> bool {
    let u = units.trim().to_ascii_lowercase();
    u.starts_with("degree") || u == "deg"
}

/// Metres per second per unit of a velocity unit.
pub(super) fn speed_unit(units: &str) -> Option<f64> {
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
pub(super) fn find_velocity(
    file: &NcFile,
    options: &ReadOptions,
    path: &Path,
) -> Result<[String; 2]> {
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
pub(super) fn coordinate(file: &NcFile, name: &str, path: &Path) -> Result<Vec<f64>> {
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
