//! `metrics.json` from a run's results: the headline scores per run, domain and category with their
//! bootstrap intervals, and the grasp section.

use crate::run::result::{ArticulatedTrial, ClutterRound, GraspTrial, ObjectResult, RunResult};
use anyhow::Context;
use posebench_core::Domain;
use posebench_core::wilson_ci95;
use posebench_metrics::aggregate::PoseErrors;
use posebench_metrics::bootstrap::{BootstrapOptions, Intervals, bootstrap_intervals};
use posebench_metrics::{AggregateOptions, InstanceRecord, MissingPolicy, Summary, aggregate};
use serde::{Deserialize, Serialize};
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

/// `metrics.json`, typed: what the writer writes and every in-process reader (`report.md`,
/// `report.html`, the printed table) reads. Serialised through a `serde_json::Value`, so that keys
/// come out sorted as they always have.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MetricsFile {
    /// Every evaluated object (the macro mean over categories).
    pub summary: Headline,
    /// Per domain, by name.
    pub per_domain: BTreeMap<String, Headline>,
    /// Per category, by name.
    pub per_category: BTreeMap<String, Headline>,
    /// How the intervals were made (absent without intervals).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bootstrap: Option<BootstrapInfo>,
    /// Grasp trials (absent when grasps did not run).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grasp: Option<GraspSection>,
    /// The articulated tasks (absent when none ran).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub articulated: Option<ArticulatedSection>,
    /// Sequence suites: temporal stability (absent otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stability: Option<crate::report::stability::StabilitySection>,
    /// The predictor (set by the run folder's writer; absent from `posebench score`'s output).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub predictor: Option<PredictorInfo>,
}

/// The numbers of one set of objects: the score keys of cutoop's summary, time, counts, and the
/// 95 % intervals of the headline keys (`null` where undefined) when a bootstrap ran.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Headline {
    /// The scores.
    #[serde(flatten)]
    pub scores: Summary,
    /// Predictor time per queried object, ms.
    pub time_ms_per_object: f64,
    /// Evaluated objects.
    pub n_objects: usize,
    /// Of those, missing predictions.
    pub n_missing: usize,
    /// Headline key → `[lo, hi]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub intervals_95: Option<BTreeMap<String, Option<[f64; 2]>>>,
}

impl Headline {
    /// A headline number by its `metrics.json` key (`None`: undefined or not a headline key).
    pub fn value(&self, key: &str) -> Option<f64> {
        let s = &self.scores;
        match key {
            "AUC_IoU25" => s.AUC_IoU25,
            "AUC_IoU50" => s.AUC_IoU50,
            "AUC_IoU75" => s.AUC_IoU75,
            "VUS_5d2cm" => s.VUS_5d2cm,
            "VUS_5d5cm" => s.VUS_5d5cm,
            "VUS_10d2cm" => s.VUS_10d2cm,
            "VUS_10d5cm" => s.VUS_10d5cm,
            "iou_mean" => s.iou_mean,
            "deg_auc_0_5" => s.deg_auc_0_5,
            "sht_auc_0_10cm" => s.sht_auc_0_10cm,
            "deg_mean" => s.deg_mean,
            "sht_mean" => s.sht_mean,
            "time_ms_per_object" => Some(self.time_ms_per_object).filter(|t| t.is_finite()),
            _ => None,
        }
    }

    /// The 95 % interval of a headline key, when there is one.
    pub fn interval(&self, key: &str) -> Option<[f64; 2]> {
        self.intervals_95.as_ref().and_then(|iv| iv.get(key).copied().flatten())
    }
}

/// How `intervals_95` were made.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BootstrapInfo {
    /// Resamples.
    pub resamples: usize,
    /// Seed.
    pub seed: u64,
    /// Coverage.
    pub level: f64,
    /// What is resampled: `scene` or `object`.
    pub unit: String,
    /// Strata: `domain`.
    pub strata: String,
    /// `percentile`.
    pub method: String,
}

/// The predictor of a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PredictorInfo {
    /// Its id (or `--name`).
    pub id: String,
    /// Whether it is the oracle.
    pub oracle: bool,
}

/// The `grasp` section: success per tier with 95 % Wilson intervals over the graspable objects, the
/// ungraspable ones listed with their reason, success against pose error, and clutter rounds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GraspSection {
    /// Counted trials (graspable objects).
    pub n_trials: usize,
    /// Tier-1 (lifted) success rate (0 without trials).
    pub success_rate: f64,
    /// Its Wilson 95 % interval.
    pub success_rate_ci95: [f64; 2],
    /// Each tier.
    pub tiers: Tiers,
    /// Percent of graspable objects cleared by the clutter rounds (`null` without them).
    pub percent_cleared: Option<f64>,
    /// Failed trials by stage.
    pub failures: BTreeMap<String, usize>,
    /// Objects no grasp of the gripper can take, with the reason.
    pub ungraspable: Vec<Ungraspable>,
    /// Success by rotation-error bin ([`GRASP_ROT_BINS_DEG`]).
    pub by_rot_err_deg: Vec<GraspBin>,
    /// Success by translation-error bin ([`GRASP_TRANS_BINS_CM`]).
    pub by_trans_err_cm: Vec<GraspBin>,
    /// Trials and lifts per category.
    pub per_category: BTreeMap<String, CategoryGrasps>,
    /// *Placed upright* among the trials that were *transported* (the place task on its own).
    #[serde(default)]
    pub placed_given_transported: Tier,
    /// Each gripper's trials (by the gripper of the executed grasp; trials without a grasp are
    /// under `none`): tiers and the error bins.
    #[serde(default)]
    pub per_gripper: BTreeMap<String, GripperGrasps>,
    /// Clutter rounds, when they ran.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clutter: Option<ClutterSummary>,
}

/// The five tiers (each implies the one before).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Tiers {
    /// Tier 1.
    pub lifted: Tier,
    /// Tier 2.
    pub held: Tier,
    /// Tier 3.
    pub survived_tug: Tier,
    /// Tier 4: the transport move.
    #[serde(default)]
    pub transported: Tier,
    /// Tier 5: placed upright on target.
    #[serde(default)]
    pub placed_upright: Tier,
}

impl Tiers {
    /// Each tier with its name, in the order of [`TIER_NAMES`].
    pub fn named(&self) -> [(&'static str, &Tier); 5] {
        let tiers = [&self.lifted, &self.held, &self.survived_tug, &self.transported, &self.placed_upright];
        std::array::from_fn(|i| (TIER_NAMES[i], tiers[i]))
    }
}

/// One gripper's trials.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GripperGrasps {
    /// Trials.
    pub n_trials: usize,
    /// Each tier.
    pub tiers: Tiers,
    /// Success of every tier by rotation-error bin.
    pub by_rot_err_deg: Vec<GraspBin>,
    /// Success of every tier by translation-error bin.
    pub by_trans_err_cm: Vec<GraspBin>,
}

/// The tiers' names, in order.
pub const TIER_NAMES: [&str; 5] = ["lifted", "held", "survived_tug", "transported", "placed_upright"];

/// Successes of one tier.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Tier {
    /// Successes.
    pub n_success: usize,
    /// Rate (0 without trials).
    pub rate: f64,
    /// Wilson 95 % interval.
    pub ci95: [f64; 2],
}

/// One object listed as ungraspable.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Ungraspable {
    /// Scene.
    pub scene_id: String,
    /// Instance.
    pub instance_id: u32,
    /// Category.
    pub category: String,
    /// Why.
    pub reason: String,
}

/// Trials whose pose error falls in `[from, to)` (`to` `null`: open).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GraspBin {
    /// Lower edge.
    pub from: f64,
    /// Upper edge.
    pub to: Option<f64>,
    /// Trials in the bin.
    pub n_trials: usize,
    /// Of those, lifted.
    pub lifted: usize,
    /// `lifted / n_trials` (`null` for an empty bin).
    pub rate: Option<f64>,
    /// Wilson 95 % interval.
    pub ci95: [f64; 2],
    /// Every tier's successes in this bin (by [`TIER_NAMES`]).
    #[serde(default)]
    pub tiers: BTreeMap<String, Tier>,
}

/// The articulated tasks of a run, by task name (`open_drawer`, `close_door`, `drawer_then_pick`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArticulatedSection {
    /// Each task that ran.
    pub tasks: BTreeMap<String, TaskStats>,
}

/// One articulated task's trials: success with its Wilson interval, failures by stage, and
/// success against the part's pose error.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TaskStats {
    /// Trials counted (the task applied).
    pub n_trials: usize,
    /// Successes.
    pub n_success: usize,
    /// `n_success / n_trials` (0 without trials).
    pub rate: f64,
    /// Wilson 95 % interval.
    pub ci95: [f64; 2],
    /// Parts the task did not apply to (listed with the reason in the scene results).
    pub not_applicable: usize,
    /// Failed trials by stage (`no prediction`, `grasp`, `pull`, `push`, `open`, `look again`,
    /// `pick`).
    pub failures: BTreeMap<String, usize>,
    /// Success against the part's rotation error, degrees ([`GRASP_ROT_BINS_DEG`]).
    pub by_rot_err_deg: Vec<TaskBin>,
    /// Success against the part's translation error, cm ([`GRASP_TRANS_BINS_CM`]).
    pub by_trans_err_cm: Vec<TaskBin>,
}

/// Task trials whose part's pose error falls in `[from, to)` (`to` `null`: open).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TaskBin {
    /// Lower edge.
    pub from: f64,
    /// Upper edge.
    pub to: Option<f64>,
    /// Trials in the bin.
    pub n_trials: usize,
    /// Of those, successes.
    pub n_success: usize,
    /// `n_success / n_trials` (`null` for an empty bin).
    pub rate: Option<f64>,
    /// Wilson 95 % interval.
    pub ci95: [f64; 2],
}

fn task_bins(
    trials: &[&ArticulatedTrial],
    edges: &[f64],
    value: &dyn Fn(&ArticulatedTrial) -> Option<f64>,
) -> Vec<TaskBin> {
    edges
        .iter()
        .enumerate()
        .map(|(i, lo)| {
            let hi = edges.get(i + 1).copied();
            let in_bin: Vec<&&ArticulatedTrial> = trials
                .iter()
                .filter(|t| value(t).is_some_and(|v| v >= *lo && hi.is_none_or(|h| v < h)))
                .collect();
            let (n, k) = (in_bin.len(), in_bin.iter().filter(|t| t.success()).count());
            TaskBin {
                from: *lo,
                to: hi,
                n_trials: n,
                n_success: k,
                rate: (n > 0).then(|| k as f64 / n as f64),
                ci95: wilson_ci95(k, n),
            }
        })
        .collect()
}

/// The articulated section of a run's task trials.
pub fn articulated_section(trials: &[ArticulatedTrial]) -> ArticulatedSection {
    let mut tasks = BTreeMap::new();
    for task in posebench_core::ArticulatedTask::ALL {
        let all: Vec<&ArticulatedTrial> = trials.iter().filter(|t| t.task == task).collect();
        if all.is_empty() {
            continue;
        }
        let counted: Vec<&ArticulatedTrial> =
            all.iter().copied().filter(|t| t.not_applicable.is_none()).collect();
        let (n, k) = (counted.len(), counted.iter().filter(|t| t.success()).count());
        let mut failures = BTreeMap::<String, usize>::new();
        for t in counted.iter().filter(|t| !t.success()) {
            let stage = match (&t.failure, &t.outcome) {
                (Some(_), _) | (None, None) => "no prediction".to_owned(),
                (None, Some(o)) => {
                    o.failure.as_deref().and_then(|f| f.split(':').next()).unwrap_or("unknown").to_owned()
                }
            };
            *failures.entry(stage).or_default() += 1;
        }
        tasks.insert(
            task.name().to_owned(),
            TaskStats {
                n_trials: n,
                n_success: k,
                rate: rate(k, n),
                ci95: wilson_ci95(k, n),
                not_applicable: all.len() - n,
                failures,
                by_rot_err_deg: task_bins(&counted, &GRASP_ROT_BINS_DEG, &|t| t.rot_err_deg),
                by_trans_err_cm: task_bins(&counted, &GRASP_TRANS_BINS_CM, &|t| t.trans_err_cm),
            },
        );
    }
    ArticulatedSection { tasks }
}

/// Trials and lifts of one category.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CategoryGrasps {
    /// Trials.
    pub n_trials: u64,
    /// Lifted.
    pub lifted: u64,
}

/// The clutter rounds of a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClutterSummary {
    /// Graspable objects at the start, over every scene.
    pub n_graspable: usize,
    /// Of those, lifted out.
    pub cleared: usize,
    /// Rounds, over every scene.
    pub rounds: usize,
    /// Per scene.
    pub per_scene: Vec<ClutterScene>,
}

/// The clutter rounds of one scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClutterScene {
    /// Scene.
    pub scene_id: String,
    /// Graspable objects at the start.
    pub n_graspable: usize,
    /// Lifted out.
    pub cleared: usize,
    /// The rounds.
    pub rounds: Vec<ClutterRound>,
}

impl MetricsFile {
    /// The file's bytes: pretty JSON with sorted keys.
    pub fn to_json(&self) -> serde_json::Result<Vec<u8>> {
        crate::fsutil::sorted_pretty_json(self)
    }
}

/// The metrics of a run: `summary`, `per_domain` and `per_category` (each with the score keys,
/// `time_ms_per_object`, `n_objects`, `n_missing`). With `bootstrap > 0` resamples, each of them
/// also has `intervals_95`, from a scene-level bootstrap stratified by domain (object level when a
/// domain has one scene), and `bootstrap` says how. `grasp` when grasps ran.
pub fn metrics_file(result: &RunResult, missing: MissingPolicy, bootstrap: usize) -> MetricsFile {
    let opts = AggregateOptions { missing, gt_counts: None };
    let all = records(result.objects.iter());
    let overall = aggregate(&all, &opts);
    let n_missing = |rs: &[InstanceRecord<String>]| rs.iter().filter(|r| r.errors.is_none()).count();
    let headline = |summary: Summary, rs: &[InstanceRecord<String>], iv: Option<&Intervals>| Headline {
        scores: summary,
        time_ms_per_object: result.time_ms_per_object,
        n_objects: rs.len(),
        n_missing: n_missing(rs),
        intervals_95: iv.map(|iv| iv.iter().map(|(k, v)| ((*k).to_owned(), *v)).collect()),
    };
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
    let mut per_domain = BTreeMap::new();
    for d in Domain::ALL {
        let rs = records(result.objects.iter().filter(|o| o.domain == d));
        if rs.is_empty() {
            continue;
        }
        let a = aggregate(&rs, &opts);
        let iv = intervals.as_ref().and_then(|(_, pd)| pd.get(&d.to_string()));
        per_domain.insert(d.to_string(), headline(Summary::from(&a.class_means), &rs, iv));
    }
    let mut per_category = BTreeMap::new();
    for (cat, m) in &overall.per_class {
        let rs: Vec<_> = all.iter().filter(|r| &r.class == cat).cloned().collect();
        let iv = intervals.as_ref().and_then(|(iv, _)| iv.per_class.get(cat));
        per_category.insert(cat.clone(), headline(Summary::from(m), &rs, iv));
    }
    let summary =
        headline(Summary::from(&overall.class_means), &all, intervals.as_ref().map(|(iv, _)| &iv.overall));
    let stability = crate::report::stability::stability_section(&result.stability, bootstrap);
    let bootstrap = intervals.is_some().then(|| BootstrapInfo {
        resamples: b_opts.resamples,
        seed: b_opts.seed,
        level: b_opts.level,
        unit: if by_scene { "scene" } else { "object" }.into(),
        strata: "domain".into(),
        method: "percentile".into(),
    });
    let grasp = (!result.grasps.is_empty()).then(|| {
        let mut g = grasp_section(&result.grasps);
        if !result.clutter.is_empty() {
            let (n, k): (usize, usize) =
                result.clutter.iter().fold((0, 0), |(n, k), (_, c)| (n + c.n_graspable, k + c.cleared));
            g.percent_cleared = Some(if n > 0 { 100.0 * k as f64 / n as f64 } else { 0.0 });
            g.clutter = Some(ClutterSummary {
                n_graspable: n,
                cleared: k,
                rounds: result.clutter.iter().map(|(_, c)| c.rounds.len()).sum(),
                per_scene: result
                    .clutter
                    .iter()
                    .map(|(id, c)| ClutterScene {
                        scene_id: id.clone(),
                        n_graspable: c.n_graspable,
                        cleared: c.cleared,
                        rounds: c.rounds.clone(),
                    })
                    .collect(),
            });
        }
        g
    });
    let articulated = (!result.articulated.is_empty()).then(|| articulated_section(&result.articulated));
    MetricsFile {
        summary,
        per_domain,
        per_category,
        bootstrap,
        grasp,
        articulated,
        stability,
        predictor: None,
    }
}

/// Rotation-error bin edges of the grasp-versus-error table, degrees (the last bin is open).
pub const GRASP_ROT_BINS_DEG: [f64; 6] = [0.0, 5.0, 10.0, 20.0, 45.0, 90.0];
/// Translation-error bin edges, cm (the last bin is open).
pub const GRASP_TRANS_BINS_CM: [f64; 6] = [0.0, 1.0, 2.0, 3.0, 5.0, 10.0];

fn rate(k: usize, n: usize) -> f64 {
    if n > 0 { k as f64 / n as f64 } else { 0.0 }
}

fn tier_of(trials: &[&GraspTrial], f: &dyn Fn(&GraspTrial) -> bool) -> Tier {
    let n = trials.len();
    let k = trials.iter().filter(|t| f(t)).count();
    Tier { n_success: k, rate: rate(k, n), ci95: wilson_ci95(k, n) }
}

fn tiers_of(trials: &[&GraspTrial]) -> Tiers {
    Tiers {
        lifted: tier_of(trials, &|t| t.lifted()),
        held: tier_of(trials, &|t| t.held()),
        survived_tug: tier_of(trials, &|t| t.survived_tug()),
        transported: tier_of(trials, &|t| t.transported()),
        placed_upright: tier_of(trials, &|t| t.placed_upright()),
    }
}

/// Every tier's success in each bin of `edges` of a trial's `value` (trials without one are left out).
fn binned(
    trials: &[&GraspTrial],
    edges: &[f64],
    value: &dyn Fn(&GraspTrial) -> Option<f64>,
) -> Vec<GraspBin> {
    let mut rows = Vec::new();
    for (i, lo) in edges.iter().enumerate() {
        let hi = edges.get(i + 1).copied();
        let in_bin: Vec<&GraspTrial> = trials
            .iter()
            .copied()
            .filter(|t| value(t).is_some_and(|v| v >= *lo && hi.is_none_or(|h| v < h)))
            .collect();
        let k = in_bin.iter().filter(|t| t.lifted()).count();
        rows.push(GraspBin {
            from: *lo,
            to: hi,
            n_trials: in_bin.len(),
            lifted: k,
            rate: (!in_bin.is_empty()).then(|| k as f64 / in_bin.len() as f64),
            ci95: wilson_ci95(k, in_bin.len()),
            tiers: TIER_NAMES
                .iter()
                .map(|&name| ((*name).to_owned(), tier_of(&in_bin, &|t| t.passed(name))))
                .collect(),
        });
    }
    rows
}

/// The grasp section of a run's trials (clutter rounds are added by [`metrics_file`]).
pub fn grasp_section(trials: &[GraspTrial]) -> GraspSection {
    let counted: Vec<&GraspTrial> = trials.iter().filter(|t| t.ungraspable.is_none()).collect();
    let n = counted.len();
    let lifted = counted.iter().filter(|t| t.lifted()).count();
    let transported: Vec<&GraspTrial> = counted.iter().copied().filter(|t| t.transported()).collect();
    let mut by_gripper: BTreeMap<String, Vec<&GraspTrial>> = BTreeMap::new();
    for t in &counted {
        by_gripper.entry(t.gripper().map_or("none".to_owned(), |g| g.to_string())).or_default().push(t);
    }
    let per_gripper = by_gripper
        .into_iter()
        .map(|(name, ts)| {
            let g = GripperGrasps {
                n_trials: ts.len(),
                tiers: tiers_of(&ts),
                by_rot_err_deg: binned(&ts, &GRASP_ROT_BINS_DEG, &|t| t.rot_err_deg),
                by_trans_err_cm: binned(&ts, &GRASP_TRANS_BINS_CM, &|t| t.trans_err_cm),
            };
            (name, g)
        })
        .collect();
    let mut per_category: BTreeMap<String, CategoryGrasps> = BTreeMap::new();
    for t in &counted {
        let e = per_category.entry(t.category.clone()).or_insert(CategoryGrasps { n_trials: 0, lifted: 0 });
        e.n_trials += 1;
        e.lifted += u64::from(t.lifted());
    }
    let mut failures = BTreeMap::<String, usize>::new();
    for t in &counted {
        let stage = match (&t.failure, &t.outcome) {
            (Some(f), _) if f.starts_with("no feasible grasp") => "no feasible grasp",
            (Some(_), _) => "no prediction",
            (None, Some(o)) => match o.failure.as_deref() {
                Some(f) if f.starts_with("lift: no seal") => "no seal",
                Some(f) => match f.split(':').next().unwrap_or_default() {
                    "lift" => "dropped at lift",
                    "hold" => "dropped while holding",
                    "transport" => "dropped in transport",
                    "place" => "not placed upright",
                    _ => "pulled out by the tug",
                },
                None => continue,
            },
            (None, None) => "not executed",
        };
        *failures.entry(stage.to_owned()).or_default() += 1;
    }
    GraspSection {
        n_trials: n,
        success_rate: rate(lifted, n),
        success_rate_ci95: wilson_ci95(lifted, n),
        tiers: tiers_of(&counted),
        percent_cleared: None,
        failures,
        ungraspable: trials
            .iter()
            .filter_map(|t| {
                t.ungraspable.as_ref().map(|r| Ungraspable {
                    scene_id: t.scene_id.clone(),
                    instance_id: t.instance_id,
                    category: t.category.clone(),
                    reason: r.clone(),
                })
            })
            .collect(),
        by_rot_err_deg: binned(&counted, &GRASP_ROT_BINS_DEG, &|t| t.rot_err_deg),
        by_trans_err_cm: binned(&counted, &GRASP_TRANS_BINS_CM, &|t| t.trans_err_cm),
        per_category,
        placed_given_transported: tier_of(&transported, &|t| t.placed_upright()),
        per_gripper,
        clutter: None,
    }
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
            n_queries: objects.len(),
            predict_ms: 2.0 * objects.len() as f64,
            objects,
            ..SceneResult::new(&format!("s{index}"), index)
        }
    }

    /// Two domains of two scenes each; `can` perfect, `mug` poor, one `mug` missing.
    fn result() -> RunResult {
        let good = Some((1.0, 0.5, 0.95));
        let poor = Some((40.0, 8.0, 0.3));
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
    fn metrics_file_counts_objects_and_means_over_categories() {
        let r = result();
        let m = json(metrics_file(&r, MissingPolicy::Fail, 0));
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
        let d = json(metrics_file(&r, MissingPolicy::Drop, 0));
        assert_eq!(d["per_category"]["can"], m["per_category"]["can"]);
        assert_ne!(d["per_category"]["mug"]["AUC_IoU25"], m["per_category"]["mug"]["AUC_IoU25"]);
    }

    #[test]
    fn metrics_file_intervals_resample_scenes_when_every_domain_has_two() {
        let r = result();
        let m = json(metrics_file(&r, MissingPolicy::Fail, 200));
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
        assert_eq!(json(metrics_file(&r1, MissingPolicy::Fail, 50))["bootstrap"]["unit"], "object");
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
                transported: survived_tug,
                placed_upright: survived_tug && rot < 5.0,
                place: None,
                opening_after_lift_m: 0.03,
                object_rise_m: 0.1,
                failure: f.map(str::to_owned),
                steps: 100,
            }),
            failure: failure.map(str::to_owned),
        }
    }

    #[test]
    fn grasp_section_counts_tiers_bins_and_failure_stages() {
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
        let g = json(grasp_section(&trials));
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

    /// What the file holds (tests read the written format).
    fn json(x: impl Serialize) -> Value {
        serde_json::to_value(x).unwrap()
    }

    fn wilson(v: &Value) -> [f64; 2] {
        [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()]
    }

    #[test]
    fn grasp_section_of_no_trials_has_zero_rates_not_nan() {
        let g = json(grasp_section(&[]));
        assert_eq!(g["n_trials"], 0);
        assert_eq!(g["success_rate"], 0.0);
        assert!(g["by_rot_err_deg"].as_array().unwrap().iter().all(|b| b["rate"].is_null()));
        assert_eq!(g["by_rot_err_deg"].as_array().unwrap().len(), GRASP_ROT_BINS_DEG.len());
    }
}
