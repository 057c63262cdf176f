//! `posebench score CASES.json [--out FILE]`, `posebench score --nocs FILE [--out FILE]` and
//! `posebench score --bop-results RESULTS.csv --sizes SIZES.json RUN_DIR [--out FILE]`.

use anyhow::Context;
use clap::ValueEnum;
use posebench::formats::score::{ScoreOptions, load_cases, load_nocs, nocs_summary, score_cases, score_nocs};
use posebench::fsutil::write_atomic;
use posebench::report::table::{headline_table, render};
use posebench_metrics::nocs::NocsIou;
use posebench_metrics::{MissingPolicy, RotErrorKind};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Clone, Copy, ValueEnum)]
pub enum Missing {
    /// A missing prediction fails every threshold and is counted in n_missing (default).
    Fail,
    /// A missing prediction is left out, as the reference code does.
    Drop,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum RotError {
    /// The benchmark's calibrated geodesic error (continuous symmetries on a 3.6° grid).
    Benchmark,
    /// The analytic symmetric error.
    Precise,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum NocsIouArg {
    /// The original NOCS IoU (per-corner min/max, axis=0): what published NOCS numbers use.
    Original,
    /// The axis-corrected variant (axis=1): not original code.
    Axis1,
}

#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("input").required(true).args(["cases", "nocs"])))]
pub struct Args {
    /// Omni6DPose cases file (the format of shared/metrics/vectors/public/omni6dpose_cases.json); with
    /// `--bop-results`, the run folder the BOP export was made from.
    cases: Option<PathBuf>,
    /// Score BOP19-format results (`scene_id,im_id,obj_id,score,R,t,time`, t in mm) made on
    /// `posebench export RUN_DIR --format bop`; needs `--sizes` and RUN_DIR.
    #[arg(long, value_name = "RESULTS.csv", requires = "sizes", requires = "cases")]
    bop_results: Option<PathBuf>,
    /// With `--bop-results`: box side lengths per estimate in metres, keyed "scene_id/im_id/obj_id".
    #[arg(long, value_name = "SIZES.json", requires = "bop_results")]
    sizes: Option<PathBuf>,
    /// Score a NOCS per-image results file instead (the format of nocs_map.json).
    #[arg(long, value_name = "FILE")]
    nocs: Option<PathBuf>,
    /// Write the full results as JSON here (atomically).
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Bootstrap resamples for the 95 % intervals in metrics.json and report.md (scene level,
    /// stratified by domain, seeded); 0 leaves them out.
    #[arg(long, value_name = "N", default_value_t = 1000)]
    bootstrap: usize,
    /// What a missing prediction (`pred: null`) counts as.
    #[arg(long, value_enum, default_value = "fail")]
    missing: Missing,
    /// Which rotation error is reported as Deg.
    #[arg(long, value_enum, default_value = "benchmark")]
    rot_error: RotError,
    /// Which NOCS IoU (with --nocs).
    #[arg(long, value_enum, default_value = "original")]
    nocs_iou: NocsIouArg,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    if let Some(path) = &args.nocs {
        return run_nocs(path, &args);
    }
    if let (Some(csv), Some(sizes), Some(run_dir)) = (&args.bop_results, &args.sizes, &args.cases) {
        return run_bop(csv, sizes, run_dir, &args);
    }
    let Some(path) = &args.cases else {
        anyhow::bail!("give a cases file or --nocs FILE");
    };
    let cases = load_cases(path)?;
    let options = ScoreOptions {
        missing: match args.missing {
            Missing::Fail => MissingPolicy::Fail,
            Missing::Drop => MissingPolicy::Drop,
        },
        rot_error: match args.rot_error {
            RotError::Benchmark => RotErrorKind::Benchmark,
            RotError::Precise => RotErrorKind::Precise,
        },
    };
    let report = score_cases(&cases, &options);
    print!("{}", headline_table(&[("all classes (macro mean)".to_owned(), &report.summary)]));
    let adds = report.add_adds.get("add_or_adds_m").and_then(|a| a.auc_pooled);
    println!(
        "\n{} instances in {} classes, {} missing (policy: {}); ADD(-S) AUC (YCB, 10 cm): {}",
        report.n_instances,
        report.n_classes,
        report.n_missing,
        match options.missing {
            MissingPolicy::Fail => "fail",
            MissingPolicy::Drop => "drop",
        },
        adds.map_or("—".to_owned(), |a| format!("{:.2}", a * 100.0)),
    );
    if let Some(out) = &args.out {
        let json = serde_json::to_vec_pretty(&report).context("serialising the report")?;
        write_atomic(out, &json).with_context(|| format!("{}: cannot write", out.display()))?;
    }
    Ok(if report.n_missing > 0 { ExitCode::from(1) } else { ExitCode::SUCCESS })
}

fn run_bop(
    csv: &std::path::Path,
    sizes: &std::path::Path,
    run_dir: &std::path::Path,
    args: &Args,
) -> anyhow::Result<ExitCode> {
    use posebench::formats::bop_results::{load_bop_results, score_bop_results};
    let estimates = load_bop_results(csv, sizes)?;
    let (_, scenes) = posebench::formats::export::load_run_scenes(run_dir)?;
    let objects_path = run_dir.join("objects.json");
    let evaluated: Vec<posebench::run::result::ObjectResult> = serde_json::from_slice(
        &std::fs::read(&objects_path).with_context(|| format!("{}: cannot read", objects_path.display()))?,
    )
    .with_context(|| format!("{}: not an objects.json of a run", objects_path.display()))?;
    let result = score_bop_results(csv, &estimates, &scenes, &evaluated)?;
    let missing = match args.missing {
        Missing::Fail => MissingPolicy::Fail,
        Missing::Drop => MissingPolicy::Drop,
    };
    let metrics = posebench::report::metrics::metrics_file(&result, missing, args.bootstrap);
    let label = format!("BOP results {}", csv.display());
    print!(
        "{}",
        render(&[
            posebench::report::markdown::header(""),
            posebench::report::markdown::row(&label, &metrics.summary)
        ])
    );
    let n_missing = metrics.summary.n_missing;
    println!(
        "\n{} estimates read; {} evaluated instances, {n_missing} without an estimate",
        estimates.len(),
        result.objects.len()
    );
    if let Some(out) = &args.out {
        let json = metrics.to_json().context("serialising the metrics")?;
        write_atomic(out, &json).with_context(|| format!("{}: cannot write", out.display()))?;
    }
    Ok(if n_missing > 0 { ExitCode::from(1) } else { ExitCode::SUCCESS })
}

fn run_nocs(path: &std::path::Path, args: &Args) -> anyhow::Result<ExitCode> {
    let iou = match args.nocs_iou {
        NocsIouArg::Original => NocsIou::OriginalAxis0,
        NocsIouArg::Axis1 => NocsIou::Axis1,
    };
    let (images, config) = load_nocs(path, iou)?;
    let result = score_nocs(&images, &config);
    let summary = nocs_summary(&result, &config);
    let cell =
        |k: &str| summary.get(k).copied().flatten().map_or("—".to_owned(), |v| format!("{:.2}", v * 100.0));
    let mut header = vec!["".to_owned(), "3D IoU25".to_owned(), "3D IoU50".to_owned(), "3D IoU75".to_owned()];
    let mut row = vec![
        format!(
            "mAP ({})",
            if iou == NocsIou::OriginalAxis0 { "original NOCS IoU" } else { "axis=1 variant" }
        ),
        cell("mAP_3DIoU25"),
        cell("mAP_3DIoU50"),
        cell("mAP_3DIoU75"),
    ];
    for &d in &config.degree_thresholds {
        for &c in &config.shift_thresholds_cm {
            header.push(format!("{d}°{c}cm"));
            row.push(cell(&format!("mAP_{d}deg_{c}cm")));
        }
    }
    print!("{}", render(&[header, row]));
    println!("\n{} images, {} classes", images.len(), config.synset_names.len() - 1);
    if let Some(out) = &args.out {
        let json = serde_json::json!({
            "summary": summary,
            "iou_thres_list": result.iou_thresholds,
            "degree_thres_list": result.degree_thresholds,
            "shift_thres_list": result.shift_thresholds_cm,
            "iou_3d_aps": result.iou_3d_aps,
            "pose_aps": result.pose_aps,
            "iou_variant": if iou == NocsIou::OriginalAxis0 { "original_axis0" } else { "axis1_variant" },
        });
        let bytes = serde_json::to_vec_pretty(&json).context("serialising the report")?;
        write_atomic(out, &bytes).with_context(|| format!("{}: cannot write", out.display()))?;
    }
    Ok(ExitCode::SUCCESS)
}
