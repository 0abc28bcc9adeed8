//! Longitude/latitude in, routes and waypoints out, on the kinematic NorKyst mission at tiny
//! settings: a lon/lat target and start, a states file in lon/lat, `plan --geojson
//! --waypoints`, `map`, `evaluate --geojson`. Metres of the lon/lat points from pyproj (see
//! `src/model/gridded/mapping/tests.rs`).

mod common;

use common::{auv, fails, json, mission, ok, s};

#[test]
fn lonlat_in_geojson_and_waypoints_out() {
    let dir = common::temp_dir("geography");
    let (config, _, _, model) = mission(&dir, 6);
    // The mission's lon/lat target is the metres its figures were measured with, to 5e-10 m;
    // a rounder one is 7 m away: the effective configuration holds their metres.
    let original = std::fs::read_to_string(&config).unwrap();
    let shown = ok(&auv(&["config", &s(&config)]));
    assert!(
        shown.contains("-2824000.0,") && shown.contains("-1297999.9999999995"),
        "{shown}"
    );
    let text = original.replace(
        "target = { lon = 4.685012450678089, lat = 60.69793497582486 }",
        "target = { lon = 4.685, lat = 60.698 }",
    );
    assert_ne!(text, original);
    let lonlat = dir.join("lonlat.toml");
    std::fs::write(&lonlat, text).unwrap();
    let shown = ok(&auv(&["config", &s(&lonlat)]));
    assert!(shown.contains("-2823993.73"), "{shown}");
    // plan from a lon/lat start, with a GeoJSON and waypoints every 1800 s.
    let (geo, way) = (dir.join("route.geojson"), dir.join("way.csv"));
    let said = ok(&auv(&[
        "plan",
        "--model",
        &s(&model),
        "--from",
        "lon=4.52,lat=60.86",
        "--geojson",
        &s(&geo),
        "--waypoints",
        &s(&way),
        "--every",
        "1800",
    ]));
    assert!(
        said.contains("GeoJSON ->") && said.contains("waypoints ->"),
        "{said}"
    );
    let g = json(&geo);
    assert_eq!(g["type"], "FeatureCollection");
    let f = g["features"].as_array().unwrap();
    assert_eq!(
        f[0]["geometry"]["coordinates"],
        serde_json::json!([4.52, 60.86])
    );
    let ring = f[1]["geometry"]["coordinates"][0].as_array().unwrap();
    assert_eq!(ring.first(), ring.last(), "a closed ring");
    let route = f[2]["geometry"]["coordinates"].as_array().unwrap();
    let times = f[2]["properties"]["coordTimes"].as_array().unwrap();
    assert_eq!(route.len(), times.len());
    assert_eq!(times[0], "2015-11-16T06:00:00Z");
    // The GeoJSON drawn back over the mission's forecast; a mission without a map refused.
    let fig = dir.join("map");
    let said = ok(&auv(&[
        "map",
        "--geojson",
        &s(&geo),
        "--config",
        &s(&lonlat),
        "--out",
        &s(&fig),
    ]));
    assert!(said.starts_with("1 route(s)"), "{said}");
    assert!(dir.join("map.png").exists() && dir.join("map.svg").exists());
    let paper = common::repo_dir().join("missions/constant.toml");
    let e = fails(&auv(&[
        "map",
        "--geojson",
        &s(&geo),
        "--config",
        &s(&paper),
        "--out",
        &s(&fig),
    ]));
    assert!(e.contains("map projection"), "{e}");
    let rows: Vec<Vec<String>> = std::fs::read_to_string(&way)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    assert_eq!(rows[0][0], "0.0");
    assert_eq!(rows[1][0], "1800.0");
    assert_eq!(rows[1][1], "2015-11-16T06:30:00Z");
    let to_go: Vec<f64> = rows.iter().map(|r| r[5].parse().unwrap()).collect();
    assert!(to_go.windows(2).all(|w| w[0] >= w[1]) && *to_go.last().unwrap() == 0.0);
    // A states file in lon/lat evaluates as its metres do.
    let (ll, xy) = (dir.join("ll.csv"), dir.join("xy.csv"));
    std::fs::write(&ll, "lon,lat\n4.52,60.86\n4.963,60.5098\n").unwrap();
    std::fs::write(
        &xy,
        "x,y\n-2811389.7164,-1282409.4722\n-2836581.5880,-1320490.2956\n",
    )
    .unwrap();
    let (jl, jx, gj) = (
        dir.join("ll.json"),
        dir.join("xy.json"),
        dir.join("all.geojson"),
    );
    ok(&auv(&[
        "evaluate",
        "--model",
        &s(&model),
        "--initial-states",
        &s(&ll),
        "--json",
        &s(&jl),
        "--geojson",
        &s(&gj),
    ]));
    ok(&auv(&[
        "evaluate",
        "--model",
        &s(&model),
        "--initial-states",
        &s(&xy),
        "--json",
        &s(&jx),
    ]));
    let (a, b) = (json(&jl), json(&jx));
    for (p, q) in a["original"]["J_dgm"]
        .as_array()
        .unwrap()
        .iter()
        .zip(b["original"]["J_dgm"].as_array().unwrap())
    {
        assert!(
            (p.as_f64().unwrap() - q.as_f64().unwrap()).abs() < 1.0,
            "{p} {q}"
        );
    }
    let all = json(&gj);
    let kinds: Vec<&str> = all["features"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["properties"]["controller"].as_str().unwrap_or("-"))
        .collect();
    assert_eq!(kinds, ["-", "-", "dgm", "baseline", "-", "dgm", "baseline"]);
    // sample-states --lonlat writes the same draws in degrees, read back to the same metres
    // (1e-9 degrees: within 0.1 mm).
    let (sl, sx) = (dir.join("sl.csv"), dir.join("sx.csv"));
    for (out, extra) in [(&sl, Some("--lonlat")), (&sx, None)] {
        let mut args = vec![
            "sample-states",
            "--config",
            &*s(&config),
            "--count",
            "3",
            "--seed",
            "9",
            "--out",
        ]
        .into_iter()
        .map(String::from)
        .collect::<Vec<_>>();
        args.push(s(out));
        args.extend(extra.map(String::from));
        ok(&auv(&args.iter().map(|a| a.as_str()).collect::<Vec<_>>()));
    }
    let head = std::fs::read_to_string(&sl).unwrap();
    assert!(head.starts_with("lon,lat\n"), "{head}");
    let read = |p: &std::path::Path| {
        let q = dir.join("q.json");
        ok(&auv(&[
            "evaluate",
            "--model",
            &s(&model),
            "--initial-states",
            &s(p),
            "--json",
            &s(&q),
        ]));
        json(&q)["original"]["J_baseline"].clone()
    };
    let (a, b) = (read(&sl), read(&sx));
    for (p, q) in a.as_array().unwrap().iter().zip(b.as_array().unwrap()) {
        assert!(
            (p.as_f64().unwrap() - q.as_f64().unwrap()).abs() < 1e-3,
            "{p} {q}"
        );
    }
    // Refused by name: lon/lat for the paper's problem, a start without lat.
    let e = fails(&auv(&[
        "plan",
        "--model",
        &s(&model),
        "--from",
        "lon=4.52",
        "--geojson",
        &s(&geo),
    ]));
    assert!(e.contains("--from") && e.contains("lat="), "{e}");
    let swirl = dir.join("swirl.csv");
    std::fs::write(&swirl, "lon,lat\n1,2\n").unwrap();
    let e = fails(&auv(&[
        "evaluate",
        "--model",
        &s(&common::repo_dir().join("models/best_swirl.safetensors")),
        "--initial-states",
        &s(&swirl),
        "--json",
        &s(&dir.join("sw.json")),
    ]));
    assert!(e.contains("lon,lat") && e.contains("forecast"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
