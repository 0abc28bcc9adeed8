//! Plan on the forecast, sail in the truth, re-plan as forecasts arrive: `perturb`,
//! `evaluate --truth`, `plan --truth`, `train --init` and `operate` end to end at tiny settings
//! on the kinematic NorKyst mission.

mod common;

use common::{auv, fails, json, mission, ok, s};
use std::path::Path;

#[test]
fn plan_on_the_forecast_sail_in_the_truth() {
    let dir = common::temp_dir("sea_truth");
    let (config, states, forecast, model) = mission(&dir, 6);
    // A truth made wrong on purpose, and the forecast itself as a truth.
    let truth = dir.join("truth.nc");
    let said = ok(&auv(&[
        "perturb",
        "--forecast",
        &s(&forecast),
        "--out",
        &s(&truth),
        "--time-shift",
        "1",
        "--rms",
        "0.2",
        "--seed",
        "3",
    ]));
    assert!(
        said.contains("shifted 1 h") && said.contains("RMS 0.2"),
        "{said}"
    );
    let run = |truth: Option<&Path>, name: &str| {
        let j = dir.join(format!("{name}.json"));
        let c = dir.join(format!("{name}.csv"));
        let mut args = vec![
            "evaluate".to_string(),
            "--model".into(),
            s(&model),
            "--initial-states".into(),
            s(&states),
            "--json".into(),
            s(&j),
            "--csv".into(),
            s(&c),
        ];
        if let Some(t) = truth {
            args.extend(["--truth".into(), s(t)]);
        }
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        let out = ok(&auv(&a));
        (json(&j), std::fs::read_to_string(&c).unwrap(), out)
    };
    let (plain, plain_csv, _) = run(None, "plain");
    let (same, same_csv, _) = run(Some(&forecast), "same");
    let (wrong, wrong_csv, said) = run(Some(&truth), "wrong");
    // Without --truth nothing names a field; the forecast as its own truth scores the same.
    assert!(plain.get("truth").is_none(), "{plain}");
    for key in ["surrogate", "original", "collisions"] {
        assert_eq!(plain[key], same[key], "{key}");
    }
    assert_eq!(same["truth"]["scored_in"]["field"], "truth");
    // The open-loop route sailed in its own forecast, and the hindsight search, per start.
    let routes = same["truth"]["forecast_routes"].as_array().unwrap();
    assert_eq!(routes[0]["route"], "grid_search");
    assert_eq!(routes[0]["reach_time"].as_array().unwrap().len(), 4);
    assert_eq!(
        same["truth"]["hindsight_grid_search"]
            .as_array()
            .unwrap()
            .len(),
        4
    );
    // A wrong truth moves the vehicles: other scores, and the CSV names the truth.
    assert_ne!(plain["original"], wrong["original"]);
    assert!(
        said.contains("scored in the truth") && said.contains("truth.nc"),
        "{said}"
    );
    let header = wrong_csv.lines().next().unwrap();
    assert!(
        header.ends_with(
            ",scored_in,T_reach_forecast_grid_search,collided_forecast_grid_search,T_reach_hindsight_grid"
        ),
        "{header}"
    );
    assert!(wrong_csv.lines().nth(1).unwrap().contains("truth.nc"));
    let plain_header = plain_csv.lines().next().unwrap();
    assert!(same_csv.lines().next().unwrap().starts_with(plain_header));
    // plan --truth: another trajectory than in the forecast.
    let from = {
        let rows = common::read_csv(&states);
        format!("{},{}", rows[0][0], rows[0][1])
    };
    let a = ok(&auv(&["plan", "--model", &s(&model), "--from", &from]));
    let b = ok(&auv(&[
        "plan",
        "--model",
        &s(&model),
        "--from",
        &from,
        "--truth",
        &s(&truth),
    ]));
    assert!(b.contains("sailed in the truth"), "{}", &b[b.len() - 300..]);
    assert_ne!(a.lines().nth(100), b.lines().nth(100));
    // study --truth: the report and results.json name the truth.
    let study = dir.join("study");
    ok(&auv(&[
        "study",
        "--model",
        &s(&model),
        "--initial-states",
        &s(&states),
        "--truth",
        &s(&truth),
        "--out",
        &s(&study),
        "--no-optimal",
        "--quiet",
    ]));
    let r = json(&study.join("results.json"));
    assert_eq!(r["truth"]["scored_in"]["field"], "truth");
    assert_eq!(r["original"], wrong["original"]);
    let md = std::fs::read_to_string(study.join("report.md")).unwrap();
    assert!(md.contains("Sailed in the truth") && md.contains("truth.nc"));
    // A mission on the Earth: its trajectories in longitude/latitude beside the report.
    let geo = json(&study.join("trajectories.geojson"));
    assert_eq!(geo["features"].as_array().unwrap().len(), 1 + 4 * 3);
    assert!(md.contains("trajectories.geojson"));
    let way = std::fs::read_to_string(study.join("waypoints.csv")).unwrap();
    assert!(way.starts_with("start,time_s,time,lon,lat,heading_deg,distance_to_go_m\n0,0.0,"));
    // A truth that does not last the horizon is refused by name.
    let short = dir.join("short.nc");
    let cmems = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/cmems_style_analytic.nc");
    ok(&auv(&[
        "perturb",
        "--forecast",
        &s(&cmems),
        "--out",
        &s(&short),
    ]));
    let e = fails(&auv(&[
        "evaluate",
        "--model",
        &s(&model),
        "--initial-states",
        &s(&states),
        "--json",
        &s(&dir.join("x.json")),
        "--truth",
        &s(&short),
    ]));
    assert!(e.contains("short.nc"), "{e}");
    // Bad perturbation settings, by flag.
    let e = fails(&auv(&[
        "perturb",
        "--forecast",
        &s(&forecast),
        "--out",
        &s(&dir.join("y.nc")),
        "--rms",
        "-1",
    ]));
    assert!(e.contains("--rms"), "{e}");
    let _ = config;
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn warm_start_and_re_planning_as_forecasts_arrive() {
    let dir = common::temp_dir("sea_operate");
    let (config, states, forecast, model) = mission(&dir, 6);
    // --init: the fine-tuning schedule, recorded; another shape refused by name.
    let warm = dir.join("warm");
    ok(&auv(&[
        "train",
        "--config",
        &s(&config),
        "--init",
        &s(&model),
        "--steps",
        "2",
        "--out",
        &s(&warm),
        "--quiet",
    ]));
    let init = json(&warm.join("init.json"));
    assert!(
        init["init"]
            .as_str()
            .unwrap()
            .ends_with("model.safetensors")
    );
    let cfg = std::fs::read_to_string(warm.join("config.toml")).unwrap();
    assert!(cfg.contains("learning_rate = 0.0003"), "{cfg}");
    let wide = dir.join("wide.toml");
    std::fs::write(
        &wide,
        std::fs::read_to_string(&config)
            .unwrap()
            .replace("width = 6", "width = 8"),
    )
    .unwrap();
    let e = fails(&auv(&[
        "train",
        "--config",
        &s(&wide),
        "--init",
        &s(&model),
        "--steps",
        "2",
        "--out",
        &s(&dir.join("w2")),
        "--quiet",
    ]));
    assert!(
        e.contains("--init") && e.contains("width 6") && e.contains("width 8"),
        "{e}"
    );
    // operate: the first controller given, a second forecast at 3600 s re-trained 2 steps.
    let second = dir.join("second.nc");
    ok(&auv(&[
        "perturb",
        "--forecast",
        &s(&forecast),
        "--out",
        &s(&second),
        "--rms",
        "0.1",
        "--seed",
        "9",
    ]));
    let out = dir.join("op");
    let said = ok(&auv(&[
        "operate",
        "--config",
        &s(&config),
        "--initial-states",
        &s(&states),
        "--truth",
        &s(&forecast),
        "--forecast",
        &format!("0={}", s(&forecast)),
        "--forecast",
        &format!("3600={}", s(&second)),
        "--first-model",
        &s(&model),
        "--retrain-steps",
        "2",
        "--out",
        &s(&out),
        "--quiet",
    ]));
    assert!(said.contains("operate: mean arrival"), "{said}");
    let r = json(&out.join("results.json"));
    let f = r["forecasts"].as_array().unwrap();
    assert_eq!(f.len(), 2);
    assert_eq!(f[0]["ready"].as_f64(), Some(0.0));
    let (ready, retrain) = (
        f[1]["ready"].as_f64().unwrap(),
        f[1]["retrain_seconds"].as_f64().unwrap(),
    );
    assert!(
        retrain > 0.0 && (ready - (3600.0 + retrain)).abs() < 1e-9,
        "{r}"
    );
    for v in r["operate"]["per_start"].as_array().unwrap() {
        let c = v["controllers"].as_array().unwrap();
        assert_eq!(c[0], serde_json::json!([0, 0.0]));
        // The second controller steers from its ready time, if the voyage lasts that long.
        if v["arrival"].as_f64().unwrap() >= ready {
            assert_eq!(c[1], serde_json::json!([1, ready]));
        } else {
            assert_eq!(c.len(), 1);
        }
    }
    assert_eq!(
        r["first_forecast"]["per_start"].as_array().unwrap().len(),
        4
    );
    assert!(out.join("report.md").exists() && out.join("figures/operate.png").exists());
    // A finished result is not overwritten without --force; forecasts must start at 0.
    let e = fails(&auv(&[
        "operate",
        "--config",
        &s(&config),
        "--initial-states",
        &s(&states),
        "--truth",
        &s(&forecast),
        "--forecast",
        &format!("0={}", s(&forecast)),
        "--out",
        &s(&out),
    ]));
    assert!(e.contains("--force"), "{e}");
    let e = fails(&auv(&[
        "operate",
        "--config",
        &s(&config),
        "--initial-states",
        &s(&states),
        "--truth",
        &s(&forecast),
        "--forecast",
        &format!("60={}", s(&forecast)),
        "--out",
        &s(&dir.join("op2")),
    ]));
    assert!(e.contains("--forecast") && e.contains("0=FILE"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
