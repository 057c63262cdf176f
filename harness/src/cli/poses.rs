//! `posebench poses DIR [--json]`: how the objects of a folder written by `posebench scenes` or
//! `posebench run` rest (`posebench::poses`): the pose distribution per domain over every object,
//! and for a run folder over the evaluated objects too, with the evaluated objects per camera view
//! (the cameras are rebuilt from each scene, so a view that evaluated nothing is counted as zero).

use anyhow::Context;
use posebench::analysis::poses::{PoseDistribution, ViewCounts, distribution, markdown, view_counts};
use posebench::run::result::ObjectResult;
use posebench_core::Scene;
use serde::Serialize;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// A folder written by `posebench scenes --out` or `posebench run --out`.
    dir: PathBuf,
    /// Print JSON instead of tables.
    #[arg(long)]
    json: bool,
}

/// What `poses` reports.
#[derive(Serialize)]
struct Report {
    scenes: usize,
    all_objects: PoseDistribution,
    #[serde(skip_serializing_if = "Option::is_none")]
    evaluated_objects: Option<PoseDistribution>,
    #[serde(skip_serializing_if = "Option::is_none")]
    views: Option<ViewCounts>,
}

/// Reads every `scenes/<id>/scene.json` of a folder, in name order.
pub fn read_scenes(dir: &Path) -> anyhow::Result<Vec<Scene>> {
    let root = dir.join("scenes");
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&root)
        .with_context(|| format!("{}: cannot read (is this a scenes or run folder?)", root.display()))?
        .map(|e| e.map(|e| e.path().join("scene.json")))
        .collect::<Result<_, _>>()
        .with_context(|| format!("{}: cannot list", root.display()))?;
    paths.retain(|p| p.is_file());
    paths.sort();
    if paths.is_empty() {
        anyhow::bail!("{}: no scenes/<id>/scene.json", dir.display());
    }
    paths
        .iter()
        .map(|p| {
            let bytes = std::fs::read(p).with_context(|| format!("{}: cannot read", p.display()))?;
            serde_json::from_slice(&bytes).with_context(|| format!("{}: not a scene", p.display()))
        })
        .collect()
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let scenes = read_scenes(&args.dir)?;
    let all_objects = distribution(&scenes, |_, _| true);
    let objects_file = args.dir.join("objects.json");
    let (evaluated_objects, views) = if objects_file.is_file() {
        let bytes = std::fs::read(&objects_file)
            .with_context(|| format!("{}: cannot read", objects_file.display()))?;
        let objects: Vec<ObjectResult> = serde_json::from_slice(&bytes)
            .with_context(|| format!("{}: not a list of evaluated objects", objects_file.display()))?;
        let keys: BTreeSet<(&str, u32)> =
            objects.iter().map(|o| (o.scene_id.as_str(), o.instance_id)).collect();
        let evaluated = distribution(&scenes, |s, id| keys.contains(&(s.scene_id.as_str(), id)));
        let cameras: BTreeSet<(String, String)> = scenes
            .iter()
            .flat_map(|s| {
                posebench_render::views::views_for(s).into_iter().map(|v| (s.scene_id.clone(), v.name))
            })
            .collect();
        let pairs: Vec<(String, String)> =
            objects.iter().map(|o| (o.scene_id.clone(), o.view.clone())).collect();
        (Some(evaluated), Some(view_counts(&cameras, &pairs)))
    } else {
        (None, None)
    };
    let report = Report { scenes: scenes.len(), all_objects, evaluated_objects, views };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "{} scenes in {}\n\nAll objects:\n\n{}",
        report.scenes,
        args.dir.display(),
        markdown(&report.all_objects)
    );
    if let Some(e) = &report.evaluated_objects {
        println!("\nEvaluated objects (each once, in any view):\n\n{}", markdown(e));
    }
    if let Some(v) = &report.views {
        println!(
            "\n{} camera views; evaluated objects per view: min {}, {} views with fewer than 3{}",
            v.per_view.len(),
            v.min,
            v.below_three.len(),
            if v.below_three.is_empty() { String::new() } else { format!(": {}", v.below_three.join(", ")) }
        );
    }
    Ok(ExitCode::SUCCESS)
}
