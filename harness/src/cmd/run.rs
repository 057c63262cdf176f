//! `posebench run SUITE.toml --predictor ID --out DIR`: the whole benchmark.

use anyhow::Context;
use clap::ValueEnum;
use posebench::fsutil::write_atomic;
use posebench::pipeline::{PredictorChoice, RunOptions, metrics_json, parse_noise, run};
use posebench::suite::resolve_suite;
use posebench::table::render;
use posebench_metrics::MissingPolicy;
use posebench_predictor::exec::{ExecOptions, ExecPredictor};
use posebench_predictor::{Entry, registry};
use std::time::Duration;

/// The registry entry standing for `exec:` and `tcp:` predictors.
static EXTERNAL: Entry = Entry { description: "external process", oracle: false, build: None };
use posebench_render::segmenter::{DegradedParams, SegmenterModel};
use posebench_render::sensor::DepthModel;
use posebench_render::{BackendChoice, Renderer};
use serde_json::{Value, json};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

#[derive(Clone, Copy, ValueEnum)]
pub enum DepthArg {
    /// Rendered z-depth.
    Perfect,
    /// Kinect-style noise and dropout.
    Kinect,
    /// Active stereo with block matching.
    Stereo,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum SegmenterArg {
    /// Rendered visible masks.
    Perfect,
    /// Eroded, small objects missed, touching objects merged.
    Degraded,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum MissingArg {
    /// Missing predictions fail every threshold (default).
    Fail,
    /// Missing predictions are left out, as the reference code does.
    Drop,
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
    /// Depth-sensor model the predictor sees.
    #[arg(long, value_enum, default_value = "perfect")]
    depth_model: DepthArg,
    /// Segmenter model.
    #[arg(long, value_enum, default_value = "perfect")]
    segmenter: SegmenterArg,
    /// What a missing prediction counts as.
    #[arg(long, value_enum, default_value = "fail")]
    missing: MissingArg,
    /// Timeout of one call to an external predictor (`exec:` / `tcp:`), seconds.
    #[arg(long, default_value_t = 60.0)]
    predictor_timeout_s: f64,
}

fn cell(v: &Value, key: &str, times_100: bool) -> String {
    match v[key].as_f64() {
        Some(x) if times_100 => format!("{:.2}", x * 100.0),
        Some(x) => format!("{x:.2}"),
        None => "—".into(),
    }
}

fn row(label: &str, s: &Value) -> Vec<String> {
    vec![
        label.to_owned(),
        cell(s, "AUC_IoU25", true),
        cell(s, "AUC_IoU50", true),
        cell(s, "AUC_IoU75", true),
        cell(s, "VUS_5d2cm", true),
        cell(s, "VUS_5d5cm", true),
        cell(s, "deg_mean", false),
        cell(s, "sht_mean", false),
        cell(s, "time_ms_per_object", false),
        format!("{}", s["n_objects"].as_u64().unwrap_or(0)),
        format!("{}", s["n_missing"].as_u64().unwrap_or(0)),
    ]
}

fn header(first: &str) -> Vec<String> {
    [
        first,
        "AUC@25",
        "AUC@50",
        "AUC@75",
        "VUS@5°2cm",
        "VUS@5°5cm",
        "Deg",
        "Sht (cm)",
        "Time (ms)",
        "n",
        "missing",
    ]
    .map(String::from)
    .to_vec()
}

pub fn run_cmd(args: Args) -> anyhow::Result<ExitCode> {
    let started = Instant::now();
    // Everything that can be wrong with the arguments is checked before anything runs (exit 2).
    let reg = registry();
    let external = ExecPredictor::parse_id(&args.predictor);
    let entry = match (reg.get(args.predictor.as_str()), &external) {
        (Some(e), _) => e,
        (None, Some(_)) => &EXTERNAL,
        (None, None) => anyhow::bail!(
            "--predictor {:?}: unknown; available: {}, exec:<command>, tcp:<host>:<port>",
            args.predictor,
            reg.keys().copied().collect::<Vec<_>>().join(", ")
        ),
    };
    if !(args.predictor_timeout_s.is_finite() && args.predictor_timeout_s > 0.0) {
        anyhow::bail!(
            "--predictor-timeout-s {}: must be a positive number of seconds",
            args.predictor_timeout_s
        );
    }
    let predictor = if let Some(endpoint) = external {
        let options = ExecOptions {
            timeout: Duration::from_secs_f64(args.predictor_timeout_s),
            max_restarts: 3,
            work_dir: args.out.join("predictor_io"),
        };
        PredictorChoice::Registry(Box::new(ExecPredictor::new(&args.predictor, endpoint, options)))
    } else if entry.oracle {
        let noise = match &args.oracle_noise {
            Some(s) => parse_noise(s).map_err(anyhow::Error::msg)?,
            None => Default::default(),
        };
        PredictorChoice::Oracle(noise)
    } else {
        if args.oracle_noise.is_some() {
            anyhow::bail!("--oracle-noise applies to the oracle only, not to {:?}", args.predictor);
        }
        PredictorChoice::Registry(
            entry.build.map(|b| b()).ok_or_else(|| anyhow::anyhow!("{} cannot be built", args.predictor))?,
        )
    };
    let plan = resolve_suite(&args.suite)?;
    let mut renderer = Renderer::new(BackendChoice::from_env()?)?;
    let missing = match args.missing {
        MissingArg::Fail => MissingPolicy::Fail,
        MissingArg::Drop => MissingPolicy::Drop,
    };
    let mut options = RunOptions {
        predictor,
        depth_model: match args.depth_model {
            DepthArg::Perfect => DepthModel::Perfect,
            DepthArg::Kinect => DepthModel::Kinect(Default::default()),
            DepthArg::Stereo => DepthModel::Stereo(Default::default()),
        },
        segmenter: match args.segmenter {
            SegmenterArg::Perfect => SegmenterModel::Perfect,
            SegmenterArg::Degraded => SegmenterModel::Degraded(DegradedParams::default()),
        },
        missing,
    };
    let label = if entry.oracle {
        format!("{} (ORACLE: sees ground truth)", args.predictor)
    } else {
        args.predictor.clone()
    };
    eprintln!(
        "posebench run: {} scenes, predictor {label}, adapter {}",
        plan.scenes.len(),
        renderer.adapter_name()
    );
    let result = run(&plan, &mut renderer, &mut options, &mut |id, k, n| eprintln!("  [{k}/{n}] {id}"));

    let metrics = metrics_json(&result, missing);
    let out = &args.out;
    let write = |name: &str, bytes: Vec<u8>| -> anyhow::Result<()> {
        let p = out.join(name);
        write_atomic(&p, &bytes).with_context(|| format!("{}: cannot write", p.display()))
    };
    for scene in &result.scenes {
        write(&format!("scenes/{}/scene.json", scene.scene_id), serde_json::to_vec_pretty(scene)?)?;
    }
    write("objects.json", serde_json::to_vec_pretty(&result.objects)?)?;
    let mut metrics_out = metrics.clone();
    metrics_out["predictor"] = json!({ "id": args.predictor, "oracle": entry.oracle });
    write("metrics.json", serde_json::to_vec_pretty(&metrics_out)?)?;
    let total_ms = started.elapsed().as_secs_f64() * 1e3;
    let manifest = json!({
        "posebench_version": env!("CARGO_PKG_VERSION"),
        "code_version": std::process::Command::new("git").args(["rev-parse", "HEAD"]).output().ok()
            .filter(|o| o.status.success()).map(|o| String::from_utf8_lossy(&o.stdout).trim().to_owned()),
        "suite": plan.config.name,
        "suite_path": std::fs::canonicalize(&plan.path).unwrap_or_else(|_| plan.path.clone()),
        "seed": plan.config.seed,
        "predictor": args.predictor,
        "oracle": entry.oracle,
        "render_adapter": result.adapter,
        "machine": { "cpus": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1), "os": std::env::consts::OS, "arch": std::env::consts::ARCH },
        "stage_ms": result.stage_ms,
        "total_ms": total_ms,
        "failed_scenes": result.failed_scenes,
        "invalid_predictions": result.invalid_predictions,
        "predictor_events": result.predictor_events,
    });
    write("manifest.json", serde_json::to_vec_pretty(&manifest)?)?;
    let resolved = toml::to_string_pretty(&json!({
        "suite": plan.config,
        "run": {
            "predictor": args.predictor,
            "oracle_noise": args.oracle_noise.as_deref().unwrap_or("none"),
            "depth_model": format!("{:?}", options.depth_model),
            "segmenter": format!("{:?}", options.segmenter),
            "missing": format!("{missing:?}"),
        },
    }))
    .context("serialising the resolved config")?;
    write("config.resolved.toml", resolved.into_bytes())?;

    let mut report = format!("# posebench run — suite `{}`, predictor `{label}`\n\n", plan.config.name);
    report.push_str(&render(&[header(""), row("all (macro mean over categories)", &metrics["summary"])]));
    report.push_str("\n## Per domain\n\n");
    let mut rows = vec![header("domain")];
    for (d, s) in metrics["per_domain"].as_object().into_iter().flatten() {
        rows.push(row(d, s));
    }
    report.push_str(&render(&rows));
    report.push_str("\n## Per category\n\n");
    let mut rows = vec![header("category")];
    for (c, s) in metrics["per_category"].as_object().into_iter().flatten() {
        rows.push(row(c, s));
    }
    report.push_str(&render(&rows));
    report.push_str("\n## What failed\n\n");
    if result.failed_scenes.is_empty() {
        report.push_str("No scene failed.\n");
    }
    for (id, e) in &result.failed_scenes {
        report.push_str(&format!("- scene `{id}`: {e}\n"));
    }
    let failures: Vec<&posebench::pipeline::ObjectResult> =
        result.objects.iter().filter(|o| o.failure.is_some()).collect();
    report.push_str(&format!(
        "\n{} of {} evaluated objects have no prediction",
        failures.len(),
        result.objects.len()
    ));
    report.push_str(&format!("; {} predictions were invalid (not a pose).\n", result.invalid_predictions));
    for f in failures.iter().take(50) {
        report.push_str(&format!(
            "- `{}` / `{}` / instance {} ({}): {}\n",
            f.scene_id,
            f.view,
            f.instance_id,
            f.category,
            f.failure.as_deref().unwrap_or("")
        ));
    }
    if !result.predictor_events.is_empty() {
        report.push_str("\nThe predictor recovered from:\n");
        for e in &result.predictor_events {
            report.push_str(&format!("- {e}\n"));
        }
    }
    report.push_str(&format!("\nRender adapter: {}. Wall time {:.1} s.\n", result.adapter, total_ms / 1e3));
    write("report.md", report.into_bytes())?;

    print!("{}", render(&[header(""), row(&label, &metrics["summary"])]));
    println!("\nwrote {}", out.display());
    // Exit 1 when anything failed along the way (all of it recorded above); a predictor's own
    // "cannot estimate this object" is a result (n_missing), not a failure of the run.
    let clean = result.failed_scenes.is_empty()
        && result.invalid_predictions == 0
        && result.predictor_events.is_empty();
    Ok(if clean { ExitCode::SUCCESS } else { ExitCode::from(1) })
}
