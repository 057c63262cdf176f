//! Aggregation: per-class benchmark numbers, then their unweighted mean over classes
//! (cutoop `DetectMatch.metrics`, spec §4).
//!
//! Every curve is computed from sorted values and prefix counts, never by looping thresholds ×
//! instances, so 10⁵ instances aggregate in milliseconds. The comparisons are the reference's:
//! strict `iou > τ`, `deg < d`, `cm < c` for accuracies, AUCs and VUS; `≥` / `≤` for AP.
//!
//! **Missing predictions.** The reference code silently leaves out an instance without a prediction.
//! posebench makes the choice explicit with [`MissingPolicy`]: by default ([`MissingPolicy::Fail`]) a
//! missing or invalid prediction stays in every denominator and never passes a threshold (it counts
//! as IoU 0 in `iou_mean`; `deg_mean` and `sht_mean` average the predicted instances only, since an
//! absent error has no value), and it is counted in `n_missing`. [`MissingPolicy::Drop`] reproduces
//! the reference: the instance is removed before anything is computed.

use crate::grid::{
    CM_AUC_RANGE, DEG_AUC_RANGE, IOU_AUC_RANGES, IOU_THRESHOLDS, POSE_THRESHOLDS_DEG_CM, Range,
    VUS_RANGES_DEG_CM,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// What a missing or invalid prediction counts as.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MissingPolicy {
    /// A failure in every accuracy, AUC and VUS; reported in `n_missing`. The default.
    #[default]
    Fail,
    /// Left out entirely, as the reference evaluation code does.
    Drop,
}

/// The three numbers the aggregation needs of a scored instance.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PoseErrors {
    /// Rotation error in degrees.
    pub rot_err_deg: f64,
    /// Translation error in centimetres.
    pub trans_err_cm: f64,
    /// 3D IoU.
    pub iou: f64,
}

/// One ground-truth instance and what became of its prediction.
#[derive(Clone, Debug, PartialEq)]
pub struct InstanceRecord<K> {
    /// The class the instance is averaged in.
    pub class: K,
    /// The errors, or `None` when the prediction is missing or invalid.
    pub errors: Option<PoseErrors>,
    /// Detection score, for AP only.
    pub detect_score: Option<f64>,
}

/// Options of [`aggregate`].
#[derive(Clone, Debug)]
pub struct AggregateOptions<K> {
    /// What a missing prediction counts as. Default [`MissingPolicy::Fail`].
    pub missing: MissingPolicy,
    /// Ground-truth instances per class for AP (`gt_n_objects`), including GTs never detected.
    /// Default `None`: the class's records are all its GTs.
    pub gt_counts: Option<BTreeMap<K, usize>>,
}

impl<K> Default for AggregateOptions<K> {
    fn default() -> Self {
        AggregateOptions { missing: MissingPolicy::Fail, gt_counts: None }
    }
}

/// The benchmark numbers of one class, or their mean over classes. Fractions in [0, 1].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClassMetrics {
    /// Instances that entered the computation (missing ones included under `Fail`).
    pub n_instances: usize,
    /// Instances without a valid prediction.
    pub n_missing: usize,
    /// Mean IoU.
    pub iou_mean: f64,
    /// `mean(iou > τ)` for τ = 0.25, 0.50, 0.75.
    pub iou_acc: [f64; 3],
    /// AUC@25, AUC@50, AUC@75 of the IoU accuracy curve.
    pub iou_auc: [f64; 3],
    /// Mean rotation error "Deg", in degrees.
    pub deg_mean: f64,
    /// Mean translation error "Sht", in centimetres.
    pub sht_mean: f64,
    /// `mean(deg < d and cm < c)` for 5°2cm, 5°5cm, 10°2cm, 10°5cm.
    pub pose_acc: [f64; 4],
    /// VUS@5°2cm, 5°5cm, 10°2cm, 10°5cm.
    pub vus: [f64; 4],
    /// AUC of the rotation-error curve over 0–5°.
    pub deg_auc: f64,
    /// AUC of the translation-error curve over 0–10 cm.
    pub sht_auc: f64,
    /// AP at IoU ≥ 0.25, 0.50, 0.75, when detection scores are given.
    pub iou_ap: Option<[f64; 3]>,
    /// AP at deg ≤ d and cm ≤ c for the four pose thresholds, when detection scores are given.
    pub pose_ap: Option<[f64; 4]>,
}

/// Everything [`aggregate`] computes.
#[derive(Clone, Debug, PartialEq)]
pub struct Aggregate<K> {
    /// The headline numbers: the unweighted mean over classes of the per-class values.
    pub class_means: ClassMetrics,
    /// Per class, in ascending key order.
    pub per_class: BTreeMap<K, ClassMetrics>,
}

/// The `class_means` under the key names of cutoop / GenPose2 (`omni6dpose.benchmark.summary`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[allow(non_snake_case)]
#[allow(missing_docs)]
pub struct Summary {
    pub iou_mean: Option<f64>,
    pub iou_acc_25_50_75: [Option<f64>; 3],
    pub AUC_IoU25: Option<f64>,
    pub AUC_IoU50: Option<f64>,
    pub AUC_IoU75: Option<f64>,
    pub deg_mean: Option<f64>,
    pub sht_mean: Option<f64>,
    pub pose_acc_5d2cm_5d5cm_10d2cm_10d5cm: [Option<f64>; 4],
    pub VUS_5d2cm: Option<f64>,
    pub VUS_5d5cm: Option<f64>,
    pub VUS_10d2cm: Option<f64>,
    pub VUS_10d5cm: Option<f64>,
    pub deg_auc_0_5: Option<f64>,
    pub sht_auc_0_10cm: Option<f64>,
    pub iou_ap_25_50_75: Option<[Option<f64>; 3]>,
    pub pose_ap_5d2cm_5d5cm_10d2cm_10d5cm: Option<[Option<f64>; 4]>,
}

/// NaN (an undefined mean) becomes `None`, written as JSON `null`.
fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

impl From<&ClassMetrics> for Summary {
    fn from(m: &ClassMetrics) -> Self {
        Summary {
            iou_mean: finite(m.iou_mean),
            iou_acc_25_50_75: m.iou_acc.map(finite),
            AUC_IoU25: finite(m.iou_auc[0]),
            AUC_IoU50: finite(m.iou_auc[1]),
            AUC_IoU75: finite(m.iou_auc[2]),
            deg_mean: finite(m.deg_mean),
            sht_mean: finite(m.sht_mean),
            pose_acc_5d2cm_5d5cm_10d2cm_10d5cm: m.pose_acc.map(finite),
            VUS_5d2cm: finite(m.vus[0]),
            VUS_5d5cm: finite(m.vus[1]),
            VUS_10d2cm: finite(m.vus[2]),
            VUS_10d5cm: finite(m.vus[3]),
            deg_auc_0_5: finite(m.deg_auc),
            sht_auc_0_10cm: finite(m.sht_auc),
            iou_ap_25_50_75: m.iou_ap.map(|a| a.map(finite)),
            pose_ap_5d2cm_5d5cm_10d2cm_10d5cm: m.pose_ap.map(|a| a.map(finite)),
        }
    }
}

/// Groups the records by class, computes every class's numbers, and averages them over classes.
pub fn aggregate<K: Ord + Clone>(
    records: &[InstanceRecord<K>],
    options: &AggregateOptions<K>,
) -> Aggregate<K> {
    let mut groups: BTreeMap<K, Vec<&InstanceRecord<K>>> = BTreeMap::new();
    for r in records {
        if r.errors.is_none() && options.missing == MissingPolicy::Drop {
            continue;
        }
        groups.entry(r.class.clone()).or_default().push(r);
    }
    let grids = Grids::new();
    let per_class: BTreeMap<K, ClassMetrics> = groups
        .into_iter()
        .map(|(k, rs)| {
            let n_gt = options.gt_counts.as_ref().and_then(|c| c.get(&k).copied());
            let m = class_metrics(&rs, n_gt, &grids);
            (k, m)
        })
        .collect();
    let class_means = mean_over_classes(per_class.values());
    Aggregate { class_means, per_class }
}

/// The thresholds of every curve, built once.
struct Grids {
    iou_auc: [Vec<f64>; 3],
    vus: [(Vec<f64>, Vec<f64>); 4],
    deg_auc: Vec<f64>,
    cm_auc: Vec<f64>,
}

impl Grids {
    fn new() -> Self {
        Grids {
            iou_auc: IOU_AUC_RANGES.map(|r| r.midpoints()),
            vus: VUS_RANGES_DEG_CM.map(|(d, c)| (d.midpoints(), c.midpoints())),
            deg_auc: DEG_AUC_RANGE.midpoints(),
            cm_auc: CM_AUC_RANGE.midpoints(),
        }
    }
}

/// Every headline number of a class is a sum over its instances divided by a count: the curves and
/// VUS are means of per-instance pass counts (separable thresholds), the IoU mean a mean, Deg and Sht
/// means over the present instances. [`Additive::of`] gives one instance's terms, so that numbers of
/// resampled data (the bootstrap) can be summed per cluster instead of re-sorted; the order is
/// `crate::bootstrap::HEADLINE`'s. A class's value is `Σ terms / n` for the first ten and
/// `Σ terms / n_present` for `deg_mean` and `sht_mean`.
pub(crate) struct Additive {
    grids: Grids,
}

impl Additive {
    pub(crate) fn new() -> Self {
        Additive { grids: Grids::new() }
    }

    /// One instance's terms; `None` (missing) contributes zero passes, IoU 0 and no error.
    pub(crate) fn of(&self, e: Option<&PoseErrors>) -> [f64; 12] {
        let g = &self.grids;
        let Some(e) = e else { return [0.0; 12] };
        let above = |grid: &[f64], x: f64| grid.partition_point(|&t| t < x) as f64; // #{t: x > t}
        let below = |grid: &[f64], x: f64| (grid.len() - grid.partition_point(|&t| t <= x)) as f64; // #{t: x < t}
        let mut out = [0.0; 12];
        for k in 0..3 {
            out[k] = IOU_AUC_RANGES[k].weight() * above(&g.iou_auc[k], e.iou);
        }
        for k in 0..4 {
            let (xs, ys) = &g.vus[k];
            let (rx, ry) = &VUS_RANGES_DEG_CM[k];
            out[3 + k] = rx.weight() * ry.weight() * below(xs, e.rot_err_deg) * below(ys, e.trans_err_cm);
        }
        out[7] = e.iou;
        out[8] = DEG_AUC_RANGE.weight() * below(&g.deg_auc, e.rot_err_deg);
        out[9] = CM_AUC_RANGE.weight() * below(&g.cm_auc, e.trans_err_cm);
        out[10] = e.rot_err_deg;
        out[11] = e.trans_err_cm;
        out
    }
}

/// Count of sorted values `> t`.
fn count_greater(sorted: &[f64], t: f64) -> usize {
    sorted.len() - sorted.partition_point(|&v| v <= t)
}

/// Count of sorted values `< t`.
fn count_less(sorted: &[f64], t: f64) -> usize {
    sorted.partition_point(|&v| v < t)
}

/// `Σ_k mean(pass_k) · step/(stop − start)` given the pass count at each threshold.
fn curve_auc(thresholds: &[f64], range: &Range, n: usize, count: impl Fn(f64) -> usize) -> f64 {
    let w = range.weight();
    thresholds.iter().map(|&t| count(t) as f64 / n as f64 * w).sum()
}

/// VUS over a deg × cm grid: `Σᵢ Σⱼ mean(deg < xᵢ and cm < yⱼ) · wᵢ·wⱼ`. The pass indicator of an
/// instance is separable (`[deg < xᵢ]·[cm < yⱼ]`) and the weights are uniform, so the double sum is
/// `w / n · Σ_instances #{i: xᵢ > deg} · #{j: yⱼ > cm}`: exact integer counts, O(n log grid) instead of
/// a pass over the whole grid per class.
fn vus(degs: &[f64], cms: &[f64], grid: &(Vec<f64>, Vec<f64>), ranges: &(Range, Range)) -> f64 {
    let (xs, ys) = grid;
    let (nx, ny) = (xs.len(), ys.len());
    let n = degs.len();
    let mut passes: u64 = 0;
    for (&d, &c) in degs.iter().zip(cms) {
        let i0 = xs.partition_point(|&x| x <= d);
        let j0 = ys.partition_point(|&y| y <= c);
        passes += ((nx - i0) * (ny - j0)) as u64;
    }
    let w = ranges.0.weight() * ranges.1.weight();
    passes as f64 / n as f64 * w
}

fn mean(xs: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = xs.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { f64::NAN } else { sum / n as f64 }
}

fn class_metrics<K>(records: &[&InstanceRecord<K>], n_gt: Option<usize>, grids: &Grids) -> ClassMetrics {
    let n = records.len();
    let present: Vec<PoseErrors> = records.iter().filter_map(|r| r.errors).collect();
    let n_missing = n - present.len();
    // Missing instances never pass: IoU 0 (every IoU test is strict >), errors +∞.
    let fill = |f: fn(&PoseErrors) -> f64, missing: f64| -> Vec<f64> {
        let mut v: Vec<f64> = records.iter().map(|r| r.errors.as_ref().map_or(missing, f)).collect();
        v.sort_unstable_by(f64::total_cmp);
        v
    };
    let ious = fill(|e| e.iou, 0.0);
    let degs_sorted = fill(|e| e.rot_err_deg, f64::INFINITY);
    let cms_sorted = fill(|e| e.trans_err_cm, f64::INFINITY);
    let degs: Vec<f64> = records.iter().map(|r| r.errors.map_or(f64::INFINITY, |e| e.rot_err_deg)).collect();
    let cms: Vec<f64> = records.iter().map(|r| r.errors.map_or(f64::INFINITY, |e| e.trans_err_cm)).collect();
    let frac = |c: usize| c as f64 / n as f64;

    let iou_acc = IOU_THRESHOLDS.map(|t| frac(count_greater(&ious, t)));
    let mut iou_auc = [0.0; 3];
    for (k, r) in IOU_AUC_RANGES.iter().enumerate() {
        iou_auc[k] = curve_auc(&grids.iou_auc[k], r, n, |t| count_greater(&ious, t));
    }
    let pose_acc = POSE_THRESHOLDS_DEG_CM
        .map(|(d, c)| frac(degs.iter().zip(&cms).filter(|&(&x, &y)| x < d && y < c).count()));
    let mut vus_values = [0.0; 4];
    for (k, ranges) in VUS_RANGES_DEG_CM.iter().enumerate() {
        vus_values[k] = vus(&degs, &cms, &grids.vus[k], ranges);
    }
    let deg_auc = curve_auc(&grids.deg_auc, &DEG_AUC_RANGE, n, |t| count_less(&degs_sorted, t));
    let sht_auc = curve_auc(&grids.cm_auc, &CM_AUC_RANGE, n, |t| count_less(&cms_sorted, t));

    let scores: Option<Vec<(f64, PoseErrors)>> =
        records.iter().filter_map(|r| r.errors.map(|e| r.detect_score.map(|s| (s, e)))).collect();
    let (iou_ap, pose_ap) = match scores {
        Some(scored) if !scored.is_empty() || n_gt.is_some() => {
            let n_gt = n_gt.unwrap_or(n);
            let iou_ap = IOU_THRESHOLDS.map(|t| average_precision(&scored, n_gt, |e| e.iou >= t));
            let pose_ap = POSE_THRESHOLDS_DEG_CM.map(|(d, c)| {
                average_precision(&scored, n_gt, |e| e.rot_err_deg <= d && e.trans_err_cm <= c)
            });
            (Some(iou_ap), Some(pose_ap))
        }
        _ => (None, None),
    };

    ClassMetrics {
        n_instances: n,
        n_missing,
        iou_mean: ious.iter().sum::<f64>() / n as f64,
        iou_acc,
        iou_auc,
        deg_mean: mean(present.iter().map(|e| e.rot_err_deg)),
        sht_mean: mean(present.iter().map(|e| e.trans_err_cm)),
        pose_acc,
        vus: vus_values,
        deg_auc,
        sht_auc,
        iou_ap,
        pose_ap,
    }
}

/// cutoop `compute_average_precision` (spec §4.5): predictions sorted by score, descending (ties
/// keep input order); `p_i = TP_i/i`, `r_i = float32(TP_i)/N_gt` in float32 as the reference; no
/// precision envelope; `AP = Σ_{r changes} (r_i − r_{i−1})·p_i`. No predictions gives NaN as the
/// reference, unless the class has ground truth, which makes AP 0.
pub fn average_precision(
    scored: &[(f64, PoseErrors)],
    n_gt: usize,
    is_true_positive: impl Fn(&PoseErrors) -> bool,
) -> f64 {
    if n_gt == 0 {
        return f64::NAN;
    }
    let mut order: Vec<usize> = (0..scored.len()).collect();
    order.sort_by(|&a, &b| scored[b].0.total_cmp(&scored[a].0));
    let mut tp = 0usize;
    let mut prev_recall = 0f32;
    let mut ap = 0.0;
    for (i, &k) in order.iter().enumerate() {
        if is_true_positive(&scored[k].1) {
            tp += 1;
        }
        let recall = tp as f32 / n_gt as f32;
        if recall != prev_recall {
            let precision = tp as f64 / (i + 1) as f64;
            ap += (f64::from(recall) - f64::from(prev_recall)) * precision;
            prev_recall = recall;
        }
    }
    ap
}

/// The unweighted mean over classes; a class whose value is undefined (NaN) is left out of that
/// mean only.
fn mean_over_classes<'a>(classes: impl Iterator<Item = &'a ClassMetrics> + Clone) -> ClassMetrics {
    let m = |f: &dyn Fn(&ClassMetrics) -> f64| mean(classes.clone().map(f).filter(|x| !x.is_nan()));
    let opt3 = |f: &dyn Fn(&ClassMetrics) -> Option<[f64; 3]>| -> Option<[f64; 3]> {
        let all: Option<Vec<[f64; 3]>> = classes.clone().map(f).collect();
        all.filter(|v| !v.is_empty())
            .map(|v| [0, 1, 2].map(|k| mean(v.iter().map(|a| a[k]).filter(|x| !x.is_nan()))))
    };
    let opt4 = |f: &dyn Fn(&ClassMetrics) -> Option<[f64; 4]>| -> Option<[f64; 4]> {
        let all: Option<Vec<[f64; 4]>> = classes.clone().map(f).collect();
        all.filter(|v| !v.is_empty())
            .map(|v| [0, 1, 2, 3].map(|k| mean(v.iter().map(|a| a[k]).filter(|x| !x.is_nan()))))
    };
    ClassMetrics {
        n_instances: classes.clone().map(|c| c.n_instances).sum(),
        n_missing: classes.clone().map(|c| c.n_missing).sum(),
        iou_mean: m(&|c| c.iou_mean),
        iou_acc: [0, 1, 2].map(|k| m(&|c| c.iou_acc[k])),
        iou_auc: [0, 1, 2].map(|k| m(&|c| c.iou_auc[k])),
        deg_mean: m(&|c| c.deg_mean),
        sht_mean: m(&|c| c.sht_mean),
        pose_acc: [0, 1, 2, 3].map(|k| m(&|c| c.pose_acc[k])),
        vus: [0, 1, 2, 3].map(|k| m(&|c| c.vus[k])),
        deg_auc: m(&|c| c.deg_auc),
        sht_auc: m(&|c| c.sht_auc),
        iou_ap: opt3(&|c| c.iou_ap),
        pose_ap: opt4(&|c| c.pose_ap),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(class: u32, e: Option<(f64, f64, f64)>) -> InstanceRecord<u32> {
        InstanceRecord {
            class,
            errors: e.map(|(d, c, i)| PoseErrors { rot_err_deg: d, trans_err_cm: c, iou: i }),
            detect_score: None,
        }
    }

    #[test]
    fn macro_mean_is_over_classes_not_instances() {
        let records = vec![
            rec(0, Some((1.0, 1.0, 0.9))),
            rec(0, Some((3.0, 1.0, 0.9))),
            rec(1, Some((10.0, 1.0, 0.9))),
        ];
        let a = aggregate(&records, &AggregateOptions::default());
        assert_eq!(a.per_class[&0].deg_mean, 2.0);
        assert_eq!(a.class_means.deg_mean, 6.0);
    }

    #[test]
    fn missing_fails_by_default_and_drops_on_request() {
        let records = vec![rec(0, Some((1.0, 1.0, 0.9))), rec(0, None)];
        let fail = aggregate(&records, &AggregateOptions::default());
        assert_eq!(fail.class_means.n_missing, 1);
        assert_eq!(fail.class_means.iou_acc[0], 0.5);
        assert_eq!(fail.class_means.pose_acc[0], 0.5);
        assert_eq!(fail.class_means.deg_mean, 1.0);
        assert_eq!(fail.class_means.iou_mean, 0.45);
        let drop =
            aggregate(&records, &AggregateOptions { missing: MissingPolicy::Drop, ..Default::default() });
        assert_eq!(drop.class_means.iou_acc[0], 1.0);
        assert_eq!(drop.class_means.n_instances, 1);
    }

    #[test]
    fn vus_matches_the_direct_double_loop() {
        let records: Vec<_> = (0..200)
            .map(|i| {
                let x = i as f64;
                rec(0, Some(((x * 0.37) % 12.0, (x * 0.113) % 6.0, 0.5)))
            })
            .collect();
        let a = aggregate(&records, &AggregateOptions::default());
        for (k, (dr, cr)) in VUS_RANGES_DEG_CM.iter().enumerate() {
            let mut direct = 0.0;
            for x in dr.midpoints() {
                for y in cr.midpoints() {
                    let pass = records.iter().filter(|r| {
                        let e = r.errors.unwrap();
                        e.rot_err_deg < x && e.trans_err_cm < y
                    });
                    direct += pass.count() as f64 / 200.0 * dr.weight() * cr.weight();
                }
            }
            assert!((a.class_means.vus[k] - direct).abs() < 1e-12, "VUS {k}");
        }
    }
}
