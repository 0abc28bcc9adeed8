//! A network conditioned on the target from the command line: `missions/norkyst_region.toml`
//! at tiny settings; targets drawn, a target chosen at use for `sample-states`, `evaluate`,
//! `plan` and `optimal --grid-search`, and every refusal by name.

mod common;
use common::{auv, fails, ok, s};
use std::path::Path;

/// A water target at least 2 km from land in the NorKyst box, and points on land, outside the
/// box and within the clearance (found with `sample-states --target`).
const WATER: &str = "-2840000,-1300000";
const LAND: &str = "-2860000,-1330000";
const NEAR_LAND: &str = "-2824000,-1298000";
const OUTSIDE: &str = "-2700000,-1300000";

#[test]
fn a_conditioned_network_from_the_command_line() {
    let dir = common::temp_dir("cli_region");
    let mission = common::tiny_mission("norkyst_region.toml")
        .replace("[training]", "[network]\nwidth = 6\nlayers = 1\n[training]");
    let config = dir.join("mission.toml");
    std::fs::write(&config, mission).unwrap();
    let config_arg = s(&config);
    let sample = |extra: &[&str], out: &Path| {
        let o = s(out);
        let mut a = vec!["sample-states", "--config", &config_arg, "--count", "3"];
        a.extend_from_slice(extra);
        a.extend_from_slice(&["--out", &o]);
        auv(&a)
    };
    // Targets drawn as training draws them: in the box, reproducible.
    let targets = dir.join("targets.csv");
    ok(&sample(&["--targets", "--seed", "4"], &targets));
    let rows = common::read_csv(&targets);
    assert_eq!(rows.len(), 3);
    assert!(
        rows.iter()
            .all(|r| (-2_890_000.0..=-2_780_000.0).contains(&r[0])
                && (-1_355_000.0..=-1_245_000.0).contains(&r[1]))
    );
    let again = dir.join("again.csv");
    ok(&sample(&["--targets", "--seed", "4"], &again));
    assert_eq!(common::read_csv(&again), rows);
    // States about a chosen target; none without one.
    let states = dir.join("s.csv");
    let t = format!("--target={WATER}");
    ok(&sample(
        &[&t, "--distance", "10000,30000", "--seed", "1"],
        &states,
    ));
    let target = [-2_840_000.0, -1_300_000.0];
    for r in common::read_csv(&states) {
        let d = (r[0] - target[0]).hypot(r[1] - target[1]);
        assert!((10_000.0..=30_000.0).contains(&d), "{r:?}");
    }
    let e = fails(&sample(&["--distance", "10000,30000"], &dir.join("x.csv")));
    assert!(e.contains("--target"), "{e}");
    let model = s(&common::train_quietly(&config, 3, &dir.join("run")));
    let json = dir.join("e.json");
    let evaluate = |target: Option<&str>| {
        let mut a = vec![
            "--threads".to_string(),
            "1".into(),
            "evaluate".into(),
            "--model".into(),
            model.clone(),
            "--initial-states".into(),
            s(&states),
            "--json".into(),
            s(&json),
        ];
        // Without `=`: the value's leading minus is taken as a value, not a flag.
        if let Some(t) = target {
            a.extend(["--target".to_string(), t.to_string()]);
        }
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        auv(&a)
    };
    ok(&evaluate(Some(WATER)));
    let j = common::json(&json);
    assert_eq!(j["original"]["J_dgm"].as_array().unwrap().len(), 3);
    for (t, says) in [
        (None, "pass --target"),
        (Some(LAND), "forecast's land"),
        (Some(NEAR_LAND), "land_clearance"),
        (Some(OUTSIDE), "outside problem.target_region"),
        (Some("1,2,3"), "expected a target X,Y"),
    ] {
        let e = fails(&evaluate(t));
        assert!(e.contains(says), "{t:?}: {e}");
    }
    // The plan steers for the target asked for: its distance column is measured to it
    // (from (-2850000, -1310000): 10 km east and north of the start, 14,142 m).
    let plan = dir.join("plan.csv");
    ok(&auv(&[
        "plan",
        "--model",
        &model,
        &t,
        "--from",
        "-2850000,-1310000",
        "--csv",
        &s(&plan),
    ]));
    let text = std::fs::read_to_string(&plan).unwrap();
    let first: Vec<&str> = text.lines().nth(1).unwrap().split(',').collect();
    let d: f64 = first[6].parse().unwrap();
    assert!((d - 10_000f64.hypot(10_000.0)).abs() < 1e-5, "{first:?}");
    // The same target in longitude/latitude (through the forecast's map): the same plan.
    let cfg = auv_dgm::config::Config::assemble(
        &auv_dgm::config::Config::preset(
            auv_dgm::config::Preset::Quick,
            auv_dgm::model::disturbance::DisturbanceName::None,
        ),
        Some(&config),
        auv_dgm::config::Overrides::default(),
    )
    .unwrap();
    let map = cfg.disturbance.gridded().unwrap().geo().unwrap();
    let [lon, lat] = map.to_lonlat(target[0], target[1]).unwrap();
    let geo_plan = dir.join("geo_plan.csv");
    ok(&auv(&[
        "plan",
        "--model",
        &model,
        &format!("--target=lon={lon},lat={lat}"),
        "--from",
        "-2850000,-1310000",
        "--csv",
        &s(&geo_plan),
    ]));
    // The same point to a micrometre, through the library and through the command line (the
    // start's row: time, state and distance to the target). The rows after it are not
    // compared: the map's round trip moves the target by a few nanometres (3e-9 m here), which
    // turns the heading of a network of three Adam steps by about 5e-5 rad, and the closed
    // loop carries that on.
    let resolved = cfg
        .with_target(Some(auv_dgm::model::gridded::Position::LonLat([lon, lat])))
        .unwrap()
        .problem
        .target;
    let moved = (resolved[0] - target[0]).hypot(resolved[1] - target[1]);
    assert!(moved < 1e-6, "{resolved:?} against {target:?}");
    let start = |p: &Path| -> Vec<f64> {
        let text = std::fs::read_to_string(p).unwrap();
        let row = text.lines().nth(1).unwrap().split(',');
        row.map(|v| v.parse().unwrap()).collect()
    };
    let (a, b) = (start(&plan), start(&geo_plan));
    for k in [0, 1, 2, 3, 4, 6] {
        assert!(
            (a[k] - b[k]).abs() <= 1e-6 * (1.0 + a[k].abs()),
            "{a:?} vs {b:?}"
        );
    }
    assert!(
        (a[5] - b[5]).abs() < 1e-2,
        "the first heading: {a:?} vs {b:?}"
    );
    let e = fails(&auv(&[
        "plan",
        "--model",
        &model,
        "--target=lon=4.6",
        "--from",
        "-2850000,-1310000",
    ]));
    assert!(e.contains("give both lon= and lat="), "{e}");
    let grid = dir.join("g.json");
    ok(&auv(&[
        "--threads",
        "1",
        "optimal",
        "--model",
        &model,
        &t,
        "--grid-search",
        "--initial-states",
        &s(&states),
        "--json",
        &s(&grid),
        "--quiet",
    ]));
    assert_eq!(
        common::json(&grid)["grid_search"].as_array().unwrap().len(),
        3
    );
    // Its control query timed beside another's (here itself): the ratio is printed.
    let out = ok(&auv(&[
        "--threads",
        "1",
        "bench",
        "--inference",
        "--model",
        &model,
        "--model",
        &model,
    ]));
    assert!(
        out.lines().count() == 2 && out.contains("against the first: one state x"),
        "{out}"
    );
    // A network of one target refuses a target.
    let one_config = dir.join("one.toml");
    let one = common::tiny_mission("norkyst_kinematic.toml") + "[network]\nwidth = 6\nlayers = 1\n";
    std::fs::write(&one_config, one).unwrap();
    let single = common::train_quietly(&one_config, 2, &dir.join("single"));
    let e = fails(&auv(&[
        "evaluate",
        "--model",
        &s(&single),
        &t,
        "--initial-states",
        &s(&states),
        "--json",
        &s(&dir.join("one.json")),
    ]));
    assert!(e.contains("one target"), "{e}");
    // A run of one target warm-started from the conditioned network: rewritten for its
    // target, which must be one the network serves (the mission's own lies within the
    // clearance).
    let warm = |target: &str, run: &str| {
        let [x, y] = target.split(',').collect::<Vec<_>>()[..] else {
            unreachable!()
        };
        let path = dir.join(format!("{run}.toml"));
        let text = std::fs::read_to_string(&one_config).unwrap();
        let text = match text.find("target = {") {
            Some(at) => {
                let end = at + text[at..].find('\n').unwrap();
                format!("{}target = [{x}, {y}]{}", &text[..at], &text[end..])
            }
            None => text,
        };
        std::fs::write(&path, text).unwrap();
        let run = s(&dir.join(run));
        auv(&[
            "train",
            "--config",
            &s(&path),
            "--init",
            &model,
            "--steps",
            "2",
            "--out",
            &run,
            "--quiet",
        ])
    };
    ok(&warm(WATER, "warm"));
    let init = common::json(&dir.join("warm/init.json"));
    assert_eq!(
        init["rewritten_for_target"],
        serde_json::json!([-2_840_000.0, -1_300_000.0])
    );
    let e = fails(&warm(NEAR_LAND, "near"));
    assert!(
        e.contains("--init") && e.contains("is not one of them"),
        "{e}"
    );
    // Refused before anything is written.
    assert!(!dir.join("near").exists());
}
