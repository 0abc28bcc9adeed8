use super::super::Held;
use super::*;
use crate::model::disturbance::Disturbance;
use crate::model::gridded::GriddedCurrent;
use crate::model::gridded::fixtures::{forecast_field, uniform};

/// A reproducible stream of numbers in `[0, 1)` (a 64-bit linear congruential generator).
pub(in crate::control::guard) struct Stream(pub(in crate::control::guard) u64);

impl Stream {
    pub(in crate::control::guard) fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    pub(in crate::control::guard) fn within(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }

    /// A state at rest among the land and the pond of [`varied`] (from 20 m off the land
    /// corner; on the pond's walls the guard leaves the control alone) and a time within the
    /// forecast.
    fn start(&mut self) -> (State, f64) {
        let (x, y) = (self.within(-380.0, 950.0), self.within(-380.0, 950.0));
        ([x, y, 0.0, 0.0], self.within(0.0, 10_000.0))
    }
}

/// The 6 x 6 test grid (400 m cells over `[-1000, 1000]^2`, 3 hours) with land in its
/// lowest corner (`x, y < -400` m), a pond at the node (600, 600) walled in by land on its
/// eight neighbours, and a current that differs at every node and hour (up to 0.6 m/s).
pub(in crate::control::guard) fn varied() -> GriddedCurrent {
    let mut g = uniform([0.0, 0.0], 3, 0);
    for q in 0..g.u.len() {
        g.u[q] = (((q * 37) % 13) as f32 - 6.0) * 0.1;
        g.v[q] = (((q * 53) % 11) as f32 - 5.0) * 0.12;
    }
    for (i, j) in [
        (3, 3),
        (4, 3),
        (5, 3),
        (3, 4),
        (5, 4),
        (3, 5),
        (4, 5),
        (5, 5),
    ] {
        g.land[j * 6 + i] = true;
    }
    g
}

/// The guard of a 1 m/s kinematic vehicle in [`varied`] steering for (-200, 200), 300 s of
/// look-ahead in 10 s steps, drift allowance `drift`.
pub(in crate::control::guard) fn guard(drift: f64) -> (ObstacleGuard, Bounds) {
    let field = forecast_field(varied());
    let land = vec![field.land().expect("the grid has land")];
    let dynamics = Dynamics::kinematic(1.0, field);
    let bounds = Bounds::of(&dynamics, &land).expect("a kinematic vehicle in a forecast");
    let g = ObstacleGuard::new(
        dynamics,
        land,
        [-200.0, 200.0],
        300.0,
        drift,
        10.0,
        10_800.0,
    )
    .expect("a guard");
    (g, bounds)
}

/// The bounds the search relies on hold where the field is sampled: every velocity in a box
/// (beyond the grid and its hours included) lies in its disc, every gradient of the land's
/// signed distance is within its bound, and the disc of a small box is smaller than the
/// field's.
#[test]
fn the_velocity_disc_and_the_gradient_bound_hold_in_their_box() {
    let field = forecast_field(varied());
    let Some(Obstacle::Land { map }) = field.land() else {
        panic!("the grid has land")
    };
    let all = [f64::NEG_INFINITY, f64::INFINITY];
    let (_, everywhere) = field.velocity_bound(all, all, all).unwrap();
    let mut rng = Stream(7);
    let mut smaller = 0;
    for _ in 0..400 {
        let (cx, cy, ct) = (
            rng.within(-1400.0, 1400.0),
            rng.within(-1400.0, 1400.0),
            rng.within(-600.0, 11_400.0),
        );
        let (hx, hy, ht) = (
            rng.within(0.0, 700.0),
            rng.within(0.0, 700.0),
            rng.within(0.0, 900.0),
        );
        let (x, y, t) = ([cx - hx, cx + hx], [cy - hy, cy + hy], [ct, ct + ht]);
        let (c, r) = field.velocity_bound(x, y, t).unwrap();
        let g = map.0.gradient_bound(x, y);
        smaller += usize::from(r < everywhere);
        for _ in 0..20 {
            let (px, py, pt) = (
                rng.within(x[0], x[1]),
                rng.within(y[0], y[1]),
                rng.within(t[0], t[1]),
            );
            let w = field.at(px, py, pt);
            assert!(
                (w[0] - c[0]).hypot(w[1] - c[1]) <= r + 1e-12,
                "{w:?} {c:?} {r}"
            );
            let (_, grad) = map.0.signed_distance_and_gradient([px, py]);
            assert!(grad[0].hypot(grad[1]) <= g + 1e-12, "{grad:?} {g}");
        }
    }
    assert!(smaller >= 40, "{smaller} of 400 boxes have a smaller disc");
    // The analytic fields: a constant field is its own disc; the current lies between 0
    // and c; a sum adds the discs; the swirl has none.
    let constant = Disturbance::Constant {
        strength: 0.5,
        direction: 1.0,
    };
    let (c, r) = constant.velocity_bound(all, all, all).unwrap();
    assert_eq!((c, r), (constant.at(0.0, 0.0, 0.0), 0.0));
    let current = Disturbance::Current {
        strength: -0.4,
        centre_y: 1.0,
        width: 2.0,
    };
    assert_eq!(
        current.velocity_bound(all, all, all),
        Some(([-0.2, 0.0], 0.2))
    );
    let sum = Disturbance::Sum {
        terms: vec![constant.clone(), current],
    };
    let (s, q) = sum.velocity_bound(all, all, all).unwrap();
    assert!((s[0] - (c[0] - 0.2)).abs() < 1e-15 && s[1] == c[1] && q == 0.2);
    let swirl = Disturbance::preset(crate::model::disturbance::DisturbanceName::Swirl);
    assert_eq!(swirl.velocity_bound(all, all, all), None);
}

impl ObstacleGuard {
    /// The lower bound that [`ObstacleGuard::cost_exceeds`] compares, worked out in full
    /// (every node of the disc, `hypot` for lengths).
    fn cost_lower_bound(&self, q: [f64; 2], r: f64) -> f64 {
        let straight = (q[0] - self.target[0]).hypot(q[1] - self.target[1]) - r;
        let Some(water) = &self.water else {
            return straight;
        };
        let span = |a: &[f64], c: f64| crate::model::gridded::nodes_around(a, [c - r, c + r]);
        let nx = water.x.len();
        let mut least = f64::INFINITY;
        for j in span(&water.y, q[1]) {
            for i in span(&water.x, q[0]) {
                let d = water.distance[j * nx + i];
                least = least.min(if d.is_finite() {
                    let n = (q[0] - water.x[i]).hypot(q[1] - water.y[j]);
                    d + (n - r).max(0.0)
                } else {
                    Self::UNCONNECTED + straight
                });
            }
        }
        straight.max(least)
    }
}

/// The search's test of the bound answers as the bound worked out in full, on both sides of
/// it (bars just above and just below, and far from it), in connected water, in the pond and
/// across the land.
#[test]
fn the_bound_test_answers_as_the_full_bound() {
    let (g, _) = guard(0.0);
    let mut rng = Stream(5);
    let (mut above, mut below) = (0, 0);
    for _ in 0..4000 {
        let q = [rng.within(-1300.0, 1300.0), rng.within(-1300.0, 1300.0)];
        let r = rng.within(0.0, 900.0);
        let bound = g.cost_lower_bound(q, r);
        for bar in [bound - 1e-6, bound + 1e-6, rng.within(0.0, 3000.0)] {
            let exceeds = g.cost_exceeds(q, r, bar);
            assert_eq!(exceeds, bound > bar, "{q:?} {r} {bar} {bound}");
            if exceeds { above += 1 } else { below += 1 }
        }
    }
    assert!(above > 1000 && below > 1000, "{above} {below}");
}

/// The lower bound of the distance to the target holds over its disc, in connected water, in
/// the pond (cut off from the target, where the distance counts [`ObstacleGuard::UNCONNECTED`])
/// and across the land; and it is not vacuous: about a point in connected water, with a
/// radius under a metre, it is within three cell diagonals of the distance there.
#[test]
fn the_lower_bound_of_the_distance_holds_over_its_disc() {
    let (g, _) = guard(0.0);
    let mut rng = Stream(11);
    for _ in 0..2000 {
        let q = [rng.within(-1300.0, 1300.0), rng.within(-1300.0, 1300.0)];
        let r = rng.within(0.0, 900.0);
        let bound = g.cost_lower_bound(q, r);
        for _ in 0..10 {
            let (a, d) = (
                rng.within(0.0, std::f64::consts::TAU),
                r * rng.next().sqrt(),
            );
            let p = [q[0] + d * a.cos(), q[1] + d * a.sin()];
            assert!(g.distance(p) >= bound, "{p:?} {} < {bound}", g.distance(p));
        }
        if r < 1.0 && g.distance(q) < ObstacleGuard::UNCONNECTED {
            assert!(bound > g.distance(q) - 3.0 * 400.0 * 2f64.sqrt(), "{q:?}");
        }
    }
}

/// Along a held path the end lies in the disc of every step before it, so the search never
/// gives up a heading whose end it would have ranked: checked on clear paths of every
/// heading from many starts, with and without a drift allowance.
#[test]
fn every_held_path_ends_within_the_disc_of_each_of_its_steps() {
    let mut rng = Stream(3);
    let mut checked = 0;
    for drift in [0.0, 0.6] {
        let (g, b) = guard(drift);
        for _ in 0..60 {
            let (s, t) = rng.start();
            let reach = g.reach(&s, t, drift, &b);
            for k in 0..ObstacleGuard::HEADINGS {
                let v = g.dynamics.control_effect(ObstacleGuard::heading(k));
                let mut discs = Vec::new();
                let held = g.held_path(&s, t, &g.effects[k], drift, None, |j, sj| {
                    discs.push(reach.disc(sj, &v, g.steps - j, g.dt));
                    false
                });
                if let Held::Clear(end) = held {
                    for (q, r) in discs {
                        assert!(
                            (end[0] - q[0]).hypot(end[1] - q[1]) <= r,
                            "{end:?} {q:?} {r}"
                        );
                        checked += 1;
                    }
                }
            }
        }
    }
    assert!(checked > 10_000, "{checked}");
}

/// The held steps of the full search at `(s, t)`: every heading's path to its end or its
/// first contact.
fn full_steps(g: &ObstacleGuard, s: &State, t: f64, drift: f64) -> usize {
    let mut steps = 0;
    for k in 0..ObstacleGuard::HEADINGS {
        g.held_path(s, t, &g.effects[k], drift, None, |_, _| {
            steps += 1;
            false
        });
    }
    steps
}

/// The pruned search steers exactly as the full one (the distance to the target over every
/// clear heading) from starts beside the land and the pond, with fewer held steps (the
/// guard's whole look-ahead only: the shorter ones search the same way).
#[test]
fn the_pruned_search_steers_as_the_full_search_with_fewer_steps() {
    let mut rng = Stream(5);
    for drift in [0.0, 0.6] {
        let (g, b) = guard(drift);
        let g = g.whole_lookahead_only();
        let (mut blocked, mut pruned, mut full) = (0, 0, 0);
        for _ in 0..300 {
            let (s, t) = rng.start();
            let theta = rng.within(0.0, std::f64::consts::TAU);
            let chosen = g.steer(&s, t, theta);
            let everyone = g.steer_by(&s, t, theta, |ends, _| {
                ends.iter().map(|e| g.distance([e[0], e[1]])).collect()
            });
            assert_eq!(chosen, everyone, "{s:?} at {t} s, proposed {theta}");
            if chosen != theta {
                blocked += 1;
                pruned += g.search(&s, t, drift, &b).1;
                full += full_steps(&g, &s, t, drift);
            }
        }
        assert!(blocked > 30, "{blocked} of 300 blocked");
        assert!(pruned < full, "{pruned} held steps against {full}");
        eprintln!("drift {drift}: {blocked} blocked, {pruned} held steps against {full}");
    }
}
