//! The earliest arrival of a kinematic vehicle by a land-aware search on the forecast's grid
//! (the grid planners' method), the independent check and the warm start of the direct
//! optimiser ([`crate::control::optimal`]) for kinematic missions among obstacles.
//!
//! The graph's nodes are the water nodes of the forecast grid (of
//! [`crate::model::obstacle::Obstacle::Land`]) and the
//! start; its edges join each node to the nodes at the 32 offsets `(di, dj)` with
//! `max(|di|, |dj|) <= 3` and `gcd(|di|, |dj|) = 1` (directions every 11.25° or closer, so a
//! straight course is lengthened by at most 1.3%), each kept when its segment touches no
//! obstacle. Along an edge of unit direction `e` and length `l` the vehicle holds the heading
//! that keeps its track on `e` (edges keep a quarter cell from the coast, so that a vehicle
//! following them stays afloat): with the current `w` and the speed `s`, the ground speed is
//! `g = w . e + sqrt(s^2 - (w x e)^2)` (no crossing where `|w x e| >= s` or `g <= 0`), taken
//! with `w` at the edge's midpoint at the time of half the crossing (one fixed-point step from
//! `w` at its start). Earliest arrival times are found by Dijkstra's algorithm with the time as
//! the label (exact for the graph when waiting never helps, the FIFO property, which holds
//! when the current changes slowly against a crossing). The target is reached from a node
//! within its disc, or from a node within three cells by the straight segment to the disc's
//! edge.
//!
//! A dynamic vehicle in a forecast is searched as the kinematic vehicle of its still-water
//! speed `S = a / kf` (its velocity settles on the heading's within a few time constants
//! `1 / kf`), and follows the route through the tracking law
//! ([`crate::control::tracking::Tracking`]): the route is then the direct optimiser's warm
//! start for that vehicle too, and its arrival a kinematic bound.

use crate::control::protocol::Protocol;
use crate::model::obstacle::{Point, first_contact};
use crate::model::vehicle::State;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// A route found by the search: the earliest arrival time (s) and its waypoints, from the
/// start to the point where it enters the target disc.
#[derive(Debug, Clone, PartialEq)]
pub struct Route {
    /// The time at which the route enters the target disc (s).
    pub arrival: f64,
    /// The waypoints, start first.
    pub path: Vec<Point>,
}

/// The 32 offsets `(di, dj)` of the neighbourhood (see the module docs).
pub fn offsets() -> Vec<(i64, i64)> {
    fn gcd(a: i64, b: i64) -> i64 {
        if b == 0 { a } else { gcd(b, a % b) }
    }
    let mut v = Vec::new();
    for dj in -3i64..=3 {
        for di in -3i64..=3 {
            if (di, dj) != (0, 0) && gcd(di.abs(), dj.abs()) == 1 {
                v.push((di, dj));
            }
        }
    }
    v
}

/// The ground speed along the unit direction `e` of a vehicle of speed `speed` in the current
/// `w` that holds its track on `e`: `g = w . e + sqrt(s^2 - (w x e)^2)`; `None` where the
/// cross current is too strong (`|w x e| >= s`) or the track cannot be made good (`g <= 0`).
pub fn ground_speed(w: [f64; 2], e: [f64; 2], speed: f64) -> Option<f64> {
    let along = w[0] * e[0] + w[1] * e[1];
    let across = w[0] * e[1] - w[1] * e[0];
    let d = speed * speed - across * across;
    if d <= 0.0 {
        return None;
    }
    let g = along + d.sqrt();
    (g > 0.0).then_some(g)
}

/// The heading (rad) that keeps the track of a vehicle of speed `speed` in the current `w` on
/// the unit direction `e`: `u = sqrt(1 - c^2) e + c n` with `n = (-e_y, e_x)` and
/// `c = -(w . n) / speed` (clamped to `[-1, 1]`: against a too strong cross current, the
/// heading straight across it).
pub fn track_heading(w: [f64; 2], e: [f64; 2], speed: f64) -> f64 {
    let n = [-e[1], e[0]];
    let c = (-(w[0] * n[0] + w[1] * n[1]) / speed).clamp(-1.0, 1.0);
    let a = (1.0 - c * c).sqrt();
    (a * e[1] + c * n[1]).atan2(a * e[0] + c * n[0])
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry {
    time: f64,
    node: usize,
}

impl Eq for Entry {}

impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        // A min-heap on the time (ties by node, for a deterministic order).
        other
            .time
            .total_cmp(&self.time)
            .then_with(|| other.node.cmp(&self.node))
    }
}

impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// The earliest route of the protocol's kinematic vehicle (or of the kinematic vehicle of a
/// dynamic one's still-water speed, in a forecast) from `initial` at the grid's first time to
/// the target disc (see the module docs); `None` when the problem's field is not a forecast
/// with land (the graph is the forecast's grid) or the target cannot be reached within the
/// horizon.
pub fn kinematic_route(initial: &State, protocol: &Protocol) -> Option<Route> {
    let speed = protocol.dynamics.still_water_speed();
    let map = protocol.land()?;
    let obstacles = &protocol.obstacles[..];
    let (nx, ny) = (map.x.len(), map.y.len());
    if nx < 2 || ny < 2 {
        return None;
    }
    let n = nx * ny;
    let start = n;
    let pos = |k: usize| -> Point {
        if k == start {
            [initial[0], initial[1]]
        } else {
            [map.x[k % nx], map.y[k / nx]]
        }
    };
    let field = &protocol.dynamics.disturbance;
    let end = protocol.grid.t0 + protocol.grid.horizon;
    let cross = |a: Point, b: Point, t: f64| -> Option<f64> {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let l = dx.hypot(dy);
        if l == 0.0 {
            return Some(0.0);
        }
        let e = [dx / l, dy / l];
        let g0 = ground_speed(field.at(a[0], a[1], t), e, speed)?;
        let mid = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
        let g = ground_speed(field.at(mid[0], mid[1], t + 0.5 * l / g0), e, speed)?;
        Some(l / g)
    };
    let target = protocol.target;
    let radius = protocol.radius;
    let cell = ((map.x[nx - 1] - map.x[0]) / (nx - 1) as f64)
        .max((map.y[ny - 1] - map.y[0]) / (ny - 1) as f64);
    let reach = 3.5 * cell;
    // An edge touches no obstacle and keeps a quarter cell from the land (no land within a
    // quarter cell, in eight directions, of its points every eighth of a cell), so that a
    // vehicle following it with the small deviations of a time step stays afloat; edges from
    // the start only touch nothing.
    let ring: [Point; 8] = std::array::from_fn(|j| {
        let an = j as f64 * std::f64::consts::FRAC_PI_4;
        [0.25 * cell * an.cos(), 0.25 * cell * an.sin()]
    });
    let clear = |a: Point, b: Point, from_start: bool| -> bool {
        if first_contact(obstacles, a, b).is_some() {
            return false;
        }
        if from_start {
            return true;
        }
        let l = (b[0] - a[0]).hypot(b[1] - a[1]);
        let k = ((8.0 * l / cell).ceil() as usize).max(1);
        (0..=k).all(|i| {
            let f = i as f64 / k as f64;
            let p = [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])];
            ring.iter()
                .all(|o| !map.contains([p[0] + o[0], p[1] + o[1]]))
        })
    };
    let mut time = vec![f64::INFINITY; n + 1];
    let mut prev = vec![usize::MAX; n + 1];
    let mut heap = BinaryHeap::new();
    time[start] = protocol.grid.t0;
    heap.push(Entry {
        time: protocol.grid.t0,
        node: start,
    });
    let near = |p: Point| -> (usize, usize) {
        (
            crate::model::gridded::nearest_node(&map.x, p[0]),
            crate::model::gridded::nearest_node(&map.y, p[1]),
        )
    };
    let offs = offsets();
    // The start's neighbours: every node within three cells of its nearest one.
    let block: Vec<(i64, i64)> = (-3i64..=3)
        .flat_map(|dj| (-3i64..=3).map(move |di| (di, dj)))
        .collect();
    let mut best: Option<(f64, usize, Point)> = None;
    while let Some(Entry { time: t, node: u }) = heap.pop() {
        if t > time[u] {
            continue;
        }
        if best.as_ref().is_some_and(|b| t >= b.0) || t > end {
            break;
        }
        let p = pos(u);
        // Into the target disc.
        let dt = (p[0] - target[0]).hypot(p[1] - target[1]);
        if dt < radius {
            best = Some((t, u, p));
            break;
        }
        if dt <= reach {
            let s = (dt - radius) / dt;
            let q = [p[0] + s * (target[0] - p[0]), p[1] + s * (target[1] - p[1])];
            if clear(p, q, u == start)
                && let Some(c) = cross(p, q, t)
                && best.as_ref().is_none_or(|b| t + c < b.0)
            {
                best = Some((t + c, u, q));
            }
        }
        // The neighbours: the start joins the water nodes within three cells of it.
        let (i0, j0) = near(p);
        let mut relax = |v: usize| {
            let q = pos(v);
            if map.land[v] || !clear(p, q, u == start) {
                return;
            }
            if let Some(c) = cross(p, q, t)
                && t + c < time[v]
            {
                time[v] = t + c;
                prev[v] = u;
                heap.push(Entry {
                    time: t + c,
                    node: v,
                });
            }
        };
        for &(di, dj) in if u == start { &block } else { &offs } {
            let (i, j) = (i0 as i64 + di, j0 as i64 + dj);
            if (0..nx as i64).contains(&i) && (0..ny as i64).contains(&j) {
                relax(j as usize * nx + i as usize);
            }
        }
    }
    let (arrival, last, q) = best?;
    if arrival > end {
        return None;
    }
    let mut path = vec![q];
    let mut k = last;
    loop {
        path.push(pos(k));
        if k == start {
            break;
        }
        k = prev[k];
    }
    path.reverse();
    path.dedup();
    Some(Route { arrival, path })
}

/// The earliest arrival ([`kinematic_route`]) from each of `initial`, in parallel (`None`
/// where it finds no route).
pub fn earliest_arrivals(initial: &[State], protocol: &Protocol) -> Vec<Option<f64>> {
    use rayon::prelude::*;
    initial
        .par_iter()
        .map(|s| kinematic_route(s, protocol).map(|r| r.arrival))
        .collect()
}

/// The control sequence that follows `route` on the protocol's grid: the track heading
/// ([`track_heading`], at the still-water speed) from the vehicle towards the next waypoint,
/// passed when within two time steps' travel of it (or beyond it along its segment), then
/// towards the target; a dynamic vehicle thrusts so as to track that heading's velocity
/// ([`crate::control::tracking::Tracking::thrust_heading`]).
pub fn route_controls(initial: &State, route: &Route, protocol: &Protocol) -> Vec<f64> {
    let speed = protocol.dynamics.still_water_speed();
    let tracking = (!protocol.dynamics.is_kinematic())
        .then(|| crate::control::tracking::Tracking::of(protocol.dynamics.clone()));
    let grid = protocol.grid;
    let pass = 2.0 * speed * grid.dt;
    let mut s = *initial;
    let mut next = 1usize;
    let mut controls = Vec::with_capacity(grid.steps);
    for k in 0..grid.steps {
        let t = grid.step_time(k);
        // Pass the waypoints already reached (or overtaken along their segment).
        while next < route.path.len() {
            let (a, b) = (route.path[next - 1], route.path[next]);
            let seg = [b[0] - a[0], b[1] - a[1]];
            let len2 = seg[0] * seg[0] + seg[1] * seg[1];
            let along = ((s[0] - a[0]) * seg[0] + (s[1] - a[1]) * seg[1]) / len2.max(1e-300);
            if along >= 1.0 || (s[0] - b[0]).hypot(s[1] - b[1]) < pass {
                next += 1;
            } else {
                break;
            }
        }
        let b = route.path.get(next).copied().unwrap_or(protocol.target);
        let (dx, dy) = (b[0] - s[0], b[1] - s[1]);
        let l = dx.hypot(dy).max(1e-300);
        let w = protocol.dynamics.disturbance.at(s[0], s[1], t);
        let h = track_heading(w, [dx / l, dy / l], speed);
        let u = tracking
            .as_ref()
            .map_or(h, |tr| tr.thrust_heading(&s, t, h));
        controls.push(u);
        s = protocol.dynamics.euler_step(&s, t, u, grid.dt);
    }
    controls
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The search's moves: the 32 directions `(i, j)` with `|i|, |j| <= 3` and
    /// `gcd(|i|, |j|) = 1`, none a multiple of another.
    #[test]
    fn offsets_are_the_32_primitive_directions() {
        let o = offsets();
        assert_eq!(o.len(), 32);
        assert!(o.contains(&(3, 2)) && o.contains(&(-1, 3)) && !o.contains(&(2, 2)));
        // The largest angle between neighbouring directions: atan(1/3) - atan(1/4)... at most
        // that of (1, 0) and (3, 1), 18.4°; the path excess of a course between two of them.
        let mut a: Vec<f64> = o.iter().map(|&(i, j)| (j as f64).atan2(i as f64)).collect();
        a.sort_by(f64::total_cmp);
        let gap = a
            .windows(2)
            .map(|w| w[1] - w[0])
            .fold(0.0f64, f64::max)
            .max(a[0] + std::f64::consts::TAU - a[a.len() - 1]);
        assert!((gap - (1.0f64 / 3.0).atan()).abs() < 1e-12, "{gap}");
    }

    /// Ground speed and track heading by hand: speed 2 against a head current 0.5 along `e`
    /// gives 1.5; a cross current 1.2 gives `sqrt(4 - 1.44) = 1.6` and the heading that
    /// cancels it; one of 2 or more across gives none.
    #[test]
    fn ground_speed_and_heading_by_hand() {
        let e = [1.0, 0.0];
        assert!((ground_speed([-0.5, 0.0], e, 2.0).unwrap() - 1.5).abs() < 1e-15);
        assert!((ground_speed([0.0, 1.2], e, 2.0).unwrap() - 1.6).abs() < 1e-15);
        assert_eq!(ground_speed([0.0, 2.0], e, 2.0), None);
        assert_eq!(ground_speed([-3.0, 0.0], e, 2.0), None);
        // The heading that cancels the cross current 1.2: sin(theta) = -0.6.
        let th = track_heading([0.0, 1.2], e, 2.0);
        assert!((th.sin() + 0.6).abs() < 1e-15 && th.cos() > 0.0);
        // speed u + w is then along e, at the ground speed.
        let g = [2.0 * th.cos(), 2.0 * th.sin() + 1.2];
        assert!(g[1].abs() < 1e-15 && (g[0] - 1.6).abs() < 1e-15);
        // Any direction: the track lies along e.
        let e = [0.6, -0.8];
        let w = [0.3, 0.4];
        let th = track_heading(w, e, 1.0);
        let g = [th.cos() + w[0], th.sin() + w[1]];
        assert!((g[0] * e[1] - g[1] * e[0]).abs() < 1e-15);
        let gs = ground_speed(w, e, 1.0).unwrap();
        assert!((g[0] * e[0] + g[1] * e[1] - gs).abs() < 1e-15);
    }
}
