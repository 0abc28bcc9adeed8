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

/// The target and a polygon's vertices in lon/lat land where pyproj puts them (see
/// `model::gridded::mapping::tests`), metres are kept as written, and the text keeps its lines.
#[test]
fn lonlat_positions_become_the_forecasts_metres() {
    let text = mission(
        "{ lon = 4.685, lat = 60.698 }",
        "{ kind = \"polygon\", vertices = [{ lon = 4.52, lat = 60.86 }, [-2811000.0, -1283000.0], { lon = 5.2, lat = 59.9 }] }",
    );
    let out = positions_in_metres(&base(), &text, Path::new("m.toml")).unwrap();
    assert_eq!(out.lines().count(), text.lines().count());
    let cfg = Config::assemble_text(
        &base(),
        Some((&text, Path::new("m.toml"))),
        Default::default(),
    )
    .unwrap()
    .into_inner();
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
