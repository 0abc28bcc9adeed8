//! Each subcommand's parsed arguments turned into the library's settings.

use super::*;
use auv_dgm::commands::ModelToRun;
use auv_dgm::commands::evaluate::EvaluateArgs;
use auv_dgm::commands::map::MapArgs;
use auv_dgm::commands::operate::OperateArgs;
use auv_dgm::commands::optimal::OptimalArgs;
use auv_dgm::commands::perturb::PerturbArgs;
use auv_dgm::commands::plan::PlanArgs;
use auv_dgm::commands::sample::SampleArgs;
use auv_dgm::commands::train::{TrainArgs, TrainRun};
use auv_dgm::config::Recipe;
use auv_dgm::control::loaded::ModelFile;
use auv_dgm::fsutil::OutputDir;
use auv_dgm::model::gridded::perturb::Perturbation;
use auv_dgm::report::ReproduceOptions;
use auv_dgm::report::study::{StudyController, StudyOptions};
use auv_dgm::train::RunOptions;

impl From<ReproduceArgs> for ReproduceOptions {
    fn from(a: ReproduceArgs) -> Self {
        ReproduceOptions {
            preset: a.preset.into(),
            authors: a.authors,
            initial_states: a.initial_states,
            seed: a.seed,
            config: a.config,
            optimal: !a.no_optimal,
            output: output(a.out, a.force, a.quiet),
        }
    }
}

/// The output folder a command line names, with `--force` and `--quiet`.
fn output(dir: PathBuf, force: bool, quiet: bool) -> OutputDir {
    OutputDir {
        dir,
        force,
        progress: !quiet,
    }
}

/// The recipe a command line names: its preset, the preset's field, the mission file, steps
/// and seed.
fn recipe(
    preset: super::Recipe,
    disturbance: Field,
    config: Option<PathBuf>,
    steps: Option<u64>,
    seed: Option<u64>,
) -> Recipe {
    Recipe {
        preset: preset.into(),
        disturbance: disturbance.into(),
        config,
        steps,
        seed,
    }
}

impl From<StudyArgs> for StudyOptions {
    fn from(a: StudyArgs) -> Self {
        StudyOptions {
            controller: match a.model {
                Some(path) => StudyController::Model(ModelFile {
                    path,
                    current_file: a.current_file,
                }),
                None => StudyController::Train(recipe(
                    a.preset,
                    a.disturbance,
                    a.config,
                    a.steps,
                    a.seed,
                )),
            },
            initial_states: a.initial_states,
            optimal: !a.no_optimal,
            output: output(a.out, a.force, a.quiet),
            truth: a.truth,
            target: a.target,
        }
    }
}

impl TryFrom<TrainCli> for TrainArgs {
    type Error = auv_dgm::Error;
    fn try_from(a: TrainCli) -> Result<Self, Self::Error> {
        let run = match (a.resume, a.out) {
            (Some(dir), _) => TrainRun::Resume(dir),
            (None, Some(dir)) => TrainRun::New(dir),
            (None, None) => {
                return Err(auv_dgm::Error::invalid(
                    "--out",
                    "give the run's directory (or --resume DIR to continue one)",
                ));
            }
        };
        Ok(TrainArgs {
            recipe: recipe(a.preset, a.disturbance, a.config, a.steps, a.seed),
            run,
            options: RunOptions {
                progress: !a.quiet,
                force: a.force,
                interrupt: None,
                init: a.init,
            },
        })
    }
}

impl From<RunCli> for ModelToRun {
    fn from(a: RunCli) -> Self {
        ModelToRun {
            model: ModelFile {
                path: a.model,
                current_file: a.current_file,
            },
            disturbance: a.disturbance.map(Into::into),
            controller: a.guidance.into(),
            target: a.target,
        }
    }
}

impl From<EvaluateCli> for EvaluateArgs {
    fn from(a: EvaluateCli) -> Self {
        EvaluateArgs {
            truth: a.run.truth.clone(),
            run: a.run.into(),
            initial_states: a.initial_states,
            json: a.json,
            csv: a.csv,
            optimal: a.optimal,
            geojson: a.geojson,
        }
    }
}

impl From<OptimalCli> for OptimalArgs {
    fn from(a: OptimalCli) -> Self {
        OptimalArgs {
            disturbance: a.disturbance.map(Into::into),
            initial_states: a.initial_states,
            json: a.json,
            model: a.model.map(|path| ModelFile {
                path,
                current_file: a.current_file,
            }),
            progress: !a.quiet,
            grid_search: a.grid_search,
            target: a.target,
        }
    }
}

impl From<PlanCli> for PlanArgs {
    fn from(a: PlanCli) -> Self {
        PlanArgs {
            truth: a.run.truth.clone(),
            run: a.run.into(),
            from: a.from,
            csv: a.csv,
            geojson: a.geojson,
            waypoints: a.waypoints,
            every: a.every,
        }
    }
}

impl From<MapCli> for MapArgs {
    fn from(a: MapCli) -> Self {
        MapArgs {
            geojson: a.geojson,
            config: a.config,
            out: a.out,
        }
    }
}

impl From<OperateCli> for OperateArgs {
    fn from(a: OperateCli) -> Self {
        OperateArgs {
            config: a.config,
            preset: a.preset.into(),
            initial_states: a.initial_states,
            truth: a.truth,
            forecasts: a.forecasts,
            first_model: a.first_model,
            retrain_steps: a.retrain_steps,
            output: output(a.out, a.force, a.quiet),
        }
    }
}

impl From<PerturbCli> for PerturbArgs {
    fn from(a: PerturbCli) -> Self {
        PerturbArgs {
            forecast: a.forecast,
            out: a.out,
            depth_index: a.depth_index,
            perturbation: Perturbation {
                time_shift: a.time_shift * 3600.0,
                rms: a.rms,
                length: a.length,
                period: a.period,
                seed: a.seed,
            },
        }
    }
}

impl From<SampleStatesCli> for SampleArgs {
    fn from(a: SampleStatesCli) -> Self {
        SampleArgs {
            count: a.count,
            seed: a.seed,
            out: a.out,
            config: a.config,
            distance: a.distance,
            lonlat: a.lonlat,
            target: a.target,
            targets: a.targets,
        }
    }
}
