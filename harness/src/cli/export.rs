//! `posebench export RUN_DIR --format bop|omni6dpose --out DIR`: a run's scenes as a BOP or an
//! Omni6DPose dataset.

use posebench::formats::export::{export_bop, export_omni6dpose};
use posebench_render::{BackendChoice, Renderer};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Clone, Copy, clap::ValueEnum)]
pub enum Format {
    /// The BOP layout (millimetres, scene_gt.json, scene_gt_info.json, PLY models).
    Bop,
    /// The Omni6DPose layout read by `cutoop` (colour PNG, depth and mask EXR, meta.json, obj_meta.json).
    Omni6dpose,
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
    let (plan, scenes) = posebench::formats::export::load_run_scenes(&args.run_dir)?;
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
        Format::Omni6dpose => {
            let frames = export_omni6dpose(&scenes, &plan.catalog, &mut renderer, &args.out)?;
            println!("Omni6DPose export: {} scenes, {frames} frames → {}", scenes.len(), args.out.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}
