//! States files: initial states read from CSV (`x,y,vx,vy`, or `x,y` for a kinematic
//! vehicle), checked line by line, and written back; the warning for states outside the
//! network's training box.

use crate::model::gridded::GeoMapping;
use crate::model::vehicle::State;
use crate::{Error, Result};
use std::path::Path;

/// The most states a CSV may hold (an evaluation keeps two trajectories of 80 kB per state).
pub const MAX_STATES: usize = 100_000;
/// The largest magnitude of a state's coordinate (m) or velocity (m/s) in a CSV: 10^8 m, more
/// than any projected coordinate on Earth (forecast grids such as NorKyst-800 place their
/// nodes millions of metres from the projection's origin).
pub const MAX_STATE_MAGNITUDE: f64 = 1e8;
/// The largest states CSV read (1 GiB).
pub const MAX_CSV_BYTES: u64 = 1 << 30;

/// Reads initial states from a CSV with a header naming the columns `x,y,vx,vy` (any order;
/// `lon,lat` in place of `x,y` with [`read_initial_states_mapped`];
/// without `vx,vy`, velocities 0: a kinematic vehicle's `x,y`; other columns allowed, each named once; every row as many fields as the header; a leading
/// byte-order mark ignored). Limits: [`MAX_CSV_BYTES`], [`MAX_STATES`],
/// [`MAX_STATE_MAGNITUDE`]. Errors name the file, the line and the column.
pub fn read_initial_states(path: &Path) -> Result<Vec<State>> {
    Ok(read_initial_states_with_lines(path)?.0)
}

/// As [`read_initial_states`], with the line number of each state.
pub fn read_initial_states_with_lines(path: &Path) -> Result<(Vec<State>, Vec<usize>)> {
    read_initial_states_mapped(path, None)
}

/// As [`read_initial_states_with_lines`], positions also in the columns `lon,lat` (degrees)
/// in place of `x,y`, turned into the problem's metres by `map` (the forecast's); refused
/// without one.
pub fn read_initial_states_mapped(
    path: &Path,
    map: Option<&GeoMapping>,
) -> Result<(Vec<State>, Vec<usize>)> {
    let size = std::fs::metadata(path)
        .map_err(|e| Error::io(path, e))?
        .len();
    if size > MAX_CSV_BYTES {
        return Err(Error::Csv {
            path: path.to_path_buf(),
            line: 1,
            message: format!(
                "the file is {size} bytes, more than the {MAX_CSV_BYTES} a states file may have"
            ),
        });
    }
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse_initial_states_mapped(&text, path, map)
}

/// As [`read_initial_states`], from text; `origin` names the source in errors.
pub fn parse_initial_states(text: &str, origin: &Path) -> Result<Vec<State>> {
    Ok(parse_initial_states_with_lines(text, origin)?.0)
}

/// As [`parse_initial_states`], with the line number of each state.
pub fn parse_initial_states_with_lines(
    text: &str,
    origin: &Path,
) -> Result<(Vec<State>, Vec<usize>)> {
    parse_initial_states_mapped(text, origin, None)
}

/// As [`read_initial_states_mapped`], from text.
pub fn parse_initial_states_mapped(
    text: &str,
    origin: &Path,
    map: Option<&GeoMapping>,
) -> Result<(Vec<State>, Vec<usize>)> {
    let err = |line: usize, message: String| Error::Csv {
        path: origin.to_path_buf(),
        line,
        message,
    };
    // A byte-order mark (as some spreadsheet programs write) is not part of the header.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines
        .next()
        .ok_or_else(|| err(1, "empty file: expected a header `x,y,vx,vy`".into()))?;
    let names: Vec<&str> = header.split(',').map(|s| s.trim()).collect();
    if let Some((k, n)) = names
        .iter()
        .enumerate()
        .find(|(k, n)| names[..*k].contains(n))
    {
        return Err(err(
            1,
            format!(
                "column `{n}` appears twice in the header (fields {} and {})",
                names.iter().position(|m| m == n).unwrap_or(0) + 1,
                k + 1
            ),
        ));
    }
    // Positions are required; the velocity columns come as a pair or not at all (a
    // kinematic vehicle's states, or a dynamic vehicle at rest).
    let position_only = !names.contains(&"vx") && !names.contains(&"vy");
    // Longitude/latitude in place of x, y (a file with x,y too is read in metres).
    let geo = names.contains(&"lon") && names.contains(&"lat") && !names.contains(&"x");
    let map = match (geo, map) {
        (true, None) => {
            return Err(err(
                1,
                "columns lon,lat need the model's forecast map (a model trained in a forecast whose file has a CF grid_mapping); give x,y in metres otherwise".into(),
            ));
        }
        (true, Some(m)) => Some(m),
        (false, _) => None,
    };
    let wanted: &[&str] = match (position_only, geo) {
        (true, false) => &["x", "y"],
        (false, false) => &["x", "y", "vx", "vy"],
        (true, true) => &["lon", "lat"],
        (false, true) => &["lon", "lat", "vx", "vy"],
    };
    let mut cols = [0usize; 4];
    for (k, want) in wanted.iter().enumerate() {
        cols[k] = names.iter().position(|n| n == want).ok_or_else(|| {
            err(
                1,
                format!(
                    "missing column `{want}` in header `{header}` (expected columns x,y,vx,vy, or x,y for a kinematic vehicle)"
                ),
            )
        })?;
    }
    let mut states = Vec::new();
    let mut numbers = Vec::new();
    for (i, line) in lines {
        let fields: Vec<&str> = line.split(',').map(|s| s.trim()).collect();
        if states.len() >= MAX_STATES {
            return Err(err(i + 1, format!("more than {MAX_STATES} states")));
        }
        let mut s = [0.0; 4];
        for (k, name) in wanted.iter().enumerate() {
            let raw = fields.get(cols[k]).ok_or_else(|| {
                err(
                    i + 1,
                    format!(
                        "column `{name}` is missing: the row has {} fields",
                        fields.len()
                    ),
                )
            })?;
            let v: f64 = raw
                .parse()
                .map_err(|_| err(i + 1, format!("column `{name}`: `{raw}` is not a number")))?;
            if !(v.is_finite() && v.abs() <= MAX_STATE_MAGNITUDE) {
                return Err(err(
                    i + 1,
                    format!(
                        "column `{name}`: `{raw}` is not a finite number within ±{MAX_STATE_MAGNITUDE:e} (m, m/s)"
                    ),
                ));
            }
            s[k] = v;
        }
        if let Some(m) = map {
            let [x, y] = m
                .to_plane(s[0], s[1])
                .map_err(|e| err(i + 1, format!("columns `lon`, `lat`: {e}")))?;
            (s[0], s[1]) = (x, y);
        }
        if fields.len() != names.len() {
            return Err(err(
                i + 1,
                format!(
                    "the row has {} fields but the header names {} columns",
                    fields.len(),
                    names.len()
                ),
            ));
        }
        states.push(s);
        numbers.push(i + 1);
    }
    if states.is_empty() {
        return Err(err(2, "no states after the header".into()));
    }
    Ok((states, numbers))
}

/// Indices of states outside a training box (positions in `position`, `[[x_lo, x_hi],
/// [y_lo, y_hi]]`, velocities in `velocity`).
pub fn outside_domain(states: &[State], position: [[f64; 2]; 2], velocity: [f64; 2]) -> Vec<usize> {
    let inside = |v: f64, r: [f64; 2]| v >= r[0] && v <= r[1];
    states
        .iter()
        .enumerate()
        .filter(|(_, s)| {
            !(inside(s[0], position[0])
                && inside(s[1], position[1])
                && inside(s[2], velocity)
                && inside(s[3], velocity))
        })
        .map(|(i, _)| i)
        .collect()
}

/// A warning naming the states (index and CSV line) that lie outside the box the network was
/// trained on (`config`'s sampling box, the authors' when `None`); `None` when all lie inside.
pub fn outside_domain_warning(
    states: &[State],
    config: Option<&crate::config::Config>,
    origin: &str,
) -> Option<String> {
    let s = config.map(|c| c.sampling).unwrap_or_default();
    let pos = s.position_box();
    let out = outside_domain(states, pos, s.velocity);
    if out.is_empty() {
        return None;
    }
    let list: Vec<String> = out
        .iter()
        .take(10)
        .map(|i| format!("#{i} (line {})", i + 2))
        .collect();
    Some(format!(
        "{origin}: {} state(s) lie outside the training domain x in {:?}, y in {:?}, vx,vy in {:?}: {}{}; the network was not trained there",
        out.len(),
        pos[0],
        pos[1],
        s.velocity,
        list.join(", "),
        if out.len() > 10 { ", ..." } else { "" }
    ))
}

/// Positions as CSV (`x,y`, full precision): a kinematic vehicle's initial states.
pub fn positions_csv(states: &[State]) -> String {
    let mut text = String::from("x,y\n");
    for st in states {
        text.push_str(&format!("{:.17},{:.17}\n", st[0], st[1]));
    }
    text
}

/// Initial states as CSV (`x,y,vx,vy`, full precision), as [`read_initial_states`] reads them.
pub fn states_csv(states: &[State]) -> String {
    let mut text = String::from("x,y,vx,vy\n");
    for st in states {
        text.push_str(&format!(
            "{:.17},{:.17},{:.17},{:.17}\n",
            st[0], st[1], st[2], st[3]
        ));
    }
    text
}

/// Initial states as CSV in longitude/latitude through `map`: `lon,lat` (degrees, 1e-9) for
/// positions only, else `lon,lat,vx,vy`, as [`read_initial_states_mapped`] reads them back.
pub fn lonlat_csv(states: &[State], map: &GeoMapping, positions_only: bool) -> Result<String> {
    let mut text = String::from(if positions_only {
        "lon,lat\n"
    } else {
        "lon,lat,vx,vy\n"
    });
    for st in states {
        let [lon, lat] = map.to_lonlat(st[0], st[1])?;
        text.push_str(&format!("{lon:.9},{lat:.9}"));
        if !positions_only {
            text.push_str(&format!(",{:.17},{:.17}", st[2], st[3]));
        }
        text.push('\n');
    }
    Ok(text)
}

#[cfg(test)]
mod tests;
