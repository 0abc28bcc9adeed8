use super::super::search::tests::{Stream, guard, varied};
use super::super::{Held, ObstacleGuard};
use crate::model::gridded::fixtures::forecast_field;
use crate::model::vehicle::{Dynamics, State};

/// The guard of [`guard`] with time step `dt` (s), drift allowance `drift` (m/s).
fn stepped(dt: f64, drift: f64) -> ObstacleGuard {
    let field = forecast_field(varied());
    let land = vec![field.land().expect("the grid has land")];
    let dynamics = Dynamics::kinematic(1.0, field);
    ObstacleGuard::new(dynamics, land, [-200.0, 200.0], 300.0, drift, dt, 10_800.0)
        .expect("a guard")
}

/// A state at rest over the grid of [`varied`] and beyond it, and a time in `times` (s).
fn start(rng: &mut Stream, times: [f64; 2]) -> (State, f64) {
    let (x, y) = (rng.within(-1500.0, 1500.0), rng.within(-1500.0, 1500.0));
    ([x, y, 0.0, 0.0], rng.within(times[0], times[1]))
}

/// A held path's outcome as bits: `Some(end)` for a clear path, `None` for a blocked one.
fn outcome(held: Held) -> Option<[u64; 4]> {
    match held {
        Held::Clear(end) => Some(end.map(f64::to_bits)),
        Held::Blocked => None,
        Held::Stopped => panic!("nothing asked the path to stop"),
    }
}

/// On the grid the kernel steps as the general path, bit for bit: the same end of every clear
/// path and the same blocked paths, from starts over the grid and beyond it (and before and
/// after the forecast's hours), for every heading, with and without a drift allowance, with
/// steps shorter than the land test's spacing (10 s) and longer (100 s, sampled along), and
/// with its time cells worked out per step or once for a search.
#[test]
fn the_grid_kernel_steps_as_the_general_path_bit_for_bit() {
    let mut rng = Stream(17);
    for (dt, drift) in [(10.0, 0.0), (10.0, 0.3), (100.0, 0.3)] {
        let fast = stepped(dt, drift);
        let kernel = fast
            .kernel
            .clone()
            .expect("a kinematic vehicle on its forecast's grid");
        let general = ObstacleGuard {
            kernel: None,
            ..fast.clone()
        };
        let (mut clear, mut blocked) = (0, 0);
        for _ in 0..60 {
            let (s, t) = start(&mut rng, [-1000.0, 14_000.0]);
            let cells = kernel.time_cells(t, fast.steps, fast.dt);
            for b in fast.effects.iter() {
                let want = outcome(general.held_path(&s, t, b, drift, None, |_, _| false));
                for shared in [None, Some(&cells[..])] {
                    let got = outcome(fast.held_path(&s, t, b, drift, shared, |_, _| false));
                    assert_eq!(got, want, "{s:?} at {t} s, dt {dt}, drift {drift}");
                }
                if want.is_some() {
                    clear += 1;
                } else {
                    blocked += 1;
                }
            }
        }
        assert!(
            clear > 300 && blocked > 300,
            "{clear} clear, {blocked} blocked"
        );
    }
}

/// The land test of a box is the count of land nodes among those nearest to its points (each
/// counted here one by one), so a box it finds free holds no point on land (sampled densely,
/// corners included); and both answers occur.
#[test]
fn a_box_without_land_nodes_holds_no_land() {
    let g = stepped(10.0, 0.0);
    let kernel = g.kernel.clone().expect("a kernel");
    let map = &kernel.land;
    let near = |a: &[f64], v: f64| crate::model::gridded::nearest_node(a, v);
    let mut rng = Stream(23);
    let (mut free, mut land) = (0, 0);
    for _ in 0..3000 {
        let (c, half) = (
            [rng.within(-1600.0, 1600.0), rng.within(-1600.0, 1600.0)],
            rng.within(0.0, 700.0),
        );
        let (x, y) = ([c[0] - half, c[0] + half], [c[1] - half, c[1] + half]);
        let counted = (near(&map.y, y[0])..=near(&map.y, y[1])).any(|j| {
            (near(&map.x, x[0])..=near(&map.x, x[1])).any(|i| map.land[j * map.x.len() + i])
        });
        let within = kernel.land_within(x, y);
        assert_eq!(within, counted, "{x:?} {y:?}");
        if within {
            land += 1;
            continue;
        }
        free += 1;
        for a in 0..=14 {
            for b in 0..=14 {
                let p = [
                    x[0] + (x[1] - x[0]) * a as f64 / 14.0,
                    y[0] + (y[1] - y[0]) * b as f64 / 14.0,
                ];
                assert!(!map.contains(p), "{p:?} in the free box {x:?} {y:?}");
            }
        }
    }
    assert!(free > 300 && land > 300, "{free} free, {land} with land");
    assert!(kernel.land_within([f64::NAN, 0.0], [0.0, 1.0]));
}

/// Where the guard finds land out of reach, every heading's held path is clear (so a proposal
/// there is kept without its path being simulated); some starts are out of reach, and none
/// beside the land.
#[test]
fn beyond_reach_every_held_path_is_clear() {
    let (g, _) = guard(0.3);
    let mut rng = Stream(29);
    let mut beyond = 0;
    for _ in 0..400 {
        let (s, t) = start(&mut rng, [0.0, 10_000.0]);
        if !g.beyond_reach(&s) {
            continue;
        }
        beyond += 1;
        for b in g.effects.iter() {
            let held = g.held_path(&s, t, b, g.drift, None, |_, _| false);
            assert!(matches!(held, Held::Clear(_)), "{s:?} at {t} s");
        }
    }
    assert!(beyond > 20, "{beyond} starts out of reach");
    assert!(!g.beyond_reach(&[-500.0, -500.0, 0.0, 0.0]));
}
