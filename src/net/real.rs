//! Floating-point precisions the engine runs in (f32 for speed, f64 for checks), with the GEMM
//! of each (f32: [`super::gemm::sgemm`], unpacked AVX-512 tiles where the processor has them;
//! f64 and the fallback: `matrixmultiply`, which picks AVX/FMA kernels at run time).

use super::gemm::{Init, Term, sum_by_products};

/// A floating-point type usable by the network engine.
pub trait Real:
    num_traits::Float
    + Default
    + Send
    + Sync
    + std::fmt::Debug
    + std::fmt::Display
    + std::iter::Sum
    + 'static
{
    /// safetensors dtype of this precision.
    const DTYPE: safetensors::Dtype;
    /// `f32` or `f64`.
    const NAME: &'static str;

    /// `tanh` of every element, in place.
    fn tanh_inplace(a: &mut [Self]);

    /// Conversion from f64 (rounding for f32).
    fn of(v: f64) -> Self;
    /// Conversion to f64 (exact).
    fn as_f64(self) -> f64;

    /// General matrix multiply `C = alpha A B + beta C` with `A` m x k, `B` k x n, `C` m x n,
    /// given by row and column strides.
    ///
    /// # Safety
    /// The pointers and strides must describe valid, non-overlapping (for `C`) memory.
    #[allow(clippy::too_many_arguments)]
    unsafe fn gemm(
        m: usize,
        k: usize,
        n: usize,
        alpha: Self,
        a: *const Self,
        rsa: isize,
        csa: isize,
        b: *const Self,
        rsb: isize,
        csb: isize,
        beta: Self,
        c: *mut Self,
        rsc: isize,
        csc: isize,
    );

    /// `C[m x n] = init + sum_t A_t B_t` (see [`super::gemm::sgemm_sum`]); by default an
    /// initialisation and one [`Real::gemm`] per term.
    ///
    /// # Safety
    /// As [`super::gemm::sgemm_sum`].
    unsafe fn gemm_sum(
        m: usize,
        n: usize,
        terms: &[Term<Self>],
        c: *mut Self,
        ldc: isize,
        init: Init<Self>,
    ) {
        let one = Self::one();
        // SAFETY: forwarded from the caller's contract.
        unsafe {
            sum_by_products(
                m,
                n,
                terms,
                c,
                ldc,
                init,
                |m, k, n, a, rsa, csa, b, ldb, c, ldc| {
                    Self::gemm(m, k, n, one, a, rsa, csa, b, ldb, 1, one, c, ldc, 1)
                },
            )
        }
    }
}

impl Real for f32 {
    const DTYPE: safetensors::Dtype = safetensors::Dtype::F32;
    const NAME: &'static str = "f32";
    fn tanh_inplace(a: &mut [Self]) {
        tanh_f32(a)
    }
    fn of(v: f64) -> Self {
        v as f32
    }
    fn as_f64(self) -> f64 {
        self as f64
    }
    unsafe fn gemm(
        m: usize,
        k: usize,
        n: usize,
        alpha: Self,
        a: *const Self,
        rsa: isize,
        csa: isize,
        b: *const Self,
        rsb: isize,
        csb: isize,
        beta: Self,
        c: *mut Self,
        rsc: isize,
        csc: isize,
    ) {
        // SAFETY: forwarded from the caller's contract.
        unsafe { super::gemm::sgemm(m, k, n, alpha, a, rsa, csa, b, rsb, csb, beta, c, rsc, csc) }
    }
    unsafe fn gemm_sum(
        m: usize,
        n: usize,
        terms: &[Term<Self>],
        c: *mut Self,
        ldc: isize,
        init: Init<Self>,
    ) {
        // SAFETY: forwarded from the caller's contract.
        unsafe { super::gemm::sgemm_sum(m, n, terms, c, ldc, init) }
    }
}

impl Real for f64 {
    const DTYPE: safetensors::Dtype = safetensors::Dtype::F64;
    const NAME: &'static str = "f64";
    fn tanh_inplace(a: &mut [Self]) {
        for v in a {
            *v = v.tanh();
        }
    }
    fn of(v: f64) -> Self {
        v
    }
    fn as_f64(self) -> f64 {
        self
    }
    unsafe fn gemm(
        m: usize,
        k: usize,
        n: usize,
        alpha: Self,
        a: *const Self,
        rsa: isize,
        csa: isize,
        b: *const Self,
        rsb: isize,
        csb: isize,
        beta: Self,
        c: *mut Self,
        rsc: isize,
        csc: isize,
    ) {
        // SAFETY: forwarded from the caller's contract.
        unsafe {
            matrixmultiply::dgemm(m, k, n, alpha, a, rsa, csa, b, rsb, csb, beta, c, rsc, csc)
        }
    }
}

/// `tanh` on a slice of f32, branch-free so that it vectorises; picks an AVX-512 or AVX2+FMA build at run
/// time where the processor has it.
///
/// Method: for `|x| <= 1.5` the [7/6] Padé approximant of the continued fraction of tanh,
/// `x (135135 + 17325 x^2 + 378 x^4 + x^6) / (135135 + 62370 x^2 + 3150 x^4 + 28 x^6)`
/// (absolute error below 4e-10 there); for `|x| > 1.5`, `sign(x) (1 - 2 / (exp(2|x|) + 1))` with
/// `exp` by range reduction `2|x| = k ln 2 + r`, `|r| <= ln 2 / 2`, and the degree-6 Taylor
/// polynomial of `e^r` (relative error about 1e-7); `|x|` is clamped at 9, where tanh rounds to 1
/// in f32. Total error: a few units in the last place (tested).
pub fn tanh_f32(a: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the feature was detected on this processor.
            unsafe { tanh_f32_avx512(a) };
            return;
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the features were detected on this processor.
            unsafe { tanh_f32_avx2(a) };
            return;
        }
    }
    tanh_f32_generic::<false>(a);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
unsafe fn tanh_f32_avx512(a: &mut [f32]) {
    tanh_f32_generic::<true>(a)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn tanh_f32_avx2(a: &mut [f32]) {
    tanh_f32_generic::<true>(a)
}

/// `tanh` of every element with [`tanh_f32`]'s formulas, compiled into the caller (so inside a
/// function with AVX-512 enabled it vectorises to zmm registers); `FMA` selects fused
/// multiply-adds.
#[inline(always)]
pub(crate) fn tanh_f32_generic<const FMA: bool>(a: &mut [f32]) {
    for v in a.iter_mut() {
        *v = tanh_f32_one::<FMA>(*v);
    }
}

/// `a b + c`: one fused multiply-add in the builds for processors that have it (`FMA`), a
/// multiply and an add otherwise (where `mul_add` would be a slow library call).
#[inline(always)]
fn madd<const FMA: bool>(a: f32, b: f32, c: f32) -> f32 {
    if FMA { a.mul_add(b, c) } else { a * b + c }
}

#[inline(always)]
fn tanh_f32_one<const FMA: bool>(x: f32) -> f32 {
    let f = madd::<FMA>;
    let ax = x.abs().min(9.0);
    // Padé branch.
    let x2 = ax * ax;
    let num = ax * f(x2, f(x2, x2 + 378.0, 17325.0), 135135.0);
    let den = f(x2, f(x2, f(x2, 28.0, 3150.0), 62370.0), 135135.0);
    // exp branch: y = 2|x| = k ln2 + r.
    let y = 2.0 * ax;
    const MAGIC: f32 = 12_582_912.0; // 1.5 * 2^23: adding it rounds to an integer
    let kf = f(y, std::f32::consts::LOG2_E, MAGIC) - MAGIC;
    let r = f(-kf, 1.428_606_8e-6, f(-kf, 0.693_145_75, y));
    let p = f(
        r,
        f(
            r,
            f(
                r,
                f(
                    r,
                    f(r, f(r, 1.0 / 720.0, 1.0 / 120.0), 1.0 / 24.0),
                    1.0 / 6.0,
                ),
                0.5,
            ),
            1.0,
        ),
        1.0,
    );
    // 2^k from the bits of kf + MAGIC, whose low mantissa bits hold the integer k (integer
    // operations only, so the loop vectorises).
    let k = (kf + MAGIC).to_bits().wrapping_sub(MAGIC.to_bits());
    let scale = f32::from_bits(k.wrapping_add(127) << 23);
    let e = p * scale;
    // One division for both branches: tanh = num / den (Padé) or (e - 1) / (e + 1).
    let small = ax <= 1.5;
    let t = if small { num } else { e - 1.0 } / if small { den } else { e + 1.0 };
    t.copysign(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_tanh_is_accurate_everywhere() {
        let xs: Vec<f32> = (-2_000_000..=2_000_000)
            .map(|i| i as f32 * 1e-5)
            .chain([-50.0, 1e-30, -1e-30, 0.0, 20.0])
            .collect();
        // Every build this processor can run, and the dispatching entry point.
        type Build = (&'static str, fn(&mut [f32]));
        let mut builds: Vec<Build> = vec![
            ("dispatch", tanh_f32),
            ("generic", tanh_f32_generic::<false>),
        ];
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            if has!("avx2") && has!("fma") {
                // SAFETY: the features were detected.
                builds.push(("avx2", |a| unsafe { tanh_f32_avx2(a) }));
            }
            if has!("avx512f") && has!("fma") {
                // SAFETY: the features were detected.
                builds.push(("avx512", |a| unsafe { tanh_f32_avx512(a) }));
            }
        }
        for (name, f) in builds {
            let mut ys = xs.clone();
            f(&mut ys);
            check(name, &xs, &ys);
        }
    }

    fn check(name: &str, xs: &[f32], ys: &[f32]) {
        for (x, y) in xs.iter().zip(ys) {
            let t = (*x as f64).tanh();
            let err = (*y as f64 - t).abs();
            assert!(
                err <= 3.0 * f32::EPSILON as f64 * t.abs().max(1e-38),
                "{name}: tanh({x}) = {y}, want {t}"
            );
        }
        let mut z = [0.0f32, -0.0];
        tanh_f32(&mut z);
        assert_eq!(z[0], 0.0);
    }
}
