//! Benchmarks of the training step (used by `auv-dgm bench` and `benches/`).

use crate::Result;
use crate::config::{Config, Precision, Preset, SamplingConfig};
use crate::model::disturbance::DisturbanceName;
use crate::net::engine::{LossBuffers, loss_and_gradient_in};
use crate::net::{Architecture, DgmNet, Real};
use crate::train::adam::Adam;
use crate::train::sampling::Sampler;
use rand::SeedableRng;
use std::time::Instant;

/// Floating-point operations (2 per multiply-add) of the matrix products of one training step
/// with `ni` interior and `nt` terminal points, for width `m` and `L` layers:
/// interior point `L (24 m^2 + 100 m) + 27 m` multiply-adds (forward `4 m^2 + 20 m`, input
/// gradient `4 m^2 + 20 m`, its reverse `8 m^2 + 40 m`, reverse of the forward `8 m^2 + 20 m`
/// per layer; `25 m` initial layer, `2 m` output), terminal point `L (12 m^2 + 40 m) + 12 m`.
/// Element-wise work (tanh, products) and Adam are not counted.
pub fn step_flops(arch: &Architecture, ni: usize, nt: usize) -> f64 {
    let (m, l) = (arch.width as f64, arch.layers as f64);
    let interior = l * (24.0 * m * m + 100.0 * m) + 27.0 * m;
    let terminal = l * (12.0 * m * m + 40.0 * m) + 12.0 * m;
    2.0 * (ni as f64 * interior + nt as f64 * terminal)
}

/// Peak resident memory of this process in MiB (Linux `VmHWM`), if known.
pub fn peak_memory_mib() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// Timings of `steps` training steps.
#[derive(Debug, Clone)]
pub struct StepTimings {
    /// Seconds of each timed step.
    pub seconds: Vec<f64>,
    /// Median seconds.
    pub median: f64,
}

/// Times `steps` full training steps (loss, gradients, Adam; sampling excluded) after one
/// warm-up step, at `points` interior and `points` terminal points, default network.
pub fn time_steps<T: Real>(points: usize, steps: usize) -> StepTimings {
    let cfg = Config::preset(Preset::Paper, DisturbanceName::Swirl);
    let sampler = Sampler {
        config: SamplingConfig {
            interior_points: points,
            terminal_points: points,
            ..cfg.sampling
        },
        seed: 0,
        ..Sampler::of(&cfg)
    };
    let (ib, tb) = sampler.batch::<T>(0, None);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let mut net: DgmNet<T> = DgmNet::glorot(cfg.architecture(), &mut rng);
    let mut adam = Adam::<T>::new(net.params.len(), 1e-4, 0.9, 0.999, 1e-8);
    let mut grad = vec![T::zero(); net.params.len()];
    let mut buffers = LossBuffers::default();
    let mut step = |net: &mut DgmNet<T>| {
        loss_and_gradient_in(&mut buffers, net, &ib, &tb, &mut grad);
        adam.update(&mut net.params, &grad);
    };
    step(&mut net);
    let mut seconds: Vec<f64> = (0..steps)
        .map(|_| {
            let t = Instant::now();
            step(&mut net);
            t.elapsed().as_secs_f64()
        })
        .collect();
    let median = median(seconds.clone());
    seconds.shrink_to_fit();
    StepTimings { seconds, median }
}

/// The median of `v` (the mean of the two middle values for an even count).
fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Refuses `--points` outside `1..=MAX_POINTS` and `--steps` outside `1..=10000`.
fn check_sizes(points: usize, steps: usize) -> Result<()> {
    crate::error::ensure(
        (1..=crate::config::MAX_POINTS).contains(&points),
        "--points",
        format!(
            "must be between 1 and {}, got {points}",
            crate::config::MAX_POINTS
        ),
    )?;
    crate::error::ensure(
        (1..=10_000).contains(&steps),
        "--steps",
        format!("must be between 1 and 10000, got {steps}"),
    )
}

/// The `auv-dgm bench` line: ends with `median <seconds> s/step`.
pub fn training_step(points: usize, steps: usize, precision: Precision) -> Result<String> {
    check_sizes(points, steps)?;
    let t = match precision {
        Precision::F32 => time_steps::<f32>(points, steps),
        Precision::F64 => time_steps::<f64>(points, steps),
    };
    let flops = step_flops(&Architecture::default(), points, points);
    let min = t.seconds.iter().cloned().fold(f64::INFINITY, f64::min);
    let max = t.seconds.iter().cloned().fold(0.0, f64::max);
    let mem = peak_memory_mib().map_or("n/a".to_string(), |m| format!("{m:.0} MiB"));
    Ok(format!(
        "bench: {points} interior + {points} terminal points, width 50 x 3 layers, {:?}, {} threads, {} f32 GEMM, {steps} steps: \
         {:.1} GFLOP/s ({:.2} GFLOP/step), peak memory {mem}, min {min:.4} s, max {max:.4} s, median {:.4} s/step",
        precision,
        rayon::current_num_threads(),
        crate::net::kernels::gemm::kernel_name(),
        flops / t.median / 1e9,
        flops / 1e9,
        t.median
    ))
}

/// Ten obstacles spread over the paper's box, away from the target: five circles (radius 1 m)
/// on the ring of radius 12 m and five hexagons (circumradius 1 m) on the ring of radius 6 m.
pub fn ten_obstacles() -> Vec<crate::model::obstacle::Obstacle> {
    use crate::model::obstacle::Obstacle;
    let tau = std::f64::consts::TAU;
    let mut v = Vec::new();
    for k in 0..5 {
        let a = tau * k as f64 / 5.0;
        v.push(Obstacle::Circle {
            centre: [12.0 * a.cos(), 12.0 * a.sin()],
            radius: 1.0,
        });
        let b = a + tau / 10.0;
        let c = [6.0 * b.cos(), 6.0 * b.sin()];
        v.push(Obstacle::Polygon {
            vertices: (0..6)
                .map(|j| {
                    let t = tau * j as f64 / 6.0;
                    [c[0] + t.cos(), c[1] + t.sin()]
                })
                .collect(),
        });
    }
    v
}

/// The median seconds per step of whole training runs of `steps` steps of `a` and of `b`
/// (f32, no observers), the two alternating over `repeats` runs each.
fn alternating_step_medians(
    a: &crate::config::Validated,
    b: &crate::config::Validated,
    steps: usize,
    repeats: usize,
) -> Result<(f64, f64)> {
    let mut times = [Vec::new(), Vec::new()];
    for _ in 0..repeats.max(1) {
        for (k, c) in [a, b].into_iter().enumerate() {
            let mut t = crate::train::Trainer::<f32>::new(c.clone());
            let start = Instant::now();
            t.run(&mut [])?;
            times[k].push(start.elapsed().as_secs_f64() / steps as f64);
        }
    }
    let [a, b] = times;
    Ok((median(a), median(b)))
}

/// The `auv-dgm bench --obstacles` line: the median seconds per training step as a run takes
/// them (the whole loop: batches drawn every `resample_every` steps with their running costs,
/// loss, gradients, Adam), of the quick preset at `points` + `points` points without obstacles
/// and with [`ten_obstacles`] (their penalty in every interior point's cost, a fifth of the box's
/// points near them), the two alternating over `repeats` runs of `steps` steps each.
pub fn obstacle_step_cost(points: usize, steps: usize, repeats: usize) -> Result<String> {
    check_sizes(points, steps)?;
    crate::error::ensure(
        (1..=100).contains(&repeats),
        "--obstacles",
        format!("must be 1 to 100 repetitions, got {repeats}"),
    )?;
    let mut cfg = Config::preset(Preset::Quick, DisturbanceName::Constant);
    cfg.sampling.interior_points = points;
    cfg.sampling.terminal_points = points;
    cfg.training.steps = steps as u64;
    cfg.training.checkpoint_every = steps as u64;
    let plain = cfg.validated()?;
    cfg.problem.obstacles = ten_obstacles();
    let with = cfg.validated()?;
    let (a, b) = alternating_step_medians(&plain, &with, steps, repeats)?;
    Ok(format!(
        "bench: quick preset, {points} + {points} points, {} threads, {repeats} x {steps} steps each, alternating: no obstacles median {a:.5} s/step, 10 obstacles median {b:.5} s/step, ratio {:.3}",
        rayon::current_num_threads(),
        b / a
    ))
}

/// The `auv-dgm bench --gridded FILE` line: the median seconds per training step as a run
/// takes them (as [`obstacle_step_cost`]) of the mission `mission` (a gridded forecast: the
/// field looked up, bilinear in space and linear in time, at every interior point of every
/// batch, and the land's penalty) against the same mission in a constant field (no lookup, no
/// land), at `points` + `points` points, alternating over `repeats` runs of `steps` steps.
pub fn gridded_step_cost(
    mission: &std::path::Path,
    points: usize,
    steps: usize,
    repeats: usize,
) -> Result<String> {
    check_sizes(points, steps)?;
    use crate::config::Overrides;
    use crate::model::disturbance::Disturbance;
    let base = Config::preset(Preset::Quick, DisturbanceName::None);
    // The problem a run trains (the kinematic one under the tracking law).
    let mut cfg = Config::assemble(&base, Some(mission), Overrides::default())?
        .into_inner()
        .value_config();
    cfg.sampling.interior_points = points;
    cfg.sampling.terminal_points = points;
    cfg.training.steps = steps as u64;
    cfg.training.checkpoint_every = steps as u64;
    let with = cfg.validated()?;
    cfg.disturbance = Disturbance::Constant {
        strength: 0.3 * cfg.vehicle.friction,
        direction: 0.0,
    };
    let plain = cfg.validated()?;
    let (a, b) = alternating_step_medians(&plain, &with, steps, repeats)?;
    Ok(format!(
        "bench: quick preset on {}, {points} + {points} points, {} threads, {repeats} x {steps} steps each, alternating: constant field median {a:.5} s/step, gridded forecast and land median {b:.5} s/step, ratio {:.3}",
        mission.display(),
        rayon::current_num_threads(),
        b / a
    ))
}

/// Multiply-adds of one control query (value and input gradient at one point, no parameter
/// gradient), width `m`, `L` layers: `L (8 m^2 + 40 m) + 12 m` (forward and input gradient
/// `4 m^2 + 20 m` each per layer, `10 m` initial layer, `2 m` output), as in [`step_flops`].
pub fn query_flops(arch: &Architecture) -> f64 {
    let (m, l) = (arch.width as f64, arch.layers as f64);
    2.0 * (l * (8.0 * m * m + 40.0 * m) + 12.0 * m)
}

/// Multiply-adds of one velocity-gradient query in the lane engine ([`crate::net::lanes`]),
/// times 2: `L (8 m^2 + 24 m) + 6 m` per point (per layer: gates `3m (m + 4)`, `H` `m (m + 4)`
/// with the time input folded into the biases; `dQ` `m^2`, `sigma` `3 m^2`, the two velocity
/// rows of the input gradient `8 m`; initial layer `4 m` forward and `2 m` back).
pub fn lane_query_flops(arch: &Architecture) -> f64 {
    let (m, l) = (arch.width as f64, arch.layers as f64);
    2.0 * (l * (8.0 * m * m + 24.0 * m) + 6.0 * m)
}

/// The machine's peak f32 multiply-add rate in GFLOP/s on the current thread pool (every
/// thread running independent fused multiply-adds on registers, the widest vector unit found
/// at run time), and that unit's name; `None` off x86-64 or without FMA. A ceiling for the
/// engine's GFLOP/s figures.
pub fn peak_f32_gflops() -> Option<(f64, &'static str)> {
    #[cfg(target_arch = "x86_64")]
    {
        use crate::net::kernels::cpu::{Isa, isa};
        use rayon::prelude::*;
        let unit = match isa() {
            Isa::Avx512 => "avx512",
            Isa::Avx2Fma => "avx2+fma",
            Isa::Portable => return None,
        };
        const ITERS: u64 = 20_000_000;
        let threads = rayon::current_num_threads();
        let run = || -> f64 {
            let t = Instant::now();
            let sink: f32 = (0..threads)
                .into_par_iter()
                .map(|i| {
                    // SAFETY: the feature was detected above.
                    unsafe {
                        if unit == "avx512" {
                            peak::fma512(ITERS, i as f32)
                        } else {
                            peak::fma256(ITERS, i as f32)
                        }
                    }
                })
                .sum();
            std::hint::black_box(sink);
            t.elapsed().as_secs_f64()
        };
        let lanes = if unit == "avx512" { 16.0 } else { 8.0 };
        let flops = threads as f64 * ITERS as f64 * peak::CHAINS as f64 * lanes * 2.0;
        let mut times: Vec<f64> = (0..5).map(|_| run()).collect();
        times.sort_by(f64::total_cmp);
        Some((flops / times[0] / 1e9, unit))
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        None
    }
}

#[cfg(target_arch = "x86_64")]
mod peak {
    use std::arch::x86_64::*;

    /// Independent accumulator chains: enough to cover the FMA latency on two ports.
    pub const CHAINS: usize = 12;

    /// `pub unsafe fn $name(iters, seed) -> f32`: `iters` rounds of `CHAINS` fused
    /// multiply-adds of one vector width, summed at the end (so nothing is optimised away).
    macro_rules! fma_chains {
        ($doc:literal, $feature:literal, $name:ident, $set1:ident, $fmadd:ident, $add:ident, $setzero:ident, $sum:expr) => {
            #[doc = $doc]
            #[target_feature(enable = $feature)]
            pub unsafe fn $name(iters: u64, seed: f32) -> f32 {
                let a = $set1(0.999_999);
                let b = $set1(1e-7);
                let mut acc = [$set1(seed); CHAINS];
                for _ in 0..iters {
                    for c in acc.iter_mut() {
                        *c = $fmadd(*c, a, b);
                    }
                }
                let mut s = $setzero();
                for c in acc {
                    s = $add(s, c);
                }
                $sum(s)
            }
        };
    }

    fma_chains!(
        "`iters` rounds of `CHAINS` 16-wide fused multiply-adds.",
        "avx512f",
        fma512,
        _mm512_set1_ps,
        _mm512_fmadd_ps,
        _mm512_add_ps,
        _mm512_setzero_ps,
        |s| _mm512_reduce_add_ps(s)
    );
    fma_chains!(
        "`iters` rounds of `CHAINS` 8-wide fused multiply-adds.",
        "avx2,fma",
        fma256,
        _mm256_set1_ps,
        _mm256_fmadd_ps,
        _mm256_add_ps,
        _mm256_setzero_ps,
        |s| {
            let mut out = [0.0f32; 8];
            // SAFETY: `out` holds exactly the 8 lanes written.
            unsafe { _mm256_storeu_ps(out.as_mut_ptr(), s) };
            out.iter().sum::<f32>()
        }
    );
}

/// Median seconds of control queries on the default network ([`control_queries`]).
#[derive(Debug, Clone, Copy)]
pub struct QueryTimes {
    /// One value gradient at one state through [`crate::net::query::QueryNet`] (f64) with a
    /// reused workspace: what a vehicle's control loop does.
    pub single: f64,
    /// One control through [`crate::control::policy::DgmPolicy`] (allocating its workspace).
    pub single_policy: f64,
    /// A batch of controls through the policy's f64 path (in parallel on the thread pool).
    pub batch_f64: f64,
    /// The batch's velocity gradients through the lane engine
    /// ([`crate::control::policy::DgmPolicy::control_gradients_f32`], [`crate::net::lanes`]).
    pub batch_lanes: f64,
    /// The same through the training engine's row-major passes
    /// ([`crate::net::engine::values_and_gradients`], chunks of 128): the reference the lane
    /// engine is measured against, in the same process.
    pub batch_rows: f64,
}

/// Times control queries ([`QueryTimes`]) with a batch of `batch` states; the two f32 batch
/// paths are timed alternately.
pub fn control_queries(batch: usize) -> QueryTimes {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    // f32 weights, as every trained network (ours and the authors') has.
    let net: DgmNet<f64> = DgmNet::<f32>::glorot(Architecture::default(), &mut rng).cast();
    control_queries_of(&crate::control::policy::DgmPolicy::new(net, "DGM"), batch)
}

/// [`control_queries`] of `policy` (its network, units and terminal guidance; give it no
/// guard to time the network alone).
pub fn control_queries_of(policy: &crate::control::policy::DgmPolicy, batch: usize) -> QueryTimes {
    use crate::control::policy::Policy;
    use crate::net::query::QueryNet;
    let query = QueryNet::new(policy.net());
    let median = |mut v: Vec<f64>| {
        v.sort_by(|a, b| a.total_cmp(b));
        v[v.len() / 2]
    };
    // Each sample times 100 queries (a single one is near the clock's resolution).
    let mut ws = query.workspace();
    let mut sink = 0.0;
    let single: Vec<f64> = (0..300)
        .map(|i| {
            let t = Instant::now();
            for j in 0..100 {
                let s = [1.0 + (i * 100 + j) as f64 * 1e-5, -2.0, 0.3, 0.1];
                sink += query.value_and_gradient(&s, 2.0, &mut ws).1[3];
            }
            t.elapsed().as_secs_f64() / 100.0
        })
        .collect();
    std::hint::black_box(sink);
    let mut out = [0.0];
    let through_policy: Vec<f64> = (0..2000)
        .map(|i| {
            let s = [[1.0 + i as f64 * 1e-3, -2.0, 0.3, 0.1]];
            let t = Instant::now();
            policy.controls(&s, 2.0, &mut out);
            t.elapsed().as_secs_f64()
        })
        .collect();
    let states: Vec<[f64; 4]> = (0..batch)
        .map(|i| [i as f64 * 1e-3, 1.0, 0.0, -0.5])
        .collect();
    let net32: DgmNet<f32> = policy.net().cast();
    let x: Vec<f32> = states
        .iter()
        .flat_map(|s| std::iter::once(2.0).chain(s.iter().map(|v| *v as f32)))
        .collect();
    let (mut lanes, mut rows) = (Vec::new(), Vec::new());
    for _ in 0..41 {
        let t = Instant::now();
        std::hint::black_box(policy.control_gradients_f32(&states, 2.0));
        lanes.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        std::hint::black_box(crate::net::engine::values_and_gradients(&net32, &x, 128));
        rows.push(t.elapsed().as_secs_f64());
    }
    let mut outs = vec![0.0; batch];
    let batched: Vec<f64> = (0..10)
        .map(|_| {
            let t = Instant::now();
            policy.controls(&states, 2.0, &mut outs);
            t.elapsed().as_secs_f64()
        })
        .collect();
    QueryTimes {
        single: median(single[30..].to_vec()),
        single_policy: median(through_policy[100..].to_vec()),
        batch_f64: median(batched),
        batch_lanes: median(lanes[1..].to_vec()),
        batch_rows: median(rows[1..].to_vec()),
    }
}

/// What `bench --inference` prints: [`control_queries`] on a batch of 10^4 states, the kernels
/// that ran, and the lane engine's rate against this machine's f32 peak.
pub fn inference_report() -> String {
    let t = control_queries(10_000);
    let threads = rayon::current_num_threads();
    let mut text = format!(
        "bench: control query, one state: median {:.2} us ({} kernel, 1 thread); through the policy: {:.2} us\n",
        t.single * 1e6,
        crate::net::query::kernel_name(),
        t.single_policy * 1e6,
    );
    text.push_str(&format!(
        "batch of 10000 states ({threads} threads): f64 policy path median {:.2} ms; f32 lane engine ({} build) median {:.2} ms; f32 row engine ({} GEMM, reference) median {:.2} ms; lanes / rows {:.3}\n",
        t.batch_f64 * 1e3,
        crate::net::lanes::LaneNet::kernel_name(),
        t.batch_lanes * 1e3,
        crate::net::kernels::gemm::kernel_name(),
        t.batch_rows * 1e3,
        t.batch_lanes / t.batch_rows
    ));
    let q = 10_000.0 * lane_query_flops(&Architecture::default());
    text.push_str(&match peak_f32_gflops() {
        Some((peak, unit)) => format!(
            "lane engine: {:.2} GFLOP per batch (counted), {:.0} GFLOP/s; this machine's f32 peak {peak:.0} GFLOP/s ({unit} FMA, {threads} threads): at peak the batch would take {:.2} ms",
            q / 1e9,
            q / t.batch_lanes / 1e9,
            q / peak / 1e6
        ),
        None => format!("lane engine: {:.2} GFLOP per batch (counted)", q / 1e9),
    });
    text
}

/// What `bench --inference --model M ...` prints: [`control_queries_of`] each model's policy
/// (its network in its units, without the obstacle guard: the network's cost alone), and each
/// against the first, in the same process.
pub fn model_query_report(models: &[std::path::PathBuf]) -> crate::Result<String> {
    let mut text = String::new();
    let mut first: Option<QueryTimes> = None;
    for path in models {
        let loaded = crate::checkpoint::load(path)?;
        let arch = loaded.net.arch;
        let policy = match &loaded.info.config {
            Some(c) => crate::control::policy::DgmPolicy::trained(loaded.net, "DGM", c),
            None => crate::control::policy::DgmPolicy::new(loaded.net, "DGM"),
        }
        .with_guard(None);
        let t = control_queries_of(&policy, 10_000);
        text.push_str(&format!(
            "{} (width {}, {} layers): one state median {:.2} us (through the policy {:.2} us); batch of 10000: f64 policy path {:.2} ms, f32 lane engine {:.2} ms",
            path.display(),
            arch.width,
            arch.layers,
            t.single * 1e6,
            t.single_policy * 1e6,
            t.batch_f64 * 1e3,
            t.batch_lanes * 1e3
        ));
        if let Some(f) = first {
            text.push_str(&format!(
                "; against the first: one state x{:.3}, through the policy x{:.3}, f64 batch x{:.3}, lanes x{:.3}",
                t.single / f.single,
                t.single_policy / f.single_policy,
                t.batch_f64 / f.batch_f64,
                t.batch_lanes / f.batch_lanes
            ));
        } else {
            first = Some(t);
        }
        text.push('\n');
    }
    Ok(text.trim_end().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flop_count_by_hand() {
        // m = 50, L = 3: interior 3 (60000 + 5000) + 1350 = 196350, terminal 3 (30000 + 2000) + 600 = 96600.
        assert_eq!(step_flops(&Architecture::default(), 1, 0), 2.0 * 196_350.0);
        assert_eq!(step_flops(&Architecture::default(), 0, 1), 2.0 * 96_600.0);
    }
}
