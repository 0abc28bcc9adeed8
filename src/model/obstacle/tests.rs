use super::*;

fn square() -> Obstacle {
    // The square [1, 3] x [-1, 1], clockwise.
    Obstacle::Polygon {
        vertices: vec![[1.0, -1.0], [1.0, 1.0], [3.0, 1.0], [3.0, -1.0]],
    }
}

#[test]
fn signed_distances_by_hand() {
    let c = Obstacle::Circle {
        centre: [1.0, 2.0],
        radius: 0.5,
    };
    // (4, 6) is 5 from the centre: 4.5 outside; the centre is 0.5 inside.
    assert!((c.signed_distance([4.0, 6.0]) - 4.5).abs() < 1e-15);
    assert!((c.signed_distance([1.0, 2.0]) + 0.5).abs() < 1e-15);
    let s = square();
    // Outside beside an edge, beyond a corner (distance sqrt(2)), inside (0.5 from x = 1).
    assert!((s.signed_distance([0.0, 0.0]) - 1.0).abs() < 1e-15);
    assert!((s.signed_distance([4.0, 2.0]) - 2f64.sqrt()).abs() < 1e-15);
    assert!((s.signed_distance([1.5, 0.2]) + 0.5).abs() < 1e-15);
    assert_eq!(s.signed_distance([1.0, 0.5]), 0.0);
    assert!(s.contains([3.0, 1.0]) && !s.contains([3.0 + 1e-9, 1.0]));
    // Counter-clockwise order gives the same distances.
    let ccw = Obstacle::Polygon {
        vertices: vec![[3.0, -1.0], [3.0, 1.0], [1.0, 1.0], [1.0, -1.0]],
    };
    for p in [[0.0, 0.0], [4.0, 2.0], [1.5, 0.2], [2.0, -0.9]] {
        assert_eq!(s.signed_distance(p), ccw.signed_distance(p));
    }
}

/// The gradient of `sd` and of the penalty against central differences in f64, away from
/// the points where `sd` has a kink (the medial axis).
#[test]
fn gradients_match_finite_differences() {
    let l = Obstacle::Polygon {
        // An L shape: concave, so the inside has reflex corners.
        vertices: vec![
            [0.0, 0.0],
            [4.0, 0.0],
            [4.0, 1.0],
            [1.0, 1.0],
            [1.0, 3.0],
            [0.0, 3.0],
        ],
    };
    let c = Obstacle::Circle {
        centre: [-2.0, 1.0],
        radius: 1.2,
    };
    let h = 1e-6;
    let points = [
        [5.0, 0.3],
        [2.0, 2.5],
        [0.3, 2.0],
        [2.5, 0.7],
        [-0.7, -0.4],
        [1.6, 1.8],
        [-2.5, 1.3],
        [-4.0, -1.0],
    ];
    for o in [&l, &c] {
        for p in points {
            let (_, g) = o.signed_distance_and_gradient(p);
            for k in 0..2 {
                let (mut a, mut b) = (p, p);
                a[k] += h;
                b[k] -= h;
                let fd = (o.signed_distance(a) - o.signed_distance(b)) / (2.0 * h);
                assert!((g[k] - fd).abs() < 1e-7, "{o:?} at {p:?}: {g:?} vs {fd}");
            }
        }
    }
    let av = Avoidance {
        weight: 3.0,
        margin: 0.3,
        smoothing: 0.2,
        ..Avoidance::default()
    };
    let obstacles = [l, c];
    for p in points {
        let (v, g) = av.penalty_and_gradient(&obstacles, p);
        assert!((v - av.penalty(&obstacles, p)).abs() < 1e-14);
        for k in 0..2 {
            let (mut a, mut b) = (p, p);
            a[k] += h;
            b[k] -= h;
            let fd = (av.penalty(&obstacles, a) - av.penalty(&obstacles, b)) / (2.0 * h);
            assert!((g[k] - fd).abs() < 1e-7, "{p:?}: {g:?} vs {fd}");
        }
    }
    // By hand: on the margin's line z = 0, sigma = 1/2: w / 2.
    let one = [Obstacle::Circle {
        centre: [0.0, 0.0],
        radius: 1.0,
    }];
    assert!((av.penalty(&one, [1.3, 0.0]) - 1.5).abs() < 1e-15);
    // 0.4 m further out: z = -2, w / (1 + e^2) = 3 / 8.38905609893065 = 0.357608...
    assert!((av.penalty(&one, [1.7, 0.0]) - 3.0 / (1.0 + 2f64.exp())).abs() < 1e-12);
}

/// Segments that keep out, graze, touch and cross, with the contact parameter by hand.
#[test]
fn contacts_of_segments_that_graze_touch_and_cross() {
    let c = Obstacle::Circle {
        centre: [0.0, 0.0],
        radius: 1.0,
    };
    // Crosses: from (-3, 0) to (3, 0) enters at x = -1, s = 2/6.
    assert!((c.first_contact([-3.0, 0.0], [3.0, 0.0]).unwrap() - 1.0 / 3.0).abs() < 1e-15);
    // Grazes: the tangent y = 1 touches at (0, 1), s = 1/2.
    assert!((c.first_contact([-1.0, 1.0], [1.0, 1.0]).unwrap() - 0.5).abs() < 1e-15);
    // Misses by a hair.
    assert_eq!(c.first_contact([-1.0, 1.0 + 1e-9], [1.0, 1.0 + 1e-9]), None);
    // Stops short: ends at distance 0.01 from the circle.
    assert_eq!(c.first_contact([-3.0, 0.0], [-1.01, 0.0]), None);
    // Ends exactly on it: s = 1.
    assert_eq!(c.first_contact([-3.0, 0.0], [-1.0, 0.0]), Some(1.0));
    // Starts inside.
    assert_eq!(c.first_contact([0.2, 0.0], [5.0, 0.0]), Some(0.0));
    let s = square();
    // Crosses the left edge x = 1 at s = 1/2.
    assert_eq!(s.first_contact([0.0, 0.0], [2.0, 0.0]), Some(0.5));
    // Touches the corner (1, 1) diagonally: from (0, 2) to (2, 0) passes through it at s = 1/2.
    assert_eq!(s.first_contact([0.0, 2.0], [2.0, 0.0]), Some(0.5));
    // Runs along the top edge y = 1 from x = 0 to x = 2: contact where it reaches x = 1.
    assert_eq!(s.first_contact([0.0, 1.0], [2.0, 1.0]), Some(0.5));
    // Just above it: none.
    assert_eq!(
        s.first_contact([0.0, 1.0 + 1e-12], [4.0, 1.0 + 1e-12]),
        None
    );
    // A thin wall crossed within one step is still a collision.
    let wall = Obstacle::Polygon {
        vertices: vec![[0.0, -5.0], [0.001, -5.0], [0.001, 5.0], [0.0, 5.0]],
    };
    assert!(wall.first_contact([-0.05, 0.0], [0.05, 0.0]).is_some());
    assert!(!wall.contains([-0.05, 0.0]) && !wall.contains([0.05, 0.0]));
    // The earliest contact over several obstacles.
    let both = [wall, c];
    assert_eq!(
        first_contact(&both, [-3.0, 0.0], [3.0, 0.0]),
        Some(1.0 / 3.0)
    );
    assert_eq!(containing(&both, [0.5, 0.5]), Some(1));
    assert_eq!(containing(&both, [5.0, 0.5]), None);
}

#[test]
fn bad_polygons_are_refused_with_the_reason() {
    let cases: [(Vec<Point>, &str); 5] = [
        (vec![[0.0, 0.0], [1.0, 0.0]], "at least 3"),
        // A bow tie: edges 0 and 2 cross.
        (
            vec![[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]],
            "simple",
        ),
        (vec![[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], "simple"),
        (vec![[0.0, 0.0], [0.0, 0.0], [1.0, 1.0]], "same point"),
        (vec![[0.0, 0.0], [f64::NAN, 0.0], [1.0, 1.0]], "finite"),
    ];
    for (v, says) in cases {
        let e = Obstacle::Polygon {
            vertices: v.clone(),
        }
        .validate("problem.obstacles[1]")
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("problem.obstacles[1].vertices") && e.contains(says),
            "{v:?}: {e}"
        );
    }
    let e = Obstacle::Circle {
        centre: [0.0, 0.0],
        radius: -1.0,
    }
    .validate("problem.obstacles[0]")
    .unwrap_err()
    .to_string();
    assert!(e.contains("problem.obstacles[0].radius"), "{e}");
    square().validate("x").unwrap();
    // From TOML, with the kind's fields.
    let o: Obstacle =
        toml::from_str("kind = \"circle\"\ncentre = [1.0, 2.0]\nradius = 3.0\n").unwrap();
    assert_eq!(
        o,
        Obstacle::Circle {
            centre: [1.0, 2.0],
            radius: 3.0
        }
    );
    assert!(
        toml::from_str::<Obstacle>("kind = \"circle\"\ncenter = [1.0, 2.0]\nradius = 3.0\n")
            .is_err()
    );
}
