//! `posebench assets MANIFEST.json [--json]`: load every object of an asset manifest and print its
//! triangle count and size in metres (file axes); exit 2 naming the first entry that fails.

use posebench_scenes::assets::{AssetReport, load_entry, read_manifest};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// The manifest (the format of shared/assets/manifest.json).
    manifest: PathBuf,
    /// Print a JSON array of {id, triangles, size_m}.
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let entries = read_manifest(&args.manifest)?;
    let mut reports = Vec::with_capacity(entries.len());
    for e in &entries {
        let loaded = load_entry(e).map_err(|err| anyhow::anyhow!("entry {}: {err}", e.id))?;
        for w in &loaded.warnings {
            tracing::warn!("{}: {w}", e.id);
        }
        reports.push(AssetReport {
            id: e.id.clone(),
            triangles: loaded.mesh.triangles.len(),
            size_m: loaded.mesh.size_m(),
        });
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&reports)?);
    } else {
        println!("{:<6} {:>9}  size_m (x × y × z, file axes)", "id", "triangles");
        for r in &reports {
            println!(
                "{:<6} {:>9}  {:.4} × {:.4} × {:.4}",
                r.id, r.triangles, r.size_m[0], r.size_m[1], r.size_m[2]
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}
