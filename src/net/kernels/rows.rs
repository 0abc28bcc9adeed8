//! Row kernels of the single-point query: `y += sum_i a_i M[i, :]` over the rows of a weight
//! matrix and dot products, accumulated in f64 from weights stored in f32 or f64
//! ([`Weights`]). Inlined into each build of the query's kernel (`FMA`: fused multiply-adds;
//! `AVX512`: the f32-weight accumulation with AVX-512 intrinsics).

use super::madd;

/// A weight matrix, stored in f32 when every entry is exactly an f32 (networks trained in f32,
/// and the authors' files: half the memory traffic, the same f64 arithmetic and results).
#[derive(Debug, Clone)]
pub enum Weights {
    /// Exactly f32 values.
    F32(Vec<f32>),
    /// Any f64 values.
    F64(Vec<f64>),
}

impl Weights {
    /// `a` in f32 storage when `exact_f32` (every value is exactly an f32), else as it is.
    pub fn new(a: Vec<f64>, exact_f32: bool) -> Self {
        if exact_f32 {
            Weights::F32(a.iter().map(|v| *v as f32).collect())
        } else {
            Weights::F64(a)
        }
    }
}

/// `y += a * x` (row accumulation).
#[inline(always)]
fn axpy<W: Copy + Into<f64>, const F: bool>(a: f64, x: &[W], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi = madd::<f64, F>(a, (*xi).into(), *yi);
    }
}

/// [`rows_acc`] on either storage (f32 weights on AVX-512: [`x86::rows_f32_avx512`]).
#[inline(always)]
pub fn rows<const F: bool, const AVX512: bool>(a: &[f64], m: &Weights, y: &mut [f64]) {
    match m {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: AVX512 is only true in the kernel compiled for (and run on) AVX-512 CPUs.
        Weights::F32(m) if AVX512 => unsafe { rows_f32_avx512(a, m, y) },
        Weights::F32(m) => rows_acc::<f32, F>(a, m, y),
        Weights::F64(m) => rows_acc::<f64, F>(a, m, y),
    }
}

/// `y += sum_i a_i M[i, :]` over the rows of the row-major `M` (`a.len()` rows of `y.len()`):
/// rows are taken eight, then four at a time so that `y` is loaded and stored once per group.
#[inline(always)]
fn rows_acc<W: Copy + Into<f64>, const F: bool>(a: &[f64], m: &[W], y: &mut [f64]) {
    let c = y.len();
    let n8 = a.len() / 8 * 8;
    for i in (0..n8).step_by(8) {
        // Written out rather than `array::from_fn`, whose call the inliner may leave in place:
        // the rows' lengths must be known here for the loop below to vectorise.
        let row = |k: usize| &m[(i + k) * c..(i + k + 1) * c];
        let r: [&[W]; 8] = [
            row(0),
            row(1),
            row(2),
            row(3),
            row(4),
            row(5),
            row(6),
            row(7),
        ];
        for j in 0..c {
            let mut t = y[j];
            for k in 0..8 {
                t = madd::<f64, F>(a[i + k], r[k][j].into(), t);
            }
            y[j] = t;
        }
    }
    let n4 = n8 + (a.len() - n8) / 4 * 4;
    for i in (n8..n4).step_by(4) {
        let (a0, a1, a2, a3) = (a[i], a[i + 1], a[i + 2], a[i + 3]);
        let r0 = &m[i * c..(i + 1) * c];
        let r1 = &m[(i + 1) * c..(i + 2) * c];
        let r2 = &m[(i + 2) * c..(i + 3) * c];
        let r3 = &m[(i + 3) * c..(i + 4) * c];
        for j in 0..c {
            let t = madd::<f64, F>(a0, r0[j].into(), y[j]);
            let t = madd::<f64, F>(a1, r1[j].into(), t);
            let t = madd::<f64, F>(a2, r2[j].into(), t);
            y[j] = madd::<f64, F>(a3, r3[j].into(), t);
        }
    }
    for i in n4..a.len() {
        axpy::<W, F>(a[i], &m[i * c..(i + 1) * c], y);
    }
}

/// Row `k` (of length `c`) of `m` dotted with `y`.
#[inline(always)]
pub fn dot_row<const F: bool>(m: &Weights, k: usize, c: usize, y: &[f64]) -> f64 {
    match m {
        Weights::F32(m) => dot::<f32, F>(&m[k * c..(k + 1) * c], y),
        Weights::F64(m) => dot::<f64, F>(&m[k * c..(k + 1) * c], y),
    }
}

/// `x . y` with eight partial sums (so the loop vectorises without reassociating floats).
#[inline(always)]
pub fn dot<W: Copy + Into<f64>, const F: bool>(x: &[W], y: &[f64]) -> f64 {
    let mut acc = [0.0f64; 8];
    let n8 = x.len() / 8 * 8;
    for (xc, yc) in x[..n8].chunks_exact(8).zip(y[..n8].chunks_exact(8)) {
        for k in 0..8 {
            acc[k] = madd::<f64, F>(xc[k].into(), yc[k], acc[k]);
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (a, b) in x[n8..].iter().zip(&y[n8..]) {
        s = madd::<f64, F>((*a).into(), *b, s);
    }
    s
}

/// [`rows_acc`] for f32 weights with AVX-512 intrinsics: four blocks of eight columns in
/// four registers (independent chains) while the rows stream past, then two, then one;
/// the last `c mod 8` columns with masked loads.
///
/// # Safety
/// The CPU must have AVX-512F and VL; `m` must hold `a.len() * y.len()` values.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
#[allow(unsafe_op_in_unsafe_fn)]
unsafe fn rows_f32_avx512(a: &[f64], m: &[f32], y: &mut [f64]) {
    use std::arch::x86_64::*;
    // SAFETY (whole body): every pointer stays inside `m` (rows `0..a.len()`, columns
    // `0..c`, checked by the assert) or `y` (columns `0..c`); the masks cover the tail.
    let c = y.len();
    assert!(m.len() >= a.len() * c);
    let mut jb = 0;
    for nb in [4usize, 2, 1] {
        while jb + 8 * nb <= c {
            let mut acc = [_mm512_setzero_pd(); 4];
            for (i, ai) in a.iter().enumerate() {
                let av = _mm512_set1_pd(*ai);
                let p = m.as_ptr().add(i * c + jb);
                for (b, accb) in acc.iter_mut().enumerate().take(nb) {
                    let w = _mm512_cvtps_pd(_mm256_loadu_ps(p.add(8 * b)));
                    *accb = _mm512_fmadd_pd(av, w, *accb);
                }
            }
            for (b, accb) in acc.iter().enumerate().take(nb) {
                let yp = y.as_mut_ptr().add(jb + 8 * b);
                _mm512_storeu_pd(yp, _mm512_add_pd(_mm512_loadu_pd(yp), *accb));
            }
            jb += 8 * nb;
        }
    }
    let rem = c - jb;
    if rem > 0 {
        // The last c mod 8 columns: masked loads and stores.
        let mask: u8 = (1u16 << rem).wrapping_sub(1) as u8;
        let mut acc = _mm512_setzero_pd();
        for (i, ai) in a.iter().enumerate() {
            let p = m.as_ptr().add(i * c + jb);
            let w = _mm512_cvtps_pd(_mm256_maskz_loadu_ps(mask, p));
            acc = _mm512_fmadd_pd(_mm512_set1_pd(*ai), w, acc);
        }
        let yp = y.as_mut_ptr().add(jb);
        let old = _mm512_maskz_loadu_pd(mask, yp);
        _mm512_mask_storeu_pd(yp, mask, _mm512_add_pd(old, acc));
    }
}
