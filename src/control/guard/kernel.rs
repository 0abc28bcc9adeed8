//! The held path of a kinematic vehicle in one forecast grid whose land is the only obstacle:
//! the steps of [`ObstacleGuard::held`] with the grid's cells located once per step.
//!
//! The general path asks the field for the current at `s_k` (locating `x`, `y` and `t` on
//! their axes, with the derivatives it does not use), the land for its signed distance at
//! the step's end and whether the end is on land (locating it twice more). Here the end's
//! cell, found for the land test, is the next step's cell for the current; the time cells of
//! a search's steps are located once for all its headings; and each axis's even spacing is
//! worked out once, its inverse giving the guess of a cell that the nodes then check. The
//! cells, the weights and the interpolation are the general path's, operation for operation,
//! so the two give the same states bit for bit (`control/guard/kernel/tests.rs` holds them
//! side by side). The kernel also answers, from a summed-area table of the land nodes,
//! whether any land lies within a box ([`GridKernel::land_within`]): a proposal whose held
//! path cannot reach land is kept without simulating it ([`ObstacleGuard::beyond_reach`]).
use super::{Held, ObstacleGuard};
use crate::model::disturbance::{Disturbance, LoadedCurrent};
use crate::model::gridded::GriddedCurrent;
use crate::model::gridded::land::{self, LandMap};
use crate::model::obstacle::Obstacle;
use crate::model::vehicle::{Dynamics, State};
use std::sync::Arc;

/// A located coordinate: the cell `i` of its axis and the weight of the cell's second node.
pub(super) type Cell = (usize, f64);

/// The times of a held path's steps on the grid.
pub(super) enum StepTimes<'a> {
    /// From this start time (s), each located as the step comes.
    From(f64),
    /// Located once for all the paths of one search ([`GridKernel::time_cells`]).
    Located(&'a [Cell]),
}

/// One increasing axis with its even spacing `(a_last - a_0) / (n - 1)` worked out once.
#[derive(Debug, Clone)]
struct Axis {
    values: Vec<f64>,
    /// `1 / step`, the even spacing's inverse: the cell guessed for `v` is `(v - a_0) / step`.
    inverse_step: f64,
    /// `1 / (a[i + 1] - a[i])` of each cell.
    inverse_widths: Vec<f64>,
}

impl Axis {
    fn new(values: &[f64]) -> Axis {
        Axis {
            inverse_step: if values.len() > 1 {
                1.0 / land::even_step(values)
            } else {
                0.0
            },
            inverse_widths: values.windows(2).map(|w| 1.0 / (w[1] - w[0])).collect(),
            values: values.to_vec(),
        }
    }

    /// The land's cell of `v` (at least two nodes): [`LandMap::signed_distance_and_gradient`]'s
    /// `(i, weight clamped to [0, 1], 1 / h)`.
    #[inline(always)]
    fn land_cell(&self, v: f64) -> (usize, f64, f64) {
        let a = &self.values;
        let i = land::cell_index(a, self.inverse_step, v);
        let h = a[i + 1] - a[i];
        (i, ((v - a[i]) / h).clamp(0.0, 1.0), self.inverse_widths[i])
    }

    /// [`crate::model::gridded::locate`] without its derivative: the cell `i` holding `v`
    /// and the weight of `a[i + 1]`, by the same operations.
    #[inline(always)]
    fn locate(&self, v: f64) -> Cell {
        let a = &self.values;
        let n = a.len();
        if n == 1 || v <= a[0] {
            return (0, 0.0);
        }
        if v >= a[n - 1] {
            return (n - 2, 1.0);
        }
        let mut i = (((v - a[0]) * self.inverse_step) as usize).min(n - 2);
        if !(a[i] <= v && v <= a[i + 1]) {
            i = a.partition_point(|&q| q <= v).saturating_sub(1).min(n - 2);
        }
        (i, (v - a[i]) / (a[i + 1] - a[i]))
    }

    /// [`crate::model::gridded::nearest_node`] from a located cell.
    #[inline(always)]
    fn nearest((i, w): Cell, n: usize) -> usize {
        crate::model::gridded::nearest_of_cell(i, w, n)
    }
}

/// The grid, its land and its axes, for [`ObstacleGuard`]'s held paths.
#[derive(Debug, Clone)]
pub(super) struct GridKernel {
    current: Arc<GriddedCurrent>,
    land: Arc<LandMap>,
    x: Axis,
    y: Axis,
    t: Axis,
    /// The land test's sample spacing: a quarter of the smallest cell (m).
    spacing: f64,
    /// The number of land nodes `i' < i`, `j' < j` at `j * (nx + 1) + i` (a summed-area
    /// table), for [`GridKernel::land_within`].
    land_before: Vec<u32>,
}

impl GridKernel {
    /// The kernel for a kinematic vehicle in a loaded forecast among `obstacles` when they are
    /// that forecast's land alone (on the forecast's own nodes); `None` otherwise.
    pub(super) fn of(dynamics: &Dynamics, obstacles: &[Obstacle]) -> Option<GridKernel> {
        let Disturbance::Gridded {
            data: LoadedCurrent(Some(current), _),
            ..
        } = &dynamics.disturbance
        else {
            return None;
        };
        let [Obstacle::Land { map }] = obstacles else {
            return None;
        };
        let land = map.0.clone();
        let ok = dynamics.is_kinematic()
            && land.x == current.x
            && land.y == current.y
            && current.x.len() > 1
            && current.y.len() > 1
            && !current.times.is_empty();
        ok.then(|| GridKernel {
            land_before: summed_area(&land.land, land.x.len(), land.y.len()),
            spacing: 0.25 * land::even_step(&land.x).min(land::even_step(&land.y)),
            x: Axis::new(&current.x),
            y: Axis::new(&current.y),
            t: Axis::new(&current.times),
            current: current.clone(),
            land,
        })
    }

    /// The current at the located cell `(i, a)`, `(j, b)` and time `t`: the bilinear
    /// interpolant of each of the two time nodes about `t`, then linear in time
    /// ([`GriddedCurrent::sample`]'s `w`).
    #[inline(always)]
    fn velocity(
        &self,
        (i, a): (usize, f64),
        (j, b): (usize, f64),
        (k, c): (usize, f64),
    ) -> [f64; 2] {
        let g = &*self.current;
        let (nt, ny, nx) = g.shape();
        let (i1, j1, k1) = (
            (i + 1).min(nx - 1),
            (j + 1).min(ny - 1),
            (k + 1).min(nt - 1),
        );
        let component = |field: &[f32]| {
            let at = |kk: usize, jj: usize, ii: usize| field[(kk * ny + jj) * nx + ii] as f64;
            let plane = |kk: usize| {
                let corners = [at(kk, j, i), at(kk, j, i1), at(kk, j1, i), at(kk, j1, i1)];
                crate::model::gridded::bilinear(a, b, corners)
            };
            (1.0 - c) * plane(k) + c * plane(k1)
        };
        [component(&g.u), component(&g.v)]
    }

    /// Whether any point of the box `x in [x0, x1]`, `y in [y0, y1]` may be on land: whether a
    /// land node lies among the nodes nearest to its points (the nearest node of each axis is
    /// monotone in the coordinate, so they are those between its corners'). False only where
    /// the box is surely clear; true for a box that is not finite.
    pub(super) fn land_within(&self, x: [f64; 2], y: [f64; 2]) -> bool {
        if !(x.iter().chain(&y).all(|v| v.is_finite())) {
            return true;
        }
        let (nx, ny) = (self.x.values.len(), self.y.values.len());
        let [i0, i1] = x.map(|v| Axis::nearest(self.x.locate(v), nx));
        let [j0, j1] = y.map(|v| Axis::nearest(self.y.locate(v), ny));
        let at = |i: usize, j: usize| self.land_before[j * (nx + 1) + i];
        at(i1 + 1, j1 + 1) + at(i0, j0) != at(i0, j1 + 1) + at(i1 + 1, j0)
    }

    /// The time cells `(k, c)` of the `steps` steps of `dt` from `time`: the forecast's time
    /// node before `t_k = time + k dt` and the weight of the one after.
    pub(super) fn time_cells(&self, time: f64, steps: usize, dt: f64) -> Vec<Cell> {
        (0..steps)
            .map(|k| self.t.locate(time + k as f64 * dt))
            .collect()
    }

    /// Whether the segment `from -> to`, `from` in the water, reaches land
    /// ([`LandMap::reached_from`]), and where the end's cell is when its one sample is `to`
    /// itself.
    #[inline(always)]
    fn reaches_land(&self, from: [f64; 2], to: [f64; 2]) -> (bool, Option<(Cell, Cell)>) {
        let (dx, dy) = (to[0] - from[0], to[1] - from[1]);
        if dx * dx + dy * dy > self.spacing * self.spacing {
            return (self.land.reached_from(from, to), None);
        }
        let p = [from[0] + 1.0 * dx, from[1] + 1.0 * dy];
        let (cx, cy) = (self.x.locate(p[0]), self.y.locate(p[1]));
        let nx = self.x.values.len();
        let on_land =
            self.land.land[Axis::nearest(cy, self.y.values.len()) * nx + Axis::nearest(cx, nx)];
        (on_land, (p == to).then_some((cx, cy)))
    }
}

impl ObstacleGuard {
    /// [`ObstacleGuard::held_path`] on a [`GridKernel`].
    pub(super) fn held_on_grid(
        &self,
        kernel: &GridKernel,
        state: &State,
        times: StepTimes<'_>,
        b: &State,
        drift: f64,
        mut stop: impl FnMut(usize, &State) -> bool,
    ) -> Held {
        let mut s = *state;
        let mut cell = (kernel.x.locate(s[0]), kernel.y.locate(s[1]));
        for k in 0..self.steps {
            if stop(k, &s) {
                return Held::Stopped;
            }
            let at = match times {
                StepTimes::Located(cells) => cells[k],
                StepTimes::From(time) => kernel.t.locate(time + k as f64 * self.dt),
            };
            let w = kernel.velocity(cell.0, cell.1, at);
            let f = [w[0], w[1], 0.0, 0.0];
            let mut next = [
                s[0] + self.dt * (f[0] + b[0]),
                s[1] + self.dt * (f[1] + b[1]),
                s[2] + self.dt * (f[2] + b[2]),
                s[3] + self.dt * (f[3] + b[3]),
            ];
            if drift > 0.0 {
                let p = [next[0], next[1]];
                let (sd, g) = (kernel.land).signed_distance_in(
                    p,
                    kernel.x.land_cell(p[0]),
                    kernel.y.land_cell(p[1]),
                );
                let g = if sd < f64::INFINITY { g } else { [0.0, 0.0] };
                next[0] -= drift * self.dt * g[0];
                next[1] -= drift * self.dt * g[1];
            }
            let to = [next[0], next[1]];
            let (blocked, at) = kernel.reaches_land([s[0], s[1]], to);
            if blocked {
                return Held::Blocked;
            }
            cell = at.unwrap_or_else(|| (kernel.x.locate(to[0]), kernel.y.locate(to[1])));
            s = next;
        }
        Held::Clear(s)
    }
}

/// The summed-area table of a mask of `nx` by `ny` nodes (row `j` at `j * nx`): at `j * (nx +
/// 1) + i`, the number of set nodes `(i', j')` with `i' < i` and `j' < j`.
fn summed_area(mask: &[bool], nx: usize, ny: usize) -> Vec<u32> {
    let mut table = vec![0u32; (nx + 1) * (ny + 1)];
    for j in 0..ny {
        let mut row = 0;
        for i in 0..nx {
            row += u32::from(mask[j * nx + i]);
            table[(j + 1) * (nx + 1) + i + 1] = table[j * (nx + 1) + i + 1] + row;
        }
    }
    table
}

#[cfg(test)]
mod tests;
