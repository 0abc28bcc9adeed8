//! Training: the DGM loss minimised by Adam over resampled batches.
//!
//! As in `argmin`, the problem (a [`Config`]), the solver ([`Trainer`]: engine + Adam) and the
//! executor loop are kept apart from what watches them: [`Observer`]s (progress bar, loss log,
//! checkpoints) plug in without touching the solver, and a run returns a [`TrainResult`] saying
//! why it stopped.

pub mod adam;
pub mod observers;
pub mod run_dir;
pub mod sampling;
pub mod schedule;
pub mod warm;

use crate::config::{Config, Overrides, Precision, Validated};
use crate::net::engine::{
    InteriorBatch, LossBuffers, LossParts, TerminalBatch, loss_and_gradient_in,
};
use crate::net::{DgmNet, Real};
use crate::train::adam::AdamState;
use crate::train::sampling::Sampler;
use crate::{Error, Result};
use adam::Adam;
use rand::SeedableRng;
pub use run_dir::RunDir;
use run_dir::{RunLock, Stash};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Why a training run stopped.
#[derive(Debug, Clone, PartialEq)]
pub enum StopReason {
    /// All configured steps were taken.
    Completed,
    /// A loss, gradient or parameter became NaN or infinite at `step`; the parameters are those
    /// before that step.
    Diverged {
        /// The step (1-based) that failed.
        step: u64,
        /// What was not finite.
        what: String,
    },
    /// The run was asked to stop (Ctrl-C in the Python bindings) after `step` steps; a
    /// checkpoint of that step is written, so the run can be resumed.
    Interrupted {
        /// The steps done when it stopped.
        step: u64,
    },
}

/// The outcome of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainResult {
    /// Adam steps done in total (including those before a resume).
    pub steps: u64,
    /// The losses of the last step taken.
    pub last: LossParts,
    /// Training seconds in total (including those before a resume).
    pub seconds: f64,
    /// Why it stopped.
    pub stop: StopReason,
}

impl TrainResult {
    /// What `train` prints: steps, seconds and the last losses, and where the model went.
    pub fn summary(&self, model: &Path) -> String {
        format!(
            "trained {} steps in {:.1} s: loss {:.4e} (interior {:.4e}, terminal {:.4e}) -> {}",
            self.steps,
            self.seconds,
            self.last.total(),
            self.last.interior,
            self.last.terminal,
            model.display()
        )
    }
}

/// What observers see after each step.
pub struct StepReport<'a, T> {
    /// Steps done (1-based index of the step just taken).
    pub step: u64,
    /// Steps configured in total.
    pub total: u64,
    /// Loss terms of this step (evaluated before its update).
    pub losses: LossParts,
    /// The network after the update.
    pub net: &'a DgmNet<T>,
    /// The optimiser after the update.
    pub adam: &'a Adam<T>,
    /// The run's configuration.
    pub config: &'a Config,
    /// Training seconds so far.
    pub seconds: f64,
}

/// Watches a run; errors stop it.
pub trait Observer<T> {
    /// Called after every step.
    fn on_step(&mut self, report: &StepReport<'_, T>) -> Result<()>;
    /// Called once at the end (also after divergence, with the last good state).
    fn on_end(&mut self, _report: &StepReport<'_, T>, _stop: &StopReason) -> Result<()> {
        Ok(())
    }
}

/// Network, optimiser and configuration of a run.
#[derive(Debug, Clone)]
pub struct Trainer<T> {
    /// The run's configuration.
    pub config: Config,
    /// The network being trained.
    pub net: DgmNet<T>,
    /// Adam's state.
    pub adam: Adam<T>,
    /// Training seconds before this run was resumed (0 for a fresh run).
    pub seconds_before: f64,
}

impl<T: Real> Trainer<T> {
    /// A fresh run: Glorot initialisation from the seed.
    pub fn new(config: Validated) -> Self {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(config.seed);
        let net = DgmNet::glorot(config.architecture(), &mut rng);
        let fresh = AdamState::zeros(net.params.len());
        Self::resume(config, net, fresh, 0, 0.0)
    }

    /// Continues a run from its parameters, Adam state and step count.
    pub fn resume(
        config: Validated,
        net: DgmNet<T>,
        state: AdamState<T>,
        step: u64,
        seconds: f64,
    ) -> Self {
        let config = config.into_inner();
        let t = &config.training;
        let mut adam = Adam::new(
            net.params.len(),
            t.learning_rate,
            t.beta1,
            t.beta2,
            t.epsilon,
        );
        adam.average_decay = t.average_decay;
        adam.state = state;
        adam.step = step;
        Trainer {
            config,
            net,
            adam,
            seconds_before: seconds,
        }
    }

    /// Runs until `config.training.steps` steps are done or training diverges.
    pub fn run(&mut self, observers: &mut [&mut dyn Observer<T>]) -> Result<TrainResult> {
        self.run_until(observers, None)
    }

    /// [`Trainer::run`], also stopping ([`StopReason::Interrupted`]) before a step when
    /// `interrupt` is set.
    pub fn run_until(
        &mut self,
        observers: &mut [&mut dyn Observer<T>],
        interrupt: Option<&AtomicBool>,
    ) -> Result<TrainResult> {
        // The problem the value is trained on (the kinematic one under the tracking law).
        let value = self.config.value_config();
        let mut sampler = Sampler::of(&value);
        let final_gain = sampler.problem.cost.gain;
        let final_weight = sampler.problem.avoidance.weight;
        let total = self.config.training.steps;
        let every = self.config.sampling.resample_every;
        let mut grad = vec![T::zero(); self.net.params.len()];
        let mut buffers = LossBuffers::default();
        let mut backup = self.net.params.clone();
        let mut current: Option<(u64, InteriorBatch<T>, TerminalBatch<T>)> = None;
        // On-policy sampling: the trajectory points of refresh `k / trajectory_refresh`.
        let on_policy = self.config.sampling.trajectory_fraction > 0.0;
        let refresh_every = self.config.sampling.trajectory_refresh.max(1);
        let mut pool: Option<(u64, Vec<crate::train::sampling::Point>)> = None;
        let start = Instant::now();
        let mut last = LossParts::default();
        let mut stop = StopReason::Completed;
        while self.adam.step < total {
            let k = self.adam.step;
            if interrupt.is_some_and(|f| f.load(Ordering::Relaxed)) {
                stop = StopReason::Interrupted { step: k };
                break;
            }
            let b = k / every;
            let r = k / refresh_every;
            if on_policy && pool.as_ref().map(|p| p.0) != Some(r) {
                // The model (the moving average when kept), in f64 for the policy.
                let model = DgmNet {
                    arch: self.net.arch,
                    layout: self.net.layout.clone(),
                    params: (self.adam.output(&self.net.params).iter())
                        .map(|v| v.as_f64())
                        .collect(),
                };
                let points =
                    crate::train::sampling::trajectory_pool(&model, &value, self.config.seed, r)?;
                pool = Some((r, points));
                // The batch in use was drawn from the previous pool.
                current = None;
            }
            if current.as_ref().map(|c| c.0) != Some(b) {
                // The gain of the batch's first step (a continuation, when configured).
                sampler.problem.cost.gain =
                    schedule::cost_gain(&self.config.training, b * every, final_gain);
                // The obstacles' terms likewise (a continuation from none, when configured).
                let share = schedule::avoidance_share(&self.config.training, b * every);
                sampler.problem.avoidance.weight = share * final_weight;
                let (ib, tb) = sampler.batch::<T>(b, pool.as_ref().map(|p| &p.1[..]));
                current = Some((b, ib, tb));
            }
            let (_, ib, tb) = current.as_ref().expect("batch drawn above");
            let losses = loss_and_gradient_in(&mut buffers, &self.net, ib, tb, &mut grad);
            let bad = if !losses.interior.is_finite() {
                Some("interior loss")
            } else if !losses.terminal.is_finite() {
                Some("terminal loss")
            } else if grad.iter().any(|g| !g.is_finite()) {
                Some("loss gradient")
            } else {
                None
            };
            if let Some(what) = bad {
                stop = StopReason::Diverged {
                    step: k + 1,
                    what: what.into(),
                };
                break;
            }
            backup.copy_from_slice(&self.net.params);
            let adam_backup = self.adam.clone();
            self.adam.learning_rate = schedule::learning_rate(&self.config.training, k);
            self.adam.update(&mut self.net.params, &grad);
            if let Some((name, i)) = self.net.first_non_finite() {
                self.net.params.copy_from_slice(&backup);
                self.adam = adam_backup;
                stop = StopReason::Diverged {
                    step: k + 1,
                    what: format!("parameter {name}[{i}] after the update"),
                };
                break;
            }
            last = losses;
            let report = StepReport {
                step: self.adam.step,
                total,
                losses,
                net: &self.net,
                adam: &self.adam,
                config: &self.config,
                seconds: self.seconds_before + start.elapsed().as_secs_f64(),
            };
            for o in observers.iter_mut() {
                o.on_step(&report)?;
            }
        }
        let seconds = self.seconds_before + start.elapsed().as_secs_f64();
        let report = StepReport {
            step: self.adam.step,
            total,
            losses: last,
            net: &self.net,
            adam: &self.adam,
            config: &self.config,
            seconds,
        };
        for o in observers.iter_mut() {
            o.on_end(&report, &stop)?;
        }
        Ok(TrainResult {
            steps: self.adam.step,
            last,
            seconds,
            stop,
        })
    }
}

/// Options of [`train_to_dir`].
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Show a progress bar on the terminal.
    pub progress: bool,
    /// Replace an existing run in the directory.
    pub force: bool,
    /// When set during the run, it stops before the next step with a checkpoint of the steps
    /// done and returns [`Error::Interrupted`] (the run directory stays resumable).
    pub interrupt: Option<Arc<AtomicBool>>,
    /// A model whose weights start a fresh run ([`Trainer::warm`]); recorded in the run's
    /// `init.json` with the file's checksum.
    pub init: Option<PathBuf>,
}

/// Trains `config` into `dir` (fresh run), writing model, checkpoints, losses and config.
/// Refuses to overwrite an existing run unless `options.force`.
pub fn train_to_dir(config: &Validated, dir: &Path, options: RunOptions) -> Result<TrainResult> {
    let run = RunDir {
        dir: dir.to_path_buf(),
    };
    if !options.force && run.holds_a_run() {
        return Err(Error::invalid(
            "--out",
            format!(
                "{} already holds a run; use --resume {} to continue it, --force to replace it, or another --out",
                dir.display(),
                dir.display()
            ),
        ));
    }
    // A model that cannot start this run is refused before anything is written.
    let warm = (options.init.as_deref())
        .map(|from| warm::WarmStart::read(config, from))
        .transpose()?;
    let _lock = RunLock::acquire(dir)?;
    // Files of an earlier run (replaced with --force, or left by one that failed early) stay
    // whole until the new run has a checkpoint.
    let stash = if run.files().iter().any(|f| f.exists()) {
        Some(Stash::take(&run)?)
    } else {
        None
    };
    fn start<T: Real>(config: &Validated, warm: Option<&warm::WarmStart>) -> Trainer<T> {
        match warm {
            Some(w) => Trainer::started(config.clone(), w),
            None => Trainer::new(config.clone()),
        }
    }
    let result = crate::fsutil::write_atomic(&run.config(), config.to_toml().as_bytes())
        .and_then(|()| warm.as_ref().map_or(Ok(()), |w| w.record(&run)))
        .and_then(|()| match config.training.precision {
            Precision::F32 => run_with(start::<f32>(config, warm.as_ref()), &run, options, 0),
            Precision::F64 => run_with(start::<f64>(config, warm.as_ref()), &run, options, 0),
        });
    match stash {
        Some(s) if result.is_err() && !run.checkpoint().exists() => s.restore()?,
        Some(s) => s.discard()?,
        None => {}
    }
    result
}

/// Continues the run in `dir` from its checkpoint; `steps` (if given) replaces the total.
/// The result equals that of an uninterrupted run with the same configuration. An `overlay`
/// TOML file may change the `[training]` table (nothing else), as long as the steps already
/// done keep their learning rates ([`schedule::is_prefix`]): for
/// example a late learning-rate decay (`final_learning_rate`, `decay_start`) and more steps.
pub fn resume_dir(
    dir: &Path,
    steps: Option<u64>,
    overlay: Option<&Path>,
    options: RunOptions,
) -> Result<TrainResult> {
    let run = RunDir {
        dir: dir.to_path_buf(),
    };
    let path = run.checkpoint();
    let loaded = crate::checkpoint::load(&path)?;
    let config = loaded.info.config.clone().ok_or_else(|| {
        Error::checkpoint(
            &path,
            "metadata field `auv_dgm.config` is missing: not a checkpoint of ours",
        )
    })?;
    let done = loaded.info.step;
    if let Some(s) = steps
        && s < done
    {
        return Err(Error::invalid(
            "--steps",
            format!(
                "is {s} but the run in {} has already done {done} steps: give at least {done}",
                dir.display()
            ),
        ));
    }
    let next = Config::assemble(
        &config,
        overlay,
        Overrides {
            steps,
            ..Overrides::default()
        },
    )?;
    if let Some(file) = overlay {
        check_extension(&config, &next, done).map_err(|message| Error::Config {
            path: file.to_path_buf(),
            message,
        })?;
    }
    continue_run(&run, loaded, next, options)
}

/// Whether a run of `old` with `done` steps may go on as a run of `new`: the same problem,
/// network and sampling, and a training table whose first `done` steps are those done.
fn check_extension(old: &Config, new: &Config, done: u64) -> std::result::Result<(), String> {
    let mut same = new.clone();
    same.training = old.training;
    if same != *old {
        return Err("a resumed run can change only its [training] table (steps, learning-rate schedule, checkpoints); start a new run with --out to change the problem, network or sampling".into());
    }
    if !schedule::is_prefix(&old.training, &new.training, done) {
        return Err(format!(
            "the new [training] table must keep the {done} steps already done as they were (the same optimiser and the same learning rate at each; a decay must start at decay_start >= {done}) and have at least {done} steps"
        ));
    }
    Ok(())
}

/// Trains `config` in `dir` for a study: reuses or continues an earlier run of the same
/// configuration there, or one that is its beginning (an earlier, shorter schedule)
/// ([`extend_dir`]), and replaces any other; with a progress bar when `progress`.
pub fn reuse_or_train(config: &Validated, dir: &Path, progress: bool) -> Result<TrainResult> {
    let options = RunOptions {
        progress,
        ..RunOptions::default()
    };
    match extend_dir(dir, config, options.clone())? {
        Some(r) => Ok(r),
        None => train_to_dir(
            config,
            dir,
            RunOptions {
                force: true,
                ..options
            },
        ),
    }
}

/// When the run in `dir` is the beginning of a run of `config` (see [`resume_dir`]'s overlay
/// rule), continues it as such and returns `Some`; `None` when there is no such run there
/// (no checkpoint, or one of something else), leaving `dir` untouched.
pub fn extend_dir(
    dir: &Path,
    config: &Validated,
    options: RunOptions,
) -> Result<Option<TrainResult>> {
    let run = RunDir {
        dir: dir.to_path_buf(),
    };
    let Ok(loaded) = crate::checkpoint::load(&run.checkpoint()) else {
        return Ok(None);
    };
    match &loaded.info.config {
        Some(old) if check_extension(old, config, loaded.info.step).is_ok() => {
            let config = config.clone();
            continue_run(&run, loaded, config, options).map(Some)
        }
        _ => Ok(None),
    }
}

fn continue_run(
    run: &RunDir,
    loaded: crate::checkpoint::Loaded,
    config: Validated,
    options: RunOptions,
) -> Result<TrainResult> {
    let _lock = RunLock::acquire(&run.dir)?;
    let path = run.checkpoint();
    let adam = loaded.adam.ok_or_else(|| {
        Error::checkpoint(
            &path,
            "tensors `adam.m`/`adam.v` are missing: not a training checkpoint",
        )
    })?;
    crate::fsutil::write_atomic(&run.config(), config.to_toml().as_bytes())?;
    let step = loaded.info.step;
    let seconds = loaded.info.seconds;
    match config.training.precision {
        Precision::F32 => {
            let st = AdamState {
                m: adam.m.iter().map(|v| *v as f32).collect(),
                v: adam.v.iter().map(|v| *v as f32).collect(),
                average: adam.average.iter().map(|v| *v as f32).collect(),
            };
            run_with(
                Trainer::resume(config, loaded.net.cast::<f32>(), st, step, seconds),
                run,
                options,
                step,
            )
        }
        Precision::F64 => run_with(
            Trainer::resume(config, loaded.net, adam, step, seconds),
            run,
            options,
            step,
        ),
    }
}

fn run_with<T: Real>(
    mut trainer: Trainer<T>,
    run: &RunDir,
    options: RunOptions,
    start: u64,
) -> Result<TrainResult> {
    let mut log = observers::LossLog::open(&run.losses(), start)?;
    let mut ckpt = observers::Checkpointer::new(run.clone());
    let mut bar = observers::Progress::new(options.progress, trainer.config.training.steps, start);
    let mut obs: Vec<&mut dyn Observer<T>> = vec![&mut log, &mut ckpt, &mut bar];
    let result = trainer.run_until(&mut obs, options.interrupt.as_deref())?;
    match &result.stop {
        StopReason::Diverged { step, what } => Err(Error::Diverged {
            step: *step,
            what: what.clone(),
            checkpoint: ckpt.last_written().map_or_else(
                || "none written yet".to_string(),
                |s| format!("{} at step {s}", run.checkpoint().display()),
            ),
        }),
        StopReason::Interrupted { step } => Err(Error::Interrupted {
            step: *step,
            dir: run.dir.clone(),
        }),
        StopReason::Completed => Ok(result),
    }
}
