//! Sums of matrix products, `C[m x n] = init + sum_t A_t B_t`, for every product of the
//! network's passes: the training engine's skinny shapes (a chunk of 128 points times a
//! 50 x 50 weight, 5-wide input products, 50 x 50 weight gradients summed over 128 points)
//! and the batched query's feature-major blocks (weights times 64 states).
//!
//! A product is described by [`Term`]s: `A` (`m x k`) read with any strides (so `A^T`, the
//! weight-gradient operand, costs nothing) times `B` (`k x n`) with contiguous rows. A layer's
//! pre-activation `X U + S W + b` or an adjoint `sigma_bar W + g_bar U` is one [`sum`]: one read
//! and one write of `C` instead of one per product, and no separate bias pass ([`Init`]).
//!
//! In f32 on a processor with AVX-512 ([`super::cpu::isa`]) the sum is computed without
//! packing: `C` is cut into register tiles of up to `R` rows x 64 columns (`4 R` zmm
//! accumulators); for each inner index `p` the tile's row of `B` (`B[p, j0..j0 + 64]`, the last
//! vector masked) is loaded once and every row `i` of the tile adds `A[i, p] * B[p, j0..]` with
//! one broadcast and fused multiply-adds. The training engine uses 6-row tiles ([`sum`]), the
//! batched query 5-row tiles with work on each finished group of rows ([`sum_rows`]).
//! With AVX2 and FMA (and no AVX-512) [`sum`] runs the same tiles 16 columns wide (two ymm
//! vectors a row, `avx2.rs`), adding in the same order, so the two give the same bits; the
//! batched query keeps its whole-sum path there. Elsewhere (f64, other processors) `C` is
//! initialised and each term is one `matrixmultiply` product ([`Real::GEMM`]).

use super::cpu::{Isa, isa};
use crate::net::Real;

/// Which f32 product [`sum`] runs on this processor: `"avx512"` or `"avx2"` (the register
/// tiles) or `"matrixmultiply"`.
pub fn kernel_name() -> &'static str {
    match isa() {
        Isa::Avx512 => "avx512",
        Isa::Avx2Fma => "avx2",
        Isa::Portable => "matrixmultiply",
    }
}

/// One product `A B` of a sum `C = init + sum_t A_t B_t`: `A` is `m x k` read at
/// `a[i rsa + p csa]`, `B` is `k x n` read at `b[p ldb + j]`.
#[derive(Debug, Clone, Copy)]
pub struct Term<'a, T> {
    /// `A`.
    pub a: &'a [T],
    /// Row stride of `A`.
    pub rsa: usize,
    /// Column stride of `A`.
    pub csa: usize,
    /// `B` (rows contiguous).
    pub b: &'a [T],
    /// Row stride of `B`.
    pub ldb: usize,
    /// Inner dimension.
    pub k: usize,
}

impl<'a, T> Term<'a, T> {
    /// `A` row-major with row stride `lda` (`k` columns used) times `B` with row stride `ldb`.
    pub fn new(a: &'a [T], lda: usize, k: usize, b: &'a [T], ldb: usize) -> Self {
        Term {
            a,
            rsa: lda,
            csa: 1,
            b,
            ldb,
            k,
        }
    }

    /// `A^T B` for `A` stored row-major `k x _` with row stride `lda` (the weight gradients
    /// summed over the points: `k` points, `A^T` read with strides `(1, lda)`).
    pub fn transposed(a: &'a [T], lda: usize, k: usize, b: &'a [T], ldb: usize) -> Self {
        Term {
            a,
            rsa: 1,
            csa: lda,
            b,
            ldb,
            k,
        }
    }

    /// Panics unless every element of an `m x n` product lies inside `a` and `b`.
    fn check(&self, m: usize, n: usize) {
        if m == 0 || n == 0 || self.k == 0 {
            return;
        }
        assert!(
            self.a.len() > (m - 1) * self.rsa + (self.k - 1) * self.csa
                && self.b.len() >= (self.k - 1) * self.ldb + n,
            "a product term does not fit its operands ({m} x {} x {n})",
            self.k
        );
    }
}

/// What `C` starts from in a [`sum`].
#[derive(Debug, Clone, Copy)]
pub enum Init<'a, T> {
    /// `C = sum`.
    Zero,
    /// `C += sum`.
    Keep,
    /// `C = bias + sum`, the same `n`-vector `bias` on every row.
    ColumnBias(&'a [T]),
    /// `C = bias + sum`, `bias[i]` on every column of row `i`.
    RowBias(&'a [T]),
}

/// A sum `C[m x n] = init + sum_t A_t B_t`: the shape of `C`, the terms and what `C` starts
/// from (where `C` lies is the kernels' other argument).
#[derive(Debug, Clone, Copy)]
pub struct Sum<'a, T> {
    /// Rows of `C`.
    pub m: usize,
    /// Columns of `C`.
    pub n: usize,
    /// The products `A_t B_t`.
    pub terms: &'a [Term<'a, T>],
    /// What `C` starts from.
    pub init: Init<'a, T>,
}

impl<T> Sum<'_, T> {
    /// Panics unless `c` (row stride `ldc`), every term and the bias fit the sum.
    fn check(&self, c: &[T], ldc: usize) {
        let (m, n) = (self.m, self.n);
        assert!(ldc >= n && (m == 0 || c.len() >= (m - 1) * ldc + n));
        for t in self.terms {
            t.check(m, n);
        }
        match self.init {
            Init::ColumnBias(b) => assert!(b.len() >= n),
            Init::RowBias(b) => assert!(b.len() >= m),
            Init::Zero | Init::Keep => {}
        }
    }
}

/// `C[m x n] = init + sum_t A_t B_t` in one pass over `C` (rows of `C` at stride `ldc`).
/// Panics if an operand is too short for the shapes.
pub fn sum<T: Real>(
    m: usize,
    n: usize,
    terms: &[Term<'_, T>],
    c: &mut [T],
    ldc: usize,
    init: Init<'_, T>,
) {
    let s = Sum { m, n, terms, init };
    s.check(c, ldc);
    #[cfg(target_arch = "x86_64")]
    if std::any::TypeId::of::<T>() == std::any::TypeId::of::<f32>() && isa() != Isa::Portable {
        // SAFETY: `T` is `f32` (the same type, so the same layout); the tile build's features
        // were detected; every access of the views was bounded by `Sum::check`.
        unsafe {
            let s: Sum<'_, f32> = std::mem::transmute_copy(&s);
            let c = c.as_mut_ptr().cast();
            match isa() {
                Isa::Avx512 => x86::gemm_sum(s, c, ldc),
                _ => avx2::gemm_sum(s, c, ldc),
            }
        }
        return;
    }
    // SAFETY: every access of the views was bounded by `Sum::check`.
    unsafe { sum_by_products(s, c.as_mut_ptr(), ldc) }
}

/// [`sum`] computed `R` (1 to 6) rows at a time in f32 (the register tiles when `TILES` is set and the
/// processor has AVX-512; otherwise the whole sum first), calling `epilogue(i0, rows)` on each
/// group of `R` rows (`C` rows `i0 ..`, at most `R` of them, `ldc = n`) once it is final, while
/// it is still in L1. The epilogue may read and write those rows and any memory that no term
/// reads.
#[inline(always)]
pub fn sum_rows<const TILES: bool, const R: usize>(
    m: usize,
    n: usize,
    terms: &[Term<'_, f32>],
    c: &mut [f32],
    init: Init<'_, f32>,
    mut epilogue: impl FnMut(usize, &mut [f32]),
) {
    const {
        assert!(
            R >= 1 && R <= 6,
            "row groups of 1 to 6 rows (the tiles' heights)"
        )
    };
    let s = Sum { m, n, terms, init };
    s.check(c, n);
    let tiles = cfg!(target_arch = "x86_64") && TILES && isa() == Isa::Avx512;
    if !tiles {
        // SAFETY: bounded by `Sum::check`.
        unsafe { sum_by_products(s, c.as_mut_ptr(), n) };
    }
    // One call site of the epilogue, so that it inlines into the caller's build.
    let mut i0 = 0;
    while i0 < m {
        let rows = (m - i0).min(R);
        #[cfg(target_arch = "x86_64")]
        if tiles {
            // SAFETY (both branches): AVX-512 was detected; the rows lie inside every operand
            // (`check`). Full groups of whole 64-column blocks (every group of the batched
            // query) take one tile shape, which inlines into the caller's AVX-512 build.
            if rows == R && n.is_multiple_of(64) {
                for j0 in (0..n).step_by(64) {
                    let c = unsafe { c.as_mut_ptr().add(i0 * n + j0) };
                    let at = x86::At {
                        i0,
                        j0,
                        c,
                        ldc: n,
                        mask: [u16::MAX; 4],
                    };
                    unsafe { x86::tile::<R, 4>(terms, at, init) };
                }
            } else {
                unsafe { x86::row_group(s, i0, rows, c.as_mut_ptr(), n) };
            }
        }
        epilogue(i0, &mut c[i0 * n..(i0 + rows) * n]);
        i0 += rows;
    }
}

/// The sum `s` into `C` (at `c`, rows at stride `ldc`) as an initialisation of `C` followed by
/// one accumulating product per term ([`Real::GEMM`]): the path of f64, of processors
/// without AVX2, and of [`sum_rows`] without AVX-512.
///
/// # Safety
/// `c` (rows at stride `ldc`), every term and the bias must fit the sum ([`Sum::check`]).
pub unsafe fn sum_by_products<T: Real>(s: Sum<'_, T>, c: *mut T, ldc: usize) {
    let Sum { m, n, terms, init } = s;
    // SAFETY: rows of C and the bias are in bounds by the caller's contract.
    unsafe {
        for i in 0..m {
            let row = std::slice::from_raw_parts_mut(c.add(i * ldc), n);
            match init {
                Init::Keep => {}
                Init::Zero => row.fill(T::zero()),
                Init::ColumnBias(b) => row.copy_from_slice(&b[..n]),
                Init::RowBias(b) => row.fill(b[i]),
            }
        }
        for t in terms {
            if t.k > 0 && m > 0 && n > 0 {
                let (rsa, csa, ldb) = (t.rsa as isize, t.csa as isize, t.ldb as isize);
                let (a, b, one) = (t.a.as_ptr(), t.b.as_ptr(), T::one());
                (T::GEMM)(
                    m,
                    t.k,
                    n,
                    one,
                    a,
                    rsa,
                    csa,
                    b,
                    ldb,
                    1,
                    one,
                    c,
                    ldc as isize,
                    1,
                );
            }
        }
    }
}

/// The body of a register tile of `R` rows and `V` vectors of `$lanes` f32 lanes, shared by the
/// AVX-512 and AVX2 builds (`$zero`, `$set1`, `$fma` their intrinsics; `$load!(p, v)` and
/// `$store!(p, v, x)` their loads and stores of vector `v`, masked or not): each entry of
/// `C[i0.., j0..]` (at `c`, rows at stride `ldc`) is `init`, then one fused multiply-add
/// `A_t[i, p] B_t[p, j]` per term and inner index, in order. To be expanded inside an `unsafe`
/// block of a function compiled with the vector features.
macro_rules! tile_sum {
    ($R:ident, $V:ident, $lanes:literal, $zero:ident, $set1:ident, $fma:ident, $load:ident, $store:ident;
     $terms:ident, $i0:ident, $j0:ident, $c:ident, $ldc:ident, $init:ident) => {{
        let mut s = [[$zero(); $V]; $R];
        match $init {
            Init::Zero => {}
            Init::Keep => {
                for (r, sr) in s.iter_mut().enumerate() {
                    let cr = $c.add(r * $ldc);
                    for v in 0..$V {
                        sr[v] = $load!(cr.add($lanes * v), v);
                    }
                }
            }
            Init::ColumnBias(b) => {
                for v in 0..$V {
                    let bv = $load!(b.as_ptr().add($j0 + $lanes * v), v);
                    for sr in s.iter_mut() {
                        sr[v] = bv;
                    }
                }
            }
            Init::RowBias(b) => {
                for (r, sr) in s.iter_mut().enumerate() {
                    let bv = $set1(*b.get_unchecked($i0 + r));
                    for v in sr.iter_mut() {
                        *v = bv;
                    }
                }
            }
        }
        for t in $terms {
            let mut ap = t.a.as_ptr().add($i0 * t.rsa);
            let mut bp = t.b.as_ptr().add($j0);
            for _ in 0..t.k {
                let mut bv = [$zero(); $V];
                for v in 0..$V {
                    bv[v] = $load!(bp.add($lanes * v), v);
                }
                for (r, sr) in s.iter_mut().enumerate() {
                    let x = $set1(*ap.add(r * t.rsa));
                    for v in 0..$V {
                        sr[v] = $fma(x, bv[v], sr[v]);
                    }
                }
                ap = ap.add(t.csa);
                bp = bp.add(t.ldb);
            }
        }
        for (r, sr) in s.iter().enumerate() {
            let cr = $c.add(r * $ldc);
            for v in 0..$V {
                $store!(cr.add($lanes * v), v, sr[v]);
            }
        }
    }};
}

/// The AVX-512 register tiles.
#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::*;

    /// Rows per tile of [`gemm_sum`].
    const MR: usize = 6;
    /// zmm vectors (16 columns each) per tile.
    const NV: usize = 4;

    use super::{Init, Sum, Term};

    /// The masks of the `nv` vectors covering `cols` columns.
    fn masks(cols: usize) -> (usize, [u16; NV]) {
        let nv = cols.div_ceil(16);
        let mut mask = [0u16; NV];
        for (v, mk) in mask.iter_mut().enumerate().take(nv) {
            let left = cols - 16 * v;
            *mk = if left >= 16 {
                u16::MAX
            } else {
                (1u16 << left) - 1
            };
        }
        (nv, mask)
    }

    /// Where a tile lies: rows from `i0`, columns from `j0` (vector `v` limited to the columns
    /// of `mask[v]`), `c` pointing at `C[i0, j0]`, rows of `C` at stride `ldc`.
    #[derive(Clone, Copy)]
    pub(super) struct At {
        pub(super) i0: usize,
        pub(super) j0: usize,
        pub(super) c: *mut f32,
        pub(super) ldc: usize,
        pub(super) mask: [u16; NV],
    }

    /// One tile of `rows` (at most 6) rows and `nv` vectors at `at`.
    ///
    /// # Safety
    /// AVX-512F; the tile lies inside every operand.
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn dispatch(
        rows: usize,
        nv: usize,
        terms: &[Term<'_, f32>],
        at: At,
        init: Init<'_, f32>,
    ) {
        macro_rules! go {
            ($r:literal, $v:literal) => {
                tile::<$r, $v>(terms, at, init)
            };
        }
        // SAFETY: the caller's contract.
        unsafe {
            match (rows, nv) {
                (6, 4) => go!(6, 4),
                (6, 3) => go!(6, 3),
                (6, 2) => go!(6, 2),
                (6, 1) => go!(6, 1),
                (5, 4) => go!(5, 4),
                (5, 3) => go!(5, 3),
                (5, 2) => go!(5, 2),
                (5, 1) => go!(5, 1),
                (4, 4) => go!(4, 4),
                (4, 3) => go!(4, 3),
                (4, 2) => go!(4, 2),
                (4, 1) => go!(4, 1),
                (3, 4) => go!(3, 4),
                (3, 3) => go!(3, 3),
                (3, 2) => go!(3, 2),
                (3, 1) => go!(3, 1),
                (2, 4) => go!(2, 4),
                (2, 3) => go!(2, 3),
                (2, 2) => go!(2, 2),
                (2, 1) => go!(2, 1),
                (1, 4) => go!(1, 4),
                (1, 3) => go!(1, 3),
                (1, 2) => go!(1, 2),
                _ => go!(1, 1),
            }
        }
    }

    /// The sum `s` into `C` (at `c`, rows at stride `ldc`), in groups of [`MR`] rows.
    ///
    /// # Safety
    /// AVX-512F; `C` and the operands fit the sum.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn gemm_sum(s: Sum<'_, f32>, c: *mut f32, ldc: usize) {
        let mut i0 = 0;
        while i0 < s.m {
            let rows = (s.m - i0).min(MR);
            // SAFETY: the rows lie inside every A, B and C by the caller's contract.
            unsafe { row_group(s, i0, rows, c, ldc) };
            i0 += rows;
        }
    }

    /// Rows `i0 .. i0 + rows` (`rows` at most 6) of the sum `s` into `C` (at `c`, rows at
    /// stride `ldc`), every column block.
    ///
    /// # Safety
    /// AVX-512F; the rows lie inside every operand.
    #[inline]
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn row_group(
        s: Sum<'_, f32>,
        i0: usize,
        rows: usize,
        c: *mut f32,
        ldc: usize,
    ) {
        let Sum { n, terms, init, .. } = s;
        let mut j0 = 0;
        while j0 < n {
            let cols = (n - j0).min(16 * NV);
            let (nv, mask) = masks(cols);
            // SAFETY: the caller's contract.
            unsafe {
                let c = c.add(i0 * ldc + j0);
                dispatch(
                    rows,
                    nv,
                    terms,
                    At {
                        i0,
                        j0,
                        c,
                        ldc,
                        mask,
                    },
                    init,
                )
            };
            j0 += cols;
        }
    }

    /// One tile of `R` rows and `V` vectors at `at`:
    /// `C[i, j] = init + sum_t sum_p A_t[i, p] B_t[p, j]`, the columns of vector `v` limited by
    /// `mask[v]` (loads and stores outside it do not touch memory).
    #[inline]
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn tile<const R: usize, const V: usize>(
        terms: &[Term<'_, f32>],
        at: At,
        init: Init<'_, f32>,
    ) {
        let At {
            i0,
            j0,
            c,
            ldc,
            mask,
        } = at;
        macro_rules! load {
            ($p:expr, $v:expr) => {
                _mm512_maskz_loadu_ps(mask[$v], $p)
            };
        }
        macro_rules! store {
            ($p:expr, $v:expr, $x:expr) => {
                _mm512_mask_storeu_ps($p, mask[$v], $x)
            };
        }
        // SAFETY: the caller guarantees every unmasked access is in bounds.
        unsafe {
            tile_sum!(
                R, V, 16, _mm512_setzero_ps, _mm512_set1_ps, _mm512_fmadd_ps, load, store;
                terms, i0, j0, c, ldc, init
            )
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2;

#[cfg(test)]
mod tests;
