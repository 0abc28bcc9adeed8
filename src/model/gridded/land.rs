//! Land of a forecast grid as an obstacle: the region of the plane whose nearest grid node is
//! masked (the union of the land nodes' cells, `[x_i - h/2, x_i + h/2] x [y_j - k/2, y_j + k/2]`
//! on a uniform grid), with a signed distance for the HJB penalty.
//!
//! The signed distance at the nodes is the exact Euclidean distance from a water node to the
//! nearest land node, less half the cell size (from a land node to the nearest water node,
//! negated, plus half the cell size), by the two-pass squared distance transform of
//! Felzenszwalb and Huttenlocher (lower envelope of parabolas along rows, then columns, at the
//! nodes' own coordinates); between nodes it is bilinear, so that `sd = 0` lies midway between
//! a land node and a water node, on the cells' common edge.

use super::GriddedCurrent;
use serde::Serialize;

/// The land of a forecast grid: its nodes, mask and signed distance (m) at the nodes.
#[derive(Debug, Clone, PartialEq)]
pub struct LandMap {
    /// Node x coordinates (m), increasing.
    pub x: Vec<f64>,
    /// Node y coordinates (m), increasing.
    pub y: Vec<f64>,
    /// Land at `j * nx + i`.
    pub land: Vec<bool>,
    /// Signed distance at the nodes (negative on land), same layout.
    pub sd: Vec<f64>,
    /// The forecast data's checksum (names the map in messages and serialised problems).
    pub checksum: String,
}

/// What a problem's serialisation says of a land map: where it came from and its size.
#[derive(Serialize)]
struct LandSummary<'a> {
    checksum: &'a str,
    land_cells: usize,
    cells: usize,
}

impl Serialize for LandMap {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        LandSummary {
            checksum: &self.checksum,
            land_cells: self.land.iter().filter(|&&l| l).count(),
            cells: self.land.len(),
        }
        .serialize(s)
    }
}

/// The squared distance transform of `f` sampled at increasing positions `p` (the lower
/// envelope of the parabolas `f(q) + (x - p_q)^2`, evaluated at every `p_i`). Entries of `f`
/// may be infinite (no source there).
fn squared_transform(p: &[f64], f: &[f64]) -> Vec<f64> {
    let n = p.len();
    let mut v = vec![0usize; n]; // parabola indices of the envelope
    let mut z = vec![0.0f64; n + 1]; // boundaries between them
    let mut k: Option<usize> = None;
    for q in 0..n {
        if !f[q].is_finite() {
            continue;
        }
        loop {
            match k {
                None => {
                    k = Some(0);
                    v[0] = q;
                    z[0] = f64::NEG_INFINITY;
                    z[1] = f64::INFINITY;
                    break;
                }
                Some(kk) => {
                    let r = v[kk];
                    // Where the parabolas of q and r meet.
                    let s = ((f[q] + p[q] * p[q]) - (f[r] + p[r] * p[r])) / (2.0 * (p[q] - p[r]));
                    if s <= z[kk] {
                        k = kk.checked_sub(1);
                        if k.is_none() {
                            // q dominates everything so far.
                            k = Some(0);
                            v[0] = q;
                            z[0] = f64::NEG_INFINITY;
                            z[1] = f64::INFINITY;
                            break;
                        }
                    } else {
                        v[kk + 1] = q;
                        z[kk + 1] = s;
                        z[kk + 2] = f64::INFINITY;
                        k = Some(kk + 1);
                        break;
                    }
                }
            }
        }
    }
    let Some(_) = k else {
        return vec![f64::INFINITY; n];
    };
    let mut out = vec![0.0; n];
    let mut j = 0;
    for i in 0..n {
        while z[j + 1] < p[i] {
            j += 1;
        }
        let r = v[j];
        out[i] = (p[i] - p[r]).powi(2) + f[r];
    }
    out
}

/// Exact Euclidean distance from every node to the nearest node where `source` holds.
fn distance_to(x: &[f64], y: &[f64], source: &[bool]) -> Vec<f64> {
    let (nx, ny) = (x.len(), y.len());
    let mut rows = vec![0.0; nx * ny];
    for j in 0..ny {
        let f: Vec<f64> = (0..nx)
            .map(|i| {
                if source[j * nx + i] {
                    0.0
                } else {
                    f64::INFINITY
                }
            })
            .collect();
        rows[j * nx..(j + 1) * nx].copy_from_slice(&squared_transform(x, &f));
    }
    let mut out = vec![0.0; nx * ny];
    for i in 0..nx {
        let f: Vec<f64> = (0..ny).map(|j| rows[j * nx + i]).collect();
        for (j, d) in squared_transform(y, &f).into_iter().enumerate() {
            out[j * nx + i] = d.sqrt();
        }
    }
    out
}

impl LandMap {
    /// The land of a forecast grid; `None` when it has no land cell.
    pub fn of(grid: &GriddedCurrent) -> Option<LandMap> {
        if !grid.land.iter().any(|&l| l) {
            return None;
        }
        let water: Vec<bool> = grid.land.iter().map(|&l| !l).collect();
        let to_land = distance_to(&grid.x, &grid.y, &grid.land);
        let to_water = distance_to(&grid.x, &grid.y, &water);
        let half = |a: &[f64]| {
            if a.len() > 1 {
                0.5 * (a[a.len() - 1] - a[0]) / (a.len() - 1) as f64
            } else {
                0.0
            }
        };
        // Half the cell, along the grid's finer direction.
        let h = half(&grid.x).min(half(&grid.y));
        let sd = grid
            .land
            .iter()
            .enumerate()
            .map(|(c, &l)| if l { h - to_water[c] } else { to_land[c] - h })
            .collect();
        Some(LandMap {
            x: grid.x.clone(),
            y: grid.y.clone(),
            land: grid.land.clone(),
            sd,
            checksum: grid.checksum.clone(),
        })
    }

    /// A bound of `|grad sd|` ([`LandMap::signed_distance_and_gradient`]) over the box `x in
    /// [x0, x1]`, `y in [y0, y1]`. Within a cell the gradient is `(g_x(b), g_y(a))`, each
    /// component affine in one weight between the node differences `(sd_{i+1} - sd_i) / h` of
    /// the cell's two edges; `|g|^2` is convex, so its largest value is at a corner of the
    /// cell. Beyond the grid a component is 1 (the other held at the edge's). The cells are
    /// those the box's points may lie in, one more on each side. Infinite (no bound) for a grid
    /// of one row or column, or where the signed distance is not finite (a map without water).
    pub fn gradient_bound(&self, x: [f64; 2], y: [f64; 2]) -> f64 {
        let (nx, ny) = (self.x.len(), self.y.len());
        if nx < 2 || ny < 2 {
            return f64::INFINITY;
        }
        // The cells whose nodes interpolation over the box may read (their lower nodes).
        let span = |a: &[f64], r: [f64; 2]| {
            let nodes = super::nodes_around(a, r);
            *nodes.start()..=(*nodes.end()).min(a.len() - 2).max(*nodes.start())
        };
        let sd = |i: usize, j: usize| self.sd[j * nx + i];
        let (mut most, mut gx, mut gy) = (0.0f64, 0.0f64, 0.0f64);
        for j in span(&self.y, y) {
            let k = self.y[j + 1] - self.y[j];
            for i in span(&self.x, x) {
                let h = self.x[i + 1] - self.x[i];
                let dx = [
                    (sd(i + 1, j) - sd(i, j)) / h,
                    (sd(i + 1, j + 1) - sd(i, j + 1)) / h,
                ];
                let dy = [
                    (sd(i, j + 1) - sd(i, j)) / k,
                    (sd(i + 1, j + 1) - sd(i + 1, j)) / k,
                ];
                if dx.iter().chain(&dy).any(|d| !d.is_finite()) {
                    return f64::INFINITY;
                }
                for a in dx {
                    for b in dy {
                        most = most.max(a.hypot(b));
                    }
                }
                gx = gx.max(dx[0].abs()).max(dx[1].abs());
                gy = gy.max(dy[0].abs()).max(dy[1].abs());
            }
        }
        let out_x = x[0] < self.x[0] || x[1] > self.x[nx - 1];
        let out_y = y[0] < self.y[0] || y[1] > self.y[ny - 1];
        match (out_x, out_y) {
            (true, true) => most.max(std::f64::consts::SQRT_2),
            (true, false) => most.max(1.0f64.hypot(gy)),
            (false, true) => most.max(gx.hypot(1.0)),
            (false, false) => most,
        }
    }

    /// Whether `p` is on land: its nearest node is a land node (the edge's beyond the grid).
    pub fn contains(&self, p: [f64; 2]) -> bool {
        use super::nearest_node;
        self.land[nearest_node(&self.y, p[1]) * self.x.len() + nearest_node(&self.x, p[0])]
    }

    /// `(sd, grad sd)` at `p`: bilinear between the nodes (held at the edge beyond the grid,
    /// growing with the distance to it outside, so that points off the grid are not on land).
    pub fn signed_distance_and_gradient(&self, p: [f64; 2]) -> (f64, [f64; 2]) {
        let cell = |a: &[f64], v: f64| -> (usize, f64, f64) {
            if a.len() == 1 {
                return (0, 0.0, 0.0);
            }
            let i = cell_index(a, 1.0 / even_step(a), v);
            let h = a[i + 1] - a[i];
            (i, ((v - a[i]) / h).clamp(0.0, 1.0), 1.0 / h)
        };
        self.signed_distance_in(p, cell(&self.x, p[0]), cell(&self.y, p[1]))
    }

    /// [`LandMap::signed_distance_and_gradient`] at `p` in the cells `(i, a, 1 / h_x)` and
    /// `(j, b, 1 / h_y)` that hold it (their first node, the weight of the second clamped to
    /// `[0, 1]`, the inverse width).
    #[inline(always)]
    pub(crate) fn signed_distance_in(
        &self,
        p: [f64; 2],
        (i, a, hx): (usize, f64, f64),
        (j, b, hy): (usize, f64, f64),
    ) -> (f64, [f64; 2]) {
        let (nx, ny) = (self.x.len(), self.y.len());
        let (i1, j1) = ((i + 1).min(nx - 1), (j + 1).min(ny - 1));
        let at = |jj: usize, ii: usize| self.sd[jj * nx + ii];
        let (s00, s10, s01, s11) = (at(j, i), at(j, i1), at(j1, i), at(j1, i1));
        let sd = super::bilinear(a, b, [s00, s10, s01, s11]);
        let gx = ((1.0 - b) * (s10 - s00) + b * (s11 - s01)) * hx;
        let gy = ((1.0 - a) * (s01 - s00) + a * (s11 - s10)) * hy;
        // Beyond the grid: the distance to it added, along its outward normal.
        let out_x = (self.x[0] - p[0]).max(p[0] - self.x[nx - 1]).max(0.0);
        let out_y = (self.y[0] - p[1]).max(p[1] - self.y[ny - 1]).max(0.0);
        let g = [
            if out_x > 0.0 {
                (p[0] - self.x[0]).signum()
            } else {
                gx
            },
            if out_y > 0.0 {
                (p[1] - self.y[0]).signum()
            } else {
                gy
            },
        ];
        (sd + out_x + out_y, g)
    }

    /// The first point of the segment `a -> b` on land, as `s` in `[0, 1]` (`Some(0)` when `a`
    /// is on land): the segment is sampled every quarter of the smallest cell, and the first
    /// sample on land is refined by bisection (40 halvings).
    pub fn first_contact(&self, a: [f64; 2], b: [f64; 2]) -> Option<f64> {
        if self.contains(a) {
            return Some(0.0);
        }
        let at = |s: f64| [a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])];
        let (mut lo, mut hi) = self.first_sample_on_land(a, b)?;
        for _ in 0..40 {
            let mid = 0.5 * (lo + hi);
            if self.contains(at(mid)) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        Some(hi)
    }

    /// Whether the segment `a -> b` from water reaches land: [`LandMap::first_contact`]'s
    /// samples after `a` (every quarter of the smallest cell), without the check of `a` itself
    /// and the bisection (a path whose previous segment ended at `a` has checked it).
    pub fn reached_from(&self, a: [f64; 2], b: [f64; 2]) -> bool {
        self.first_sample_on_land(a, b).is_some()
    }

    /// The first sample `s_k = k / n` (`k = 1..=n`, `n` segments of at most a quarter of the
    /// smallest cell) of the segment `a -> b` on land, with the sample before it: `(s_{k-1},
    /// s_k)`.
    fn first_sample_on_land(&self, a: [f64; 2], b: [f64; 2]) -> Option<(f64, f64)> {
        let step = |v: &[f64]| {
            if v.len() > 1 {
                (v[v.len() - 1] - v[0]) / (v.len() - 1) as f64
            } else {
                f64::INFINITY
            }
        };
        let h = 0.25 * step(&self.x).min(step(&self.y));
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        // One sample (the end) for a segment no longer than `h`, the common case of a step.
        let n = if dx * dx + dy * dy <= h * h {
            1
        } else {
            ((dx.hypot(dy) / h).ceil() as usize).clamp(1, 1_000_000)
        };
        let at = |s: f64| [a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])];
        let mut prev = 0.0;
        for k in 1..=n {
            let s = k as f64 / n as f64;
            if self.contains(at(s)) {
                return Some((prev, s));
            }
            prev = s;
        }
        None
    }

    /// The grid's box `[[x_lo, x_hi], [y_lo, y_hi]]`.
    pub fn bounding_box(&self) -> [[f64; 2]; 2] {
        [
            [self.x[0], self.x[self.x.len() - 1]],
            [self.y[0], self.y[self.y.len() - 1]],
        ]
    }
}

/// The even spacing `(a_last - a_0) / (n - 1)` of an axis of at least two nodes (its inverse
/// is [`cell_index`]'s guess).
pub(crate) fn even_step(a: &[f64]) -> f64 {
    (a[a.len() - 1] - a[0]) / (a.len() - 1) as f64
}

/// The index `i` of the cell `[a[i], a[i + 1]]` of the increasing axis `a` (at least two
/// nodes, spaced `1 / inverse_step` if even) holding `v`, as `a.partition_point(|q| q <= v).clamp(1, n - 1) - 1` gives it (the
/// first or last cell beyond the ends): guessed by division on an even axis and checked, else
/// found by bisection.
#[inline(always)]
pub(crate) fn cell_index(a: &[f64], inverse_step: f64, v: f64) -> usize {
    let n = a.len();
    let guess = ((v - a[0]) * inverse_step).max(0.0);
    if guess.is_finite() {
        let i = (guess as usize).min(n - 2);
        if (i == 0 || a[i] <= v) && (i == n - 2 || v < a[i + 1]) {
            return i;
        }
    }
    a.partition_point(|&q| q <= v).clamp(1, n - 1) - 1
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 7 x 5 grid of 100 m cells with land on the nodes x >= 400 m: the boundary is the
    /// line x = 350 m (midway between the nodes at 300 and 400 m), so sd = x - 350 along a
    /// row, exactly at the nodes and (bilinear) between them.
    fn coast() -> LandMap {
        let x: Vec<f64> = (0..7).map(|i| 100.0 * i as f64).collect();
        let y: Vec<f64> = (0..5).map(|j| 100.0 * j as f64).collect();
        let land: Vec<bool> = (0..35).map(|c| x[c % 7] >= 400.0).collect();
        let grid = GriddedCurrent {
            u: vec![0.0; 35],
            v: vec![0.0; 35],
            times: vec![0.0],
            land,
            projection: super::super::Projection::Projected { unit: 1.0 },
            mapping: Err("a test grid".into()),
            variables: ["u".into(), "v".into()],
            depth_index: None,
            checksum: "test".into(),
            x,
            y,
        };
        LandMap::of(&grid).unwrap()
    }

    #[test]
    fn signed_distance_of_a_straight_coast() {
        let m = coast();
        for x in [0.0, 120.0, 300.0, 349.0, 351.0, 420.0, 600.0] {
            let (sd, g) = m.signed_distance_and_gradient([x, 230.0]);
            assert!((sd - (350.0 - x)).abs() < 1e-9, "x {x}: {sd}");
            assert!((g[0] + 1.0).abs() < 1e-12 && g[1].abs() < 1e-12, "{g:?}");
            assert_eq!(m.contains([x, 230.0]), x > 350.0, "{x}");
        }
        // Off the grid to the west: farther from land, not on it.
        let (sd, _) = m.signed_distance_and_gradient([-50.0, 200.0]);
        assert!((sd - 400.0).abs() < 1e-9, "{sd}");
    }

    /// Against brute force on a random mask: the node distances are the exact ones.
    #[test]
    fn distance_transform_is_exact_on_a_random_mask() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let x: Vec<f64> = (0..23)
            .map(|i| 50.0 * i as f64 + rng.gen_range(0.0..10.0))
            .collect();
        let y: Vec<f64> = (0..17).map(|j| 70.0 * j as f64).collect();
        let source: Vec<bool> = (0..23 * 17).map(|_| rng.gen_bool(0.08)).collect();
        let d = distance_to(&x, &y, &source);
        for c in 0..23 * 17 {
            let (i, j) = (c % 23, c / 23);
            let want = (0..23 * 17)
                .filter(|&q| source[q])
                .map(|q| (x[q % 23] - x[i]).hypot(y[q / 23] - y[j]))
                .fold(f64::INFINITY, f64::min);
            assert!((d[c] - want).abs() < 1e-9, "node {c}: {} vs {want}", d[c]);
        }
    }

    #[test]
    fn segments_that_cross_touch_and_miss_the_coast() {
        let m = coast();
        // Crosses x = 350 at s = (350 - 100) / 400 = 0.625.
        let s = m.first_contact([100.0, 200.0], [500.0, 200.0]).unwrap();
        assert!((s - 0.625).abs() < 1e-9, "{s}");
        assert_eq!(m.first_contact([100.0, 200.0], [340.0, 260.0]), None);
        assert_eq!(m.first_contact([400.0, 200.0], [0.0, 200.0]), Some(0.0));
        // The gradient of sd against central differences inside a cell.
        let p = [237.0, 141.0];
        let (_, g) = m.signed_distance_and_gradient(p);
        let h = 1e-3;
        let fd = (m.signed_distance_and_gradient([p[0] + h, p[1]]).0
            - m.signed_distance_and_gradient([p[0] - h, p[1]]).0)
            / (2.0 * h);
        assert!((fd - g[0]).abs() < 1e-9, "{fd} {}", g[0]);
        // From water: reached where the contact is after the start, never for a miss.
        assert!(m.reached_from([100.0, 200.0], [500.0, 200.0]));
        assert!(!m.reached_from([100.0, 200.0], [340.0, 260.0]));
    }

    /// The cell by division is bisection's, on even and uneven axes: at the nodes (the cell
    /// that starts there), between them, beyond both ends, at the infinities and at NaN.
    #[test]
    fn the_cell_by_division_is_the_cell_by_bisection() {
        let even: Vec<f64> = (0..9).map(|i| -2.824e6 + 800.0 * i as f64).collect();
        let uneven = vec![0.0, 1.0, 1.5, 4.0, 4.1, 9.0];
        let two = vec![3.0, 5.0];
        for a in [&even, &uneven, &two] {
            let (lo, hi) = (a[0], a[a.len() - 1]);
            let mut probes: Vec<f64> = a.clone();
            probes.extend((0..=400).map(|k| lo - 2.0 + (hi - lo + 4.0) * k as f64 / 400.0));
            probes.extend(a.iter().map(|v| v + 1e-9 * v.abs().max(1.0)));
            probes.extend(a.iter().map(|v| v - 1e-9 * v.abs().max(1.0)));
            probes.extend([f64::INFINITY, f64::NEG_INFINITY, f64::NAN]);
            for v in probes {
                let want = a.partition_point(|&q| q <= v).clamp(1, a.len() - 1) - 1;
                assert_eq!(cell_index(a, 1.0 / even_step(a), v), want, "{v} on {a:?}");
            }
        }
    }
}
