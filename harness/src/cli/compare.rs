//! `posebench compare BASE NEW [--tolerances FILE] [--bootstrap N] [--json]`: a table of deltas with
//! their 95 % intervals (paired when the two runs share suite, seed and scenes); exit 1 when a metric
//! regresses past its tolerance and its interval excludes zero (see `posebench::compare`).

use anyhow::Context;
use posebench::report::compare::{Pairing, Tolerances, compare, load_side};
use posebench::report::table::render;
use serde_json::json;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// Baseline: a run folder, or its metrics.json.
    base: PathBuf,
    /// New: a run folder, or its metrics.json.
    new: PathBuf,
    /// TOML tolerances: `fraction`, `deg_mean`, `sht_mean`, `time_ms_per_object`, `[metric]` overrides.
    #[arg(long)]
    tolerances: Option<PathBuf>,
    /// Resamples of the paired bootstrap.
    #[arg(long, value_name = "N", default_value_t = 1000)]
    bootstrap: usize,
    /// Print JSON instead of the table.
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let tol = match &args.tolerances {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("{}: cannot read", p.display()))?;
            toml::from_str::<Tolerances>(&text).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?
        }
        None => Tolerances::default(),
    };
    let (base, new) = (load_side(&args.base)?, load_side(&args.new)?);
    let (pairing, deltas) = compare(&base, &new, &tol, args.bootstrap);
    let n = deltas.iter().filter(|d| d.regressed).count();
    let how = match &pairing {
        Pairing::Paired(unit) => format!("paired by {unit} ({} resamples)", args.bootstrap),
        Pairing::Unpaired(why) => {
            format!("unpaired: cannot pair the runs ({why}); intervals from each run's own")
        }
    };
    if args.json {
        let rows: Vec<_> = deltas
            .iter()
            .map(|d| {
                json!({
                    "key": d.key, "base": d.base, "new": d.new,
                    "delta": d.base.zip(d.new).map(|(b, n)| n - b),
                    "interval_95": d.interval, "tolerance": d.tolerance,
                    "past_tolerance": d.past_tolerance, "regressed": d.regressed,
                })
            })
            .collect();
        let out = json!({
            "pairing": match &pairing { Pairing::Paired(u) => json!({"paired": true, "unit": u}), Pairing::Unpaired(w) => json!({"paired": false, "why": w}) },
            "deltas": rows,
            "regressions": n,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        let fmt = |x: Option<f64>| x.map_or("—".to_owned(), |v| format!("{v:.4}"));
        let mut rows = vec![
            ["metric", "base", "new", "delta", "95 % interval", "tolerance", ""].map(String::from).to_vec(),
        ];
        for d in &deltas {
            let delta = match (d.base, d.new) {
                (Some(b), Some(n)) => format!("{:+.4}", n - b),
                _ => "—".into(),
            };
            let interval = d.interval.map_or("—".to_owned(), |[lo, hi]| format!("[{lo:+.4}, {hi:+.4}]"));
            let status = if d.regressed {
                "REGRESSED"
            } else if d.past_tolerance {
                "past tolerance, within noise"
            } else if d.tolerance.is_none() {
                "info"
            } else {
                "ok"
            };
            rows.push(vec![
                d.key.clone(),
                fmt(d.base),
                fmt(d.new),
                delta,
                interval,
                fmt(d.tolerance),
                status.into(),
            ]);
        }
        println!("{how}\n");
        print!("{}", render(&rows));
        println!("\n{n} regression(s)");
    }
    Ok(if n > 0 { ExitCode::from(1) } else { ExitCode::SUCCESS })
}
