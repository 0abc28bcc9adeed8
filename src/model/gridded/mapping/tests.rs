//! Reference points from pyproj 3.7.2 (PROJ 9.5.1), the file's own PROJ string:
//! ```text
//! ref = '+proj=stere +lat_0=90 +lon_0=70 +lat_ts=60 +units=m +a=6.371e+06 +e=0 +no_defs'
//! crs = pyproj.CRS.from_proj4(ref)
//! pyproj.Transformer.from_crs(crs.geodetic_crs, crs, always_xy=True).transform(lon, lat)
//! pyproj.Transformer.from_crs(crs, crs.geodetic_crs, always_xy=True).transform(x, y)
//! ```
//! and for the Arctic-20km file `+proj=stere +a=6371000 +b=6371000 +lat_0=90 +lat_ts=60
//! +lon_0=58` on its X, Y (km) times 1000.

use super::*;
use crate::model::gridded::{ReadOptions, read};
use std::path::PathBuf;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("data")
        .join(name)
}

fn mapping(name: &str, start: &str) -> GeoMapping {
    let g = read(
        &data(name),
        &ReadOptions {
            start_time: start.into(),
            ..ReadOptions::default()
        },
    )
    .unwrap();
    g.geo().unwrap().clone()
}

/// NorKyst-800's `polar_stereographic` (scale factor, `earth_radius`) against pyproj, both
/// ways, to a millimetre and 1e-9 degrees.
#[test]
fn norkyst_polar_stereographic_matches_pyproj() {
    let m = mapping("norkyst800_subset_16Nov2015.nc", "2015-11-16T06:00:00Z");
    let GeoMapping::Projected { proj, variable } = &m else {
        panic!("{m:?}")
    };
    assert_eq!(variable, "projection_stere");
    assert!(
        proj.contains("+proj=stere") && proj.contains("+R=6371000"),
        "{proj}"
    );
    for (lon, lat, x, y) in [
        (4.685, 60.698, -2823993.7336, -1297996.3764),
        (4.52, 60.86, -2811389.7164, -1282409.4722),
        (5.2, 59.9, -2892390.1491, -1361055.4915),
    ] {
        let p = m.to_plane(lon, lat).unwrap();
        assert!((p[0] - x).abs() < 1e-3 && (p[1] - y).abs() < 1e-3, "{p:?}");
        assert_lonlat(&m, [x, y], [lon, lat], 1e-9);
    }
    for (x, y, lon, lat) in [
        (-2952800.0, -1384000.0, 5.112846306, 59.321597685),
        (-2712800.0, -1224000.0, 4.284626757, 61.890896979),
    ] {
        assert_lonlat(&m, [x, y], [lon, lat], 1e-8);
    }
}

/// `m` maps the plane's `p` to `lonlat` within `tol` degrees.
fn assert_lonlat(m: &GeoMapping, p: [f64; 2], lonlat: [f64; 2], tol: f64) {
    let q = m.to_lonlat(p[0], p[1]).unwrap();
    assert!(
        (q[0] - lonlat[0]).abs() < tol && (q[1] - lonlat[1]).abs() < tol,
        "{p:?}: {q:?}, not {lonlat:?}"
    );
}

/// The Arctic file's grid in kilometres: the mapping works in the problem's metres, its sphere
/// taken from the file's PROJ string (the CF attributes name no Earth).
#[test]
fn arctic_grid_in_kilometres_matches_pyproj() {
    let m = mapping("Arctic20_1to5Feb_2016.nc", "2016-02-01T12:00:00Z");
    for (x, y, lon, lat) in [
        (-1971e3, -1757e3, 9.714630966, 64.955645039),
        (-1071e3, -1257e3, 17.568051993, 74.183622437),
        (-171e3, -757e3, 45.270998209, 82.530104463),
    ] {
        assert_lonlat(&m, [x, y], [lon, lat], 1e-8);
    }
}

/// A longitude/latitude grid: the reader's equirectangular plane, inverted exactly, and a
/// longitude in 0..360 taken as the same place.
#[test]
fn lonlat_grid_round_trips_through_its_plane() {
    let m = mapping("hycom_style_analytic.nc", "2016-01-01T03:00:00Z");
    let GeoMapping::Equirectangular { lon0, lat0 } = m else {
        panic!("{m:?}")
    };
    let p = m.to_plane(lon0 + 0.1, lat0 - 0.05).unwrap();
    let rad = std::f64::consts::PI / 180.0;
    assert!((p[0] - EARTH_RADIUS * (lat0 * rad).cos() * 0.1 * rad).abs() < 1e-6);
    assert!((p[1] + EARTH_RADIUS * 0.05 * rad).abs() < 1e-6);
    let q = m.to_lonlat(p[0], p[1]).unwrap();
    let wrap = |d: f64| (d + 540.0).rem_euclid(360.0) - 180.0;
    assert!((q[0] - wrap(lon0 + 0.1)).abs() < 1e-9 && (q[1] - (lat0 - 0.05)).abs() < 1e-9);
    assert_eq!(
        m.to_plane(-4.7, 40.1).unwrap(),
        m.to_plane(355.3, 40.1).unwrap()
    );
}

/// Refused by name: a latitude beyond the pole, a mapping this tool does not convert, and a
/// projected grid without a `grid_mapping`.
#[test]
fn unusable_positions_and_mappings_are_refused_by_name() {
    let m = mapping("norkyst800_subset_16Nov2015.nc", "2015-11-16T06:00:00Z");
    let e = m.to_plane(4.6, 91.0).unwrap_err().to_string();
    assert!(e.contains("lat") && e.contains("91"), "{e}");
    let e = m.to_plane(f64::NAN, 60.0).unwrap_err().to_string();
    assert!(e.contains("lon"), "{e}");
    let g = crate::model::gridded::GriddedCurrent {
        mapping: Err("`u` has no `grid_mapping` attribute".into()),
        ..read(
            &data("norkyst800_subset_16Nov2015.nc"),
            &ReadOptions {
                start_time: "2015-11-16T06:00:00Z".into(),
                ..ReadOptions::default()
            },
        )
        .unwrap()
    };
    let e = g.geo().unwrap_err().to_string();
    assert!(
        e.contains("grid_mapping") && e.contains("longitude/latitude"),
        "{e}"
    );
}

/// The PROJ strings this module makes for Lambert conformal conic (the MET Nordic grid's
/// parameters, on a sphere) and Mercator (WGS 84), against pyproj (same version, same
/// strings).
#[test]
fn lambert_and_mercator_match_pyproj() {
    let cases = [
        (
            "+proj=lcc +lat_1=63.3 +lat_2=63.3 +lat_0=63.3 +lon_0=15 +x_0=0 +y_0=0 +R=6371000 +units=m",
            [
                (10.5, 60.2, -248822.4491, -336135.3918),
                (-4.7, 40.1, -1767844.3009, -2368869.1404),
            ],
        ),
        (
            "+proj=merc +lon_0=0 +lat_ts=0 +x_0=0 +y_0=0 +ellps=WGS84 +units=m",
            [
                (10.5, 60.2, 1168854.6533, 8407286.9167),
                (-4.7, 40.1, -523201.6067, 4852956.5807),
            ],
        ),
    ];
    for (proj, points) in cases {
        let m = GeoMapping::Projected {
            proj: proj.into(),
            variable: "crs".into(),
        };
        for (lon, lat, x, y) in points {
            let p = m.to_plane(lon, lat).unwrap();
            assert!(
                (p[0] - x).abs() < 1e-3 && (p[1] - y).abs() < 1e-3,
                "{proj}: {p:?}"
            );
            let q = m.to_lonlat(x, y).unwrap();
            assert!(
                (q[0] - lon).abs() < 1e-8 && (q[1] - lat).abs() < 1e-8,
                "{proj}: {q:?}"
            );
        }
    }
}
