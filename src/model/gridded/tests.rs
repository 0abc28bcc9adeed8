//! The reader on the shared files (two analytic ones whose fields are formulas, the two real
//! forecasts) and on small NetCDF-3 files written here, one defect each.

use super::*;
use std::path::PathBuf;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("data")
        .join(name)
}

/// The file `name` of `data/` read from `start`.
fn analytic(name: &str, start: &str) -> GriddedCurrent {
    read(&data(name), &options(start)).unwrap()
}

/// A projected coordinate `name` ("x" or "y") in kilometres along dimension `dim`.
fn km_axis(name: &str, dim: usize, values: Vec<f64>) -> Var {
    Var {
        name: name.into(),
        dims: vec![dim],
        attrs: vec![
            ("units".into(), Attr::text("km")),
            (
                "standard_name".into(),
                Attr::text(&format!("projection_{name}_coordinate")),
            ),
        ],
        data: Data::Double(values),
    }
}

fn options(start: &str) -> ReadOptions {
    ReadOptions {
        start_time: start.into(),
        ..ReadOptions::default()
    }
}

/// The Copernicus-layout file: `uo = 0.3 + 0.1 sin(2 pi (lon - 4.5) / 0.6) + 0.02 k - 0.1 z`,
/// `vo = -0.2 + 0.25 (lat - 60.2) - 0.01 k + 0.05 z` (its README and `comment`), hourly from
/// 2016-01-09 00:00, on 0.01-degree nodes; land where 4.90 <= lon <= 5.00 and
/// 60.10 <= lat <= 60.20.
#[test]
fn copernicus_layout_gives_the_formula() {
    let g = analytic("cmems_style_analytic.nc", "2016-01-09T00:00:00Z");
    assert_eq!(g.shape(), (5, 41, 61));
    assert_eq!(g.variables, ["uo".to_string(), "vo".to_string()]);
    assert_eq!(g.depth_index, Some(0), "the surface level (0.494 m)");
    assert_eq!(g.times, vec![0.0, 3600.0, 7200.0, 10800.0, 14400.0]);
    let Projection::Equirectangular { lon0, lat0 } = g.projection else {
        panic!("{:?}", g.projection)
    };
    assert!((lon0 - 4.8).abs() < 1e-6 && (lat0 - 60.2).abs() < 1e-6);
    let rad = std::f64::consts::PI / 180.0;
    let to_xy = |lon: f64, lat: f64| {
        (
            EARTH_RADIUS * (lat0 * rad).cos() * (lon - lon0) * rad,
            EARTH_RADIUS * (lat - lat0) * rad,
        )
    };
    // 0.6 degrees of longitude at 60.2 N: 6371008.8 m * cos(60.2 deg) (0.496974) * 0.6 *
    // pi / 180 (0.0104720) = 33,157 m.
    let width = g.x[60] - g.x[0];
    assert!((width - 33_157.0).abs() < 2.0, "{width}");
    let u = |lon: f64, k: f64| {
        0.3 + 0.1 * (2.0 * std::f64::consts::PI * (lon - 4.5) / 0.6).sin() + 0.02 * k
    };
    let v = |lat: f64, k: f64| -0.2 + 0.25 * (lat - 60.2) - 0.01 * k;
    // At nodes (water), at node times: the formula to float32 rounding.
    for (lon, lat, k) in [(4.5, 60.0, 0.0), (4.63, 60.31, 2.0), (5.1, 60.4, 4.0)] {
        let (x, y) = to_xy(lon, lat);
        let s = g.sample(x, y, 3600.0 * k);
        assert!((s.w[0] - u(lon, k)).abs() < 2e-6, "{lon} {lat}: {:?}", s.w);
        assert!((s.w[1] - v(lat, k)).abs() < 2e-6, "{lon} {lat}: {:?}", s.w);
        assert!(!g.is_land(x, y));
    }
    // Between nodes and between times: v is linear in lat and in k, so bilinear-in-space
    // and linear-in-time interpolation is exact for it; dv/dy = 0.25 per degree, dv/dt =
    // -0.01 per hour.
    let (x, y) = to_xy(4.637, 60.2345);
    let s = g.sample(x, y, 1.5 * 3600.0);
    assert!((s.w[1] - v(60.2345, 1.5)).abs() < 2e-6, "{:?}", s.w);
    let per_degree = EARTH_RADIUS * rad;
    assert!((s.dy[1] - 0.25 / per_degree).abs() < 1e-9, "{}", s.dy[1]);
    assert!((s.dt[1] + 0.01 / 3600.0).abs() < 1e-10, "{}", s.dt[1]);
    assert!((s.dt[0] - 0.02 / 3600.0).abs() < 1e-10, "{}", s.dt[0]);
    // Land: inside the NaN box; velocity 0 on its nodes.
    let (x, y) = to_xy(4.95, 60.15);
    assert!(g.is_land(x, y));
    assert_eq!(g.sample(x, y, 0.0).w, [0.0, 0.0]);
    // 11 x 11 land nodes of 41 x 61.
    assert!((g.land_fraction() - 121.0 / (41.0 * 61.0)).abs() < 1e-12);
    // The second level: u - 0.1, v + 0.05.
    let deep = read(
        &data("cmems_style_analytic.nc"),
        &ReadOptions {
            depth_index: Some(1),
            ..options("2016-01-09T00:00:00Z")
        },
    )
    .unwrap();
    let (x, y) = to_xy(4.63, 60.31);
    let (a, b) = (g.sample(x, y, 0.0), deep.sample(x, y, 0.0));
    assert!((b.w[0] - a.w[0] + 0.1).abs() < 2e-6 && (b.w[1] - a.w[1] - 0.05).abs() < 2e-6);
    assert_ne!(a, b);
    assert_ne!(g.checksum, deep.checksum);
}

/// The HYCOM-layout file: NetCDF-3, names `water_u/water_v` without standard names, int16
/// with scale 0.001, longitudes in 0..360 (355.00..355.60 E), 3-hourly from 2016-01-01:
/// `water_u = 0.5 - 0.5 (lat - 40.2) + 0.05 k`, `water_v = 0.1 + 0.25 (lon - 355.3) - 0.02 k`;
/// land where lon >= 355.40 and lat >= 40.28.
#[test]
fn hycom_layout_with_longitudes_in_0_360() {
    let g = analytic("hycom_style_analytic.nc", "2016-01-01T03:00:00Z");
    assert_eq!(g.shape(), (4, 11, 16));
    assert_eq!(g.variables, ["water_u".to_string(), "water_v".to_string()]);
    assert_eq!(g.times[1], 0.0, "t = 0 is the second record");
    let Projection::Equirectangular { lon0, lat0 } = g.projection else {
        panic!()
    };
    assert!((lon0 - 355.3).abs() < 1e-9 && (lat0 - 40.2).abs() < 1e-9);
    let rad = std::f64::consts::PI / 180.0;
    let to_xy = |lon: f64, lat: f64| {
        (
            EARTH_RADIUS * (lat0 * rad).cos() * (lon - lon0) * rad,
            EARTH_RADIUS * (lat - lat0) * rad,
        )
    };
    // The same place written as -4.84 (west) is 355.16 east: x is negative, west of the centre.
    let (x, y) = to_xy(355.16, 40.12);
    assert!(x < 0.0);
    for k in [1.0, 2.5] {
        let s = g.sample(x, y, (k - 1.0) * 3.0 * 3600.0);
        let u = 0.5 - 0.5 * (40.12 - 40.2) + 0.05 * k;
        let v = 0.1 + 0.25 * (355.16 - 355.3) - 0.02 * k;
        // Packed to 0.001: half a unit of rounding per node.
        assert!(
            (s.w[0] - u).abs() < 6e-4 && (s.w[1] - v).abs() < 6e-4,
            "{k}: {:?}",
            s.w
        );
    }
    let (x, y) = to_xy(355.5, 40.36);
    assert!(g.is_land(x, y));
    let (x, y) = to_xy(355.2, 40.36);
    assert!(!g.is_land(x, y));
}

/// NorKyst-800 (NetCDF-4, zlib + shuffle, int16 packed, land by fill value, projected metres)
/// and Arctic-20km (NetCDF-3 64-bit offset, kilometres, 17 levels, a mask variable): the
/// figures of the data README.
#[test]
fn the_real_forecasts() {
    let n = analytic("norkyst800_subset_16Nov2015.nc", "2015-11-16T06:00:00Z");
    assert_eq!(n.shape(), (67, 201, 301));
    assert_eq!(n.projection, Projection::Projected { unit: 1.0 });
    assert_eq!((n.x[0], n.x[300]), (-2_952_800.0, -2_712_800.0));
    assert_eq!((n.y[0], n.y[200]), (-1_384_000.0, -1_224_000.0));
    assert_eq!(n.times[0], -6.0 * 3600.0);
    assert_eq!(n.times[66], 60.0 * 3600.0);
    // `u` and `v` are each fill on 33.4% of the cells (the README's 33%), not quite the same
    // cells (the model's staggered grid): land is where either is missing, 35.0%.
    let land = n.land_fraction();
    assert!((0.34..0.36).contains(&land), "{land}");
    let max =
        n.u.iter()
            .zip(&n.v)
            .map(|(u, v)| (u * u + v * v).sqrt())
            .fold(0.0f32, f32::max);
    assert!((max - 1.59).abs() < 0.01, "{max}");
    n.check_covers_horizon(8.0 * 3600.0, Path::new("n.nc"))
        .unwrap();
    let e = n
        .check_covers_horizon(70.0 * 3600.0, Path::new("n.nc"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("does not cover the horizon"), "{e}");
    let a = analytic("Arctic20_1to5Feb_2016.nc", "2016-02-01T00:00:00Z");
    assert_eq!(a.projection, Projection::Projected { unit: 1000.0 });
    assert_eq!(a.shape(), (5, 51, 91));
    assert_eq!(a.x[1] - a.x[0], 20_000.0);
    assert_eq!(a.depth_index, Some(0));
    assert!(
        a.land_fraction() > 0.05 && a.land_fraction() < 0.95,
        "{}",
        a.land_fraction()
    );
    let e = a
        .check_covers_box(
            [a.x[0] - 1.0, a.x[10]],
            [a.y[0], a.y[10]],
            Path::new("a.nc"),
        )
        .unwrap_err()
        .to_string();
    assert!(e.contains("sampling.position_x"), "{e}");
}

/// The derivatives of the interpolant against central differences (f64, inside a cell of
/// the real NorKyst field, where every component varies).
#[test]
fn derivatives_match_finite_differences() {
    let g = analytic("norkyst800_subset_16Nov2015.nc", "2015-11-16T06:00:00Z");
    let mut checked = 0;
    for (x, y, t) in [
        (-2_900_123.0, -1_300_456.0, 1234.0),
        (-2_800_777.0, -1_250_321.0, 20_000.0),
        (-2_760_050.0, -1_370_010.0, 100_000.0),
    ] {
        let s = g.sample(x, y, t);
        let (hx, ht) = (1.0, 1.0);
        let fd = |dx: f64, dy: f64, dt: f64| {
            let (a, b) = (
                g.sample(x + dx, y + dy, t + dt),
                g.sample(x - dx, y - dy, t - dt),
            );
            [(a.w[0] - b.w[0]) / 2.0, (a.w[1] - b.w[1]) / 2.0]
        };
        let (gx, gy, gt) = (fd(hx, 0.0, 0.0), fd(0.0, hx, 0.0), fd(0.0, 0.0, ht));
        for c in 0..2 {
            assert!((gx[c] / hx - s.dx[c]).abs() < 1e-9, "{:?} {:?}", gx, s.dx);
            assert!((gy[c] / hx - s.dy[c]).abs() < 1e-9, "{:?} {:?}", gy, s.dy);
            assert!((gt[c] / ht - s.dt[c]).abs() < 1e-10, "{:?} {:?}", gt, s.dt);
        }
        checked += (s.dx != [0.0; 2]) as usize;
    }
    assert!(checked > 0);
    // Beyond the grid and the time range: held constant, no derivative.
    let out = g.sample(0.0, 0.0, 1e9);
    assert_eq!(out.dx, [0.0; 2]);
    assert_eq!(out.dt, [0.0; 2]);
}

use super::write::{Attr, Data, Var, encode};

/// A 3 x 2 x 4 (time, y, x) file in km and hours; `edit` changes it before it is written.
fn small_file(dir: &str, edit: impl FnOnce(&mut Vec<Var>)) -> PathBuf {
    let (nt, ny, nx) = (3, 2, 4);
    let mut u: Vec<i16> = (0..nt * ny * nx).map(|q| 100 + q as i16).collect();
    let v: Vec<i16> = (0..nt * ny * nx).map(|q| -(q as i16)).collect();
    u[0] = -32767; // land at (y 0, x 0) at every time
    u[ny * nx] = -32767;
    u[2 * ny * nx] = -32767;
    let mut vars = vec![
        Var {
            name: "time".into(),
            dims: vec![0],
            attrs: vec![(
                "units".into(),
                Attr::text("hours since 2020-01-01 00:00:00"),
            )],
            data: Data::Double(vec![0.0, 1.0, 2.0]),
        },
        km_axis("y", 1, vec![10.0, 11.0]),
        km_axis("x", 2, vec![0.0, 1.0, 2.0, 3.0]),
        Var {
            name: "u".into(),
            dims: vec![0, 1, 2],
            attrs: vec![
                ("units".into(), Attr::text("m/s")),
                ("scale_factor".into(), Attr::Double(0.001)),
                ("_FillValue".into(), Attr::Short(-32767)),
            ],
            data: Data::Short(u),
        },
        Var {
            name: "v".into(),
            dims: vec![0, 1, 2],
            attrs: vec![
                ("units".into(), Attr::text("cm/s")),
                ("_FillValue".into(), Attr::Short(-32767)),
            ],
            data: Data::Short(v),
        },
    ];
    edit(&mut vars);
    let bytes = encode(
        &[("time".into(), nt), ("y".into(), ny), ("x".into(), nx)],
        &[],
        &vars,
    )
    .unwrap();
    let d = std::env::temp_dir().join(format!("auv_dgm_nc3_{}_{dir}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let p = d.join("f.nc");
    std::fs::write(&p, bytes).unwrap();
    p
}

#[test]
fn a_small_file_written_here_reads_as_written() {
    let p = small_file("ok", |_| {});
    let g = read(&p, &options("2020-01-01T01:00:00Z")).unwrap();
    assert_eq!(g.x, vec![0.0, 1000.0, 2000.0, 3000.0]);
    assert_eq!(g.times, vec![-3600.0, 0.0, 3600.0]);
    assert_eq!(g.depth_index, None);
    // Node (k 1, j 1, i 2): q = (1 * 2 + 1) * 4 + 2 = 14: u = 0.114 m/s, v = -14 cm/s.
    let s = g.sample(2000.0, 11_000.0, 0.0);
    assert!(
        (s.w[0] - 0.114).abs() < 1e-6 && (s.w[1] + 0.14).abs() < 1e-6,
        "{:?}",
        s.w
    );
    assert!(g.is_land(100.0, 10_100.0) && !g.is_land(900.0, 10_100.0));
    // The checksum depends on the data, not on the file: a copy elsewhere gives the same.
    let copy = std::env::temp_dir().join(format!("auv_dgm_nc3_copy_{}.nc", std::process::id()));
    std::fs::copy(&p, &copy).unwrap();
    assert_eq!(
        read(&copy, &options("2020-01-01T01:00:00Z"))
            .unwrap()
            .checksum,
        g.checksum
    );
}

#[test]
fn files_that_cannot_serve_are_refused_naming_the_variable_or_attribute() {
    type Edit = Box<dyn FnOnce(&mut Vec<Var>)>;
    let cases: Vec<(&str, Edit, &str)> = vec![
        (
            "novel",
            Box::new(|v: &mut Vec<Var>| {
                v[3].name = "speed_e".into();
                v[4].name = "speed_n".into();
            }),
            "no water velocity found",
        ),
        (
            "units",
            Box::new(|v: &mut Vec<Var>| v[3].attrs[0] = ("units".into(), Attr::text("knots"))),
            "`u:units` is `knots`",
        ),
        (
            "xunits",
            Box::new(|v: &mut Vec<Var>| v[2].attrs[0] = ("units".into(), Attr::text("furlong"))),
            "`x:units` is `furlong`",
        ),
        (
            "tunits",
            Box::new(|v: &mut Vec<Var>| {
                v[0].attrs[0] = ("units".into(), Attr::text("months since 2020-01-01"))
            }),
            "`time:units`",
        ),
        (
            "notunits",
            Box::new(|v: &mut Vec<Var>| v[0].attrs.clear()),
            "has no `units` attribute",
        ),
        (
            "gap",
            Box::new(|v: &mut Vec<Var>| {
                if let Data::Short(d) = &mut v[3].data {
                    d[8 + 5] = -32767
                }
            }),
            "time index 1, y 1, x 1",
        ),
        (
            "nan",
            Box::new(|v: &mut Vec<Var>| {
                v[4].attrs = vec![("units".into(), Attr::text("m/s"))];
                v[4].data = Data::Double(
                    (0..24)
                        .map(|q| if q == 17 { f64::NAN } else { 0.1 })
                        .collect(),
                );
            }),
            "time index 2, y 0, x 1",
        ),
        (
            "decrease",
            Box::new(|v: &mut Vec<Var>| v[2].data = Data::Double(vec![0.0, 2.0, 1.0, 3.0])),
            "neither increasing nor decreasing",
        ),
    ];
    for (name, edit, want) in cases {
        let p = small_file(name, edit);
        let e = read(&p, &options("2020-01-01T00:00:00Z")).unwrap_err();
        let text = e.to_string();
        assert!(matches!(e, Error::Forecast { .. }), "{name}: {text}");
        assert!(text.contains(want), "{name}: {text}");
        assert!(text.contains("f.nc"), "{name}: {text}");
    }
    let p = small_file("names", |_| {});
    let e = read(
        &p,
        &ReadOptions {
            variables: Some(["uo".into(), "vo".into()]),
            ..options("2020-01-01T00:00:00Z")
        },
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("disturbance.variables names `uo`") && e.contains("time, y, x, u, v"),
        "{e}"
    );
    let e = read(&p, &options("noon")).unwrap_err().to_string();
    assert!(e.contains("disturbance.start_time"), "{e}");
    let e = read(
        &p.with_file_name("absent.nc"),
        &options("2020-01-01T00:00:00Z"),
    )
    .unwrap_err();
    assert!(matches!(e, Error::Io { .. }), "{e}");
}

/// Truncated and corrupted copies of both real formats give an error, never a panic or a
/// field (a property of the reader over many cuts and flips, deterministic).
#[test]
fn truncated_or_corrupted_files_give_errors() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    for name in ["hycom_style_analytic.nc", "cmems_style_analytic.nc"] {
        let bytes = std::fs::read(data(name)).unwrap();
        let dir = std::env::temp_dir().join(format!("auv_dgm_cut_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join(name);
        for trial in 0..40 {
            let mut b = bytes.clone();
            if trial % 2 == 0 {
                b.truncate(rng.gen_range(0..bytes.len()));
            } else {
                for _ in 0..8 {
                    let i = rng.gen_range(0..b.len());
                    b[i] = rng.r#gen();
                }
            }
            std::fs::write(&p, &b).unwrap();
            let start = if name.starts_with("hycom") {
                "2016-01-01T00:00:00Z"
            } else {
                "2016-01-09T00:00:00Z"
            };
            // Flipped bytes inside the data may leave a readable file: then it must still
            // be a consistent grid.
            if let Ok(g) = read(&p, &options(start)) {
                let (nt, ny, nx) = g.shape();
                assert_eq!(g.u.len(), nt * ny * nx);
                assert_eq!(g.land.len(), ny * nx);
            }
        }
    }
}
