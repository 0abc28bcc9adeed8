//! A problem in other units is the same problem: lengths multiplied by `l` and times by `s`
//! (speeds by `l / s`, accelerations by `l / s^2`, friction by `1 / s`) give, from the same
//! network weights in the rescaled problem's units, the rescaled closed-loop trajectory, up to
//! rounding; and a preset's recipe follows the problem into its units.

use auv_dgm::config::{Config, Preset};
use auv_dgm::control::policy::DgmPolicy;
use auv_dgm::control::{evaluate::evaluate, protocol::Protocol};
use auv_dgm::model::disturbance::{Disturbance, DisturbanceName};
use auv_dgm::model::obstacle::Obstacle;
use auv_dgm::net::DgmNet;
use rand::SeedableRng;
use std::path::Path;

/// The paper's problem with a target off the origin, a current plus a constant field and two
/// obstacles, written with lengths times `l` and times times `s`.
fn problem(l: f64, s: f64) -> Config {
    let mut c = Config::preset(Preset::Quick, DisturbanceName::Constant);
    let acc = l / (s * s);
    c.vehicle.thrust = acc;
    c.vehicle.friction = 0.5 / s;
    c.disturbance = Disturbance::Sum {
        terms: vec![
            Disturbance::Current {
                strength: 0.4 * acc,
                centre_y: 3.0 * l,
                width: 1.5 * l,
            },
            Disturbance::Constant {
                strength: 0.3 * acc,
                direction: 0.7,
            },
        ],
    };
    c.problem.target = [2.0 * l, -l];
    c.problem.target_radius = 0.5 * l;
    c.problem.distance_threshold = 0.5 * l;
    c.problem.cost_gain = 1.0 / l;
    c.problem.horizon = 10.0 * s;
    c.problem.time_step = 0.01 * s;
    c.problem.obstacles = vec![
        Obstacle::Circle {
            centre: [-l, 2.0 * l],
            radius: 1.0 * l,
        },
        Obstacle::Polygon {
            vertices: vec![[4.0 * l, -4.0 * l], [5.0 * l, -4.0 * l], [4.5 * l, 3.0 * l]],
        },
    ];
    c.problem.avoidance.margin *= l;
    c.problem.avoidance.smoothing *= l;
    c.sampling.time = [-s, 10.0 * s];
    c.sampling.position_x = Some([-18.0 * l, 22.0 * l]);
    c.sampling.position_y = Some([-21.0 * l, 19.0 * l]);
    c.validate().unwrap();
    c
}

#[test]
fn a_rescaled_problem_gives_the_rescaled_trajectories() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let net = DgmNet::<f32>::glorot(Default::default(), &mut rng).cast::<f64>();
    let states = [
        [-6.0, 0.5, 0.3, -0.2],
        [7.0, 6.0, -1.0, 0.5],
        [-3.0, -5.0, 0.0, 1.5],
        [1.0, 5.0, 0.0, 0.0],
        // Just above the circle, moving into it.
        [-1.0, 3.3, 0.0, -1.5],
    ];
    let base = problem(1.0, 1.0);
    let pa = Protocol::of(&base);
    let a = evaluate(
        &states,
        &pa,
        &DgmPolicy::normalised(net.clone(), "a", base.normalisation()),
    );
    for (l, s) in [(100.0, 100.0), (1000.0, 3.0), (0.01, 7.5)] {
        let cfg = problem(l, s);
        let pb = Protocol::of(&cfg);
        let scaled: Vec<[f64; 4]> = states
            .iter()
            .map(|x| [x[0] * l, x[1] * l, x[2] * l / s, x[3] * l / s])
            .collect();
        let b = evaluate(
            &scaled,
            &pb,
            &DgmPolicy::normalised(net.clone(), "b", cfg.normalisation()),
        );
        assert_eq!(pb.grid.steps, pa.grid.steps);
        for (ta, tb) in a
            .policy
            .iter()
            .zip(&b.policy)
            .chain(a.baseline.iter().zip(&b.baseline))
        {
            assert_eq!(ta.collision, tb.collision, "l {l} s {s}");
            for (xa, xb) in ta.states.iter().zip(&tb.states) {
                let want = [xa[0] * l, xa[1] * l, xa[2] * l / s, xa[3] * l / s];
                for k in 0..4 {
                    let unit = if k < 2 { l } else { l / s };
                    assert!(
                        (xb[k] - want[k]).abs() <= 1e-9 * unit * 20.0,
                        "l {l} s {s}: {xb:?} vs {want:?}"
                    );
                }
            }
        }
        // Scores: reach times in the new time unit, the cost (an integral of a dimensionless
        // rate) too; collisions the same.
        let (ea, eb) = (&a.evaluation, &b.evaluation);
        assert_eq!(ea.collisions, eb.collisions);
        for (x, y) in ea.original.J_dgm.iter().zip(&eb.original.J_dgm) {
            assert!((y - x * s).abs() < 1e-6 * s, "{x} {y}");
        }
        for (x, y) in ea.surrogate.J_dgm.iter().zip(&eb.surrogate.J_dgm) {
            assert!((y - x * s).abs() < 1e-6 * s, "{x} {y}");
        }
    }
    // The obstacles matter here: both policies collide from the last state.
    assert!(a.evaluation.collisions.baseline_states.contains(&4));
    assert!(a.evaluation.collisions.dgm_states.contains(&4));
}

/// Laying a file that writes the paper's constant-field problem in units x100 over the quick
/// preset carries the preset's lengths, speeds, times and gains into those units; what the
/// file sets stays as written.
#[test]
fn a_preset_follows_the_problem_into_its_units() {
    let base = Config::preset(Preset::Quick, DisturbanceName::Constant);
    let text = "[vehicle]\nthrust = 0.01\nfriction = 0.005\n\
                [disturbance]\nkind = \"constant\"\nstrength = 0.005\ndirection = 0.7853981633974483\n\
                [problem]\nhorizon = 1000.0\ntime_step = 1.0\ntarget = [300.0, -200.0]\ntarget_radius = 50.0\ncost_gain = 0.01\n\
                [sampling]\nnear_target_radius = 150.0\n";
    let c = Config::overlay_str(&base, text, Path::new("scaled.toml")).unwrap();
    let sc = c.scales();
    assert_eq!((sc.time, sc.speed, sc.length), (100.0, 1.0, 100.0));
    // Set by the file.
    assert_eq!(c.problem.cost_gain, 0.01);
    assert_eq!(c.sampling.near_target_radius, 150.0);
    // Carried: the threshold 0.5 m -> 50 m, the box +-20 m around the target -> +-2 km around
    // (300, -200), the time box [-1, 10] s -> [-100, 1000] s, velocities +-4 m/s unchanged.
    assert!((c.problem.distance_threshold - 50.0).abs() < 1e-9);
    assert_eq!(
        c.sampling.position_box(),
        [[-1700.0, 2300.0], [-2200.0, 1800.0]]
    );
    assert!((c.sampling.time[0] + 100.0).abs() < 1e-6 && c.sampling.time[1] == 1000.0);
    assert_eq!(c.sampling.velocity, [-4.0, 4.0]);
    assert_eq!(c.problem.time_step, 1.0);
    let n = c.normalisation();
    assert_eq!(n.offset, [0.0, 300.0, -200.0, 0.0, 0.0]);
    assert_eq!(n.scale, [100.0, 100.0, 100.0, 1.0, 1.0]);
    assert_eq!(n.value, 100.0);
    // The paper's problem is its own units: nothing moves.
    let same =
        Config::overlay_str(&base, "[problem]\nhorizon = 10.0\n", Path::new("p.toml")).unwrap();
    assert_eq!(*same, base);
    assert_eq!(base.normalisation(), auv_dgm::net::Normalisation::IDENTITY);
}

/// What is inconsistent is refused by field: a time step that does not divide the horizon, a
/// target outside the box, a non-positive thrust, obstacles on the target or over the whole
/// box, a self-crossing polygon.
#[test]
fn inconsistent_problems_are_refused_by_field() {
    let base = Config::preset(Preset::Quick, DisturbanceName::Constant);
    let p = Path::new("mission.toml");
    for (text, field, says) in [
        (
            "[problem]\ntime_step = 0.03\n",
            "problem.time_step",
            "whole number",
        ),
        (
            "[problem]\ntime_step = 1e-9\n",
            "problem.time_step",
            "at most",
        ),
        ("[vehicle]\nthrust = 0.0\n", "vehicle.thrust", "> 0"),
        ("[vehicle]\nthrust = -1.0\n", "vehicle.thrust", "> 0"),
        (
            "[problem]\ntarget = [30.0, 0.0]\n[sampling]\nposition = [-20.0, 20.0]\n",
            "problem.target",
            "outside the sampling box",
        ),
        (
            "[[problem.obstacles]]\nkind = \"circle\"\ncentre = [0.2, 0.0]\nradius = 1.0\n",
            "problem.obstacles[0]",
            "holds the target",
        ),
        (
            "[[problem.obstacles]]\nkind = \"circle\"\ncentre = [1.0, 0.0]\nradius = 0.7\n",
            "problem.obstacles[0]",
            "target disc",
        ),
        (
            "[[problem.obstacles]]\nkind = \"polygon\"\nvertices = [[-30.0, -30.0], [30.0, -30.0], [30.0, 30.0], [-30.0, 30.0]]\n",
            "problem.obstacles",
            "cover the whole sampling box",
        ),
        (
            "[[problem.obstacles]]\nkind = \"polygon\"\nvertices = [[3.0, 3.0], [5.0, 5.0], [5.0, 3.0], [3.0, 5.0]]\n",
            "problem.obstacles[0].vertices",
            "simple",
        ),
        (
            "[[problem.obstacles]]\nkind = \"square\"\n",
            "square",
            "line 2",
        ),
        (
            "[problem.avoidance]\nsmoothing = 0.0\n",
            "problem.avoidance.smoothing",
            "> 0",
        ),
    ] {
        let e = Config::overlay_str(&base, text, p).unwrap_err().to_string();
        assert!(
            e.contains("mission.toml") && e.contains(field) && e.contains(says),
            "{text}: {e}"
        );
    }
}
