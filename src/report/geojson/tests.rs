use super::*;

/// A frame on the equator at longitude 0, starting at 2015-11-16T06:00:00Z.
fn frame() -> GeoFrame {
    GeoFrame {
        map: GeoMapping::Equirectangular {
            lon0: 0.0,
            lat0: 0.0,
        },
        start: Some(1_447_653_600.0),
    }
}

/// Bearings by hand: due east and due north on the equator are 90 and 0 degrees; due west
/// 270; one degree of longitude east along 60 N starts 89.567 degrees (the great circle
/// bends poleward: `atan2(sin 1 cos 60, cos 60 sin 60 (1 - cos 1))`, worked out with Python's
/// math module).
#[test]
fn bearings_against_hand_values() {
    assert!((bearing([0.0, 0.0], [1.0, 0.0]) - 90.0).abs() < 1e-12);
    assert!(bearing([0.0, 0.0], [0.0, 1.0]).abs() < 1e-12);
    assert!((bearing([0.0, 0.0], [-1.0, 0.0]) - 270.0).abs() < 1e-12);
    assert!((bearing([0.0, 60.0], [1.0, 60.0]) - 89.5669845501348).abs() < 1e-9);
}

/// A straight run east at 1 m/s for 100 s in steps of 10 s, waypoints every 30 s: at 0, 30,
/// 60, 90 and the end (100 s), heading 90, distance to go 100, 70, 40, 10, 0 m, times in ISO.
#[test]
fn waypoints_every_so_often_and_at_the_end() {
    let states: Vec<State> = (0..=10).map(|k| [10.0 * k as f64, 0.0, 0.0, 0.0]).collect();
    let times: Vec<f64> = (0..=10).map(|k| 10.0 * k as f64).collect();
    let csv = frame().waypoints(&states, &times, 30.0).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    let t: Vec<&str> = rows.iter().map(|r| r[0]).collect();
    assert_eq!(t, ["0.0", "30.0", "60.0", "90.0", "100.0"]);
    assert_eq!(rows[1][1], "2015-11-16T06:00:30Z");
    let go: Vec<&str> = rows.iter().map(|r| r[5]).collect();
    assert_eq!(go, ["100.0", "70.0", "40.0", "10.0", "0.0"]);
    assert!(rows[..4].iter().all(|r| r[4] == "90.0") && rows[4][4].is_empty());
    let lon: f64 = rows[4][2].parse().unwrap();
    let want = (100.0 / EARTH).to_degrees();
    assert!((lon - want).abs() < 1e-7, "{lon} {want}");
    let e = frame()
        .waypoints(&states, &times, 0.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("--every"), "{e}");
}

const EARTH: f64 = crate::model::gridded::EARTH_RADIUS;

/// The target disc: a closed counter-clockwise ring (RFC 7946) of 73 positions, `[lon, lat]`
/// in that order, every vertex at the radius; a route carries its times both ways.
#[test]
fn target_ring_and_route_follow_rfc_7946() {
    let f = frame();
    let t = f.target([0.0, 1000.0], 100.0).unwrap();
    let ring = t["geometry"]["coordinates"][0].as_array().unwrap();
    assert_eq!(ring.len(), 73);
    assert_eq!(ring[0], ring[72]);
    let pts: Vec<[f64; 2]> = ring
        .iter()
        .map(|p| [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()])
        .collect();
    let area: f64 = pts
        .windows(2)
        .map(|w| w[0][0] * w[1][1] - w[1][0] * w[0][1])
        .sum();
    assert!(area > 0.0, "counter-clockwise");
    let lat0 = (1000.0 / EARTH).to_degrees();
    assert!(
        (pts[0][0] - (100.0 / EARTH).to_degrees()).abs() < 1e-7 && (pts[0][1] - lat0).abs() < 1e-7
    );
    let r = f
        .route(
            &[[0.0; 4], [0.0, 10.0, 0.0, 0.0]],
            &[0.0, 10.0],
            json!({"name": "r"}),
        )
        .unwrap();
    assert_eq!(r["properties"]["times"], json!([0.0, 10.0]));
    assert_eq!(
        r["properties"]["coordTimes"],
        json!(["2015-11-16T06:00:00Z", "2015-11-16T06:00:10Z"])
    );
    assert_eq!(r["properties"]["name"], "r");
}

/// Routes read back: the collection `evaluation` writes comes back as its sets, in order, each
/// position where it was (to the 1e-7 degrees written); a file without a route is refused.
#[test]
fn routes_read_back_where_they_were_written() {
    let f = frame();
    let route = |dy: f64| {
        f.route(
            &[[0.0, dy, 0.0, 0.0], [100.0, dy, 0.0, 0.0]],
            &[0.0, 10.0],
            json!({"controller": if dy > 0.0 { "baseline" } else { "dgm" }}),
        )
        .unwrap()
    };
    let text = collection(vec![
        f.point([0.0, 0.0], json!({"name": "start"})).unwrap(),
        route(0.0),
        route(50.0),
        route(-50.0),
    ]);
    let (groups, points) = read_routes(&text, &f.map).unwrap();
    let names: Vec<&str> = groups.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["dgm", "baseline"]);
    assert_eq!(groups[0].1.len(), 2);
    let p = groups[1].1[0].states[1];
    assert!(
        (p[0] - 100.0).abs() < 0.02 && (p[1] - 50.0).abs() < 0.02,
        "{p:?}"
    );
    assert_eq!(points.len(), 1);
    let e = read_routes(&collection(vec![]), &f.map)
        .unwrap_err()
        .to_string();
    assert!(e.contains("LineString"), "{e}");
}
