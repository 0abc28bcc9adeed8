use super::*;

use crate::model::gridded::write::{Attr, Data, Var, encode};
use crate::model::gridded::{ReadOptions, read};

/// A (time 2, depth 3, y 2, x 3) file: levels at 0, 10, 30 m holding `u = 1, 2, 4` (plus
/// `0.5 k` at time `k`) and `v = -u`; cell (0, 0) land at every level, cell (0, 1) water in the
/// top two levels only (a 20 m column).
fn layered_file(name: &str) -> std::path::PathBuf {
    let (nt, nz, ny, nx) = (2, 3, 2, 3);
    let level = [1.0, 2.0, 4.0];
    let mut u = Vec::new();
    for t in 0..nt {
        for k in 0..nz {
            for c in 0..ny * nx {
                let fill = c == 0 || (c == 1 && k == 2);
                u.push(if fill {
                    -32767
                } else {
                    ((level[k] + 0.5 * t as f64) * 1000.0) as i16
                });
            }
        }
    }
    let v: Vec<i16> = u
        .iter()
        .map(|&q| if q == -32767 { q } else { -q })
        .collect();
    let coord = |name: &str, dim: usize, units: &str, sn: &str, data: Vec<f64>| Var {
        name: name.into(),
        dims: vec![dim],
        attrs: vec![
            ("units".into(), Attr::text(units)),
            ("standard_name".into(), Attr::text(sn)),
        ],
        data: Data::Double(data),
    };
    let velocity = |name: &str, data: Vec<i16>| Var {
        name: name.into(),
        dims: vec![0, 1, 2, 3],
        attrs: vec![
            ("units".into(), Attr::text("m/s")),
            ("scale_factor".into(), Attr::Double(0.001)),
            ("_FillValue".into(), Attr::Short(-32767)),
        ],
        data: Data::Short(data),
    };
    let vars = vec![
        coord(
            "time",
            0,
            "hours since 2020-01-01 00:00:00",
            "time",
            vec![0.0, 1.0],
        ),
        coord("depth", 1, "m", "depth", vec![0.0, 10.0, 30.0]),
        coord("y", 2, "km", "projection_y_coordinate", vec![0.0, 1.0]),
        coord("x", 3, "km", "projection_x_coordinate", vec![0.0, 1.0, 2.0]),
        velocity("u", u),
        velocity("v", v),
    ];
    let dims = [("time", nt), ("depth", nz), ("y", ny), ("x", nx)].map(|(n, l)| (n.to_string(), l));
    let bytes = encode(&dims, &[], &vars).unwrap();
    let d = std::env::temp_dir().join(format!("auv_dgm_depth_{}_{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let p = d.join("layers.nc");
    std::fs::write(&p, bytes).unwrap();
    p
}

fn options(range: Option<[f64; 2]>, shallow: Shallow) -> ReadOptions {
    ReadOptions {
        start_time: "2020-01-01T00:00:00Z".into(),
        depth_average: range,
        shallow,
        ..ReadOptions::default()
    }
}

/// Read from a file: the mean over [0, 30] m is 2.5 (+0.5 at the second hour) at the deep
/// cells and -2.5 for v; the 20 m column is land for that range, or 1.75 with `surface`; the
/// surface level alone is 1; a range below the deepest layer (40 m) and a range with a level
/// index are refused by name.
#[test]
fn the_reader_averages_a_file_of_known_levels() {
    let p = layered_file("read");
    let g = read(&p, &options(Some([0.0, 30.0]), Shallow::Obstacle)).unwrap();
    let (nx, plane) = (3, 6);
    assert!((g.u[2] as f64 - 2.5).abs() < 1e-6 && (g.v[2] as f64 + 2.5).abs() < 1e-6);
    assert!((g.u[plane + 2] as f64 - 3.0).abs() < 1e-6);
    assert!(g.land[0] && g.land[1] && !g.land[2], "{:?}", g.land);
    let s = read(&p, &options(Some([0.0, 30.0]), Shallow::Surface)).unwrap();
    assert!(!s.land[1] && (s.u[1] as f64 - 1.75).abs() < 1e-6);
    let top = read(&p, &options(None, Shallow::Obstacle)).unwrap();
    assert!((top.u[2] as f64 - 1.0).abs() < 1e-6 && !top.land[1] && top.land[nx - 3]);
    let e = read(&p, &options(Some([0.0, 50.0]), Shallow::Obstacle))
        .unwrap_err()
        .to_string();
    assert!(e.contains("depth_average") && e.contains("40"), "{e}");
    let e = read(
        &p,
        &ReadOptions {
            depth_index: Some(1),
            ..options(Some([0.0, 30.0]), Shallow::Obstacle)
        },
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("depth_average") && e.contains("depth_index"),
        "{e}"
    );
    std::fs::remove_dir_all(p.parent().unwrap()).unwrap();
}

/// Levels at 0, 10, 30 m: layers [0, 5], [5, 20], [20, 40]; over [0, 30] the weights are
/// 5, 15, 10 and the mean of 1, 2, 4 is (5 + 30 + 40) / 30 = 2.5; a column of two levels
/// (bottom 20 m) is an obstacle for [0, 30], or the mean over [0, 20] with `surface`:
/// (5 + 30) / 20 = 1.75; a range below the column holds no water.
#[test]
fn thickness_weights_by_hand() {
    let l = layers(&[0.0, 10.0, 30.0]);
    assert_eq!(l, vec![[0.0, 5.0], [5.0, 20.0], [20.0, 40.0]]);
    assert_eq!(weights(&l, [0.0, 30.0], 3), vec![5.0, 15.0, 10.0]);
    let u = [1.0, 2.0, 4.0];
    let m = column_mean(|k| u[k], &l, [0.0, 30.0], 3, Shallow::Obstacle).unwrap();
    assert!((m - 2.5).abs() < 1e-12);
    assert_eq!(
        column_mean(|k| u[k], &l, [0.0, 30.0], 2, Shallow::Obstacle),
        None
    );
    let s = column_mean(|k| u[k], &l, [0.0, 30.0], 2, Shallow::Surface).unwrap();
    assert!((s - 1.75).abs() < 1e-12);
    assert_eq!(
        column_mean(|k| u[k], &l, [25.0, 30.0], 2, Shallow::Surface),
        None
    );
    assert_eq!(
        column_mean(|k| u[k], &l, [0.0, 30.0], 0, Shallow::Surface),
        None
    );
}

/// A mission's `[disturbance]` keeps the range and the shallow rule when written back (the
/// run's saved configuration records them); the default rule is left out.
#[test]
fn the_range_is_recorded_with_the_field() {
    use crate::model::disturbance::Disturbance;
    let text = "kind = \"gridded\"\nfile = \"f.nc\"\nstart_time = \"2016-02-01T12:00:00Z\"\ndepth_average = [0.0, 200.0]\nshallow = \"surface\"\n";
    let d: Disturbance = toml::from_str(text).unwrap();
    let back = toml::to_string(&d).unwrap();
    assert!(
        back.contains("depth_average = [") && back.contains("200.0"),
        "{back}"
    );
    assert!(back.contains("shallow = \"surface\""), "{back}");
    assert_eq!(toml::from_str::<Disturbance>(&back).unwrap(), d);
    let plain: Disturbance = toml::from_str(&text.replace("shallow = \"surface\"\n", "")).unwrap();
    assert!(!toml::to_string(&plain).unwrap().contains("shallow"));
}
