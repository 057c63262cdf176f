//! `posebench score`: metrics alone, on a file of ground-truth / prediction pairs.
//!
//! Two input formats:
//! - **Omni6DPose cases**, the format of `shared/metrics/vectors/public/omni6dpose_cases.json`:
//!   `{"cases": [{id, class_label, sym_label, gt: {R, t, size}, pred: {R, t, size} | null,
//!   detect_score?}]}` (`expected` is ignored). `pred: null` is a missing prediction.
//! - **NOCS images**, the per-image result dicts of `nocs_map.json` (`--nocs`).
//!
//! Either file is read and validated completely before anything is computed or written.

use crate::formats::input::{InputError, Record, read_json};
use nalgebra::Vector3;
use posebench_core::{OrientedBox, Pose, SymLabel};
use posebench_metrics::add::{ModelPoints, box_surface_lattice};
use posebench_metrics::aggregate::PoseErrors;
use posebench_metrics::nocs::{NocsConfig, NocsImage, NocsIou, NocsResult, degree_cm_map};
use posebench_metrics::ycb::{YCB_MAX_M, vocap_auc};
use posebench_metrics::{
    AggregateOptions, ClassMetrics, InstanceRecord, MissingPolicy, RotErrorKind, Summary, aggregate,
    instance_errors,
};
use serde::Serialize;
use serde_json::Value;
use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

/// A class key: integer labels sort numerically, names alphabetically after them.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum ClassKey {
    /// An integer class label.
    Label(i64),
    /// A category name.
    Name(String),
}

impl fmt::Display for ClassKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ClassKey::Label(l) => write!(f, "{l}"),
            ClassKey::Name(n) => f.write_str(n),
        }
    }
}

/// One validated case.
#[derive(Clone, Debug)]
pub struct Case {
    /// The case id as written (or its index).
    pub id: String,
    /// The class it is averaged in.
    pub class: ClassKey,
    /// The GT symmetry.
    pub sym: SymLabel,
    /// Ground truth, `camera_from_object` box.
    pub gt: OrientedBox,
    /// Prediction, or `None` when missing.
    pub pred: Option<OrientedBox>,
    /// Detection score, for AP.
    pub detect_score: Option<f64>,
}

fn parse_box(rec: &Record<'_>, v: &Value, prefix: &str) -> Result<OrientedBox, InputError> {
    if !v.is_object() {
        return Err(rec.error(prefix, "expected an object {R, t, size}"));
    }
    let r = rec.rotation(rec.get(v, "R", &format!("{prefix}.R"))?, &format!("{prefix}.R"))?;
    let t = rec.vec3(rec.get(v, "t", &format!("{prefix}.t"))?, &format!("{prefix}.t"))?;
    let size = rec.size(rec.get(v, "size", &format!("{prefix}.size"))?, &format!("{prefix}.size"))?;
    Ok(OrientedBox { pose: Pose::new(r, t), size_m: size })
}

/// Reads and validates an Omni6DPose cases file.
pub fn load_cases(path: &Path) -> Result<Vec<Case>, InputError> {
    let doc = read_json(path)?;
    let top = Record { path, name: "top level" };
    let cases = top
        .get(&doc, "cases", "cases")?
        .as_array()
        .ok_or_else(|| top.error("cases", "expected an array of cases"))?;
    let mut out = Vec::with_capacity(cases.len());
    for (index, c) in cases.iter().enumerate() {
        let id = match c.get("id") {
            Some(Value::Number(n)) => n.to_string(),
            Some(Value::String(s)) => s.clone(),
            _ => index.to_string(),
        };
        let name = format!("case {id} (cases[{index}])");
        let rec = Record { path, name: &name };
        if !c.is_object() {
            return Err(rec.error("", "expected an object"));
        }
        let class = match rec.get(c, "class_label", "class_label")? {
            Value::Number(n) if n.as_i64().is_some() => ClassKey::Label(n.as_i64().unwrap_or_default()),
            Value::String(s) if !s.is_empty() => ClassKey::Name(s.clone()),
            other => {
                return Err(rec.error("class_label", format!("expected an integer or a name, found {other}")));
            }
        };
        let sym = match (c.get("sym_label"), c.get("sym")) {
            (Some(v), _) => rec.sym_label(v, "sym_label")?,
            (None, Some(v)) => rec.sym_label(v, "sym")?,
            (None, None) => {
                return Err(rec.error("sym_label", "missing (give sym_label {any, x, y, z} or sym)"));
            }
        };
        let gt = parse_box(&rec, rec.get(c, "gt", "gt")?, "gt")?;
        let pred = match c.get("pred") {
            None | Some(Value::Null) => None,
            Some(v) => Some(parse_box(&rec, v, "pred")?),
        };
        let detect_score = match c.get("detect_score") {
            None | Some(Value::Null) => None,
            Some(v) => Some(rec.number(v, "detect_score")?),
        };
        out.push(Case { id, class, sym, gt, pred, detect_score });
    }
    if out.is_empty() {
        return Err(top.error("cases", "no cases"));
    }
    Ok(out)
}

/// Options of the score job.
#[derive(Clone, Copy, Debug, Default)]
pub struct ScoreOptions {
    /// What a missing prediction counts as.
    pub missing: MissingPolicy,
    /// Which rotation error is "Deg".
    pub rot_error: RotErrorKind,
}

/// The per-case result written to the output.
#[derive(Clone, Debug, Serialize)]
pub struct CaseResult {
    /// Case id.
    pub id: String,
    /// Class.
    pub class: String,
    /// Symmetry group name.
    pub sym: String,
    /// `None` for a missing prediction.
    pub rot_err_deg: Option<f64>,
    /// Translation error, cm.
    pub trans_err_cm: Option<f64>,
    /// Calibrated 3D IoU.
    pub iou: Option<f64>,
    /// ADD on the box-surface lattice, m.
    pub add_m: Option<f64>,
    /// ADD-S on the box-surface lattice, m.
    pub adds_m: Option<f64>,
}

/// YCB-Video-style AUCs of one distance.
#[derive(Clone, Debug, Serialize)]
pub struct DistanceAuc {
    /// VOCap AUC over all instances (PoseCNN's "ALL"); missing predictions count as failures.
    pub auc_pooled: Option<f64>,
    /// Mean over classes of the per-class VOCap AUC.
    pub auc_mean_over_classes: Option<f64>,
    /// Mean distance over the predicted instances, m.
    pub mean_m: Option<f64>,
}

/// Everything `posebench score` computes for a cases file.
#[derive(Clone, Debug, Serialize)]
pub struct ScoreReport {
    /// The class means under the exact keys of `omni6dpose.benchmark.summary`.
    pub summary: Summary,
    /// Instances scored.
    pub n_instances: usize,
    /// Instances without a prediction.
    pub n_missing: usize,
    /// Classes.
    pub n_classes: usize,
    /// The missing-prediction policy used.
    pub missing_policy: MissingPolicy,
    /// The rotation error used for Deg.
    pub rot_error: RotErrorKind,
    /// Per class.
    pub per_class: BTreeMap<String, ClassMetrics>,
    /// ADD, ADD-S and ADD(-S) (ADD-S for symmetric objects) on the 98-point surface lattice of the
    /// GT box, with their YCB-Video AUCs (VOCap, 10 cm).
    pub add_adds: BTreeMap<&'static str, DistanceAuc>,
    /// Per case.
    pub cases: Vec<CaseResult>,
}

/// Scores validated cases.
pub fn score_cases(cases: &[Case], options: &ScoreOptions) -> ScoreReport {
    let mut records = Vec::with_capacity(cases.len());
    let mut results = Vec::with_capacity(cases.len());
    let mut distances: BTreeMap<&'static str, Vec<(ClassKey, Option<f64>)>> = BTreeMap::new();
    for c in cases {
        let group = c.sym.group();
        let scored = c.pred.as_ref().map(|pred| {
            let e = instance_errors(&c.gt, pred, c.sym, options.rot_error);
            let model = ModelPoints::new(box_surface_lattice(&c.gt.size_m, 5));
            let (add, adds) = match model {
                Ok(m) => (m.add_m(&c.gt.pose, &pred.pose), m.adds_m(&c.gt.pose, &pred.pose)),
                Err(_) => (f64::NAN, f64::NAN),
            };
            (e, add, adds)
        });
        records.push(InstanceRecord {
            class: c.class.clone(),
            errors: scored.map(|(e, _, _)| PoseErrors {
                rot_err_deg: e.rot_err_deg,
                trans_err_cm: e.trans_err_cm,
                iou: e.iou,
            }),
            detect_score: c.detect_score,
        });
        let add = scored.map(|s| s.1);
        let adds = scored.map(|s| s.2);
        distances.entry("add_m").or_default().push((c.class.clone(), add));
        distances.entry("adds_m").or_default().push((c.class.clone(), adds));
        distances
            .entry("add_or_adds_m")
            .or_default()
            .push((c.class.clone(), if group.is_symmetric() { adds } else { add }));
        results.push(CaseResult {
            id: c.id.clone(),
            class: c.class.to_string(),
            sym: group.to_string(),
            rot_err_deg: scored.map(|s| s.0.rot_err_deg),
            trans_err_cm: scored.map(|s| s.0.trans_err_cm),
            iou: scored.map(|s| s.0.iou),
            add_m: add,
            adds_m: adds,
        });
    }
    let agg = aggregate(&records, &AggregateOptions { missing: options.missing, gt_counts: None });
    let add_adds = distances
        .into_iter()
        .map(|(key, ds)| {
            let usable = |d: &Option<f64>| match (d, options.missing) {
                (Some(x), _) => Some(*x),
                (None, MissingPolicy::Fail) => Some(f64::INFINITY),
                (None, MissingPolicy::Drop) => None,
            };
            let all: Vec<f64> = ds.iter().filter_map(|(_, d)| usable(d)).collect();
            let mut by_class: BTreeMap<&ClassKey, Vec<f64>> = BTreeMap::new();
            for (k, d) in &ds {
                if let Some(x) = usable(d) {
                    by_class.entry(k).or_default().push(x);
                }
            }
            let per_class: Vec<f64> = by_class.values().filter_map(|v| vocap_auc(v, YCB_MAX_M)).collect();
            let finite: Vec<f64> = ds.iter().filter_map(|(_, d)| *d).collect();
            let auc = DistanceAuc {
                auc_pooled: vocap_auc(&all, YCB_MAX_M),
                auc_mean_over_classes: (!per_class.is_empty())
                    .then(|| per_class.iter().sum::<f64>() / per_class.len() as f64),
                mean_m: (!finite.is_empty()).then(|| finite.iter().sum::<f64>() / finite.len() as f64),
            };
            (key, auc)
        })
        .collect();
    ScoreReport {
        summary: Summary::from(&agg.class_means),
        n_instances: cases.len(),
        n_missing: records.iter().filter(|r| r.errors.is_none()).count(),
        n_classes: agg.per_class.len(),
        missing_policy: options.missing,
        rot_error: options.rot_error,
        per_class: agg.per_class.iter().map(|(k, v)| (k.to_string(), v.clone())).collect(),
        add_adds,
        cases: results,
    }
}

/// Reads and validates a NOCS file, and the call's configuration from its `meta` when present.
pub fn load_nocs(path: &Path, iou: NocsIou) -> Result<(Vec<NocsImage>, NocsConfig), InputError> {
    let doc = read_json(path)?;
    let top = Record { path, name: "top level" };
    let mut config = NocsConfig { iou, ..NocsConfig::default() };
    if let Some(meta) = doc.get("meta") {
        if let Some(names) = meta.get("synset_names") {
            let arr = names
                .as_array()
                .ok_or_else(|| top.error("meta.synset_names", "expected an array of names"))?;
            config.synset_names = arr
                .iter()
                .enumerate()
                .map(|(i, n)| {
                    n.as_str()
                        .map(str::to_owned)
                        .ok_or_else(|| top.error(&format!("meta.synset_names[{i}]"), "expected a name"))
                })
                .collect::<Result<_, _>>()?;
        }
        if let Some(call) = meta.get("nocs_call") {
            let list = |key: &str| -> Result<Option<Vec<f64>>, InputError> {
                match call.get(key) {
                    None => Ok(None),
                    Some(v) => {
                        let a = v.as_array().ok_or_else(|| {
                            top.error(&format!("meta.nocs_call.{key}"), "expected an array of numbers")
                        })?;
                        a.iter()
                            .enumerate()
                            .map(|(i, x)| top.number(x, &format!("meta.nocs_call.{key}[{i}]")))
                            .collect::<Result<Vec<_>, _>>()
                            .map(Some)
                    }
                }
            };
            if let Some(d) = list("degree_thresholds")? {
                config.degree_thresholds = d;
            }
            if let Some(s) = list("shift_thresholds")? {
                config.shift_thresholds_cm = s;
            }
            if let Some(t) = call.get("iou_pose_thres") {
                config.iou_pose_threshold = top.number(t, "meta.nocs_call.iou_pose_thres")?;
            }
            if let Some(Value::Bool(b)) = call.get("use_matches_for_pose") {
                config.use_matches_for_pose = *b;
            }
        }
    }
    let images = top
        .get(&doc, "images", "images")?
        .as_array()
        .ok_or_else(|| top.error("images", "expected an array of images"))?;
    let n_classes = config.synset_names.len();
    let mut out = Vec::with_capacity(images.len());
    for (index, im) in images.iter().enumerate() {
        let name = format!("images[{index}]");
        let rec = Record { path, name: &name };
        let array = |key: &str| -> Result<&Vec<Value>, InputError> {
            rec.get(im, key, key)?.as_array().ok_or_else(|| rec.error(key, "expected an array"))
        };
        let ids = |key: &str| -> Result<Vec<usize>, InputError> {
            array(key)?
                .iter()
                .enumerate()
                .map(|(i, v)| match v.as_u64() {
                    Some(c) if (c as usize) < n_classes && c > 0 => Ok(c as usize),
                    _ => Err(rec.error(
                        &format!("{key}[{i}]"),
                        format!("expected a class id in 1..{n_classes}, found {v}"),
                    )),
                })
                .collect()
        };
        let gt_class_ids = ids("gt_class_ids")?;
        let pred_class_ids = ids("pred_class_ids")?;
        let mats = |key: &str| -> Result<Vec<_>, InputError> {
            array(key)?.iter().enumerate().map(|(i, v)| rec.affine(v, &format!("{key}[{i}]"))).collect()
        };
        let sizes = |key: &str| -> Result<Vec<Vector3<f64>>, InputError> {
            array(key)?.iter().enumerate().map(|(i, v)| rec.size(v, &format!("{key}[{i}]"))).collect()
        };
        let image = NocsImage {
            gt_rts: mats("gt_RTs")?,
            gt_scales: sizes("gt_scales")?,
            gt_handle_visibility: match im.get("gt_handle_visibility") {
                None => vec![1; gt_class_ids.len()],
                Some(_) => array("gt_handle_visibility")?
                    .iter()
                    .enumerate()
                    .map(|(i, v)| {
                        v.as_i64().ok_or_else(|| {
                            rec.error(&format!("gt_handle_visibility[{i}]"), "expected 0 or 1")
                        })
                    })
                    .collect::<Result<_, _>>()?,
            },
            pred_rts: mats("pred_RTs")?,
            pred_scales: sizes("pred_scales")?,
            pred_scores: array("pred_scores")?
                .iter()
                .enumerate()
                .map(|(i, v)| rec.number(v, &format!("pred_scores[{i}]")))
                .collect::<Result<_, _>>()?,
            gt_class_ids,
            pred_class_ids,
        };
        let n_gt = image.gt_class_ids.len();
        let n_pred = image.pred_class_ids.len();
        for (key, len, want) in [
            ("gt_RTs", image.gt_rts.len(), n_gt),
            ("gt_scales", image.gt_scales.len(), n_gt),
            ("gt_handle_visibility", image.gt_handle_visibility.len(), n_gt),
            ("pred_RTs", image.pred_rts.len(), n_pred),
            ("pred_scales", image.pred_scales.len(), n_pred),
            ("pred_scores", image.pred_scores.len(), n_pred),
        ] {
            if len != want {
                return Err(rec.error(key, format!("has {len} entries, but there are {want} class ids")));
            }
        }
        out.push(image);
    }
    Ok((out, config))
}

/// The NOCS summary under the keys of `aggregate_original.summary`:
/// `mAP_3DIoU25/50/75` and `mAP_{d}deg_{c}cm` for the given degrees and every shift (100 included).
pub fn nocs_summary(result: &NocsResult, config: &NocsConfig) -> BTreeMap<String, Option<f64>> {
    let mut out = BTreeMap::new();
    for t in [25, 50, 75] {
        out.insert(format!("mAP_3DIoU{t}"), result.map_iou(t as f64 / 100.0).filter(|x| x.is_finite()));
    }
    for &d in &config.degree_thresholds {
        for &c in &result.shift_thresholds_cm {
            out.insert(format!("mAP_{d}deg_{c}cm"), result.map_pose(d, c).filter(|x| x.is_finite()));
        }
    }
    out
}

/// Runs NOCS mAP on loaded images.
pub fn score_nocs(images: &[NocsImage], config: &NocsConfig) -> NocsResult {
    degree_cm_map(images, config)
}
