//! Floating-point precisions the engine runs in (f32 for speed, f64 for checks), with each
//! one's kernels from [`super::kernels`]: f32 uses the AVX-512 register tiles and the vectorised
//! `tanh` where the processor has them; f64 the library `tanh`; both `matrixmultiply` (which
//! picks AVX/FMA kernels at run time) for products elsewhere.

use super::kernels::gemm::{Init, Term, sum_by_products};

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

    /// `C += A B` by `matrixmultiply`: `A` is `m x k` read at `a[i rsa + p csa]`, `B` is
    /// `k x n` with rows at stride `ldb`, `C` `m x n` with rows at stride `ldc`.
    ///
    /// # Safety
    /// The pointers and strides must describe valid memory; `C` must not overlap `A` or `B`.
    #[allow(clippy::too_many_arguments)]
    unsafe fn gemm_acc(
        m: usize,
        k: usize,
        n: usize,
        a: *const Self,
        rsa: usize,
        csa: usize,
        b: *const Self,
        ldb: usize,
        c: *mut Self,
        ldc: usize,
    );

    /// `C[m x n] = init + sum_t A_t B_t` ([`super::kernels::gemm::sum`], which checks the
    /// bounds and calls this); by default an initialisation and one [`Real::gemm_acc`] per term.
    ///
    /// # Safety
    /// `c` (rows at stride `ldc`), every term and the bias must fit the `m x n` sum.
    unsafe fn gemm_sum(
        m: usize,
        n: usize,
        terms: &[Term<'_, Self>],
        c: *mut Self,
        ldc: usize,
        init: Init<'_, Self>,
    ) {
        // SAFETY: forwarded from the caller's contract.
        unsafe { sum_by_products(m, n, terms, c, ldc, init) }
    }
}

impl Real for f32 {
    const DTYPE: safetensors::Dtype = safetensors::Dtype::F32;
    const NAME: &'static str = "f32";
    fn tanh_inplace(a: &mut [Self]) {
        super::kernels::tanh::tanh_f32(a)
    }
    fn of(v: f64) -> Self {
        v as f32
    }
    fn as_f64(self) -> f64 {
        self as f64
    }
    unsafe fn gemm_acc(
        m: usize,
        k: usize,
        n: usize,
        a: *const Self,
        rsa: usize,
        csa: usize,
        b: *const Self,
        ldb: usize,
        c: *mut Self,
        ldc: usize,
    ) {
        // SAFETY: forwarded from the caller's contract.
        unsafe {
            matrixmultiply::sgemm(
                m,
                k,
                n,
                1.0,
                a,
                rsa as isize,
                csa as isize,
                b,
                ldb as isize,
                1,
                1.0,
                c,
                ldc as isize,
                1,
            )
        }
    }
    unsafe fn gemm_sum(
        m: usize,
        n: usize,
        terms: &[Term<'_, Self>],
        c: *mut Self,
        ldc: usize,
        init: Init<'_, Self>,
    ) {
        use super::kernels::cpu::{Isa, isa};
        #[cfg(target_arch = "x86_64")]
        if isa() == Isa::Avx512 {
            // SAFETY: AVX-512 was detected; the memory contract is the caller's.
            unsafe { super::kernels::gemm::sum_f32_avx512(m, n, terms, c, ldc, init) };
            return;
        }
        // SAFETY: forwarded from the caller's contract.
        unsafe { sum_by_products(m, n, terms, c, ldc, init) }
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
    unsafe fn gemm_acc(
        m: usize,
        k: usize,
        n: usize,
        a: *const Self,
        rsa: usize,
        csa: usize,
        b: *const Self,
        ldb: usize,
        c: *mut Self,
        ldc: usize,
    ) {
        // SAFETY: forwarded from the caller's contract.
        unsafe {
            matrixmultiply::dgemm(
                m,
                k,
                n,
                1.0,
                a,
                rsa as isize,
                csa as isize,
                b,
                ldb as isize,
                1,
                1.0,
                c,
                ldc as isize,
                1,
            )
        }
    }
}
