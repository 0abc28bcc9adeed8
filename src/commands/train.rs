//! `train`: a new run from a preset, a file laid over it and overrides, or a run continued
//! from its checkpoint.

use crate::config::{Config, Recipe};
use crate::train::{RunDir, RunOptions, resume_dir, train_to_dir};
use crate::{Error, Result};
use std::path::{Path, PathBuf};

/// The settings of `train`.
#[derive(Debug, Clone)]
pub struct TrainArgs {
    /// Preset, field, mission file (with [`TrainRun::Resume`], laid over the run's own
    /// configuration), seed and steps.
    pub recipe: Recipe,
    /// A new run, or one to continue.
    pub run: TrainRun,
    /// Progress bar, `--force` over an existing run, and `--init`: a model whose weights start
    /// a new run, on the preset's fine-tuning schedule
    /// ([`crate::config::TrainingConfig::fine_tuning`]).
    pub options: RunOptions,
}

/// The run that `train` writes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TrainRun {
    /// A new run in this directory (`--out`).
    New(PathBuf),
    /// The run in this directory, continued from its checkpoint (`--resume`).
    Resume(PathBuf),
}

impl TrainRun {
    /// The run's directory.
    pub fn dir(&self) -> &Path {
        match self {
            TrainRun::New(dir) | TrainRun::Resume(dir) => dir,
        }
    }
}

/// Trains (or continues) the run; returns its summary line.
pub fn train(args: &TrainArgs) -> Result<String> {
    let options = args.options.clone();
    let dir = args.run.dir();
    // The run rewrites its own files: none of them may be the --config read.
    if let Some(c) = &args.recipe.config {
        RunDir {
            dir: dir.to_path_buf(),
        }
        .refuse_overwriting("--config", c)?;
    }
    let result = match &args.run {
        TrainRun::Resume(_) if options.init.is_some() => {
            return Err(Error::invalid(
                "--init",
                "starts a new run; a resumed run continues from its own checkpoint (leave out --init or --resume)",
            ));
        }
        TrainRun::Resume(_) => resume_dir(
            dir,
            args.recipe.steps,
            args.recipe.config.as_deref(),
            options,
        )?,
        TrainRun::New(_) => {
            let mut base = args.recipe.base();
            if options.init.is_some() {
                base.training = base.training.fine_tuning();
            }
            let cfg = Config::assemble(
                &base,
                args.recipe.config.as_deref(),
                args.recipe.overrides(),
            )?;
            train_to_dir(&cfg, dir, options)?
        }
    };
    Ok(result.summary(&dir.join("model.safetensors")))
}
