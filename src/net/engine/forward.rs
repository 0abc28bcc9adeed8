//! The forward pass (values and the tape) and the input-gradient pass seeded with `dV = 1`
//! (the `dV/dX` the HJB residual needs), for a chunk of points; formulas beside the code.

use super::*;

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
        for (k, out) in [&mut f.gates.z[l], &mut f.gates.g[l], &mut f.gates.r[l]]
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
        let q = &mut f.gates.q[l];
        for ((qv, sv), rv) in q[..n * w]
            .iter_mut()
            .zip(&s[..n * w])
            .zip(&f.gates.r[l][..n * w])
        {
            *qv = *sv * *rv;
        }
        let h = &mut f.gates.h[l];
        let terms = [
            Term::new(x, INPUTS, INPUTS, &p[lo.u[3]..], w),
            Term::new(&q[..], w, w, &p[lo.w[3]..], w),
        ];
        mm_sum(n, w, &terms, h, Init::ColumnBias(&p[lo.b[3]..]));
        tanh_inplace(&mut h[..n * w]);
        // S' = (1 - G) * H + Z * S
        let (z, g) = (&f.gates.z[l], &f.gates.g[l]);
        {
            let nw = n * w;
            let [g, h, z, s] = heads!(nw; g, h, z, s);
            let [s_next] = heads_mut!(nw; s_next);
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
        let (s, [z, g, r, h, _]) = (&f.s[l], f.gates.layer(l));
        let (sig_lo, sig_hi) = b.sig.split_at_mut(l + 1);
        let (sig, sp) = (&mut sig_lo[l], &sig_hi[0]);
        // dz = sigma' S (1 - Z^2); dg = -sigma' H (1 - G^2); dh = sigma' (1 - G) (1 - H^2)
        let (dz, dg, dh) = (&mut b.d.z[l], &mut b.d.g[l], &mut b.d.h[l]);
        {
            let nw = n * w;
            let [sp, s, z, h, g] = heads!(nw; sp, s, z, h, g);
            let [dz, dg, dh] = heads_mut!(nw; dz, dg, dh);
            for i in 0..nw {
                let one = T::one();
                dz[i] = sp[i] * s[i] * (one - z[i] * z[i]);
                dg[i] = -sp[i] * h[i] * (one - g[i] * g[i]);
                dh[i] = sp[i] * (one - g[i]) * (one - h[i] * h[i]);
            }
        }
        // dQ = dh Wh^T; dr = dQ S (1 - R^2)
        mm(n, w, w, dh, w, &pt[lo.w[3]..], &mut b.d.q[l], false);
        let (dq, dr) = (&b.d.q[l], &mut b.d.r[l]);
        {
            let nw = n * w;
            let [dq, s, r] = heads!(nw; dq, s, r);
            let [dr] = heads_mut!(nw; dr);
            for i in 0..nw {
                dr[i] = dq[i] * s[i] * (T::one() - r[i] * r[i]);
            }
        }
        // sigma = sigma' Z + dQ R + dz Wz^T + dg Wg^T + dr Wr^T
        {
            let nw = n * w;
            let [sp, z, dq, r] = heads!(nw; sp, z, dq, r);
            let [sig] = heads_mut!(nw; sig);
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
        let [sig0, s0] = heads!(nw; sig0, s0);
        let [d0] = heads_mut!(nw; d0);
        for i in 0..nw {
            d0[i] = sig0[i] * (T::one() - s0[i] * s0[i]);
        }
    }
    mm(n, w, INPUTS, &b.d0, w, &pt[lay.w0..], &mut b.gx, true);
}
