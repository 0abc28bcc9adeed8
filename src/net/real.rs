//! Floating-point precisions the engine runs in (f32 for speed, f64 for checks), with each
//! one's kernels: f32 the vectorised `tanh` of [`super::kernels::tanh`] (and, in
//! [`super::kernels::gemm::sum`], the AVX-512 or AVX2 register tiles where the processor has
//! them);
//! f64 the library `tanh`; both `matrixmultiply` (which picks AVX/FMA kernels at run time) for
//! the other products.

/// `matrixmultiply`'s `C = alpha A B + beta C` with `A` `m x k`, `B` `k x n`, `C` `m x n`, each
/// given by a pointer and row and column strides: `(m, k, n, alpha, a, rsa, csa, b, rsb, csb,
/// beta, c, rsc, csc)`.
pub type Gemm<T> = unsafe fn(
    usize,
    usize,
    usize,
    T,
    *const T,
    isize,
    isize,
    *const T,
    isize,
    isize,
    T,
    *mut T,
    isize,
    isize,
);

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

    /// `matrixmultiply`'s product for this precision (`sgemm`, `dgemm`), the path of every
    /// product without the register tiles.
    const GEMM: Gemm<Self>;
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
    const GEMM: Gemm<Self> = matrixmultiply::sgemm;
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
    const GEMM: Gemm<Self> = matrixmultiply::dgemm;
}
