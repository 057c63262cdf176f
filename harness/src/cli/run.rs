//! `posebench run SUITE.toml --predictor ID --out DIR`: the whole benchmark.

use anyhow::Context;
use clap::ValueEnum;
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use posebench::plan::args::parse_shard;
use posebench::plan::predictor::{PredictorArgs, build_predictor};
use posebench::plan::resolved::{ResolvedConfig, ResolvedRun};
use posebench::plan::suite::{
    DepthChoice, PerceptionConfig, SegmenterChoice, parse_resolution, resolve_suite,
};
use posebench::report::{RunInfo, clean, write_outputs};
use posebench::run::interrupt::StopFlag;
use posebench::run::options::{RunObserver, RunOptions};
use posebench::run::recording::RecordingSink;
use posebench::run::run;
use posebench_metrics::MissingPolicy;
use posebench_render::camera::Resolution;

use posebench_render::{BackendChoice, Renderer};
use serde_json::json;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

#[derive(Clone, Copy, ValueEnum)]
pub enum MissingArg {
    /// Missing predictions fail every threshold (default).
    Fail,
    /// Missing predictions are left out, as the reference code does.
    Drop,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum ProgressArg {
    /// Progress bars on a terminal (nothing when stderr is not one).
    Bars,
    /// One JSON object per line on stderr: `{"progress": "settled"|"scored", "scene": ID, "done": K,
    /// "total": N}` (for programs that drive posebench, such as the Python SDK).
    Json,
    /// No progress output.
    None,
}

#[derive(clap::Args)]
pub struct Args {
    /// The suite file.
    suite: PathBuf,
    /// Predictor id (`posebench predictors` lists them).
    #[arg(long)]
    predictor: String,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Oracle noise `ROT_DEG,TRANS_M,SIZE_REL` (oracle only).
    #[arg(long, value_name = "ROT_DEG,TRANS_M,SIZE_REL")]
    oracle_noise: Option<String>,
    /// Depth-sensor model the predictor sees (default: the suite's `[perception]`, else learned-stereo).
    #[arg(long, value_enum)]
    depth_model: Option<DepthChoice>,
    /// Segmenter model (default: the suite's `[perception]`, else degraded).
    #[arg(long, value_enum)]
    segmenter: Option<SegmenterChoice>,
    /// RGB resolution, `640x480` or `1280x720` (default: the suite's `[perception]`, else 640x480).
    #[arg(long, value_parser = parse_resolution)]
    resolution: Option<Resolution>,
    /// What a missing prediction counts as.
    #[arg(long, value_enum, default_value = "fail")]
    missing: MissingArg,
    /// Run only shard `i` of `n` (scenes whose suite index is i mod n); join shards with `posebench merge`.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Write `recording.mcap` (Foxglove: images, calibration, transforms, ground-truth and predicted boxes).
    #[arg(long)]
    record: bool,
    /// Append this run's summary to a history file (JSON Lines, e.g. reports/history.jsonl); the HTML
    /// report plots the trend of the runs recorded there for the same suite and predictor.
    #[arg(long, value_name = "FILE")]
    history: Option<PathBuf>,
    /// Bootstrap resamples for the 95 % intervals in metrics.json and report.md (scene level,
    /// stratified by domain, seeded); 0 leaves them out.
    #[arg(long, value_name = "N", default_value_t = 1000)]
    bootstrap: usize,
    /// Keep the scenes an interrupted run into the same `--out` already finished.
    #[arg(long)]
    resume: bool,
    /// Simulate a grasp of every evaluated object, planned from its predicted pose and executed in
    /// the true scene: lift, hold, tug, transport and place upright (also enabled by the suite's
    /// `[grasp] enabled = true`).
    #[arg(long)]
    grasp: bool,
    /// With grasps: the gripper — the Franka hand, a wide 140 mm parallel gripper, a 40 mm flat
    /// suction cup, a 40 mm soft bellows cup (from above, for curved tops), an 80 mm vacuum pad (for
    /// cartons), or `auto` (per object, the first of franka, wide, pad, bellows, suction whose
    /// planner finds a feasible grasp from the prediction). Default: the suite's `[grasp] gripper`,
    /// else franka.
    #[arg(long, value_name = "franka|wide|suction|bellows|pad|auto")]
    gripper: Option<posebench_core::GripperChoice>,
    /// With grasps: also clutter rounds (observe, predict, grasp the best candidate, take out what was
    /// lifted, settle again, until cleared or two failures in a row) and report percent cleared.
    #[arg(long)]
    grasp_clutter: bool,
    /// With `--predictor flow`: a model folder written by `posebench train` instead of the committed one.
    #[arg(long, value_name = "DIR")]
    flow_model: Option<PathBuf>,
    /// With `--predictor flow`: Heun steps (the steps ablation; default the model's, 5).
    #[arg(long, value_name = "N")]
    flow_steps: Option<usize>,
    /// With `--predictor flow`: hypotheses per object (default the model's, 8).
    #[arg(long, value_name = "N")]
    flow_hypotheses: Option<usize>,
    /// With `--predictor flow`: set an inference field of the model's configuration, `KEY=VALUE`
    /// (repeatable): `refine=none|snap`, `box=learned|fitted|centre|completed`, `snap_deg=20`,
    /// `min_confidence=0.5`, `relabel=any|up_axis`, `tip_ratio=1.25`, `unseen_text=keep|drop`, `steps=5`,
    /// `hypotheses=8`, `seed=N`.
    #[arg(long, value_name = "KEY=VALUE")]
    flow_set: Vec<String>,
    /// With `--predictor geometric`: set a parameter of the baseline, `KEY=VALUE` (repeatable):
    /// `max_tilt_deg=25`, `support=highest|largest`, `support_facing_deg=90`, `refine_normal=false`,
    /// `plane_tol_m=0.006`, `ring_px=10`, `trim_k=3`, `min_points=30`. The committed values are the
    /// defaults (reports/geometric.md).
    #[arg(long, value_name = "KEY=VALUE")]
    geometric_set: Vec<String>,
    /// Timeout of one call to an external predictor (`exec:` / `tcp:`), seconds.
    #[arg(long, default_value_t = 60.0)]
    predictor_timeout_s: f64,
    /// The name the results carry (results table, report, `metrics.json` → `predictor.id`, the history
    /// trend), default the predictor id; for external predictors whose command line is no name (the
    /// Python SDK passes the predictor's class name). The id itself stays in `config.resolved.toml`.
    #[arg(long)]
    name: Option<String>,
    /// How progress is shown on stderr.
    #[arg(long, value_enum, default_value = "bars")]
    progress: ProgressArg,
}

/// Progress bars per stage, with an ETA.
struct Bars {
    _multi: MultiProgress,
    settle: ProgressBar,
    score: ProgressBar,
}

impl Bars {
    fn new(n: u64) -> Self {
        let multi = MultiProgress::new();
        let style = |stage: &str| {
            ProgressStyle::with_template(&format!(
                "{stage:<26} [{{elapsed_precise}}] {{bar:30}} {{pos}}/{{len}} ETA {{eta}} {{msg}}"
            ))
            .unwrap_or_else(|_| ProgressStyle::default_bar())
        };
        let settle = multi.add(ProgressBar::new(n).with_style(style("scenes + settle (parallel)")));
        let score = multi.add(ProgressBar::new(n).with_style(style("render, predict, score")));
        Bars { _multi: multi, settle, score }
    }

    fn finish(&self) {
        self.settle.finish_and_clear();
        self.score.finish_and_clear();
    }
}

/// Progress as JSON Lines on stderr.
struct JsonProgress;

impl JsonProgress {
    fn line(stage: &str, id: &str, done: usize, total: usize) {
        eprintln!("{}", json!({ "progress": stage, "scene": id, "done": done, "total": total }));
    }
}

impl RunObserver for JsonProgress {
    fn settled(&self, id: &str, done: usize, total: usize) {
        JsonProgress::line("settled", id, done, total);
    }

    fn scored(&self, id: &str, done: usize, total: usize) {
        JsonProgress::line("scored", id, done, total);
    }
}

impl RunObserver for Bars {
    fn settled(&self, id: &str, done: usize, total: usize) {
        self.settle.set_length(total as u64);
        self.settle.set_position(done as u64);
        self.settle.set_message(id.to_owned());
    }

    fn scored(&self, id: &str, done: usize, total: usize) {
        self.score.set_length(total as u64);
        self.score.set_position(done as u64);
        self.score.set_message(id.to_owned());
    }
}

/// `quiet` (`-q`): no header line and no progress bars (the table and errors still print).
pub fn run_cmd(args: Args, quiet: bool) -> anyhow::Result<ExitCode> {
    let started = Instant::now();
    // Everything that can be wrong with the arguments is checked before anything runs (exit 2).
    let built = build_predictor(&PredictorArgs {
        id: args.predictor.clone(),
        oracle_noise: args.oracle_noise.clone(),
        flow_model: args.flow_model.clone(),
        flow_steps: args.flow_steps,
        flow_hypotheses: args.flow_hypotheses,
        flow_set: args.flow_set.clone(),
        geometric_set: args.geometric_set.clone(),
        timeout_s: args.predictor_timeout_s,
        work_dir: args.out.join("predictor_io"),
    })?;
    let (predictor, oracle) = (built.choice, built.oracle);
    if let Some(name) = &args.name
        && (name.trim().is_empty() || name.chars().any(char::is_control))
    {
        anyhow::bail!("--name {name:?}: must be non-empty, without control characters");
    }
    let shown = args.name.clone().unwrap_or_else(|| args.predictor.clone());
    let shard = match &args.shard {
        None => None,
        Some(s) => Some(parse_shard(s).map_err(anyhow::Error::msg)?),
    };
    let plan = resolve_suite(&args.suite)?;
    let perception = PerceptionConfig {
        depth_model: args.depth_model.unwrap_or(plan.config.perception.depth_model),
        segmenter: args.segmenter.unwrap_or(plan.config.perception.segmenter),
        resolution: args.resolution.unwrap_or(plan.config.perception.resolution),
    };
    // The output folder: writable and not in use by another run, before anything runs.
    posebench::run::runlock::check_writable(&args.out)?;
    let _lock = posebench::run::runlock::RunLock::acquire(&args.out)?;
    let stop = StopFlag::on_signals().context("installing the Ctrl-C handler")?;
    let mut renderer = Renderer::new(BackendChoice::from_env()?)?;
    let missing = match args.missing {
        MissingArg::Fail => MissingPolicy::Fail,
        MissingArg::Drop => MissingPolicy::Drop,
    };
    let mut options = RunOptions {
        predictor,
        depth_model: perception.depth_model.model(),
        segmenter: perception.segmenter.model(),
        resolution: perception.resolution,
        missing,
        shard,
        resume: args.resume,
        sinks: Vec::new(),
        grasp: (args.grasp || args.grasp_clutter || plan.config.grasp.as_ref().is_some_and(|g| g.enabled))
            .then(|| posebench::run::options::GraspSettings {
                clutter: args.grasp_clutter || plan.config.grasp.as_ref().is_some_and(|g| g.clutter),
                choice: args
                    .gripper
                    .or_else(|| plan.config.grasp.as_ref().and_then(|g| g.gripper))
                    .unwrap_or_default(),
                ..Default::default()
            }),
        stop,
    };
    if args.record {
        options
            .sinks
            .push(Box::new(RecordingSink::create(&args.out.join("recording.mcap"), &args.predictor)?));
    }
    let label = if oracle { format!("{shown} (ORACLE: sees ground truth)") } else { shown.clone() };
    if !quiet {
        eprintln!(
            "posebench run: {} scenes, predictor {label}, {}, adapter {}",
            plan.scenes.len(),
            perception.describe(),
            renderer.adapter_name()
        );
    }
    let progress =
        if quiet && matches!(args.progress, ProgressArg::Bars) { ProgressArg::None } else { args.progress };
    let result = match progress {
        ProgressArg::Bars => {
            let bars = Bars::new(plan.scenes.len() as u64);
            let result = run(&plan, &mut renderer, &mut options, &args.out, &bars);
            bars.finish();
            result
        }
        ProgressArg::Json => run(&plan, &mut renderer, &mut options, &args.out, &JsonProgress),
        ProgressArg::None => run(&plan, &mut renderer, &mut options, &args.out, &()),
    };

    for sink in options.sinks.drain(..) {
        sink.finish()?;
    }
    let resolved_toml = ResolvedConfig {
        suite: plan.config.clone(),
        run: ResolvedRun {
            predictor: args.predictor.clone(),
            predictor_settings: predictor_settings(&args),
            oracle_noise: args.oracle_noise.clone().unwrap_or_else(|| "none".into()),
            depth_model: format!("{:?}", options.depth_model),
            segmenter: format!("{:?}", options.segmenter),
            resolution: options.resolution.name().into(),
            missing: format!("{missing:?}"),
            grasp: options.grasp.as_ref().map(|g| format!("{g:?}")).unwrap_or_else(|| "off".into()),
        },
    }
    .to_toml()
    .context("serialising the resolved config")?;
    let info = RunInfo {
        suite: plan.config.name.clone(),
        suite_path: std::fs::canonicalize(&plan.path).unwrap_or_else(|_| plan.path.clone()),
        seed: plan.config.seed,
        predictor: shown,
        oracle,
        resolved_toml,
        missing,
        total_ms: started.elapsed().as_secs_f64() * 1e3,
        shard: options.shard,
        history: args.history.clone(),
        perception,
        bootstrap: args.bootstrap,
        sequence: plan.config.sequence.as_ref().map(|s| s.describe()),
    };
    let (_, table) = write_outputs(&args.out, &info, &result).with_context(|| {
        format!(
            "writing the run's files (every finished scene's result is kept under {}: make room and \
             run the same command with --resume)",
            args.out.join("scenes").display()
        )
    })?;
    print!("{table}");
    println!("\nwrote {}", args.out.display());
    for w in &result.warnings {
        eprintln!("warning: {w}");
    }
    if let Some(stop) = &result.interrupted {
        eprintln!(
            "interrupted ({}): {} of {} scenes done, the figures above are of those only; the same \
             command with --resume completes the run",
            stop.cause, stop.scenes_done, stop.scenes_total
        );
        return Ok(ExitCode::from(options.stop.exit_code()));
    }
    Ok(if clean(&result) { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

/// The predictor's settings as the command gave them, for `config.resolved.toml`.
fn predictor_settings(args: &Args) -> Vec<String> {
    let mut out = Vec::new();
    if let Some(d) = &args.flow_model {
        out.push(format!("--flow-model {}", d.display()));
    }
    if let Some(n) = args.flow_steps {
        out.push(format!("--flow-steps {n}"));
    }
    if let Some(n) = args.flow_hypotheses {
        out.push(format!("--flow-hypotheses {n}"));
    }
    out.extend(args.flow_set.iter().map(|kv| format!("--flow-set {kv}")));
    out.extend(args.geometric_set.iter().map(|kv| format!("--geometric-set {kv}")));
    out
}
