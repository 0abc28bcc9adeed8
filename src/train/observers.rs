//! Observers of a training run: progress bar, loss log, checkpoints.

use super::{Observer, RunDir, StepReport, StopReason};
use crate::checkpoint;
use crate::net::Real;
use crate::{Error, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Writes `step,interior,terminal,total` for every step to `losses.csv`.
pub struct LossLog {
    path: PathBuf,
    out: std::io::BufWriter<std::fs::File>,
}

impl LossLog {
    /// Opens the log. With `resume_step > 0`, keeps the rows of steps `<= resume_step` (a run
    /// killed after its last checkpoint may have logged more) and appends after them.
    pub fn open(path: &Path, resume_step: u64) -> Result<Self> {
        let header = "step,interior,terminal,total\n";
        let mut kept = String::from(header);
        if resume_step > 0 {
            // A log deleted since leaves the earlier steps unrecorded; the run goes on.
            let text = match std::fs::read_to_string(path) {
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
                other => other.map_err(|e| Error::io(path, e))?,
            };
            for line in text.lines().skip(1) {
                match line.split(',').next().and_then(|s| s.parse::<u64>().ok()) {
                    Some(s) if s <= resume_step => {
                        kept.push_str(line);
                        kept.push('\n');
                    }
                    _ => {}
                }
            }
        }
        crate::fsutil::write_atomic(path, kept.as_bytes())?;
        let f = std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|e| Error::io(path, e))?;
        Ok(LossLog {
            path: path.to_path_buf(),
            out: std::io::BufWriter::new(f),
        })
    }
}

impl<T: Real> Observer<T> for LossLog {
    fn on_step(&mut self, r: &StepReport<'_, T>) -> Result<()> {
        let l = r.losses;
        writeln!(
            self.out,
            "{},{:.9e},{:.9e},{:.9e}",
            r.step,
            l.interior,
            l.terminal,
            l.total()
        )
        .map_err(|e| Error::io(&self.path, e))?;
        if r.step.is_multiple_of(r.config.training.checkpoint_every) {
            self.out.flush().map_err(|e| Error::io(&self.path, e))?;
        }
        Ok(())
    }
    fn on_end(&mut self, _r: &StepReport<'_, T>, _stop: &StopReason) -> Result<()> {
        self.out.flush().map_err(|e| Error::io(&self.path, e))
    }
}

/// Writes `checkpoint.safetensors` (with Adam's state) and `model.safetensors` every
/// `checkpoint_every` steps and at a completed end. After divergence nothing is written, so the
/// last good checkpoint stays.
pub struct Checkpointer {
    run: RunDir,
    last: Option<u64>,
}

impl Checkpointer {
    /// Checkpoints into `run`.
    pub fn new(run: RunDir) -> Self {
        Checkpointer { run, last: None }
    }

    /// The step of the last checkpoint written by this observer.
    pub fn last_written(&self) -> Option<u64> {
        self.last
    }

    fn write<T: Real>(&mut self, r: &StepReport<'_, T>) -> Result<()> {
        checkpoint::save(
            &self.run.checkpoint(),
            r.net,
            r.config,
            r.step,
            r.seconds,
            Some(&r.adam.state),
        )?;
        // The model is the moving average of the iterates when one is kept.
        let out = r.adam.output(&r.net.params);
        if out.as_ptr() == r.net.params.as_ptr() {
            checkpoint::save(&self.run.model(), r.net, r.config, r.step, r.seconds, None)?;
        } else {
            let mut net = r.net.clone();
            net.params.copy_from_slice(out);
            checkpoint::save(&self.run.model(), &net, r.config, r.step, r.seconds, None)?;
        }
        self.last = Some(r.step);
        Ok(())
    }
}

impl<T: Real> Observer<T> for Checkpointer {
    fn on_step(&mut self, r: &StepReport<'_, T>) -> Result<()> {
        if r.step.is_multiple_of(r.config.training.checkpoint_every) {
            self.write(r)?;
        }
        Ok(())
    }
    fn on_end(&mut self, r: &StepReport<'_, T>, stop: &StopReason) -> Result<()> {
        let keeps = matches!(stop, StopReason::Completed | StopReason::Interrupted { .. });
        if keeps && self.last != Some(r.step) {
            self.write(r)?;
        }
        Ok(())
    }
}

/// A progress bar with step, the loss terms and the time left.
pub struct Progress {
    bar: Option<indicatif::ProgressBar>,
}

impl Progress {
    /// A bar for `total` steps starting at `start`; hidden when `show` is false.
    pub fn new(show: bool, total: u64, start: u64) -> Self {
        let bar = crate::progress::bar(show, "", total, start, "steps");
        Progress { bar }
    }
}

impl<T: Real> Observer<T> for Progress {
    fn on_step(&mut self, r: &StepReport<'_, T>) -> Result<()> {
        if let Some(b) = &self.bar {
            b.set_position(r.step);
            if r.step.is_multiple_of(10) || r.step == r.total {
                let l = r.losses;
                b.set_message(format!(
                    "loss {:.3e} (interior {:.3e}, terminal {:.3e})",
                    l.total(),
                    l.interior,
                    l.terminal
                ));
            }
        }
        Ok(())
    }
    fn on_end(&mut self, _r: &StepReport<'_, T>, _stop: &StopReason) -> Result<()> {
        if let Some(b) = &self.bar {
            b.finish();
        }
        Ok(())
    }
}

/// One run's loss history: `(step, interior, terminal, total)`.
#[derive(Debug, Clone)]
pub struct LossCurve {
    /// Panel title.
    pub label: String,
    /// Rows of `losses.csv`.
    pub rows: Vec<[f64; 4]>,
}

/// Reads `losses.csv` (`step,interior,terminal,total`).
pub fn read_losses(path: &Path, label: &str) -> Result<LossCurve> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        let v: Vec<f64> = line
            .split(',')
            .filter_map(|s| s.trim().parse().ok())
            .collect();
        if v.len() != 4 {
            return Err(Error::Csv {
                path: path.to_path_buf(),
                line: i + 1,
                message: "expected 4 numbers step,interior,terminal,total".into(),
            });
        }
        rows.push([v[0], v[1], v[2], v[3]]);
    }
    Ok(LossCurve {
        label: label.to_string(),
        rows,
    })
}
