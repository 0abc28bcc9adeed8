//! The guard's search among its headings, pruned by a bound of where a held path can end.
//!
//! A blocked control becomes the clear heading whose held path ends at the least distance
//! `D` to the target ([`ObstacleGuard::steer_by`] with [`ObstacleGuard::distance`]). For a
//! kinematic vehicle the held path with heading `theta` moves by
//!
//! `s_H = s_k + (H - k dt) B(theta) + sum_{j >= k} dt (w(s_j, t_j) - e g_j)`
//!
//! from its `k`-th step on, `B(theta)` the control's velocity, `w` the current and `e g_j` the
//! drift allowance along the nearest obstacle's signed-distance gradient. With `|w - c| <= R`
//! and `|g| <= G` over the region the path can reach in the look-ahead
//! ([`Disturbance::velocity_bound`], [`Obstacle::gradient_bound`]), its end lies within `r =
//! (H - k dt) (R + e G)` of `q = s_k + (H - k dt) (B(theta) + c)`, so `D(s_H) >= L(q, r)`, a
//! lower bound of `D` over that disc ([`ObstacleGuard::cost_exceeds`]). Headings are tried
//! in the order of a guess of their end's distance; once a clear one is found, a heading whose
//! bound exceeds the best distance so far cannot win and is given up. Its bound is asked every
//! [`CHECK_EVERY`] steps. The chosen heading is the one the full search chooses, ties to the
//! lower index included: only headings that lose by more than the bound are given up.
//!
//! [`Disturbance::velocity_bound`]: crate::model::disturbance::Disturbance::velocity_bound
use super::{Held, ObstacleGuard};
use crate::model::obstacle::Obstacle;
use crate::model::vehicle::{Dynamics, State};

/// How often (in held steps) a heading's bound is compared with the best distance so far.
pub(super) const CHECK_EVERY: usize = 8;

/// Added to every radius of [`ObstacleGuard::cost_exceeds`] (m): far above the rounding of
/// an Euler step's position (about `1e-9` m at plane coordinates of `3e6` m), so that no heading
/// is given up on rounding.
pub(super) const ROUNDING: f64 = 1e-3;

/// The bounds of a held path's reach anywhere: the speed of the field and the length of an
/// obstacle's signed-distance gradient.
#[derive(Debug, Clone, Copy)]
pub(super) struct Bounds {
    /// `max |w|` over the whole field (m/s).
    speed: f64,
    /// `max |grad sd|` over the whole of every obstacle.
    gradient: f64,
}

impl Bounds {
    /// How far a held path of `horizon` (s) can go anywhere with control speed `gain` and drift
    /// allowance `drift`: `H (|B| + max |w| + e G)`, plus [`ROUNDING`] (m).
    pub(super) fn reach(&self, horizon: f64, gain: f64, drift: f64) -> f64 {
        horizon * (gain + self.speed + drift * self.gradient) + ROUNDING
    }

    /// The bounds for a guard of `dynamics` among `obstacles`; `None` for a dynamic vehicle
    /// (whose position integrates its velocity, not the current) or a field of unknown speed.
    pub(super) fn of(dynamics: &Dynamics, obstacles: &[Obstacle]) -> Option<Bounds> {
        if !dynamics.is_kinematic() {
            return None;
        }
        let all = [f64::NEG_INFINITY, f64::INFINITY];
        let (c, r) = dynamics.disturbance.velocity_bound(all, all, all)?;
        let speed = c[0].hypot(c[1]) + r;
        let gradient = gradient_bound(obstacles, all, all);
        (speed.is_finite() && gradient.is_finite()).then_some(Bounds { speed, gradient })
    }
}

/// Where a held path can go from one of its steps on.
#[derive(Debug, Clone, Copy)]
pub(super) struct Reach {
    /// `c`: the centre of the disc of the field's velocities (m/s).
    centre: [f64; 2],
    /// `dt (R + e G)`: how far one step can stray from `dt (B(theta) + c)` (m).
    slack: f64,
}

impl Reach {
    /// The disc `(q, r)` that holds the end of a held path at `s` with `left` steps of `dt` to
    /// go and control velocity `v`: `q = s + left dt (v + c)`, `r = left dt (R + e G)` (plus
    /// [`ROUNDING`]).
    pub(super) fn disc(&self, s: &State, v: &State, left: usize, dt: f64) -> ([f64; 2], f64) {
        let m = left as f64 * dt;
        let q = [
            s[0] + m * (v[0] + self.centre[0]),
            s[1] + m * (v[1] + self.centre[1]),
        ];
        (q, left as f64 * self.slack + ROUNDING)
    }
}

/// What a search among the headings found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Found {
    /// No heading's held path is clear.
    NoneClear,
    /// Some are clear, none with a finite distance.
    NoFiniteCost,
    /// The index of the best clear heading.
    Best(usize),
}

impl ObstacleGuard {
    /// [`ObstacleGuard::best_by`] with [`ObstacleGuard::distance`], the search pruned: the same
    /// heading.
    pub(super) fn best_pruned(&self, state: &State, time: f64, b: &Bounds) -> Option<f64> {
        let found = match self.search(state, time, self.drift, b).0 {
            // No heading is clear with the drift: those clear in the forecast as it is.
            Found::NoneClear if self.drift > 0.0 => self.search(state, time, 0.0, b).0,
            found => found,
        };
        match found {
            Found::Best(k) => Some(Self::heading(k)),
            Found::NoneClear | Found::NoFiniteCost => None,
        }
    }

    /// The best clear heading at `(state, time)` with drift allowance `drift`, and the number of
    /// held steps simulated to find it.
    pub(super) fn search(
        &self,
        state: &State,
        time: f64,
        drift: f64,
        b: &Bounds,
    ) -> (Found, usize) {
        let horizon = self.lookahead();
        let velocity = |k: usize| self.effects[k];
        let reach = self.reach(state, time, drift, b);
        // The guess: the end with the current of the start held.
        let w = self.dynamics.drift(state, time);
        let mut order: Vec<(f64, usize)> = (0..Self::HEADINGS)
            .map(|k| {
                let v = velocity(k);
                let guess = [
                    state[0] + horizon * (w[0] + v[0]),
                    state[1] + horizon * (w[1] + v[1]),
                ];
                (self.distance_by(guess, |x, y| (x * x + y * y).sqrt()), k)
            })
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let (mut best, mut clear, mut steps): (Option<(f64, usize)>, bool, usize) =
            (None, false, 0);
        let prunes = reach.slack.is_finite();
        let cells = (self.kernel.as_ref()).map(|k| k.time_cells(time, self.steps, self.dt));
        let cells = cells.as_deref();
        for &(_, k) in &order {
            let v = velocity(k);
            let bar = best.map(|(cost, _)| cost).filter(|_| prunes);
            let hopeless = |j: usize, s: &State| {
                steps += 1;
                let Some(bar) = bar else { return false };
                if !j.is_multiple_of(CHECK_EVERY) {
                    return false;
                }
                let (q, r) = reach.disc(s, &v, self.steps - j, self.dt);
                self.cost_exceeds(q, r, bar)
            };
            let held = self.held_path(state, time, &v, drift, cells, hopeless);
            if let Held::Clear(end) = held {
                clear = true;
                let cost = self.distance([end[0], end[1]]);
                let better = |(c, i): (f64, usize)| cost < c || (cost == c && k < i);
                if cost.is_finite() && best.is_none_or(better) {
                    best = Some((cost, k));
                }
            }
        }
        let found = match best {
            Some((_, k)) => Found::Best(k),
            None if clear => Found::NoFiniteCost,
            None => Found::NoneClear,
        };
        (found, steps)
    }

    /// Where the held paths from `(state, time)` with drift allowance `drift` can go: the disc of
    /// the field's velocities (`|w - c| <= R`) and the gradient bound `G` over the box that any
    /// of them can reach in the look-ahead (its half-width `H (|B| + max |w| + e G_all)`).
    pub(super) fn reach(&self, state: &State, time: f64, drift: f64, b: &Bounds) -> Reach {
        let horizon = self.lookahead();
        let half = b.reach(horizon, self.dynamics.control_gain().abs(), drift);
        let (x, y) = (
            [state[0] - half, state[0] + half],
            [state[1] - half, state[1] + half],
        );
        let (centre, spread) = (self.dynamics.disturbance)
            .velocity_bound(x, y, [time, time + horizon])
            .unwrap_or(([0.0, 0.0], b.speed));
        Reach {
            centre,
            slack: self.dt * (spread + drift * gradient_bound(&self.obstacles, x, y)),
        }
    }

    /// Whether a lower bound of [`ObstacleGuard::distance`] over the disc of radius `r` about
    /// `q` exceeds `bar`. The bound is `max(|q - p_T| - r, L_w)`, with `L_w` (where the water
    /// distance is used) the least `D(n) + max(0, |q - n| - r)` over the nodes `n` that any
    /// point of the disc may read ([`WaterDistance::at`] reads its cell's four, and `D(n) + |p
    /// - n| >= D(n) + |q - n| - r` for `p` in the disc), and `UNCONNECTED + |q - p_T| - r`
    /// where one of them is cut off from the target. It is found with no more work than the
    /// answer takes: true as soon as the straight part exceeds `bar`, false at the first node
    /// whose part does not. Lengths are `sqrt(dx^2 + dy^2)`, within `1e-11` m of `hypot`'s
    /// at the plane's coordinates: far inside [`ROUNDING`].
    ///
    /// [`WaterDistance::at`]: super::WaterDistance::at
    pub(super) fn cost_exceeds(&self, q: [f64; 2], r: f64, bar: f64) -> bool {
        let (dx, dy) = (q[0] - self.target[0], q[1] - self.target[1]);
        let straight = (dx * dx + dy * dy).sqrt() - r;
        let Some(water) = &self.water else {
            return straight > bar;
        };
        if straight > bar {
            return true;
        }
        let span = |a: &[f64], c: f64| crate::model::gridded::nodes_around(a, [c - r, c + r]);
        let nx = water.x.len();
        let xs = span(&water.x, q[0]);
        for j in span(&water.y, q[1]) {
            let dy = q[1] - water.y[j];
            for i in xs.clone() {
                let d = water.distance[j * nx + i];
                let part = if d.is_finite() {
                    let dx = q[0] - water.x[i];
                    d + ((dx * dx + dy * dy).sqrt() - r).max(0.0)
                } else {
                    Self::UNCONNECTED + straight
                };
                if part <= bar {
                    return false;
                }
            }
        }
        true
    }
}

/// The largest [`Obstacle::gradient_bound`] of `obstacles` over the box: a bound of the
/// gradient of the nearest one's signed distance, which the drift allowance follows.
fn gradient_bound(obstacles: &[Obstacle], x: [f64; 2], y: [f64; 2]) -> f64 {
    obstacles
        .iter()
        .map(|o| o.gradient_bound(x, y))
        .fold(0.0, f64::max)
}

#[cfg(test)]
pub(super) mod tests;
