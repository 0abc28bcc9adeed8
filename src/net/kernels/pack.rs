//! The weight re-layouts of the evaluators, from the flat parameter vector
//! ([`super::super::Layout`]): tensors side by side (the three gates of a layer as one matrix)
//! and stacked transposes (for reverse passes and feature-major products).

use std::ops::Range;

/// The row-major `_ x cols` tensors starting at `offsets` in `p`, side by side: for each row `r`
/// in `rows`, the output row `[M_0[r] | M_1[r] | ...]` (`offsets.len() cols` values). With
/// `rows = 0..1`, the vectors at `offsets` one after the other (biases).
pub fn side_by_side<T: Copy>(
    p: &[T],
    offsets: &[usize],
    cols: usize,
    rows: Range<usize>,
) -> Vec<T> {
    rows.flat_map(|r| {
        offsets
            .iter()
            .flat_map(move |&o| &p[o + r * cols..o + (r + 1) * cols])
    })
    .copied()
    .collect()
}

/// The transposes of the row-major `rows x cols` tensors starting at `offsets` in `p`, stacked:
/// output row `k cols + j` is column `j` of tensor `k` (`rows` values), so the result is
/// `(offsets.len() cols) x rows`.
pub fn stacked_transposes<T: Copy>(p: &[T], offsets: &[usize], rows: usize, cols: usize) -> Vec<T> {
    offsets
        .iter()
        .flat_map(|&o| (0..cols).flat_map(move |j| (0..rows).map(move |i| p[o + i * cols + j])))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two 2 x 3 tensors at offsets 1 and 7 of a vector 0, 1, 2, ...: worked out by hand.
    #[test]
    fn layouts_by_hand() {
        let p: Vec<u32> = (0..13).collect();
        // M_0 = [[1, 2, 3], [4, 5, 6]], M_1 = [[7, 8, 9], [10, 11, 12]].
        assert_eq!(
            side_by_side(&p, &[1, 7], 3, 0..2),
            [1, 2, 3, 7, 8, 9, 4, 5, 6, 10, 11, 12]
        );
        assert_eq!(side_by_side(&p, &[1, 7], 3, 1..2), [4, 5, 6, 10, 11, 12]);
        assert_eq!(
            stacked_transposes(&p, &[1, 7], 2, 3),
            [1, 4, 2, 5, 3, 6, 7, 10, 8, 11, 9, 12]
        );
    }
}
