//! The depth-averaged current of a forecast's z levels: the thickness-weighted mean over a
//! range of depths `[a, b]`, for vehicles that feel the mean of the water they dive through.
//!
//! Level `k` at depth `z_k` (m, positive down, levels sorted by depth) stands for the layer from
//! halfway to the level above (the surface, 0, for the first) to halfway to the level below
//! (as far below `z_k` as its top is above, for the deepest). The mean at a cell is
//! `sum_k w_k u_k / sum_k w_k` with `w_k` the length of layer `k` inside `[a, b]`, over the
//! levels of the cell's water column (the levels from the top that hold data at every time).
//! A column whose bottom (its deepest level's layer bottom) is above `b` is shallow: an
//! obstacle ([`Shallow::Obstacle`], the vehicle would touch the seabed) or averaged over
//! `[a, bottom]` ([`Shallow::Surface`]).

use serde::{Deserialize, Serialize};

/// What a depth average does where the water is shallower than its range's bottom.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Shallow {
    /// The cell is an obstacle (the vehicle would touch the seabed).
    #[default]
    Obstacle,
    /// The mean over the water the column has: the vehicle keeps above the seabed there.
    Surface,
}

impl Shallow {
    /// Whether this is the default (left out of a saved configuration).
    pub fn is_default(&self) -> bool {
        *self == Shallow::Obstacle
    }
}

/// The layer `[top, bottom]` (m) of each level at depths `z` (sorted, positive down).
pub fn layers(z: &[f64]) -> Vec<[f64; 2]> {
    let n = z.len();
    (0..n)
        .map(|k| {
            let top = if k == 0 { 0.0 } else { 0.5 * (z[k - 1] + z[k]) };
            let bottom = if k + 1 < n {
                0.5 * (z[k] + z[k + 1])
            } else {
                z[k] + (z[k] - top).max(0.0)
            };
            [top, bottom]
        })
        .collect()
}

/// The weight of each of the first `levels` layers in `[a, b]`: the length of its overlap.
pub fn weights(layers: &[[f64; 2]], [a, b]: [f64; 2], levels: usize) -> Vec<f64> {
    layers[..levels]
        .iter()
        .map(|[t, d]| (d.min(b) - t.max(a)).max(0.0))
        .collect()
}

/// The depth mean of one cell's column: `values(k)` the velocity at level `k` (sorted order)
/// and time, `levels` the column's water levels; `None` where the range holds no water of the
/// column, or where it is shallow and `shallow` makes it an obstacle.
pub fn column_mean(
    values: impl Fn(usize) -> f64,
    layers: &[[f64; 2]],
    range: [f64; 2],
    levels: usize,
    shallow: Shallow,
) -> Option<f64> {
    if levels == 0 {
        return None;
    }
    let bottom = layers[levels - 1][1];
    let range = if bottom < range[1] {
        match shallow {
            Shallow::Obstacle => return None,
            Shallow::Surface => [range[0], bottom],
        }
    } else {
        range
    };
    let w = weights(layers, range, levels);
    let total: f64 = w.iter().sum();
    if total <= 0.0 {
        return None;
    }
    Some(
        w.iter()
            .enumerate()
            .map(|(k, w)| w * values(k))
            .sum::<f64>()
            / total,
    )
}

/// A field of one grid `(nt, ny, nx)`: `u`, `v` at `(k * ny + j) * nx + i` and the cells made
/// obstacles.
pub type Averaged = (Vec<f64>, Vec<f64>, Vec<bool>);

/// The depth mean over `range` (m) of `u`, `v` laid out `(time, level, y, x)` with levels at
/// depths `z` (m; their magnitudes, in any order): NaN where a cell has no water, and the
/// shallow cells ([`column_mean`]) flagged. `Err` names what is wrong with the range or levels.
pub fn average(
    u: &[f64],
    v: &[f64],
    (nt, ny, nx): (usize, usize, usize),
    z: &[f64],
    range: [f64; 2],
    shallow: Shallow,
) -> Result<Averaged, String> {
    let nz = z.len();
    let mut order: Vec<usize> = (0..nz).collect();
    order.sort_by(|&a, &b| z[a].abs().total_cmp(&z[b].abs()));
    let sorted: Vec<f64> = order.iter().map(|&k| z[k].abs()).collect();
    if sorted.windows(2).any(|w| w[1] <= w[0]) || sorted.iter().any(|d| !d.is_finite()) {
        return Err(format!(
            "disturbance.depth_average needs distinct finite depth levels, got {}",
            crate::error::Nums(z)
        ));
    }
    let l = layers(&sorted);
    let deepest = l[nz - 1][1];
    let [a, b] = range;
    if !(a.is_finite() && b.is_finite() && 0.0 <= a && a < b) {
        return Err(format!(
            "disturbance.depth_average is [{}, {}]: give a range [top, bottom] of depths in m with 0 <= top < bottom",
            crate::error::Num(a),
            crate::error::Num(b)
        ));
    }
    if b > deepest {
        return Err(format!(
            "disturbance.depth_average reaches {} m, below the file's deepest level ({} m, its layer ends at {} m): give a shallower bottom",
            crate::error::Num(b),
            crate::error::Num(sorted[nz - 1]),
            crate::error::Num(deepest)
        ));
    }
    let plane = ny * nx;
    let at = |f: &[f64], t: usize, k: usize, c: usize| f[(t * nz + order[k]) * plane + c];
    let (mut uo, mut vo) = (vec![f64::NAN; nt * plane], vec![f64::NAN; nt * plane]);
    let mut flagged = vec![false; plane];
    for c in 0..plane {
        let water =
            |k: usize| (0..nt).all(|t| at(u, t, k, c).is_finite() && at(v, t, k, c).is_finite());
        let levels = (0..nz).take_while(|&k| water(k)).count();
        if levels == 0 {
            continue;
        }
        for t in 0..nt {
            let mu = column_mean(|k| at(u, t, k, c), &l, range, levels, shallow);
            let mv = column_mean(|k| at(v, t, k, c), &l, range, levels, shallow);
            match (mu, mv) {
                (Some(p), Some(q)) => {
                    uo[t * plane + c] = p;
                    vo[t * plane + c] = q;
                }
                _ => flagged[c] = true,
            }
        }
    }
    Ok((uo, vo, flagged))
}

#[cfg(test)]
mod tests;
