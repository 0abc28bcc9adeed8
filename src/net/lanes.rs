//! Batched f32 control queries with the points on the SIMD lanes: throughput for many states at
//! one time (the report's control maps, batch queries of library users).
//!
//! The training engine ([`super::engine`]) stores a chunk of points as rows (`points x width`
//! matrices). At width 50 a row fills 3 1/8 of the 16-lane AVX-512 vectors and the 5-wide input
//! gradient 5 of 16, so about a quarter of its multiply-adds work on padding. Here a block of
//! [`BLOCK`] = 64 points is stored *feature-major* (`features x 64`, one row per unit): every
//! vector holds 16 points, every multiply-add is useful, the three gates `z, g, r` are one
//! product with `3 width` output rows, and only the two velocity components of the input
//! gradient are accumulated (what the control `theta = atan2(-dV/dvy, -dV/dvx)`, eq. (15),
//! needs).
//!
//! The maths are those of [`super::engine::forward`] and [`super::engine::input_gradient`],
//! transposed. With `X` the input block (`5 x 64`) and products `A B` of a weight matrix `A`
//! (rows: output units) and a `k x 64` block `B`:
//! - forward: `S_0 = tanh(W0^T X + b0)`; per layer `[Z; G; R] = tanh([Uz Ug Ur]^T X +
//!   [Wz Wg Wr]^T S + b)`, `Q = S R`, `H = tanh(Uh^T X + Wh^T Q + bh)`, `S' = (1 - G) H + Z S`;
//! - reverse, seeded with `sigma_L = W_1` on every lane: `dz = sigma' S (1 - Z^2)`,
//!   `dg = -sigma' H (1 - G^2)`, `dh = sigma' (1 - G) (1 - H^2)`, `dQ = Wh dh`,
//!   `dr = dQ S (1 - R^2)`, `sigma = sigma' Z + dQ R + [Wz Wg Wr] [dz; dg; dr]`, and the velocity
//!   rows of the input gradient `g_v += [Uz Ug Ur Uh]_v [dz; dg; dr; dh]`; finally
//!   `g_v += (W0)_v (sigma_0 (1 - S_0^2))`.
//!
//! The products are sums of [`Term`]s computed by [`gemm::sum_rows`] in register tiles of 5
//! output rows x 64 lanes (20 zmm accumulators; for each inner index `p` the tile loads the
//! block's row `p` once and adds `A[i, p] * B[p, :]` for its 5 rows with broadcast fused
//! multiply-adds). The elementwise steps run on each group of rows right after it is written
//! ([`block`]), and the time input, one value for the whole batch, is folded into the biases.
//! On processors without AVX-512 the same code runs on the portable products and the
//! training engine's `tanh`; both builds are tested against the f64 engine.

use super::kernels::cpu::{Isa, isa};
use super::kernels::gemm::{self, Init, Term};
use super::kernels::madd;
use super::kernels::pack::{side_by_side, stacked_transposes};
use super::kernels::tanh::tanh_f32_generic;
#[cfg(target_arch = "x86_64")]
use super::kernels::tanh::tanh_f32_rational_avx512;
use super::{DgmNet, INPUTS, Output};

/// Points per block: the SIMD lanes of one tile row (4 AVX-512 vectors of 16).
pub const BLOCK: usize = 64;
/// Output rows per tile.
const ROWS: usize = 5;

/// 16 lanes aligned to a cache line, so every row of a block starts on one.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
struct Lanes16([f32; 16]);

/// A zeroed, 64-byte aligned f32 buffer of `rows x BLOCK`.
#[derive(Debug, Clone)]
struct Buf(Vec<Lanes16>);

impl Buf {
    fn new(rows: usize) -> Self {
        Buf(vec![Lanes16([0.0; 16]); rows * BLOCK / 16])
    }
    fn f(&self) -> &[f32] {
        // SAFETY: `Lanes16` is `repr(C)` over `[f32; 16]`, so the vector is `16 len` f32s.
        unsafe { std::slice::from_raw_parts(self.0.as_ptr().cast(), self.0.len() * 16) }
    }
    fn m(&mut self) -> &mut [f32] {
        // SAFETY: as in `f`, uniquely borrowed.
        unsafe { std::slice::from_raw_parts_mut(self.0.as_mut_ptr().cast(), self.0.len() * 16) }
    }
}

/// One DGM layer's weights, arranged for feature-major products (`A[i, p]` row-major, `i` the
/// output unit).
#[derive(Debug, Clone)]
struct LaneLayer {
    /// `[Uz Ug Ur]^T` (`3w x 5`).
    uzgr_t: Vec<f32>,
    /// `[Wz Wg Wr]^T` (`3w x w`).
    wzgr_t: Vec<f32>,
    /// `[bz; bg; br]` (`3w`).
    bzgr: Vec<f32>,
    /// `Uh^T` (`w x 5`).
    uh_t: Vec<f32>,
    /// `Wh^T` (`w x w`).
    wh_t: Vec<f32>,
    /// `bh` (`w`).
    bh: Vec<f32>,
    /// `Wh` (`w x w`), for `dQ = Wh dh`.
    wh: Vec<f32>,
    /// `[Wz Wg Wr]` (`w x 3w`), for `sigma += [Wz Wg Wr] [dz; dg; dr]`.
    wzgr: Vec<f32>,
    /// Velocity rows (inputs 3, 4) of `[Uz Ug Ur]` (`2 x 3w`).
    uzgr_v: Vec<f32>,
    /// Velocity rows of `Uh` (`2 x w`).
    uh_v: Vec<f32>,
}

/// A network laid out for batches of control queries with points on the SIMD lanes.
#[derive(Debug, Clone)]
pub struct LaneNet {
    width: usize,
    output: Output,
    /// `W0^T` (`w x 5`) and `b0`.
    w0_t: Vec<f32>,
    b0: Vec<f32>,
    /// Velocity rows of `W0` (`2 x w`).
    w0_v: Vec<f32>,
    /// `W_1` (`w`).
    wf: Vec<f32>,
    layers: Vec<LaneLayer>,
}

/// Inputs other than time: `(x, y, vx, vy)`.
const STATE: usize = INPUTS - 1;

/// The biases with the time input folded in, `b + t A[:, 0]`, for one batch (one time).
struct Biases {
    b0: Vec<f32>,
    zgr: Vec<Vec<f32>>,
    h: Vec<Vec<f32>>,
}

impl Biases {
    fn new(net: &LaneNet, time: f64) -> Self {
        let t = time as f32;
        let fold = |b: &[f32], a: &[f32]| -> Vec<f32> {
            b.iter()
                .zip(a.chunks_exact(INPUTS))
                .map(|(b, a)| t.mul_add(a[0], *b))
                .collect()
        };
        Biases {
            b0: fold(&net.b0, &net.w0_t),
            zgr: net
                .layers
                .iter()
                .map(|ly| fold(&ly.bzgr, &ly.uzgr_t))
                .collect(),
            h: net.layers.iter().map(|ly| fold(&ly.bh, &ly.uh_t)).collect(),
        }
    }
}

/// The per-thread buffers of one block.
struct Workspace {
    x: Buf,
    s: Vec<Buf>,
    zgr: Vec<Buf>,
    h: Vec<Buf>,
    q: Buf,
    sig: Buf,
    sig_next: Buf,
    /// `[dz; dg; dr]` and `dh`, two of each: the pass of layer `l` reads one while the next
    /// layer's are being made ([`block`]).
    dzgr: [Buf; 2],
    dh: [Buf; 2],
    dq: Buf,
    d0: Buf,
    gv: Buf,
}

impl LaneNet {
    /// The lane layout of a network (weights rounded to f32).
    pub fn new<T: super::Real>(net: &DgmNet<T>) -> Self {
        let w = net.arch.width;
        let p: Vec<f32> = net.params.iter().map(|v| v.as_f64() as f32).collect();
        let p = &p[..];
        let lay = &net.layout;
        let velocity = 3..INPUTS;
        let layers = lay
            .layers
            .iter()
            .map(|lo| LaneLayer {
                uzgr_t: stacked_transposes(p, &lo.u[..3], INPUTS, w),
                wzgr_t: stacked_transposes(p, &lo.w[..3], w, w),
                bzgr: side_by_side(p, &lo.b[..3], w, 0..1),
                uh_t: stacked_transposes(p, &lo.u[3..], INPUTS, w),
                wh_t: stacked_transposes(p, &lo.w[3..], w, w),
                bh: side_by_side(p, &lo.b[3..], w, 0..1),
                wh: side_by_side(p, &lo.w[3..], w, 0..w),
                wzgr: side_by_side(p, &lo.w[..3], w, 0..w),
                uzgr_v: side_by_side(p, &lo.u[..3], w, velocity.clone()),
                uh_v: side_by_side(p, &lo.u[3..], w, velocity.clone()),
            })
            .collect();
        LaneNet {
            width: w,
            output: net.arch.output,
            w0_t: stacked_transposes(p, &[lay.w0], INPUTS, w),
            b0: side_by_side(p, &[lay.b0], w, 0..1),
            w0_v: side_by_side(p, &[lay.w0], w, velocity),
            wf: side_by_side(p, &[lay.wf], w, 0..1),
            layers,
        }
    }

    /// Which build runs on this processor: `"avx512"` or `"portable"`.
    pub fn kernel_name() -> &'static str {
        if simd_build() { "avx512" } else { "portable" }
    }

    /// Runs `f` with this thread's workspace, made (or remade) for this network's sizes. Every
    /// buffer is written before it is read in a block, so a reused workspace needs no clearing.
    fn with_workspace<R>(&self, f: impl FnOnce(&mut Workspace) -> R) -> R {
        thread_local! {
            static WS: std::cell::RefCell<Option<((usize, usize), Workspace)>> =
                const { std::cell::RefCell::new(None) };
        }
        let dims = (self.width, self.layers.len());
        WS.with(|cell| {
            let mut cell = cell.borrow_mut();
            if cell.as_ref().is_none_or(|(d, _)| *d != dims) {
                *cell = Some((dims, self.workspace()));
            }
            let (_, ws) = cell.as_mut().expect("the workspace was just made");
            f(ws)
        })
    }

    fn workspace(&self) -> Workspace {
        let (w, nl) = (self.width, self.layers.len());
        Workspace {
            x: Buf::new(STATE),
            s: (0..=nl).map(|_| Buf::new(w)).collect(),
            zgr: (0..nl).map(|_| Buf::new(3 * w)).collect(),
            h: (0..nl).map(|_| Buf::new(w)).collect(),
            q: Buf::new(w),
            sig: Buf::new(w),
            sig_next: Buf::new(w),
            dzgr: [Buf::new(3 * w), Buf::new(3 * w)],
            dh: [Buf::new(w), Buf::new(w)],
            dq: Buf::new(w),
            d0: Buf::new(w),
            gv: Buf::new(2),
        }
    }

    /// `(dV/dvx, dV/dvy)` at `(time, s)` for every state, in f32 arithmetic (relative error of
    /// order `1e-6` against the f64 path), in parallel over blocks of [`BLOCK`] states.
    pub fn velocity_gradients(&self, states: &[[f64; 4]], time: f64) -> Vec<[f64; 2]> {
        self.velocity_gradients_with(states, time, simd_build())
    }

    /// [`LaneNet::velocity_gradients`] with the build chosen by the caller (`simd` needs
    /// AVX-512; the tests run both).
    fn velocity_gradients_with(&self, states: &[[f64; 4]], time: f64, simd: bool) -> Vec<[f64; 2]> {
        use rayon::prelude::*;
        let mut out = vec![[0.0; 2]; states.len()];
        let scale = self.output.scale(time);
        let biases = Biases::new(self, time);
        // Jobs of a few blocks, so that a core slowed by another process takes fewer of them
        // (work stealing); each thread keeps its workspace between jobs and calls.
        const JOB: usize = 4 * BLOCK;
        out.par_chunks_mut(JOB)
            .zip(states.par_chunks(JOB))
            .for_each(|(out, states)| {
                self.with_workspace(|ws| {
                    for (out, states) in out.chunks_mut(BLOCK).zip(states.chunks(BLOCK)) {
                        let x = ws.x.m();
                        x.fill(0.0);
                        for (j, s) in states.iter().enumerate() {
                            for (q, v) in s.iter().enumerate() {
                                x[q * BLOCK + j] = *v as f32;
                            }
                        }
                        #[cfg(target_arch = "x86_64")]
                        if simd {
                            // SAFETY: `simd` is only set where AVX-512F and FMA were detected.
                            unsafe { block_avx512(self, &biases, ws) };
                        } else {
                            block::<false>(self, &biases, ws);
                        }
                        #[cfg(not(target_arch = "x86_64"))]
                        {
                            let _ = simd;
                            block::<false>(self, &biases, ws);
                        }
                        let gv = ws.gv.f();
                        for (j, o) in out.iter_mut().enumerate() {
                            *o = [scale * f64::from(gv[j]), scale * f64::from(gv[BLOCK + j])];
                        }
                    }
                })
            });
        out
    }
}

/// Whether this processor runs the AVX-512 build.
fn simd_build() -> bool {
    isa() == Isa::Avx512
}

/// `tanh` of every element: the rational [`tanh_f32_rational_avx512`] in the AVX-512 build,
/// [`tanh_f32_generic`] (the training engine's formulas) otherwise.
#[inline(always)]
fn tanh<const SIMD: bool>(a: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if SIMD {
        // SAFETY: SIMD is only instantiated inside `block_avx512` (AVX-512 detected).
        unsafe { tanh_f32_rational_avx512(a) };
        return;
    }
    tanh_f32_generic::<false>(a)
}

/// `C[rows x BLOCK] = init + sum_t A_t B_t` in tiles of [`ROWS`] rows ([`gemm::sum_rows`]),
/// `epilogue(i0, rows)` on each group once it is final.
#[inline(always)]
fn product<const SIMD: bool>(
    rows: usize,
    terms: &[Term<'_, f32>],
    c: &mut [f32],
    init: Init<'_, f32>,
    epilogue: impl FnMut(usize, &mut [f32]),
) {
    gemm::sum_rows::<SIMD, ROWS>(rows, BLOCK, terms, &mut c[..rows * BLOCK], init, epilogue)
}

/// `A` (`rows x k`, row-major, contiguous) times the block `b` (`k x BLOCK`).
fn term<'a>(a: &'a [f32], k: usize, b: &'a [f32]) -> Term<'a, f32> {
    Term::new(a, k, k, b, BLOCK)
}

/// The state columns (inputs 1..5) of `A` (`rows x 5`) times the block's states `x`: the time
/// column, the same for the whole batch, is folded into the biases ([`Biases`]).
fn state_term<'a>(a: &'a [f32], x: &'a [f32]) -> Term<'a, f32> {
    Term::new(&a[1..], INPUTS, STATE, x, BLOCK)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
unsafe fn block_avx512(net: &LaneNet, biases: &Biases, ws: &mut Workspace) {
    block::<true>(net, biases, ws)
}

/// The adjoints of layer `l`'s gates from `sigma'` (the adjoint of its output `S'`), for the
/// lanes `range` of the block (`sp` holds just those):
/// `dz = sigma' S (1 - Z^2)`, `dg = -sigma' H (1 - G^2)`, `dh = sigma' (1 - G) (1 - H^2)`.
#[inline(always)]
fn gate_adjoints<const SIMD: bool>(
    range: std::ops::Range<usize>,
    sp: &[f32],
    (s, zgr, h): (&[f32], &[f32], &[f32]),
    dzgr: &mut [f32],
    dh: &mut [f32],
    nw: usize,
) {
    let (s, h) = (&s[range.clone()], &h[range.clone()]);
    let (z, g) = (&zgr[range.clone()], &zgr[nw + range.start..nw + range.end]);
    let dh = &mut dh[range.clone()];
    let (dz, dg) = dzgr.split_at_mut(nw);
    let (dz, dg) = (&mut dz[range.clone()], &mut dg[range]);
    for i in 0..sp.len() {
        dz[i] = sp[i] * s[i] * madd::<f32, SIMD>(-z[i], z[i], 1.0);
        dg[i] = -sp[i] * h[i] * madd::<f32, SIMD>(-g[i], g[i], 1.0);
        dh[i] = sp[i] * (1.0 - g[i]) * madd::<f32, SIMD>(-h[i], h[i], 1.0);
    }
}

/// The forward and reverse passes of one block (`ws.x` filled); leaves `dN/dvx`, `dN/dvy` in
/// rows 0 and 1 of `ws.gv`.
///
/// Every elementwise step runs in the epilogue of the product that makes its input, on the
/// tile just written (still in L1): `tanh` and `Q = S R` after the gate product, `tanh` and
/// `S'` after the `H` product, `dr` and the start of `sigma` after `dQ = Wh dh`, and the next
/// layer's gate adjoints (or `sigma_0 (1 - S_0^2)`) after the `sigma` product.
#[inline(always)]
fn block<const SIMD: bool>(net: &LaneNet, biases: &Biases, ws: &mut Workspace) {
    let w = net.width;
    let nw = w * BLOCK;
    let nl = net.layers.len();
    let x = ws.x.f();
    // S_0 = tanh(W0^T X + b0)
    product::<SIMD>(
        w,
        &[state_term(&net.w0_t, x)],
        ws.s[0].m(),
        Init::RowBias(&biases.b0),
        |_, c| tanh::<SIMD>(c),
    );
    for (l, ly) in net.layers.iter().enumerate() {
        let (s_lo, s_hi) = ws.s.split_at_mut(l + 1);
        let (s, s_next) = (s_lo[l].f(), s_hi[0].m());
        // [Z; G; R] = tanh([Uz Ug Ur]^T X + [Wz Wg Wr]^T S + b); Q = S R row by row.
        let q = ws.q.m();
        product::<SIMD>(
            3 * w,
            &[state_term(&ly.uzgr_t, x), term(&ly.wzgr_t, w, s)],
            ws.zgr[l].m(),
            Init::RowBias(&biases.zgr[l]),
            |i0, c| {
                tanh::<SIMD>(c);
                for (j, r) in c.chunks_exact(BLOCK).enumerate() {
                    if let Some(f) = (i0 + j).checked_sub(2 * w) {
                        let lanes = f * BLOCK..(f + 1) * BLOCK;
                        let (q, s) = (&mut q[lanes.clone()], &s[lanes]);
                        for i in 0..BLOCK {
                            q[i] = s[i] * r[i];
                        }
                    }
                }
            },
        );
        let zgr = ws.zgr[l].f();
        let (z, g) = (&zgr[..nw], &zgr[nw..2 * nw]);
        // H = tanh(Uh^T X + Wh^T Q + bh); S' = (1 - G) H + Z S.
        product::<SIMD>(
            w,
            &[state_term(&ly.uh_t, x), term(&ly.wh_t, w, ws.q.f())],
            ws.h[l].m(),
            Init::RowBias(&biases.h[l]),
            |i0, h| {
                tanh::<SIMD>(h);
                let lanes = i0 * BLOCK..i0 * BLOCK + h.len();
                let (sn, z, g, s) = (
                    &mut s_next[lanes.clone()],
                    &z[lanes.clone()],
                    &g[lanes.clone()],
                    &s[lanes],
                );
                for i in 0..h.len() {
                    sn[i] = madd::<f32, SIMD>(z[i], s[i], madd::<f32, SIMD>(-g[i], h[i], h[i]));
                }
            },
        );
    }
    // sigma_L = W_1 on every lane; the top layer's gate adjoints; g_v = 0.
    {
        let sp = ws.sig.m();
        for (i, wf) in net.wf.iter().enumerate() {
            sp[i * BLOCK..(i + 1) * BLOCK].fill(*wf);
        }
        let top = nl - 1;
        let [dzgr, _] = &mut ws.dzgr;
        let [dh, _] = &mut ws.dh;
        gate_adjoints::<SIMD>(
            0..nw,
            &sp[..nw],
            (ws.s[top].f(), ws.zgr[top].f(), ws.h[top].f()),
            dzgr.m(),
            dh.m(),
            nw,
        );
    }
    ws.gv.m().fill(0.0);
    for (l, ly) in net.layers.iter().enumerate().rev() {
        let (s, zgr) = (ws.s[l].f(), ws.zgr[l].f());
        let (z, r) = (&zgr[..nw], &zgr[2 * nw..3 * nw]);
        let sp = ws.sig.f();
        // This layer's adjoints are in buffer `(nl - 1 - l) % 2` (the top layer's in 0); the
        // layer below's go to the other.
        let cur = (nl - 1 - l) % 2;
        let [da, db] = &mut ws.dzgr;
        let (dzgr, dzgr_next) = if cur == 0 { (da, db) } else { (db, da) };
        let [ha, hb] = &mut ws.dh;
        let (dh, dh_next) = if cur == 0 { (&*ha, hb) } else { (&*hb, ha) };
        // dQ = Wh dh; then row by row dr = dQ S (1 - R^2) and sigma = sigma' Z + dQ R.
        let sig = ws.sig_next.m();
        {
            let (_, dr) = dzgr.m().split_at_mut(2 * nw);
            product::<SIMD>(
                w,
                &[term(&ly.wh, w, dh.f())],
                ws.dq.m(),
                Init::Zero,
                |i0, dq| {
                    let lanes = i0 * BLOCK..i0 * BLOCK + dq.len();
                    let (dr, sig) = (&mut dr[lanes.clone()], &mut sig[lanes.clone()]);
                    let (s, r, z, sp) = (
                        &s[lanes.clone()],
                        &r[lanes.clone()],
                        &z[lanes.clone()],
                        &sp[lanes],
                    );
                    for i in 0..dq.len() {
                        dr[i] = dq[i] * s[i] * madd::<f32, SIMD>(-r[i], r[i], 1.0);
                        sig[i] = madd::<f32, SIMD>(sp[i], z[i], dq[i] * r[i]);
                    }
                },
            );
        }
        let dzgr = dzgr.f();
        // sigma += [Wz Wg Wr] [dz; dg; dr]; then row by row the next layer's gate adjoints, or
        // d0 = sigma_0 (1 - S_0^2) after the first layer.
        {
            let below = l.checked_sub(1);
            let tape = below.map(|b| (ws.s[b].f(), ws.zgr[b].f(), ws.h[b].f()));
            let (dzn, dhn) = (dzgr_next.m(), dh_next.m());
            let (s0, d0) = (ws.s[0].f(), ws.d0.m());
            product::<SIMD>(
                w,
                &[term(&ly.wzgr, 3 * w, dzgr)],
                sig,
                Init::Keep,
                |i0, sg| {
                    let lanes = i0 * BLOCK..i0 * BLOCK + sg.len();
                    match tape {
                        Some(tape) => gate_adjoints::<SIMD>(lanes, sg, tape, dzn, dhn, nw),
                        None => {
                            let (d0, s0) = (&mut d0[lanes.clone()], &s0[lanes]);
                            for i in 0..sg.len() {
                                d0[i] = sg[i] * madd::<f32, SIMD>(-s0[i], s0[i], 1.0);
                            }
                        }
                    }
                },
            );
        }
        // g_v += [Uz Ug Ur]_v [dz; dg; dr] + (Uh)_v dh
        product::<SIMD>(
            2,
            &[term(&ly.uzgr_v, 3 * w, dzgr), term(&ly.uh_v, w, dh.f())],
            ws.gv.m(),
            Init::Keep,
            |_, _| {},
        );
        std::mem::swap(&mut ws.sig, &mut ws.sig_next);
    }
    // g_v += (W0)_v d0
    product::<SIMD>(
        2,
        &[term(&net.w0_v, w, ws.d0.f())],
        ws.gv.m(),
        Init::Keep,
        |_, _| {},
    );
}

#[cfg(test)]
mod tests;
