//! The reverse passes through the input-gradient pass and through the forward pass: the
//! gradient of the loss with respect to every parameter (reverse over reverse); formulas beside
//! the code.

use super::*;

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
        let [zb, s0, sig0] = heads!(nw; zb, s0, sig0);
        let [sigbar, sh0] = heads_mut!(nw; sigbar, sh0);
        for i in 0..nw {
            sigbar[i] = zb[i] * (one - s0[i] * s0[i]);
            sh0[i] = -two * zb[i] * sig0[i] * s0[i];
        }
    }
    for (l, lo) in lay.layers.iter().enumerate() {
        let (s, [z, g, r, h, _]) = (&f.s[l], f.gates.layer(l));
        let ([dz, dg, dr, dh, dq], sp) = (b.d.layer(l), &b.sig[l + 1]);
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
            let [rb, r, sigbar, dq, s] = heads!(nw; rb, r, sigbar, dq, s);
            let [r_hat, qb, s_hat] = heads_mut!(nw; r_hat, qb, s_hat);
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
            let [z, g, h, zb, gbr, hb, sp, s, sigbar] =
                heads!(nw; z, g, h, zb, gbr, hb, sp, s, sigbar);
            let [z_hat, g_hat, h_hat, s_hat, sigbar_next] =
                heads_mut!(nw; z_hat, g_hat, h_hat, s_hat, sigbar_next);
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
        let (s, [z, g, r, h, q]) = (&f.s[l], f.gates.layer(l));
        let (sh_lo, sh_hi) = a.s_hat.split_at_mut(l + 1);
        let (s_hat, sp_hat) = (&mut sh_lo[l], &sh_hi[0]);
        let (xh, xg, xz, xr) = (&a.h_hat[l], &a.g_hat[l], &a.z_hat[l], &a.r_hat[l]);
        // From S' = (1 - G) H + Z S: H_hat += S'_hat (1 - G); G_hat -= S'_hat H; Z_hat += S'_hat S;
        // S_hat += S'_hat Z. Then a_* = *_hat (1 - *^2) (tanh').
        {
            let nw = n * w;
            let [xh, xg, xz, sp_hat, g, h, s, z] = heads!(nw; xh, xg, xz, sp_hat, g, h, s, z);
            let [s_hat, ah, ag, az] = heads_mut!(nw; s_hat, ah, ag, az);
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
            let [qh, r, s, xr] = heads!(nw; qh, r, s, xr);
            let [s_hat, ar] = heads_mut!(nw; s_hat, ar);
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
        let [sh0, s0] = heads!(nw; sh0, s0);
        let [az] = heads_mut!(nw; az);
        for i in 0..nw {
            az[i] = sh0[i] * (one - s0[i] * s0[i]);
        }
    }
    mm_at(n, INPUTS, w, x, INPUTS, az, w, &mut grad[lay.w0..]);
    colsum_acc(n, w, az, &mut grad[lay.b0..]);
}
