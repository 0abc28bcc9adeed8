//! The control query: `V` and `dV/dX` at one point, in f64, as fast as one core allows
//! (issue #4, point 4). This is the path of [`crate::control::policy::DgmPolicy`], hence of `plan`,
//! `evaluate` and `reproduce`.
//!
//! The maths are those of [`super::engine::forward`] and [`super::engine::input_gradient`] for
//! one point; what differs is the data layout and the kernels:
//! - the three gates `z, g, r` of a DGM layer are stored side by side, `Wzgr = [Wz | Wg | Wr]`
//!   (`width x 3 width`) and `U = [Uz | Ug | Ur | Uh]` (`5 x 4 width`), so each layer is one
//!   row accumulation `pre += s_i Wzgr[i, :]` in the forward pass; the reverse pass accumulates
//!   rows of the stored transposes, `sigma += dz_j Wzgr^T[j, :]` (dot products along rows
//!   vectorise poorly at width 50): every pass walks its weights in memory order (about 540 kB
//!   at the default size, which stays in L2);
//! - `tanh` is a branch-free vectorisable `1 - 2 / (exp(2x) + 1)` with a degree-12 polynomial
//!   `exp` (absolute error below `1e-15`), instead of one libm call per unit;
//! - the kernels are compiled three times (AVX-512, AVX2 + FMA, and plain x86-64 / other
//!   targets) and picked at run time by CPU feature detection, so one binary runs anywhere.

use super::{DgmNet, INPUTS, Output};

/// A network laid out for single-point queries.
#[derive(Debug, Clone)]
pub struct QueryNet {
    width: usize,
    output: Output,
    /// Initial layer `W` (`5 x w`) and `b` (`w`).
    w0: Weights,
    b0: Vec<f64>,
    /// Per DGM layer: `[Uz | Ug | Ur | Uh]` (`5 x 4w`), `[bz | bg | br | bh]` (`4w`),
    /// `[Wz | Wg | Wr]` (`w x 3w`), `Wh` (`w x w`).
    layers: Vec<QueryLayer>,
    wf: Vec<f64>,
    bf: f64,
}

#[derive(Debug, Clone)]
struct QueryLayer {
    u: Weights,
    b: Vec<f64>,
    wzgr: Weights,
    wh: Weights,
    /// Transposes for the reverse pass: `[Wz | Wg | Wr]^T` (`3w x w`), `Wh^T` (`w x w`).
    wzgr_t: Weights,
    wh_t: Weights,
}

/// A weight matrix, stored in f32 when every entry is exactly an f32 (networks trained in f32,
/// and the authors' files: half the memory traffic, the same f64 arithmetic and results).
#[derive(Debug, Clone)]
enum Weights {
    F32(Vec<f32>),
    F64(Vec<f64>),
}

impl Weights {
    fn new(a: Vec<f64>, exact_f32: bool) -> Self {
        if exact_f32 {
            Weights::F32(a.iter().map(|v| *v as f32).collect())
        } else {
            Weights::F64(a)
        }
    }
}

/// The transpose of the row-major `rows x cols` matrix `a`.
fn transpose(a: &[f64], rows: usize, cols: usize) -> Vec<f64> {
    let mut t = vec![0.0; a.len()];
    for i in 0..rows {
        for j in 0..cols {
            t[j * rows + i] = a[i * cols + j];
        }
    }
    t
}

/// Scratch space of a query (reuse it across queries: no allocation per query).
#[derive(Debug, Clone)]
pub struct QueryWorkspace {
    /// `S_l`, `l = 0..=L`, each `w`.
    s: Vec<Vec<f64>>,
    /// Gate values `(z, g, r, h)` of each layer, `4w`.
    gates: Vec<Vec<f64>>,
    /// Scratch: pre-activations / adjoints `(dz, dg, dr, dh)`, `4w`.
    pre: Vec<f64>,
    /// Scratch: `Q = S R` / `dQ`, `w`.
    q: Vec<f64>,
    /// `sigma` of the layer above and below, `w` each.
    sig: Vec<f64>,
    sig_next: Vec<f64>,
}

impl QueryNet {
    /// Lays out `net` for queries (any precision; the queries run in f64).
    pub fn new<T: super::Real>(net: &DgmNet<T>) -> Self {
        let w = net.arch.width;
        let p: Vec<f64> = net.params.iter().map(|v| v.as_f64()).collect();
        let f32s = p.iter().all(|v| (*v as f32) as f64 == *v);
        let lay = &net.layout;
        let layers = lay
            .layers
            .iter()
            .map(|lo| {
                let mut u = vec![0.0; INPUTS * 4 * w];
                let mut b = vec![0.0; 4 * w];
                let mut wzgr = vec![0.0; w * 3 * w];
                for k in 0..4 {
                    for i in 0..INPUTS {
                        u[i * 4 * w + k * w..i * 4 * w + (k + 1) * w]
                            .copy_from_slice(&p[lo.u[k] + i * w..lo.u[k] + (i + 1) * w]);
                    }
                    b[k * w..(k + 1) * w].copy_from_slice(&p[lo.b[k]..lo.b[k] + w]);
                    if k < 3 {
                        for i in 0..w {
                            wzgr[i * 3 * w + k * w..i * 3 * w + (k + 1) * w]
                                .copy_from_slice(&p[lo.w[k] + i * w..lo.w[k] + (i + 1) * w]);
                        }
                    }
                }
                let wh = p[lo.w[3]..lo.w[3] + w * w].to_vec();
                QueryLayer {
                    u: Weights::new(u, f32s),
                    wzgr_t: Weights::new(transpose(&wzgr, w, 3 * w), f32s),
                    wh_t: Weights::new(transpose(&wh, w, w), f32s),
                    b,
                    wzgr: Weights::new(wzgr, f32s),
                    wh: Weights::new(wh, f32s),
                }
            })
            .collect();
        QueryNet {
            width: w,
            output: net.arch.output,
            w0: Weights::new(p[lay.w0..lay.w0 + INPUTS * w].to_vec(), f32s),
            b0: p[lay.b0..lay.b0 + w].to_vec(),
            layers,
            wf: p[lay.wf..lay.wf + w].to_vec(),
            bf: p[lay.bf],
        }
    }

    /// Scratch space for this network.
    pub fn workspace(&self) -> QueryWorkspace {
        let w = self.width;
        QueryWorkspace {
            s: vec![vec![0.0; w]; self.layers.len() + 1],
            gates: vec![vec![0.0; 4 * w]; self.layers.len()],
            pre: vec![0.0; 4 * w],
            q: vec![0.0; w],
            sig: vec![0.0; w],
            sig_next: vec![0.0; w],
        }
    }

    /// `V(t, s)` and `dV/d(t, x, y, vx, vy)` at one point (the output form applied).
    pub fn value_and_gradient(
        &self,
        state: &crate::model::vehicle::State,
        time: f64,
        ws: &mut QueryWorkspace,
    ) -> (f64, [f64; INPUTS]) {
        let x = [time, state[0], state[1], state[2], state[3]];
        let (mut v, mut g) = dispatch(self, &x, ws);
        self.output.apply(time, &mut v, &mut g);
        (v, g)
    }
}

type Kernel = fn(&QueryNet, &[f64; INPUTS], &mut QueryWorkspace) -> (f64, [f64; INPUTS]);

fn dispatch(net: &QueryNet, x: &[f64; INPUTS], ws: &mut QueryWorkspace) -> (f64, [f64; INPUTS]) {
    static KERNEL: std::sync::OnceLock<Kernel> = std::sync::OnceLock::new();
    let k = KERNEL.get_or_init(select);
    k(net, x, ws)
}

/// The kernel variants, best first.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Isa {
    Avx512,
    Avx2Fma,
    Portable,
}

/// The best variant this CPU runs.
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

fn select() -> Kernel {
    match detect() {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the features were detected on this CPU.
        Isa::Avx512 => |n, x, w| unsafe { x86::avx512(n, x, w) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the features were detected on this CPU.
        Isa::Avx2Fma => |n, x, w| unsafe { x86::avx2(n, x, w) },
        _ => kernel::<false, false>,
    }
}

/// The name of the kernel this CPU uses (for benchmarks).
pub fn kernel_name() -> &'static str {
    match detect() {
        Isa::Avx512 => "avx512",
        Isa::Avx2Fma => "avx2+fma",
        Isa::Portable => "portable",
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::*;
    #[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
    pub(super) unsafe fn avx512(
        n: &QueryNet,
        x: &[f64; INPUTS],
        w: &mut QueryWorkspace,
    ) -> (f64, [f64; INPUTS]) {
        kernel::<true, true>(n, x, w)
    }
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn avx2(
        n: &QueryNet,
        x: &[f64; INPUTS],
        w: &mut QueryWorkspace,
    ) -> (f64, [f64; INPUTS]) {
        kernel::<true, false>(n, x, w)
    }

    /// [`rows_acc`] for f32 weights with AVX-512 intrinsics: four blocks of eight columns in
    /// four registers (independent chains) while the rows stream past, then two, then one;
    /// the last `c mod 8` columns with masked loads.
    ///
    /// # Safety
    /// The CPU must have AVX-512F and VL; `m` must hold `a.len() * y.len()` values.
    #[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
    #[allow(unsafe_op_in_unsafe_fn)]
    pub(super) unsafe fn rows_f32_avx512(a: &[f64], m: &[f32], y: &mut [f64]) {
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
}

/// `a * b + c`, fused when the kernel is compiled with FMA.
#[inline(always)]
fn madd<const F: bool>(a: f64, b: f64, c: f64) -> f64 {
    if F { a.mul_add(b, c) } else { a * b + c }
}

/// `y += a * x` (row accumulation).
#[inline(always)]
fn axpy<W: Copy + Into<f64>, const F: bool>(a: f64, x: &[W], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi = madd::<F>(a, (*xi).into(), *yi);
    }
}

/// [`rows_acc`] on either storage (f32 weights on AVX-512: [`x86::rows_f32_avx512`]).
#[inline(always)]
fn rows<const F: bool, const AVX512: bool>(a: &[f64], m: &Weights, y: &mut [f64]) {
    match m {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: AVX512 is only true in the kernel compiled for (and run on) AVX-512 CPUs.
        Weights::F32(m) if AVX512 => unsafe { x86::rows_f32_avx512(a, m, y) },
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
        let r: [&[W]; 8] = std::array::from_fn(|k| &m[(i + k) * c..(i + k + 1) * c]);
        for j in 0..c {
            let mut t = y[j];
            for k in 0..8 {
                t = madd::<F>(a[i + k], r[k][j].into(), t);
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
            let t = madd::<F>(a0, r0[j].into(), y[j]);
            let t = madd::<F>(a1, r1[j].into(), t);
            let t = madd::<F>(a2, r2[j].into(), t);
            y[j] = madd::<F>(a3, r3[j].into(), t);
        }
    }
    for i in n4..a.len() {
        axpy::<W, F>(a[i], &m[i * c..(i + 1) * c], y);
    }
}

/// Row `k` (of length `c`) of `m` dotted with `y`.
#[inline(always)]
fn dot_row<const F: bool>(m: &Weights, k: usize, c: usize, y: &[f64]) -> f64 {
    match m {
        Weights::F32(m) => dot::<f32, F>(&m[k * c..(k + 1) * c], y),
        Weights::F64(m) => dot::<f64, F>(&m[k * c..(k + 1) * c], y),
    }
}

/// `x . y` with eight partial sums (so the loop vectorises without reassociating floats).
#[inline(always)]
fn dot<W: Copy + Into<f64>, const F: bool>(x: &[W], y: &[f64]) -> f64 {
    let mut acc = [0.0f64; 8];
    let n8 = x.len() / 8 * 8;
    for (xc, yc) in x[..n8].chunks_exact(8).zip(y[..n8].chunks_exact(8)) {
        for k in 0..8 {
            acc[k] = madd::<F>(xc[k].into(), yc[k], acc[k]);
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (a, b) in x[n8..].iter().zip(&y[n8..]) {
        s = madd::<F>((*a).into(), *b, s);
    }
    s
}

/// `exp(v)` for `|v| <= 40`: `v = n ln 2 + r`, `|r| <= ln 2 / 2`, Taylor series of degree 12
/// (remainder below `2e-16` relative), `2^n` built in the exponent bits. Branch-free.
#[inline(always)]
fn exp_bounded<const F: bool>(v: f64) -> f64 {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    const LN2_HI: f64 = 0.693_147_180_369_123_8; // ln 2 split for an exact n * ln2_hi
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    const SHIFT: f64 = 6_755_399_441_055_744.0; // 1.5 * 2^52: rounds to an integer
    let kd = madd::<F>(v, LOG2E, SHIFT);
    let n = kd - SHIFT;
    let r = madd::<F>(-n, LN2_LO, madd::<F>(-n, LN2_HI, v));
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
        p = madd::<F>(p, r, *c);
    }
    // 2^n: n + 1023 in the exponent field (n is an integer in [-58, 58]).
    let bits = (kd.to_bits().wrapping_sub(SHIFT.to_bits()) as i64 + 1023) as u64;
    p * f64::from_bits(bits << 52)
}

/// `tanh` in place: `sign(x) (1 - 2 / (exp(2 |x|) + 1))`, `|x|` clamped at 20 (where
/// `tanh = 1` to 1e-17). Absolute error below `1e-15`.
#[inline(always)]
fn tanh_inplace<const F: bool>(a: &mut [f64]) {
    for v in a.iter_mut() {
        let ax = v.abs();
        let ax = if ax > 20.0 { 20.0 } else { ax }; // NaN stays NaN
        let e = exp_bounded::<F>(2.0 * ax);
        let t = 1.0 - 2.0 / (e + 1.0);
        *v = t.copysign(*v);
    }
}

/// Forward and input-gradient passes for one point (formulas: [`super::engine`]).
#[inline(always)]
fn kernel<const F: bool, const A: bool>(
    net: &QueryNet,
    x: &[f64; INPUTS],
    ws: &mut QueryWorkspace,
) -> (f64, [f64; INPUTS]) {
    let w = net.width;
    let nl = net.layers.len();
    // S_0 = tanh(X W + b)
    {
        let s0 = &mut ws.s[0];
        s0.copy_from_slice(&net.b0);
        rows::<F, A>(x, &net.w0, s0);
        tanh_inplace::<F>(s0);
    }
    for (l, lay) in net.layers.iter().enumerate() {
        let (s_lo, s_hi) = ws.s.split_at_mut(l + 1);
        let (s, s_next) = (&s_lo[l], &mut s_hi[0]);
        let gates = &mut ws.gates[l];
        // (z, g, r, h)_pre = X U + b; (z, g, r)_pre += S Wzgr
        gates.copy_from_slice(&lay.b);
        rows::<F, A>(x, &lay.u, gates);
        rows::<F, A>(s, &lay.wzgr, &mut gates[..3 * w]);
        tanh_inplace::<F>(&mut gates[..3 * w]);
        // Q = S R; h_pre += Q Wh; H = tanh
        let (zgr, h) = gates.split_at_mut(3 * w);
        for i in 0..w {
            ws.q[i] = s[i] * zgr[2 * w + i];
        }
        rows::<F, A>(&ws.q, &lay.wh, h);
        tanh_inplace::<F>(h);
        // S' = (1 - G) H + Z S
        for i in 0..w {
            s_next[i] = madd::<F>(1.0 - zgr[w + i], h[i], zgr[i] * s[i]);
        }
    }
    let v = dot::<f64, F>(&ws.s[nl], &net.wf) + net.bf;
    // Input gradient: sigma_L = W_1.
    let mut gx = [0.0f64; INPUTS];
    ws.sig.copy_from_slice(&net.wf);
    for (l, lay) in net.layers.iter().enumerate().rev() {
        let (s, gates) = (&ws.s[l], &ws.gates[l]);
        let (z, g, r, h) = (
            &gates[..w],
            &gates[w..2 * w],
            &gates[2 * w..3 * w],
            &gates[3 * w..],
        );
        let sp = &ws.sig;
        let d = &mut ws.pre; // (dz, dg, dr, dh)
        for i in 0..w {
            d[i] = sp[i] * s[i] * (1.0 - z[i] * z[i]);
            d[w + i] = -sp[i] * h[i] * (1.0 - g[i] * g[i]);
            d[3 * w + i] = sp[i] * (1.0 - g[i]) * (1.0 - h[i] * h[i]);
        }
        // dQ = dh Wh^T (rows of Wh^T accumulated); dr = dQ S (1 - R^2)
        ws.q.fill(0.0);
        rows::<F, A>(&d[3 * w..], &lay.wh_t, &mut ws.q);
        for i in 0..w {
            d[2 * w + i] = ws.q[i] * s[i] * (1.0 - r[i] * r[i]);
        }
        // sigma = sigma' Z + dQ R + (dz, dg, dr) Wzgr^T
        for i in 0..w {
            ws.sig_next[i] = madd::<F>(sp[i], z[i], ws.q[i] * r[i]);
        }
        rows::<F, A>(&d[..3 * w], &lay.wzgr_t, &mut ws.sig_next);
        // g += (dz, dg, dr, dh) U^T
        for (k, gk) in gx.iter_mut().enumerate() {
            *gk += dot_row::<F>(&lay.u, k, 4 * w, d);
        }
        std::mem::swap(&mut ws.sig, &mut ws.sig_next);
    }
    // d0 = sigma_0 (1 - S_0^2); g += d0 W^T
    let s0 = &ws.s[0];
    for i in 0..w {
        ws.q[i] = ws.sig[i] * (1.0 - s0[i] * s0[i]);
    }
    for (k, gk) in gx.iter_mut().enumerate() {
        *gk += dot_row::<F>(&net.w0, k, w, &ws.q);
    }
    (v, gx)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::Architecture;
    use rand::{Rng, SeedableRng};

    #[test]
    fn fast_tanh_and_exp_are_accurate() {
        let mut worst = 0.0f64;
        let mut xs: Vec<f64> = (-40_000..=40_000).map(|i| i as f64 * 6e-4).collect();
        xs.extend([0.0, -0.0, 1e-300, -1e-12, 1e-8, 25.0, -1e6, 1e6]);
        let mut nan = [f64::NAN];
        tanh_inplace::<false>(&mut nan);
        assert!(nan[0].is_nan());
        let mut a = xs.clone();
        tanh_inplace::<false>(&mut a);
        let mut b = xs.clone();
        tanh_inplace::<true>(&mut b);
        for ((x, t0), t1) in xs.iter().zip(&a).zip(&b) {
            worst = worst.max((t0 - x.tanh()).abs()).max((t1 - x.tanh()).abs());
        }
        assert!(worst < 1e-15, "worst tanh error {worst:e}");
        for v in [-40.0, -3.3, -0.2, 0.0, 0.7, 5.5, 39.9] {
            let e = exp_bounded::<false>(v);
            assert!((e - v.exp()).abs() <= 4e-16 * v.exp(), "exp({v}) = {e}");
        }
    }

    #[test]
    fn queries_match_the_batched_engine() {
        for output in [Output::Value, Output::TimeToGo { horizon: 10.0 }] {
            for arch in [
                Architecture {
                    output,
                    ..Architecture::default()
                },
                Architecture {
                    width: 13,
                    layers: 2,
                    output,
                },
            ] {
                for f32_weights in [false, true] {
                    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
                    let net = if f32_weights {
                        DgmNet::<f32>::glorot(arch, &mut rng).cast::<f64>()
                    } else {
                        DgmNet::<f64>::glorot(arch, &mut rng)
                    };
                    let q = QueryNet::new(&net);
                    assert_eq!(
                        matches!(q.layers[0].wzgr, Weights::F32(_)),
                        f32_weights,
                        "storage follows the weights' exactness"
                    );
                    let mut ws = q.workspace();
                    for _ in 0..50 {
                        let t = rng.gen_range(-1.0..10.0);
                        let s: [f64; 4] = std::array::from_fn(|_| rng.gen_range(-20.0..20.0));
                        let (v0, g0) = net.value_and_gradient(&s, t);
                        let (v1, g1) = q.value_and_gradient(&s, t, &mut ws);
                        let scale = g0.iter().fold(v0.abs(), |m, v| m.max(v.abs()));
                        assert!((v0 - v1).abs() < 1e-12 * scale.max(1.0), "{v0} vs {v1}");
                        for k in 0..INPUTS {
                            assert!(
                                (g0[k] - g1[k]).abs() < 1e-12 * scale.max(1.0),
                                "{arch:?} input {k}: {} vs {}",
                                g0[k],
                                g1[k]
                            );
                        }
                        // Every kernel variant this CPU has agrees with the portable one.
                        let x = [t, s[0], s[1], s[2], s[3]];
                        let (vp, gp) = kernel::<false, false>(&q, &x, &mut ws);
                        let (vd, gd) = dispatch(&q, &x, &mut ws);
                        assert!((vp - vd).abs() < 1e-12 * scale.max(1.0));
                        for k in 0..INPUTS {
                            assert!((gp[k] - gd[k]).abs() < 1e-12 * scale.max(1.0));
                        }
                    }
                }
            }
        }
    }
}
