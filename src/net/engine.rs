//! Batched passes of the DGM network: value, exact input gradient, and exact gradients of the
//! training loss with respect to every parameter.
//!
//! # Method (reverse over reverse)
//! The HJB residual needs the input gradient `g = dV/dX`. It is computed by a reverse pass
//! seeded with `dV = 1` ([`input_gradient`]); the loss gradient then needs a reverse pass through
//! *that* pass and through the forward pass ([`reverse_input_gradient`], [`reverse_forward`]),
//! as TensorFlow and JAX do for the authors' code. Per point and DGM layer of width `m` this costs
//! `4 m^2` multiply-adds (forward) + `4 m^2` (input gradient) + `16 m^2` (loss gradient) for an
//! interior point, `12 m^2` for a terminal point (plus the thin `5 x m` input products; the full
//! count is [`crate::bench::step_flops`]): `(24 + 12) * 3 * 2500 = 270,000` multiply-adds per
//! interior+terminal pair at the default size. Forward tangents along the three directions the
//! residual needs would cost `16 m^2` forward and `32 m^2` reverse per interior point,
//! `(48 + 12) * 3 * 2500 = 450,000` per pair: 1.67x more (2x on the interior points alone), so
//! the reverse-over-reverse method is used. (Counted, not timed: only this method is built.)
//!
//! # Notation
//! Per layer: forward `Z, G, R, H, Q = S*R, S' = (1-G)*H + Z*S`; input-gradient pass:
//! `sigma' = dV/dS'`, `dz = sigma'*S*(1-Z^2)`, `dg = -sigma'*H*(1-G^2)`, `dh = sigma'*(1-G)*(1-H^2)`,
//! `dQ = dh Wh^T`, `dr = dQ*S*(1-R^2)`,
//! `sigma = sigma'*Z + dQ*R + dz Wz^T + dg Wg^T + dr Wr^T`, `g += dz Uz^T + dg Ug^T + dr Ur^T + dh Uh^T`.
//! Adjoints of backward quantities carry a `bar`, adjoints of forward quantities a `hat`.
//! Each pass's formulas are written beside its code. All matrices are row-major, one row a point.

use super::kernels::gemm::{self, Init, Term};
use super::kernels::pack::stacked_transposes;
use super::{DgmNet, INPUTS, Output, Real};
use rayon::prelude::*;

/// Points per chunk: a chunk's intermediates stay in the core's cache.
pub const CHUNK: usize = 128;
/// Number of fixed work groups of a batch. Gradients are summed group by group in a fixed
/// order, so results do not depend on the number of threads.
pub const GROUPS: usize = 16;

fn zeros<T: Real>(n: usize) -> Vec<T> {
    vec![T::zero(); n]
}

/// `C[n x m] (+)= A[n x k] B[k x m]`, `A` with row stride `lda`, `B` row-major.
#[allow(clippy::too_many_arguments)]
fn mm<T: Real>(n: usize, k: usize, m: usize, a: &[T], lda: usize, b: &[T], c: &mut [T], acc: bool) {
    let init = if acc { Init::Keep } else { Init::Zero };
    gemm::sum(n, m, &[Term::new(a, lda, k, b, m)], c, m, init);
}

/// `C[n x m] = init + sum_t A_t B_t` in one pass over `C` (`A_t` `n x k_t`, `B_t` `k_t x m`).
fn mm_sum<T: Real>(n: usize, m: usize, terms: &[Term<'_, T>], c: &mut [T], init: Init<'_, T>) {
    gemm::sum(n, m, terms, c, m, init);
}

/// `C[k x m] += A^T B` with `A` `n x k` (row stride `lda`) and `B` `n x m` (row stride `ldb`):
/// the weight-gradient product, summed over the points.
#[allow(clippy::too_many_arguments)]
fn mm_at<T: Real>(
    n: usize,
    k: usize,
    m: usize,
    a: &[T],
    lda: usize,
    b: &[T],
    ldb: usize,
    c: &mut [T],
) {
    gemm::sum(
        k,
        m,
        &[Term::transposed(a, lda, n, b, ldb)],
        c,
        m,
        Init::Keep,
    );
}

/// `out[j] += sum_i a[i, j]` (bias gradients).
#[inline(always)]
fn colsum_acc<T: Real>(n: usize, m: usize, a: &[T], out: &mut [T]) {
    for row in a[..n * m].chunks_exact(m) {
        for (o, v) in out[..m].iter_mut().zip(row) {
            *o = *o + *v;
        }
    }
}

/// Sets every row of `c[n x m]` to `bias`.
#[inline(always)]
fn fill_rows<T: Real>(n: usize, m: usize, bias: &[T], c: &mut [T]) {
    for row in c[..n * m].chunks_exact_mut(m) {
        row.copy_from_slice(&bias[..m]);
    }
}

fn tanh_inplace<T: Real>(a: &mut [T]) {
    T::tanh_inplace(a)
}

/// The network's parameters with every weight matrix `W` (`rows x cols`) replaced by `W^T`
/// (`cols x rows`) at the same offset: the reverse passes multiply by `W^T`, and one copy per
/// step is cheaper than a strided operand in every product.
#[derive(Debug, Clone)]
pub struct Transposed<T>(Vec<T>);

impl<T: Real> Transposed<T> {
    /// The transposes of `net`'s weights (`W`, `U*`, `W*`; biases and `W_1` copied as they are).
    pub fn of(net: &DgmNet<T>) -> Self {
        let (w, p, lay) = (net.arch.width, &net.params[..], &net.layout);
        let mut t = p.to_vec();
        let mut tr = |off: usize, rows: usize, cols: usize| {
            t[off..off + rows * cols].copy_from_slice(&stacked_transposes(p, &[off], rows, cols));
        };
        tr(lay.w0, INPUTS, w);
        for lo in &lay.layers {
            for k in 0..4 {
                tr(lo.u[k], INPUTS, w);
                tr(lo.w[k], w, w);
            }
        }
        Transposed(t)
    }
}

/// Values of the forward pass, kept for the reverse passes.
#[derive(Debug, Clone)]
pub struct ForwardTape<T> {
    /// `S_l`, `l = 0..=L` (`S_0` is the initial layer's output), each `cap x width`.
    pub s: Vec<Vec<T>>,
    /// Gates `Z, G, R, H` and `Q = S*R` of each DGM layer.
    pub z: Vec<Vec<T>>,
    /// See `z`.
    pub g: Vec<Vec<T>>,
    /// See `z`.
    pub r: Vec<Vec<T>>,
    /// See `z`.
    pub h: Vec<Vec<T>>,
    /// See `z`.
    pub q: Vec<Vec<T>>,
    /// Output `V`, one per point.
    pub v: Vec<T>,
}

/// Values of the input-gradient pass.
#[derive(Debug, Clone)]
pub struct BackwardTape<T> {
    /// `sigma_l = dV/dS_l`, `l = 0..=L`.
    pub sig: Vec<Vec<T>>,
    /// Pre-activation adjoints `dz, dg, dr, dh` and `dQ` of each DGM layer.
    pub dz: Vec<Vec<T>>,
    /// See `dz`.
    pub dg: Vec<Vec<T>>,
    /// See `dz`.
    pub dr: Vec<Vec<T>>,
    /// See `dz`.
    pub dh: Vec<Vec<T>>,
    /// See `dz`.
    pub dq: Vec<Vec<T>>,
    /// Initial layer's pre-activation adjoint `d0 = sigma_0 * (1 - S_0^2)`.
    pub d0: Vec<T>,
    /// Input gradient `dV/d(t, x, y, vx, vy)`, `cap x 5`.
    pub gx: Vec<T>,
}

/// Adjoints of forward quantities (`hat`) collected by the loss-gradient passes, and scratch.
#[derive(Debug, Clone)]
pub struct Adjoints<T> {
    /// `S_hat_l`, `l = 0..=L`.
    pub s_hat: Vec<Vec<T>>,
    /// `Z_hat, G_hat, R_hat, H_hat` per layer (from the reverse of the input-gradient pass).
    pub z_hat: Vec<Vec<T>>,
    /// See `z_hat`.
    pub g_hat: Vec<Vec<T>>,
    /// See `z_hat`.
    pub r_hat: Vec<Vec<T>>,
    /// See `z_hat`.
    pub h_hat: Vec<Vec<T>>,
    t: [Vec<T>; 7],
    /// Adjoint of the input gradient, `cap x 5`.
    pub gx_bar: Vec<T>,
}

/// All buffers for chunks of up to `cap` points.
#[derive(Debug, Clone)]
pub struct Workspace<T> {
    /// Capacity in points.
    pub cap: usize,
    /// Forward values.
    pub fwd: ForwardTape<T>,
    /// Input-gradient values.
    pub bwd: BackwardTape<T>,
    /// Loss-gradient adjoints.
    pub adj: Adjoints<T>,
}

impl<T: Real> Workspace<T> {
    /// Buffers for `arch` and chunks of up to `cap` points.
    pub fn new(arch: &super::Architecture, cap: usize) -> Self {
        let (w, l) = (arch.width, arch.layers);
        let mats = |k: usize| (0..k).map(|_| zeros(cap * w)).collect::<Vec<_>>();
        Workspace {
            cap,
            fwd: ForwardTape {
                s: mats(l + 1),
                z: mats(l),
                g: mats(l),
                r: mats(l),
                h: mats(l),
                q: mats(l),
                v: zeros(cap),
            },
            bwd: BackwardTape {
                sig: mats(l + 1),
                dz: mats(l),
                dg: mats(l),
                dr: mats(l),
                dh: mats(l),
                dq: mats(l),
                d0: zeros(cap * w),
                gx: zeros(cap * INPUTS),
            },
            adj: Adjoints {
                s_hat: mats(l + 1),
                z_hat: mats(l),
                g_hat: mats(l),
                r_hat: mats(l),
                h_hat: mats(l),
                t: std::array::from_fn(|_| zeros(cap * w)),
                gx_bar: zeros(cap * INPUTS),
            },
        }
    }
}

/// Forward pass on `n` points `x` (`n x 5`, row-major): fills the tape and `V`.
#[inline(always)]
pub fn forward<T: Real>(net: &DgmNet<T>, x: &[T], n: usize, f: &mut ForwardTape<T>) {
    let (w, p, lay) = (net.arch.width, &net.params[..], &net.layout);
    // S_0 = tanh(X W + b)
    let terms = [Term::new(x, INPUTS, INPUTS, &p[lay.w0..], w)];
    mm_sum(n, w, &terms, &mut f.s[0], Init::ColumnBias(&p[lay.b0..]));
    tanh_inplace(&mut f.s[0][..n * w]);
    for (l, lo) in lay.layers.iter().enumerate() {
        let (s_lo, s_hi) = f.s.split_at_mut(l + 1);
        let (s, s_next) = (&s_lo[l], &mut s_hi[0]);
        // Z, G, R = tanh(X U + S W + b)
        for (k, out) in [&mut f.z[l], &mut f.g[l], &mut f.r[l]]
            .into_iter()
            .enumerate()
        {
            let terms = [
                Term::new(x, INPUTS, INPUTS, &p[lo.u[k]..], w),
                Term::new(&s[..], w, w, &p[lo.w[k]..], w),
            ];
            mm_sum(n, w, &terms, out, Init::ColumnBias(&p[lo.b[k]..]));
            tanh_inplace(&mut out[..n * w]);
        }
        // Q = S * R; H = tanh(X Uh + Q Wh + bh)
        let q = &mut f.q[l];
        for ((qv, sv), rv) in q[..n * w].iter_mut().zip(&s[..n * w]).zip(&f.r[l][..n * w]) {
            *qv = *sv * *rv;
        }
        let h = &mut f.h[l];
        let terms = [
            Term::new(x, INPUTS, INPUTS, &p[lo.u[3]..], w),
            Term::new(&q[..], w, w, &p[lo.w[3]..], w),
        ];
        mm_sum(n, w, &terms, h, Init::ColumnBias(&p[lo.b[3]..]));
        tanh_inplace(&mut h[..n * w]);
        // S' = (1 - G) * H + Z * S
        let (z, g) = (&f.z[l], &f.g[l]);
        {
            let nw = n * w;
            let (g, h, z, s) = (&g[..nw], &h[..nw], &z[..nw], &s[..nw]);
            let (s_next,) = (&mut s_next[..nw],);
            for i in 0..nw {
                s_next[i] = (T::one() - g[i]) * h[i] + z[i] * s[i];
            }
        }
    }
    // V = S_L W_1 + b_1
    let top = &f.s[lay.layers.len()];
    mm(n, w, 1, top, w, &p[lay.wf..], &mut f.v, false);
    for v in &mut f.v[..n] {
        *v = *v + p[lay.bf];
    }
}

/// Input-gradient pass seeded with `dV = 1`: fills `b.gx = dV/dX` (`n x 5`) and the tape.
#[inline(always)]
pub fn input_gradient<T: Real>(
    net: &DgmNet<T>,
    wt: &Transposed<T>,
    n: usize,
    f: &ForwardTape<T>,
    b: &mut BackwardTape<T>,
) {
    let (w, p, pt, lay) = (net.arch.width, &net.params[..], &wt.0[..], &net.layout);
    let nl = lay.layers.len();
    // sigma_L = W_1^T for every point.
    fill_rows(n, w, &p[lay.wf..lay.wf + w], &mut b.sig[nl]);
    b.gx[..n * INPUTS].fill(T::zero());
    for (l, lo) in lay.layers.iter().enumerate().rev() {
        let (s, z, g, r, h) = (&f.s[l], &f.z[l], &f.g[l], &f.r[l], &f.h[l]);
        let (sig_lo, sig_hi) = b.sig.split_at_mut(l + 1);
        let (sig, sp) = (&mut sig_lo[l], &sig_hi[0]);
        // dz = sigma' S (1 - Z^2); dg = -sigma' H (1 - G^2); dh = sigma' (1 - G) (1 - H^2)
        let (dz, dg, dh) = (&mut b.dz[l], &mut b.dg[l], &mut b.dh[l]);
        {
            let nw = n * w;
            let (sp, s, z, h, g) = (&sp[..nw], &s[..nw], &z[..nw], &h[..nw], &g[..nw]);
            let (dz, dg, dh) = (&mut dz[..nw], &mut dg[..nw], &mut dh[..nw]);
            for i in 0..nw {
                let one = T::one();
                dz[i] = sp[i] * s[i] * (one - z[i] * z[i]);
                dg[i] = -sp[i] * h[i] * (one - g[i] * g[i]);
                dh[i] = sp[i] * (one - g[i]) * (one - h[i] * h[i]);
            }
        }
        // dQ = dh Wh^T; dr = dQ S (1 - R^2)
        mm(n, w, w, dh, w, &pt[lo.w[3]..], &mut b.dq[l], false);
        let (dq, dr) = (&b.dq[l], &mut b.dr[l]);
        {
            let nw = n * w;
            let (dq, s, r) = (&dq[..nw], &s[..nw], &r[..nw]);
            let (dr,) = (&mut dr[..nw],);
            for i in 0..nw {
                dr[i] = dq[i] * s[i] * (T::one() - r[i] * r[i]);
            }
        }
        // sigma = sigma' Z + dQ R + dz Wz^T + dg Wg^T + dr Wr^T
        {
            let nw = n * w;
            let (sp, z, dq, r) = (&sp[..nw], &z[..nw], &dq[..nw], &r[..nw]);
            let (sig,) = (&mut sig[..nw],);
            for i in 0..nw {
                sig[i] = sp[i] * z[i] + dq[i] * r[i];
            }
        }
        let terms = [
            Term::new(&dz[..], w, w, &pt[lo.w[0]..], w),
            Term::new(&dg[..], w, w, &pt[lo.w[1]..], w),
            Term::new(&dr[..], w, w, &pt[lo.w[2]..], w),
        ];
        mm_sum(n, w, &terms, sig, Init::Keep);
        // g += dz Uz^T + dg Ug^T + dr Ur^T + dh Uh^T
        let terms = [
            Term::new(&dz[..], w, w, &pt[lo.u[0]..], INPUTS),
            Term::new(&dg[..], w, w, &pt[lo.u[1]..], INPUTS),
            Term::new(&dr[..], w, w, &pt[lo.u[2]..], INPUTS),
            Term::new(&dh[..], w, w, &pt[lo.u[3]..], INPUTS),
        ];
        mm_sum(n, INPUTS, &terms, &mut b.gx, Init::Keep);
    }
    // d0 = sigma_0 (1 - S_0^2); g += d0 W^T
    let (s0, sig0, d0) = (&f.s[0], &b.sig[0], &mut b.d0);
    {
        let nw = n * w;
        let (sig0, s0) = (&sig0[..nw], &s0[..nw]);
        let (d0,) = (&mut d0[..nw],);
        for i in 0..nw {
            d0[i] = sig0[i] * (T::one() - s0[i] * s0[i]);
        }
    }
    mm(n, w, INPUTS, &b.d0, w, &pt[lay.w0..], &mut b.gx, true);
}

/// Reverse of [`input_gradient`] for the adjoint `a.gx_bar` of the input gradient: adds the
/// parameter gradients reached through the input-gradient pass to `grad`, and leaves in `a` the
/// adjoints of the forward values (`S_hat, Z_hat, G_hat, R_hat, H_hat`) for [`reverse_forward`].
#[inline(always)]
pub fn reverse_input_gradient<T: Real>(
    net: &DgmNet<T>,
    n: usize,
    f: &ForwardTape<T>,
    b: &BackwardTape<T>,
    a: &mut Adjoints<T>,
    grad: &mut [T],
) {
    let (w, p, lay) = (net.arch.width, &net.params[..], &net.layout);
    let nl = lay.layers.len();
    let two = T::of(2.0);
    let one = T::one();
    // S_hat_l (l >= 1) is only accumulated into below: clear what an earlier chunk left.
    for sh in &mut a.s_hat[1..] {
        sh[..n * w].fill(T::zero());
    }
    let gb = &a.gx_bar;
    let [sigbar, sigbar_next, zb, gbr, rb, hb, qb] = &mut a.t;
    // From g += d0 W^T: d0_bar = g_bar W; W_grad += g_bar^T d0.
    // From d0 = sigma_0 (1 - S_0^2): sigma_0_bar = d0_bar (1 - S_0^2); S_0_hat = -2 d0_bar sigma_0 S_0.
    mm(n, INPUTS, w, gb, INPUTS, &p[lay.w0..], zb, false);
    mm_at(n, INPUTS, w, gb, INPUTS, &b.d0, w, &mut grad[lay.w0..]);
    let (s0, sig0, sh0) = (&f.s[0], &b.sig[0], &mut a.s_hat[0]);
    {
        let nw = n * w;
        let (zb, s0, sig0) = (&zb[..nw], &s0[..nw], &sig0[..nw]);
        let (sigbar, sh0) = (&mut sigbar[..nw], &mut sh0[..nw]);
        for i in 0..nw {
            sigbar[i] = zb[i] * (one - s0[i] * s0[i]);
            sh0[i] = -two * zb[i] * sig0[i] * s0[i];
        }
    }
    for (l, lo) in lay.layers.iter().enumerate() {
        let (s, z, g, r, h) = (&f.s[l], &f.z[l], &f.g[l], &f.r[l], &f.h[l]);
        let (dz, dg, dr, dh, dq, sp) = (
            &b.dz[l],
            &b.dg[l],
            &b.dr[l],
            &b.dh[l],
            &b.dq[l],
            &b.sig[l + 1],
        );
        // From sigma += d* W*^T and g += d* U*^T (* = z, g, r):
        // d*_bar = sigma_bar W* + g_bar U*; W*_grad += sigma_bar^T d*; U*_grad += g_bar^T d*.
        for (k, (db, d)) in [(&mut *zb, dz), (&mut *gbr, dg), (&mut *rb, dr)]
            .into_iter()
            .enumerate()
        {
            let terms = [
                Term::new(&sigbar[..], w, w, &p[lo.w[k]..], w),
                Term::new(&gb[..], INPUTS, INPUTS, &p[lo.u[k]..], w),
            ];
            mm_sum(n, w, &terms, db, Init::Zero);
            mm_at(n, w, w, sigbar, w, d, w, &mut grad[lo.w[k]..]);
            mm_at(n, INPUTS, w, gb, INPUTS, d, w, &mut grad[lo.u[k]..]);
        }
        // From g += dh Uh^T: dh_bar = g_bar Uh (added below); Uh_grad += g_bar^T dh.
        mm_at(n, INPUTS, w, gb, INPUTS, dh, w, &mut grad[lo.u[3]..]);
        // From sigma += dQ R: dQ_bar = sigma_bar R; R_hat = sigma_bar dQ.
        // From dr = dQ S (1 - R^2): dQ_bar += dr_bar S (1 - R^2); S_hat += dr_bar dQ (1 - R^2);
        //   R_hat += -2 dr_bar dQ S R.
        let (r_hat, s_hat) = (&mut a.r_hat[l], &mut a.s_hat[l]);
        {
            let nw = n * w;
            let (rb, r, sigbar, dq, s) = (&rb[..nw], &r[..nw], &sigbar[..nw], &dq[..nw], &s[..nw]);
            let (r_hat, qb, s_hat) = (&mut r_hat[..nw], &mut qb[..nw], &mut s_hat[..nw]);
            for i in 0..nw {
                let drr = rb[i] * (one - r[i] * r[i]);
                r_hat[i] = sigbar[i] * dq[i] - two * rb[i] * dq[i] * s[i] * r[i];
                qb[i] = sigbar[i] * r[i] + drr * s[i];
                s_hat[i] = s_hat[i] + drr * dq[i];
            }
        }
        // From dQ = dh Wh^T: dh_bar = g_bar Uh + dQ_bar Wh; Wh_grad += dQ_bar^T dh.
        let terms = [
            Term::new(&gb[..], INPUTS, INPUTS, &p[lo.u[3]..], w),
            Term::new(&qb[..], w, w, &p[lo.w[3]..], w),
        ];
        mm_sum(n, w, &terms, hb, Init::Zero);
        mm_at(n, w, w, qb, w, dh, w, &mut grad[lo.w[3]..]);
        // From dz = sigma' S (1 - Z^2), dg = -sigma' H (1 - G^2), dh = sigma' (1 - G) (1 - H^2)
        // and sigma = sigma' Z + ...: the adjoints of Z, G, H, S and sigma'.
        let (z_hat, g_hat, h_hat) = (&mut a.z_hat[l], &mut a.g_hat[l], &mut a.h_hat[l]);
        {
            let nw = n * w;
            let (z, g, h, zb, gbr, hb, sp, s, sigbar) = (
                &z[..nw],
                &g[..nw],
                &h[..nw],
                &zb[..nw],
                &gbr[..nw],
                &hb[..nw],
                &sp[..nw],
                &s[..nw],
                &sigbar[..nw],
            );
            let (z_hat, g_hat, h_hat, s_hat, sigbar_next) = (
                &mut z_hat[..nw],
                &mut g_hat[..nw],
                &mut h_hat[..nw],
                &mut s_hat[..nw],
                &mut sigbar_next[..nw],
            );
            for i in 0..nw {
                let (zz, gg, hh) = (one - z[i] * z[i], one - g[i] * g[i], one - h[i] * h[i]);
                let dzt = zb[i] * zz; // adjoint of dZ = sigma' S
                let dgt = gbr[i] * gg; // adjoint of dG = -sigma' H
                let dht = hb[i] * hh; // adjoint of dH = sigma' (1 - G)
                z_hat[i] = -two * zb[i] * sp[i] * s[i] * z[i] + sigbar[i] * sp[i];
                g_hat[i] = two * gbr[i] * sp[i] * h[i] * g[i] - dht * sp[i];
                h_hat[i] = -two * hb[i] * sp[i] * (one - g[i]) * h[i] - dgt * sp[i];
                s_hat[i] = s_hat[i] + dzt * sp[i];
                sigbar_next[i] = dht * (one - g[i]) - dgt * h[i] + dzt * s[i] + sigbar[i] * z[i];
            }
        }
        std::mem::swap(sigbar, sigbar_next);
    }
    // sigma_L = W_1^T: W_1_grad += sum over points of sigma_L_bar.
    colsum_acc(n, w, sigbar, &mut grad[lay.wf..]);
    a.s_hat[nl][..n * w].fill(T::zero());
}

/// Reverse of [`forward`]: given the adjoint of the output state `a.s_hat[L]` and, when
/// `with_extras`, the adjoints left by [`reverse_input_gradient`], adds every parameter
/// gradient to `grad`. With `with_extras == false` the extra adjoints are taken as zero
/// (plain backpropagation, used for terminal points).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn reverse_forward<T: Real>(
    net: &DgmNet<T>,
    wt: &Transposed<T>,
    x: &[T],
    n: usize,
    f: &ForwardTape<T>,
    a: &mut Adjoints<T>,
    with_extras: bool,
    grad: &mut [T],
) {
    let (w, pt, lay) = (net.arch.width, &wt.0[..], &net.layout);
    let one = T::one();
    let [az, ag, ar, ah, qh, _, _] = &mut a.t;
    for (l, lo) in lay.layers.iter().enumerate().rev() {
        let (s, z, g, r, h, q) = (&f.s[l], &f.z[l], &f.g[l], &f.r[l], &f.h[l], &f.q[l]);
        let (sh_lo, sh_hi) = a.s_hat.split_at_mut(l + 1);
        let (s_hat, sp_hat) = (&mut sh_lo[l], &sh_hi[0]);
        let (xh, xg, xz, xr) = (&a.h_hat[l], &a.g_hat[l], &a.z_hat[l], &a.r_hat[l]);
        // From S' = (1 - G) H + Z S: H_hat += S'_hat (1 - G); G_hat -= S'_hat H; Z_hat += S'_hat S;
        // S_hat += S'_hat Z. Then a_* = *_hat (1 - *^2) (tanh').
        {
            let nw = n * w;
            let (xh, xg, xz, sp_hat, g, h, s, z) = (
                &xh[..nw],
                &xg[..nw],
                &xz[..nw],
                &sp_hat[..nw],
                &g[..nw],
                &h[..nw],
                &s[..nw],
                &z[..nw],
            );
            let (s_hat, ah, ag, az) = (
                &mut s_hat[..nw],
                &mut ah[..nw],
                &mut ag[..nw],
                &mut az[..nw],
            );
            // Two copies of the loop so that each is branch-free and vectorises.
            if with_extras {
                for i in 0..nw {
                    ah[i] = (xh[i] + sp_hat[i] * (one - g[i])) * (one - h[i] * h[i]);
                    ag[i] = (xg[i] - sp_hat[i] * h[i]) * (one - g[i] * g[i]);
                    az[i] = (xz[i] + sp_hat[i] * s[i]) * (one - z[i] * z[i]);
                    s_hat[i] = s_hat[i] + sp_hat[i] * z[i];
                }
            } else {
                for i in 0..nw {
                    ah[i] = (sp_hat[i] * (one - g[i])) * (one - h[i] * h[i]);
                    ag[i] = (-(sp_hat[i] * h[i])) * (one - g[i] * g[i]);
                    az[i] = (sp_hat[i] * s[i]) * (one - z[i] * z[i]);
                    s_hat[i] = sp_hat[i] * z[i];
                }
            }
        }
        // From H = tanh(X Uh + Q Wh + bh): Wh_grad += Q^T a_h; Uh_grad += X^T a_h; bh_grad += sum a_h;
        // Q_hat = a_h Wh^T; then Q = S R: S_hat += Q_hat R; R_hat += Q_hat S.
        mm_at(n, w, w, q, w, ah, w, &mut grad[lo.w[3]..]);
        mm_at(n, INPUTS, w, x, INPUTS, ah, w, &mut grad[lo.u[3]..]);
        colsum_acc(n, w, ah, &mut grad[lo.b[3]..]);
        mm(n, w, w, ah, w, &pt[lo.w[3]..], qh, false);
        {
            let nw = n * w;
            let (qh, r, s, xr) = (&qh[..nw], &r[..nw], &s[..nw], &xr[..nw]);
            let (s_hat, ar) = (&mut s_hat[..nw], &mut ar[..nw]);
            if with_extras {
                for i in 0..nw {
                    s_hat[i] = s_hat[i] + qh[i] * r[i];
                    ar[i] = (xr[i] + qh[i] * s[i]) * (one - r[i] * r[i]);
                }
            } else {
                for i in 0..nw {
                    s_hat[i] = s_hat[i] + qh[i] * r[i];
                    ar[i] = (qh[i] * s[i]) * (one - r[i] * r[i]);
                }
            }
        }
        // From * = tanh(X U* + S W* + b*): W*_grad += S^T a_*; U*_grad += X^T a_*;
        // b*_grad += sum a_*; S_hat += a_* W*^T.
        for (k, ak) in [&*az, &*ag, &*ar].into_iter().enumerate() {
            mm_at(n, w, w, s, w, ak, w, &mut grad[lo.w[k]..]);
            mm_at(n, INPUTS, w, x, INPUTS, ak, w, &mut grad[lo.u[k]..]);
            colsum_acc(n, w, ak, &mut grad[lo.b[k]..]);
        }
        let terms = [
            Term::new(&az[..], w, w, &pt[lo.w[0]..], w),
            Term::new(&ag[..], w, w, &pt[lo.w[1]..], w),
            Term::new(&ar[..], w, w, &pt[lo.w[2]..], w),
        ];
        mm_sum(n, w, &terms, s_hat, Init::Keep);
    }
    // From S_0 = tanh(X W + b): a_0 = S_0_hat (1 - S_0^2); W_grad += X^T a_0; b_grad += sum a_0.
    let (s0, sh0) = (&f.s[0], &a.s_hat[0]);
    {
        let nw = n * w;
        let (sh0, s0) = (&sh0[..nw], &s0[..nw]);
        let (az,) = (&mut az[..nw],);
        for i in 0..nw {
            az[i] = sh0[i] * (one - s0[i] * s0[i]);
        }
    }
    mm_at(n, INPUTS, w, x, INPUTS, az, w, &mut grad[lay.w0..]);
    colsum_acc(n, w, az, &mut grad[lay.b0..]);
}

/// Interior (collocation) points with the coefficients of their HJB residual
/// `r = g . d - |(g_3, g_4)| + c` (see [`crate::model::problem::SurrogateProblem::residual_coefficients`]).
#[derive(Debug, Clone, Default)]
pub struct InteriorBatch<T> {
    /// Inputs `(t, x, y, vx, vy)`, `n x 5`.
    pub x: Vec<T>,
    /// Directions `d`, `n x 5`.
    pub d: Vec<T>,
    /// Constants `c` (the running cost), `n`.
    pub c: Vec<T>,
}

/// Terminal points with their target `V(T, s) = K(s)`.
#[derive(Debug, Clone, Default)]
pub struct TerminalBatch<T> {
    /// Inputs `(T, x, y, vx, vy)`, `n x 5`.
    pub x: Vec<T>,
    /// Targets `K(s)`, `n`.
    pub target: Vec<T>,
}

impl<T> InteriorBatch<T> {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.c.len()
    }
    /// Whether there are no points.
    pub fn is_empty(&self) -> bool {
        self.c.is_empty()
    }
}

impl<T> TerminalBatch<T> {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.target.len()
    }
    /// Whether there are no points.
    pub fn is_empty(&self) -> bool {
        self.target.is_empty()
    }
}

/// The two loss terms (DeepXDE style: each logged by name).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LossParts {
    /// Mean squared HJB residual over the interior points (eq. 8).
    pub interior: f64,
    /// Mean squared terminal error over the terminal points (eq. 9).
    pub terminal: f64,
}

impl LossParts {
    /// `interior + terminal`.
    pub fn total(&self) -> f64 {
        self.interior + self.terminal
    }
}

/// The residual and its adjoints for one chunk; returns the sum of squared residuals.
///
/// With the raw output `N`, its input gradient `gN` and the factor `s` of the output form
/// ([`Output::scale`]: `s = 1` for [`Output::Value`], `s = T - t` for [`Output::TimeToGo`]), the
/// residual of `V = s N` is `r = s gN . d - |s| |(gN_3, gN_4)| - [TimeToGo] N d_0 + c` (as
/// `dV/ds = s dN/ds` and `dV/dt = s dN/dt - N`). Fills the adjoints of `scale r^2 / 2`:
/// `gx_bar = scale r (s d - |s| (0, 0, 0, gN_3, gN_4) / |gN_v|)` (no normalised part where
/// `|gN_v| = 0`) and, for `TimeToGo`, `v_bar = -scale r d_0` (overwriting `v`, which holds `N`).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn residual_and_adjoint<T: Real>(
    output: Output,
    x: &[T],
    v: &mut [T],
    gx: &[T],
    d: &[T],
    c: &[T],
    n: usize,
    scale: f64,
    gx_bar: &mut [T],
) -> f64 {
    let mut sum = 0.0f64;
    for i in 0..n {
        let g = &gx[i * INPUTS..(i + 1) * INPUTS];
        let dd = &d[i * INPUTS..(i + 1) * INPUTS];
        let norm = g[3].hypot(g[4]);
        let lin: T = (0..INPUTS).map(|k| g[k] * dd[k]).sum();
        let (sf, r) = match output {
            Output::Value => (T::one(), lin - norm + c[i]),
            Output::TimeToGo { horizon } => {
                let sf = T::of(horizon) - x[i * INPUTS];
                (sf, sf * lin - sf.abs() * norm - v[i] * dd[0] + c[i])
            }
        };
        sum += r.as_f64() * r.as_f64();
        let sr = T::of(scale) * r;
        if let Output::TimeToGo { .. } = output {
            v[i] = -sr * dd[0];
        }
        let (srl, srn) = (sr * sf, sr * sf.abs());
        let gb = &mut gx_bar[i * INPUTS..(i + 1) * INPUTS];
        for k in 0..INPUTS {
            gb[k] = srl * dd[k];
        }
        if norm > T::zero() {
            gb[3] = gb[3] - srn * g[3] / norm;
            gb[4] = gb[4] - srn * g[4] / norm;
        }
    }
    sum
}

/// Seeds the reverse of the output layer `N = S_L W_1 + b_1` with `N_bar` (`n` values):
/// `S_L_hat += N_bar W_1^T`, `W_1_grad += S_L^T N_bar`, `b_1_grad += sum N_bar`.
#[inline(always)]
fn seed_output_adjoint<T: Real>(
    net: &DgmNet<T>,
    n: usize,
    s_top: &[T],
    v_bar: &[T],
    s_hat_top: &mut [T],
    grad: &mut [T],
) {
    let (w, lay) = (net.arch.width, &net.layout);
    let wf = &net.params[lay.wf..lay.wf + w];
    for i in 0..n {
        let vb = v_bar[i];
        let row = &mut s_hat_top[i * w..(i + 1) * w];
        for (o, wv) in row.iter_mut().zip(wf) {
            *o = *o + vb * *wv;
        }
        grad[lay.bf] = grad[lay.bf] + vb;
    }
    mm_at(n, w, 1, s_top, w, v_bar, 1, &mut grad[lay.wf..]);
}

#[derive(Clone, Copy, Debug)]
enum Part {
    Interior,
    Terminal,
}

/// The training loss `mean(r^2) + mean((V(T, s) - K(s))^2)` and its exact gradient with respect
/// to every parameter (written to `grad`, overwriting it). Deterministic: the same inputs give
/// bit-identical results whatever the number of threads.
pub fn loss_and_gradient<T: Real>(
    net: &DgmNet<T>,
    interior: &InteriorBatch<T>,
    terminal: &TerminalBatch<T>,
    grad: &mut [T],
) -> LossParts {
    let (ni, nt) = (interior.len(), terminal.len());
    let mut tasks: Vec<(Part, usize, usize)> = Vec::new();
    for s in (0..ni).step_by(CHUNK) {
        tasks.push((Part::Interior, s, (s + CHUNK).min(ni)));
    }
    for s in (0..nt).step_by(CHUNK) {
        tasks.push((Part::Terminal, s, (s + CHUNK).min(nt)));
    }
    let groups = GROUPS.min(tasks.len()).max(1);
    let per = tasks.len().div_ceil(groups);
    let plen = net.params.len();
    let (si, st) = (2.0 / ni.max(1) as f64, 2.0 / nt.max(1) as f64);
    let wt = Transposed::of(net);
    let partials: Vec<(f64, f64, Vec<T>)> = tasks
        .par_chunks(per.max(1))
        .map(|group| {
            let mut ws = Workspace::new(&net.arch, CHUNK);
            let mut g = zeros::<T>(plen);
            let job = Group {
                net,
                wt: &wt,
                interior,
                terminal,
                tasks: group,
                si,
                st,
            };
            let (li, lt) = job.run(&mut ws, &mut g);
            (li, lt, g)
        })
        .collect();
    grad.fill(T::zero());
    let (mut li, mut lt) = (0.0, 0.0);
    for (a, b, g) in partials {
        li += a;
        lt += b;
        for (o, v) in grad.iter_mut().zip(&g) {
            *o = *o + *v;
        }
    }
    LossParts {
        interior: li / ni.max(1) as f64,
        terminal: lt / nt.max(1) as f64,
    }
}

/// One fixed group of chunks of a batch, processed on one thread.
struct Group<'a, T> {
    net: &'a DgmNet<T>,
    wt: &'a Transposed<T>,
    interior: &'a InteriorBatch<T>,
    terminal: &'a TerminalBatch<T>,
    tasks: &'a [(Part, usize, usize)],
    si: f64,
    st: f64,
}

impl<T: Real> Group<'_, T> {
    /// Processes every chunk of the group: returns the interior and terminal squared-error sums
    /// and adds the group's gradient to `g`.
    fn run(&self, ws: &mut Workspace<T>, g: &mut [T]) -> (f64, f64) {
        #[cfg(target_arch = "x86_64")]
        if super::kernels::cpu::isa() == super::kernels::cpu::Isa::Avx512 {
            // SAFETY: AVX-512F was detected on this processor.
            return unsafe { self.run_avx512(ws, g) };
        }
        self.run_body(ws, g)
    }

    /// [`Group::run`] compiled for AVX-512: the passes are inlined here, so their elementwise
    /// loops vectorise 16 (f32) or 8 (f64) wide. The arithmetic is the same, element by element
    /// (no contraction into fused multiply-adds), so results do not depend on the build.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn run_avx512(&self, ws: &mut Workspace<T>, g: &mut [T]) -> (f64, f64) {
        self.run_body(ws, g)
    }

    #[inline(always)]
    fn run_body(&self, ws: &mut Workspace<T>, g: &mut [T]) -> (f64, f64) {
        let Group {
            net,
            wt,
            interior,
            terminal,
            tasks,
            si,
            st,
        } = *self;
        let w = net.arch.width;
        let (mut li, mut lt) = (0.0, 0.0);
        for &(part, s, e) in tasks {
            let n = e - s;
            match part {
                Part::Interior => {
                    let x = &interior.x[s * INPUTS..e * INPUTS];
                    forward(net, x, n, &mut ws.fwd);
                    input_gradient(net, wt, n, &ws.fwd, &mut ws.bwd);
                    li += residual_and_adjoint(
                        net.arch.output,
                        x,
                        &mut ws.fwd.v,
                        &ws.bwd.gx,
                        &interior.d[s * INPUTS..e * INPUTS],
                        &interior.c[s..e],
                        n,
                        si,
                        &mut ws.adj.gx_bar,
                    );
                    reverse_input_gradient(net, n, &ws.fwd, &ws.bwd, &mut ws.adj, g);
                    if let Output::TimeToGo { .. } = net.arch.output {
                        // ws.fwd.v now holds N_bar = -scale r d_0.
                        let top = net.layout.layers.len();
                        seed_output_adjoint(
                            net,
                            n,
                            &ws.fwd.s[top],
                            &ws.fwd.v,
                            &mut ws.adj.s_hat[top],
                            g,
                        );
                    }
                    reverse_forward(net, wt, x, n, &ws.fwd, &mut ws.adj, true, g);
                }
                Part::Terminal => {
                    let x = &terminal.x[s * INPUTS..e * INPUTS];
                    forward(net, x, n, &mut ws.fwd);
                    // e = s N - K (s from the output form); loss += e^2; N_bar = 2 e s / N_t.
                    let top = net.layout.layers.len();
                    for i in 0..n {
                        let sf = T::of(net.arch.output.scale(x[i * INPUTS].as_f64()));
                        let err = sf * ws.fwd.v[i] - terminal.target[s + i];
                        lt += err.as_f64() * err.as_f64();
                        ws.fwd.v[i] = T::of(st) * err * sf; // reuse as N_bar
                    }
                    ws.adj.s_hat[top][..n * w].fill(T::zero());
                    seed_output_adjoint(
                        net,
                        n,
                        &ws.fwd.s[top],
                        &ws.fwd.v,
                        &mut ws.adj.s_hat[top],
                        g,
                    );
                    reverse_forward(net, wt, x, n, &ws.fwd, &mut ws.adj, false, g);
                }
            }
        }
        (li, lt)
    }
}

/// The loss alone (forward and input-gradient passes only).
pub fn loss<T: Real>(
    net: &DgmNet<T>,
    interior: &InteriorBatch<T>,
    terminal: &TerminalBatch<T>,
) -> LossParts {
    let (ni, nt) = (interior.len(), terminal.len());
    let mut ws = Workspace::new(&net.arch, CHUNK);
    let wt = &Transposed::of(net);
    let (mut li, mut lt) = (0.0, 0.0);
    for s in (0..ni).step_by(CHUNK) {
        let e = (s + CHUNK).min(ni);
        let n = e - s;
        let x = &interior.x[s * INPUTS..e * INPUTS];
        forward(net, x, n, &mut ws.fwd);
        input_gradient(net, wt, n, &ws.fwd, &mut ws.bwd);
        li += residual_and_adjoint(
            net.arch.output,
            x,
            &mut ws.fwd.v,
            &ws.bwd.gx,
            &interior.d[s * INPUTS..e * INPUTS],
            &interior.c[s..e],
            n,
            0.0,
            &mut ws.adj.gx_bar,
        );
    }
    for s in (0..nt).step_by(CHUNK) {
        let e = (s + CHUNK).min(nt);
        let x = &terminal.x[s * INPUTS..e * INPUTS];
        forward(net, x, e - s, &mut ws.fwd);
        for i in 0..e - s {
            let sf = net.arch.output.scale(x[i * INPUTS].as_f64());
            let err = sf * ws.fwd.v[i].as_f64() - terminal.target[s + i].as_f64();
            lt += err * err;
        }
    }
    LossParts {
        interior: li / ni.max(1) as f64,
        terminal: lt / nt.max(1) as f64,
    }
}

/// Values and input gradients at many points (`x` is `n x 5`), in parallel over chunks of
/// `chunk` points. Returns `(V, dV/dX)` with `dV/dX` `n x 5`.
pub fn values_and_gradients<T: Real>(net: &DgmNet<T>, x: &[T], chunk: usize) -> (Vec<T>, Vec<T>) {
    let n = x.len() / INPUTS;
    let chunk = chunk.max(1);
    let mut v = zeros::<T>(n);
    let mut gx = zeros::<T>(n * INPUTS);
    let wt = Transposed::of(net);
    // One contiguous run of chunks per thread, each with one workspace (allocated once per
    // thread and call, not once per rayon job); every chunk is computed alone, so the result
    // does not depend on the split.
    let chunks = n.div_ceil(chunk);
    let per = chunks.div_ceil(rayon::current_num_threads().max(1)).max(1) * chunk;
    v.par_chunks_mut(per)
        .zip(gx.par_chunks_mut(per * INPUTS))
        .zip(x.par_chunks(per * INPUTS))
        .for_each(|((vp, gp), xp)| {
            let mut ws = Workspace::new(&net.arch, chunk);
            for ((vo, go), xi) in vp
                .chunks_mut(chunk)
                .zip(gp.chunks_mut(chunk * INPUTS))
                .zip(xp.chunks(chunk * INPUTS))
            {
                let m = vo.len();
                forward(net, xi, m, &mut ws.fwd);
                input_gradient(net, &wt, m, &ws.fwd, &mut ws.bwd);
                vo.copy_from_slice(&ws.fwd.v[..m]);
                go.copy_from_slice(&ws.bwd.gx[..m * INPUTS]);
                for i in 0..m {
                    let g = &mut go[i * INPUTS..(i + 1) * INPUTS];
                    net.arch.output.apply(xi[i * INPUTS], &mut vo[i], g);
                }
            }
        });
    (v, gx)
}

/// Values at many points (`x` is `n x 5`), in parallel over chunks.
pub fn values<T: Real>(net: &DgmNet<T>, x: &[T]) -> Vec<T> {
    let n = x.len() / INPUTS;
    let mut v = zeros::<T>(n);
    v.par_chunks_mut(CHUNK)
        .zip(x.par_chunks(CHUNK * INPUTS))
        .for_each_init(
            || Workspace::new(&net.arch, CHUNK),
            |ws, (vo, xi)| {
                let m = vo.len();
                forward(net, xi, m, &mut ws.fwd);
                for i in 0..m {
                    let sf = T::of(net.arch.output.scale(xi[i * INPUTS].as_f64()));
                    vo[i] = sf * ws.fwd.v[i];
                }
            },
        );
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::Architecture;
    use rand::{Rng, SeedableRng};

    fn random_net(arch: Architecture, seed: u64) -> DgmNet<f64> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut net = DgmNet::<f64>::glorot(arch, &mut rng);
        // Larger biases than Glorot's so every gate is exercised away from zero.
        for p in &mut net.params {
            *p *= 1.3;
        }
        net
    }

    fn random_batches(n: usize, seed: u64) -> (InteriorBatch<f64>, TerminalBatch<f64>) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut ib = InteriorBatch::default();
        let mut tb = TerminalBatch::default();
        for _ in 0..n {
            let x: [f64; 5] = std::array::from_fn(|_| rng.gen_range(-2.0..2.0));
            ib.x.extend_from_slice(&x);
            ib.d.extend((0..5).map(|_| rng.gen_range(-1.5..1.5)));
            ib.c.push(rng.gen_range(-1.0..1.0));
            tb.x.extend((0..5).map(|_| rng.gen_range(-2.0..2.0)));
            tb.target.push(rng.gen_range(-0.5..0.5));
        }
        (ib, tb)
    }

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / a.abs().max(b.abs()).max(1e-3)
    }

    #[test]
    fn input_gradient_matches_finite_differences() {
        for arch in [
            Architecture::default(),
            Architecture {
                width: 7,
                layers: 2,
                output: Output::Value,
            },
            Architecture {
                output: TIME_TO_GO,
                ..Architecture::default()
            },
        ] {
            let net = random_net(arch, 3);
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
            for _ in 0..20 {
                let t = rng.gen_range(-1.0..10.0);
                let s: [f64; 4] = std::array::from_fn(|_| rng.gen_range(-5.0..5.0));
                let (_, g) = net.value_and_gradient(&s, t);
                let x = [t, s[0], s[1], s[2], s[3]];
                for k in 0..5 {
                    let h = 1e-5;
                    let (mut xp, mut xm) = (x, x);
                    xp[k] += h;
                    xm[k] -= h;
                    let fd = (net.value(&[xp[1], xp[2], xp[3], xp[4]], xp[0])
                        - net.value(&[xm[1], xm[2], xm[3], xm[4]], xm[0]))
                        / (2.0 * h);
                    assert!(
                        rel(fd, g[k]) < 1e-6,
                        "{arch:?} input {k}: fd {fd} vs {}",
                        g[k]
                    );
                }
            }
        }
    }

    const TIME_TO_GO: Output = Output::TimeToGo { horizon: 1.5 };

    fn check_all_parameter_gradients(arch: Architecture, n: usize, every: usize) {
        let mut net = random_net(arch, 5);
        let (ib, tb) = random_batches(n, 9);
        let mut grad = vec![0.0; net.params.len()];
        let l0 = loss_and_gradient(&net, &ib, &tb, &mut grad);
        let l1 = loss(&net, &ib, &tb);
        assert!((l0.total() - l1.total()).abs() < 1e-12 * l1.total().max(1.0));
        let mut worst = 0.0f64;
        for i in (0..net.params.len()).step_by(every) {
            let p = net.params[i];
            // Five-point stencil: truncation O(h^4), round-off O(eps L / h), both ~1e-12 here.
            let h = 1e-3 * p.abs().max(0.1);
            let mut at = |v: f64| {
                net.params[i] = v;
                loss(&net, &ib, &tb).total()
            };
            let fd =
                (8.0 * (at(p + h) - at(p - h)) - (at(p + 2.0 * h) - at(p - 2.0 * h))) / (12.0 * h);
            net.params[i] = p;
            let scale = grad.iter().fold(0.0f64, |m, g| m.max(g.abs()));
            let err = (fd - grad[i]).abs() / grad[i].abs().max(1e-4 * scale);
            worst = worst.max(err);
            assert!(
                err < 1e-6,
                "{arch:?} parameter {i}: fd {fd} vs analytic {}",
                grad[i]
            );
        }
        assert!(worst < 1e-6);
    }

    #[test]
    fn every_parameter_gradient_matches_finite_differences_small_net() {
        // Every parameter of a small network; chunks are crossed (n > CHUNK).
        check_all_parameter_gradients(
            Architecture {
                width: 6,
                layers: 2,
                output: Output::Value,
            },
            CHUNK + 9,
            1,
        );
    }

    #[test]
    fn every_parameter_gradient_matches_finite_differences_time_to_go() {
        // V = (T - t) N with T = 1.5 inside the sampled times [-2, 2]: both signs of T - t, and
        // terminal points away from T so the terminal term is not identically zero.
        check_all_parameter_gradients(
            Architecture {
                width: 6,
                layers: 2,
                output: TIME_TO_GO,
            },
            CHUNK + 9,
            1,
        );
    }

    #[test]
    fn time_to_go_output_is_zero_at_the_horizon_and_scales_the_raw_network() {
        let raw = random_net(Architecture::default(), 8);
        let net = DgmNet {
            arch: Architecture {
                output: TIME_TO_GO,
                ..raw.arch
            },
            ..raw.clone()
        };
        let s = [1.0, -2.0, 0.5, 0.25];
        assert_eq!(net.value(&s, 1.5), 0.0);
        let (n, gn) = raw.value_and_gradient(&s, 0.25);
        let (v, gv) = net.value_and_gradient(&s, 0.25);
        assert!((v - 1.25 * n).abs() < 1e-14);
        assert!((gv[0] - (1.25 * gn[0] - n)).abs() < 1e-14);
        assert!((gv[3] - 1.25 * gn[3]).abs() < 1e-14);
        // The residual of the time-to-go loss is the plain residual of V.
        let (ib, tb) = random_batches(50, 3);
        let l = loss(&net, &ib, &tb).interior;
        let mut want = 0.0;
        for i in 0..50 {
            let x = &ib.x[i * 5..i * 5 + 5];
            let (_, g) = net.value_and_gradient(&[x[1], x[2], x[3], x[4]], x[0]);
            let d = &ib.d[i * 5..i * 5 + 5];
            let r: f64 = (0..5).map(|k| g[k] * d[k]).sum::<f64>() - g[3].hypot(g[4]) + ib.c[i];
            want += r * r / 50.0;
        }
        assert!(rel(l, want) < 1e-12, "{l} vs {want}");
    }

    #[test]
    fn parameter_gradients_match_finite_differences_default_net() {
        // Every 37th parameter of the default network (all tensors are visited).
        check_all_parameter_gradients(Architecture::default(), 12, 37);
    }

    #[test]
    fn gradient_is_independent_of_thread_count() {
        let net = random_net(Architecture::default(), 1);
        let (ib, tb) = random_batches(700, 2);
        let mut g1 = vec![0.0; net.params.len()];
        let mut g2 = g1.clone();
        let pool1 = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let pool2 = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let a = pool1.install(|| loss_and_gradient(&net, &ib, &tb, &mut g1));
        let b = pool2.install(|| loss_and_gradient(&net, &ib, &tb, &mut g2));
        assert_eq!(a, b);
        assert_eq!(g1, g2);
    }

    #[test]
    fn batched_values_match_single_points() {
        let mut net = random_net(Architecture::default(), 4);
        net.arch.output = TIME_TO_GO;
        let (ib, _) = random_batches(300, 6);
        let (v, g) = values_and_gradients(&net, &ib.x, 64);
        let v2 = values(&net, &ib.x);
        for i in [0, 77, 299] {
            let x = &ib.x[i * 5..i * 5 + 5];
            let (v1, g1) = net.value_and_gradient(&[x[1], x[2], x[3], x[4]], x[0]);
            assert!((v[i] - v1).abs() < 1e-12 && (v2[i] - v1).abs() < 1e-12);
            for k in 0..5 {
                assert!((g[i * 5 + k] - g1[k]).abs() < 1e-12);
            }
        }
    }
}
