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

/// `heads!(len; a, b, ...)`: `[&a[..len], &b[..len], ...]`, slices of one known length, so that
/// the element-wise loops over them compile without bounds checks. A macro rather than a
/// function so that no call can stand between the slicing and the loop.
macro_rules! heads {
    ($len:expr; $($b:ident),+) => {
        [$(&$b[..$len]),+]
    };
}

/// [`heads!`] for buffers written: `[&mut a[..len], ...]`.
macro_rules! heads_mut {
    ($len:expr; $($b:ident),+) => {
        [$(&mut $b[..$len]),+]
    };
}

mod forward;
mod loss;
mod reverse;

pub use forward::{forward, input_gradient};
pub use loss::{
    InteriorBatch, LossBuffers, LossParts, TerminalBatch, loss, loss_and_gradient,
    loss_and_gradient_in,
};
pub use reverse::{reverse_forward, reverse_input_gradient};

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

/// One matrix per DGM layer, `cap x width`, for each of the gates `Z, G, R, H` and the
/// product `Q = S*R` (the forward values), or for their pre-activation adjoints
/// `dz, dg, dr, dh, dQ` (the input-gradient pass).
#[derive(Debug, Clone)]
pub struct Gates<T> {
    /// `Z` (or `dz`).
    pub z: Vec<Vec<T>>,
    /// `G` (or `dg`).
    pub g: Vec<Vec<T>>,
    /// `R` (or `dr`).
    pub r: Vec<Vec<T>>,
    /// `H` (or `dh`).
    pub h: Vec<Vec<T>>,
    /// `Q` (or `dQ`).
    pub q: Vec<Vec<T>>,
}

impl<T: Real> Gates<T> {
    /// Zeroed matrices of `len` entries for `layers` layers.
    fn zeros(layers: usize, len: usize) -> Self {
        let mats = || (0..layers).map(|_| zeros(len)).collect::<Vec<_>>();
        Gates {
            z: mats(),
            g: mats(),
            r: mats(),
            h: mats(),
            q: mats(),
        }
    }

    /// Layer `l`'s `[Z, G, R, H, Q]`.
    #[inline(always)]
    pub fn layer(&self, l: usize) -> [&[T]; 5] {
        [&self.z[l], &self.g[l], &self.r[l], &self.h[l], &self.q[l]]
    }
}

/// Values of the forward pass, kept for the reverse passes.
#[derive(Debug, Clone)]
pub struct ForwardTape<T> {
    /// `S_l`, `l = 0..=L` (`S_0` is the initial layer's output), each `cap x width`.
    pub s: Vec<Vec<T>>,
    /// Gates `Z, G, R, H` and `Q = S*R` of each DGM layer.
    pub gates: Gates<T>,
    /// Output `V`, one per point.
    pub v: Vec<T>,
}

/// Values of the input-gradient pass.
#[derive(Debug, Clone)]
pub struct BackwardTape<T> {
    /// `sigma_l = dV/dS_l`, `l = 0..=L`.
    pub sig: Vec<Vec<T>>,
    /// Pre-activation adjoints `dz, dg, dr, dh` and `dQ` of each DGM layer.
    pub d: Gates<T>,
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
                gates: Gates::zeros(l, cap * w),
                v: zeros(cap),
            },
            bwd: BackwardTape {
                sig: mats(l + 1),
                d: Gates::zeros(l, cap * w),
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

    pub(super) fn random_net(arch: Architecture, seed: u64) -> DgmNet<f64> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut net = DgmNet::<f64>::glorot(arch, &mut rng);
        // Larger biases than Glorot's so every gate is exercised away from zero.
        for p in &mut net.params {
            *p *= 1.3;
        }
        net
    }

    pub(super) fn random_batches(n: usize, seed: u64) -> (InteriorBatch<f64>, TerminalBatch<f64>) {
        random_batches_on(n, seed, 3)
    }

    /// Random batches whose control drives the input pair `control` (3: dynamic, 1: kinematic).
    fn random_batches_on(
        n: usize,
        seed: u64,
        control: usize,
    ) -> (InteriorBatch<f64>, TerminalBatch<f64>) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        // A gain other than 1, so its factor in the residual and adjoint is checked too.
        let mut ib = InteriorBatch {
            gain: 0.7,
            control,
            ..InteriorBatch::default()
        };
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

    pub(super) fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / a.abs().max(b.abs()).max(1e-3)
    }

    #[test]
    fn input_gradient_matches_finite_differences() {
        for arch in crate::net::test_architectures(1.5) {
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
        check_all_parameter_gradients_on(arch, n, every, 3)
    }

    fn check_all_parameter_gradients_on(
        arch: Architecture,
        n: usize,
        every: usize,
        control: usize,
    ) {
        let mut net = random_net(arch, 5);
        let (ib, tb) = random_batches_on(n, 9, control);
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

    /// The kinematic vehicle's residual: the control's norm on the position pair `(g_1, g_2)`.
    #[test]
    fn every_parameter_gradient_matches_finite_differences_kinematic_pair() {
        for output in [Output::Value, TIME_TO_GO] {
            check_all_parameter_gradients_on(
                Architecture {
                    width: 6,
                    layers: 2,
                    output,
                },
                CHUNK + 9,
                1,
                1,
            );
        }
    }

    /// The interior loss is the mean of `r^2`, `r = g . d - a |g_v| + c`, computed here from
    /// the network's input gradient point by point.
    #[test]
    fn interior_loss_is_the_mean_squared_residual() {
        for output in [Output::Value, TIME_TO_GO] {
            let mut net = random_net(Architecture::default(), 8);
            net.arch.output = output;
            let (ib, tb) = random_batches(50, 3);
            let l = loss(&net, &ib, &tb).interior;
            let mut want = 0.0;
            for i in 0..50 {
                let x = &ib.x[i * 5..i * 5 + 5];
                let (_, g) = net.value_and_gradient(&[x[1], x[2], x[3], x[4]], x[0]);
                let d = &ib.d[i * 5..i * 5 + 5];
                let r: f64 =
                    (0..5).map(|k| g[k] * d[k]).sum::<f64>() - ib.gain * g[3].hypot(g[4]) + ib.c[i];
                want += r * r / 50.0;
            }
            assert!(rel(l, want) < 1e-12, "{output:?}: {l} vs {want}");
        }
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
        // The time-to-go loss's residual is the plain residual of V: checked for both outputs
        // by `interior_loss_is_the_mean_squared_residual`.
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
