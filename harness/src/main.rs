//! The `posebench` binary: sets up logging, parses the command line, calls the library, and maps the
//! outcome to an exit code (0 ok, 1 finished with failures, 2 fatal: bad input, nothing run).

mod cmd;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// posebench — a simulation-in-the-loop benchmark for 6D object pose estimation and grasping.
#[derive(Parser)]
#[command(name = "posebench", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the whole benchmark: scenes, settle, render, segment, predict, metrics, report.
    Run(cmd::run::Args),
    /// List predictor ids.
    Predictors,
    /// Compare two metrics.json files (CI tracking); exit 1 on a regression.
    Compare(cmd::compare::Args),
    /// Export a run's scenes as a dataset (BOP or Omni6DPose layout).
    Export(cmd::export::Args),
    /// Join the run folders of a suite's shards into one.
    Merge(cmd::merge::Args),
    /// Score pose predictions against ground truth (metrics only).
    Score(cmd::score::Args),
    /// Generate and settle a suite's scenes.
    Scenes(cmd::scenes::Args),
    /// Measure the depth-sensor and segmenter models on a suite's views: fill, error, mask IoU.
    Sensors(cmd::sensors::Args),
    /// How the objects of a scenes or run folder rest: pose distribution, objects per view.
    Poses(cmd::poses::Args),
    /// Load every object of an asset manifest and report triangles and size.
    Assets(cmd::assets::Args),
    /// Train the flow-matching predictor on generated data (train-split categories only).
    Train(cmd::train::Args),
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(args) => cmd::run::run_cmd(args),
        Command::Predictors => cmd::predictors::run(),
        Command::Compare(args) => cmd::compare::run(args),
        Command::Export(args) => cmd::export::run(args),
        Command::Merge(args) => cmd::merge::run(args),
        Command::Score(args) => cmd::score::run(args),
        Command::Scenes(args) => cmd::scenes::run(args),
        Command::Poses(args) => cmd::poses::run(args),
        Command::Sensors(args) => cmd::sensors::run(args),
        Command::Assets(args) => cmd::assets::run(args),
        Command::Train(args) => cmd::train::run(args),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
