//! The files of a run folder, written from a [`RunResult`] by `posebench run` and `posebench merge`:
//! `metrics.json`, `objects.json`, `grasps.json`, `articulated.json`, `stability.json`, `manifest.json`, `config.resolved.toml`,
//! `report.md` and `report.html`.
//!
//! Files: [`metrics`] (`metrics.json`, typed, from the results), [`manifest`] (`manifest.json`, typed), [`markdown`] (headline rows and the grasp
//! section), [`stability`] (sequence suites' stability section), [`html`], [`table`] (Markdown tables), [`compare`] (`posebench compare`).

pub mod compare;
pub mod html;
pub mod manifest;
pub mod markdown;
pub mod metrics;
pub mod stability;
pub mod table;

use crate::fsutil::write_atomic;
use crate::report::manifest::{Machine, Manifest};
use crate::report::markdown::{
    SMALL_N, articulated_line, articulated_markdown, grasp_line, grasp_markdown, header, row,
};
use crate::report::metrics::{MetricsFile, PredictorInfo, metrics_file};
use crate::report::stability::{stability_line, stability_markdown};
use crate::report::table::render;
use crate::run::result::{ObjectResult, RunResult};
use anyhow::Context;
use posebench_metrics::MissingPolicy;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

/// What the outputs say about the run besides its results.
pub struct RunInfo {
    /// Suite name.
    pub suite: String,
    /// Absolute suite path (export and merge re-resolve it).
    pub suite_path: PathBuf,
    /// Suite seed.
    pub seed: u64,
    /// Predictor id.
    pub predictor: String,
    /// Whether it is the oracle.
    pub oracle: bool,
    /// The resolved configuration, as TOML.
    pub resolved_toml: String,
    /// Missing-prediction policy.
    pub missing: MissingPolicy,
    /// Wall time, ms.
    pub total_ms: f64,
    /// `(i, n)` when this is a shard.
    pub shard: Option<(u64, u64)>,
    /// A history file (JSON Lines) to append this run's summary to; the HTML plots its trend.
    pub history: Option<PathBuf>,
    /// The depth sensor and segmenter the predictor saw.
    pub perception: crate::plan::suite::PerceptionConfig,
    /// Bootstrap resamples for the intervals in `metrics.json` (0: none).
    pub bootstrap: usize,
    /// Sequence suites: the sequence in words (`SequenceConfig::describe`).
    pub sequence: Option<String>,
}

impl RunInfo {
    /// The predictor as reports name it (the oracle is always labelled).
    pub fn label(&self) -> String {
        if self.oracle {
            format!("{} (ORACLE: sees ground truth)", self.predictor)
        } else {
            self.predictor.clone()
        }
    }
}

/// Writes every output file; returns the metrics and the headline table.
pub fn write_outputs(
    out: &Path,
    info: &RunInfo,
    result: &RunResult,
) -> anyhow::Result<(MetricsFile, String)> {
    let mut metrics = metrics_file(result, info.missing, info.bootstrap);
    metrics.predictor = Some(PredictorInfo { id: info.predictor.clone(), oracle: info.oracle });
    let write = |name: &str, bytes: Vec<u8>| -> anyhow::Result<()> {
        let p = out.join(name);
        write_atomic(&p, &bytes).with_context(|| format!("{}: cannot write", p.display()))
    };
    write("objects.json", serde_json::to_vec_pretty(&result.objects)?)?;
    if !result.articulated.is_empty() {
        write("articulated.json", serde_json::to_vec_pretty(&result.articulated)?)?;
    }
    if !result.grasps.is_empty() {
        write("grasps.json", serde_json::to_vec_pretty(&result.grasps)?)?;
    }
    if !result.stability.is_empty() {
        write("stability.json", serde_json::to_vec_pretty(&result.stability)?)?;
    }
    write("metrics.json", metrics.to_json()?)?;
    let manifest = Manifest {
        posebench_version: env!("CARGO_PKG_VERSION").into(),
        code_version: manifest::code_version(),
        suite: info.suite.clone(),
        suite_path: info.suite_path.clone(),
        seed: info.seed,
        predictor: info.predictor.clone(),
        oracle: info.oracle,
        perception: Some(info.perception),
        shard: info.shard.map(|(i, n)| format!("{i}/{n}")),
        scenes: result.scene_ids.clone(),
        resumed_scenes: result.resumed_scenes,
        render_adapter: result.adapter.clone(),
        machine: Machine::this(),
        stage_ms: result.stage_ms.iter().map(|(k, v)| ((*k).to_owned(), *v)).collect(),
        total_ms: info.total_ms,
        failed_scenes: result.failed_scenes.clone(),
        invalid_predictions: result.invalid_predictions,
        predictor_events: result.predictor_events.clone(),
        warnings: result.warnings.clone(),
        interrupted: result.interrupted.clone(),
    };
    write("manifest.json", manifest.to_json()?)?;
    write("config.resolved.toml", info.resolved_toml.clone().into_bytes())?;

    let label = info.label();
    let mut report = format!(
        "# posebench run — suite `{}`, predictor `{label}`\n\nPerception: {}.\n\n",
        info.suite,
        info.perception.describe()
    );
    report.push_str(&render(&[header(""), row("all (macro mean over categories)", &metrics.summary)]));
    report.push_str("\n## Per domain\n\n");
    let mut rows = vec![header("domain")];
    for (d, s) in &metrics.per_domain {
        rows.push(row(d, s));
    }
    report.push_str(&render(&rows));
    report.push_str("\n## Per category\n\n");
    let mut rows = vec![header("category")];
    let mut small = 0;
    for (c, s) in &metrics.per_category {
        let flagged = (s.n_objects as u64) < SMALL_N;
        small += usize::from(flagged);
        rows.push(row(&if flagged { format!("{c} †") } else { c.clone() }, s));
    }
    report.push_str(&render(&rows));
    if small > 0 {
        report.push_str(&format!(
            "\n† fewer than {} evaluated objects ({small} categories): one object moves these numbers by several points.\n",
            SMALL_N
        ));
    }
    if let Some(b) = &metrics.bootstrap {
        report.push_str(&format!(
            "\nIntervals: 95 % percentile bootstrap over {}s, stratified by {}, {} resamples (seed {}); `--bootstrap 0` leaves them out.\n",
            b.unit, b.strata, b.resamples, b.seed
        ));
    }
    if let Some(s) = &metrics.stability {
        report.push_str(&stability_markdown(s, info.sequence.as_deref().unwrap_or("—")));
    }
    if let Some(g) = &metrics.grasp {
        report.push_str(&grasp_markdown(g));
    }
    if let Some(a) = &metrics.articulated {
        report.push_str(&articulated_markdown(a));
    }
    report.push_str("\n## What failed\n\n");
    if result.failed_scenes.is_empty() {
        report.push_str("No scene failed.\n");
    }
    for (id, e) in &result.failed_scenes {
        report.push_str(&format!("- scene `{id}`: {e}\n"));
    }
    let failures: Vec<&ObjectResult> = result.objects.iter().filter(|o| o.failure.is_some()).collect();
    report.push_str(&format!(
        "\n{} of {} evaluated objects have no prediction",
        failures.len(),
        result.objects.len()
    ));
    report.push_str(&format!("; {} predictions were invalid (not a pose).\n", result.invalid_predictions));
    for f in failures.iter().take(50) {
        report.push_str(&format!(
            "- `{}` / `{}` / instance {} ({}): {}\n",
            f.scene_id,
            f.view,
            f.instance_id,
            f.category,
            f.failure.as_deref().unwrap_or("")
        ));
    }
    if !result.predictor_events.is_empty() {
        report.push_str("\nThe predictor recovered from:\n");
        for e in &result.predictor_events {
            report.push_str(&format!("- {e}\n"));
        }
    }
    report.push_str(&format!(
        "\nRender adapter: {}. Wall time {:.1} s.\n",
        result.adapter,
        info.total_ms / 1e3
    ));
    write("report.md", report.into_bytes())?;

    let mut history = Vec::new();
    if let Some(h) = &info.history {
        let mut line = serde_json::to_value(&metrics.summary)?;
        line["suite"] = json!(info.suite);
        line["predictor"] = json!(info.predictor);
        line["code_version"] = json!(manifest.code_version);
        line["recorded_unix_s"] = json!(
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0)
        );
        // A history that cannot be read is an error, not a file to start afresh over.
        let mut text = match std::fs::read_to_string(h) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
            Err(e) => anyhow::bail!("{}: cannot read the history: {e}", h.display()),
        };
        text.push_str(&format!("{line}\n"));
        write_atomic(h, text.as_bytes()).with_context(|| format!("{}: cannot write", h.display()))?;
        history = text
            .lines()
            .filter_map(|l| serde_json::from_str::<Value>(l).ok())
            .filter(|v| v["suite"] == json!(info.suite) && v["predictor"] == json!(info.predictor))
            .collect();
    }
    let thumbnails = crate::run::thumbnails::read(out, &result.scene_ids);
    let headline = render(&[header(""), row("all (macro mean over categories)", &metrics.summary)]);
    let html = crate::report::html::report_html(
        &format!("posebench — suite {}, predictor {label}", info.suite),
        &headline,
        &metrics,
        &result.objects,
        &thumbnails,
        &history,
    );
    write("report.html", html.into_bytes())?;
    let mut table = render(&[header(""), row(&label, &metrics.summary)]);
    if let Some(s) = &metrics.stability {
        table.push_str(&stability_line(s));
    }
    if let Some(g) = &metrics.grasp {
        table.push_str(&grasp_line(g));
    }
    if let Some(a) = &metrics.articulated {
        table.push_str(&articulated_line(a));
    }
    Ok((metrics, table))
}

/// Whether the run had no failure worth exit code 1 (a predictor's own "cannot estimate this object"
/// is a result, counted in `n_missing`, not a failure of the run).
pub fn clean(result: &RunResult) -> bool {
    result.failed_scenes.is_empty()
        && result.invalid_predictions == 0
        && result.predictor_events.is_empty()
        && result.warnings.is_empty()
        && result.interrupted.is_none()
}
