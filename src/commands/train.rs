//! `train`: a new run from a preset, a file laid over it and overrides, or a run continued
//! from its checkpoint.

use crate::config::{Config, Recipe};
use crate::train::{RunDir, RunOptions, resume_dir, train_to_dir};
use crate::{Error, Result};
use std::path::PathBuf;

/// The settings of `train`.
#[derive(Debug, Clone)]
pub struct TrainArgs {
    /// Preset, field, mission file (with `resume`, laid over the run's own configuration),
    /// seed and steps.
    pub recipe: Recipe,
    /// The new run's directory.
    pub out: Option<PathBuf>,
    /// The run to continue.
    pub resume: Option<PathBuf>,
    /// Replace an existing run in `out`.
    pub force: bool,
    /// Show a progress bar.
    pub progress: bool,
    /// Start from this model's weights, on the preset's fine-tuning schedule
    /// ([`crate::config::TrainingConfig::fine_tuning`]).
    pub init: Option<PathBuf>,
}

/// Trains (or continues) the run; returns its summary line.
pub fn train(args: &TrainArgs) -> Result<String> {
    let options = RunOptions {
        progress: args.progress,
        force: args.force,
        interrupt: None,
        init: args.init.clone(),
    };
    if args.init.is_some() && args.resume.is_some() {
        return Err(Error::invalid(
            "--init",
            "starts a new run; a resumed run continues from its own checkpoint (leave out --init or --resume)",
        ));
    }
    // The run rewrites its own files: none of them may be the --config read.
    if let (Some(c), Some(dir)) = (
        &args.recipe.config,
        args.resume.as_ref().or(args.out.as_ref()),
    ) {
        RunDir { dir: dir.clone() }.refuse_overwriting("--config", c)?;
    }
    let (result, dir) = match (&args.resume, &args.out) {
        (Some(dir), _) => (
            resume_dir(
                dir,
                args.recipe.steps,
                args.recipe.config.as_deref(),
                options,
            )?,
            dir,
        ),
        (None, Some(dir)) => {
            let mut base = args.recipe.base();
            if args.init.is_some() {
                base.training = base.training.fine_tuning();
            }
            let cfg = Config::assemble(
                &base,
                args.recipe.config.as_deref(),
                args.recipe.overrides(),
            )?;
            (train_to_dir(&cfg, dir, options)?, dir)
        }
        (None, None) => {
            return Err(Error::invalid(
                "--out",
                "give the run's directory (or --resume DIR to continue one)",
            ));
        }
    };
    Ok(result.summary(&dir.join("model.safetensors")))
}
