//! Small forecast grids for tests: a uniform current with a land corner, as a loaded field.

use super::land::LandMap;
use super::{GriddedCurrent, Projection};
use crate::model::disturbance::{Disturbance, LoadedCurrent};
use std::sync::Arc;

/// A uniform current `w` on a 6 x 6 grid over `[-1000, 1000]^2` m, hourly for `hours`, with land
/// in the 2 x 2 corner at `corner` (0: lowest x and y, 1: highest).
pub(crate) fn uniform(w: [f32; 2], hours: usize, corner: usize) -> GriddedCurrent {
    let n = 6;
    let land: Vec<bool> = (0..n * n)
        .map(|c| {
            let (j, i) = (c / n, c % n);
            if corner == 0 {
                j < 2 && i < 2
            } else {
                j >= n - 2 && i >= n - 2
            }
        })
        .collect();
    let nt = hours + 1;
    let at = |q: usize, v: f32| if land[q % (n * n)] { 0.0 } else { v };
    GriddedCurrent {
        x: (0..n).map(|i| -1000.0 + 400.0 * i as f64).collect(),
        y: (0..n).map(|j| -1000.0 + 400.0 * j as f64).collect(),
        times: (0..nt).map(|k| 3600.0 * k as f64).collect(),
        u: (0..nt * n * n).map(|q| at(q, w[0])).collect(),
        v: (0..nt * n * n).map(|q| at(q, w[1])).collect(),
        land,
        projection: Projection::Projected { unit: 1.0 },
        mapping: Err("a test grid".into()),
        variables: ["u".into(), "v".into()],
        depth_index: None,
        checksum: "forecast".into(),
    }
}

/// The grid `g` as a loaded forecast field (`forecast.nc`, starting 2020-01-01T00:00:00Z).
pub(crate) fn forecast_field(g: GriddedCurrent) -> Disturbance {
    let land = LandMap::of(&g).map(Arc::new);
    Disturbance::Gridded {
        file: "forecast.nc".into(),
        start_time: "2020-01-01T00:00:00Z".into(),
        variables: None,
        depth_index: None,
        depth_average: None,
        shallow: Default::default(),
        checksum: None,
        data: LoadedCurrent(Some(Arc::new(g)), land),
    }
}
