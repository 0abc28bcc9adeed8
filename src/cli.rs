//! The command line's arguments (`clap`): one variant of [`Command`] per subcommand, with its
//! help text. `main.rs` dispatches each to the library.

use crate::config::{Precision, Preset};
use crate::model::disturbance::DisturbanceName;
use crate::report::ReproduceOptions;
use crate::report::study::StudyOptions;
use clap::{Parser, Subcommand};
use std::path::PathBuf;

/// `auv-dgm [--threads T] COMMAND ...`.
#[derive(Parser)]
#[command(
    name = "auv-dgm",
    version,
    about = "Optimal AUV motion planning in ocean disturbances with the Deep Galerkin Method"
)]
pub struct Cli {
    /// Worker threads (default: all cores).
    #[arg(long, global = true)]
    pub threads: Option<usize>,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Subcommand)]
pub enum Command {
    /// Train a DGM value network on the surrogate problem.
    Train {
        /// Disturbance field (a [disturbance] table in --config replaces it).
        #[arg(long, value_enum, default_value_t = DisturbanceName::Swirl)]
        disturbance: DisturbanceName,
        /// Recipe: `quick` (default, minutes), `best` (closest to the optimum) or `paper` (the
        /// authors' full recipe).
        #[arg(long, value_enum, default_value_t = Preset::Quick)]
        preset: Preset,
        /// TOML file laid over the preset (only the fields it names change); with --resume,
        /// laid over the run's own configuration, and only its [training] table may change
        /// (for example a late learning-rate decay).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Total Adam steps (overrides preset and config).
        #[arg(long)]
        steps: Option<u64>,
        /// Seed of every random choice (overrides preset and config).
        #[arg(long)]
        seed: Option<u64>,
        /// Output directory: model.safetensors, checkpoint.safetensors, losses.csv, config.toml.
        #[arg(long, required_unless_present = "resume")]
        out: Option<PathBuf>,
        /// Continue the run in this directory from its checkpoint.
        #[arg(long, conflicts_with_all = ["out", "seed", "preset", "disturbance"])]
        resume: Option<PathBuf>,
        /// Replace an existing run in --out.
        #[arg(long)]
        force: bool,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Evaluate a network in closed loop against the baseline (the paper's Tables 1 and 2).
    Evaluate {
        /// Network file (ours or the authors').
        #[arg(long)]
        model: PathBuf,
        /// CSV of initial states with columns x,y,vx,vy.
        #[arg(long)]
        initial_states: PathBuf,
        /// Disturbance, needed for networks whose metadata names none (the authors').
        #[arg(long, value_enum)]
        disturbance: Option<DisturbanceName>,
        /// Output JSON (the shape of one entry of authors_results.json).
        #[arg(long)]
        json: PathBuf,
        /// Optional per-state CSV.
        #[arg(long)]
        csv: Option<PathBuf>,
        /// Also compute the true optimum of both problems and the gaps to it.
        #[arg(long)]
        optimal: bool,
        /// For a model trained in a gridded field: its forecast file, moved (the data must be
        /// the same: its checksum is recorded in the model).
        #[arg(long)]
        current_file: Option<PathBuf>,
        /// Terminal guidance (m): within this distance of the target the DGM controller heads
        /// straight for it; replaces the model's `[problem] capture_radius` (0: none).
        #[arg(long)]
        capture_radius: Option<f64>,
        /// The obstacle guard's look-ahead (s): a DGM control whose path, the heading held
        /// this long, would touch an obstacle or land turns to the clear heading whose path
        /// ends nearest the target through the water; replaces the model's
        /// `[problem] guard_lookahead` (0: none).
        #[arg(long)]
        guard_lookahead: Option<f64>,
    },
    /// The true optimum of both problems for each initial state, by direct optimisation over the
    /// whole control sequence (adjoint gradients, L-BFGS, multi-start).
    Optimal {
        /// Disturbance field: the paper's problem in it, or with --model the field that
        /// replaces the model's own (by default the model's, a gridded forecast included).
        #[arg(long, value_enum, required_unless_present = "model")]
        disturbance: Option<DisturbanceName>,
        /// CSV of initial states (x,y,vx,vy).
        #[arg(long)]
        initial_states: PathBuf,
        /// Output JSON: surrogate and original, each with J_optimal and controls.
        #[arg(long)]
        json: PathBuf,
        /// A network whose closed-loop controls serve as an extra warm start.
        #[arg(long)]
        model: Option<PathBuf>,
        /// With --model trained in a gridded field: its forecast file, moved.
        #[arg(long, requires = "model")]
        current_file: Option<PathBuf>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// A kinematic vehicle among forecast land: only the land-aware grid search's
        /// earliest arrival per state (seconds; JSON `{"grid_search": [...]}`), without the
        /// direct optimiser (which starts from its route, and takes far longer).
        #[arg(long, requires = "model")]
        grid_search: bool,
    },
    /// Plan one DGM trajectory from a state: time, state, control and cost so far.
    Plan {
        /// Network file.
        #[arg(long)]
        model: PathBuf,
        /// Start state `x,y,vx,vy` (or `x,y`: at rest, or a kinematic vehicle's position).
        #[arg(long, allow_hyphen_values = true)]
        from: String,
        /// Disturbance, for networks whose metadata names none.
        #[arg(long, value_enum)]
        disturbance: Option<DisturbanceName>,
        /// Write the trajectory here instead of printing it.
        #[arg(long)]
        csv: Option<PathBuf>,
        /// For a model trained in a gridded field: its forecast file, moved (the data must be
        /// the same: its checksum is recorded in the model).
        #[arg(long)]
        current_file: Option<PathBuf>,
        /// Terminal guidance (m): within this distance of the target the DGM controller heads
        /// straight for it; replaces the model's `[problem] capture_radius` (0: none).
        #[arg(long)]
        capture_radius: Option<f64>,
        /// The obstacle guard's look-ahead (s): a DGM control whose path, the heading held
        /// this long, would touch an obstacle or land turns to the clear heading whose path
        /// ends nearest the target through the water; replaces the model's
        /// `[problem] guard_lookahead` (0: none).
        #[arg(long)]
        guard_lookahead: Option<f64>,
    },
    /// Train (or load the authors' networks for) all three disturbances, evaluate, draw every
    /// figure and write DIR/report.md.
    Reproduce(ReproduceOptions),
    /// The general form of `reproduce` for one problem (any target, units, field, obstacles):
    /// train from --config (or take --model), evaluate against the baseline and the optimum,
    /// draw every figure and write DIR/report.md.
    Study(StudyOptions),
    /// Draw initial states as the paper does (x, y ~ U[-8, 8] m, vx, vy ~ U[-2, 2] m/s) into a CSV;
    /// with --config, in that problem's units around its target and outside its obstacles.
    SampleStates {
        /// Number of states.
        #[arg(long, default_value_t = 100)]
        count: usize,
        /// Seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// A problem (TOML, as for `train --config`): states `x - x_T, y - y_T ~ U[-8 L, 8 L]`,
        /// `vx, vy ~ U[-2 V, 2 V]` in its scales, drawn again while inside an obstacle.
        #[arg(long)]
        config: Option<PathBuf>,
        /// With --config: instead, positions at a distance `lo..hi` (m) from the target
        /// (uniform over the ring's area) inside the sampling box and outside every obstacle
        /// (land included), velocities `vx, vy ~ U[-V/2, V/2]`.
        #[arg(long, requires = "config", value_name = "LO,HI")]
        distance: Option<String>,
        /// Output CSV (columns x,y,vx,vy).
        #[arg(long)]
        out: PathBuf,
    },
    /// Time full training steps (forward, derivatives, loss, gradients, Adam).
    Bench {
        /// Interior points (and as many terminal points).
        #[arg(long, default_value_t = 10_000)]
        points: usize,
        /// Timed steps (after one warm-up step).
        #[arg(long, default_value_t = 10)]
        steps: usize,
        /// Precision.
        #[arg(long, value_enum, default_value_t = Precision::F32)]
        precision: Precision,
        /// Time control queries (one state; a batch of 10^4) instead of training steps.
        #[arg(long)]
        inference: bool,
        /// Time whole training steps of the quick preset without and with ten obstacles
        /// (alternating, this many repetitions of --steps steps each) instead.
        #[arg(long, conflicts_with = "inference")]
        obstacles: Option<usize>,
        /// Time whole training steps of the quick preset on this mission (a gridded forecast)
        /// against the same mission in a constant field (alternating, 5 repetitions of --steps
        /// steps each) instead.
        #[arg(long, conflicts_with_all = ["inference", "obstacles"])]
        gridded: Option<PathBuf>,
    },
}
