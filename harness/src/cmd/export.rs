//! `posebench export RUN_DIR --format bop --out DIR`: a run's scenes as a BOP dataset.

use anyhow::Context;
use posebench::export::export_bop;
use posebench::suite::resolve_suite;
use posebench_core::Scene;
use posebench_render::{BackendChoice, Renderer};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Clone, Copy, clap::ValueEnum)]
pub enum Format {
    /// The BOP layout (millimetres, scene_gt.json, scene_gt_info.json, PLY models).
    Bop,
}

#[derive(clap::Args)]
pub struct Args {
    /// A run folder written by `posebench run`.
    run_dir: PathBuf,
    /// Dataset layout.
    #[arg(long, value_enum)]
    format: Format,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let manifest_path = args.run_dir.join("manifest.json");
    let manifest: serde_json::Value = serde_json::from_slice(
        &std::fs::read(&manifest_path)
            .with_context(|| format!("{}: cannot read (is this a run folder?)", manifest_path.display()))?,
    )
    .with_context(|| format!("{}: malformed JSON", manifest_path.display()))?;
    let suite = manifest["suite_path"]
        .as_str()
        .map(PathBuf::from)
        .ok_or_else(|| anyhow::anyhow!("{}: field `suite_path` missing", manifest_path.display()))?;
    let plan = resolve_suite(&suite)?;
    let mut scenes = Vec::new();
    for spec in &plan.scenes {
        let p = args.run_dir.join("scenes").join(&spec.scene_id).join("scene.json");
        if !p.is_file() {
            continue; // a failed scene has no file
        }
        let scene: Scene = serde_json::from_slice(
            &std::fs::read(&p).with_context(|| format!("{}: cannot read", p.display()))?,
        )
        .with_context(|| format!("{}: not a scene file", p.display()))?;
        scenes.push(scene);
    }
    let mut renderer = Renderer::new(BackendChoice::from_env()?)?;
    match args.format {
        Format::Bop => {
            let ids = export_bop(&scenes, &plan.catalog, &mut renderer, &args.out)?;
            println!(
                "BOP export: {} scenes, {} object models → {}",
                scenes.len(),
                ids.len(),
                args.out.display()
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}
