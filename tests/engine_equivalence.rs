//! "Nothing changes but speed" (issue #4, point 5): the fast engine and trainer against the plain
//! implementation in `tests/plain` (dual numbers on a scalar tape, plain Adam), step by step.

mod plain;

use auv_dgm::config::{Config, NetworkConfig, OutputForm, Precision, Preset};
use auv_dgm::model::disturbance::DisturbanceName;
use auv_dgm::net::engine::loss_and_gradient;
use auv_dgm::net::{DgmNet, Real};
use auv_dgm::train::sampling::Sampler;
use auv_dgm::train::{Observer, StepReport, Trainer};

/// Records every step's losses.
struct Losses(Vec<(f64, f64)>);

impl<T: Real> Observer<T> for Losses {
    fn on_step(&mut self, r: &StepReport<'_, T>) -> auv_dgm::Result<()> {
        self.0.push((r.losses.interior, r.losses.terminal));
        Ok(())
    }
}

fn small(output: OutputForm, terminal_points: usize) -> Config {
    let mut c = Config::preset(Preset::Quick, DisturbanceName::Current);
    c.network = NetworkConfig {
        width: 8,
        layers: 2,
        output: auv_dgm::config::OutputTable { kind: output },
    };
    // More interior points than one engine chunk (128), so chunking and grouping are crossed.
    c.sampling.interior_points = 150;
    c.sampling.terminal_points = terminal_points;
    c.sampling.resample_every = 10;
    c.training.steps = 100;
    c.seed = 3;
    c
}

/// Runs the plain implementation from `params` for `cfg.training.steps` steps.
fn plain_run(cfg: &Config, mut params: Vec<f64>) -> (Vec<(f64, f64)>, Vec<f64>) {
    let sampler = Sampler::of(cfg);
    let t = &cfg.training;
    let mut adam = plain::PlainAdam::new(params.len());
    let mut losses = Vec::new();
    for k in 0..t.steps {
        let (ib, tb) = sampler.batch::<f64>(k / cfg.sampling.resample_every, None);
        let (li, lt, g) = plain::loss_and_gradient(cfg.architecture(), &params, &ib, &tb);
        losses.push((li, lt));
        adam.step(
            &mut params,
            &g,
            t.learning_rate,
            t.beta1,
            t.beta2,
            t.epsilon,
        );
    }
    (losses, params)
}

fn rel(a: f64, b: f64, floor: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs()).max(floor)
}

fn fast_run<T: Real>(cfg: &Config) -> (Vec<f64>, Vec<(f64, f64)>, Vec<f64>) {
    let mut trainer = Trainer::<T>::new(cfg.validated().unwrap());
    let init: Vec<f64> = trainer.net.params.iter().map(|p| p.as_f64()).collect();
    let mut rec = Losses(Vec::new());
    trainer.run(&mut [&mut rec]).unwrap();
    let last = trainer.net.params.iter().map(|p| p.as_f64()).collect();
    (init, rec.0, last)
}

fn check_f64_training(cfg: &Config) {
    let (init, fast_losses, fast_params) = fast_run::<f64>(cfg);
    let (plain_losses, plain_params) = plain_run(cfg, init);
    assert_eq!(fast_losses.len(), 100);
    let mut worst = 0.0f64;
    for (k, (a, b)) in fast_losses.iter().zip(&plain_losses).enumerate() {
        let e = rel(a.0, b.0, 1e-300).max(rel(a.1, b.1, 1e-300));
        worst = worst.max(e);
        assert!(e < 1e-9, "step {}: fast {a:?} vs plain {b:?}", k + 1);
    }
    // The losses fell: the run is a real training run, not a fixed point.
    let first = plain_losses[0].0 + plain_losses[0].1;
    let last = plain_losses[99].0 + plain_losses[99].1;
    assert!(last < 0.8 * first, "{first} -> {last}");
    let mut worst_p = 0.0f64;
    for (i, (a, b)) in fast_params.iter().zip(&plain_params).enumerate() {
        let e = rel(*a, *b, 1e-3);
        worst_p = worst_p.max(e);
        assert!(e < 1e-9, "parameter {i}: fast {a} vs plain {b}");
    }
    println!("worst relative difference: losses {worst:.2e}, parameters {worst_p:.2e}");
}

#[test]
fn f64_training_matches_the_plain_implementation_for_100_steps() {
    check_f64_training(&small(OutputForm::Value, 40));
}

#[test]
fn f64_training_with_the_time_to_go_output_matches_the_plain_implementation() {
    check_f64_training(&small(OutputForm::TimeToGo, 0));
}

/// The kinematic vehicle: the control's norm on the position pair of the gradient.
#[test]
fn f64_training_of_a_kinematic_vehicle_matches_the_plain_implementation() {
    let mut cfg = small(OutputForm::Value, 40);
    cfg.vehicle.kind = auv_dgm::config::VehicleModel::Kinematic;
    cfg.vehicle.speed = Some(1.5);
    check_f64_training(&cfg);
}

#[test]
fn f32_training_losses_match_the_plain_implementation_to_1e_4() {
    let mut cfg = small(OutputForm::Value, 40);
    cfg.training.precision = Precision::F32;
    let (init, fast_losses, _) = fast_run::<f32>(&cfg);
    // The plain run starts from the f32 initial parameters, in f64.
    let (plain_losses, _) = plain_run(&cfg, init);
    let mut worst = 0.0f64;
    for (k, (a, b)) in fast_losses.iter().zip(&plain_losses).enumerate() {
        let e = rel(a.0 + a.1, b.0 + b.1, 1e-300);
        worst = worst.max(e);
        assert!(e < 1e-4, "step {}: fast {a:?} vs plain {b:?}", k + 1);
    }
    println!("worst relative difference of the f32 losses: {worst:.2e}");
}

/// One gradient of the engine against the plain implementation, on batch 0 of `sampler_seed`
/// for a Glorot network from `net_seed`.
fn check_gradient(cfg: &Config, sampler_seed: u64, net_seed: u64) {
    let sampler = Sampler {
        seed: sampler_seed,
        ..Sampler::of(cfg)
    };
    let (ib, tb) = sampler.batch::<f64>(0, None);
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(net_seed);
    let net = DgmNet::<f64>::glorot(cfg.architecture(), &mut rng);
    let mut g = vec![0.0; net.params.len()];
    let l = loss_and_gradient(&net, &ib, &tb, &mut g);
    let (li, lt, gp) = plain::loss_and_gradient(cfg.architecture(), &net.params, &ib, &tb);
    assert!(rel(l.interior, li, 1e-300) < 1e-12 && rel(l.terminal, lt, 1e-300) < 1e-12);
    let scale = gp.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for (i, (a, b)) in g.iter().zip(&gp).enumerate() {
        assert!((a - b).abs() <= 1e-10 * scale, "parameter {i}: {a} vs {b}");
    }
}

#[test]
fn default_network_gradient_matches_the_plain_implementation() {
    // The authors' size, one batch of a few points (the plain tape is slow).
    let mut cfg = Config::preset(Preset::Quick, DisturbanceName::Swirl);
    cfg.sampling.interior_points = 3;
    cfg.sampling.terminal_points = 2;
    check_gradient(&cfg, 5, 1);
}

#[test]
fn gradient_over_many_chunks_per_work_group_matches_the_plain_implementation() {
    // 4,000 interior + 300 terminal points: 32 + 3 chunks of 128 in 16 groups, so each
    // group's workspace is reused across chunks.
    let mut cfg = small(OutputForm::Value, 300);
    cfg.sampling.interior_points = 4_000;
    check_gradient(&cfg, 9, 4);
}
