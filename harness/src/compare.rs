//! `posebench compare BASE.json NEW.json`: CI tracking. Compares the `summary` (and `per_domain`) of two
//! `metrics.json` files metric by metric; a metric regresses when it moves the wrong way by more than
//! its tolerance. Fractions (AUC, VUS, accuracies) must not fall; `deg_mean` and `sht_mean` must not
//! rise; `time_ms_per_object` is reported but only checked when a tolerance names it (timings vary
//! between machines).

use crate::input::{InputError, Record, read_json};
use serde::Deserialize;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;

/// Per-metric tolerances (absolute, in the metric's own unit: fractions, degrees, cm, ms).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tolerances {
    /// Default for fractions. Default 0.005 (half a point of the ×100 tables).
    #[serde(default = "default_fraction")]
    pub fraction: f64,
    /// Tolerance on `deg_mean`, degrees. Default 0.5.
    #[serde(default = "default_deg")]
    pub deg_mean: f64,
    /// Tolerance on `sht_mean`, cm. Default 0.2.
    #[serde(default = "default_cm")]
    pub sht_mean: f64,
    /// Tolerance on `time_ms_per_object`, ms; unchecked when absent.
    #[serde(default)]
    pub time_ms_per_object: Option<f64>,
    /// Overrides for single fraction metrics by key.
    #[serde(default)]
    pub metric: BTreeMap<String, f64>,
}

fn default_fraction() -> f64 {
    0.005
}
fn default_deg() -> f64 {
    0.5
}
fn default_cm() -> f64 {
    0.2
}

impl Default for Tolerances {
    fn default() -> Self {
        Tolerances {
            fraction: 0.005,
            deg_mean: 0.5,
            sht_mean: 0.2,
            time_ms_per_object: None,
            metric: BTreeMap::new(),
        }
    }
}

/// One compared number.
#[derive(Clone, Debug, PartialEq)]
pub struct Delta {
    /// `summary.KEY` or `per_domain.DOMAIN.KEY`.
    pub key: String,
    /// Baseline value.
    pub base: Option<f64>,
    /// New value.
    pub new: Option<f64>,
    /// Tolerance applied (`None`: informational).
    pub tolerance: Option<f64>,
    /// Whether it regressed.
    pub regressed: bool,
}

const HEADLINE: [&str; 13] = [
    "AUC_IoU25",
    "AUC_IoU50",
    "AUC_IoU75",
    "VUS_5d2cm",
    "VUS_5d5cm",
    "VUS_10d2cm",
    "VUS_10d5cm",
    "iou_mean",
    "deg_auc_0_5",
    "sht_auc_0_10cm",
    "deg_mean",
    "sht_mean",
    "time_ms_per_object",
];

/// Compares two metrics documents.
pub fn compare(base: &Value, new: &Value, tol: &Tolerances) -> Vec<Delta> {
    let mut out = Vec::new();
    let mut sections: Vec<(String, &Value, &Value)> =
        vec![("summary".into(), &base["summary"], &new["summary"])];
    if let Some(domains) = base["per_domain"].as_object() {
        for (d, b) in domains {
            sections.push((format!("per_domain.{d}"), b, &new["per_domain"][d]));
        }
    }
    for (section, b, n) in sections {
        for key in HEADLINE {
            let (bv, nv) = (b[key].as_f64(), n[key].as_f64());
            if bv.is_none() && nv.is_none() {
                continue;
            }
            let (tolerance, lower_is_better) = match key {
                "deg_mean" => (Some(tol.deg_mean), true),
                "sht_mean" => (Some(tol.sht_mean), true),
                "time_ms_per_object" => (tol.time_ms_per_object, true),
                k => (Some(tol.metric.get(k).copied().unwrap_or(tol.fraction)), false),
            };
            let regressed = match (bv, nv, tolerance) {
                (Some(_), None, Some(_)) => true,
                (Some(b), Some(n), Some(t)) => {
                    if lower_is_better {
                        n > b + t
                    } else {
                        n < b - t
                    }
                }
                _ => false,
            };
            out.push(Delta { key: format!("{section}.{key}"), base: bv, new: nv, tolerance, regressed });
        }
    }
    out
}

/// Reads a metrics file, checking it has a `summary`.
pub fn read_metrics(path: &Path) -> Result<Value, InputError> {
    let v = read_json(path)?;
    let rec = Record { path, name: "top level" };
    if !v["summary"].is_object() {
        return Err(rec.error("summary", "missing (expected a posebench metrics.json)"));
    }
    Ok(v)
}
