//! `auv-dgm`: train DGM value networks for AUV motion planning, evaluate them in closed loop,
//! plan trajectories and reproduce the paper's study. This file only parses the command line
//! ([`cli`]), hands each subcommand to the library's [`auv_dgm::commands`] and prints what
//! comes back.

mod cli;

use anyhow::{Context, Result};
use auv_dgm::commands::plan::PlanArgs;
use auv_dgm::commands::{self, set_threads};
use clap::Parser;
use cli::{Cli, Command};
use std::io::Write as _;

fn main() {
    // Output piped into a reader that stops early (`auv-dgm ... | head -1`) ends the process
    // quietly, as for any Unix tool, instead of a panic on the broken pipe: Rust ignores
    // SIGPIPE by default, so every `println!` after the reader left would fail.
    #[cfg(unix)]
    // SAFETY: restores the default action of one signal before any other thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    if let Some(t) = cli.threads
        && let Err(e) = set_threads(t)
    {
        eprintln!("error: {e} (--threads)");
        std::process::exit(2);
    }
    if let Err(e) = run(cli.command) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

/// Writes `text` to standard output, returning an error instead of panicking when it cannot
/// be written (a full disk, a closed file).
fn say(text: &str) -> Result<()> {
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .context("cannot write to standard output")
}

/// Prints a warning as it arises.
fn warn(w: &str) {
    eprintln!("warning: {w}");
}

fn run(command: Command) -> Result<()> {
    let line = match command {
        Command::Train(args) => commands::train::train(&args.try_into()?)?,
        // The summary is several lines, already ending in a newline.
        Command::Evaluate(args) => {
            return say(&commands::evaluate::evaluate(&args.into(), &mut warn)?);
        }
        Command::Optimal(args) => commands::optimal::optimal(&args.into(), &mut warn)?,
        Command::Plan(args) => {
            let args: PlanArgs = args.into();
            let out = commands::plan::plan(&args, &mut warn)?;
            if args.csv.is_some() {
                out.summary
            } else {
                say(&out.plan.csv())?;
                eprintln!("{}", out.summary);
                return Ok(());
            }
        }
        Command::Study(args) => {
            let report = auv_dgm::report::study::study(&args.into())?;
            format!("report -> {}", report.display())
        }
        Command::Reproduce(args) => {
            let report = auv_dgm::report::reproduce(&args.into())?;
            format!("report -> {}", report.display())
        }
        Command::SampleStates(args) => commands::sample::sample(&args.into())?,
        Command::Perturb(args) => commands::perturb::perturb(&args.into())?,
        Command::Operate(args) => commands::operate::operate(&args.into())?,
        Command::Map(args) => commands::map::map(&args.into())?,
        Command::Config {
            mission,
            preset,
            disturbance,
        } => {
            let text = commands::config::show(&mission, preset.into(), disturbance.into())?;
            return say(&text);
        }
        Command::Bench {
            points,
            steps,
            precision,
            inference,
            model,
            obstacles,
            gridded,
        } => match (gridded, obstacles) {
            (Some(mission), _) => auv_dgm::bench::gridded_step_cost(&mission, points, steps, 5)?,
            (None, Some(repeats)) => auv_dgm::bench::obstacle_step_cost(points, steps, repeats)?,
            (None, None) if !model.is_empty() => auv_dgm::bench::model_query_report(&model)?,
            (None, None) if inference => auv_dgm::bench::inference_report(),
            (None, None) => auv_dgm::bench::training_step(points, steps, precision.into())?,
        },
    };
    say(&format!("{line}\n"))
}
