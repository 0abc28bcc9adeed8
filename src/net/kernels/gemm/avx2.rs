//! The AVX2 register tiles of [`super::sum`] in f32: `C` cut into tiles of up to [`MR`] rows x
//! 16 columns (two ymm vectors of 8 lanes a row, `2 MR` accumulators); for each inner index `p`
//! the tile's row of `B` is loaded once and every row `i` adds `A[i, p] * B[p, j0..]` with one
//! broadcast and fused multiply-adds. The last column block of a row is masked (loads and
//! stores outside the mask do not touch memory). Each entry is `init`, then one fused
//! multiply-add per term and inner index in order: the same operations as the AVX-512 tiles,
//! so both give the same bits.

use super::{Init, Sum, Term};
use std::arch::x86_64::*;

/// Rows per tile.
const MR: usize = 6;
/// ymm vectors (8 columns each) per tile.
const NV: usize = 2;

/// Lane masks of the `nv` vectors covering `cols` (1 to 16) columns: lane `l` of vector `v` is
/// on (all bits set) when `8 v + l < cols`.
fn masks(cols: usize) -> (usize, [[i32; 8]; NV]) {
    let nv = cols.div_ceil(8);
    let mut mask = [[0i32; 8]; NV];
    for (v, mv) in mask.iter_mut().enumerate() {
        for (l, ml) in mv.iter_mut().enumerate() {
            *ml = if 8 * v + l < cols { -1 } else { 0 };
        }
    }
    (nv, mask)
}

/// The sum `s` into `C` (at `c`, rows at stride `ldc`), in groups of [`MR`] rows, every
/// column block.
///
/// # Safety
/// AVX2 and FMA; `C` and the operands fit the sum.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn gemm_sum(s: Sum<'_, f32>, c: *mut f32, ldc: usize) {
    let Sum { m, n, terms, init } = s;
    let mut g = 0;
    while g < m {
        let rows = (m - g).min(MR);
        let mut j0 = 0;
        while j0 < n {
            let cols = (n - j0).min(8 * NV);
            // SAFETY: the caller's contract; the tile's columns are `j0 .. j0 + cols`.
            unsafe {
                let at = At {
                    i0: g,
                    j0,
                    c: c.add(g * ldc + j0),
                    ldc,
                };
                if cols == 8 * NV {
                    dispatch::<false>(rows, NV, terms, at, [[-1; 8]; NV], init);
                } else {
                    let (nv, mask) = masks(cols);
                    dispatch::<true>(rows, nv, terms, at, mask, init);
                }
            }
            j0 += cols;
        }
        g += rows;
    }
}

/// Where a tile lies: rows from `i0`, columns from `j0`, `c` pointing at `C[i0, j0]`, rows of
/// `C` at stride `ldc`.
#[derive(Clone, Copy)]
struct At {
    i0: usize,
    j0: usize,
    c: *mut f32,
    ldc: usize,
}

/// One tile of `rows` (at most [`MR`]) rows and `nv` (1 or 2) vectors.
///
/// # Safety
/// AVX2 and FMA; the tile (its unmasked lanes) lies inside every operand.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn dispatch<const MASKED: bool>(
    rows: usize,
    nv: usize,
    terms: &[Term<'_, f32>],
    at: At,
    mask: [[i32; 8]; NV],
    init: Init<'_, f32>,
) {
    macro_rules! go {
        ($r:literal, $v:literal) => {
            tile::<$r, $v, MASKED>(terms, at, mask, init)
        };
    }
    // SAFETY: the caller's contract.
    unsafe {
        match (rows, nv) {
            (6, 2) => go!(6, 2),
            (6, _) => go!(6, 1),
            (5, 2) => go!(5, 2),
            (5, _) => go!(5, 1),
            (4, 2) => go!(4, 2),
            (4, _) => go!(4, 1),
            (3, 2) => go!(3, 2),
            (3, _) => go!(3, 1),
            (2, 2) => go!(2, 2),
            (2, _) => go!(2, 1),
            (_, 2) => go!(1, 2),
            _ => go!(1, 1),
        }
    }
}

/// One tile of `R` rows and `V` vectors at `at`:
/// `C[i, j] = init + sum_t sum_p A_t[i, p] B_t[p, j]`, with masked loads and stores when
/// `MASKED` (vector `v` limited to the lanes of `mask[v]`).
///
/// # Safety
/// AVX2 and FMA; every unmasked access lies inside its operand.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn tile<const R: usize, const V: usize, const MASKED: bool>(
    terms: &[Term<'_, f32>],
    at: At,
    mask: [[i32; 8]; NV],
    init: Init<'_, f32>,
) {
    let At { i0, j0, c, ldc } = at;
    // SAFETY: the caller guarantees every unmasked access is in bounds.
    unsafe {
        let mut m = [_mm256_setzero_si256(); V];
        for v in 0..V {
            m[v] = _mm256_loadu_si256(mask[v].as_ptr().cast());
        }
        // Macros, not closures: the loads and stores must be compiled with this function's
        // features.
        macro_rules! load {
            ($p:expr, $v:expr) => {
                if MASKED {
                    _mm256_maskload_ps($p, m[$v])
                } else {
                    _mm256_loadu_ps($p)
                }
            };
        }
        macro_rules! store {
            ($p:expr, $v:expr, $x:expr) => {
                if MASKED {
                    _mm256_maskstore_ps($p, m[$v], $x)
                } else {
                    _mm256_storeu_ps($p, $x)
                }
            };
        }
        tile_sum!(
            R, V, 8, _mm256_setzero_ps, _mm256_set1_ps, _mm256_fmadd_ps, load, store;
            terms, i0, j0, c, ldc, init
        )
    }
}
