use super::*;
use crate::control::policy::Policy;
use crate::control::simulate::TimeGrid;
use crate::model::gridded::GriddedCurrent;
use crate::model::gridded::fixtures::{forecast_field, uniform};
use crate::model::gridded::perturb::write_cf;
use crate::model::vehicle::Dynamics;

/// Writes the truth `truth` to `path` and returns the forecast beside it: 0.2 m/s east for
/// 2 h, land in the lowest corner.
fn write_pair(truth: &GriddedCurrent, path: &Path) -> Disturbance {
    write_cf(truth, "2020-01-01T00:00:00Z", "test", path).unwrap();
    forecast_field(uniform([0.2, 0.0], 2, 0))
}

/// Always heading east.
struct East;
impl Policy for East {
    fn name(&self) -> &str {
        "east"
    }
    fn controls(&self, _: &[State], _: f64, out: &mut [f64]) {
        out.fill(0.0);
    }
}

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("auv_truth_{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The forecast says 0.2 m/s east, the truth 0.3 m/s north: a kinematic vehicle of 1 m/s
/// heading east for 600 s (60 steps of 10 s) moves 720 m east in the forecast and, in the truth,
/// 600 m east and 180 m north, exactly (Euler steps of a constant velocity); the truth's land
/// replaces the forecast's among the obstacles; the JSON names the truth.
#[test]
fn the_vehicle_sails_in_the_truth_with_the_truths_land() {
    let d = dir();
    let path = d.join("truth.nc");
    let forecast = write_pair(&uniform([0.0, 0.3], 2, 1), &path);
    let mut protocol = Protocol::paper(Dynamics::kinematic(1.0, forecast.clone()));
    protocol.grid = TimeGrid::of(600.0, 10.0);
    protocol.target = [800.0, 0.0];
    protocol.obstacles = forecast.land().into_iter().collect();
    let truth = Truth::read(&path, &forecast, 600.0, [-200.0, 800.0], [-300.0, 0.0]).unwrap();
    let sailed = truth.protocol(&protocol);
    let start: State = [-200.0, -300.0, 0.0, 0.0];
    let end = |p: &Protocol| *p.rollout(&[start], &East)[0].states.last().unwrap();
    let (f, t) = (end(&protocol), end(&sailed));
    assert!(
        (f[0] - (-200.0 + 1.2 * 600.0)).abs() < 1e-4 && (f[1] + 300.0).abs() < 1e-9,
        "{f:?}"
    );
    assert!((t[0] - (-200.0 + 600.0)).abs() < 1e-4, "{t:?}");
    assert!((t[1] - (-300.0 + 0.3 * 600.0)).abs() < 1e-4, "{t:?}");
    // Land: the forecast's corner is water in the truth, the truth's corner is land.
    let on_land = |p: &Protocol, x: f64, y: f64| p.obstacles.iter().any(|o| o.contains([x, y]));
    assert!(on_land(&protocol, -900.0, -900.0) && !on_land(&sailed, -900.0, -900.0));
    assert!(!on_land(&protocol, 900.0, 900.0) && on_land(&sailed, 900.0, 900.0));
    assert_eq!(truth.scored_in().field, "truth");
    assert_eq!(truth.scored_in().file.as_deref(), Some(path.as_path()));
    // The same controls open loop: the truth's drift too, and no collision.
    let sailed_open = sail_open_loop(&[start], &[vec![0.0; 60]], &sailed);
    assert!(!sailed_open[0].1);
    std::fs::remove_dir_all(&d).unwrap();
}

/// Refused by name: a truth that does not last the horizon or cover the starts, and a model
/// not trained in a forecast.
#[test]
fn a_truth_that_cannot_serve_is_refused_by_name() {
    let d = dir().join("refusals");
    std::fs::create_dir_all(&d).unwrap();
    let path = d.join("short.nc");
    let forecast = write_pair(&uniform([0.0, 0.3], 1, 1), &path);
    let e = Truth::read(&path, &forecast, 7200.0, [0.0, 1.0], [0.0, 1.0])
        .unwrap_err()
        .to_string();
    assert!(e.contains("short.nc") && e.contains("horizon"), "{e}");
    let e = Truth::read(&path, &forecast, 3600.0, [0.0, 5000.0], [0.0, 1.0])
        .unwrap_err()
        .to_string();
    assert!(e.contains("short.nc") && e.contains("does not hold"), "{e}");
    let swirl = Disturbance::preset(crate::model::disturbance::DisturbanceName::Swirl);
    let e = Truth::read(&path, &swirl, 3600.0, [0.0, 1.0], [0.0, 1.0])
        .unwrap_err()
        .to_string();
    assert!(e.contains("--truth") && e.contains("forecast"), "{e}");
    std::fs::remove_dir_all(&d).unwrap();
}
