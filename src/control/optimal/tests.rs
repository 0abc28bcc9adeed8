use super::*;
use crate::control::simulate::{simulate_controls, simulate_controls_among};
use crate::model::disturbance::{Disturbance, DisturbanceName};
use crate::model::obstacle::Obstacle;
use crate::model::vehicle::Dynamics;

#[test]
fn adjoint_gradient_matches_finite_differences() {
    for name in [
        DisturbanceName::Swirl,
        DisturbanceName::Current,
        DisturbanceName::Constant,
    ] {
        for kinematic in [false, true] {
            let mut protocol = Protocol::paper(Dynamics::new(Disturbance::preset(name)));
            if kinematic {
                // The kinematic vehicle in the same field (read as a water velocity).
                protocol.dynamics = Dynamics::kinematic(0.8, Disturbance::preset(name));
            }
            let grid = protocol.grid;
            for objective in [
                Objective::Surrogate {
                    weights: simpson_weights(&grid.nodes()),
                    cost: protocol.cost,
                },
                // A sharper training cost with the authors' smooth term blended in.
                Objective::Surrogate {
                    weights: simpson_weights(&grid.nodes()),
                    cost: crate::model::problem::RunningCost {
                        gain: 5.0,
                        threshold: 0.5,
                        blend: 0.5,
                    },
                },
                Objective::FinalDistance,
            ] {
                let p = ControlProblem {
                    dynamics: protocol.dynamics.clone(),
                    initial: if kinematic {
                        [1.5, 1.0, 0.0, 0.0]
                    } else {
                        [1.5, 1.0, 0.3, -0.2]
                    },
                    t0: 1e-10,
                    dt: 0.01,
                    target: [0.0, 0.0],
                    objective,
                    barrier: Barrier::default(),
                };
                // Roughly towards the origin, where L is not saturated and the gradient is large.
                let u: Vec<f64> = (0..1000)
                    .map(|k| -2.55 + 0.3 * (0.01 * k as f64).sin())
                    .collect();
                // Five-point stencil: truncation O(h^4) and round-off both far below 1e-6.
                for (k, fd, adjoint, err) in adjoint_errors(&p, &u, &[0, 1, 457, 998, 999], 1e-3) {
                    assert!(
                        err < 1e-6,
                        "{name:?} kinematic {kinematic} step {k}: fd {fd} vs adjoint {adjoint}"
                    );
                }
            }
        }
    }
}

/// Closed form: no disturbance, zero initial velocity at distance D, full thrust towards
/// the origin. With `v_{k+1} = (1 - kf dt) v_k + dt` and `d_{k+1} = d_k - dt v_k`, the first
/// `M` with `d_M < 0.5` is the minimum (thrust along the line of sight is optimal for a
/// double integrator with linear drag starting at rest).
fn closed_form_steps(distance: f64, kf: f64, dt: f64) -> usize {
    let (mut d, mut v) = (distance, 0.0);
    let mut m = 0;
    while d >= 0.5 {
        d -= dt * v;
        v = (1.0 - kf * dt) * v + dt;
        m += 1;
    }
    m
}

#[test]
fn minimum_time_matches_the_closed_form() {
    for kf in [0.5, 0.0] {
        let dynamics = Dynamics {
            friction: kf,
            ..Dynamics::new(Disturbance::None)
        };
        let protocol = Protocol::paper(dynamics);
        for s in [[4.0f64, 3.0, 0.0, 0.0], [-2.0, 0.5, 0.0, 0.0]] {
            let m = closed_form_steps(s[0].hypot(s[1]), kf, 0.01);
            let want = protocol.grid.step_time(m - 1);
            let o = optimise(&[s], &protocol, &[], &OptimiserSettings::default(), false);
            assert!(
                (o[0].reach_time - want).abs() < 1e-9,
                "kf {kf} {s:?}: {} vs closed form {want}",
                o[0].reach_time
            );
            // One step sooner no start came within the radius.
            let closest = o[0].certificate.closest_one_step_sooner.unwrap();
            assert!((0.5..0.6).contains(&closest), "{closest}");
            let c = o[0].certificate;
            assert!(c.starts >= 1 && c.agreeing >= 1 && c.agreeing <= c.starts);
            assert!(c.spread >= 0.0 && c.gradient_norm.is_finite());
        }
    }
}

/// `minimise` returns the best point it evaluated (never worse than its start, its cost
/// that of its controls), more iterations never end worse, and with the default budget it
/// ends at a stationary point; blocks give piecewise-constant controls no better than the
/// full problem's optimum.
#[test]
fn minimise_keeps_its_best_point_and_ends_stationary() {
    let protocol = Protocol::paper(Dynamics::new(Disturbance::preset(DisturbanceName::Swirl)));
    let grid = protocol.grid;
    let p = ControlProblem {
        dynamics: protocol.dynamics.clone(),
        initial: [6.0, 2.0, -1.0, 1.5],
        t0: 1e-10,
        dt: 0.01,
        target: [0.0, 0.0],
        objective: Objective::Surrogate {
            weights: simpson_weights(&grid.nodes()),
            cost: protocol.cost,
        },
        barrier: Barrier::default(),
    };
    // Towards the target's side, a poor start.
    let start = vec![std::f64::consts::PI; 1000];
    let j0 = p.cost_and_gradient(&start).0;
    let short = p.minimise(&start, 5, None);
    assert!(short.cost < j0 - 0.1, "{} vs {j0}", short.cost);
    assert_eq!(short.cost, p.cost_and_gradient(&short.controls).0);
    let long = p.minimise(&start, 3000, None);
    assert!(long.cost <= short.cost);
    assert_eq!(long.cost, p.cost_and_gradient(&long.controls).0);
    // From J = 10.00 (driving away) to 4.36; the gradient's norm from 3.2e-2 after five
    // iterations to 9.1e-3.
    assert!(long.cost < 4.5, "{}", long.cost);
    assert!(long.gradient_norm < 0.5 * norm(&p.cost_and_gradient(&short.controls).1));
    assert!(long.gradient_norm < 2e-2, "{}", long.gradient_norm);
    let blocks = p.minimise_blocks(&start, 25, 500, None);
    assert!(
        blocks
            .controls
            .chunks(25)
            .all(|c| c.iter().all(|u| *u == c[0]))
    );
    assert!(blocks.cost >= long.cost - 1e-9);
    assert!(blocks.cost < j0);
    // A target stops it as soon as it is met.
    let met = p.minimise(&start, 3000, Some(j0 - 0.05));
    assert!(met.cost <= j0 - 0.05 && met.cost > long.cost);
}

/// The certificate's summary counts agreeing states, the largest spread, the median and
/// the largest gradient norm, and the states whose minimum time was checked.
#[test]
fn certificate_summary_counts_by_hand() {
    let c = |agreeing, spread, gradient_norm, closest| Certificate {
        gradient_norm,
        starts: 3,
        agreeing,
        spread,
        closest_one_step_sooner: closest,
        route_bound: None,
    };
    let s = Certificate::summary(&[
        c(3, 0.001, 1e-3, Some(0.52)),
        c(2, 0.02, 4e-3, None),
        c(3, 0.0, 2e-3, Some(0.6)),
    ]);
    assert!(
        s.contains("on 2 of 3 states (largest spread 0.0200)"),
        "{s}"
    );
    assert!(s.contains("median 2.0e-3, largest 4.0e-3"), "{s}");
    assert!(s.contains("on 2 of 3 states (the others"), "{s}");
    assert!(!s.contains("route"), "{s}");
    // With the grid search's route: the bound named, states within it counted, the largest
    // excess shown.
    let bound = |excess| {
        let mut k = c(3, 0.0, 1e-3, None);
        k.route_bound = Some(RouteBound {
            arrival: 1000.0,
            acceleration: 100.0,
            excess,
        });
        k
    };
    let s = Certificate::summary(&[bound(-20.0), c(3, 0.0, 1e-3, None), bound(12.5), bound(0.0)]);
    assert!(
        s.contains("plus the time to accelerate, 1/kf = 100 s"),
        "{s}"
    );
    assert!(
        s.contains("on 2 of 3 states with a route (largest excess +12.5 s)"),
        "{s}"
    );
}

#[test]
fn optimum_is_no_worse_than_the_baseline() {
    let protocol = Protocol::paper(Dynamics::new(Disturbance::preset(DisturbanceName::Swirl)));
    let states = [[6.0, 2.0, -1.0, 1.5], [-3.0, -7.0, 0.5, 0.0]];
    let o = optimise(
        &states,
        &protocol,
        &[],
        &OptimiserSettings::default(),
        false,
    );
    let b = crate::control::evaluate::evaluate(&states, &protocol, &protocol.baseline());
    for i in 0..2 {
        assert!(o[i].surrogate <= b.evaluation.surrogate.J_baseline[i] + 1e-9);
        assert!(o[i].reach_time <= b.evaluation.original.J_baseline[i] + 1e-9);
        // The reach time of the surrogate-optimal controls, recomputed independently, is
        // what the optimum records, and the minimum reach time is no later.
        let t = crate::control::score::reach_time(
            &simulate_controls_among(
                &states[i],
                &o[i].surrogate_controls,
                &protocol.dynamics,
                &[],
                1e-10,
                0.01,
            ),
            [0.0, 0.0],
            0.5,
            &protocol.grid,
        );
        assert_eq!(o[i].surrogate_reach_time, t);
        assert!(t > 0.5 && t < 9.99, "{t}");
        assert!(o[i].reach_time <= t + 1e-12);
        assert!(
            o[i].surrogate < b.evaluation.surrogate.J_baseline[i] - 0.01,
            "the optimiser should improve on the baseline"
        );
    }
}

/// A wall across the straight path: the optimum goes around it (no collision in either
/// problem), arriving later than without the wall but within the horizon, and never worse
/// than the baseline (which hits the wall).
#[test]
fn the_optimum_goes_around_an_obstacle() {
    let free = Protocol::paper(Dynamics::new(Disturbance::None));
    let mut walled = free.clone();
    walled.obstacles = vec![Obstacle::Polygon {
        vertices: vec![[2.0, -1.5], [2.3, -1.5], [2.3, 1.5], [2.0, 1.5]],
    }];
    let s = [[5.0, 0.0, 0.0, 0.0]];
    let settings = OptimiserSettings::default();
    let a = optimise(&s, &free, &[], &settings, false);
    let b = optimise(&s, &walled, &[], &settings, false);
    let base = crate::control::evaluate::evaluate(&s, &walled, &walled.baseline());
    assert_eq!(base.evaluation.collisions.baseline, 1);
    for u in [&b[0].surrogate_controls, &b[0].reach_controls] {
        let t = simulate_controls_among(&s[0], u, &walled.dynamics, &walled.obstacles, 1e-10, 0.01);
        assert_eq!(t.collision, None);
    }
    assert!(
        b[0].reach_time > a[0].reach_time + 0.1,
        "{} vs {}",
        b[0].reach_time,
        a[0].reach_time
    );
    assert!(b[0].reach_time < 9.0, "{}", b[0].reach_time);
    assert!(b[0].surrogate < base.evaluation.surrogate.J_baseline[0] - 0.1);
    assert!(
        b[0].surrogate > a[0].surrogate,
        "{} vs {}",
        b[0].surrogate,
        a[0].surrogate
    );
    // From rest on the line through the target the baseline's controls are a critical
    // point of the objective (the lateral gradient vanishes by symmetry); the perturbed
    // start leaves it.
    let free_base = crate::control::evaluate::evaluate(&s, &free, &free.baseline());
    assert!(
        a[0].surrogate < free_base.evaluation.surrogate.J_baseline[0] - 1.0,
        "{} vs baseline {}",
        a[0].surrogate,
        free_base.evaluation.surrogate.J_baseline[0]
    );
}

/// The barrier's part of the adjoint gradient against finite differences, for a
/// trajectory that runs through the margin of a circle.
#[test]
fn barrier_gradient_matches_finite_differences() {
    let mut protocol = Protocol::paper(Dynamics::new(Disturbance::preset(DisturbanceName::Swirl)));
    let initial = [1.5, 1.0, 0.3, -0.2];
    let u: Vec<f64> = (0..150)
        .map(|k| -2.55 + 0.3 * (0.03 * k as f64).sin())
        .collect();
    // A circle whose edge passes 0.01 m from the middle of the trajectory (inside the
    // barrier's margin of 0.05 m).
    let mid = simulate_controls(&initial, &u, &protocol.dynamics, 1e-10, 0.01)[75];
    protocol.obstacles = vec![Obstacle::Circle {
        centre: [mid[0] + 0.31, mid[1]],
        radius: 0.3,
    }];
    let p = ControlProblem {
        dynamics: protocol.dynamics.clone(),
        initial,
        t0: 1e-10,
        dt: 0.01,
        target: [0.0, 0.0],
        objective: Objective::FinalDistance,
        barrier: Barrier::of(&protocol),
    };
    let states = simulate_controls(&p.initial, &u, &p.dynamics, 1e-10, 0.01);
    assert!(
        states
            .iter()
            .any(|s| protocol.obstacles[0].signed_distance([s[0], s[1]]) < p.barrier.margin),
        "the test trajectory must enter the barrier's margin"
    );
    for (k, fd, adjoint, err) in adjoint_errors(&p, &u, &[0, 40, 80, 120, 149], 1e-4) {
        assert!(err < 1e-5, "step {k}: fd {fd} vs adjoint {adjoint}");
    }
}

/// For each step `k`: the five-point finite difference of the cost in `u[k]` (step `h`), the
/// adjoint's `dJ/du[k]`, and their difference relative to `max(|adjoint|, 1e-3 max|dJ/du|)`.
fn adjoint_errors(
    p: &ControlProblem,
    u: &[f64],
    steps: &[usize],
    h: f64,
) -> Vec<(usize, f64, f64, f64)> {
    let (_, g) = p.cost_and_gradient(u);
    let scale = g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    steps
        .iter()
        .map(|&k| {
            let at = |d: f64| {
                let mut v = u.to_vec();
                v[k] += d;
                p.cost_and_gradient(&v).0
            };
            let fd = (8.0 * (at(h) - at(-h)) - (at(2.0 * h) - at(-2.0 * h))) / (12.0 * h);
            (
                k,
                fd,
                g[k],
                (fd - g[k]).abs() / g[k].abs().max(1e-3 * scale),
            )
        })
        .collect()
}
