//! The kernel room: every hand-tuned numeric kernel of the network, and the one place that
//! decides which build runs ([`cpu::isa`]).
//!
//! - [`cpu`]: the processor's vector features, detected once;
//! - [`tanh`]: `tanh` in f32 (the training engine's, and the batched query's rational form) and
//!   in f64 (the single-point query's), each with its builds;
//! - [`gemm`]: sums of matrix products `C = init + sum_t A_t B_t` ([`gemm::Term`]), one AVX-512
//!   or AVX2 register tile for every f32 product, `matrixmultiply` elsewhere;
//! - [`rows`]: row accumulations and dot products in f64 for one point at a time;
//! - [`pack`]: the weight re-layouts (side by side, stacked transposes) every evaluator builds
//!   from the flat parameter vector.

pub mod cpu;
pub mod gemm;
pub mod pack;
pub mod rows;
pub mod tanh;

/// `a b + c`: one fused multiply-add in the builds for processors that have it (`FMA`), a
/// multiply and an add otherwise (where `mul_add` would be a slow library call).
#[inline(always)]
pub fn madd<T: num_traits::Float, const FMA: bool>(a: T, b: T, c: T) -> T {
    if FMA { a.mul_add(b, c) } else { a * b + c }
}
