use crate::config::{Config, Preset, TargetRegion};
use crate::model::disturbance::DisturbanceName;
use crate::model::gridded::Position;
use crate::net::Normalisation;
use std::path::Path;

fn conditioned() -> Config {
    super::conditioned_fixture()
}

/// By hand: the box's centre (1, 0) and half-widths (5, 2); the paper's units (tau = 1,
/// L = 1 for speed 1 and T = 10): z = (t, x - 1, y, (x_T - 1) / 5, y_T / 2); the target in the
/// velocity slots, which a kinematic state holds at 0.
#[test]
fn the_target_enters_the_velocity_slots_of_the_input() {
    let c = conditioned();
    let region = c.problem.target_region.unwrap();
    assert_eq!(
        (region.centre(), region.half_widths()),
        ([1.0, 0.0], [5.0, 2.0])
    );
    // Without a target named, the box's centre stands in.
    assert_eq!(c.problem.target, [1.0, 0.0]);
    let n = Normalisation::conditioned(&c.scales(), &region, [-3.0, 1.0]);
    let z = n.input(&[2.0, -1.5, 0.0, 0.0], 4.0);
    let want = [4.0, 1.0, -1.5, -0.8, 0.5];
    for i in 0..5 {
        assert!((z[i] - want[i]).abs() < 1e-15, "{z:?}");
    }
    // The target does not move: its residual direction is 0 for a kinematic vehicle.
    let (d, _) = c
        .surrogate()
        .residual_coefficients(&[2.0, -1.5, 0.0, 0.0], 4.0);
    assert_eq!(n.residual_direction(&d)[3..], [0.0, 0.0]);
    let chosen = c.with_target(Some(Position::Plane([-3.0, 1.0]))).unwrap();
    assert_eq!(chosen.normalisation(), n);
}

/// A target is chosen at use: refused outside the box, on the obstacle, within the clearance,
/// missing for a conditioned network and given to a network of one target; each by name.
#[test]
fn a_target_is_checked_where_it_is_chosen() {
    let c = conditioned();
    let err = |t: Option<[f64; 2]>| {
        c.with_target(t.map(Position::Plane))
            .unwrap_err()
            .to_string()
    };
    let e = err(None);
    assert!(e.contains("--target") && e.contains("target_region"), "{e}");
    let e = err(Some([7.0, 0.0]));
    assert!(e.contains("outside problem.target_region"), "{e}");
    let e = err(Some([3.0, 1.5]));
    assert!(e.contains("problem.obstacles[0]"), "{e}");
    let e = err(Some([3.0, 0.2]));
    assert!(e.contains("land_clearance"), "{e}");
    let e = err(Some([f64::NAN, 0.0]));
    assert!(e.contains("finite"), "{e}");
    let chosen = c.with_target(Some(Position::Plane([-3.0, 1.0]))).unwrap();
    assert_eq!(chosen.problem.target, [-3.0, 1.0]);
    let single = Config::preset(Preset::Quick, DisturbanceName::Constant);
    assert_eq!(single.with_target(None).unwrap(), single);
    let e = single
        .with_target(Some(Position::Plane([1.0, 1.0])))
        .unwrap_err()
        .to_string();
    assert!(e.contains("one target"), "{e}");
}

/// What a conditioned mission cannot be: a dynamic vehicle, a target named beside the region, a
/// region beyond the sampling box, one with no target far enough from the obstacles.
#[test]
fn a_region_mission_is_checked_when_it_is_read() {
    let base = Config::preset(Preset::Quick, DisturbanceName::Constant);
    let laid = |text: &str| {
        Config::overlay_str(&base, text, Path::new("bad.toml"))
            .unwrap_err()
            .to_string()
    };
    let region = "[problem]\ntarget_region = { x = [-4.0, 6.0], y = [-2.0, 2.0] }\n";
    let e = laid(region);
    assert!(e.contains("kinematic"), "{e}");
    let kinematic = "[vehicle]\nkind = \"kinematic\"\nspeed = 1.0\n[problem]\n";
    for (problem, refusal) in [
        (
            "target = [1.0, 0.0]\ntarget_region = { x = [-4.0, 6.0], y = [-2.0, 2.0] }\n",
            "name one",
        ),
        (
            "target_region = { x = [-4.0, 60.0], y = [-2.0, 2.0] }\n",
            "beyond the sampling box",
        ),
        (
            "target_region = { x = [-4.0, 6.0], y = [-2.0, 2.0], land_clearance = 100.0 }\n[[problem.obstacles]]\nkind = \"circle\"\ncentre = [3.0, 1.5]\nradius = 1.0\n",
            "no point at least land_clearance",
        ),
        (
            "target_region = { x = [6.0, -4.0], y = [-2.0, 2.0] }\n",
            "target_region.x",
        ),
    ] {
        let e = laid(&format!("{kinematic}{problem}"));
        assert!(e.contains(refusal), "{problem}: {e}");
    }
    assert!(
        TargetRegion {
            x: [0.0, 1.0],
            y: [0.0, 1.0],
            land_clearance: -1.0
        }
        .validate()
        .is_err()
    );
}
