//! The processor's vector features, detected once per process. Every kernel of the network
//! (`tanh`, the matrix-product tiles, the row kernels of the single-point query, the passes
//! compiled for AVX-512) picks its build from [`isa`], so one binary runs anywhere and all
//! paths agree on what this processor is.

use std::sync::OnceLock;

/// The instruction sets the kernels are built for, best first.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    /// AVX-512 (F and VL) with fused multiply-adds: 16 f32 lanes.
    Avx512,
    /// AVX2 with fused multiply-adds: 8 f32 lanes.
    Avx2Fma,
    /// Whatever the target compiles to without run-time features.
    Portable,
}

impl Isa {
    /// Lower-case name for benchmarks and messages.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Avx512 => "avx512",
            Isa::Avx2Fma => "avx2+fma",
            Isa::Portable => "portable",
        }
    }
}

/// The best instruction set this processor runs (detected on the first call).
pub fn isa() -> Isa {
    static ISA: OnceLock<Isa> = OnceLock::new();
    *ISA.get_or_init(detect)
}

fn detect() -> Isa {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::is_x86_feature_detected as has;
        if has!("avx512f") && has!("avx512vl") && has!("fma") {
            return Isa::Avx512;
        }
        if has!("avx2") && has!("fma") {
            return Isa::Avx2Fma;
        }
    }
    Isa::Portable
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cached answer is the detection's, and AVX-512 implies the AVX2 build would run too.
    #[test]
    fn detection_is_cached_and_consistent() {
        assert_eq!(isa(), detect());
        #[cfg(target_arch = "x86_64")]
        if isa() == Isa::Avx512 {
            assert!(std::arch::is_x86_feature_detected!("avx2"));
        }
    }
}
