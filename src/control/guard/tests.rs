use super::*;
use crate::model::disturbance::Disturbance;

/// A wall across the x axis at x = 5 (0.2 m thick, from y = -1 to 1), a kinematic vehicle
/// at 1 m/s in still water, look-ahead 2 s, the target (7, 0.5) behind the wall.
fn wall_guard() -> ObstacleGuard {
    let wall = Obstacle::Polygon {
        vertices: vec![[5.0, -1.0], [5.2, -1.0], [5.2, 1.0], [5.0, 1.0]],
    };
    ObstacleGuard::new(
        Dynamics::kinematic(1.0, Disturbance::None),
        vec![wall],
        [7.0, 0.5],
        2.0,
        0.0,
        0.1,
        10.0,
    )
    .unwrap()
}

/// A heading that runs 0.5 m beside a wall: clear in the forecast as it is; with a drift
/// allowance of `e` m/s over the 2 s look-ahead the path moves `2 e` m towards the wall, so
/// it is blocked from `e = 0.25` on (0.3: blocked, 0.2: clear), and the guard then turns
/// away from the wall.
#[test]
fn the_drift_allowance_blocks_a_path_that_grazes_a_wall() {
    let wall = Obstacle::Polygon {
        vertices: vec![[0.0, 0.5], [10.0, 0.5], [10.0, 0.7], [0.0, 0.7]],
    };
    let guard = |drift: f64| {
        ObstacleGuard::new(
            Dynamics::kinematic(1.0, Disturbance::None),
            vec![wall.clone()],
            [9.0, 0.0],
            2.0,
            drift,
            0.1,
            10.0,
        )
        .unwrap()
    };
    let s = [1.0, 0.0, 0.0, 0.0];
    assert!(guard(0.0).held(&s, 0.0, 0.0).is_some());
    assert!(guard(0.2).held(&s, 0.0, 0.0).is_some());
    assert!(guard(0.3).held(&s, 0.0, 0.0).is_none());
    assert_eq!(guard(0.3).drift(), 0.3);
    // Blocked east: the guard picks a clear heading, away from the wall (south of east).
    let h = guard(0.3).steer(&s, 0.0, 0.0);
    assert!(h.sin() < 0.0, "{h}");
    // Drifted, the held path ends nearer the wall than the forecast's.
    let (a, b) = (
        guard(0.0).held(&s, 0.0, -0.5).unwrap(),
        guard(0.2).held(&s, 0.0, -0.5).unwrap(),
    );
    assert!(
        b[1] > a[1] && (b[1] - a[1] - 0.4).abs() < 1e-9,
        "{a:?} {b:?}"
    );
}

#[test]
fn a_clear_control_is_left_alone() {
    let g = wall_guard();
    assert_eq!(g.lookahead(), 2.0);
    // Heading north from (3, 0): the held path ends at (3, 2), clear.
    let theta = std::f64::consts::FRAC_PI_2;
    let e = g.held(&[3.0, 0.0, 0.0, 0.0], 0.0, theta).unwrap();
    assert!((e[0] - 3.0).abs() < 1e-12 && (e[1] - 2.0).abs() < 1e-9);
    let cost = |_: &[State], _: f64| -> Vec<f64> { panic!("not asked for a clear control") };
    assert_eq!(g.steer_by(&[3.0, 0.0, 0.0, 0.0], 0.0, theta, cost), theta);
    assert_eq!(g.steer(&[3.0, 0.0, 0.0, 0.0], 0.0, theta), theta);
}

/// Heading east from (3.5, 0) runs into the wall within 2 s (it is 1.5 m away); the guard
/// picks the clear heading whose path ends nearest the target (7, 0.5) behind it. Worked
/// out by hand: a heading `h` ends at `(3.5 + 2 cos h, 2 sin h)`; it clears the wall's
/// corner (5, 1) when `tan h >= 1 / 1.5` (h >= 33.69 deg), and the distance to the target
/// grows with `h` beyond that, so the choice of the 5-degree fan is 35 degrees. With
/// another cost-to-go (the distance to (3.5, 2), least straight north) it is 90 degrees,
/// asked for at `t + H`.
#[test]
fn a_blocked_control_turns_to_the_best_clear_heading() {
    let g = wall_guard();
    let s = [3.5, 0.0, 0.0, 0.0];
    assert!(g.held(&s, 0.0, 0.0).is_none());
    let theta = g.steer(&s, 1.0, 0.0);
    assert!(
        (theta - 35f64.to_radians()).abs() < 1e-12,
        "{}",
        theta.to_degrees()
    );
    assert!(g.held(&s, 1.0, theta).is_some());
    // 30 degrees ends inside the wall's shadow: blocked.
    assert!(g.held(&s, 1.0, 30f64.to_radians()).is_none());
    let asked = std::cell::Cell::new(0.0);
    let north = |ends: &[State], t: f64| -> Vec<f64> {
        asked.set(t);
        ends.iter()
            .map(|e| (e[0] - 3.5).hypot(e[1] - 2.0))
            .collect()
    };
    let theta = g.steer_by(&s, 1.0, 0.0, north);
    assert!(
        (theta - 90f64.to_radians()).abs() < 1e-12,
        "{}",
        theta.to_degrees()
    );
    assert_eq!(asked.get(), 3.0);
}

/// Within the target radius the vehicle has arrived and the guard stands down: west from
/// (6, 0.5), 1 m from the target (7, 0.5), the held path crosses the wall (x = 5.2 is
/// 0.8 m away), so the guard turns the control, unless it stands down within 1.5 m; from
/// (6, -0.8), 1.64 m away, it turns it either way.
#[test]
fn the_guard_stands_down_within_the_target_radius() {
    let west = std::f64::consts::PI;
    let (near, far) = ([6.0, 0.5, 0.0, 0.0], [6.0, -0.8, 0.0, 0.0]);
    assert!(wall_guard().held(&near, 0.0, west).is_none());
    assert_ne!(wall_guard().steer(&near, 0.0, west), west);
    let arrived = wall_guard().arrived_within(1.5);
    assert_eq!(arrived.steer(&near, 0.0, west), west);
    assert!(arrived.held(&far, 0.0, west).is_none());
    assert_ne!(arrived.steer(&far, 0.0, west), west);
}

/// Boxed in on every side: no heading is clear, and the control is left as it was; no
/// obstacles or no look-ahead: no guard.
#[test]
fn a_boxed_in_vehicle_keeps_its_control_and_no_obstacles_no_guard() {
    // Four discs of radius 0.8 at distance 1 overlap (centres 1.41 m apart): a closed ring.
    let ring: Vec<Obstacle> = [[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]]
        .into_iter()
        .map(|centre| Obstacle::Circle {
            centre,
            radius: 0.8,
        })
        .collect();
    let d = Dynamics::kinematic(1.0, Disturbance::None);
    let g = ObstacleGuard::new(d.clone(), ring, [5.0, 0.0], 2.0, 0.0, 0.1, 10.0).unwrap();
    assert_eq!(g.steer(&[0.0, 0.0, 0.0, 0.0], 0.0, 0.3), 0.3);
    assert!(ObstacleGuard::new(d.clone(), Vec::new(), [5.0, 0.0], 2.0, 0.0, 0.1, 10.0).is_none());
    let wall = wall_guard().obstacles;
    assert!(ObstacleGuard::new(d, wall, [5.0, 0.0], 0.0, 0.0, 0.1, 10.0).is_none());
}

/// An 11 x 11 map of 1 m cells with a wall of land at i = 5 from j = 0 to 8 (the land
/// cells cover `[4.5, 5.5] x [-0.5, 8.5]`), the target (8, 2) east of it.
fn walled_map() -> crate::model::gridded::land::LandMap {
    let axis: Vec<f64> = (0..11).map(f64::from).collect();
    let land: Vec<bool> = (0..121).map(|c| c % 11 == 5 && c / 11 <= 8).collect();
    crate::model::gridded::land::LandMap {
        x: axis.clone(),
        y: axis,
        sd: vec![0.0; 121],
        land,
        checksum: "test".into(),
    }
}

/// The water distance from (2, 2), west of the wall, goes over its end: the shortest path
/// by hand, round the corners (4.5, 8.5) and (5.5, 8.5), is `2 sqrt(2.5^2 + 6.5^2) + 1 =
/// 14.93` m (the straight line: 6 m); on the graph's nodes, which keep off the land cells
/// (through (4, 9) and (6, 9), with directions every 26.6 degrees) it is at most 17 m. Beside
/// the target it is the straight distance; on the far side of the map's water it is finite;
/// and a guard among that land lowers it, not the straight distance.
#[test]
fn the_water_distance_goes_round_the_land() {
    let map = walled_map();
    let land = vec![Obstacle::Land {
        map: crate::model::obstacle::Land(std::sync::Arc::new(map.clone())),
    }];
    let w = WaterDistance::new(&map, &land, [8.0, 2.0]);
    let d = w.at([2.0, 2.0]);
    assert!(d > 14.93 && d < 17.0, "{d}");
    assert_eq!(w.at([8.0, 3.0]), 1.0);
    assert!((w.at([7.0, 2.0]) - 1.0).abs() < 1e-12);
    assert!(w.at([0.0, 0.0]).is_finite());
    // A pond: the water node (1, 9) walled in by land on its eight neighbours.
    let mut pond = map.clone();
    for (i, j) in [
        (0, 8),
        (1, 8),
        (2, 8),
        (0, 9),
        (2, 9),
        (0, 10),
        (1, 10),
        (2, 10),
    ] {
        pond.land[j * 11 + i] = true;
    }
    let shut = vec![Obstacle::Land {
        map: crate::model::obstacle::Land(std::sync::Arc::new(pond.clone())),
    }];
    let w = WaterDistance::new(&pond, &shut, [8.0, 2.0]);
    assert_eq!(w.at([1.0, 9.0]), f64::INFINITY);
    // A guard of 2 s of look-ahead among `obstacles` for a 1 m/s kinematic vehicle.
    let guard_among = |obstacles: Vec<Obstacle>| {
        ObstacleGuard::new(
            Dynamics::kinematic(1.0, Disturbance::None),
            obstacles,
            [8.0, 2.0],
            2.0,
            0.0,
            0.1,
            10.0,
        )
        .unwrap()
    };
    let g = guard_among(shut);
    let straight = 7.0f64.hypot(7.0);
    assert_eq!(
        g.distance([1.0, 9.0]),
        ObstacleGuard::UNCONNECTED + straight
    );
    assert!(g.distance([1.0, 9.0]) < g.distance([1.0, 9.2]));
    assert!(g.distance([1.0, 9.0]) > g.distance([0.0, 0.0]));
    // West of the wall at (3, 2), heading east (blocked: the wall is 1.5 m away): the
    // straight distance picks a heading into the wall's corner of the fan, the water
    // distance one towards the wall's end.
    let g = guard_among(land);
    assert_eq!(g.distance([2.0, 2.0]), d);
    let s = [3.0, 2.0, 0.0, 0.0];
    assert!(g.held(&s, 0.0, 0.0).is_none());
    let theta = g.steer(&s, 0.0, 0.0);
    let straight = g.steer_by(&s, 0.0, 0.0, |ends, _| {
        ends.iter()
            .map(|e| (e[0] - 8.0).hypot(e[1] - 2.0))
            .collect()
    });
    // By hand: a heading h ends at (3 + 2 cos h, 2 + 2 sin h), clear while x < 4.5, and the
    // clear end nearest (8, 2) of the 5-degree fan is at 45 degrees (40 degrees ends at
    // x = 4.53); the water distance instead heads up the wall towards its end.
    assert!(
        (straight - 45f64.to_radians()).abs() < 1e-12,
        "{}",
        straight.to_degrees()
    );
    assert!(
        theta > 60f64.to_radians() && theta < 120f64.to_radians(),
        "{}",
        theta.to_degrees()
    );
}

/// A proposal with a false sink: it heads east for (7, 0), behind the wall of
/// [`wall_guard`], while the guard steers for the target (-10, 0) to the west. At `x = 3`
/// the held path east (2 m) reaches the wall at `x = 5` and the guard turns west, the clear
/// heading nearest the target; a step later (0.1 m west) the path east is clear again. The
/// memoryless guard lets the two take turns for ever (the vehicle never comes nearer the target
/// than its start); remembering its deflection, it does not
/// let the proposal turn back into it, and the vehicle sails on to the target.
#[test]
fn remembering_the_deflection_breaks_the_cycle_of_a_false_sink() {
    let d = Dynamics::kinematic(1.0, Disturbance::None);
    let g = ObstacleGuard::new(
        d.clone(),
        wall_guard().obstacles,
        [-10.0, 0.0],
        2.0,
        0.0,
        0.1,
        100.0,
    )
    .unwrap();
    let sink = |s: &State| (0.0 - s[1]).atan2(7.0 - s[0]);
    let sail = |remember: bool| {
        let (mut s, mut memory, mut nearest) = ([0.0, 0.0, 0.0, 0.0], None, f64::INFINITY);
        for k in 0..400 {
            let t = k as f64 * 0.1;
            let theta = if remember {
                g.steer_remembering(&s, t, sink(&s), &mut memory)
            } else {
                g.steer(&s, t, sink(&s))
            };
            s = d.euler_step(&s, t, theta, 0.1);
            assert!(s[0] < 5.0, "{s:?}");
            nearest = nearest.min((s[0] + 10.0).hypot(s[1]));
        }
        (s, nearest)
    };
    let (stuck, nearest) = sail(false);
    assert!(stuck[0] > 2.8 && stuck[0] < 3.1, "{stuck:?}");
    assert!(nearest > 10.0, "{nearest}");
    let (_, nearest) = sail(true);
    assert!(nearest < 0.5, "{nearest}");
}

/// With nothing remembered the remembering guard is the guard, and it remembers a heading
/// exactly where it put one in place of the proposal; a remembered deflection refuses a clear
/// proposal that turns back into it (more than 90 degrees away) and lets through one that
/// does not.
#[test]
fn the_remembered_deflection_refuses_only_a_proposal_that_turns_back() {
    let g = wall_guard();
    let mut changed = 0;
    for k in 0..200 {
        let (x, y) = (0.5 + 0.02 * k as f64, -1.5 + 0.015 * k as f64);
        let (s, theta) = ([x, y, 0.0, 0.0], 0.37 * k as f64);
        let mut memory = None;
        let h = g.steer_remembering(&s, 0.0, theta, &mut memory);
        assert_eq!(h, g.steer(&s, 0.0, theta));
        assert_eq!(memory, (h != theta).then_some(h));
        changed += usize::from(h != theta);
    }
    assert!(changed >= 5, "{changed}");
    // From (1, 0) every heading's 2 m path is clear: north is kept after a deflection to the
    // east-north-east (90 - 30 degrees apart), not after one to the south (180 degrees).
    let (s, north) = ([1.0, 0.0, 0.0, 0.0], std::f64::consts::FRAC_PI_2);
    let mut memory = Some(30f64.to_radians());
    assert_eq!(g.steer_remembering(&s, 0.0, north, &mut memory), north);
    assert_eq!(memory, None);
    let mut memory = Some(-std::f64::consts::FRAC_PI_2);
    let h = g.steer_remembering(&s, 0.0, north, &mut memory);
    assert_ne!(h, north);
    assert_eq!(memory, Some(h));
    // The best clear heading for the target (7, 0.5): by hand, the fan's heading nearest
    // atan2(0.5, 6) = 4.8 degrees is 5 degrees (the path ends at x = 2.99, short of the wall).
    assert!((h - 5f64.to_radians()).abs() < 1e-12, "{}", h.to_degrees());
}

/// A wall bent round the vehicle at (0, 0): an arc between radii 1.4 and 1.6 m from -100 to
/// 100 degrees, the target (10, 0) beyond it. A 2 m path (the look-ahead at 1 m/s) ends
/// nearer the target than the start only within 84.3 degrees of east (`|(10, 0) - 2 (cos h,
/// sin h)| < 10` where `cos h > 0.1`), and all of those cross the wall: only a retreat is
/// clear. Half the look-ahead (1 m, inside the arc) is clear every way, and east makes
/// progress: the guard takes it; holding the whole look-ahead only, it retreats.
#[test]
fn where_only_a_retreat_is_clear_a_shorter_lookahead_makes_progress() {
    let arc = |r: f64| -> Vec<[f64; 2]> {
        (0..=40)
            .map(|k| (-100.0 + 5.0 * k as f64).to_radians())
            .map(|a| [r * a.cos(), r * a.sin()])
            .collect()
    };
    let mut vertices = arc(1.6);
    vertices.extend(arc(1.4).into_iter().rev());
    let wall = vec![Obstacle::Polygon { vertices }];
    let guard_of =
        |d: Dynamics| ObstacleGuard::new(d, wall.clone(), [10.0, 0.0], 2.0, 0.0, 0.1, 10.0);
    let g = guard_of(Dynamics::kinematic(1.0, Disturbance::None)).unwrap();
    let s = [0.0, 0.0, 0.0, 0.0];
    let clear: Vec<f64> = (0..ObstacleGuard::HEADINGS)
        .map(ObstacleGuard::heading)
        .filter(|&h| g.held(&s, 0.0, h).is_some())
        .collect();
    assert!(
        !clear.is_empty() && clear.iter().all(|h| h.cos() < 0.1),
        "{clear:?}"
    );
    assert_eq!(g.steer(&s, 0.0, 0.3), 0.0);
    let whole = g.clone().whole_lookahead_only().steer(&s, 0.0, 0.3);
    assert!(whole.cos() < 0.1, "{}", whole.to_degrees());
    // A dynamic vehicle's guard holds its whole look-ahead: it has no shorter one.
    let dynamic = guard_of(Dynamics::new(Disturbance::None)).unwrap();
    assert!(dynamic.shorter.is_none() && g.shorter.is_some());
    assert_eq!(g.shorter.as_ref().unwrap().lookahead(), 1.0);
}
