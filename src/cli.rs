//! The command line's arguments (`clap`, in the binary only): one variant of [`Command`] per
//! subcommand, with its help text, each turned into the library's settings for that command.

use auv_dgm::config::{ControllerConfig, Precision, Preset};
use auv_dgm::model::disturbance::DisturbanceName;
use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

/// `--target X,Y` through the library's parser ([`auv_dgm::control::states::parse_target`]).
fn target_arg(text: &str) -> Result<auv_dgm::model::gridded::Position, String> {
    auv_dgm::control::states::parse_target(text).map_err(|e| e.to_string())
}

mod convert;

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

/// A preset field.
#[derive(Clone, Copy, ValueEnum)]
pub enum Field {
    /// The paper's swirl.
    Swirl,
    /// The paper's horizontal current.
    Current,
    /// The paper's constant field.
    Constant,
    /// No current.
    None,
}

impl From<Field> for DisturbanceName {
    fn from(f: Field) -> Self {
        match f {
            Field::Swirl => DisturbanceName::Swirl,
            Field::Current => DisturbanceName::Current,
            Field::Constant => DisturbanceName::Constant,
            Field::None => DisturbanceName::None,
        }
    }
}

/// A training recipe.
#[derive(Clone, Copy, ValueEnum)]
pub enum Recipe {
    /// Minutes per field; beats the baseline.
    Quick,
    /// The authors' recipe (hours).
    Paper,
    /// Closest to the optimum on both costs at once (about 7 minutes per field).
    Best,
    /// The minimum time, from the reach value's level set (about 10 minutes per field).
    MinTime,
    /// The authors' cost itself, near its optimum (about 7 minutes per field).
    Surrogate,
}

impl From<Recipe> for Preset {
    fn from(r: Recipe) -> Self {
        match r {
            Recipe::Quick => Preset::Quick,
            Recipe::Paper => Preset::Paper,
            Recipe::Best => Preset::Best,
            Recipe::MinTime => Preset::MinTime,
            Recipe::Surrogate => Preset::Surrogate,
        }
    }
}

/// Arithmetic of a training step.
#[derive(Clone, Copy, ValueEnum)]
pub enum Bits {
    /// 32-bit floats (the default).
    F32,
    /// 64-bit floats.
    F64,
}

/// The controller settings that replace a model's own.
#[derive(Args)]
pub struct GuidanceArgs {
    /// Within this distance (m) of the target, head straight for it (0: off); replaces the
    /// model's own.
    #[arg(long)]
    pub capture_radius: Option<f64>,
    /// Look-ahead (s) of the obstacle guard: a heading that would touch land or an obstacle
    /// within this time turns to the nearest clear one (0: off); replaces the model's own.
    #[arg(long)]
    pub guard_lookahead: Option<f64>,
    /// The obstacle guard's allowance for a wrong forecast (m/s): its held paths drift this
    /// fast towards the nearest land (0: the forecast as it is); replaces the model's own.
    #[arg(long)]
    pub guard_drift: Option<f64>,
}

impl From<GuidanceArgs> for ControllerConfig {
    fn from(g: GuidanceArgs) -> Self {
        ControllerConfig {
            capture_radius: g.capture_radius,
            guard_lookahead: g.guard_lookahead,
            guard_drift: g.guard_drift,
            law: None,
        }
    }
}

/// The subcommands.
#[derive(Subcommand)]
pub enum Command {
    /// Train a value network for a mission.
    Train(TrainCli),
    /// Evaluate a network in closed loop against the baseline (the paper's Tables 1 and 2).
    Evaluate(EvaluateCli),
    /// The true optimum of both problems for each initial state.
    Optimal(OptimalCli),
    /// Plan one trajectory from a state: time, state, control and cost so far.
    Plan(PlanCli),
    /// The paper's study: train (or load the authors' networks) for the three fields,
    /// evaluate, draw every figure, write DIR/report.md.
    Reproduce(ReproduceArgs),
    /// One mission end to end: train (or take --model), evaluate against the baseline and the
    /// optimum, draw every figure, write DIR/report.md.
    Study(StudyArgs),
    /// Draw initial states into a CSV: the paper's, or with --config a mission's.
    SampleStates(SampleStatesCli),
    /// Write a forecast made wrong on purpose (shifted in time, a smooth random error added)
    /// in its layout: a truth for `evaluate --truth` and `plan --truth`. A stress test, not a
    /// model of any forecast system's errors.
    Perturb(PerturbCli),
    /// Sail a mission in the truth while forecasts arrive: at each issue the controller is
    /// re-trained from the previous one (its wall time charged to the mission), and the latest
    /// one ready steers; beside it, the first forecast's controller alone.
    Operate(OperateCli),
    /// Draw a GeoJSON file of routes (from plan, evaluate or study, or any LineStrings in
    /// longitude/latitude) over a mission's forecast: land, current, target, graticule.
    Map(MapCli),
    /// Print a mission's effective configuration, each value the file did not set marked
    /// with where it came from (the preset, its units, the forecast rule).
    Config {
        /// The mission (TOML).
        mission: PathBuf,
        /// Training recipe the mission is laid over.
        #[arg(long, value_enum, default_value = "quick")]
        preset: Recipe,
        /// Current field of the preset (a [disturbance] table in the mission replaces it).
        #[arg(long, value_enum, default_value = "swirl")]
        disturbance: Field,
    },
    /// Time training steps (or control queries) on this machine.
    Bench {
        /// Interior points (and as many terminal points).
        #[arg(long, default_value_t = 10_000)]
        points: usize,
        /// Timed steps (after one warm-up step).
        #[arg(long, default_value_t = 10)]
        steps: usize,
        /// Arithmetic.
        #[arg(long, value_enum, default_value = "f32")]
        precision: Bits,
        /// Time control queries (one state; a batch of 10^4) instead.
        #[arg(long)]
        inference: bool,
        /// With --inference: time these models' control queries (the network in its units,
        /// without the obstacle guard), each against the first.
        #[arg(long, requires = "inference")]
        model: Vec<PathBuf>,
        /// Time the quick preset's steps without and with ten obstacles, alternating, this
        /// many repetitions.
        #[arg(long, conflicts_with = "inference")]
        obstacles: Option<usize>,
        /// Time the quick preset's steps on this forecast mission against a constant field.
        #[arg(long, conflicts_with_all = ["inference", "obstacles"])]
        gridded: Option<PathBuf>,
    },
}

/// The arguments of `train`.
#[derive(Args)]
pub struct TrainCli {
    /// Current field of the preset (a [disturbance] table in --config replaces it).
    #[arg(long, value_enum, default_value = "swirl")]
    disturbance: Field,
    /// Training recipe.
    #[arg(long, value_enum, default_value = "quick")]
    preset: Recipe,
    /// TOML file laid over the preset (only the keys it names change); with --resume,
    /// only its [training] table may change.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Total Adam steps (overrides preset and file).
    #[arg(long)]
    steps: Option<u64>,
    /// Seed of every random choice (overrides preset and file).
    #[arg(long)]
    seed: Option<u64>,
    /// Run directory: model.safetensors, checkpoint.safetensors, losses.csv, config.toml.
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
    /// Start from this model's weights (same network shape) on the preset's short
    /// fine-tuning schedule: another target, start time, forecast or speed in minutes.
    #[arg(long, conflicts_with = "resume")]
    init: Option<PathBuf>,
}

/// The arguments of `evaluate`.
#[derive(Args)]
pub struct EvaluateCli {
    #[command(flatten)]
    run: RunCli,
    /// CSV of initial states (columns x,y,vx,vy; x,y for a kinematic vehicle).
    #[arg(long)]
    initial_states: PathBuf,
    /// Output JSON.
    #[arg(long)]
    json: PathBuf,
    /// Per-state CSV.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Also compute the true optimum of both problems and the gaps to it.
    #[arg(long)]
    optimal: bool,
    /// Also write every trajectory (the DGM's and the baseline's) as one GeoJSON
    /// FeatureCollection in longitude/latitude (a model trained in a forecast).
    #[arg(long)]
    geojson: Option<PathBuf>,
}

/// The model a command runs, the field it sails in and the guidance about it (`evaluate`,
/// `plan`).
#[derive(Args)]
pub struct RunCli {
    /// Network file (ours or the authors').
    #[arg(long)]
    pub model: PathBuf,
    /// Current field, for networks that name none (the authors').
    #[arg(long, value_enum)]
    pub disturbance: Option<Field>,
    /// A moved copy of the model's forecast file (same data).
    #[arg(long)]
    pub current_file: Option<PathBuf>,
    /// Sail in this field (a CF-NetCDF file, on its own grid and times) while the controller
    /// keeps its forecast: vehicle, land, baseline and optimum in the truth, and the forecast's
    /// own route sailed open loop there.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// The target X,Y (m), or lon=..,lat=.. (degrees), of a network conditioned on it (trained with
    /// problem.target_region).
    #[arg(long, value_parser = target_arg, allow_hyphen_values = true, value_name = "X,Y|lon=..,lat=..")]
    pub target: Option<auv_dgm::model::gridded::Position>,
    #[command(flatten)]
    pub guidance: GuidanceArgs,
}

/// The arguments of `optimal`.
#[derive(Args)]
pub struct OptimalCli {
    /// Current field: the paper's problem in it, or with --model the field that replaces
    /// the model's own.
    #[arg(long, value_enum, required_unless_present = "model")]
    disturbance: Option<Field>,
    /// CSV of initial states.
    #[arg(long)]
    initial_states: PathBuf,
    /// Output JSON.
    #[arg(long)]
    json: PathBuf,
    /// A network: its problem, and its closed-loop controls as a warm start.
    #[arg(long)]
    model: Option<PathBuf>,
    /// A moved copy of the model's forecast file (same data).
    #[arg(long, requires = "model")]
    current_file: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Only the land-aware grid search's earliest arrival per state (in a forecast; for a
    /// dynamic vehicle, that of the kinematic vehicle of its still-water speed; seconds,
    /// JSON {"grid_search": [...]}).
    #[arg(long, requires = "model")]
    grid_search: bool,
    /// The target X,Y (m), or lon=..,lat=.. (degrees), of a model conditioned on it (trained with problem.target_region).
    #[arg(long, requires = "model", value_parser = target_arg, allow_hyphen_values = true, value_name = "X,Y|lon=..,lat=..")]
    target: Option<auv_dgm::model::gridded::Position>,
}

/// The arguments of `plan`.
#[derive(Args)]
pub struct PlanCli {
    #[command(flatten)]
    run: RunCli,
    /// Start state x,y,vx,vy (or x,y: at rest, or a kinematic vehicle's position), or in a
    /// forecast lon=..,lat=.. in degrees (vx=..,vy=.. may follow).
    #[arg(long, allow_hyphen_values = true)]
    from: String,
    /// Write the trajectory here instead of printing it.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Also write the route as GeoJSON (longitude/latitude): the start, the target disc and
    /// the route up to arrival, with its times.
    #[arg(long)]
    geojson: Option<PathBuf>,
    /// Also write waypoints as CSV (time, lon, lat, heading, distance to go).
    #[arg(long)]
    waypoints: Option<PathBuf>,
    /// Seconds between waypoints.
    #[arg(long, default_value_t = 600.0, requires = "waypoints")]
    every: f64,
}

/// The arguments of `map`.
#[derive(Args)]
pub struct MapCli {
    /// The GeoJSON file of routes.
    #[arg(long)]
    geojson: PathBuf,
    /// The mission (a forecast with a map projection) to draw them over.
    #[arg(long)]
    config: PathBuf,
    /// The figure: OUT.png and OUT.svg.
    #[arg(long)]
    out: PathBuf,
}

/// The arguments of `operate`.
#[derive(Args)]
pub struct OperateCli {
    /// The mission (its [disturbance] gives the forecast's start time and variables).
    #[arg(long)]
    config: PathBuf,
    /// Recipe of the first controller (the others fine-tune it).
    #[arg(long, value_enum, default_value = "quick")]
    preset: Recipe,
    /// Starts (CSV as for evaluate).
    #[arg(long)]
    initial_states: PathBuf,
    /// The field sailed in (CF-NetCDF).
    #[arg(long)]
    truth: PathBuf,
    /// A forecast and its issue time, ISSUE=FILE (s after the mission's t = 0); repeat, the
    /// first at 0.
    #[arg(long = "forecast", required = true, value_name = "ISSUE=FILE")]
    forecasts: Vec<String>,
    /// A controller already trained on the first forecast (else it is trained here).
    #[arg(long)]
    first_model: Option<PathBuf>,
    /// Adam steps of each re-training (default: the fine-tuning schedule's).
    #[arg(long)]
    retrain_steps: Option<u64>,
    /// Output folder (results.json, report.md, figures/, one training run per forecast).
    #[arg(long)]
    out: PathBuf,
    /// Replace an earlier result in --out.
    #[arg(long)]
    force: bool,
    /// No progress bars.
    #[arg(long)]
    quiet: bool,
}

/// The arguments of `perturb`.
#[derive(Args)]
pub struct PerturbCli {
    /// The forecast (CF-NetCDF, as a mission's [disturbance] file).
    #[arg(long)]
    forecast: PathBuf,
    /// The field written (NetCDF-3, the forecast's grid, times, variables and land).
    #[arg(long)]
    out: PathBuf,
    /// Time shift (hours): the new field at t is the forecast's at t - H.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    time_shift: f64,
    /// RMS of the added error over the water (m/s).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    rms: f64,
    /// Its correlation length (m).
    #[arg(long, default_value_t = 10_000.0, allow_negative_numbers = true)]
    length: f64,
    /// Its time scale (s).
    #[arg(long, default_value_t = 21_600.0, allow_negative_numbers = true)]
    period: f64,
    /// Seed of the error.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Depth level read (default: the surface).
    #[arg(long)]
    depth_index: Option<usize>,
}

/// The arguments of `sample-states`.
#[derive(Args)]
pub struct SampleStatesCli {
    /// Number of states.
    #[arg(long, default_value_t = 100)]
    count: usize,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// A mission: states around its target in its units, outside its obstacles.
    #[arg(long)]
    config: Option<PathBuf>,
    /// With --config: positions at LO..HI m from the target, in the water.
    #[arg(long, requires = "config", value_name = "LO,HI")]
    distance: Option<String>,
    /// With --config in a forecast: write positions as lon,lat (degrees).
    #[arg(long, requires = "config")]
    lonlat: bool,
    /// With --config conditioned on the target (problem.target_region): the target X,Y (m) or lon=..,lat=..
    /// the states are drawn about.
    #[arg(long, requires = "config", value_parser = target_arg, allow_hyphen_values = true, value_name = "X,Y|lon=..,lat=..")]
    target: Option<auv_dgm::model::gridded::Position>,
    /// With --config conditioned on the target: draw targets of its region (x,y), as training
    /// draws them, instead of states.
    #[arg(long, requires = "config")]
    targets: bool,
    /// Output CSV.
    #[arg(long)]
    out: PathBuf,
}

/// The arguments of `reproduce`.
#[derive(Args)]
pub struct ReproduceArgs {
    /// Training recipe.
    #[arg(long, value_enum, default_value = "quick")]
    preset: Recipe,
    /// Take the authors' networks (authors_dgm_FIELD.safetensors) from this directory.
    #[arg(long)]
    authors: Option<PathBuf>,
    /// Initial states (default: the paper's 100 reference states).
    #[arg(long)]
    initial_states: Option<PathBuf>,
    /// Seed of the training runs.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// TOML file laid over the preset for every field (its [disturbance] is ignored).
    #[arg(long, conflicts_with = "authors")]
    config: Option<PathBuf>,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    /// No progress bars.
    #[arg(long)]
    quiet: bool,
    /// Compute the true optimum (the default).
    #[arg(long, overrides_with = "no_optimal")]
    optimal: bool,
    /// Skip the true optimum.
    #[arg(long, overrides_with = "optimal")]
    no_optimal: bool,
    /// Replace an earlier report in --out.
    #[arg(long)]
    force: bool,
}

/// The arguments of `study`.
#[derive(Args)]
pub struct StudyArgs {
    /// The mission (TOML laid over --preset); required unless --model is given.
    #[arg(long, required_unless_present = "model")]
    config: Option<PathBuf>,
    /// Training recipe.
    #[arg(long, value_enum, default_value = "quick")]
    preset: Recipe,
    /// Current field of the preset, as for train (a [disturbance] table in --config
    /// replaces the field; the preset's recipe for it stays).
    #[arg(long, value_enum, default_value = "swirl")]
    disturbance: Field,
    /// Seed of the training run (overrides the file).
    #[arg(long)]
    seed: Option<u64>,
    /// Total Adam steps (overrides preset and file).
    #[arg(long)]
    steps: Option<u64>,
    /// Evaluate this model on its own problem instead of training.
    #[arg(long, conflicts_with_all = ["config", "seed", "steps"])]
    model: Option<PathBuf>,
    /// With --model: a moved copy of its forecast file (same data).
    #[arg(long, requires = "model")]
    current_file: Option<PathBuf>,
    /// CSV of initial states.
    #[arg(long)]
    initial_states: PathBuf,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    /// Skip the true optimum.
    #[arg(long)]
    no_optimal: bool,
    /// No progress bars.
    #[arg(long)]
    quiet: bool,
    /// Replace an earlier study in --out.
    #[arg(long)]
    force: bool,
    /// Sail in this field (a CF-NetCDF file) while the controller keeps its forecast: the
    /// scores, the optimum and the figures in the truth, the forecast's own route beside them.
    #[arg(long)]
    truth: Option<PathBuf>,
    /// The target X,Y (m), or lon=..,lat=.. (degrees), of a mission or model conditioned on it (problem.target_region).
    #[arg(long, value_parser = target_arg, allow_hyphen_values = true, value_name = "X,Y|lon=..,lat=..")]
    target: Option<auv_dgm::model::gridded::Position>,
}

impl From<Bits> for Precision {
    fn from(b: Bits) -> Self {
        match b {
            Bits::F32 => Precision::F32,
            Bits::F64 => Precision::F64,
        }
    }
}
