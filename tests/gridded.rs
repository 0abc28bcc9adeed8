//! Missions in a gridded forecast (`[disturbance] kind = "gridded"`): the configuration reads
//! the file beside it, the dynamics feel `p = kf w`, a model records the file and its data's
//! checksum and refuses other data under that name, and accepts a moved copy.

mod common;

use auv_dgm::config::{Config, Overrides, Preset};
use auv_dgm::control::loaded::{load_model, load_model_with};
use auv_dgm::model::disturbance::DisturbanceName;
use auv_dgm::train::{RunOptions, train_to_dir};
use std::path::{Path, PathBuf};

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("data")
        .join(name)
}

/// A NorKyst mission file in `dir` naming `forecast.nc` beside it (relative), tiny training.
fn mission(dir: &Path) -> PathBuf {
    std::fs::copy(
        data("norkyst800_subset_16Nov2015.nc"),
        dir.join("forecast.nc"),
    )
    .unwrap();
    let text = r#"
[disturbance]
kind = "gridded"
file = "forecast.nc"
start_time = "2015-11-16T06:00:00Z"

[vehicle]
thrust = 0.02
friction = 0.01

[problem]
target = [-2830000.0, -1300000.0]
target_radius = 500.0
horizon = 28800.0
time_step = 10.0

[sampling]
position_x = [-2900000.0, -2760000.0]
position_y = [-1370000.0, -1240000.0]
interior_points = 64
terminal_points = 32

[network]
width = 6
layers = 1

[training]
steps = 3
"#;
    let p = dir.join("mission.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn assemble(file: &Path) -> auv_dgm::Result<auv_dgm::config::Validated> {
    Config::assemble(
        &Config::preset(Preset::Quick, DisturbanceName::None),
        Some(file),
        Overrides::default(),
    )
}

#[test]
fn a_gridded_mission_reads_its_file_and_the_dynamics_feel_the_drag() {
    let dir = common::temp_dir("gridded_mission");
    let cfg = assemble(&mission(&dir)).unwrap();
    let g = cfg.disturbance.gridded().expect("read");
    assert_eq!(g.shape(), (67, 201, 301));
    let d = cfg.dynamics();
    // p = kf w: dv/dt = a u - kf (v - w).
    let (x, y, t) = (-2_830_123.0, -1_300_456.0, 3600.0);
    let w = g.sample(x, y, t).w;
    let f = d.drift(&[x, y, 0.3, -0.2], t);
    assert!((f[2] - 0.01 * (w[0] - 0.3)).abs() < 1e-15, "{f:?} {w:?}");
    assert!((f[3] - 0.01 * (w[1] + 0.2)).abs() < 1e-15, "{f:?} {w:?}");
    assert!(w[0] != 0.0 || w[1] != 0.0);
    // The Jacobian of p against central differences (f64).
    let j = d.disturbance_jacobian(x, y, t);
    for (k, (dx, dy)) in [(1.0, 0.0), (0.0, 1.0)].into_iter().enumerate() {
        let (a, b) = (
            d.disturbance_at(x + dx, y + dy, t),
            d.disturbance_at(x - dx, y - dy, t),
        );
        for c in 0..2 {
            let fd = (a[c] - b[c]) / 2.0;
            assert!((fd - j[c][k]).abs() < 1e-14, "{c} {k}: {fd} {}", j[c][k]);
        }
    }
    // The stored path is the resolved one.
    let text = cfg.to_toml();
    assert!(
        text.contains(&dir.join("forecast.nc").display().to_string()),
        "{text}"
    );
    assert!(text.contains("checksum"), "{text}");
}

#[test]
fn a_model_records_its_forecast_and_refuses_other_data() {
    let dir = common::temp_dir("gridded_model");
    let cfg = assemble(&mission(&dir)).unwrap();
    let run = dir.join("run");
    train_to_dir(&cfg, &run, RunOptions::default()).unwrap();
    let model = run.join("model.safetensors");
    let m = load_model(&model, None).unwrap();
    assert_eq!(
        m.protocol.dynamics.disturbance.gridded().unwrap().checksum,
        cfg.disturbance.gridded().unwrap().checksum
    );
    // A moved copy given on the command line is accepted; then the original moves away.
    let copy = dir.join("elsewhere.nc");
    std::fs::rename(dir.join("forecast.nc"), &copy).unwrap();
    let e = load_model(&model, None).unwrap_err().to_string();
    assert!(e.contains("--current-file"), "{e}");
    assert!(load_model_with(&model, None, Some(&copy), None).is_ok());
    // Other data under the file's name is refused, naming both checksums.
    std::fs::copy(data("Arctic20_1to5Feb_2016.nc"), dir.join("forecast.nc")).unwrap();
    let e = load_model(&model, None).unwrap_err().to_string();
    assert!(
        e.contains("holds other data") && e.contains("--current-file"),
        "{e}"
    );
}

#[test]
fn a_forecast_that_cannot_serve_the_mission_is_refused() {
    let dir = common::temp_dir("gridded_bad");
    let file = mission(&dir);
    let text = std::fs::read_to_string(&file).unwrap();
    let cases = [
        (
            "horizon = 28800.0\ntime_step = 10.0",
            "horizon = 300000.0\ntime_step = 100.0",
            "does not cover the horizon",
        ),
        (
            "position_x = [-2900000.0, -2760000.0]",
            "position_x = [-3000000.0, -2760000.0]",
            "sampling box",
        ),
        (
            "start_time = \"2015-11-16T06:00:00Z\"",
            "start_time = \"16 Nov 2015\"",
            "disturbance.start_time",
        ),
        (
            "file = \"forecast.nc\"",
            "file = \"missing.nc\"",
            "missing.nc",
        ),
    ];
    for (from, to, want) in cases {
        let bad = dir.join("bad.toml");
        std::fs::write(&bad, text.replace(from, to)).unwrap();
        let e = assemble(&bad).unwrap_err().to_string();
        assert!(e.contains(want), "{to}: {e}");
    }
}

/// The forecast's land is an obstacle of the mission: starts on land are refused, a
/// trajectory that reaches land has run aground (stops there, counted as a collision), and
/// one that keeps to the water never touches land.
#[test]
fn land_is_an_obstacle_and_running_aground_is_a_collision() {
    use auv_dgm::control::{evaluate::evaluate, protocol::Protocol};
    use auv_dgm::model::obstacle::{Obstacle, containing};
    let dir = common::temp_dir("gridded_land");
    let cfg = assemble(&mission(&dir)).unwrap();
    let protocol = Protocol::of(&cfg);
    let land = protocol
        .obstacles
        .iter()
        .position(|o| matches!(o, Obstacle::Land { .. }))
        .expect("the forecast's land");
    let g = cfg.disturbance.gridded().unwrap();
    // Land and water nodes of the box.
    let node = |c: usize| [g.x[c % g.x.len()], g.y[c / g.x.len()]];
    let on_land = (0..g.land.len())
        .find(|&c| g.land[c] && node(c)[0] > -2_900_000.0 && node(c)[1] > -1_370_000.0)
        .map(node)
        .unwrap();
    assert_eq!(containing(&protocol.obstacles, on_land), Some(land));
    let e = protocol
        .check_initial_states(
            &[[on_land[0], on_land[1], 0.0, 0.0]],
            &[2],
            Path::new("s.csv"),
        )
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("s.csv:2") && e.contains("inside an obstacle"),
        "{e}"
    );
    // Starts in the water all over the box: the baseline's trajectories, heading straight
    // for the target, either run aground (stopping on land) or never touch it.
    let starts: Vec<[f64; 4]> = (0..g.land.len())
        .step_by(997)
        .map(node)
        .filter(|p| {
            (-2_900_000.0..-2_760_000.0).contains(&p[0])
                && (-1_370_000.0..-1_240_000.0).contains(&p[1])
                && containing(&protocol.obstacles, *p).is_none()
        })
        .map(|p| [p[0], p[1], 0.0, 0.0])
        .collect();
    assert!(starts.len() >= 10, "{}", starts.len());
    let base = protocol.rollout(&starts, &protocol.baseline());
    let mut aground = 0;
    for t in &base {
        match t.contact_index() {
            Some(k) => {
                aground += 1;
                let p = [t.states[k][0], t.states[k][1]];
                // The contact point is on land (its nearest node is masked); the smooth signed
                // distance the penalty uses puts the coast within a cell (800 m) of it.
                assert!(protocol.obstacles[land].contains(p), "{p:?}");
                let (sd, _) = protocol.obstacles[land].signed_distance_and_gradient(p);
                assert!(sd < 800.0, "{p:?}: {sd}");
                assert!(
                    t.states[k..].iter().all(|s| s == &t.states[k]),
                    "stops there"
                );
            }
            None => assert!(
                t.states
                    .iter()
                    .all(|s| !protocol.obstacles[land].contains([s[0], s[1]]))
            ),
        }
    }
    assert!(aground > 0, "some straight paths cross the skerries");
    let run = evaluate(&starts, &protocol, &protocol.baseline());
    assert_eq!(run.evaluation.collisions.baseline, aground);
    // A target on land is refused, naming the forecast.
    let text = std::fs::read_to_string(dir.join("mission.toml"))
        .unwrap()
        .replace(
            "target = [-2830000.0, -1300000.0]",
            &format!("target = [{}, {}]", on_land[0], on_land[1]),
        );
    let bad = dir.join("on_land.toml");
    std::fs::write(&bad, text).unwrap();
    let e = assemble(&bad).unwrap_err().to_string();
    assert!(
        e.contains("the forecast's land") && e.contains("holds the target"),
        "{e}"
    );
}

/// The land-aware grid search for a kinematic vehicle in the NorKyst forecast: its route
/// touches no land, is no later than the straight course wherever that arrives without running
/// aground (less the search's direction error, at most 1.3%), no earlier than the bound of
/// making good `speed + max |w|` over the distance, and the route's controls, simulated as
/// `evaluate` does, reach the target without running aground within 2% of its time; the direct
/// optimiser started from it is no later than the route. The dynamic vehicle of the same
/// still-water speed gets the same route and follows it afloat, later by less than the time
/// to accelerate.
#[test]
fn the_grid_search_routes_a_kinematic_vehicle_around_land() {
    use auv_dgm::control::grid_search::{kinematic_route, route_controls};
    use auv_dgm::control::simulate::simulate_controls_among;
    use auv_dgm::control::{protocol::Protocol, score::reach_time};
    use auv_dgm::model::obstacle::first_contact;
    let dir = common::temp_dir("gridded_route");
    let text = std::fs::read_to_string(mission(&dir)).unwrap().replace(
        "thrust = 0.02\nfriction = 0.01",
        "kind = \"kinematic\"\nspeed = 2.0",
    );
    let file = dir.join("kinematic.toml");
    std::fs::write(&file, text).unwrap();
    let cfg = assemble(&file).unwrap();
    let protocol = Protocol::of(&cfg);
    assert!(protocol.dynamics.is_kinematic());
    let g = cfg.disturbance.gridded().unwrap();
    let wmax =
        g.u.iter()
            .zip(&g.v)
            .filter(|(u, v)| u.is_finite() && v.is_finite())
            .map(|(u, v)| (*u as f64).hypot(*v as f64))
            .fold(0.0f64, f64::max);
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(3);
    let starts =
        auv_dgm::control::states::ring_states(&cfg, 12, [15_000.0, 30_000.0], &mut rng).unwrap();
    let base = protocol.rollout(&starts, &protocol.baseline());
    let mut routed = 0;
    for (s, b) in starts.iter().zip(&base) {
        let Some(route) = kinematic_route(s, &protocol) else {
            continue;
        };
        routed += 1;
        for w in route.path.windows(2) {
            assert!(
                first_contact(&protocol.obstacles, w[0], w[1]).is_none(),
                "{w:?}"
            );
        }
        let d = (s[0] - protocol.target[0]).hypot(s[1] - protocol.target[1]) - protocol.radius;
        assert!(
            route.arrival >= d / (2.0 + wmax),
            "{} < {}",
            route.arrival,
            d / (2.0 + wmax)
        );
        let tb = reach_time(b, protocol.target, protocol.radius, &protocol.grid);
        if b.collision.is_none() && tb < protocol.grid.horizon - protocol.grid.dt {
            assert!(
                route.arrival <= 1.013 * tb + 10.0,
                "{} vs {tb}",
                route.arrival
            );
        }
        let u = route_controls(s, &route, &protocol);
        let t = simulate_controls_among(
            s,
            &u,
            &protocol.dynamics,
            &protocol.obstacles,
            protocol.grid.t0,
            protocol.grid.dt,
        );
        assert!(
            t.collision.is_none(),
            "the route's controls run aground from {s:?} at {:?} (step {:?}); route {:?}",
            t.contact_index().map(|k| t.states[k]),
            t.contact_index(),
            route.path
        );
        let tr = reach_time(&t, protocol.target, protocol.radius, &protocol.grid);
        assert!(
            (tr - route.arrival).abs() <= 0.02 * route.arrival + 20.0,
            "{tr} vs {}",
            route.arrival
        );
    }
    assert!(routed >= 10, "{routed} of 12 routed");
    // The dynamic vehicle of the same still-water speed (the mission as written): the same
    // route, followed through the tracking law from rest, afloat, arriving after the
    // kinematic follower by less than the time to accelerate (1/kf = 100 s) and its 2%.
    let dynamic = Protocol::of(&assemble(&dir.join("mission.toml")).unwrap());
    assert!(!dynamic.dynamics.is_kinematic());
    let lag = 1.0 / dynamic.dynamics.friction;
    for s in &starts {
        let Some(route) = kinematic_route(s, &protocol) else {
            continue;
        };
        assert_eq!(kinematic_route(s, &dynamic).as_ref(), Some(&route));
        let u = route_controls(s, &route, &dynamic);
        let t = simulate_controls_among(
            s,
            &u,
            &dynamic.dynamics,
            &dynamic.obstacles,
            dynamic.grid.t0,
            dynamic.grid.dt,
        );
        assert!(t.collision.is_none(), "aground from {s:?}");
        let tr = reach_time(&t, dynamic.target, dynamic.radius, &dynamic.grid);
        assert!(
            tr <= route.arrival + lag + 0.02 * route.arrival + 20.0 && tr >= route.arrival,
            "{tr} vs {}",
            route.arrival
        );
    }
    // The direct optimiser from the route (and the other starts) on one state.
    let o = auv_dgm::control::optimal::optimise(
        &starts[..1],
        &protocol,
        &[],
        &Default::default(),
        false,
    );
    let gs = o[0].grid_search.expect("a route");
    assert!(o[0].reach_time <= gs + 10.0, "{} vs {gs}", o[0].reach_time);
}

/// Land as a boundary condition (the default of a dynamic vehicle steered by its own value,
/// `law = "value"`): the training points drawn on land carry the value of running aground
/// there, `V(t, p) = (T - t) L(p)` (over the value scale), and no HJB residual; the water's
/// points keep theirs, with no land penalty in their cost. With `land = "guard"` the land
/// points stay interior points, with no penalty.
#[test]
fn land_enters_training_as_the_value_of_running_aground() {
    use auv_dgm::train::sampling::Sampler;
    let dir = common::temp_dir("gridded_boundary");
    let file = mission(&dir);
    let own = std::fs::read_to_string(&file).unwrap() + "\n[controller]\nlaw = \"value\"\n";
    std::fs::write(&file, own).unwrap();
    let cfg = assemble(&file).unwrap();
    let sampler = Sampler::of(&cfg);
    let land = sampler
        .land_boundary()
        .expect("land is a boundary by default");
    let norm = sampler.normalisation;
    let horizon = cfg.problem.horizon;
    let unscale =
        |z: &[f64]| -> [f64; 3] { std::array::from_fn(|k| z[k] * norm.scale[k] + norm.offset[k]) };
    let (ib, tb) = sampler.batch::<f64>(0, None);
    assert!(!ib.is_empty() && tb.len() > cfg.sampling.terminal_points);
    for i in 0..ib.len() {
        let x = unscale(&ib.x[i * 5..i * 5 + 3]);
        assert!(
            !land.contains([x[1], x[2]]),
            "an interior point on land: {x:?}"
        );
        // The running cost alone: tanh(k (d - d_th)) (no land penalty), in [-1, 1].
        assert!(ib.c[i].abs() <= 1.0, "{}", ib.c[i]);
    }
    let mut on_land = 0;
    for i in 0..tb.len() {
        let x = unscale(&tb.x[i * 5..i * 5 + 3]);
        let want = if land.contains([x[1], x[2]]) {
            on_land += 1;
            // L(p) = tanh(k (d - d_th)) + b tanh(d - d_th), d the distance to the target.
            let pr = &cfg.problem;
            let d = (x[1] - pr.target[0]).hypot(x[2] - pr.target[1]) - pr.distance_threshold;
            let l = (pr.cost_gain * d).tanh() + pr.cost_blend * d.tanh();
            (horizon - x[0]) * l / norm.value
        } else {
            assert!((x[0] - horizon).abs() < 1e-6 * horizon, "{x:?}");
            0.0
        };
        assert!(
            (tb.target[i] - want).abs() < 1e-9 * (1.0 + want),
            "{x:?}: {}",
            tb.target[i]
        );
    }
    assert!(on_land > 10, "{on_land} boundary points");
    // Land left to the guard: land points stay interior, with no penalty (the open-water
    // value); refused when the guard is off.
    let text = std::fs::read_to_string(dir.join("mission.toml")).unwrap();
    let file = dir.join("guard.toml");
    std::fs::write(
        &file,
        text.clone() + "[problem.avoidance]\nland = \"guard\"\n",
    )
    .unwrap();
    let cfg = assemble(&file).unwrap();
    assert_eq!(cfg.controller.guard_lookahead, Some(300.0));
    let sampler = Sampler::of(&cfg);
    assert!(sampler.land_boundary().is_none());
    let (ib, tb) = sampler.batch::<f64>(0, None);
    assert_eq!(tb.len(), cfg.sampling.terminal_points);
    assert_eq!(ib.len(), cfg.sampling.interior_points);
    assert!(ib.c.iter().all(|c| c.abs() <= 1.0), "no penalty on land");
    let off = text.replace("[controller]\n", "[controller]\nguard_lookahead = 0.0\n")
        + "[problem.avoidance]\nland = \"guard\"\n";
    std::fs::write(&file, off).unwrap();
    let e = assemble(&file).unwrap_err().to_string();
    assert!(e.contains("problem.avoidance.land"), "{e}");
}

/// A dynamic vehicle's forecast mission with nothing else named takes the tracking law: it
/// trains exactly the network of the same mission for the kinematic vehicle of its
/// still-water speed (on-policy points included, which roll out that vehicle's controller),
/// keeps its own vehicle in its metadata, and its loaded controller is that network's heading
/// turned into the dynamic vehicle's thrust.
#[test]
fn a_dynamic_forecast_mission_trains_the_kinematic_value_and_tracks_it() {
    use auv_dgm::train::Trainer;
    let dir = common::temp_dir("tracking_mission");
    let on_policy = "interior_points = 64\ntrajectory_fraction = 0.25\ntrajectory_refresh = 2\ntrajectory_starts = 2\n";
    let dynamic = std::fs::read_to_string(mission(&dir))
        .unwrap()
        .replace("interior_points = 64\n", on_policy)
        .replace("steps = 3", "steps = 5");
    let kinematic = dynamic.replace(
        "thrust = 0.02\nfriction = 0.01",
        "kind = \"kinematic\"\nspeed = 2.0",
    );
    assert_ne!(dynamic, kinematic);
    let mut nets = Vec::new();
    for (name, text) in [("dynamic.toml", &dynamic), ("kinematic.toml", &kinematic)] {
        let file = dir.join(name);
        std::fs::write(&file, text).unwrap();
        let cfg = assemble(&file).unwrap();
        assert_eq!(cfg.controller.tracks(), name == "dynamic.toml");
        let mut trainer = Trainer::<f32>::new(cfg);
        trainer.run(&mut []).unwrap();
        assert_eq!(trainer.adam.step, 5);
        nets.push(trainer.net.params);
    }
    assert_eq!(nets[0], nets[1]);
    let run = dir.join("run");
    train_to_dir(
        &assemble(&dir.join("dynamic.toml")).unwrap(),
        &run,
        RunOptions::default(),
    )
    .unwrap();
    let m = load_model(&run.join("model.safetensors"), None).unwrap();
    assert!(!m.dynamics.is_kinematic());
    assert_eq!(m.policy.control_pair(), 1);
    let t = m
        .policy
        .tracking()
        .expect("the tracking law in the loaded model");
    assert_eq!(t.value().still_water_speed(), 2.0);
    assert!(m.policy.guard().is_some_and(|g| g.lookahead() == 300.0));
}
