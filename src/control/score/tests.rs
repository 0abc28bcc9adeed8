use super::*;

#[test]
fn simpson_is_exact_for_quadratics_on_uneven_grids_and_cubics_on_even_ones() {
    // Uneven nodes, even and odd numbers of intervals: int_0^2 (3 x^2 + 1) dx = 10.
    for n in [10, 9] {
        let x: Vec<f64> = (0..=n)
            .map(|i| 2.0 * (i as f64 / n as f64).powf(1.3))
            .collect();
        let y: Vec<f64> = x.iter().map(|v| 3.0 * v * v + 1.0).collect();
        assert!(
            (simpson(&y, &x) - 10.0).abs() < 1e-12,
            "{n}: {}",
            simpson(&y, &x)
        );
    }
    // Even spacing: exact for cubics, int_0^2 (x^3 - x + 1) dx = 4 - 2 + 2 = 4.
    let x: Vec<f64> = (0..=10).map(|i| i as f64 * 0.2).collect();
    let y: Vec<f64> = x.iter().map(|v| v * v * v - v + 1.0).collect();
    assert!((simpson(&y, &x) - 4.0).abs() < 1e-12);
    // The authors' grid: int of 1 over [1e-10, 10] = 10 - 1e-10.
    let g = TimeGrid::default().nodes();
    assert!((simpson(&vec![1.0; g.len()], &g) - (10.0 - 1e-10)).abs() < 1e-12);
}

#[test]
fn reach_time_rule() {
    let g = TimeGrid {
        steps: 5,
        ..TimeGrid::default()
    };
    let far = [5.0, 0.0, 0.0, 0.0];
    let near = [0.1, 0.0, 0.0, 0.0];
    let t = Trajectory {
        states: vec![near, far, far, near, near, near],
        controls: vec![0.0; 5],
        collision: None,
    };
    let o = [0.0, 0.0];
    // The initial state does not count; the first state after a step inside is after step 2.
    assert!((reach_time(&t, o, 0.5, &g) - (1e-10 + 0.02)).abs() < 1e-15);
    let never = Trajectory {
        states: vec![far; 6],
        controls: vec![0.0; 5],
        collision: None,
    };
    assert!((reach_time(&never, o, 0.5, &g) - (1e-10 + 0.04)).abs() < 1e-15);
    // Measured to a target elsewhere: (5, 0) is inside the disc around (5.2, 0).
    assert!((reach_time(&never, [5.2, 0.0], 0.5, &g) - 1e-10).abs() < 1e-15);
}

/// A collided trajectory pays the running cost's supremum from the node after the contact
/// on: by hand with the trapezoid-free case of constant costs.
#[test]
fn a_collision_costs_the_supremum_from_then_on() {
    let g = TimeGrid {
        steps: 4,
        horizon: 1e-10 + 0.04,
        ..TimeGrid::default()
    };
    let at = [0.5, 0.0, 0.0, 0.0];
    // L = tanh(0) = 0 at d = 0.5 on every node: cost 0 without a collision.
    let free = Trajectory {
        states: vec![at; 5],
        controls: vec![0.0; 4],
        collision: None,
    };
    let c = RunningCost::default();
    assert!(surrogate_cost(&free, &c, [0.0, 0.0], &g).abs() < 1e-15);
    // Collided in step 1: nodes 0..=2 pay 0, nodes 3 and 4 pay 1. Simpson on 5 even nodes
    // (h = 0.01): h/3 (0 + 4*0 + 2*0 + 4*1 + 1) = 0.05/3.
    let hit = Trajectory {
        collision: Some(1),
        ..free.clone()
    };
    let j = surrogate_cost(&hit, &c, [0.0, 0.0], &g);
    assert!((j - 0.05 / 3.0).abs() < 1e-12, "{j}");
    let n = Collisions::of(&[hit.clone(), free.clone()], &[hit.clone(), hit]);
    assert_eq!((n.dgm, n.baseline), (1, 2));
    assert_eq!((n.dgm_states, n.baseline_states), (vec![0], vec![0, 1]));
}

#[test]
fn comparison_counts_ties_as_improvements() {
    let c = Comparison::new(vec![1.0, 2.0, 3.0, 4.0], vec![2.0, 2.0, 2.0, 2.0]);
    assert_eq!(c.improvement_proportion, 0.5);
    assert!((c.e - 0.5).abs() < 1e-15);
    assert!((c.mean_J_dgm - 2.5).abs() < 1e-15);
}

#[test]
fn largest_shortfalls_are_the_biggest_positive_gaps_to_the_optimum() {
    let c = Comparison::new(vec![1.0, 5.0, 2.5, 2.0], vec![9.0; 4]);
    assert!(
        c.largest_shortfalls(3).is_empty(),
        "no optimum, no shortfalls"
    );
    // Gaps by hand: 0.5, 4.0, 0.5 (a tie, lower index first), -1.0 (not a shortfall).
    let c = c.with_optimal(vec![0.5, 1.0, 2.0, 3.0]);
    assert_eq!(c.largest_shortfalls(2), vec![(1, 4.0), (0, 0.5)]);
    assert_eq!(c.largest_shortfalls(9), vec![(1, 4.0), (0, 0.5), (2, 0.5)]);
}
