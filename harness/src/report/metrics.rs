//! `metrics.json` from a run's results: the headline scores per run, domain and category with their
//! bootstrap intervals, and the grasp section.

use crate::run::result::{GraspTrial, ObjectResult, RunResult};
use anyhow::Context;
use posebench_core::Domain;
use posebench_metrics::aggregate::PoseErrors;
use posebench_metrics::bootstrap::{BootstrapOptions, Intervals, bootstrap_intervals};
use posebench_metrics::{AggregateOptions, InstanceRecord, MissingPolicy, Summary, aggregate};
use std::collections::BTreeMap;
use std::path::Path;

/// Whether a bootstrap of these objects resamples scenes (every domain has at least two) rather than
/// objects (a domain with one scene shows no scene-to-scene variation).
pub(crate) fn resample_by_scene(objects: &[ObjectResult]) -> bool {
    let mut per_domain: BTreeMap<Domain, std::collections::BTreeSet<&str>> = BTreeMap::new();
    for o in objects {
        per_domain.entry(o.domain).or_default().insert(&o.scene_id);
    }
    per_domain.values().all(|s| s.len() >= 2)
}

/// A run folder's `config.resolved.toml` and the missing-prediction policy it names (`run.missing`:
/// `"Fail"` or `"Drop"`). A folder without the file (written before it existed) has no text and
/// `Fail`; a file that is not TOML, or names another policy, is an error naming file, field and value.
pub fn resolved_config(dir: &Path) -> anyhow::Result<(String, MissingPolicy)> {
    let path = dir.join("config.resolved.toml");
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Ok((String::new(), MissingPolicy::Fail));
        }
        Err(e) => anyhow::bail!("{}: cannot read: {e}", path.display()),
    };
    let value: toml::Table = text.parse().with_context(|| format!("{}: not TOML", path.display()))?;
    let missing = match value.get("run").and_then(|r| r.get("missing")) {
        None => MissingPolicy::Fail,
        Some(toml::Value::String(s)) if s == "Fail" => MissingPolicy::Fail,
        Some(toml::Value::String(s)) if s == "Drop" => MissingPolicy::Drop,
        Some(other) => {
            anyhow::bail!("{}: field `run.missing` is {other}, expected \"Fail\" or \"Drop\"", path.display())
        }
    };
    Ok((text, missing))
}

/// The aggregation's records of evaluated objects (a missing error makes a missing prediction).
pub(crate) fn records<'a>(rows: impl Iterator<Item = &'a ObjectResult>) -> Vec<InstanceRecord<String>> {
    rows.map(|r| InstanceRecord {
        class: r.category.clone(),
        errors: match (r.rot_err_deg, r.trans_err_cm, r.iou) {
            (Some(d), Some(c), Some(i)) => Some(PoseErrors { rot_err_deg: d, trans_err_cm: c, iou: i }),
            _ => None,
        },
        detect_score: None,
    })
    .collect()
}

/// `metrics.json`: `summary` (the score keys plus `time_ms_per_object`, `n_objects`, `n_missing`),
/// `per_domain` and `per_category` (each a map to the same keys). With `bootstrap > 0` resamples,
/// each of them also has `intervals_95` (the headline keys → `[lo, hi]`, `null` where undefined),
/// from a scene-level bootstrap stratified by domain (object level when a domain has one scene),
/// and a top-level `bootstrap` says how.
pub fn metrics_json(result: &RunResult, missing: MissingPolicy, bootstrap: usize) -> serde_json::Value {
    let opts = AggregateOptions { missing, gt_counts: None };
    let with_counts = |summary: &Summary, n: usize, n_missing: usize, time: f64| {
        let mut v = serde_json::to_value(summary).unwrap_or_default();
        if let Some(o) = v.as_object_mut() {
            o.insert("time_ms_per_object".into(), time.into());
            o.insert("n_objects".into(), n.into());
            o.insert("n_missing".into(), n_missing.into());
        }
        v
    };
    let all = records(result.objects.iter());
    let overall = aggregate(&all, &opts);
    let n_missing = |rs: &[InstanceRecord<String>]| rs.iter().filter(|r| r.errors.is_none()).count();
    // Scenes are the resampled unit (objects of one scene share its layout and cameras); domains are
    // strata, as a suite fixes its scenes per domain. A domain with a single scene cannot show
    // scene-to-scene variation, so then objects are the unit (`bootstrap.unit` says which).
    let b_opts = BootstrapOptions { resamples: bootstrap, ..BootstrapOptions::default() };
    let domain_index = |d: Domain| Domain::ALL.iter().position(|x| *x == d).unwrap_or(0);
    let by_scene = resample_by_scene(&result.objects);
    let intervals = (bootstrap > 0 && !all.is_empty()).then(|| {
        let mut scene_index: BTreeMap<&str, usize> = BTreeMap::new();
        let mut stratum = Vec::new();
        let cluster: Vec<usize> = result
            .objects
            .iter()
            .enumerate()
            .map(|(i, o)| {
                if !by_scene {
                    stratum.push(domain_index(o.domain));
                    return i;
                }
                let next = scene_index.len();
                *scene_index.entry(o.scene_id.as_str()).or_insert_with(|| {
                    stratum.push(domain_index(o.domain));
                    next
                })
            })
            .collect();
        // Dense stratum numbers, in domain order.
        let present: Vec<usize> = {
            let mut v = stratum.clone();
            v.sort_unstable();
            v.dedup();
            v
        };
        let dense: Vec<usize> =
            stratum.iter().map(|s| present.iter().position(|p| p == s).unwrap_or(0)).collect();
        let iv = bootstrap_intervals(&all, &cluster, &dense, &opts, &b_opts);
        let per_domain: BTreeMap<String, Intervals> = present
            .iter()
            .zip(iv.per_stratum.iter())
            .map(|(&d, i)| (Domain::ALL[d].to_string(), i.clone()))
            .collect();
        (iv, per_domain)
    });
    let attach = |v: &mut serde_json::Value, iv: Option<&Intervals>| {
        if let (Some(o), Some(iv)) = (v.as_object_mut(), iv) {
            o.insert("intervals_95".into(), serde_json::to_value(iv).unwrap_or_default());
        }
    };
    let mut per_domain = serde_json::Map::new();
    for d in Domain::ALL {
        let rs = records(result.objects.iter().filter(|o| o.domain == d));
        if rs.is_empty() {
            continue;
        }
        let a = aggregate(&rs, &opts);
        let mut v =
            with_counts(&Summary::from(&a.class_means), rs.len(), n_missing(&rs), result.time_ms_per_object);
        attach(&mut v, intervals.as_ref().and_then(|(_, pd)| pd.get(&d.to_string())));
        per_domain.insert(d.to_string(), v);
    }
    let mut per_category = serde_json::Map::new();
    for (cat, m) in &overall.per_class {
        let rs: Vec<_> = all.iter().filter(|r| &r.class == cat).cloned().collect();
        let mut v = with_counts(&Summary::from(m), rs.len(), n_missing(&rs), result.time_ms_per_object);
        attach(&mut v, intervals.as_ref().and_then(|(iv, _)| iv.per_class.get(cat)));
        per_category.insert(cat.clone(), v);
    }
    let mut summary = with_counts(
        &Summary::from(&overall.class_means),
        all.len(),
        n_missing(&all),
        result.time_ms_per_object,
    );
    attach(&mut summary, intervals.as_ref().map(|(iv, _)| &iv.overall));
    let mut out = serde_json::json!({
        "summary": summary,
        "per_domain": per_domain,
        "per_category": per_category,
    });
    if intervals.is_some() {
        out["bootstrap"] = serde_json::json!({
            "resamples": b_opts.resamples,
            "seed": b_opts.seed,
            "level": b_opts.level,
            "unit": if by_scene { "scene" } else { "object" },
            "strata": "domain",
            "method": "percentile",
        });
    }
    if !result.grasps.is_empty() {
        out["grasp"] = grasp_json(&result.grasps);
        if !result.clutter.is_empty() {
            let (n, k): (usize, usize) =
                result.clutter.iter().fold((0, 0), |(n, k), (_, c)| (n + c.n_graspable, k + c.cleared));
            out["grasp"]["percent_cleared"] =
                serde_json::json!(if n > 0 { 100.0 * k as f64 / n as f64 } else { 0.0 });
            out["grasp"]["clutter"] = serde_json::json!({
                "n_graspable": n,
                "cleared": k,
                "rounds": result.clutter.iter().map(|(_, c)| c.rounds.len()).sum::<usize>(),
                "per_scene": result.clutter.iter().map(|(id, c)| serde_json::json!({
                    "scene_id": id, "n_graspable": c.n_graspable, "cleared": c.cleared, "rounds": c.rounds,
                })).collect::<Vec<_>>(),
            });
        }
    }
    out
}

/// Rotation-error bin edges of the grasp-versus-error table, degrees (the last bin is open).
pub const GRASP_ROT_BINS_DEG: [f64; 6] = [0.0, 5.0, 10.0, 20.0, 45.0, 90.0];
/// Translation-error bin edges, cm (the last bin is open).
pub const GRASP_TRANS_BINS_CM: [f64; 6] = [0.0, 1.0, 2.0, 3.0, 5.0, 10.0];

/// The `grasp` section of `metrics.json`: success per tier with 95 % Wilson intervals over the
/// graspable objects, the ungraspable ones listed with their reason, and success against pose error.
pub fn grasp_json(trials: &[GraspTrial]) -> serde_json::Value {
    use posebench_core::wilson_ci95;
    use serde_json::json;
    let counted: Vec<&GraspTrial> = trials.iter().filter(|t| t.ungraspable.is_none()).collect();
    let n = counted.len();
    let tier = |f: &dyn Fn(&GraspTrial) -> bool| {
        let k = counted.iter().filter(|t| f(t)).count();
        json!({
            "n_success": k,
            "rate": if n > 0 { k as f64 / n as f64 } else { 0.0 },
            "ci95": wilson_ci95(k, n),
        })
    };
    let lifted = counted.iter().filter(|t| t.lifted()).count();
    let binned = |edges: &[f64], value: &dyn Fn(&GraspTrial) -> Option<f64>| {
        let mut rows = Vec::new();
        for (i, lo) in edges.iter().enumerate() {
            let hi = edges.get(i + 1).copied();
            let in_bin: Vec<&&GraspTrial> = counted
                .iter()
                .filter(|t| value(t).is_some_and(|v| v >= *lo && hi.is_none_or(|h| v < h)))
                .collect();
            let k = in_bin.iter().filter(|t| t.lifted()).count();
            rows.push(json!({
                "from": lo,
                "to": hi,
                "n_trials": in_bin.len(),
                "lifted": k,
                "rate": if in_bin.is_empty() { serde_json::Value::Null } else { json!(k as f64 / in_bin.len() as f64) },
                "ci95": wilson_ci95(k, in_bin.len()),
            }));
        }
        rows
    };
    let mut per_category = serde_json::Map::new();
    for t in &counted {
        let e = per_category.entry(t.category.clone()).or_insert_with(|| json!({"n_trials": 0, "lifted": 0}));
        e["n_trials"] = json!(e["n_trials"].as_u64().unwrap_or(0) + 1);
        e["lifted"] = json!(e["lifted"].as_u64().unwrap_or(0) + u64::from(t.lifted()));
    }
    let mut failures = BTreeMap::<String, usize>::new();
    for t in &counted {
        let stage = match (&t.failure, &t.outcome) {
            (Some(f), _) if f.starts_with("no feasible grasp") => "no feasible grasp",
            (Some(_), _) => "no prediction",
            (None, Some(o)) => match o.failure.as_deref().and_then(|f| f.split(':').next()) {
                Some(stage) => match stage {
                    "lift" => "dropped at lift",
                    "hold" => "dropped while holding",
                    _ => "pulled out by the tug",
                },
                None => continue,
            },
            (None, None) => "not executed",
        };
        *failures.entry(stage.to_owned()).or_default() += 1;
    }
    json!({
        "n_trials": n,
        "success_rate": if n > 0 { lifted as f64 / n as f64 } else { 0.0 },
        "success_rate_ci95": wilson_ci95(lifted, n),
        "tiers": {
            "lifted": tier(&|t| t.lifted()),
            "held": tier(&|t| t.held()),
            "survived_tug": tier(&|t| t.survived_tug()),
        },
        "percent_cleared": serde_json::Value::Null,
        "failures": failures,
        "ungraspable": trials.iter().filter_map(|t| t.ungraspable.as_ref().map(|r| json!({
            "scene_id": t.scene_id, "instance_id": t.instance_id, "category": t.category, "reason": r,
        }))).collect::<Vec<_>>(),
        "by_rot_err_deg": binned(&GRASP_ROT_BINS_DEG, &|t| t.rot_err_deg),
        "by_trans_err_cm": binned(&GRASP_TRANS_BINS_CM, &|t| t.trans_err_cm),
        "per_category": per_category,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::combine;
    use crate::run::result::SceneResult;
    use posebench_core::GraspOutcome;
    use serde_json::Value;

    fn object(
        scene: u64,
        domain: Domain,
        category: &str,
        id: u32,
        errors: Option<(f64, f64, f64)>,
    ) -> ObjectResult {
        ObjectResult {
            scene_index: scene,
            view_index: 0,
            scene_id: format!("s{scene}"),
            domain,
            view: "cam0".into(),
            instance_id: id,
            category: category.into(),
            visib_fract: 0.9,
            rot_err_deg: errors.map(|e| e.0),
            trans_err_cm: errors.map(|e| e.1),
            iou: errors.map(|e| e.2),
            failure: errors.is_none().then(|| "no estimate".into()),
        }
    }

    fn scene(index: u64, objects: Vec<ObjectResult>) -> SceneResult {
        SceneResult {
            scene_id: format!("s{index}"),
            scene_index: index,
            n_queries: objects.len(),
            predict_ms: 2.0 * objects.len() as f64,
            objects,
            invalid_predictions: 0,
            error: None,
            grasps: Vec::new(),
            clutter: None,
            warnings: Vec::new(),
        }
    }

    /// Two domains of two scenes each; `can` perfect, `mug` poor, one `mug` missing.
    fn result() -> RunResult {
        let good = Some((1.0, 0.5, 0.95));
        let poor = Some((40.0, 8.0, 0.1));
        combine(
            vec![
                scene(
                    0,
                    vec![
                        object(0, Domain::Supermarket, "can", 1, good),
                        object(0, Domain::Supermarket, "mug", 2, poor),
                    ],
                ),
                scene(1, vec![object(1, Domain::Supermarket, "can", 1, good)]),
                scene(2, vec![object(2, Domain::Household, "mug", 1, None)]),
                scene(
                    3,
                    vec![
                        object(3, Domain::Household, "can", 1, good),
                        object(3, Domain::Household, "mug", 2, poor),
                    ],
                ),
            ],
            "test".into(),
        )
    }

    #[test]
    fn metrics_json_counts_objects_and_means_over_categories() {
        let r = result();
        let m = metrics_json(&r, MissingPolicy::Fail, 0);
        let s = &m["summary"];
        assert_eq!(s["n_objects"], 6);
        assert_eq!(s["n_missing"], 1);
        assert_eq!(s["time_ms_per_object"], 2.0);
        // The macro mean is the mean of the two categories' means, each from its own records.
        let can = &m["per_category"]["can"];
        let mug = &m["per_category"]["mug"];
        assert_eq!(can["n_objects"], 3);
        assert_eq!(mug["n_missing"], 1);
        for key in ["AUC_IoU50", "VUS_5d5cm", "deg_mean"] {
            let (a, b, all) =
                (can[key].as_f64().unwrap(), mug[key].as_f64().unwrap(), s[key].as_f64().unwrap());
            assert!((all - (a + b) / 2.0).abs() < 1e-12, "{key}: {all} vs ({a} + {b}) / 2");
        }
        assert!(can["AUC_IoU50"].as_f64().unwrap() > 0.9 && mug["AUC_IoU50"].as_f64().unwrap() < 0.1);
        assert_eq!(
            m["per_domain"].as_object().unwrap().keys().collect::<Vec<_>>(),
            ["household", "supermarket"]
        );
        // No bootstrap asked for: no intervals, no `bootstrap` section, no grasp section.
        assert!(s.get("intervals_95").is_none() && m.get("bootstrap").is_none() && m.get("grasp").is_none());
        // Dropping missing predictions changes only the mug.
        let d = metrics_json(&r, MissingPolicy::Drop, 0);
        assert_eq!(d["per_category"]["can"], m["per_category"]["can"]);
        assert_ne!(d["per_category"]["mug"]["AUC_IoU25"], m["per_category"]["mug"]["AUC_IoU25"]);
    }

    #[test]
    fn metrics_json_intervals_resample_scenes_when_every_domain_has_two() {
        let r = result();
        let m = metrics_json(&r, MissingPolicy::Fail, 200);
        assert_eq!(m["bootstrap"]["unit"], "scene");
        assert_eq!(m["bootstrap"]["resamples"], 200);
        for v in [&m["summary"], &m["per_domain"]["household"], &m["per_category"]["can"]] {
            let iv = &v["intervals_95"]["AUC_IoU50"];
            let (lo, hi, x) =
                (iv[0].as_f64().unwrap(), iv[1].as_f64().unwrap(), v["AUC_IoU50"].as_f64().unwrap());
            assert!(lo <= x + 1e-12 && x <= hi + 1e-12, "{lo} {x} {hi}");
        }
        // One scene in a domain: objects are resampled instead.
        let one: Vec<ObjectResult> = r.objects.iter().filter(|o| o.scene_index != 1).cloned().collect();
        let r1 = RunResult { objects: one, ..result() };
        assert_eq!(metrics_json(&r1, MissingPolicy::Fail, 50)["bootstrap"]["unit"], "object");
    }

    fn trial(
        category: &str,
        rot: f64,
        outcome: Option<(bool, bool, bool, Option<&str>)>,
        failure: Option<&str>,
    ) -> GraspTrial {
        GraspTrial {
            scene_index: 0,
            scene_id: "s0".into(),
            domain: Domain::Household,
            instance_id: 1,
            category: category.into(),
            view: Some("cam0".into()),
            rot_err_deg: Some(rot),
            trans_err_cm: Some(rot / 10.0),
            iou: Some(0.5),
            ungraspable: None,
            grasp: None,
            outcome: outcome.map(|(lifted, held, survived_tug, f)| GraspOutcome {
                lifted,
                held,
                survived_tug,
                opening_after_lift_m: 0.03,
                object_rise_m: 0.1,
                failure: f.map(str::to_owned),
                steps: 100,
            }),
            failure: failure.map(str::to_owned),
        }
    }

    #[test]
    fn grasp_json_counts_tiers_bins_and_failure_stages() {
        let mut flat = trial("plate", 3.0, None, None);
        flat.ungraspable = Some("too flat".into());
        let trials = vec![
            trial("can", 2.0, Some((true, true, true, None)), None),
            trial("can", 7.0, Some((true, true, false, Some("tug: pulled out"))), None),
            trial("mug", 30.0, Some((true, false, false, Some("hold: dropped"))), None),
            trial("mug", 100.0, Some((false, false, false, Some("lift: slipped"))), None),
            trial("mug", 50.0, None, Some("no feasible grasp: collides")),
            flat,
        ];
        let g = grasp_json(&trials);
        assert_eq!(g["n_trials"], 5, "the ungraspable plate is listed, not counted");
        assert_eq!(g["success_rate"], 0.6);
        assert_eq!(g["tiers"]["lifted"]["n_success"], 3);
        assert_eq!(g["tiers"]["held"]["n_success"], 2);
        assert_eq!(g["tiers"]["survived_tug"]["n_success"], 1);
        assert_eq!(g["ungraspable"][0]["reason"], "too flat");
        assert_eq!(g["per_category"]["mug"], serde_json::json!({"n_trials": 3, "lifted": 1}));
        let failures = g["failures"].as_object().unwrap();
        for (stage, n) in [
            ("pulled out by the tug", 1),
            ("dropped while holding", 1),
            ("dropped at lift", 1),
            ("no feasible grasp", 1),
        ] {
            assert_eq!(failures[stage], n, "{failures:?}");
        }
        assert_eq!(failures.len(), 4);
        // Rotation bins 0–5, 5–10, 10–20, 20–45, 45–90, ≥ 90: trials 2°, 7°, 30°, 50°, 100°.
        let bins: Vec<(u64, u64)> = g["by_rot_err_deg"]
            .as_array()
            .unwrap()
            .iter()
            .map(|b| (b["n_trials"].as_u64().unwrap(), b["lifted"].as_u64().unwrap()))
            .collect();
        assert_eq!(bins, [(1, 1), (1, 1), (0, 0), (1, 1), (1, 0), (1, 0)]);
        assert_eq!(g["by_rot_err_deg"][2]["rate"], Value::Null);
        assert_eq!(g["by_rot_err_deg"][5]["to"], Value::Null);
        assert_eq!(g["percent_cleared"], Value::Null);
        let [lo, hi] = wilson(&g["success_rate_ci95"]);
        assert!(lo < 0.6 && 0.6 < hi);
    }

    fn wilson(v: &Value) -> [f64; 2] {
        [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()]
    }

    #[test]
    fn grasp_json_of_no_trials_has_zero_rates_not_nan() {
        let g = grasp_json(&[]);
        assert_eq!(g["n_trials"], 0);
        assert_eq!(g["success_rate"], 0.0);
        assert!(g["by_rot_err_deg"].as_array().unwrap().iter().all(|b| b["rate"].is_null()));
        assert_eq!(g["by_rot_err_deg"].as_array().unwrap().len(), GRASP_ROT_BINS_DEG.len());
    }
}
