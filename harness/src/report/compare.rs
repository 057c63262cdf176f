//! `posebench compare BASE NEW`: CI tracking. Compares the `summary` (and `per_domain`) of two runs
//! metric by metric. A metric regresses when it moves the wrong way by more than its tolerance **and**
//! the 95 % interval of the difference excludes zero on the wrong side: both, so that CI catches
//! real regressions without flaking on noise. Fractions (AUC, VUS, accuracies) must not fall;
//! `deg_mean` and `sht_mean` must not rise; `time_ms_per_object` is reported but only checked when a
//! tolerance names it (timings vary between machines, and it has no interval: tolerance alone).
//!
//! The interval: when both runs are folders with `objects.json` and `manifest.json` of the same suite
//! and seed, they are **paired**: the scenes (objects, when a domain has a single scene) are
//! resampled together and the difference recomputed each time (a paired bootstrap, 1 000 resamples,
//! seeded). Otherwise `compare` says why they cannot be paired and falls back to **unpaired**
//! intervals, `Δ ± √(h_base² + h_new²)` from the half-widths of each file's `intervals_95`; without
//! those the tolerance alone decides.
//!
//! Sequence runs (both with a `stability` section) also compare the stability numbers, overall and
//! per domain, all of which must not rise (tolerances `jitter_deg`, `jitter_mm`, `jitter_pct`),
//! paired over the scenes of both folders' `stability.json` when the runs pair.

use crate::formats::input::{InputError, Record, read_json};
use crate::report::stability::Clusters;
use crate::run::result::{ObjectResult, StabilityRow};
use posebench_core::Domain;
use posebench_metrics::aggregate::{AggregateOptions, InstanceRecord, MissingPolicy};
use posebench_metrics::bootstrap::{BootstrapOptions, paired_differences};
use posebench_metrics::stability::{STABILITY_KEYS, paired_stability_differences};
use serde::Deserialize;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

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
    /// Tolerance on the stability section's rotation jitter (RMS, p95), degrees. Default 0.5.
    #[serde(default = "default_deg")]
    pub jitter_deg: f64,
    /// Tolerance on its translation jitter (RMS, p95), mm. Default 0.5.
    #[serde(default = "default_jitter_mm")]
    pub jitter_mm: f64,
    /// Tolerance on its size jitter and flip rate, percent. Default 1.
    #[serde(default = "default_jitter_pct")]
    pub jitter_pct: f64,
}

fn default_jitter_mm() -> f64 {
    0.5
}

fn default_jitter_pct() -> f64 {
    1.0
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
            jitter_deg: default_deg(),
            jitter_mm: default_jitter_mm(),
            jitter_pct: default_jitter_pct(),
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
    /// The 95 % interval of `new − base` (`None`: none available).
    pub interval: Option<[f64; 2]>,
    /// Moved the wrong way by more than the tolerance.
    pub past_tolerance: bool,
    /// Whether it regressed: past the tolerance and the interval excludes zero on the wrong side
    /// (or there is no interval).
    pub regressed: bool,
}

/// The compared keys: the bootstrap's headline numbers, then the timing (tolerance only).
fn compared_keys() -> impl Iterator<Item = &'static str> {
    posebench_metrics::bootstrap::HEADLINE.into_iter().chain(["time_ms_per_object"])
}

/// One side of a comparison: a run folder, or a `metrics.json` (whose folder may hold the rest).
pub struct RunSide {
    /// Where it was read from.
    pub path: PathBuf,
    /// `metrics.json`.
    pub metrics: Value,
    /// `manifest.json`, when the folder has one.
    pub manifest: Option<Value>,
    /// `objects.json`, when the folder has one.
    pub objects: Option<Vec<ObjectResult>>,
    /// The run's missing-prediction policy (from `config.resolved.toml`; `fail` when absent).
    pub missing: MissingPolicy,
    /// `stability.json`, when the folder has one (sequence runs).
    pub stability: Option<Vec<StabilityRow>>,
}

/// Reads a run folder or a `metrics.json` file and whatever of the run sits beside it.
pub fn load_side(path: &Path) -> anyhow::Result<RunSide> {
    let (dir, metrics_path) = if path.is_dir() {
        (path.to_owned(), path.join("metrics.json"))
    } else {
        (path.parent().map(Path::to_owned).unwrap_or_default(), path.to_owned())
    };
    let metrics = read_metrics(&metrics_path)?;
    let manifest =
        dir.join("manifest.json").is_file().then(|| read_json(&dir.join("manifest.json"))).transpose()?;
    let objects_path = dir.join("objects.json");
    let objects = if objects_path.is_file() {
        let bytes = std::fs::read(&objects_path)
            .map_err(|source| InputError::Io { path: objects_path.clone(), source })?;
        Some(
            serde_json::from_slice(&bytes)
                .map_err(|e| anyhow::anyhow!("{}: not a run's objects.json: {e}", objects_path.display()))?,
        )
    } else {
        None
    };
    let stability_path = dir.join("stability.json");
    let stability =
        if stability_path.is_file() {
            let bytes = std::fs::read(&stability_path)
                .map_err(|source| InputError::Io { path: stability_path.clone(), source })?;
            Some(serde_json::from_slice(&bytes).map_err(|e| {
                anyhow::anyhow!("{}: not a run's stability.json: {e}", stability_path.display())
            })?)
        } else {
            None
        };
    let (_, missing) = crate::report::metrics::resolved_config(&dir)?;
    Ok(RunSide { path: path.to_owned(), metrics, manifest, objects, missing, stability })
}

/// How the two runs' differences got their intervals.
#[derive(Clone, Debug, PartialEq)]
pub enum Pairing {
    /// Same suite, seed and scenes: a paired bootstrap over this unit (`scene` or `object`).
    Paired(&'static str),
    /// Why they cannot be paired; intervals from each run's own.
    Unpaired(String),
}

/// Whether two runs can be paired, and if not, why (by name).
pub fn pairing(base: &RunSide, new: &RunSide) -> Pairing {
    let (Some(mb), Some(mn)) = (&base.manifest, &new.manifest) else {
        return Pairing::Unpaired("a side has no manifest.json beside its metrics.json".into());
    };
    let (Some(ob), Some(on)) = (&base.objects, &new.objects) else {
        return Pairing::Unpaired("a side has no objects.json beside its metrics.json".into());
    };
    for key in ["suite", "seed"] {
        if mb[key] != mn[key] {
            return Pairing::Unpaired(format!("different {key}: {} vs {}", mb[key], mn[key]));
        }
    }
    let scenes =
        |o: &[ObjectResult]| o.iter().map(|r| r.scene_id.clone()).collect::<std::collections::BTreeSet<_>>();
    let (sb, sn) = (scenes(ob), scenes(on));
    if sb != sn {
        let only: Vec<_> = sb.symmetric_difference(&sn).take(3).cloned().collect();
        return Pairing::Unpaired(format!("different scenes (e.g. {})", only.join(", ")));
    }
    Pairing::Paired(if crate::report::metrics::resample_by_scene(ob) { "scene" } else { "object" })
}

/// Paired differences of one section (all objects, or one domain's) by the pairing unit.
fn paired_section(
    base: &[&ObjectResult],
    new: &[&ObjectResult],
    unit: &str,
    missing: MissingPolicy,
    bootstrap: usize,
) -> BTreeMap<&'static str, posebench_metrics::bootstrap::PairedDifference> {
    let key = |o: &ObjectResult| {
        if unit == "scene" {
            o.scene_id.clone()
        } else {
            format!("{}/{}/{}", o.scene_id, o.view, o.instance_id)
        }
    };
    let mut index: BTreeMap<String, (usize, Domain)> = BTreeMap::new();
    for o in base.iter().chain(new) {
        let next = index.len();
        index.entry(key(o)).or_insert((next, o.domain));
    }
    let mut stratum_of = vec![0usize; index.len()];
    let domains: Vec<Domain> = {
        let mut d: Vec<Domain> = index.values().map(|(_, d)| *d).collect();
        d.sort();
        d.dedup();
        d
    };
    for (c, d) in index.values() {
        stratum_of[*c] = domains.iter().position(|x| x == d).unwrap_or(0);
    }
    let side = |objs: &[&ObjectResult]| -> (Vec<InstanceRecord<String>>, Vec<usize>) {
        (
            crate::report::metrics::records(objs.iter().copied()),
            objs.iter().map(|o| index[&key(o)].0).collect(),
        )
    };
    let (rb, cb) = side(base);
    let (rn, cn) = side(new);
    let opts = AggregateOptions { missing, gt_counts: None };
    let b = BootstrapOptions { resamples: bootstrap, ..BootstrapOptions::default() };
    paired_differences((&rb, &cb), (&rn, &cn), &stratum_of, &opts, &b)
}

/// Compares two runs (see the module docs); `bootstrap` resamples for paired intervals.
pub fn compare(base: &RunSide, new: &RunSide, tol: &Tolerances, bootstrap: usize) -> (Pairing, Vec<Delta>) {
    let pair = pairing(base, new);
    let (b, n) = (&base.metrics, &new.metrics);
    let mut out = Vec::new();
    let mut sections: Vec<(String, Option<Domain>, &Value, &Value)> =
        vec![("summary".into(), None, &b["summary"], &n["summary"])];
    if let Some(domains) = b["per_domain"].as_object() {
        for (d, bv) in domains {
            let domain = Domain::ALL.into_iter().find(|x| x.to_string() == *d);
            sections.push((format!("per_domain.{d}"), domain, bv, &n["per_domain"][d]));
        }
    }
    for (section, domain, bs, ns) in sections {
        let paired = match (&pair, &base.objects, &new.objects) {
            (Pairing::Paired(unit), Some(ob), Some(on)) if bootstrap > 0 => {
                let in_section = |r: &&ObjectResult| domain.is_none_or(|d| r.domain == d);
                let (pb, pn): (Vec<&ObjectResult>, Vec<&ObjectResult>) =
                    (ob.iter().filter(in_section).collect(), on.iter().filter(in_section).collect());
                Some(paired_section(&pb, &pn, unit, base.missing, bootstrap))
            }
            _ => None,
        };
        for key in compared_keys() {
            let (bv, nv) = (bs[key].as_f64(), ns[key].as_f64());
            if bv.is_none() && nv.is_none() {
                continue;
            }
            let (tolerance, lower_is_better) = match key {
                "deg_mean" => (Some(tol.deg_mean), true),
                "sht_mean" => (Some(tol.sht_mean), true),
                "time_ms_per_object" => (tol.time_ms_per_object, true),
                k => (Some(tol.metric.get(k).copied().unwrap_or(tol.fraction)), false),
            };
            let interval = match &paired {
                Some(p) => p.get(key).and_then(|d| d.interval),
                None => unpaired_interval(bs, ns, key),
            };
            out.push(delta(format!("{section}.{key}"), (bv, nv), tolerance, lower_is_better, interval));
        }
    }
    let mut stability: Vec<(String, Option<Domain>, &Value, &Value)> =
        vec![("stability".into(), None, &b["stability"]["summary"], &n["stability"]["summary"])];
    if let Some(domains) = b["stability"]["per_domain"].as_object() {
        for (d, bv) in domains {
            let domain = Domain::ALL.into_iter().find(|x| x.to_string() == *d);
            stability.push((
                format!("stability.per_domain.{d}"),
                domain,
                bv,
                &n["stability"]["per_domain"][d],
            ));
        }
    }
    for (section, domain, bs, ns) in stability {
        if !(bs.is_object() && ns.is_object()) {
            continue;
        }
        let in_section = |rows: &[StabilityRow]| -> Vec<StabilityRow> {
            rows.iter().filter(|r| domain.is_none_or(|d| r.domain == d)).cloned().collect()
        };
        let paired = match (&pair, &base.stability, &new.stability) {
            (Pairing::Paired(_), Some(rb), Some(rn)) if bootstrap > 0 => {
                Some(paired_stability(&in_section(rb), &in_section(rn), bootstrap))
            }
            _ => None,
        };
        for (k, key) in STABILITY_KEYS.iter().enumerate() {
            let (bv, nv) = (bs[key].as_f64(), ns[key].as_f64());
            let tolerance = if key.ends_with("_deg") {
                tol.jitter_deg
            } else if key.ends_with("_mm") {
                tol.jitter_mm
            } else {
                tol.jitter_pct
            };
            let interval = match &paired {
                Some(p) => p[k],
                None => unpaired_interval(bs, ns, key),
            };
            out.push(delta(format!("{section}.{key}"), (bv, nv), Some(tolerance), true, interval));
        }
    }
    (pair, out)
}

/// The unpaired interval of `new − base` of `key` from each section's `intervals_95` half-widths.
fn unpaired_interval(bs: &Value, ns: &Value, key: &str) -> Option<[f64; 2]> {
    let half = |s: &Value| {
        let iv = &s["intervals_95"][key];
        iv[0].as_f64().zip(iv[1].as_f64()).map(|(lo, hi)| (hi - lo) / 2.0)
    };
    match (bs[key].as_f64(), ns[key].as_f64(), half(bs), half(ns)) {
        (Some(x), Some(y), Some(hb), Some(hn)) => {
            let h = (hb * hb + hn * hn).sqrt();
            Some([y - x - h, y - x + h])
        }
        _ => None,
    }
}

/// One compared number: past its tolerance the wrong way, and regressed when also its interval
/// excludes zero (or it has none, or the new run lacks it).
fn delta(
    key: String,
    (bv, nv): (Option<f64>, Option<f64>),
    tolerance: Option<f64>,
    lower_is_better: bool,
    interval: Option<[f64; 2]>,
) -> Delta {
    let past_tolerance = match (bv, nv, tolerance) {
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
    let excludes_zero = interval.is_none_or(|[lo, hi]| if lower_is_better { lo > 0.0 } else { hi < 0.0 });
    let regressed = past_tolerance && (nv.is_none() || excludes_zero);
    Delta { key, base: bv, new: nv, tolerance, interval, past_tolerance, regressed }
}

/// Paired intervals of the stability numbers: scenes resampled together within domains (objects,
/// by scene and instance, when a domain has a single scene), as `report::stability` does.
fn paired_stability(base: &[StabilityRow], new: &[StabilityRow], bootstrap: usize) -> [Option<[f64; 2]>; 6] {
    let mut clusters = Clusters::of(base.iter().chain(new));
    let (rb, rn) = (clusters.records(base.iter()), clusters.records(new.iter()));
    let b = BootstrapOptions { resamples: bootstrap, ..BootstrapOptions::default() };
    paired_stability_differences(&rb, &rn, &clusters.stratum, &b)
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
