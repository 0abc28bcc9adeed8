use super::*;
use crate::config::Preset;
use crate::model::disturbance::DisturbanceName;

/// A NorKyst mission with `target` and an obstacle given as `position` (a TOML value).
fn mission(target: &str, obstacle: &str) -> String {
    let file = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/norkyst800_subset_16Nov2015.nc"
    );
    format!(
        "[disturbance]\nkind = \"gridded\"\nfile = \"{file}\"\nstart_time = \"2015-11-16T06:00:00Z\"\n\n\
         [vehicle]\nkind = \"kinematic\"\nspeed = 2.0\n\n\
         [problem]\ntarget = {target}\ntarget_radius = 500.0\nhorizon = 28800.0\ntime_step = 10.0\n\
         obstacles = [{obstacle}]\n\n\
         [sampling]\nposition_x = [-2890000.0, -2780000.0]\nposition_y = [-1355000.0, -1245000.0]\n"
    )
}

fn base() -> Config {
    Config::preset(Preset::Quick, DisturbanceName::Swirl)
}

/// The mission `text` assembled over [`base`], after checking that its positions in metres
/// keep its lines.
fn assembled_keeping_lines(text: &str) -> Config {
    let out = positions_in_metres(&base(), text, Path::new("m.toml")).unwrap();
    assert_eq!(out.lines().count(), text.lines().count());
    Config::assemble_text(
        &base(),
        Some((text, Path::new("m.toml"))),
        Default::default(),
    )
    .unwrap()
    .into_inner()
}

/// The target and a polygon's vertices in lon/lat land where pyproj puts them (see
/// `model::gridded::mapping::tests`), metres are kept as written, and the text keeps its lines.
#[test]
fn lonlat_positions_become_the_forecasts_metres() {
    let text = mission(
        "{ lon = 4.685, lat = 60.698 }",
        "{ kind = \"polygon\", vertices = [{ lon = 4.52, lat = 60.86 }, [-2811000.0, -1283000.0], { lon = 5.2, lat = 59.9 }] }",
    );
    let cfg = assembled_keeping_lines(&text);
    let t = cfg.problem.target;
    assert!(
        (t[0] + 2823993.7336).abs() < 1e-3 && (t[1] + 1297996.3764).abs() < 1e-3,
        "{t:?}"
    );
    let crate::model::obstacle::Obstacle::Polygon { vertices } = &cfg.problem.obstacles[0] else {
        panic!("{:?}", cfg.problem.obstacles)
    };
    assert!((vertices[0][0] + 2811389.7164).abs() < 1e-3);
    assert_eq!(vertices[1], [-2811000.0, -1283000.0]);
    assert!((vertices[2][1] + 1361055.4915).abs() < 1e-3);
    // Metres only: the text is not touched.
    let metres = mission("[-2824000.0, -1298000.0]", "");
    assert!(matches!(
        positions_in_metres(&base(), &metres, Path::new("m.toml")).unwrap(),
        Cow::Borrowed(_)
    ));
}

/// Refused with the file and line: a latitude beyond the pole, a key that is not lon/lat, a
/// position in lon/lat for a field with no map (the paper's swirl).
#[test]
fn unusable_lonlat_positions_are_refused_with_the_line() {
    for (target, says) in [
        ("{ lon = 4.685, lat = 91.0 }", "latitude"),
        ("{ lon = 4.685, lati = 60.0 }", "`lati`"),
        ("{ lon = \"4E\", lat = 60.0 }", "number of degrees"),
    ] {
        let e = Config::overlay_str(&base(), &mission(target, ""), Path::new("m.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("m.toml") && e.contains("line 11") && e.contains(says),
            "{e}"
        );
    }
    let e = Config::overlay_str(
        &base(),
        "[problem]\ntarget = { lon = 4.6, lat = 60.0 }\n",
        Path::new("p.toml"),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("p.toml") && e.contains("gridded"), "{e}");
}

/// The NorKyst mission with `region` for its target region (and no target).
fn region_mission(region: &str) -> String {
    mission("[-2824000.0, -1298000.0]", "").replace(
        "target = [-2824000.0, -1298000.0]",
        &format!("target_region = {region}"),
    )
}

/// A target region in lon/lat becomes the smallest box of the plane that holds it: every
/// point of its edges inside, each side touched, the other keys kept, the lines kept.
#[test]
fn a_lonlat_target_region_becomes_the_box_of_the_plane_that_holds_it() {
    let text = region_mission("{ lon = [4.5, 4.9], lat = [60.6, 60.8], land_clearance = 2000.0 }");
    let cfg = assembled_keeping_lines(&text);
    let r = cfg.problem.target_region.expect("a region");
    assert_eq!(r.land_clearance, 2000.0);
    // `auv-dgm config` shows the box as the file's (no origin comment on its lines).
    let shown = cfg
        .explain(
            &base(),
            Preset::Quick,
            &text,
            Path::new("m.toml"),
            Default::default(),
        )
        .unwrap();
    let at = shown.find("[problem.target_region]").expect(&shown);
    let region_lines = shown[at..].split("\n\n").next().unwrap();
    assert!(
        region_lines.contains("x = [") && !region_lines.contains('#'),
        "{region_lines}"
    );
    let map = cfg.disturbance.gridded().unwrap().geo().unwrap().clone();
    let mut touched = [false; 4];
    for k in 0..=400 {
        let f = k as f64 / 400.0;
        let (lon, lat) = (4.5 + 0.4 * f, 60.6 + 0.2 * f);
        for (a, b) in [(lon, 60.6), (lon, 60.8), (4.5, lat), (4.9, lat)] {
            let [x, y] = map.to_plane(a, b).unwrap();
            // Within a metre: the edges are sampled at 65 points.
            assert!(
                x > r.x[0] - 1.0 && x < r.x[1] + 1.0 && y > r.y[0] - 1.0 && y < r.y[1] + 1.0,
                "({a}, {b}) -> ({x}, {y}) outside {r:?}"
            );
            for (i, side) in [x - r.x[0], r.x[1] - x, y - r.y[0], r.y[1] - y]
                .iter()
                .enumerate()
            {
                touched[i] |= side.abs() < 1.0;
            }
        }
    }
    assert_eq!(touched, [true; 4], "{r:?}");
    // 0.4 degrees of longitude at 60.7 N (21.8 km) and 0.2 of latitude (22.2 km), turned by
    // the projection: more than 15 km each way in the plane.
    assert!(
        r.x[1] - r.x[0] > 15_000.0 && r.y[1] - r.y[0] > 15_000.0,
        "{r:?}"
    );
    for (region, says) in [
        ("{ lon = [4.5, 4.9], y = [0.0, 1.0] }", "either x and y"),
        ("{ lon = [4.9, 4.5], lat = [60.6, 60.8] }", "lo < hi"),
        ("{ lon = [4.5, 4.9] }", "either x and y"),
    ] {
        let e = Config::overlay_str(&base(), &region_mission(region), Path::new("m.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("m.toml") && e.contains("line 11") && e.contains(says),
            "{region}: {e}"
        );
    }
}
