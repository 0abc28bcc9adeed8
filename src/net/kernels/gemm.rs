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
//! Elsewhere (f64, other processors) `C` is initialised and each term is one `matrixmultiply`
//! product ([`Real::GEMM`]).

use super::cpu::{Isa, isa};
use crate::net::Real;

/// Which f32 product runs on this processor: `"avx512"` (the register tiles) or
/// `"matrixmultiply"`.
pub fn kernel_name() -> &'static str {
    if isa() == Isa::Avx512 {
        "avx512"
    } else {
        "matrixmultiply"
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

/// Panics unless `c` (row stride `ldc`), every term and the bias fit an `m x n` sum.
fn check<T>(m: usize, n: usize, terms: &[Term<'_, T>], c: &[T], ldc: usize, init: Init<'_, T>) {
    assert!(ldc >= n && (m == 0 || c.len() >= (m - 1) * ldc + n));
    for t in terms {
        t.check(m, n);
    }
    match init {
        Init::ColumnBias(b) => assert!(b.len() >= n),
        Init::RowBias(b) => assert!(b.len() >= m),
        Init::Zero | Init::Keep => {}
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
    check(m, n, terms, c, ldc, init);
    #[cfg(target_arch = "x86_64")]
    if std::any::TypeId::of::<T>() == std::any::TypeId::of::<f32>() && isa() == Isa::Avx512 {
        // SAFETY: `T` is `f32` (the same type, so the same layout); AVX-512 was detected;
        // every access of the views was bounded by `check`.
        unsafe {
            let terms = &*(terms as *const [Term<'_, T>] as *const [Term<'_, f32>]);
            let init: Init<'_, f32> = std::mem::transmute_copy(&init);
            x86::gemm_sum(m, n, terms, c.as_mut_ptr().cast(), ldc, init);
        }
        return;
    }
    // SAFETY: every access of the views was bounded by `check`.
    unsafe { sum_by_products(m, n, terms, c.as_mut_ptr(), ldc, init) }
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
    check(m, n, terms, c, n, init);
    let tiles = cfg!(target_arch = "x86_64") && TILES && isa() == Isa::Avx512;
    if !tiles {
        // SAFETY: bounded by `check`.
        unsafe { sum_by_products(m, n, terms, c.as_mut_ptr(), n, init) };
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
                unsafe { x86::row_group(rows, n, terms, i0, c.as_mut_ptr(), n, init) };
            }
        }
        epilogue(i0, &mut c[i0 * n..(i0 + rows) * n]);
        i0 += rows;
    }
}

/// `C = init + sum_t A_t B_t` as an initialisation of `C` followed by one accumulating
/// product per term ([`Real::GEMM`]): the path of f64 and of processors without AVX-512.
///
/// # Safety
/// `c` (rows at stride `ldc`), every term and the bias must fit the `m x n` sum ([`check`]).
pub unsafe fn sum_by_products<T: Real>(
    m: usize,
    n: usize,
    terms: &[Term<'_, T>],
    c: *mut T,
    ldc: usize,
    init: Init<'_, T>,
) {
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

/// The AVX-512 register tiles.
#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::*;

    /// Rows per tile of [`gemm_sum`].
    const MR: usize = 6;
    /// zmm vectors (16 columns each) per tile.
    const NV: usize = 4;

    use super::{Init, Term};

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

    /// `C = init + sum_t A_t B_t`, in groups of [`MR`] rows.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn gemm_sum(
        m: usize,
        n: usize,
        terms: &[Term<'_, f32>],
        c: *mut f32,
        ldc: usize,
        init: Init<'_, f32>,
    ) {
        let mut i0 = 0;
        while i0 < m {
            let rows = (m - i0).min(MR);
            // SAFETY: the rows lie inside every A, B and C by the caller's contract.
            unsafe { row_group(rows, n, terms, i0, c, ldc, init) };
            i0 += rows;
        }
    }

    /// Rows `i0 .. i0 + rows` (`rows` at most 6) of `C = init + sum_t A_t B_t`, every column
    /// block.
    ///
    /// # Safety
    /// AVX-512F; the rows lie inside every operand.
    #[inline]
    #[target_feature(enable = "avx512f")]
    #[allow(clippy::too_many_arguments)]
    pub(super) unsafe fn row_group(
        rows: usize,
        n: usize,
        terms: &[Term<'_, f32>],
        i0: usize,
        c: *mut f32,
        ldc: usize,
        init: Init<'_, f32>,
    ) {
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
        // SAFETY: the caller guarantees every unmasked access is in bounds.
        unsafe {
            let mut s = [[_mm512_setzero_ps(); V]; R];
            match init {
                Init::Zero => {}
                Init::Keep => {
                    for (r, sr) in s.iter_mut().enumerate() {
                        let cr = c.add(r * ldc);
                        for v in 0..V {
                            sr[v] = _mm512_maskz_loadu_ps(mask[v], cr.add(16 * v));
                        }
                    }
                }
                Init::ColumnBias(b) => {
                    for v in 0..V {
                        let bv = _mm512_maskz_loadu_ps(mask[v], b.as_ptr().add(j0 + 16 * v));
                        for sr in s.iter_mut() {
                            sr[v] = bv;
                        }
                    }
                }
                Init::RowBias(b) => {
                    for (r, sr) in s.iter_mut().enumerate() {
                        let bv = _mm512_set1_ps(*b.get_unchecked(i0 + r));
                        for v in sr.iter_mut() {
                            *v = bv;
                        }
                    }
                }
            }
            for t in terms {
                let mut ap = t.a.as_ptr().add(i0 * t.rsa);
                let mut bp = t.b.as_ptr().add(j0);
                for _ in 0..t.k {
                    let mut bv = [_mm512_setzero_ps(); V];
                    for v in 0..V {
                        bv[v] = _mm512_maskz_loadu_ps(mask[v], bp.add(16 * v));
                    }
                    for (r, sr) in s.iter_mut().enumerate() {
                        let x = _mm512_set1_ps(*ap.add(r * t.rsa));
                        for v in 0..V {
                            sr[v] = _mm512_fmadd_ps(x, bv[v], sr[v]);
                        }
                    }
                    ap = ap.add(t.csa);
                    bp = bp.add(t.ldb);
                }
            }
            for (r, sr) in s.iter().enumerate() {
                let cr = c.add(r * ldc);
                for v in 0..V {
                    _mm512_mask_storeu_ps(cr.add(16 * v), mask[v], sr[v]);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// `init + sum_t A_t B_t` by a naive loop in f64 on the same strided views.
    fn naive(
        m: usize,
        n: usize,
        terms: &[Term<'_, f32>],
        c0: &[f32],
        ldc: usize,
        init: Init<'_, f32>,
    ) -> Vec<f64> {
        let mut want = vec![0.0f64; m * n];
        for i in 0..m {
            for j in 0..n {
                let mut v = match init {
                    Init::Zero => 0.0,
                    Init::Keep => c0[i * ldc + j] as f64,
                    Init::ColumnBias(b) => b[j] as f64,
                    Init::RowBias(b) => b[i] as f64,
                };
                for t in terms {
                    for p in 0..t.k {
                        v += t.a[i * t.rsa + p * t.csa] as f64 * t.b[p * t.ldb + j] as f64;
                    }
                }
                want[i * n + j] = v;
            }
        }
        want
    }

    /// Every shape class of the engine and of the batched query (and the tile remainders)
    /// against the naive sum: `A` plain and transposed, one to four terms, every start, `C`
    /// rows with padding that must stay untouched; through [`sum`] (6-row tiles), through
    /// [`sum_rows`] (5-row groups, with and without the tiles, the epilogue seeing each group
    /// once, in order) and through the portable [`sum_by_products`] on every machine.
    #[test]
    fn sums_of_products_match_the_naive_sums() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let shapes: &[(usize, usize, &[usize])] = &[
            (128, 50, &[50]),
            (128, 50, &[5, 50]),
            (128, 50, &[50, 50, 50]),
            (128, 5, &[50, 50, 50, 50]),
            (50, 50, &[128]),
            (5, 50, &[128]),
            (128, 150, &[50]),
            (128, 1, &[50]),
            (150, 64, &[4, 50]),
            (2, 64, &[150, 50]),
            (7, 17, &[3]),
            (1, 1, &[1]),
            (3, 4, &[0]),
            (61, 65, &[9]),
            (13, 70, &[3, 0, 17]),
        ];
        for &(m, n, ks) in shapes {
            for a_t in [false, true] {
                for start in 0..4 {
                    let mats: Vec<(Vec<f32>, Vec<f32>)> = ks
                        .iter()
                        .map(|&k| {
                            (
                                (0..m * k).map(|_| rng.gen_range(-1.0..1.0)).collect(),
                                (0..k * n).map(|_| rng.gen_range(-1.0..1.0)).collect(),
                            )
                        })
                        .collect();
                    let terms: Vec<Term<'_, f32>> = mats
                        .iter()
                        .zip(ks)
                        .map(|((a, b), &k)| {
                            if a_t {
                                Term::transposed(a, m, k, b, n)
                            } else {
                                Term::new(a, k, k, b, n)
                            }
                        })
                        .collect();
                    let bias: Vec<f32> = (0..m.max(n)).map(|_| rng.gen_range(-1.0..1.0)).collect();
                    let init = match start {
                        0 => Init::Zero,
                        1 => Init::Keep,
                        2 => Init::ColumnBias(&bias[..n]),
                        _ => Init::RowBias(&bias[..m]),
                    };
                    let ldc = n + 3;
                    let c0: Vec<f32> = (0..m * ldc).map(|_| rng.gen_range(-1.0..1.0)).collect();
                    let want = naive(m, n, &terms, &c0, ldc, init);
                    let ktot: usize = ks.iter().sum();
                    let close = |name: &str, got: &[f32], ld: usize| {
                        for i in 0..m {
                            for j in 0..ld {
                                let g = got[i * ld + j];
                                if j >= n {
                                    assert_eq!(g, c0[i * ld + j], "{name}: padding touched");
                                } else {
                                    let w = want[i * n + j];
                                    assert!(
                                        (g as f64 - w).abs() <= 1e-5 * (1.0 + ktot as f64),
                                        "{name} {m}x{n} {ks:?} a_t {a_t} start {start} ({i}, {j}): {g} vs {w} [{}]",
                                        kernel_name()
                                    );
                                }
                            }
                        }
                    };
                    let mut got = c0.clone();
                    sum(m, n, &terms, &mut got, ldc, init);
                    close("sum", &got, ldc);
                    let mut fallback = c0.clone();
                    // SAFETY: the buffers hold exactly the views described.
                    unsafe { sum_by_products(m, n, &terms, fallback.as_mut_ptr(), ldc, init) };
                    close("portable", &fallback, ldc);
                    // Rows of `C` contiguous for the row-group driver.
                    let packed: Vec<f32> = (0..m)
                        .flat_map(|i| c0[i * ldc..i * ldc + n].to_vec())
                        .collect();
                    for tiles in [false, true] {
                        let mut got = packed.clone();
                        let mut seen = Vec::new();
                        let check_group = |i0: usize, rows: &mut [f32]| {
                            seen.push((i0, rows.len() / n.max(1)));
                            for (r, row) in rows.chunks(n).enumerate() {
                                for (j, g) in row.iter().enumerate() {
                                    let w = want[(i0 + r) * n + j];
                                    assert!((*g as f64 - w).abs() <= 1e-5 * (1.0 + ktot as f64));
                                }
                            }
                        };
                        if tiles {
                            sum_rows::<true, 5>(m, n, &terms, &mut got, init, check_group);
                        } else {
                            sum_rows::<false, 5>(m, n, &terms, &mut got, init, check_group);
                        }
                        let groups: Vec<(usize, usize)> =
                            (0..m).step_by(5).map(|i0| (i0, (m - i0).min(5))).collect();
                        if n > 0 {
                            assert_eq!(seen, groups, "each group once, in order");
                        }
                    }
                }
            }
        }
    }

    #[test]
    #[should_panic(expected = "does not fit")]
    fn a_term_too_short_for_the_shape_is_refused() {
        // A 2 x 5 A needs 10 values (row stride 5).
        let (a, b) = (vec![0.0f32; 9], vec![0.0f32; 10]);
        let mut c = vec![0.0f32; 4];
        sum(2, 2, &[Term::new(&a, 5, 5, &b, 2)], &mut c, 2, Init::Zero);
    }
}
