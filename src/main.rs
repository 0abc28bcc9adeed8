//! `auv-dgm`: train DGM value networks for AUV motion planning, evaluate them in closed loop,
//! plan trajectories and reproduce the paper's study. This file only parses the command line
//! ([`cli`]), hands each subcommand to the library's [`auv_dgm::commands`] and prints what
//! comes back.

mod cli;

use anyhow::{Context, Result};
use auv_dgm::commands::evaluate::EvaluateArgs;
use auv_dgm::commands::optimal::OptimalArgs;
use auv_dgm::commands::plan::PlanArgs;
use auv_dgm::commands::sample::SampleArgs;
use auv_dgm::commands::train::TrainArgs;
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
        Command::Train {
            disturbance,
            preset,
            config,
            steps,
            seed,
            out,
            resume,
            force,
            quiet,
        } => commands::train::train(&TrainArgs {
            disturbance: disturbance.into(),
            preset: preset.into(),
            config,
            steps,
            seed,
            out,
            resume,
            force,
            progress: !quiet,
        })?,
        Command::Evaluate {
            model,
            initial_states,
            disturbance,
            json,
            csv,
            optimal,
            current_file,
            guidance,
        } => {
            let args = EvaluateArgs {
                model,
                initial_states,
                disturbance: disturbance.map(Into::into),
                json,
                csv,
                optimal,
                current_file,
                guidance: guidance.into(),
            };
            // The summary is several lines, already ending in a newline.
            return say(&commands::evaluate::evaluate(&args, &mut warn)?);
        }
        Command::Optimal {
            disturbance,
            initial_states,
            json,
            model,
            current_file,
            quiet,
            grid_search,
        } => {
            let args = OptimalArgs {
                disturbance: disturbance.map(Into::into),
                initial_states,
                json,
                model,
                current_file,
                progress: !quiet,
                grid_search,
            };
            commands::optimal::optimal(&args, &mut warn)?
        }
        Command::Plan {
            model,
            from,
            disturbance,
            csv,
            current_file,
            guidance,
        } => {
            let printed = csv.is_none();
            let args = PlanArgs {
                model,
                from,
                disturbance: disturbance.map(Into::into),
                csv,
                current_file,
                guidance: guidance.into(),
            };
            let out = commands::plan::plan(&args, &mut warn)?;
            if !printed {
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
        Command::SampleStates {
            count,
            seed,
            out,
            config,
            distance,
        } => commands::sample::sample(&SampleArgs {
            count,
            seed,
            out,
            config,
            distance,
        })?,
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
            obstacles,
            gridded,
        } => match (gridded, obstacles) {
            (Some(mission), _) => auv_dgm::bench::gridded_step_cost(&mission, points, steps, 5)?,
            (None, Some(repeats)) => auv_dgm::bench::obstacle_step_cost(points, steps, repeats)?,
            (None, None) if inference => auv_dgm::bench::inference_report(),
            (None, None) => auv_dgm::bench::training_step(points, steps, precision.into())?,
        },
    };
    say(&format!("{line}\n"))
}
