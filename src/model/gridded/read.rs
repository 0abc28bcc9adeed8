//! Reading a CF-NetCDF forecast into a [`GriddedCurrent`]: its axes, times, velocity at one
//! level, land and checksum, every defect named by variable or attribute.

use super::cf::*;
use super::*;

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
    // A dimension's coordinate variable and its units (`role` says what it holds).
    let with_units = |name: &str, role: &str| -> Result<(netcdf_reader::NcVariable, String)> {
        let var = coord_var(name).ok_or_else(|| {
            forecast(
                path,
                format!("dimension `{name}` of `{un}` has no coordinate variable ({role})"),
            )
        })?;
        let units = text_attr(&var, "units").ok_or_else(|| {
            forecast(
                path,
                format!("{role} coordinate `{name}` has no `units` attribute"),
            )
        })?;
        Ok((var, units))
    };
    // Time.
    let (tvar, tunits) = with_units(tname, "time")?;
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
    let axis_units = |name: &str, role: &str| -> Result<(Vec<f64>, String)> {
        let (_, units) = with_units(name, role)?;
        Ok((coordinate(&file, name, path)?, units))
    };
    let (xs, xu) = axis_units(xname, "x")?;
    let (ys, yu) = axis_units(yname, "y")?;
    let (mut x, mut y, projection) = if is_degrees(&xu) && is_degrees(&yu) {
        let [lon0, lat0] = options.origin.unwrap_or([
            0.5 * (xs[0] + xs[xs.len() - 1]),
            0.5 * (ys[0] + ys[ys.len() - 1]),
        ]);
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
    if options.depth_average.is_some() && options.depth_index.is_some() {
        return Err(Error::invalid(
            "disturbance.depth_average",
            "averages over a range of depths; leave out disturbance.depth_index (one level) or the range",
        ));
    }
    let depth_index = if n == 4 && options.depth_average.is_none() {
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
    let read_all = |name: &str, scale: f64| -> Result<Vec<f64>> {
        let a = file
            .read_variable_unpacked_masked(name)
            .map_err(|e| forecast(path, format!("cannot read `{name}`: {e}")))?;
        Ok(a.iter().map(|v| v * scale).collect())
    };
    let (ua, va) = (read_all(&un, uscale)?, read_all(&vn, vscale)?);
    let (mut uu, mut vv, shallow) = match options.depth_average {
        Some(range) => {
            let z = match (n, coord_var(&dims[1])) {
                (4, Some(_)) => coordinate(&file, &dims[1], path)?,
                _ => {
                    return Err(forecast(
                        path,
                        format!(
                            "disturbance.depth_average needs depth levels, but `{un}` has no depth coordinate"
                        ),
                    ));
                }
            };
            super::depth::average(&ua, &va, (nt, ny, nx), &z, range, options.shallow)
                .map_err(|e| forecast(path, e))?
        }
        None => {
            let level = depth_index.unwrap_or(0);
            let pick = |all: &[f64]| -> Vec<f64> {
                (0..nt)
                    .flat_map(|k| {
                        let base = (k * nz + level) * ny * nx;
                        all[base..base + ny * nx].iter().copied()
                    })
                    .collect()
            };
            (pick(&ua), pick(&va), vec![false; ny * nx])
        }
    };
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
    // Too shallow for the depth average: an obstacle, whatever the mask says.
    for (l, s) in land.iter_mut().zip(&shallow) {
        *l |= *s;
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
        mapping: super::mapping::mapping_of(&file, &uvar, projection),
        variables: [un, vn],
        depth_index,
        checksum,
    })
}
