//! `tanh` for the network's passes, in the precision and build each one runs in.
//!
//! - f32, the training engine's ([`tanh_f32`]): Padé near zero, `exp` beyond, a few ulp;
//!   AVX-512 and AVX2+FMA builds picked by [`super::cpu::isa`], a portable one elsewhere.
//! - f32, the batched control query's ([`tanh_f32_rational_avx512`]): a degree-4/4 rational
//!   function with a refined reciprocal, 18 vector operations per 16 values, 4 ulp; on other
//!   processors that path uses [`tanh_f32_generic`].
//! - f64, the single-point query's ([`tanh_f64`]): `1 - 2 / (exp(2x) + 1)` with a degree-12
//!   `exp`, absolute error below `1e-15`, compiled into each build of the query's kernel.

use super::cpu::{Isa, isa};
use super::madd;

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
    match isa() {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the features were detected on this processor.
        Isa::Avx512 => unsafe { tanh_f32_avx512(a) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the features were detected on this processor.
        Isa::Avx2Fma => unsafe { tanh_f32_avx2(a) },
        _ => tanh_f32_generic::<false>(a),
    }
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
pub fn tanh_f32_generic<const FMA: bool>(a: &mut [f32]) {
    for v in a.iter_mut() {
        *v = tanh_f32_one::<FMA>(*v);
    }
}

#[inline(always)]
fn tanh_f32_one<const FMA: bool>(x: f32) -> f32 {
    let f = madd::<f32, FMA>;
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

/// `tanh` of every element (`a.len()` a multiple of 16) as a rational function of the clamped
/// argument: with `c = clamp(x, -9, 9)` and `u = c^2`, `tanh x ~ c P(u) / Q(u)`, `P` and `Q` of
/// degree 4 ([`TANH_P`], [`TANH_Q`]: our fit, relative error `3.6e-8` on `[0, 9]` in exact
/// arithmetic, under 4 f32 ulps after rounding, tested; beyond 9, `tanh` is 1 within `3.1e-8`).
/// The division is a 14-bit reciprocal (`vrcp14ps`) refined by one Newton step
/// `r' = r (2 - Q r)` (relative error of order `2^-28` before rounding); the result is clamped
/// to `[-1, 1]`, and NaN propagates. 18 vector operations per 16 values, against about 35 with
/// a `vdivps` for the exp-based formulas of [`tanh_f32`].
///
/// # Safety
/// AVX-512F must be available.
#[cfg(target_arch = "x86_64")]
#[inline]
#[target_feature(enable = "avx512f")]
pub unsafe fn tanh_f32_rational_avx512(a: &mut [f32]) {
    use std::arch::x86_64::*;
    debug_assert_eq!(a.len() % 16, 0);
    let c = _mm512_set1_ps;
    for v in a.chunks_exact_mut(16) {
        // SAFETY: `v` holds 16 f32s.
        unsafe {
            let x = _mm512_loadu_ps(v.as_ptr());
            // max/min return their second operand when one is NaN: x, then the NaN.
            let x = _mm512_min_ps(c(TANH_CLAMP), _mm512_max_ps(c(-TANH_CLAMP), x));
            let u = _mm512_mul_ps(x, x);
            let mut p = c(TANH_P[4]);
            let mut q = c(TANH_Q[4]);
            for k in (0..4).rev() {
                p = _mm512_fmadd_ps(p, u, c(TANH_P[k]));
                q = _mm512_fmadd_ps(q, u, c(TANH_Q[k]));
            }
            let r0 = _mm512_rcp14_ps(q);
            let r1 = _mm512_mul_ps(r0, _mm512_fnmadd_ps(q, r0, c(2.0)));
            let t = _mm512_mul_ps(_mm512_mul_ps(x, p), r1);
            // Rounding can leave |t| a few ulps above 1: clamp (NaN kept, as above).
            let t = _mm512_min_ps(c(1.0), _mm512_max_ps(c(-1.0), t));
            _mm512_storeu_ps(v.as_mut_ptr(), t);
        }
    }
}

/// Where [`tanh_f32_rational_avx512`] clamps its argument.
const TANH_CLAMP: f32 = 9.0;
/// Numerator of [`tanh_f32_rational_avx512`]: `P(u) = sum_k TANH_P[k] u^k` (a linearised least-squares fit
/// with Lawson reweighting towards minimax relative error of `c P(c^2) / Q(c^2)` on 22,000
/// points of `[1e-6, 9]`, in f64 with numpy; the script's result, rounded to f32).
const TANH_P: [f32; 5] = [
    0.999_999_99,
    0.133_810_09,
    3.495_605_e-3,
    2.061_128_2e-5,
    1.336_198_3e-8,
];
/// Denominator of [`tanh_f32_rational_avx512`]: `Q(u) = sum_k TANH_Q[k] u^k`.
const TANH_Q: [f32; 5] = [
    1.0,
    0.467_143_26,
    2.587_694_5e-2,
    3.285_740_5e-4,
    7.778_618e-7,
];

/// `exp(v)` for `|v| <= 40`: `v = n ln 2 + r`, `|r| <= ln 2 / 2`, Taylor series of degree 12
/// (remainder below `2e-16` relative), `2^n` built in the exponent bits. Branch-free.
#[inline(always)]
pub fn exp_bounded<const F: bool>(v: f64) -> f64 {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    const LN2_HI: f64 = 0.693_147_180_369_123_8; // ln 2 split for an exact n * ln2_hi
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    const SHIFT: f64 = 6_755_399_441_055_744.0; // 1.5 * 2^52: rounds to an integer
    let kd = madd::<f64, F>(v, LOG2E, SHIFT);
    let n = kd - SHIFT;
    let r = madd::<f64, F>(-n, LN2_LO, madd::<f64, F>(-n, LN2_HI, v));
    // 1/k! for k = 12 down to 0.
    const C: [f64; 13] = [
        2.087_675_698_786_81e-9,
        2.505_210_838_544_172e-8,
        2.755_731_922_398_589e-7,
        2.755_731_922_398_589_3e-6,
        2.480_158_730_158_73e-5,
        1.984_126_984_126_984e-4,
        1.388_888_888_888_889e-3,
        8.333_333_333_333_333e-3,
        4.166_666_666_666_666_4e-2,
        1.666_666_666_666_666_6e-1,
        0.5,
        1.0,
        1.0,
    ];
    let mut p = C[0];
    for c in &C[1..] {
        p = madd::<f64, F>(p, r, *c);
    }
    // 2^n: n + 1023 in the exponent field (n is an integer in [-58, 58]).
    let bits = (kd.to_bits().wrapping_sub(SHIFT.to_bits()) as i64 + 1023) as u64;
    p * f64::from_bits(bits << 52)
}

/// `tanh` in place: `sign(x) (1 - 2 / (exp(2 |x|) + 1))`, `|x|` clamped at 20 (where
/// `tanh = 1` to 1e-17). Absolute error below `1e-15`.
#[inline(always)]
pub fn tanh_f64<const F: bool>(a: &mut [f64]) {
    for v in a.iter_mut() {
        let ax = v.abs();
        let ax = if ax > 20.0 { 20.0 } else { ax }; // NaN stays NaN
        let e = exp_bounded::<F>(2.0 * ax);
        let t = 1.0 - 2.0 / (e + 1.0);
        *v = t.copysign(*v);
    }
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
            if isa() != Isa::Portable {
                // SAFETY: AVX2 and FMA were detected (AVX-512 processors have them).
                builds.push(("avx2", |a| unsafe { tanh_f32_avx2(a) }));
            }
            if isa() == Isa::Avx512 {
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

    #[test]
    fn f64_tanh_and_exp_are_accurate() {
        let mut worst = 0.0f64;
        let mut xs: Vec<f64> = (-40_000..=40_000).map(|i| i as f64 * 6e-4).collect();
        xs.extend([0.0, -0.0, 1e-300, -1e-12, 1e-8, 25.0, -1e6, 1e6]);
        let mut nan = [f64::NAN];
        tanh_f64::<false>(&mut nan);
        assert!(nan[0].is_nan());
        let mut a = xs.clone();
        tanh_f64::<false>(&mut a);
        let mut b = xs.clone();
        tanh_f64::<true>(&mut b);
        for ((x, t0), t1) in xs.iter().zip(&a).zip(&b) {
            worst = worst.max((t0 - x.tanh()).abs()).max((t1 - x.tanh()).abs());
        }
        assert!(worst < 1e-15, "worst tanh error {worst:e}");
        for v in [-40.0, -3.3, -0.2, 0.0, 0.7, 5.5, 39.9] {
            let e = exp_bounded::<false>(v);
            assert!((e - v.exp()).abs() <= 4e-16 * v.exp(), "exp({v}) = {e}");
        }
    }

    /// The AVX-512 `tanh` against f64 over the range and at the edges.
    #[test]
    fn rational_avx512_tanh_is_accurate() {
        if super::super::cpu::isa() != super::super::cpu::Isa::Avx512 {
            return;
        }
        let mut xs: Vec<f32> = (-1_000_000..1_000_000).map(|i| i as f32 * 1.2e-5).collect();
        xs.extend([
            -50.0,
            1e-30,
            -1e-30,
            0.0,
            -0.0,
            20.0,
            1.5,
            -1.5,
            9.0,
            8.99,
            f32::INFINITY,
        ]);
        xs.extend([f32::NEG_INFINITY, 1e-40, -1e-40]);
        while !xs.len().is_multiple_of(16) {
            xs.push(0.25);
        }
        let mut ys = xs.clone();
        // SAFETY: AVX-512F was detected.
        unsafe { tanh_f32_rational_avx512(&mut ys) };
        for (x, y) in xs.iter().zip(&ys) {
            let t = (*x as f64).tanh();
            assert!(
                (*y as f64 - t).abs() <= 4.0 * f32::EPSILON as f64 * t.abs().max(1e-38),
                "tanh({x}) = {y}, want {t}"
            );
            assert_eq!(
                y.is_sign_negative(),
                x.is_sign_negative(),
                "sign of tanh({x})"
            );
            assert!(y.abs() <= 1.0, "|tanh({x})| = {y} > 1");
        }
        let mut nan = [f32::NAN; 16];
        // SAFETY: as above.
        unsafe { tanh_f32_rational_avx512(&mut nan) };
        assert!(
            nan.iter().all(|v| v.is_nan()),
            "NaN must propagate: {nan:?}"
        );
    }
}
