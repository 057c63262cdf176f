//! `posebench scenes SUITE.toml --out DIR`: generate and settle the suite's scenes, one JSON file per
//! scene (`DIR/scenes/<scene_id>/scene.json`, deterministic byte for byte) and `DIR/summary.json`
//! (counts, categories, and the timings, kept out of the scene files).

use anyhow::Context;
use posebench::fsutil::write_atomic;
use posebench::suite::resolve_suite;
use posebench_scenes::{SettleParams, generate_scene};
use serde_json::json;
use std::collections::BTreeSet;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    /// The suite file.
    suite: PathBuf,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let plan = resolve_suite(&args.suite)?;
    for w in &plan.warnings {
        tracing::warn!("{w}");
    }
    let params = SettleParams::default();
    let started = Instant::now();
    let mut rows = Vec::new();
    let mut failures = 0;
    let mut categories = BTreeSet::new();
    for spec in &plan.scenes {
        let _span = tracing::info_span!("scene", scene_id = %spec.scene_id).entered();
        let t = Instant::now();
        match generate_scene(spec, &plan.catalog, &params) {
            Ok(scene) => {
                let ms = t.elapsed().as_secs_f64() * 1e3;
                let file = args.out.join("scenes").join(&scene.scene_id).join("scene.json");
                let bytes = serde_json::to_vec_pretty(&scene).context("serialising a scene")?;
                write_atomic(&file, &bytes).with_context(|| format!("{}: cannot write", file.display()))?;
                categories.extend(scene.objects.iter().map(|o| o.category.clone()));
                println!(
                    "{:<16} {:>3} objects  {:>2} removed  {:>4} steps  {}  {:>7.1} ms",
                    scene.scene_id,
                    scene.objects.len(),
                    scene.removed.len(),
                    scene.settle_steps,
                    if scene.settled { "settled" } else { "at cap " },
                    ms
                );
                rows.push(json!({
                    "scene_id": scene.scene_id, "domain": scene.domain, "objects": scene.objects.len(),
                    "removed": scene.removed.len(), "settle_steps": scene.settle_steps, "settled": scene.settled,
                    "time_ms": ms,
                }));
            }
            Err(e) => {
                failures += 1;
                tracing::error!("{e}");
                eprintln!("error: {e}");
                rows.push(
                    json!({ "scene_id": spec.scene_id, "domain": spec.domain, "error": e.to_string() }),
                );
            }
        }
    }
    let total_ms = started.elapsed().as_secs_f64() * 1e3;
    let summary = json!({
        "suite": plan.config.name,
        "seed": plan.config.seed,
        "scenes": rows,
        "n_scenes": plan.scenes.len(),
        "n_failed": failures,
        "categories": categories,
        "n_categories": categories.len(),
        "settle_params": format!("{params:?}"),
        "total_time_ms": total_ms,
    });
    let file = args.out.join("summary.json");
    write_atomic(&file, &serde_json::to_vec_pretty(&summary)?)
        .with_context(|| format!("{}: cannot write", file.display()))?;
    println!(
        "{} scenes, {} categories, {} failed, {:.1} s",
        plan.scenes.len(),
        categories.len(),
        failures,
        total_ms / 1e3
    );
    Ok(if failures > 0 { ExitCode::from(1) } else { ExitCode::SUCCESS })
}
