//! `posebench merge DIR… --out DIR`: join the run folders of the shards of one suite (`--shard i/N`)
//! into one, with the same `metrics.json` as an unsharded run. Deterministic: results are ordered by
//! suite index whatever order the folders come in.

use anyhow::Context;
use posebench::fsutil::write_atomic;
use posebench::report::{RunInfo, clean, write_outputs};
use posebench::run::combine;
use posebench::run::result::SceneResult;
use serde_json::Value;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// Run folders of the shards.
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Bootstrap resamples for the 95 % intervals in metrics.json and report.md (scene level,
    /// stratified by domain, seeded); 0 leaves them out.
    #[arg(long, value_name = "N", default_value_t = 1000)]
    bootstrap: usize,
}

fn read(path: &std::path::Path) -> anyhow::Result<Value> {
    let bytes = std::fs::read(path)
        .with_context(|| format!("{}: cannot read (is this a run folder?)", path.display()))?;
    serde_json::from_slice(&bytes).with_context(|| format!("{}: malformed JSON", path.display()))
}

/// Copies the files of one scene's folder (not its subfolders) into `to`.
fn copy_scene_folder(from: &std::path::Path, to: &std::path::Path) -> anyhow::Result<()> {
    let entries = std::fs::read_dir(from).with_context(|| format!("{}: cannot read", from.display()))?;
    let mut files = Vec::new();
    for e in entries {
        let e = e.with_context(|| format!("{}: cannot read", from.display()))?;
        if e.file_type().is_ok_and(|t| t.is_file()) {
            files.push(e.path());
        }
    }
    files.sort();
    for f in files {
        let bytes = std::fs::read(&f).with_context(|| format!("{}: cannot read", f.display()))?;
        let target = to.join(f.file_name().unwrap_or_default());
        write_atomic(&target, &bytes).with_context(|| format!("{}: cannot write", target.display()))?;
    }
    Ok(())
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let mut first: Option<Value> = None;
    let mut scenes: Vec<SceneResult> = Vec::new();
    let mut events = Vec::new();
    for dir in &args.dirs {
        let manifest = read(&dir.join("manifest.json"))?;
        if let Some(f) = &first {
            for key in ["suite_path", "seed", "predictor", "perception"] {
                if f[key] != manifest[key] {
                    anyhow::bail!(
                        "{}: field `{key}` is {} but the first folder has {}: not shards of one run",
                        dir.display(),
                        manifest[key],
                        f[key]
                    );
                }
            }
        } else {
            first = Some(manifest.clone());
        }
        for e in manifest["predictor_events"].as_array().into_iter().flatten() {
            events.push(e.as_str().unwrap_or_default().to_owned());
        }
        for id in manifest["scenes"].as_array().into_iter().flatten() {
            let id = id.as_str().unwrap_or_default();
            let p = dir.join("scenes").join(id).join("result.json");
            let r: SceneResult = serde_json::from_value(read(&p)?)
                .with_context(|| format!("{}: not a scene result", p.display()))?;
            if scenes.iter().any(|s| s.scene_index == r.scene_index) {
                anyhow::bail!("{}: scene {id} appears in two folders", p.display());
            }
            // The scene's folder whole (scene, result, thumbnails), so that the merged folder is a
            // run folder like any other: its report shows every view, and it can be merged again
            // or resumed.
            copy_scene_folder(&dir.join("scenes").join(id), &args.out.join("scenes").join(id))?;
            scenes.push(r);
        }
    }
    let first = first.ok_or_else(|| anyhow::anyhow!("no run folders given"))?;
    let mut result = combine(scenes, first["render_adapter"].as_str().unwrap_or_default().to_owned());
    result.predictor_events = events;
    let (resolved, missing) = posebench::report::metrics::resolved_config(&args.dirs[0])?;
    // Shards of one run saw the same sensors; a folder written before the field existed has the
    // suite's.
    let perception = match first.get("perception") {
        Some(p) => serde_json::from_value(p.clone()).with_context(|| {
            format!("{}: field `perception`: {p}", args.dirs[0].join("manifest.json").display())
        })?,
        None => {
            posebench::plan::suite::read_suite(&PathBuf::from(
                first["suite_path"].as_str().unwrap_or_default(),
            ))?
            .perception
        }
    };
    let info = RunInfo {
        suite: first["suite"].as_str().unwrap_or_default().to_owned(),
        suite_path: PathBuf::from(first["suite_path"].as_str().unwrap_or_default()),
        seed: first["seed"].as_u64().unwrap_or_default(),
        predictor: first["predictor"].as_str().unwrap_or_default().to_owned(),
        oracle: first["oracle"].as_bool().unwrap_or(false),
        resolved_toml: resolved,
        missing,
        total_ms: args
            .dirs
            .iter()
            .filter_map(|d| read(&d.join("manifest.json")).ok())
            .filter_map(|m| m["total_ms"].as_f64())
            .sum(),
        shard: None,
        history: None,
        perception,
        bootstrap: args.bootstrap,
    };
    let (_, table) = write_outputs(&args.out, &info, &result)?;
    print!("{table}");
    println!("\nmerged {} folders → {}", args.dirs.len(), args.out.display());
    Ok(if clean(&result) { ExitCode::SUCCESS } else { ExitCode::from(1) })
}
