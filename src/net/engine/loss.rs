//! The training loss (mean squared HJB residual on interior points plus mean squared terminal
//! value, eq. 9) and its gradient over a batch, in fixed groups of chunks summed in a fixed
//! order (results independent of the thread count).

use super::*;

/// Interior (collocation) points with the coefficients of their HJB residual
/// `r = g . d - a |(g_j, g_{j+1})| + c` in the network's units (see
/// [`crate::model::problem::SurrogateProblem::residual_coefficients`] and
/// [`crate::net::Normalisation::residual_direction`]); `j` is [`InteriorBatch::control`].
#[derive(Debug, Clone)]
pub struct InteriorBatch<T> {
    /// Inputs `(t, x, y, vx, vy)`, `n x 5`.
    pub x: Vec<T>,
    /// Directions `d`, `n x 5`.
    pub d: Vec<T>,
    /// Constants `c` (the running cost), `n`.
    pub c: Vec<T>,
    /// The control's gain `a` that multiplies `|(g_j, g_{j+1})|`: the thrust (1 in the paper's
    /// units) or a kinematic vehicle's speed, in the network's units.
    pub gain: T,
    /// The input index `j` of the pair the control drives: 3 (`vx, vy`: the dynamic
    /// vehicle) or 1 (`x, y`: the kinematic vehicle).
    pub control: usize,
}

impl<T: Real> Default for InteriorBatch<T> {
    fn default() -> Self {
        InteriorBatch {
            x: Vec::new(),
            d: Vec::new(),
            c: Vec::new(),
            gain: T::one(),
            control: 3,
        }
    }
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
/// residual of `V = s N` is
/// `r = s gN . d - a |s| |(gN_j, gN_{j+1})| - [TimeToGo] N d_0 + c` (as
/// `dV/ds = s dN/ds` and `dV/dt = s dN/dt - N`; `a` the batch's gain, `j` its control pair:
/// 3 for the dynamic vehicle, 1 for the kinematic). Fills the adjoints of
/// `scale r^2 / 2`: `gx_bar = scale r (s d - a |s| e_j(gN_j, gN_{j+1}) / |gN_u|)` (the pair's
/// components in slots `j, j+1`; no normalised part where `|gN_u| = 0`) and, for `TimeToGo`,
/// `v_bar = dr/dN scale r = -scale r d_0` (overwriting `v`, which holds `N`; [`seeds_output`]).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn residual_and_adjoint<T: Real>(
    output: Output,
    x: &[T],
    v: &mut [T],
    gx: &[T],
    d: &[T],
    c: &[T],
    (thrust, j): (T, usize),
    n: usize,
    scale: f64,
    gx_bar: &mut [T],
) -> f64 {
    let mut sum = 0.0f64;
    for i in 0..n {
        let g = &gx[i * INPUTS..(i + 1) * INPUTS];
        let dd = &d[i * INPUTS..(i + 1) * INPUTS];
        let norm = thrust * g[j].hypot(g[j + 1]);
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
        match output {
            Output::TimeToGo { .. } => v[i] = -sr * dd[0],
            Output::Value => {}
        }
        let (srl, srn) = (sr * sf, sr * sf.abs());
        let gb = &mut gx_bar[i * INPUTS..(i + 1) * INPUTS];
        for k in 0..INPUTS {
            gb[k] = srl * dd[k];
        }
        if norm > T::zero() {
            // d(a |g_u|)/dg_j = a^2 g_j / (a |g_u|) (in this order of operations, so that
            // a = 1 gives the same bits as the unscaled residual).
            let sa = srn * thrust * thrust;
            gb[j] = gb[j] - sa * g[j] / norm;
            gb[j + 1] = gb[j + 1] - sa * g[j + 1] / norm;
        }
    }
    sum
}

/// Seeds the reverse of the output layer `N = S_L W_1 + b_1` with `N_bar` (`n` values, held
/// in `ws.fwd.v`): `S_L_hat += N_bar W_1^T`, `W_1_grad += S_L^T N_bar`, `b_1_grad += sum N_bar`.
#[inline(always)]
fn seed_output_adjoint<T: Real>(net: &DgmNet<T>, n: usize, ws: &mut Workspace<T>, grad: &mut [T]) {
    let (w, lay) = (net.arch.width, &net.layout);
    let top = lay.layers.len();
    let (s_top, v_bar) = (&ws.fwd.s[top], &ws.fwd.v);
    let s_hat_top = &mut ws.adj.s_hat[top];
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

/// Whether the residual depends on the network's output `N` itself, not only on its input
/// gradient (the time-to-go output): its interior adjoint then seeds the output layer too.
fn seeds_output(output: Output) -> bool {
    matches!(output, Output::TimeToGo { .. })
}

#[derive(Clone, Copy, Debug)]
enum Part {
    Interior,
    Terminal,
}

/// The buffers of [`loss_and_gradient_in`], kept from one training step to the next: a
/// [`Workspace`] per worker thread and a gradient per group of chunks, in place of a new
/// workspace (tapes for [`CHUNK`] points) and gradient for every group at every step: a batch
/// of a few thousand points has groups of one chunk each.
#[derive(Debug, Default)]
pub struct LossBuffers<T> {
    /// The architecture and number of parameters the buffers were made for.
    shape: Option<(crate::net::Architecture, usize)>,
    /// Per worker thread of the pool (by [`rayon::current_thread_index`]): its workspace.
    workspaces: Vec<std::sync::Mutex<Workspace<T>>>,
    /// Per group: its gradient.
    grads: Vec<Vec<T>>,
}

impl<T: Real> LossBuffers<T> {
    /// Buffers for `groups` groups of `net`'s architecture on the current pool's threads
    /// (made anew for another architecture).
    fn reserve(&mut self, net: &DgmNet<T>, groups: usize) {
        let shape = (net.arch, net.params.len());
        if self.shape != Some(shape) {
            *self = LossBuffers {
                shape: Some(shape),
                ..LossBuffers::default()
            };
        }
        while self.workspaces.len() < rayon::current_num_threads() {
            let ws = Workspace::new(&net.arch, CHUNK);
            self.workspaces.push(std::sync::Mutex::new(ws));
        }
        while self.grads.len() < groups {
            self.grads.push(zeros(shape.1));
        }
    }
}

/// [`loss_and_gradient_in`] with buffers of its own.
pub fn loss_and_gradient<T: Real>(
    net: &DgmNet<T>,
    interior: &InteriorBatch<T>,
    terminal: &TerminalBatch<T>,
    grad: &mut [T],
) -> LossParts {
    loss_and_gradient_in(&mut LossBuffers::default(), net, interior, terminal, grad)
}

/// The training loss `mean(r^2) + mean((V(T, s) - K(s))^2)` and its exact gradient with respect
/// to every parameter (written to `grad`, overwriting it), in the buffers `buffers` (made or
/// grown here as needed). Deterministic: the same inputs give bit-identical results whatever
/// the number of threads and whatever the buffers held before (every pass writes what it
/// reads; each group's gradient starts from zero).
pub fn loss_and_gradient_in<T: Real>(
    buffers: &mut LossBuffers<T>,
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
    let (si, st) = (2.0 / ni.max(1) as f64, 2.0 / nt.max(1) as f64);
    let wt = Transposed::of(net);
    let used = tasks.len().div_ceil(per.max(1));
    buffers.reserve(net, used);
    let workspaces = &buffers.workspaces;
    let grads = &mut buffers.grads[..used];
    let sums: Vec<(f64, f64)> = tasks
        .par_chunks(per.max(1))
        .zip(grads.par_iter_mut())
        .map(|(group, g)| {
            g.fill(T::zero());
            // This thread's workspace (a fresh one should it be in use: the passes spawn no
            // rayon work, so a thread never holds it twice).
            let thread = rayon::current_thread_index().unwrap_or(0);
            let mut guard = match workspaces[thread % workspaces.len()].try_lock() {
                Ok(g) => Some(g),
                Err(std::sync::TryLockError::Poisoned(p)) => Some(p.into_inner()),
                Err(std::sync::TryLockError::WouldBlock) => None,
            };
            let mut fresh = None;
            let ws = match guard.as_deref_mut() {
                Some(ws) => ws,
                None => fresh.insert(Workspace::new(&net.arch, CHUNK)),
            };
            let job = Group {
                net,
                wt: &wt,
                interior,
                terminal,
                tasks: group,
                si,
                st,
            };
            job.run(ws, g)
        })
        .collect();
    grad.fill(T::zero());
    let (mut li, mut lt) = (0.0, 0.0);
    for ((a, b), g) in sums.into_iter().zip(grads.iter()) {
        li += a;
        lt += b;
        for (o, v) in grad.iter_mut().zip(g) {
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
        if crate::net::kernels::cpu::isa() == crate::net::kernels::cpu::Isa::Avx512 {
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
                    li += interior_chunk(net, wt, interior, s..e, si, ws);
                    let x = &interior.x[s * INPUTS..e * INPUTS];
                    reverse_input_gradient(net, n, &ws.fwd, &ws.bwd, &mut ws.adj, g);
                    if seeds_output(net.arch.output) {
                        // ws.fwd.v now holds N_bar = dr/dN scale r.
                        seed_output_adjoint(net, n, ws, g);
                    }
                    reverse_forward(net, wt, x, n, &ws.fwd, &mut ws.adj, true, g);
                }
                Part::Terminal => {
                    let x = &terminal.x[s * INPUTS..e * INPUTS];
                    if settled_at_horizon(net, x, &terminal.target[s..e], &mut lt) {
                        continue;
                    }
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
                    seed_output_adjoint(net, n, ws, g);
                    reverse_forward(net, wt, x, n, &ws.fwd, &mut ws.adj, false, g);
                }
            }
        }
        (li, lt)
    }
}

/// The forward and input-gradient passes on the interior points `range` and their squared
/// residuals: returns their sum and leaves the adjoints of `scale r^2 / 2` in `ws.adj.gx_bar`
/// (and, for the time-to-go output, in `ws.fwd.v`) as [`residual_and_adjoint`] does.
#[inline(always)]
fn interior_chunk<T: Real>(
    net: &DgmNet<T>,
    wt: &Transposed<T>,
    interior: &InteriorBatch<T>,
    range: std::ops::Range<usize>,
    scale: f64,
    ws: &mut Workspace<T>,
) -> f64 {
    let (s, e) = (range.start, range.end);
    let n = e - s;
    let x = &interior.x[s * INPUTS..e * INPUTS];
    forward(net, x, n, &mut ws.fwd);
    input_gradient(net, wt, n, &ws.fwd, &mut ws.bwd);
    residual_and_adjoint(
        net.arch.output,
        x,
        &mut ws.fwd.v,
        &ws.bwd.gx,
        &interior.d[s * INPUTS..e * INPUTS],
        &interior.c[s..e],
        (interior.gain, interior.control),
        n,
        scale,
        &mut ws.adj.gx_bar,
    )
}

/// Whether the terminal points `x` (`n x 5`, targets `k`) have errors that the output form
/// fixes: every point's factor `s(t)` of [`crate::net::Output::scale`] is 0 (a time-to-go
/// output at the horizon, `V(T, s) = 0 N`), so each error `s N - K` is `-K` whatever the
/// weights. Such a chunk adds `K^2` per point to the squared-error sum `sum` (here, in the
/// order the passes would) and nothing to the gradient, and its passes are skipped.
fn settled_at_horizon<T: Real>(net: &DgmNet<T>, x: &[T], k: &[T], sum: &mut f64) -> bool {
    let settled = (x.chunks_exact(INPUTS)).all(|p| net.arch.output.scale(p[0].as_f64()) == 0.0);
    if settled {
        for k in k {
            *sum += k.as_f64() * k.as_f64();
        }
    }
    settled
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
        li += interior_chunk(net, wt, interior, s..(s + CHUNK).min(ni), 0.0, &mut ws);
    }
    for s in (0..nt).step_by(CHUNK) {
        let e = (s + CHUNK).min(nt);
        let x = &terminal.x[s * INPUTS..e * INPUTS];
        if settled_at_horizon(net, x, &terminal.target[s..e], &mut lt) {
            continue;
        }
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

#[cfg(test)]
mod tests {
    use super::super::tests::{random_batches, random_net, rel};
    use super::*;
    use crate::net::Architecture;

    /// Buffers kept from call to call give the bits of fresh ones: for batches of other sizes
    /// (fewer groups, a short last chunk, then more), after another architecture, and on
    /// pools of one and two threads.
    #[test]
    fn kept_buffers_give_the_bits_of_fresh_ones() {
        let wide = random_net(Architecture::default(), 3);
        let narrow = random_net(
            Architecture {
                width: 12,
                layers: 2,
                ..Architecture::default()
            },
            4,
        );
        let mut buffers = LossBuffers::default();
        for threads in [2, 1] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            for (net, n, seed) in [(&wide, 1000, 5), (&wide, 300, 6), (&narrow, 700, 7)] {
                let (ib, tb) = random_batches(n, seed);
                let mut fresh = vec![0.0; net.params.len()];
                let mut kept = vec![1.0; net.params.len()];
                let a = pool.install(|| loss_and_gradient(net, &ib, &tb, &mut fresh));
                let b =
                    pool.install(|| loss_and_gradient_in(&mut buffers, net, &ib, &tb, &mut kept));
                assert_eq!(a, b, "{threads} threads, {n} points");
                assert_eq!(fresh, kept, "{threads} threads, {n} points");
            }
        }
    }

    /// A time-to-go output is 0 at the horizon whatever the weights: terminal points there add
    /// their targets' mean square to the loss and nothing to the gradient (their passes are
    /// skipped); a chunk with one point before the horizon is computed in full.
    #[test]
    fn terminal_points_at_a_time_to_go_horizon_add_only_their_targets() {
        let horizon = 1.5;
        let arch = Architecture {
            output: crate::net::Output::TimeToGo { horizon },
            ..Architecture::default()
        };
        let net = random_net(arch, 8);
        let (ib, mut tb) = random_batches(300, 9);
        for p in tb.x.chunks_exact_mut(INPUTS) {
            p[0] = horizon;
        }
        let n = net.params.len();
        let (mut with, mut without) = (vec![0.0; n], vec![0.0; n]);
        let all = loss_and_gradient(&net, &ib, &tb, &mut with);
        let alone = loss_and_gradient(&net, &ib, &TerminalBatch::default(), &mut without);
        assert_eq!(all.interior, alone.interior);
        assert_eq!(with, without);
        let mean_square = tb.target.iter().map(|k| k * k).sum::<f64>() / 300.0;
        assert!(mean_square > 0.01);
        assert!((all.terminal - mean_square).abs() <= 1e-15 * mean_square);
        let alone_loss = loss(&net, &ib, &tb);
        assert!(rel(alone_loss.interior, all.interior) < 1e-12);
        assert!(rel(alone_loss.terminal, all.terminal) < 1e-12);
        // One point of the first chunk half-way to the horizon: that chunk is the network's.
        tb.x[0] = horizon - 0.5;
        let mut moved = vec![0.0; n];
        let some = loss_and_gradient(&net, &ib, &tb, &mut moved);
        assert_ne!(moved, without);
        assert_ne!(some.terminal, all.terminal);
        assert!(rel(loss(&net, &ib, &tb).terminal, some.terminal) < 1e-12);
    }
}
