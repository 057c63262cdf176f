//! The `posebench` binary: sets up logging, parses the command line, calls the library, and maps the
//! outcome to an exit code (0 ok, 1 finished with failures, 2 fatal: bad input, nothing run).

mod cli;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// posebench — a simulation-in-the-loop benchmark for 6D object pose estimation and grasping.
#[derive(Parser)]
#[command(name = "posebench", version, about)]
struct Cli {
    /// Print errors only (no warnings).
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    quiet: bool,
    /// More log output: -v for progress notes, -vv for debugging. `RUST_LOG` (tracing's filter
    /// syntax, e.g. `posebench=debug,wgpu=warn`) overrides both.
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    verbose: u8,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the whole benchmark: scenes, settle, render, segment, predict, metrics, report.
    Run(cli::run::Args),
    /// List predictor ids.
    Predictors,
    /// Compare two metrics.json files (CI tracking); exit 1 on a regression.
    Compare(cli::compare::Args),
    /// Export a run's scenes as a dataset (BOP or Omni6DPose layout).
    Export(cli::export::Args),
    /// Join the run folders of a suite's shards into one.
    Merge(cli::merge::Args),
    /// Score pose predictions against ground truth (metrics only).
    Score(cli::score::Args),
    /// Generate and settle a suite's scenes.
    Scenes(cli::scenes::Args),
    /// Measure the depth-sensor and segmenter models on a suite's views: fill, error, mask IoU.
    Sensors(cli::sensors::Args),
    /// How the objects of a scenes or run folder rest: pose distribution, objects per view.
    Poses(cli::poses::Args),
    /// Load every object of an asset manifest and report triangles and size.
    Assets(cli::assets::Args),
    /// Train the flow-matching predictor on generated data (train-split categories only).
    Train(cli::train::Args),
}

/// Mesa's drivers print `error: XDG_RUNTIME_DIR is invalid or not set in the environment` when the
/// variable is missing (a fresh container, a cron job, a Slurm task), which reads as a failure on a
/// healthy run. Then the binary makes itself a private runtime folder (`$TMPDIR/posebench-runtime-UID`,
/// mode 0700) to start again with ([`restart_with`]). `None` where the variable is fine, or where
/// no such folder can be had (the run goes on as it is).
fn runtime_dir() -> Option<std::path::PathBuf> {
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    let usable = |d: &std::path::Path| std::fs::metadata(d).is_ok_and(|m| m.is_dir());
    if std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| usable(d.as_ref())) {
        return None;
    }
    let uid = std::fs::metadata("/proc/self").ok()?.uid();
    let dir = std::env::temp_dir().join(format!("posebench-runtime-{uid}"));
    let _ = std::fs::create_dir(&dir);
    // Ours and private, or not used.
    let meta = std::fs::symlink_metadata(&dir).ok()?;
    if !meta.is_dir() || meta.uid() != uid {
        return None;
    }
    if meta.mode() & 0o777 != 0o700
        && std::fs::set_permissions(&dir, PermissionsExt::from_mode(0o700)).is_err()
    {
        return None;
    }
    Some(dir)
}

/// Starts the binary again with these environment variables set: an `exec`, before any thread or
/// file exists (a variable cannot be set in place without `unsafe`). Nothing to set, or a failed
/// `exec`: it returns and the process goes on as it is.
fn restart_with(vars: &[(&str, std::ffi::OsString)]) {
    use std::os::unix::process::CommandExt;
    if vars.is_empty() {
        return;
    }
    let Ok(exe) = std::env::current_exe() else { return };
    let mut args = std::env::args_os();
    let arg0 = args.next().unwrap_or_else(|| exe.clone().into_os_string());
    // `exec` returns only when it failed.
    let _ = std::process::Command::new(&exe).arg0(arg0).args(args).envs(vars.iter().cloned()).exec();
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let mut env: Vec<(&str, std::ffi::OsString)> = Vec::new();
    if let Some(dir) = runtime_dir() {
        env.push(("XDG_RUNTIME_DIR", dir.into_os_string()));
    }
    // candle's CPU kernels take their thread count from `RAYON_NUM_THREADS` on every call.
    if let Command::Train(args) = &cli.command
        && let Some(n) = cli::train::threads_to_set(args)
    {
        env.push(("RAYON_NUM_THREADS", n.to_string().into()));
    }
    restart_with(&env);
    // Warnings by default; the libraries' own chatter (wgpu, naga) only from -vv on.
    let level = match (cli.quiet, cli.verbose) {
        (true, _) => "error",
        (false, 0) => "warn",
        (false, 1) => {
            "warn,posebench=info,posebench_predictor=info,posebench_scenes=info,posebench_render=info"
        }
        (false, _) => "debug",
    };
    // One line a message: `WARN …` without a timestamp (the module path from -vv on), in
    // colour only on a terminal.
    let detailed = cli.verbose >= 2;
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(level)),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_target(detailed)
        .without_time()
        .init();
    let result = match cli.command {
        Command::Run(args) => cli::run::run_cmd(args, cli.quiet),
        Command::Predictors => cli::predictors::run(),
        Command::Compare(args) => cli::compare::run(args),
        Command::Export(args) => cli::export::run(args),
        Command::Merge(args) => cli::merge::run(args),
        Command::Score(args) => cli::score::run(args),
        Command::Scenes(args) => cli::scenes::run(args),
        Command::Poses(args) => cli::poses::run(args),
        Command::Sensors(args) => cli::sensors::run(args),
        Command::Assets(args) => cli::assets::run(args),
        Command::Train(args) => cli::train::run(args),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
