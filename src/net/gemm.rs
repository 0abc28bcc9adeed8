//! The f32 matrix product of the training engine, for its skinny shapes (a chunk of 128 points
//! times a 50 x 50 weight, 5-wide input products, 50 x 50 weight gradients summed over 128
//! points).
//!
//! `C[m x n] = A[m x k] B[k x n]` (or `C += A B`). On a processor with AVX-512 the product is
//! computed without packing: `C` is cut into tiles of up to 6 rows x 64 columns held in 24 zmm
//! accumulators; for each `p < k` the tile's row of `B` (`B[p, j0..j0 + 64]`, contiguous, the
//! last vector masked) is loaded once and every row `i` of the tile adds
//! `A[i, p] * B[p, j0..j0 + 64]` with one broadcast and fused multiply-adds. `A` is read with any
//! strides (so `A^T`, the weight-gradient operand, costs nothing). `B` must have contiguous
//! rows: the engine transposes its weights once per step (`engine::Transposed`) rather than
//! pass `W^T` as a strided operand (copying a 50 x 50 `W^T` per product cost about as much as
//! the product itself, measured). `matrixmultiply`, by contrast,
//! packs both operands into freshly allocated buffers on every call, which at these sizes cost a
//! fifth of the step (measured with `perf`). [`sgemm_sum`] adds several products into one
//! output in one pass.
//!
//! Everything else (f64, other processors, `alpha != 1`, other `beta`, strided `B` columns or `C`) goes to
//! `matrixmultiply::sgemm`. Which path runs is decided once per process ([`kernel_name`]).

use std::sync::OnceLock;

/// Whether this processor has AVX-512F (detected once per process).
pub(crate) fn has_avx512() -> bool {
    static HAS: OnceLock<bool> = OnceLock::new();
    *HAS.get_or_init(|| {
        #[cfg(target_arch = "x86_64")]
        {
            std::arch::is_x86_feature_detected!("avx512f")
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    })
}

/// Which f32 product the engine uses on this processor: `"avx512"` (this module's tiles) or
/// `"matrixmultiply"`.
pub fn kernel_name() -> &'static str {
    if has_avx512() {
        "avx512"
    } else {
        "matrixmultiply"
    }
}

/// `C = alpha A B + beta C`, the contract of `matrixmultiply::sgemm`: `A` is `m x k` with strides
/// `(rsa, csa)`, `B` `k x n` with `(rsb, csb)`, `C` `m x n` with `(rsc, csc)`.
///
/// # Safety
/// The pointers and strides must describe valid memory; `C` must not overlap `A` or `B`.
#[allow(clippy::too_many_arguments)]
pub unsafe fn sgemm(
    m: usize,
    k: usize,
    n: usize,
    alpha: f32,
    a: *const f32,
    rsa: isize,
    csa: isize,
    b: *const f32,
    rsb: isize,
    csb: isize,
    beta: f32,
    c: *mut f32,
    rsc: isize,
    csc: isize,
) {
    #[cfg(target_arch = "x86_64")]
    if has_avx512() && alpha == 1.0 && (beta == 0.0 || beta == 1.0) && csb == 1 && csc == 1 {
        // SAFETY: AVX-512F was detected; the memory contract is the caller's.
        unsafe { x86::gemm(m, k, n, a, rsa, csa, b, rsb, c, rsc, beta == 1.0) };
        return;
    }
    // SAFETY: forwarded from the caller's contract.
    unsafe { matrixmultiply::sgemm(m, k, n, alpha, a, rsa, csa, b, rsb, csb, beta, c, rsc, csc) }
}

/// One product `A B` of a sum `C = init + sum_t A_t B_t` ([`sgemm_sum`]): `A` is `m x k` with
/// strides `(rsa, csa)`, `B` `k x n` row-major with row stride `ldb`.
#[derive(Debug, Clone, Copy)]
pub struct Term<T> {
    /// `A`.
    pub a: *const T,
    /// Row stride of `A`.
    pub rsa: isize,
    /// Column stride of `A`.
    pub csa: isize,
    /// `B` (rows contiguous).
    pub b: *const T,
    /// Row stride of `B`.
    pub ldb: isize,
    /// Inner dimension.
    pub k: usize,
}

/// What `C` starts from in [`sgemm_sum`].
#[derive(Debug, Clone, Copy)]
pub enum Init<T> {
    /// `C = sum`.
    Zero,
    /// `C += sum`.
    Keep,
    /// `C = bias + sum`, the same `n`-vector `bias` on every row.
    Bias(*const T),
}

/// `C[m x n] = init + sum_t A_t B_t` in one pass over `C` (`C` rows contiguous, stride `ldc`):
/// a layer's pre-activation `X U + S W + b` or an adjoint `sigma_bar W + g_bar U` costs one
/// read and one write of `C` instead of one per product (and no separate bias pass).
///
/// # Safety
/// Every term's pointers and strides must describe valid memory; `C` must not overlap them.
pub unsafe fn sgemm_sum(
    m: usize,
    n: usize,
    terms: &[Term<f32>],
    c: *mut f32,
    ldc: isize,
    init: Init<f32>,
) {
    #[cfg(target_arch = "x86_64")]
    if has_avx512() {
        // SAFETY: AVX-512F was detected; the memory contract is the caller's.
        unsafe { x86::gemm_sum(m, n, terms, c, ldc, init) };
        return;
    }
    // SAFETY: forwarded from the caller's contract.
    unsafe { sgemm_sum_portable(m, n, terms, c, ldc, init) }
}

/// [`sgemm_sum`] on any processor: one `matrixmultiply` product per term (the path taken
/// without AVX-512).
///
/// # Safety
/// As [`sgemm_sum`].
pub unsafe fn sgemm_sum_portable(
    m: usize,
    n: usize,
    terms: &[Term<f32>],
    c: *mut f32,
    ldc: isize,
    init: Init<f32>,
) {
    unsafe {
        sum_by_products(
            m,
            n,
            terms,
            c,
            ldc,
            init,
            |m, k, n, a, rsa, csa, b, ldb, c, ldc| {
                matrixmultiply::sgemm(m, k, n, 1.0, a, rsa, csa, b, ldb, 1, 1.0, c, ldc, 1)
            },
        )
    }
}

/// [`sgemm_sum`] as an initialisation of `C` followed by one accumulating product per term
/// (`gemm(m, k, n, a, rsa, csa, b, ldb, c, ldc)` computes `C += A B`).
///
/// # Safety
/// As [`sgemm_sum`]; `gemm` must honour the same contract.
#[allow(clippy::type_complexity)]
pub unsafe fn sum_by_products<T: Copy + num_traits::Zero>(
    m: usize,
    n: usize,
    terms: &[Term<T>],
    c: *mut T,
    ldc: isize,
    init: Init<T>,
    gemm: impl Fn(usize, usize, usize, *const T, isize, isize, *const T, isize, *mut T, isize),
) {
    // SAFETY: rows of C and the bias are in bounds by the caller's contract.
    unsafe {
        match init {
            Init::Keep => {}
            Init::Zero => {
                for i in 0..m {
                    std::slice::from_raw_parts_mut(c.offset(i as isize * ldc), n).fill(T::zero());
                }
            }
            Init::Bias(b) => {
                let b = std::slice::from_raw_parts(b, n);
                for i in 0..m {
                    std::slice::from_raw_parts_mut(c.offset(i as isize * ldc), n)
                        .copy_from_slice(b);
                }
            }
        }
        for t in terms {
            if t.k > 0 && m > 0 && n > 0 {
                gemm(m, t.k, n, t.a, t.rsa, t.csa, t.b, t.ldb, c, ldc);
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::*;

    /// Rows per tile.
    const MR: usize = 6;
    /// zmm vectors (16 columns each) per tile.
    const NV: usize = 4;

    use super::{Init, Term};

    /// `C (+)= A B` with `B` rows contiguous (row stride `ldb`) and `C` rows contiguous (`ldc`).
    #[allow(clippy::too_many_arguments)]
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn gemm(
        m: usize,
        k: usize,
        n: usize,
        a: *const f32,
        rsa: isize,
        csa: isize,
        b: *const f32,
        ldb: isize,
        c: *mut f32,
        ldc: isize,
        acc: bool,
    ) {
        let t = Term {
            a,
            rsa,
            csa,
            b,
            ldb,
            k,
        };
        let init = if acc { Init::Keep } else { Init::Zero };
        // SAFETY: the caller's contract.
        unsafe { gemm_sum(m, n, &[t], c, ldc, init) }
    }

    /// `C = init + sum_t A_t B_t`, tile by tile.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn gemm_sum(
        m: usize,
        n: usize,
        terms: &[Term<f32>],
        c: *mut f32,
        ldc: isize,
        init: Init<f32>,
    ) {
        let mut j0 = 0;
        while j0 < n {
            let cols = (n - j0).min(16 * NV);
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
            let mut i0 = 0;
            while i0 < m {
                let rows = (m - i0).min(MR);
                // SAFETY: the tile lies inside every A, B and C by the caller's contract.
                unsafe {
                    let cp = c.offset(i0 as isize * ldc).add(j0);
                    macro_rules! go {
                        ($r:literal, $v:literal) => {
                            tile::<$r, $v>(terms, i0, j0, cp, ldc, mask, init)
                        };
                    }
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
                i0 += rows;
            }
            j0 += cols;
        }
    }

    /// One tile of `R` rows (from `i0`) and `V` vectors (from column `j0`):
    /// `C[i, j] = init + sum_t sum_p A_t[i, p] B_t[p, j]`, the columns of vector `v` limited by
    /// `mask[v]` (loads and stores outside it do not touch memory). `c` points at `C[i0, j0]`.
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn tile<const R: usize, const V: usize>(
        terms: &[Term<f32>],
        i0: usize,
        j0: usize,
        c: *mut f32,
        ldc: isize,
        mask: [u16; NV],
        init: Init<f32>,
    ) {
        // SAFETY: the caller guarantees every unmasked access is in bounds.
        unsafe {
            let mut s = [[_mm512_setzero_ps(); V]; R];
            match init {
                Init::Zero => {}
                Init::Keep => {
                    for (r, sr) in s.iter_mut().enumerate() {
                        let cr = c.offset(r as isize * ldc);
                        for v in 0..V {
                            sr[v] = _mm512_maskz_loadu_ps(mask[v], cr.add(16 * v));
                        }
                    }
                }
                Init::Bias(b) => {
                    for v in 0..V {
                        let bv = _mm512_maskz_loadu_ps(mask[v], b.add(j0 + 16 * v));
                        for sr in s.iter_mut() {
                            sr[v] = bv;
                        }
                    }
                }
            }
            for t in terms {
                let mut ap = t.a.offset(i0 as isize * t.rsa);
                let mut bp = t.b.add(j0);
                for _ in 0..t.k {
                    let mut bv = [_mm512_setzero_ps(); V];
                    for v in 0..V {
                        bv[v] = _mm512_maskz_loadu_ps(mask[v], bp.add(16 * v));
                    }
                    for (r, sr) in s.iter_mut().enumerate() {
                        let x = _mm512_set1_ps(*ap.offset(r as isize * t.rsa));
                        for v in 0..V {
                            sr[v] = _mm512_fmadd_ps(x, bv[v], sr[v]);
                        }
                    }
                    ap = ap.offset(t.csa);
                    bp = bp.offset(t.ldb);
                }
            }
            for (r, sr) in s.iter().enumerate() {
                let cr = c.offset(r as isize * ldc);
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

    /// Naive triple loop in f64 on the same strided views.
    #[allow(clippy::too_many_arguments)]
    fn naive(
        m: usize,
        k: usize,
        n: usize,
        a: &[f32],
        (rsa, csa): (usize, usize),
        b: &[f32],
        (rsb, csb): (usize, usize),
        c: &mut [f32],
        ldc: usize,
        acc: bool,
    ) {
        for i in 0..m {
            for j in 0..n {
                let mut s = 0.0f64;
                for p in 0..k {
                    s += a[i * rsa + p * csa] as f64 * b[p * rsb + j * csb] as f64;
                }
                let old = if acc { c[i * ldc + j] as f64 } else { 0.0 };
                c[i * ldc + j] = (old + s) as f32;
            }
        }
    }

    /// Every shape class of the engine (and the tile remainders) against the naive product, with
    /// `A` plain and transposed, `B` plain and transposed, `C` overwritten and accumulated, and
    /// a sentinel past the end of every `C` row that must stay untouched.
    #[test]
    fn matches_the_naive_product_on_every_engine_shape() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let shapes = [
            (128, 50, 50),
            (128, 5, 50),
            (128, 50, 5),
            (50, 128, 50),
            (5, 128, 50),
            (128, 50, 150),
            (128, 50, 1),
            (7, 3, 17),
            (1, 1, 1),
            (3, 0, 4),
            (61, 9, 65),
        ];
        for &(m, k, n) in &shapes {
            for a_t in [false, true] {
                for b_t in [false, true] {
                    for acc in [false, true] {
                        let a: Vec<f32> = (0..m * k).map(|_| rng.gen_range(-1.0..1.0)).collect();
                        let b: Vec<f32> = (0..k * n).map(|_| rng.gen_range(-1.0..1.0)).collect();
                        let (rsa, csa) = if a_t { (1, m) } else { (k, 1) };
                        let (rsb, csb) = if b_t { (1, k) } else { (n, 1) };
                        let ldc = n + 3;
                        let c0: Vec<f32> = (0..m * ldc).map(|_| rng.gen_range(-1.0..1.0)).collect();
                        let mut want = c0.clone();
                        naive(m, k, n, &a, (rsa, csa), &b, (rsb, csb), &mut want, ldc, acc);
                        let mut got = c0.clone();
                        // SAFETY: the buffers hold exactly the strided views.
                        unsafe {
                            sgemm(
                                m,
                                k,
                                n,
                                1.0,
                                a.as_ptr(),
                                rsa as isize,
                                csa as isize,
                                b.as_ptr(),
                                rsb as isize,
                                csb as isize,
                                if acc { 1.0 } else { 0.0 },
                                got.as_mut_ptr(),
                                ldc as isize,
                                1,
                            )
                        };
                        for i in 0..m {
                            for j in 0..ldc {
                                let (g, w) = (got[i * ldc + j], want[i * ldc + j]);
                                if j >= n {
                                    assert_eq!(g, c0[i * ldc + j], "padding touched at ({i}, {j})");
                                } else {
                                    assert!(
                                        (g - w).abs() <= 1e-5 * (1.0 + k as f32),
                                        "{m}x{k}x{n} a_t {a_t} b_t {b_t} acc {acc} ({i}, {j}): {g} vs {w} [{}]",
                                        kernel_name()
                                    );
                                }
                            }
                        }
                    }
                }
            }
        }
    }

    /// Sums of products with each start (zero, keep, bias), on the engine's shapes: a
    /// pre-activation `X U + S W + b`, the three-gate adjoint sum, and the 5-wide input gradient.
    #[test]
    fn sums_of_products_match_the_naive_sums() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        for &(m, n, ks) in &[
            (128usize, 50usize, &[5usize, 50][..]),
            (128, 50, &[50, 50, 50][..]),
            (128, 5, &[50, 50, 50, 50][..]),
            (13, 70, &[3, 0, 17][..]),
        ] {
            for start in 0..3 {
                let mats: Vec<(Vec<f32>, Vec<f32>)> = ks
                    .iter()
                    .map(|&k| {
                        (
                            (0..m * k).map(|_| rng.gen_range(-1.0..1.0)).collect(),
                            (0..k * n).map(|_| rng.gen_range(-1.0..1.0)).collect(),
                        )
                    })
                    .collect();
                let bias: Vec<f32> = (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect();
                let c0: Vec<f32> = (0..m * n).map(|_| rng.gen_range(-1.0..1.0)).collect();
                let mut want = vec![0.0f64; m * n];
                for i in 0..m {
                    for j in 0..n {
                        let mut v = match start {
                            0 => 0.0,
                            1 => c0[i * n + j] as f64,
                            _ => bias[j] as f64,
                        };
                        for ((a, b), &k) in mats.iter().zip(ks) {
                            for p in 0..k {
                                v += a[i * k + p] as f64 * b[p * n + j] as f64;
                            }
                        }
                        want[i * n + j] = v;
                    }
                }
                let terms: Vec<Term<f32>> = mats
                    .iter()
                    .zip(ks)
                    .map(|((a, b), &k)| Term {
                        a: a.as_ptr(),
                        rsa: k as isize,
                        csa: 1,
                        b: b.as_ptr(),
                        ldb: n as isize,
                        k,
                    })
                    .collect();
                let init = match start {
                    0 => Init::Zero,
                    1 => Init::Keep,
                    _ => Init::Bias(bias.as_ptr()),
                };
                let mut got = c0.clone();
                // SAFETY: the buffers hold exactly the views described.
                unsafe { sgemm_sum(m, n, &terms, got.as_mut_ptr(), n as isize, init) };
                // The portable path (what processors without AVX-512 run), on every machine.
                let mut fallback = c0.clone();
                // SAFETY: as above.
                unsafe {
                    sgemm_sum_portable(m, n, &terms, fallback.as_mut_ptr(), n as isize, init)
                };
                let ktot: usize = ks.iter().sum();
                for (g, w) in got.iter().chain(&fallback).zip(want.iter().chain(&want)) {
                    assert!(
                        (*g as f64 - w).abs() <= 1e-5 * (1.0 + ktot as f64),
                        "{m}x{n} {ks:?} start {start}: {g} vs {w} [{}]",
                        kernel_name()
                    );
                }
            }
        }
    }
}
