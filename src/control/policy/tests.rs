use super::*;

/// A network of the default shape with Glorot weights drawn from `rng` (untrained).
fn glorot_net(rng: &mut rand_chacha::ChaCha8Rng) -> DgmNet<f64> {
    DgmNet::<f32>::glorot(crate::net::Architecture::default(), rng).cast()
}

/// The quick preset without a current.
fn quick_config() -> crate::config::Config {
    crate::config::Config::preset(
        crate::config::Preset::Quick,
        crate::model::disturbance::DisturbanceName::None,
    )
}

#[test]
fn baseline_points_at_the_target() {
    let mut out = [0.0; 2];
    Baseline::towards([2.0, 3.0]).controls(
        &[[2.0, 0.0, 1.0, 1.0], [5.0, 6.0, 0.0, 0.0]],
        0.0,
        &mut out,
    );
    assert!((out[0] - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    assert!((out[1] + 3.0 * std::f64::consts::FRAC_PI_4).abs() < 1e-15);
}

#[test]
fn baseline_points_at_the_origin() {
    let mut out = [0.0; 3];
    Baseline::default().controls(
        &[
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 2.0, 5.0, 5.0],
            [-1.0, -1.0, 0.0, 0.0],
        ],
        0.0,
        &mut out,
    );
    assert!((out[0].abs() - std::f64::consts::PI).abs() < 1e-15);
    assert!((out[1] + std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    assert!((out[2] - std::f64::consts::FRAC_PI_4).abs() < 1e-15);
}

/// The level-set controller's time to go, on an untrained network whose output is moved
/// so that its value crosses 0 (the search does not depend on what the network learnt):
/// where it returns `tau < T - t_min`, `W(T - tau) <= 0`, `W > 0` a bisection tolerance
/// earlier and at every scanned time to go before it; where it returns `T - t_min`, no
/// scanned time to go has `W <= 0`; the control is eq. (15) at `(T - tau, s)`.
#[test]
fn level_set_finds_the_first_zero_of_the_reach_value() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let mut net = glorot_net(&mut rng);
    let states: Vec<State> = (0..200)
        .map(|_| std::array::from_fn(|_| rng.gen_range(-8.0..8.0)))
        .collect();
    let mut policy = DgmPolicy::new(net.clone(), "reach");
    let probe = policy.values(&states, 4.0);
    let mut sorted = probe.clone();
    sorted.sort_by(f64::total_cmp);
    let bf = net.layout.bf;
    net.params[bf] -= sorted[100];
    policy = DgmPolicy::new(net, "reach");
    let level = LevelSet {
        horizon: 10.0,
        earliest: -1.0,
    };
    policy.level_set = Some(level);
    let tau = policy.reach_times(&states).unwrap();
    let tol = LevelSet::SCAN / f64::powi(2.0, LevelSet::BISECTIONS as i32);
    let (mut found, mut none) = (0, 0);
    for (s, &h) in states.iter().zip(&tau) {
        let w = |h: f64| policy.values(&[*s], 10.0 - h)[0];
        let mut scanned = (0..=44).map(|k| k as f64 * LevelSet::SCAN);
        if h < 11.0 {
            found += 1;
            assert!(w(h) <= 0.0, "W(T - {h}) = {}", w(h));
            if h > 0.0 {
                assert!(w(h - tol) > 0.0);
            }
            assert!(scanned.filter(|&g| g < h).all(|g| w(g) > 0.0));
        } else {
            none += 1;
            assert!(scanned.all(|g| w(g) > 0.0));
        }
    }
    assert!(found > 20 && none > 20, "{found} found, {none} none");
    let mut out = vec![0.0; 3];
    policy.controls(&states[..3], 7.0, &mut out);
    for (k, s) in states[..3].iter().enumerate() {
        let h = if tau[k] == 0.0 { 11.0 } else { tau[k] };
        let g = policy.values_and_gradients(&[*s], &[10.0 - h])[0].1;
        assert_eq!(out[k], optimal_control(g[3], g[4]));
    }
}

/// Terminal guidance: inside the capture radius the control is the baseline's heading
/// (worked out by hand: from `(3, 3)` to `(2, 3)` is `pi`), outside it the network's, and
/// the configuration's `capture_radius` reaches a trained policy.
#[test]
fn capture_radius_heads_straight_for_the_target_inside_it() {
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
    let net = glorot_net(&mut rng);
    let states = [
        [3.0, 3.0, 0.5, -0.2],
        [2.0, 4.5, 0.0, 0.1],
        [9.0, 3.0, 0.3, 0.3],
    ];
    let free = DgmPolicy::new(net.clone(), "DGM");
    let mut plain = [0.0; 3];
    free.controls(&states, 2.0, &mut plain);
    let guided = free.clone().with_capture(Some(Capture {
        target: [2.0, 3.0],
        radius: 2.0,
    }));
    let mut out = [0.0; 3];
    guided.controls(&states, 2.0, &mut out);
    assert!(
        (out[0].abs() - std::f64::consts::PI).abs() < 1e-15,
        "{out:?}"
    );
    assert!(
        (out[1] + std::f64::consts::FRAC_PI_2).abs() < 1e-15,
        "{out:?}"
    );
    assert_eq!(out[2], plain[2]);
    assert!((plain[0] - out[0]).abs() > 1e-6 && (plain[1] - out[1]).abs() > 1e-6);
    let mut cfg = crate::config::Config::preset(
        crate::config::Preset::Quick,
        crate::model::disturbance::DisturbanceName::Swirl,
    );
    assert_eq!(DgmPolicy::trained(net.clone(), "DGM", &cfg).capture(), None);
    cfg.problem.target = [2.0, 3.0];
    cfg.controller.capture_radius = Some(2.0);
    assert_eq!(
        DgmPolicy::trained(net, "DGM", &cfg).capture(),
        Some(Capture {
            target: [2.0, 3.0],
            radius: 2.0
        })
    );
}

/// The obstacle guard reaches a trained policy from `[controller] guard_lookahead` (none
/// without it or without obstacles); a control whose held path is clear stays the
/// network's, a blocked one turns to the clear heading whose path ends nearest the target
/// (worked out here over the 72 headings), and in closed loop the guarded controller does
/// not touch a wall that the network's own controls run into.
#[test]
fn guard_lookahead_keeps_a_trained_policy_off_an_obstacle() {
    use crate::control::protocol::Protocol;
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
    let net = glorot_net(&mut rng);
    let mut cfg = quick_config();
    cfg.controller.guard_lookahead = Some(1.0);
    assert!(
        DgmPolicy::trained(net.clone(), "DGM", &cfg)
            .guard()
            .is_none()
    );
    cfg.controller.guard_lookahead = None;
    cfg.problem.target = [4.0, 0.0];
    cfg.problem.obstacles = vec![crate::model::obstacle::Obstacle::Circle {
        centre: [0.0, 0.0],
        radius: 1.5,
    }];
    let bare = DgmPolicy::trained(net.clone(), "DGM", &cfg);
    assert!(bare.guard().is_none());
    cfg.controller.guard_lookahead = Some(1.0);
    let guarded = DgmPolicy::trained(net, "DGM", &cfg);
    let g = guarded.guard().expect("a guard from the configuration");
    assert_eq!(g.lookahead(), 1.0);
    // Starts on a ring about the disc, moving at 1.5 m/s towards it (every other one) or
    // across its bearing.
    let states: Vec<State> = (0..48)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / 48.0;
            let b = a + std::f64::consts::PI + if k % 2 == 0 { 0.2 } else { 1.4 };
            [2.5 * a.cos(), 2.5 * a.sin(), 1.5 * b.cos(), 1.5 * b.sin()]
        })
        .collect();
    let mut raw = vec![0.0; states.len()];
    bare.controls(&states, 1.0, &mut raw);
    let mut out = vec![0.0; states.len()];
    guarded.controls(&states, 1.0, &mut out);
    let (mut kept, mut turned) = (0, 0);
    for ((s, &r), &o) in states.iter().zip(&raw).zip(&out) {
        if g.held(s, 1.0, r).is_some() {
            assert_eq!(o, r);
            kept += 1;
            continue;
        }
        let clear: Vec<(f64, State)> = (0..ObstacleGuard::HEADINGS)
            .map(|k| std::f64::consts::TAU * k as f64 / ObstacleGuard::HEADINGS as f64)
            .filter_map(|h| g.held(s, 1.0, h).map(|e| (h, e)))
            .collect();
        if clear.is_empty() {
            assert_eq!(o, r);
            continue;
        }
        let v: Vec<f64> = clear
            .iter()
            .map(|c| (c.1[0] - cfg.problem.target[0]).hypot(c.1[1] - cfg.problem.target[1]))
            .collect();
        let k = (0..v.len()).fold(0, |b, k| if v[k] < v[b] { k } else { b });
        assert_eq!(o, clear[k].0);
        turned += 1;
    }
    assert!(kept > 0 && turned > 0, "kept {kept}, turned {turned}");
    let protocol = Protocol::of(&cfg);
    let hits = |p: &DgmPolicy| {
        protocol
            .rollout(&states, p)
            .iter()
            .filter(|t| t.collision.is_some())
            .count()
    };
    let (before, after) = (hits(&bare), hits(&guarded));
    assert!(before > 0 && after == 0, "collisions {before} -> {after}");
}

#[test]
fn f32_batch_gradients_match_the_f64_queries() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let net = glorot_net(&mut rng);
    let policy = DgmPolicy::new(net, "DGM");
    let states: Vec<State> = (0..700)
        .map(|_| std::array::from_fn(|_| rng.gen_range(-5.0..5.0)))
        .collect();
    let exact = policy.control_gradients(&states, 1.5);
    let fast = policy.control_gradients_f32(&states, 1.5);
    assert_eq!(fast.len(), states.len());
    let scale = exact
        .iter()
        .flat_map(|g| g.iter())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    for (a, b) in exact.iter().zip(&fast) {
        for k in 0..2 {
            assert!(
                (a[k] - b[k]).abs() < 1e-4 * scale,
                "{a:?} against {b:?} (scale {scale})"
            );
        }
    }
    // The time is an input: another time gives other gradients.
    let later = policy.control_gradients_f32(&states, 7.0);
    assert!(
        later
            .iter()
            .zip(&fast)
            .any(|(a, b)| (a[0] - b[0]).abs() > 1e-3 * scale)
    );
}

/// The gradient in the problem's units against central differences of the value (f64,
/// a non-trivial normalisation), and per-state times against one time for all.
#[test]
fn values_and_gradients_match_finite_differences_in_the_problem_units() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let net = glorot_net(&mut rng);
    let normalisation = Normalisation {
        offset: [0.0, 1500.0, -700.0, 0.0, 0.0],
        scale: [100.0, 100.0, 100.0, 1.0, 1.0],
        value: 100.0,
    };
    let policy = DgmPolicy::normalised(net, "DGM", normalisation);
    let states: Vec<State> = (0..600)
        .map(|_| {
            [
                1500.0 + rng.gen_range(-500.0..500.0),
                -700.0 + rng.gen_range(-500.0..500.0),
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
            ]
        })
        .collect();
    let times: Vec<f64> = (0..states.len()).map(|i| 1.7 * i as f64).collect();
    let each = policy.values_and_gradients(&states, &times);
    for (i, (s, (v, g))) in states.iter().zip(&each).enumerate().step_by(97) {
        let x = [times[i], s[0], s[1], s[2], s[3]];
        let at =
            |x: [f64; 5]| policy.values_and_gradients(&[[x[1], x[2], x[3], x[4]]], &[x[0]])[0].0;
        assert_eq!(at(x), *v);
        for k in 0..5 {
            let h = 1e-4 * normalisation.scale[k];
            let (mut a, mut b) = (x, x);
            a[k] += h;
            b[k] -= h;
            let fd = (at(a) - at(b)) / (2.0 * h);
            assert!(
                (fd - g[k]).abs() < 1e-6 * (1.0 + g[k].abs()) * normalisation.value,
                "state {i} input {k}: {fd} against {}",
                g[k]
            );
        }
        let one = policy.values_and_gradients(&[*s], &[times[i]])[0];
        assert_eq!(one, each[i], "a batch and a single query agree bit for bit");
    }
}

/// Under the tracking law the policy is the kinematic value's (read at the position only,
/// whatever the velocity) and its controls are the tracking law's thrust on that value's
/// headings; the guard and capture are the kinematic vehicle's.
#[test]
fn the_tracking_law_steers_by_the_kinematic_value() {
    use crate::config::ControlLaw;
    use crate::model::gridded::fixtures::{forecast_field, uniform};
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
    let net = glorot_net(&mut rng);
    let mut cfg = quick_config();
    cfg.disturbance = forecast_field(uniform([0.25, -0.5], 3, 1));
    cfg.vehicle.thrust = 0.02;
    cfg.vehicle.friction = 0.01;
    cfg.problem.target = [300.0, -200.0];
    cfg.problem.horizon = 3000.0;
    cfg.controller.capture_radius = Some(100.0);
    cfg.controller.law = Some(ControlLaw::Tracking);
    let tracking = DgmPolicy::trained(net.clone(), "DGM", &cfg);
    let value = DgmPolicy::trained(net.clone(), "DGM", &cfg.value_config());
    let own = DgmPolicy::trained(net, "DGM", &{
        let mut c = cfg.clone();
        c.controller.law = None;
        c
    });
    assert_eq!(tracking.control_pair(), 1);
    assert_eq!(own.control_pair(), 3);
    assert!(value.tracking().is_none() && own.tracking().is_none());
    let t = tracking.tracking().expect("the tracking law");
    assert_eq!(t.value().still_water_speed(), 2.0);
    let states: Vec<State> = vec![
        [-500.0, 400.0, 0.3, -1.2],
        [250.0, -150.0, 1.0, 1.0],
        [600.0, 100.0, -0.4, 0.0],
    ];
    let still: Vec<State> = states.iter().map(|s| [s[0], s[1], 0.0, 0.0]).collect();
    assert_eq!(tracking.values(&states, 100.0), value.values(&still, 100.0));
    assert_eq!(
        tracking.control_gradients(&states, 100.0),
        value.control_gradients(&still, 100.0)
    );
    let (mut got, mut headings) = ([0.0; 3], [0.0; 3]);
    tracking.controls(&states, 100.0, &mut got);
    value.controls(&states, 100.0, &mut headings);
    for ((g, h), s) in got.iter().zip(headings).zip(&states) {
        assert_eq!(*g, t.thrust_heading(s, 100.0, h));
        assert!(
            (g - h).abs() > 1e-6,
            "the law changes a lagging vehicle's thrust"
        );
    }
}
