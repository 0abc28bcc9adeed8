//! The control query: `V` and `dV/dX` at one point, in f64, as fast as one core allows. This is
//! the path of [`crate::control::policy::DgmPolicy`], hence of `plan`, `evaluate` and
//! `reproduce`.
//!
//! The maths are those of [`super::engine::forward`] and [`super::engine::input_gradient`] for
//! one point; what differs is the data layout and the kernels:
//! - the three gates `z, g, r` of a DGM layer are stored side by side, `Wzgr = [Wz | Wg | Wr]`
//!   (`width x 3 width`) and `U = [Uz | Ug | Ur | Uh]` (`5 x 4 width`), so each layer is one
//!   row accumulation `pre += s_i Wzgr[i, :]` in the forward pass; the reverse pass accumulates
//!   rows of the stored transposes, `sigma += dz_j Wzgr^T[j, :]` (dot products along rows
//!   vectorise poorly at width 50): every pass walks its weights in memory order (about 540 kB
//!   at the default size, which stays in L2);
//! - `tanh` is the branch-free [`tanh_f64`] (absolute error below `1e-15`) instead of one libm
//!   call per unit, and the row products are [`super::kernels::rows`];
//! - the pass is compiled three times (AVX-512, AVX2 + FMA, and plain x86-64 / other targets)
//!   and picked by [`isa`], so one binary runs anywhere.

use super::kernels::cpu::{Isa, isa};
use super::kernels::madd;
use super::kernels::pack::{side_by_side, stacked_transposes};
use super::kernels::rows::{Weights, dot, dot_row, rows};
use super::kernels::tanh::tanh_f64;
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
        let weights = |a: Vec<f64>| Weights::new(a, f32s);
        let lay = &net.layout;
        let layers = lay
            .layers
            .iter()
            .map(|lo| QueryLayer {
                u: weights(side_by_side(&p, &lo.u, w, 0..INPUTS)),
                b: side_by_side(&p, &lo.b, w, 0..1),
                wzgr: weights(side_by_side(&p, &lo.w[..3], w, 0..w)),
                wh: weights(side_by_side(&p, &lo.w[3..], w, 0..w)),
                wzgr_t: weights(stacked_transposes(&p, &lo.w[..3], w, w)),
                wh_t: weights(stacked_transposes(&p, &lo.w[3..], w, w)),
            })
            .collect();
        QueryNet {
            width: w,
            output: net.arch.output,
            w0: weights(side_by_side(&p, &[lay.w0], w, 0..INPUTS)),
            b0: side_by_side(&p, &[lay.b0], w, 0..1),
            layers,
            wf: side_by_side(&p, &[lay.wf], w, 0..1),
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

/// The build of [`kernel`] for this processor ([`isa`]).
fn select() -> Kernel {
    match isa() {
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
    isa().name()
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::*;
    /// `$name`: [`kernel`] with FMA rows, compiled for `$features` (`$avx512`: 512-bit rows).
    macro_rules! compiled_for {
        ($name:ident, $features:literal, $avx512:literal) => {
            #[target_feature(enable = $features)]
            pub(super) unsafe fn $name(
                n: &QueryNet,
                x: &[f64; INPUTS],
                w: &mut QueryWorkspace,
            ) -> (f64, [f64; INPUTS]) {
                kernel::<true, $avx512>(n, x, w)
            }
        };
    }
    compiled_for!(avx512, "avx512f,avx512vl,avx2,fma", true);
    compiled_for!(avx2, "avx2,fma", false);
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
        tanh_f64::<F>(s0);
    }
    for (l, lay) in net.layers.iter().enumerate() {
        let (s_lo, s_hi) = ws.s.split_at_mut(l + 1);
        let (s, s_next) = (&s_lo[l], &mut s_hi[0]);
        let gates = &mut ws.gates[l];
        // (z, g, r, h)_pre = X U + b; (z, g, r)_pre += S Wzgr
        gates.copy_from_slice(&lay.b);
        rows::<F, A>(x, &lay.u, gates);
        rows::<F, A>(s, &lay.wzgr, &mut gates[..3 * w]);
        tanh_f64::<F>(&mut gates[..3 * w]);
        // Q = S R; h_pre += Q Wh; H = tanh
        let (zgr, h) = gates.split_at_mut(3 * w);
        for i in 0..w {
            ws.q[i] = s[i] * zgr[2 * w + i];
        }
        rows::<F, A>(&ws.q, &lay.wh, h);
        tanh_f64::<F>(h);
        // S' = (1 - G) H + Z S
        for i in 0..w {
            s_next[i] = madd::<f64, F>(1.0 - zgr[w + i], h[i], zgr[i] * s[i]);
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
            ws.sig_next[i] = madd::<f64, F>(sp[i], z[i], ws.q[i] * r[i]);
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
