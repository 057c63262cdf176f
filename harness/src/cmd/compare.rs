//! `posebench compare BASE.json NEW.json [--tolerances FILE]`: a table of deltas; exit 1 when a metric
//! regresses past its tolerance.

use anyhow::Context;
use posebench::compare::{Tolerances, compare, read_metrics};
use posebench::table::render;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// Baseline metrics.json.
    base: PathBuf,
    /// New metrics.json.
    new: PathBuf,
    /// TOML tolerances: `fraction`, `deg_mean`, `sht_mean`, `time_ms_per_object`, `[metric]` overrides.
    #[arg(long)]
    tolerances: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let tol = match &args.tolerances {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("{}: cannot read", p.display()))?;
            toml::from_str::<Tolerances>(&text).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?
        }
        None => Tolerances::default(),
    };
    let (base, new) = (read_metrics(&args.base)?, read_metrics(&args.new)?);
    let deltas = compare(&base, &new, &tol);
    let fmt = |x: Option<f64>| x.map_or("—".to_owned(), |v| format!("{v:.4}"));
    let mut rows = vec![["metric", "base", "new", "delta", "tolerance", ""].map(String::from).to_vec()];
    for d in &deltas {
        let delta = match (d.base, d.new) {
            (Some(b), Some(n)) => format!("{:+.4}", n - b),
            _ => "—".into(),
        };
        let status = if d.regressed {
            "REGRESSED"
        } else if d.tolerance.is_none() {
            "info"
        } else {
            "ok"
        };
        rows.push(vec![d.key.clone(), fmt(d.base), fmt(d.new), delta, fmt(d.tolerance), status.into()]);
    }
    print!("{}", render(&rows));
    let n = deltas.iter().filter(|d| d.regressed).count();
    println!("\n{n} regression(s)");
    Ok(if n > 0 { ExitCode::from(1) } else { ExitCode::SUCCESS })
}
