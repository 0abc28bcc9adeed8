//! The obstacle guard: a look-ahead that keeps a feedback controller off obstacles and land.
//!
//! A value network smooths the value across a thin skerry or a narrow strait, so its gradient
//! can point through land (docs/lab/currents.md). The guard checks each control before it is
//! applied: the vehicle's path with the heading `theta` held for the look-ahead `H`,
//!
//! `s_{k+1} = s_k + dt (f(s_k, t + k dt) + B(theta))`, `k = 0 .. H / dt - 1`
//!
//! (the simulator's Euler steps, in the controller's own forecast). When that path touches an
//! obstacle, the control becomes, among [`ObstacleGuard::HEADINGS`] evenly spaced headings
//! whose held paths stay clear, the one whose path ends nearest the target,
//! `argmin_theta D(p_H(theta))` subject to the path keeping clear, `D` the length of the
//! shortest path to the target through the water ([`WaterDistance`], on the land map's
//! nodes) where there is a forecast's land, else the straight distance `|p - p_T|`
//! ([`ObstacleGuard::steer`]; [`ObstacleGuard::steer_by`] takes another cost-to-go, such as
//! the network's value, which measured worse beside the coast where the network blurs it).
//! Where no heading keeps clear, the control is left as it was. A control whose held path is
//! clear is not changed, nor is one within the target radius, where the vehicle has arrived
//! ([`ObstacleGuard::arrived_within`]; the route there was guarded, and holding the target is
//! the terminal guidance's).
//!
//! Two rules keep a vehicle from being held in one place:
//! - a vehicle remembers the guard's last deflection, and a proposal that turns back into it
//!   (more than 90 degrees from it) is searched over as a blocked one
//!   ([`ObstacleGuard::steer_remembering`]): a network whose value has a false minimum against
//!   a coast no longer takes turns with the guard 20 m apart;
//! - where the best clear heading's path ends no nearer the target than the vehicle is (only
//!   a retreat is clear, as in a winding channel narrower than the look-ahead's straight
//!   path), a kinematic vehicle's guard searches again with half the look-ahead, twice at
//!   most ([`ObstacleGuard::SHORTENINGS`]), and takes a heading that makes progress.
use crate::model::obstacle::{Obstacle, first_contact};
use crate::model::vehicle::{Dynamics, State, distance_to};

/// The look-ahead guard of a controller (`[controller] guard_lookahead`).
#[derive(Debug, Clone)]
pub struct ObstacleGuard {
    /// The dynamics the held paths are simulated in (the controller's forecast).
    dynamics: Dynamics,
    /// The regions to keep clear of (obstacles and the forecast's land).
    obstacles: Vec<Obstacle>,
    /// The time step of the held paths (s).
    dt: f64,
    /// The number of steps of a held path: the look-ahead `H = steps dt`.
    steps: usize,
    /// The horizon `T` (s): the cost-to-go is asked for at `min(t + H, T)`.
    horizon: f64,
    /// The target (m): [`ObstacleGuard::steer`]'s cost-to-go is the distance to it.
    target: [f64; 2],
    /// That distance through the water, where the obstacles include a forecast's land.
    water: Option<std::sync::Arc<WaterDistance>>,
    /// The drift allowance `e` (m/s): each step of a held path moves `e dt` more towards the
    /// nearest obstacle (0: the forecast as it is).
    drift: f64,
    /// The target radius (m): within it the vehicle has arrived and the guard stands down.
    arrived: f64,
    /// The bounds that let [`ObstacleGuard::steer`] stop simulating a heading that cannot win
    /// (`None`: every heading is simulated in full).
    bounds: Option<search::Bounds>,
    /// The same guard with half the look-ahead, asked where no clear heading of this one makes
    /// progress ([`ObstacleGuard::SHORTENINGS`]; `None`: the whole look-ahead only).
    shorter: Option<Box<ObstacleGuard>>,
    /// The held paths' steps on the forecast's own grid, where the vehicle is kinematic and
    /// the forecast's land is the only obstacle (`None`: the general steps).
    kernel: Option<std::sync::Arc<kernel::GridKernel>>,
    /// The control effect `B(theta)` of each of the search's headings.
    effects: std::sync::Arc<[State]>,
}

impl ObstacleGuard {
    /// How many evenly spaced headings a blocked control chooses from (every 5 degrees).
    pub const HEADINGS: usize = 72;

    /// The guard of a controller steering for `target` with look-ahead `lookahead` (s, rounded
    /// up to whole steps of `dt`) and drift allowance `drift` (m/s) among `obstacles`; `None` when
    /// there is nothing to keep clear of or no look-ahead (`lookahead <= 0`).
    pub fn new(
        dynamics: Dynamics,
        obstacles: Vec<Obstacle>,
        target: [f64; 2],
        lookahead: f64,
        drift: f64,
        dt: f64,
        horizon: f64,
    ) -> Option<Self> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if obstacles.is_empty() || !positive(lookahead) || !positive(dt) {
            return None;
        }
        let water = crate::model::obstacle::land(&obstacles)
            .map(|map| std::sync::Arc::new(WaterDistance::new(map, &obstacles, target)));
        let bounds = search::Bounds::of(&dynamics, &obstacles);
        let kinematic = dynamics.is_kinematic();
        let kernel = kernel::GridKernel::of(&dynamics, &obstacles).map(std::sync::Arc::new);
        let effects = (0..Self::HEADINGS)
            .map(|k| dynamics.control_effect(Self::heading(k)))
            .collect();
        let guard = ObstacleGuard {
            kernel,
            effects,
            bounds,
            water,
            dynamics,
            obstacles,
            dt,
            steps: ((lookahead / dt).ceil() as usize).max(1),
            horizon,
            target,
            drift: if drift.is_finite() {
                drift.max(0.0)
            } else {
                0.0
            },
            arrived: 0.0,
            shorter: None,
        };
        Some(if kinematic {
            guard.shortened(Self::SHORTENINGS)
        } else {
            guard
        })
    }

    /// How many times a kinematic vehicle's guard may halve its look-ahead where no clear
    /// heading makes progress (the forecast rule's 300 s: 150 s, then 70 s in steps of 10 s).
    pub const SHORTENINGS: usize = 2;

    /// This guard with `times` guards of half the look-ahead each behind it (none below one
    /// step).
    fn shortened(mut self, times: usize) -> Self {
        self.shorter = (times > 0 && self.steps >= 2).then(|| {
            let half = ObstacleGuard {
                steps: self.steps / 2,
                shorter: None,
                ..self.clone()
            };
            Box::new(half.shortened(times - 1))
        });
        self
    }

    /// This guard holding the whole look-ahead only: for a vehicle that does not go where it
    /// heads at once (a dynamic vehicle under the tracking law, whose velocity lags its
    /// heading by minutes, needs the whole look-ahead to turn; a shorter one let it run
    /// aground, docs/lab/currents.md).
    pub fn whole_lookahead_only(mut self) -> Self {
        self.shorter = None;
        self
    }

    /// The guard standing down within `radius` (m) of the target (the target radius): a
    /// vehicle there has arrived, and its control is left as it is (the terminal guidance's
    /// heading for the target). The collision rule of the simulation still holds.
    pub fn arrived_within(mut self, radius: f64) -> Self {
        self.arrived = if radius.is_finite() {
            radius.max(0.0)
        } else {
            0.0
        };
        self.shorter = self.shorter.map(|g| Box::new(g.arrived_within(radius)));
        self
    }

    /// The drift allowance (m/s).
    pub fn drift(&self) -> f64 {
        self.drift
    }

    /// The gradient of the signed distance of the obstacle nearest to `p` (the unit vector
    /// away from it).
    fn away(&self, p: [f64; 2]) -> [f64; 2] {
        self.obstacles
            .iter()
            .map(|o| o.signed_distance_and_gradient(p))
            .fold(
                (f64::INFINITY, [0.0, 0.0]),
                |b, d| if d.0 < b.0 { d } else { b },
            )
            .1
    }

    /// The look-ahead `H` (s): whole steps.
    pub fn lookahead(&self) -> f64 {
        self.steps as f64 * self.dt
    }

    /// The end `s_H` of the path from `(state, time)` with `theta` held, or `None` when one of
    /// its steps touches an obstacle. With a drift allowance `e`, each step also moves `e dt`
    /// towards the nearest obstacle (along `-grad sd`): the worst a current wrong by `e` could
    /// do, so a path that grazes a coast in the forecast is blocked.
    pub fn held(&self, state: &State, time: f64, theta: f64) -> Option<State> {
        self.held_with(state, time, theta, self.drift)
    }

    /// [`ObstacleGuard::held`] with drift allowance `drift` (m/s).
    fn held_with(&self, state: &State, time: f64, theta: f64, drift: f64) -> Option<State> {
        if self.on_obstacle(state) {
            return None;
        }
        self.held_from_clear(state, time, theta, drift)
    }

    /// Whether the position of `state` lies on an obstacle (a held path from there is never
    /// clear).
    fn on_obstacle(&self, state: &State) -> bool {
        crate::model::obstacle::containing(&self.obstacles, [state[0], state[1]]).is_some()
    }

    /// [`ObstacleGuard::held_with`] from a state off every obstacle: the Euler steps
    /// `s_{k+1} = s_k + dt (f(s_k, t_k) + B(theta))` with `B(theta)` formed once, each
    /// segment's contact checked after its start (its start ended the segment before).
    fn held_from_clear(&self, state: &State, time: f64, theta: f64, drift: f64) -> Option<State> {
        let effect = self.dynamics.control_effect(theta);
        match self.held_path(state, time, &effect, drift, None, |_, _| false) {
            Held::Clear(end) => Some(end),
            Held::Blocked | Held::Stopped => None,
        }
    }

    /// The held path of [`ObstacleGuard::held_from_clear`] with the control effect `b =
    /// B(theta)`, asked `stop(k, s_k)` before each step `k` and given up ([`Held::Stopped`])
    /// where it answers true. On the forecast's grid (`kernel`) its steps' time cells are
    /// `cells`, shared by the headings of one search ([`kernel::GridKernel::time_cells`];
    /// `None`: found step by step).
    fn held_path(
        &self,
        state: &State,
        time: f64,
        b: &State,
        drift: f64,
        cells: Option<&[kernel::Cell]>,
        mut stop: impl FnMut(usize, &State) -> bool,
    ) -> Held {
        if let Some(kernel) = &self.kernel {
            let times = match cells {
                Some(cells) => kernel::StepTimes::Located(cells),
                None => kernel::StepTimes::From(time),
            };
            return self.held_on_grid(kernel, state, times, b, drift, stop);
        }
        let mut s = *state;
        for k in 0..self.steps {
            if stop(k, &s) {
                return Held::Stopped;
            }
            let mut next = (self.dynamics).euler_step_by(&s, time + k as f64 * self.dt, b, self.dt);
            if drift > 0.0 {
                let g = self.away([next[0], next[1]]);
                next[0] -= drift * self.dt * g[0];
                next[1] -= drift * self.dt * g[1];
            }
            let (from, to) = ([s[0], s[1]], [next[0], next[1]]);
            if self.obstacles.iter().any(|o| o.reached_from(from, to)) {
                return Held::Blocked;
            }
            s = next;
        }
        Held::Clear(s)
    }

    /// Whether the guard stands down at `state`, leaving any control as it is: the vehicle has
    /// arrived (within the target radius) or stands on an obstacle (no held path is clear from
    /// there).
    fn stands_down(&self, state: &State) -> bool {
        distance_to(state, self.target) < self.arrived || self.on_obstacle(state)
    }

    /// Whether the held path of `theta` from `(state, time)`, a state off every obstacle, is
    /// clear with the drift allowance.
    fn clear(&self, state: &State, time: f64, theta: f64) -> bool {
        self.beyond_reach(state)
            || self
                .held_from_clear(state, time, theta, self.drift)
                .is_some()
    }

    /// Whether no held path from `state` can reach land: on the forecast's grid
    /// ([`kernel::GridKernel`]), no land node near the box of half-width `H (|B| + max |w| + e
    /// G)` about the position, which holds every such path (each step moves at most `dt (|B| +
    /// |w| + e |grad sd|)`), plus [`search::ROUNDING`].
    fn beyond_reach(&self, state: &State) -> bool {
        let (Some(kernel), Some(b)) = (&self.kernel, &self.bounds) else {
            return false;
        };
        let half = b.reach(
            self.lookahead(),
            self.dynamics.control_gain().abs(),
            self.drift,
        );
        let (x, y) = (
            [state[0] - half, state[0] + half],
            [state[1] - half, state[1] + half],
        );
        !kernel.land_within(x, y)
    }

    /// The guarded control at `(state, time)` for the proposed `theta`: `theta` itself when
    /// its held path is clear; otherwise the clear heading whose path ends nearest the
    /// target ([`ObstacleGuard::steer_by`] with [`ObstacleGuard::distance`]). Where the
    /// vehicle's reach is bounded (a kinematic vehicle in a field of known speed), a heading
    /// is given up as soon as a bound shows that its path cannot end nearer than the best
    /// found so far (`control/guard/search.rs`): the same control, fewer held steps.
    pub fn steer(&self, state: &State, time: f64, theta: f64) -> f64 {
        self.replacement(state, time, theta, true).unwrap_or(theta)
    }

    /// [`ObstacleGuard::steer`] with a memory of the vehicle's last step: `deflected`, the
    /// heading `g` the guard put in place of the proposal at that step (`None` where it kept
    /// the proposal), updated here. A proposal that turns back into that deflection (`cos(theta
    /// - g) < 0`) is not taken even where its held path is clear: the control is the best clear
    /// heading, as for a blocked one. Without the memory a proposal that leads onto land and
    /// the guard's heading away from it can take turns for ever, 20 m apart (a network whose
    /// value has a false minimum against a coast); with it the vehicle goes on lowering the
    /// distance to the target through the water until the proposal agrees with the guard
    /// within 90 degrees. Where the guard kept the last step's proposal this is
    /// [`ObstacleGuard::steer`].
    pub fn steer_remembering(
        &self,
        state: &State,
        time: f64,
        theta: f64,
        deflected: &mut Option<f64>,
    ) -> f64 {
        let turns_back = deflected.is_some_and(|g| (theta - g).cos() < 0.0);
        *deflected = self.replacement(state, time, theta, !turns_back);
        deflected.unwrap_or(theta)
    }

    /// The heading the guard puts in place of the proposal `theta` at `(state, time)`, or
    /// `None` where it keeps it: where it stands down, where `theta` may be kept (`keep`) and
    /// its held path is clear, or where no heading is clear. The search is
    /// [`ObstacleGuard::best_by`] with [`ObstacleGuard::distance`]; where the vehicle's reach is
    /// bounded it is pruned (`control/guard/search.rs`), with the same result. Where the best
    /// clear heading makes no progress (its path ends no nearer the target, `D(s_H) >= D(s)`:
    /// in a winding channel narrower than the look-ahead's straight path only a retreat is
    /// clear), the guard with half the look-ahead searches again, and its heading is taken if
    /// it makes progress ([`ObstacleGuard::SHORTENINGS`]).
    fn replacement(&self, state: &State, time: f64, theta: f64, keep: bool) -> Option<f64> {
        if self.stands_down(state) || (keep && self.clear(state, time, theta)) {
            return None;
        }
        let best = match &self.bounds {
            Some(bounds) => self.best_pruned(state, time, bounds),
            None => self.best_by(state, time, |ends, _| {
                ends.iter().map(|e| self.distance([e[0], e[1]])).collect()
            }),
        };
        let (Some(h), Some(shorter)) = (best, &self.shorter) else {
            return best;
        };
        let here = self.distance([state[0], state[1]]);
        if self.progresses(state, time, h, here) {
            return best;
        }
        shorter
            .replacement(state, time, theta, false)
            .filter(|&g| shorter.progresses(state, time, g, here))
            .or(best)
    }

    /// Whether the held path of `theta` from `(state, time)` (with the drift allowance, else
    /// without it, as the search takes them) ends nearer the target than `here`.
    fn progresses(&self, state: &State, time: f64, theta: f64, here: f64) -> bool {
        self.held_from_clear(state, time, theta, self.drift)
            .or_else(|| self.held_from_clear(state, time, theta, 0.0))
            .is_some_and(|end| self.distance([end[0], end[1]]) < here)
    }

    /// The distance from `p` to the target (m) that [`ObstacleGuard::steer`] lowers: through
    /// the water ([`WaterDistance`]) where the obstacles include a forecast's land, else the
    /// straight distance; in water that does not connect to the target (a lake),
    /// [`ObstacleGuard::UNCONNECTED`] plus the straight distance, so that such ends rank after
    /// every connected one and among themselves by the straight distance.
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        self.distance_by(p, f64::hypot)
    }

    /// [`ObstacleGuard::distance`] with the length `norm(dx, dy)` of a vector: `f64::hypot`
    /// there; `sqrt(dx^2 + dy^2)`, which may differ from it in the last bit and costs a fraction
    /// of it, where only the order of a guess matters (the search's first try).
    fn distance_by(&self, p: [f64; 2], norm: impl Fn(f64, f64) -> f64 + Copy) -> f64 {
        let straight = norm(p[0] - self.target[0], p[1] - self.target[1]);
        match &self.water {
            Some(w) => match w.at_by(p, norm) {
                d if d.is_finite() => d,
                _ => Self::UNCONNECTED + straight,
            },
            None => straight,
        }
    }

    /// The heading `2 pi k / HEADINGS` of the search's `k`-th candidate.
    fn heading(k: usize) -> f64 {
        std::f64::consts::TAU * k as f64 / Self::HEADINGS as f64
    }

    /// The distance (m) added for water that does not connect to the target: more than any
    /// path on Earth, small enough that metres still count beside it (`1e12 + 1 > 1e12`).
    pub const UNCONNECTED: f64 = 1e12;

    /// The guarded control at `(state, time)` for the proposed `theta`: `theta` itself when
    /// the vehicle is within the target radius ([`ObstacleGuard::arrived_within`]) or its held
    /// path is clear; otherwise the clear heading `2 pi k / HEADINGS` whose path ends
    /// at the least `cost(ends, t + H)` (`cost` gives the cost-to-go of a batch of states at
    /// one time; ties go to the first heading); when none is clear with the drift allowance,
    /// the same among those clear without it; `theta` when none is clear.
    pub fn steer_by(
        &self,
        state: &State,
        time: f64,
        theta: f64,
        cost: impl Fn(&[State], f64) -> Vec<f64>,
    ) -> f64 {
        if self.stands_down(state) || self.clear(state, time, theta) {
            return theta;
        }
        self.best_by(state, time, cost).unwrap_or(theta)
    }

    /// The clear heading `2 pi k / HEADINGS` at `(state, time)` whose held path ends at the
    /// least `cost(ends, t + H)` (ties to the first heading), among those clear with the drift
    /// allowance, else among those clear without it; `None` where none is clear or none has a
    /// finite cost.
    fn best_by(
        &self,
        state: &State,
        time: f64,
        cost: impl Fn(&[State], f64) -> Vec<f64>,
    ) -> Option<f64> {
        let clear = |drift: f64| -> (Vec<f64>, Vec<State>) {
            (0..Self::HEADINGS)
                .filter_map(|k| {
                    let h = Self::heading(k);
                    self.held_from_clear(state, time, h, drift).map(|e| (h, e))
                })
                .unzip()
        };
        let (mut headings, mut ends) = clear(self.drift);
        if ends.is_empty() && self.drift > 0.0 {
            // No heading is clear with the drift: those clear in the forecast as it is.
            (headings, ends) = clear(0.0);
        }
        if ends.is_empty() {
            return None;
        }
        let c = cost(&ends, (time + self.lookahead()).min(self.horizon));
        let best = c.iter().enumerate().fold(
            (0, f64::INFINITY),
            |b, (k, &v)| if v < b.1 { (k, v) } else { b },
        );
        best.1.is_finite().then(|| headings[best.0])
    }
}

/// How a held path ended.
enum Held {
    /// Clear of every obstacle, at this state.
    Clear(State),
    /// A step touched an obstacle.
    Blocked,
    /// Given up before its end (its `stop` said so).
    Stopped,
}

/// The length of the shortest path through the water to a target: Dijkstra's algorithm on the
/// land map's water nodes from the target (each joined to the nodes at the 16 offsets `(di,
/// dj)` of [`crate::control::grid_search::offsets`] with `max(|di|, |dj|) <= 2`, where the
/// segment between them touches no obstacle: directions every 26.6 degrees or closer, a
/// straight course lengthened by at most 2.7%), seeded with the straight distance at the water
/// nodes within two cells of the target whose segment to it is clear; at a point `p`, the least
/// `D(n) + |p - n|` over the four nodes of its cell. No local minimum but the target's: a
/// vehicle that lowers it goes round islands and out of bays.
#[derive(Debug, Clone)]
pub struct WaterDistance {
    x: Vec<f64>,
    y: Vec<f64>,
    /// `D` at `j * nx + i` (infinite on land and where the water does not connect).
    distance: Vec<f64>,
    target: [f64; 2],
}

impl WaterDistance {
    /// The water distance to `target` on `map`'s nodes among `obstacles` (the map's land
    /// among them).
    pub fn new(
        map: &crate::model::gridded::land::LandMap,
        obstacles: &[Obstacle],
        target: [f64; 2],
    ) -> Self {
        use std::cmp::Reverse;
        use std::collections::BinaryHeap;
        let (nx, ny) = (map.x.len(), map.y.len());
        let node = |i: usize, j: usize| [map.x[i], map.y[j]];
        let mut distance = vec![f64::INFINITY; nx * ny];
        let mut heap = BinaryHeap::new();
        let key = |d: f64| Reverse(d.to_bits());
        let (ci, cj) = (
            crate::model::gridded::nearest_node(&map.x, target[0]),
            crate::model::gridded::nearest_node(&map.y, target[1]),
        );
        for j in cj.saturating_sub(2)..(cj + 3).min(ny) {
            for i in ci.saturating_sub(2)..(ci + 3).min(nx) {
                let n = node(i, j);
                if !map.land[j * nx + i] && first_contact(obstacles, n, target).is_none() {
                    let d = (n[0] - target[0]).hypot(n[1] - target[1]);
                    distance[j * nx + i] = d;
                    heap.push((key(d), j * nx + i));
                }
            }
        }
        let offsets: Vec<(i64, i64)> = crate::control::grid_search::offsets()
            .into_iter()
            .filter(|&(di, dj)| di.abs().max(dj.abs()) <= 2)
            .collect();
        while let Some((Reverse(bits), c)) = heap.pop() {
            let d = f64::from_bits(bits);
            if d > distance[c] {
                continue;
            }
            let (i, j) = ((c % nx) as i64, (c / nx) as i64);
            for &(di, dj) in &offsets {
                let (a, b) = (i + di, j + dj);
                if a < 0 || b < 0 || a >= nx as i64 || b >= ny as i64 {
                    continue;
                }
                let m = b as usize * nx + a as usize;
                if map.land[m] {
                    continue;
                }
                let (p, q) = (node(i as usize, j as usize), node(a as usize, b as usize));
                let e = d + (p[0] - q[0]).hypot(p[1] - q[1]);
                if e < distance[m] && first_contact(obstacles, p, q).is_none() {
                    distance[m] = e;
                    heap.push((key(e), m));
                }
            }
        }
        WaterDistance {
            x: map.x.clone(),
            y: map.y.clone(),
            distance,
            target,
        }
    }

    /// The water distance at `p` (m): within two cells of the target with a clear view of it,
    /// at least the straight distance; infinite where the water does not connect to the
    /// target.
    pub fn at(&self, p: [f64; 2]) -> f64 {
        self.at_by(p, f64::hypot)
    }

    /// [`WaterDistance::at`] with the length `norm(dx, dy)` of a vector
    /// ([`ObstacleGuard::distance`]'s).
    fn at_by(&self, p: [f64; 2], norm: impl Fn(f64, f64) -> f64) -> f64 {
        let nx = self.x.len();
        let locate = |a: &[f64], v: f64| {
            let (i, _, _) = crate::model::gridded::locate(a, v);
            [i, (i + 1).min(a.len() - 1)]
        };
        let (is, js) = (locate(&self.x, p[0]), locate(&self.y, p[1]));
        let mut best = f64::INFINITY;
        for &j in &js {
            for &i in &is {
                let d = self.distance[j * nx + i];
                if d.is_finite() {
                    best = best.min(d + norm(p[0] - self.x[i], p[1] - self.y[j]));
                }
            }
        }
        let straight = norm(p[0] - self.target[0], p[1] - self.target[1]);
        best.max(straight)
    }
}

mod kernel;
mod search;
#[cfg(test)]
mod tests;
