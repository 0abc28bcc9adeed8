use super::*;
use crate::control::optimal::{Barrier, Objective, OptimiserSettings};
use crate::control::{protocol::Protocol, score::simpson_weights};
use crate::model::disturbance::{Disturbance, DisturbanceName};
use crate::model::obstacle::Obstacle;
use crate::model::problem::RunningCost;
use crate::model::vehicle::Dynamics;

fn surrogate(name: DisturbanceName, initial: State, barrier: Barrier) -> ControlProblem {
    let protocol = Protocol::paper(Dynamics::new(Disturbance::preset(name)));
    ControlProblem {
        dynamics: protocol.dynamics.clone(),
        initial,
        t0: 1e-10,
        dt: 0.01,
        target: [0.0, 0.0],
        objective: Objective::Surrogate {
            weights: simpson_weights(&protocol.grid.nodes()),
            cost: protocol.cost,
        },
        barrier,
    }
}

/// The node's gradient against central differences of its value, and its Hessian against
/// central differences of the gradient: equal inside the threshold (where `L'' > 0`), and
/// beyond it larger by exactly the left-out `-w L'' e e^T / d^2` (positive semi-definite);
/// the barrier's Gauss-Newton Hessian `2 mu grad sd grad sd^T` equals the exact one next to a
/// circle's straight-line gradient up to its curvature term.
#[test]
fn node_derivatives_match_finite_differences() {
    let mut p = surrogate(DisturbanceName::Swirl, [0.0; 4], Barrier::default());
    p.objective = Objective::Surrogate {
        weights: simpson_weights(&Protocol::paper(p.dynamics.clone()).grid.nodes()),
        cost: RunningCost {
            gain: 3.0,
            threshold: 0.5,
            blend: 0.5,
        },
    };
    let (k, n) = (457, 1000);
    let h = 1e-5;
    for s in [[0.2, -0.25, 0.1, 0.0], [1.3, 0.8, 0.0, 0.4]] {
        let node = p.node(k, &s, n);
        let at = |i: usize, e: f64| {
            let mut q = s;
            q[i] += e;
            p.node(k, &q, n)
        };
        let d = s[0].hypot(s[1]);
        let Objective::Surrogate { weights, cost } = &p.objective else {
            unreachable!()
        };
        let missing = -weights[k] * cost.derivatives(d)[2].min(0.0);
        for i in 0..2 {
            let fd = (at(i, h).j - at(i, -h).j) / (2.0 * h);
            assert!(
                (node.g[i] - fd).abs() < 1e-8,
                "{s:?} g[{i}] {} vs {fd}",
                node.g[i]
            );
            for j in 0..2 {
                let fd = (at(j, h).g[i] - at(j, -h).g[i]) / (2.0 * h);
                let left_out = missing * s[i] * s[j] / (d * d);
                assert!(
                    (node.h[i][j] - (fd + left_out)).abs() < 1e-6,
                    "{s:?} h[{i}][{j}] {} vs {fd} + {left_out}",
                    node.h[i][j]
                );
            }
        }
        assert!(node.g[2] == 0.0 && node.h[2][2] == 0.0 && node.h[0][3] == 0.0);
    }
    // The final distance |e|^2: gradient 2 e, Hessian 2 I, at the last node only.
    p.objective = Objective::FinalDistance;
    let s = [1.0, -2.0, 0.5, 0.5];
    let last = p.node(n, &s, n);
    assert_eq!(
        (last.j, last.g, last.h[0][0], last.h[1][1]),
        (5.0, [2.0, -4.0, 0.0, 0.0], 2.0, 2.0)
    );
    assert_eq!(p.node(n - 1, &s, n).j, 0.0);
}

/// From a poor start (heading away from the target) DDP ends far lower than the start, in a
/// local minimum (4.656) above the one L-BFGS happens on (4.362); its reported cost is that of
/// its controls, and more iterations never end higher; a target stops it. The optimum of the
/// state (`optimise_state`) finds the lower one from the minimum time's controls.
#[test]
fn ddp_descends_from_a_poor_start_and_the_state_optimum_finds_the_lower_basin() {
    let p = surrogate(
        DisturbanceName::Swirl,
        [6.0, 2.0, -1.0, 1.5],
        Barrier::default(),
    );
    let start = vec![std::f64::consts::PI; 1000];
    let j0 = p.cost_and_gradient(&start).0;
    let short = p.minimise_ddp(&start, 5, None);
    assert!(short.cost < j0 - 0.1, "{} vs {j0}", short.cost);
    let settings = OptimiserSettings::default();
    let long = p.minimise_ddp(&start, settings.surrogate_iters, None);
    assert!(long.cost <= short.cost);
    assert!((long.cost - p.cost_and_gradient(&long.controls).0).abs() < 1e-12);
    assert!((4.6..4.7).contains(&long.cost), "{}", long.cost);
    let protocol = Protocol::paper(p.dynamics.clone());
    let o = crate::control::optimal::optimise_state(
        &p.initial,
        std::slice::from_ref(&start),
        &protocol,
        &settings,
    );
    assert!(o.surrogate < 4.37, "{}", o.surrogate);
    assert!(long.iterations <= settings.surrogate_iters);
    let met = p.minimise_ddp(&start, 1000, Some(j0 - 0.05));
    assert!(met.cost <= j0 - 0.05 && met.cost > long.cost);
}

/// With a circle in the way the penalised problem is minimised as well: lower than its start
/// and with the path kept out of the circle's inside.
#[test]
fn ddp_goes_around_a_penalised_circle() {
    let protocol = Protocol::paper(Dynamics::new(Disturbance::preset(
        DisturbanceName::Constant,
    )));
    let mut with = protocol.clone();
    with.obstacles = vec![Obstacle::Circle {
        centre: [2.0, 0.0],
        radius: 0.6,
    }];
    let p = surrogate(
        DisturbanceName::Constant,
        [4.0, 0.0, 0.0, 0.0],
        Barrier::of(&with),
    );
    let start = vec![std::f64::consts::PI; 1000];
    let j0 = p.cost_and_gradient(&start).0;
    let found = p.minimise_ddp(&start, 100, None);
    assert!(found.cost < j0 - 1.0, "{} vs {j0}", found.cost);
    let path = crate::control::simulate::simulate_controls(
        &p.initial,
        &found.controls,
        &p.dynamics,
        p.t0,
        p.dt,
    );
    let closest = path
        .iter()
        .map(|s| (s[0] - 2.0).hypot(s[1]))
        .fold(f64::INFINITY, f64::min);
    assert!(closest > 0.6, "{closest}");
}
