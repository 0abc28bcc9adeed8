//! Training runs: reproducibility, exact resume, divergence handling.

mod common;

use auv_dgm::config::{AvoidanceRamp, Config, GainRamp, OutputForm, Precision, Preset};
use auv_dgm::model::disturbance::DisturbanceName;
use auv_dgm::model::obstacle::Obstacle;

use auv_dgm::checkpoint;
use auv_dgm::train::{RunOptions, extend_dir, resume_dir, train_to_dir};

fn tiny(precision: Precision) -> Config {
    let mut c = Config::preset(Preset::Quick, DisturbanceName::Swirl);
    c.network.width = 8;
    c.network.layers = 2;
    c.sampling.interior_points = 150;
    c.sampling.terminal_points = 70;
    c.sampling.resample_every = 3;
    c.training.steps = 30;
    c.training.checkpoint_every = 10;
    c.training.precision = precision;
    c.seed = 11;
    c
}

#[test]
fn resume_gives_the_same_result_as_an_uninterrupted_run() {
    let mut variants: Vec<Config> = [Precision::F64, Precision::F32].map(tiny).to_vec();
    // The time-to-go output (no terminal points) with iterate averaging, whose average must
    // survive the checkpoint too.
    let mut tg = tiny(Precision::F32);
    tg.network.output.kind = OutputForm::TimeToGo;
    tg.sampling.terminal_points = 0;
    tg.training.average_decay = Some(0.9);
    variants.push(tg);
    // On-policy sampling: the trajectories rebuilt on resume from the checkpoint's model must
    // be those the uninterrupted run used (refreshes at steps 0, 5, ..., 25).
    let mut op = tiny(Precision::F64);
    op.sampling.trajectory_fraction = 0.3;
    op.sampling.trajectory_refresh = 5;
    op.sampling.trajectory_starts = 3;
    op.training.average_decay = Some(0.9);
    variants.push(op);
    // A cost-gain ramp that is still rising at the resume point (step 20).
    let mut ramp = tiny(Precision::F64);
    ramp.problem.cost_gain = 6.0;
    ramp.training.cost_gain_ramp = Some(GainRamp {
        from: 1.5,
        steps: 25,
    });
    variants.push(ramp);
    for (v, cfg) in variants.into_iter().enumerate() {
        let precision = cfg.training.precision;
        let a = common::temp_dir(&format!("full_{v}_{precision:?}"));
        let b = common::temp_dir(&format!("split_{v}_{precision:?}"));
        let ra = train_to_dir(&cfg.validated().unwrap(), &a, RunOptions::default()).unwrap();
        let mut short = cfg.clone();
        short.training.steps = 20;
        train_to_dir(&short.validated().unwrap(), &b, RunOptions::default()).unwrap();
        // Simulate a crash after the checkpoint: extra log rows past step 20 must be dropped.
        let mut log = std::fs::read_to_string(b.join("losses.csv")).unwrap();
        log.push_str("21,1,1,2\n");
        std::fs::write(b.join("losses.csv"), log).unwrap();
        let rb = resume_dir(&b, Some(30), None, RunOptions::default()).unwrap();
        assert_eq!(ra.steps, 30);
        assert_eq!(rb.steps, 30);
        assert_eq!(ra.last, rb.last, "{precision:?}");
        let ma = checkpoint::load(&a.join("model.safetensors")).unwrap();
        let mb = checkpoint::load(&b.join("model.safetensors")).unwrap();
        assert_eq!(
            ma.net.params, mb.net.params,
            "{precision:?}: parameters differ after resume"
        );
        let la = std::fs::read_to_string(a.join("losses.csv")).unwrap();
        let lb = std::fs::read_to_string(b.join("losses.csv")).unwrap();
        assert_eq!(la, lb);
        assert_eq!(la.lines().count(), 31);
        // Self-describing: the model's metadata holds the whole configuration and the step.
        assert_eq!(ma.info.config.unwrap(), cfg);
        assert_eq!(ma.info.step, 30);
        assert!(a.join("config.toml").exists());
        assert_eq!(ma.net.arch.output, cfg.architecture().output);
        // With averaging, the model holds the average, the checkpoint the last iterate too.
        let ck = checkpoint::load(&a.join("checkpoint.safetensors")).unwrap();
        let avg = ck.adam.unwrap().average;
        if cfg.training.average_decay.is_some() {
            assert_eq!(ma.net.params, avg);
            assert_ne!(ma.net.params, ck.net.params);
        } else {
            assert!(avg.is_empty());
            assert_eq!(ma.net.params, ck.net.params);
        }
    }
}

#[test]
fn a_late_decay_added_on_resume_equals_the_run_planned_with_it() {
    // Planned from the start: constant lr for 20 steps, then decay to lr / 10 by step 30.
    let mut planned = tiny(Precision::F32);
    planned.training.final_learning_rate = Some(planned.training.learning_rate / 10.0);
    planned.training.decay_start = 20;
    let a = common::temp_dir("late_decay_planned");
    let ra = train_to_dir(&planned.validated().unwrap(), &a, RunOptions::default()).unwrap();
    // Added later: 20 steps at constant lr, then resumed with the schedule laid over.
    let mut first = tiny(Precision::F32);
    first.training.steps = 20;
    let b = common::temp_dir("late_decay_added");
    train_to_dir(&first.validated().unwrap(), &b, RunOptions::default()).unwrap();
    let overlay = b.join("late.toml");
    std::fs::write(
        &overlay,
        format!(
            "[training]\nsteps = 30\nfinal_learning_rate = {}\ndecay_start = 20\n",
            planned.training.learning_rate / 10.0
        ),
    )
    .unwrap();
    let rb = resume_dir(&b, None, Some(&overlay), RunOptions::default()).unwrap();
    assert_eq!((ra.steps, rb.steps), (30, 30));
    assert_eq!(ra.last, rb.last);
    let ma = checkpoint::load(&a.join("model.safetensors")).unwrap();
    let mb = checkpoint::load(&b.join("model.safetensors")).unwrap();
    assert_eq!(ma.net.params, mb.net.params);
    assert_eq!(mb.info.config.unwrap(), planned);
    // The decay changed something: without it the last 10 steps end elsewhere.
    let c = common::temp_dir("late_decay_none");
    let rc = train_to_dir(
        &tiny(Precision::F32).validated().unwrap(),
        &c,
        RunOptions::default(),
    )
    .unwrap();
    assert_ne!(rc.last, ra.last);
    // Anything but [training] is refused, naming the file, and the run is left as it was.
    let bad = b.join("bad.toml");
    std::fs::write(&bad, "[sampling]\ninterior_points = 99\n").unwrap();
    let before = std::fs::read(b.join("checkpoint.safetensors")).unwrap();
    let e = resume_dir(&b, Some(40), Some(&bad), RunOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad.toml") && e.contains("[training]"), "{e}");
    // A schedule that rewrites the steps already done is refused too.
    let early = b.join("early.toml");
    std::fs::write(
        &early,
        "[training]\nsteps = 40\nfinal_learning_rate = 1e-5\ndecay_start = 10\n",
    )
    .unwrap();
    let e = resume_dir(&b, None, Some(&early), RunOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("early.toml") && e.contains("decay_start >= 30"),
        "{e}"
    );
    assert_eq!(
        std::fs::read(b.join("checkpoint.safetensors")).unwrap(),
        before
    );
    // `extend_dir` continues a run that is the start of the given configuration, and leaves
    // others alone.
    let mut longer = planned.clone();
    longer.training.steps = 35;
    assert!(
        extend_dir(&b, &longer.validated().unwrap(), RunOptions::default())
            .unwrap()
            .is_none()
    );
    let mut more = planned.clone();
    more.training.steps = 30;
    more.training.checkpoint_every = 5;
    let r = extend_dir(&b, &more.validated().unwrap(), RunOptions::default())
        .unwrap()
        .unwrap();
    assert_eq!(r.steps, 30);
    let mut other = planned;
    other.sampling.interior_points = 99;
    assert!(
        extend_dir(&b, &other.validated().unwrap(), RunOptions::default())
            .unwrap()
            .is_none()
    );
}

/// With a cost-gain ramp, the first batch (steps 1-3) is trained on the starting gain exactly,
/// as a run of that fixed gain is; the next batch (from step 4) on a higher gain.
#[test]
fn a_cost_gain_ramp_starts_from_its_first_gain() {
    let mut fixed = tiny(Precision::F64);
    fixed.training.steps = 6;
    fixed.problem.cost_gain = 3.0;
    let mut ramped = fixed.clone();
    ramped.problem.cost_gain = 10.0;
    ramped.training.cost_gain_ramp = Some(GainRamp {
        from: 3.0,
        steps: 6,
    });
    let (a, b) = (
        common::temp_dir("ramp_fixed"),
        common::temp_dir("ramp_ramped"),
    );
    train_to_dir(&fixed.validated().unwrap(), &a, RunOptions::default()).unwrap();
    train_to_dir(&ramped.validated().unwrap(), &b, RunOptions::default()).unwrap();
    let (la, lb) = (
        common::read_csv(&a.join("losses.csv")),
        common::read_csv(&b.join("losses.csv")),
    );
    assert_eq!(la.len(), 6);
    assert_eq!(la[..3], lb[..3], "steps 1-3: the same batch, gain 3");
    for k in 3..6 {
        assert_ne!(
            la[k][1],
            lb[k][1],
            "step {}: interior loss at a higher gain",
            k + 1
        );
    }
    // The written model records the final problem and the ramp.
    let m = checkpoint::load(&b.join("model.safetensors")).unwrap();
    let cfg = m.info.config.expect("config in the metadata");
    assert_eq!(cfg.problem.cost_gain, 10.0);
    assert_eq!(cfg.training.cost_gain_ramp, ramped.training.cost_gain_ramp);
}

/// An obstacle penalty ramp that starts at step 3: the first batch (steps 1-3) trains exactly
/// as a run with weight 0 does; the next batch (from step 4) on the full weight.
#[test]
fn an_avoidance_ramp_starts_without_the_penalty() {
    let mut free = tiny(Precision::F64);
    free.training.steps = 6;
    free.problem.obstacles = vec![Obstacle::Circle {
        centre: [3.0, 3.0],
        radius: 1.0,
    }];
    free.problem.avoidance.weight = 0.0;
    let mut ramped = free.clone();
    ramped.problem.avoidance.weight = 4.0;
    ramped.training.avoidance_ramp = Some(AvoidanceRamp { start: 3, steps: 0 });
    let (a, b) = (
        common::temp_dir("avoid_free"),
        common::temp_dir("avoid_ramped"),
    );
    train_to_dir(&free.validated().unwrap(), &a, RunOptions::default()).unwrap();
    train_to_dir(&ramped.validated().unwrap(), &b, RunOptions::default()).unwrap();
    let (la, lb) = (
        common::read_csv(&a.join("losses.csv")),
        common::read_csv(&b.join("losses.csv")),
    );
    assert_eq!(la.len(), 6);
    assert_eq!(la[..3], lb[..3], "steps 1-3: the same batch, no penalty");
    for k in 3..6 {
        assert_ne!(
            la[k][1],
            lb[k][1],
            "step {}: interior loss with the penalty",
            k + 1
        );
    }
    let m = checkpoint::load(&b.join("model.safetensors")).unwrap();
    let cfg = m.info.config.expect("config in the metadata");
    assert_eq!(cfg.problem.avoidance.weight, 4.0);
    assert_eq!(cfg.training.avoidance_ramp, ramped.training.avoidance_ramp);
}

/// Without obstacles the penalty's ramp changes nothing: a run with it and one without give
/// the same losses and the same network, bit for bit.
#[test]
fn an_avoidance_ramp_is_inert_without_obstacles() {
    let mut with = tiny(Precision::F32);
    with.training.steps = 8;
    with.training.avoidance_ramp = Some(AvoidanceRamp { start: 2, steps: 3 });
    let mut without = with.clone();
    without.training.avoidance_ramp = None;
    let (a, b) = (
        common::temp_dir("inert_with"),
        common::temp_dir("inert_without"),
    );
    train_to_dir(&with.validated().unwrap(), &a, RunOptions::default()).unwrap();
    train_to_dir(&without.validated().unwrap(), &b, RunOptions::default()).unwrap();
    assert_eq!(
        std::fs::read_to_string(a.join("losses.csv")).unwrap(),
        std::fs::read_to_string(b.join("losses.csv")).unwrap()
    );
    let (ma, mb) = (
        checkpoint::load(&a.join("model.safetensors")).unwrap(),
        checkpoint::load(&b.join("model.safetensors")).unwrap(),
    );
    assert_eq!(ma.net.params, mb.net.params);
}

#[test]
fn same_seed_same_run_other_seed_other_run() {
    let cfg = tiny(Precision::F32);
    let (a, b, c) = (
        common::temp_dir("s1"),
        common::temp_dir("s2"),
        common::temp_dir("s3"),
    );
    train_to_dir(&cfg.validated().unwrap(), &a, RunOptions::default()).unwrap();
    train_to_dir(&cfg.validated().unwrap(), &b, RunOptions::default()).unwrap();
    let mut other = cfg.clone();
    other.seed = 12;
    train_to_dir(&other.validated().unwrap(), &c, RunOptions::default()).unwrap();
    let p = |d: &std::path::Path| {
        checkpoint::load(&d.join("model.safetensors"))
            .unwrap()
            .net
            .params
    };
    assert_eq!(p(&a), p(&b));
    assert_ne!(p(&a), p(&c));
}

#[test]
fn training_lowers_the_loss() {
    let mut cfg = tiny(Precision::F32);
    cfg.training.steps = 200;
    cfg.sampling.resample_every = 200;
    let d = common::temp_dir("lower");
    train_to_dir(&cfg.validated().unwrap(), &d, RunOptions::default()).unwrap();
    let rows = common::read_csv(&d.join("losses.csv"));
    let first = rows[0][3];
    let last = rows[rows.len() - 1][3];
    assert!(last < 0.5 * first, "loss {first} -> {last}");
}

#[test]
fn refuses_to_overwrite_an_existing_run() {
    let cfg = tiny(Precision::F32);
    let d = common::temp_dir("exists");
    train_to_dir(&cfg.validated().unwrap(), &d, RunOptions::default()).unwrap();
    let before = std::fs::read(d.join("model.safetensors")).unwrap();
    let e = train_to_dir(&cfg.validated().unwrap(), &d, RunOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("already holds a run") && e.contains("--resume"),
        "{e}"
    );
    assert_eq!(std::fs::read(d.join("model.safetensors")).unwrap(), before);
}

#[test]
fn divergence_stops_with_a_clear_error_and_keeps_the_last_good_checkpoint() {
    let mut cfg = tiny(Precision::F32);
    cfg.training.learning_rate = 1e30;
    cfg.training.checkpoint_every = 1;
    cfg.training.steps = 50;
    let d = common::temp_dir("diverge");
    let e = train_to_dir(&cfg.validated().unwrap(), &d, RunOptions::default()).unwrap_err();
    let msg = e.to_string();
    let auv_dgm::Error::Diverged { step, .. } = e else {
        panic!("expected divergence, got {msg}")
    };
    assert!(
        msg.contains("not finite") && msg.contains("checkpoint.safetensors"),
        "{msg}"
    );
    let kept = checkpoint::load(&d.join("checkpoint.safetensors")).unwrap();
    assert_eq!(kept.info.step, step - 1, "{msg}");
    assert!(kept.net.params.iter().all(|p| p.is_finite()));
}

/// A run directory belongs to one process at a time; a lock or temporary files left by a
/// killed process do not block it; `--force` puts the previous run back when the new one fails
/// before its first checkpoint; `--resume` refuses fewer steps than done and survives a deleted
/// loss log.
#[test]
fn run_directories_are_owned_restored_and_resumable() {
    let cfg = tiny(Precision::F32);
    let d = common::temp_dir("owned");
    train_to_dir(&cfg.validated().unwrap(), &d, RunOptions::default()).unwrap();
    let model = std::fs::read(d.join("model.safetensors")).unwrap();
    let config = std::fs::read(d.join("config.toml")).unwrap();
    // A lock held by a live process (pid 1 always runs) is respected.
    std::fs::write(d.join(".lock"), "1").unwrap();
    let force = RunOptions {
        force: true,
        ..RunOptions::default()
    };
    let e = train_to_dir(&cfg.validated().unwrap(), &d, force.clone())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("in use by another auv-dgm process (pid 1)"),
        "{e}"
    );
    let e = resume_dir(&d, Some(40), None, RunOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("in use"), "{e}");
    // A lock and a temporary file of a process that is gone are cleaned up.
    std::fs::write(d.join(".lock"), "999999999").unwrap();
    std::fs::write(d.join(".model.safetensors.tmp.999999999"), "half").unwrap();
    // --force with a run that diverges before its first checkpoint: the old run comes back.
    let mut diverging = cfg.clone();
    diverging.training.learning_rate = 1e30;
    diverging.training.checkpoint_every = 1000;
    diverging.training.steps = 50;
    let e = train_to_dir(&diverging.validated().unwrap(), &d, force).unwrap_err();
    assert!(matches!(e, auv_dgm::Error::Diverged { .. }), "{e}");
    assert_eq!(std::fs::read(d.join("model.safetensors")).unwrap(), model);
    assert_eq!(std::fs::read(d.join("config.toml")).unwrap(), config);
    assert!(!d.join(".lock").exists() && !d.join(".replaced").exists());
    assert!(!d.join(".model.safetensors.tmp.999999999").exists());
    // Fewer steps than done; then a resume without its loss log.
    let e = resume_dir(&d, Some(10), None, RunOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("--steps") && e.contains("30"), "{e}");
    std::fs::remove_file(d.join("losses.csv")).unwrap();
    let r = resume_dir(&d, Some(33), None, RunOptions::default()).unwrap();
    assert_eq!(r.steps, 33);
    let log = std::fs::read_to_string(d.join("losses.csv")).unwrap();
    assert_eq!(log.lines().count(), 1 + 3, "{log}");
}

/// An interrupt (the Python bindings' Ctrl-C) stops the run before its next step with a
/// checkpoint of the steps done and [`auv_dgm::Error::Interrupted`]; resuming gives the
/// uninterrupted run's network. Stopping in the middle: an observer that raises the flag after
/// step 7 stops the trainer there.
#[test]
fn an_interrupted_run_keeps_a_checkpoint_and_resumes_to_the_same_network() {
    use auv_dgm::train::{Observer, StepReport, StopReason, Trainer};
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    let cfg = tiny(Precision::F64);
    let a = common::temp_dir("interrupt_full");
    let b = common::temp_dir("interrupt_split");
    train_to_dir(&cfg.validated().unwrap(), &a, RunOptions::default()).unwrap();
    let flag = Arc::new(AtomicBool::new(true));
    let options = RunOptions {
        interrupt: Some(flag.clone()),
        ..RunOptions::default()
    };
    let err = train_to_dir(&cfg.validated().unwrap(), &b, options).unwrap_err();
    assert!(
        matches!(err, auv_dgm::Error::Interrupted { step: 0, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("--resume"), "{err}");
    assert_eq!(
        checkpoint::load(&b.join("checkpoint.safetensors"))
            .unwrap()
            .info
            .step,
        0
    );
    resume_dir(&b, None, None, RunOptions::default()).unwrap();
    let ma = checkpoint::load(&a.join("model.safetensors")).unwrap();
    let mb = checkpoint::load(&b.join("model.safetensors")).unwrap();
    assert_eq!(ma.net.params, mb.net.params);

    struct TripAt(u64, Arc<AtomicBool>);
    impl Observer<f64> for TripAt {
        fn on_step(&mut self, r: &StepReport<'_, f64>) -> auv_dgm::Result<()> {
            if r.step == self.0 {
                self.1.store(true, Ordering::Relaxed);
            }
            Ok(())
        }
    }
    let flag = Arc::new(AtomicBool::new(false));
    let mut trip = TripAt(7, flag.clone());
    let mut trainer = Trainer::<f64>::new(cfg.validated().unwrap());
    let r = trainer.run_until(&mut [&mut trip], Some(&flag)).unwrap();
    assert_eq!(r.stop, StopReason::Interrupted { step: 7 });
    assert_eq!(r.steps, 7);
}
