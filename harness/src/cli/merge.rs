//! `posebench merge DIR… --out DIR`: join the run folders of the shards of one suite (`--shard i/N`)
//! into one, with the same `metrics.json` as an unsharded run. Deterministic: results are ordered by
//! suite index whatever order the folders come in.

use anyhow::Context;
use posebench::fsutil::write_atomic;
use posebench::report::manifest::Manifest;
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
    // The output folder: not one of the inputs, writable, and not in use by a run or another merge.
    let same = |a: &std::path::Path, b: &std::path::Path| matches!((std::fs::canonicalize(a), std::fs::canonicalize(b)), (Ok(x), Ok(y)) if x == y);
    if let Some(d) = args.dirs.iter().find(|d| same(d, &args.out)) {
        anyhow::bail!(
            "--out {}: is one of the folders merged ({}); merge into a new folder",
            args.out.display(),
            d.display()
        );
    }
    posebench::run::runlock::check_writable(&args.out)?;
    let _lock = posebench::run::runlock::RunLock::acquire(&args.out)?;
    let mut first: Option<Manifest> = None;
    let mut scenes: Vec<SceneResult> = Vec::new();
    let mut events = Vec::new();
    let mut warnings = Vec::new();
    let mut total_ms = 0.0;
    for dir in &args.dirs {
        let manifest = Manifest::read(dir)?;
        if let Some(f) = &first {
            let differs = |key: &str, a: String, b: String| -> anyhow::Result<()> {
                if a != b {
                    anyhow::bail!(
                        "{}: field `{key}` is {b} but the first folder has {a}: not shards of one run",
                        dir.join("manifest.json").display()
                    );
                }
                Ok(())
            };
            differs("suite_path", format!("{:?}", f.suite_path), format!("{:?}", manifest.suite_path))?;
            differs("seed", f.seed.to_string(), manifest.seed.to_string())?;
            differs("predictor", format!("{:?}", f.predictor), format!("{:?}", manifest.predictor))?;
            differs("perception", format!("{:?}", f.perception), format!("{:?}", manifest.perception))?;
        }
        events.extend(manifest.predictor_events.iter().cloned());
        warnings.extend(manifest.warnings.iter().cloned());
        total_ms += manifest.total_ms;
        for id in &manifest.scenes {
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
        if first.is_none() {
            first = Some(manifest);
        }
    }
    let first = first.ok_or_else(|| anyhow::anyhow!("no run folders given"))?;
    let mut result = combine(scenes, first.render_adapter.clone());
    result.predictor_events = events;
    // The shards' own warnings (files of a scene that could not be written) besides the scenes'.
    for w in warnings {
        if !result.warnings.contains(&w) {
            result.warnings.push(w);
        }
    }
    let (resolved, missing) = posebench::report::metrics::resolved_config(&args.dirs[0])?;
    // Shards of one run saw the same sensors; a folder written before the field existed has the
    // suite's.
    let perception = match first.perception {
        Some(p) => p,
        None => posebench::plan::suite::read_suite(&first.suite_path)?.perception,
    };
    // The sequence, from the resolved configuration's suite (what the shards ran).
    let sequence = toml::from_str::<posebench::plan::resolved::ResolvedConfig>(&resolved)
        .ok()
        .and_then(|c| c.suite.sequence)
        .map(|s| s.describe());
    let info = RunInfo {
        suite: first.suite,
        suite_path: first.suite_path,
        seed: first.seed,
        predictor: first.predictor,
        oracle: first.oracle,
        resolved_toml: resolved,
        missing,
        total_ms,
        shard: None,
        history: None,
        perception,
        bootstrap: args.bootstrap,
        sequence,
    };
    let (_, table) = write_outputs(&args.out, &info, &result)?;
    print!("{table}");
    println!("\nmerged {} folders → {}", args.dirs.len(), args.out.display());
    Ok(if clean(&result) { ExitCode::SUCCESS } else { ExitCode::from(1) })
}
