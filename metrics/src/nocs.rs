//! NOCS-style 3D-IoU and degree/cm mAP (`NOCS_CVPR2019/utils.py`, spec §7), reproduced with its
//! quirks, each named:
//!
//! - [`NocsIou::OriginalAxis0`]: the original `compute_3d_iou_new`, whose min/max are taken per
//!   *corner* over its x, y, z (`axis=0`, NOCS issue #47), so it is not a box IoU at all. This is what
//!   published NOCS-protocol numbers use.
//! - [`NocsIou::Axis1`]: the one-token fix (`axis=1`): the IoU of the camera-frame axis-aligned boxes
//!   of the transformed corners. Still not an oriented IoU; for that, use [`crate::box_iou`].
//!
//! Also as the original: symmetric classes (bottle, bowl, can; mug without a visible handle) take the
//! best of 20 y-rotations for IoU and the y-axis angle for rotation; rotation angles are not clipped
//! (arccos above 1 is NaN, and a NaN error passes every threshold); IoUs are stored as float32;
//! recall is float32; AP uses the VOC precision envelope.

use nalgebra::{Matrix3, Matrix4, Vector3};
use std::f64::consts::PI;

/// Which NOCS IoU.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NocsIou {
    /// The original per-corner min/max (`axis=0`).
    OriginalAxis0,
    /// The axis-corrected variant (`axis=1`); not original code.
    Axis1,
}

/// One image's detections and ground truth (the NOCS per-image result dict).
#[derive(Clone, Debug, PartialEq)]
pub struct NocsImage {
    /// GT class ids (indices into the synset names; 0 is BG).
    pub gt_class_ids: Vec<usize>,
    /// GT `camera_from_object` 4×4 (may hold a uniform scale; last row exactly [0,0,0,1]).
    pub gt_rts: Vec<Matrix4<f64>>,
    /// GT box side lengths.
    pub gt_scales: Vec<Vector3<f64>>,
    /// 1 when the mug handle is visible (only read for `mug`).
    pub gt_handle_visibility: Vec<i64>,
    /// Predicted class ids.
    pub pred_class_ids: Vec<usize>,
    /// Predicted 4×4.
    pub pred_rts: Vec<Matrix4<f64>>,
    /// Predicted box side lengths.
    pub pred_scales: Vec<Vector3<f64>>,
    /// Detection scores.
    pub pred_scores: Vec<f64>,
}

/// The arguments of `compute_degree_cm_mAP`.
#[derive(Clone, Debug, PartialEq)]
pub struct NocsConfig {
    /// Class names, index 0 being the background.
    pub synset_names: Vec<String>,
    /// Degree thresholds, without the 360 the code appends.
    pub degree_thresholds: Vec<f64>,
    /// Shift thresholds in cm, without the 100 the code appends.
    pub shift_thresholds_cm: Vec<f64>,
    /// IoU thresholds (`np.linspace(0, 1, 101)` by default).
    pub iou_thresholds: Vec<f64>,
    /// The IoU threshold whose matches go on to pose matching.
    pub iou_pose_threshold: f64,
    /// Only preds and GTs matched at `iou_pose_threshold` are pose-matched.
    pub use_matches_for_pose: bool,
    /// Which IoU.
    pub iou: NocsIou,
}

impl Default for NocsConfig {
    /// The call of the reference vectors: degrees [5, 10, 15], shifts [2, 5, 10, 15] cm, 101 IoU
    /// thresholds, pose matching on the IoU-0.1 matches, the original IoU.
    fn default() -> Self {
        NocsConfig {
            synset_names: ["BG", "bottle", "bowl", "camera", "can", "laptop", "mug"]
                .map(String::from)
                .to_vec(),
            degree_thresholds: vec![5.0, 10.0, 15.0],
            shift_thresholds_cm: vec![2.0, 5.0, 10.0, 15.0],
            iou_thresholds: linspace_0_1_101(),
            iou_pose_threshold: 0.1,
            use_matches_for_pose: true,
            iou: NocsIou::OriginalAxis0,
        }
    }
}

/// `np.linspace(0, 1, 101)`: `i·0.01`, the last set to exactly 1.
pub fn linspace_0_1_101() -> Vec<f64> {
    let step = 1.0 / 100.0;
    let mut v: Vec<f64> = (0..101).map(|i| i as f64 * step).collect();
    v[100] = 1.0;
    v
}

/// What `compute_degree_cm_mAP` returns.
#[derive(Clone, Debug, PartialEq)]
pub struct NocsResult {
    /// The degree list used, 360 appended.
    pub degree_thresholds: Vec<f64>,
    /// The shift list used, 100 appended.
    pub shift_thresholds_cm: Vec<f64>,
    /// The IoU list used.
    pub iou_thresholds: Vec<f64>,
    /// `[class row][iou index]`: row 0 BG (0), rows 1..C−1 the classes, last row their mean.
    pub iou_3d_aps: Vec<Vec<f64>>,
    /// `[class row][degree index][shift index]`, rows as above.
    pub pose_aps: Vec<Vec<Vec<f64>>>,
}

impl NocsResult {
    /// mAP at an IoU threshold (the mean row), if it is in the list.
    pub fn map_iou(&self, threshold: f64) -> Option<f64> {
        let k = self.iou_thresholds.iter().position(|&t| (t - threshold).abs() < 1e-12)?;
        self.iou_3d_aps.last().map(|row| row[k])
    }

    /// mAP at a (degree, shift) pair, if both are in the lists.
    pub fn map_pose(&self, degree: f64, shift_cm: f64) -> Option<f64> {
        let d = self.degree_thresholds.iter().position(|&t| t == degree)?;
        let s = self.shift_thresholds_cm.iter().position(|&t| t == shift_cm)?;
        self.pose_aps.last().map(|rows| rows[d][s])
    }
}

fn is_y_symmetric(class: &str, handle_visibility: i64) -> bool {
    matches!(class, "bottle" | "bowl" | "can") || (class == "mug" && handle_visibility == 0)
}

fn transform(rt: &Matrix4<f64>, p: &Vector3<f64>) -> Vector3<f64> {
    let h = rt * p.push(1.0);
    h.xyz() / h.w
}

/// The 8 corners of `get_3d_bbox(scale)`, in the original order.
fn corners(scale: &Vector3<f64>) -> [Vector3<f64>; 8] {
    let (x, y, z) = (scale.x / 2.0, scale.y / 2.0, scale.z / 2.0);
    [
        Vector3::new(x, y, z),
        Vector3::new(x, y, -z),
        Vector3::new(-x, y, z),
        Vector3::new(-x, y, -z),
        Vector3::new(x, -y, z),
        Vector3::new(x, -y, -z),
        Vector3::new(-x, -y, z),
        Vector3::new(-x, -y, -z),
    ]
}

/// `asymmetric_3d_iou` of the original (`axis=0`) or the variant (`axis=1`).
fn asymmetric_iou(
    rt1: &Matrix4<f64>,
    rt2: &Matrix4<f64>,
    s1: &Vector3<f64>,
    s2: &Vector3<f64>,
    variant: NocsIou,
) -> f64 {
    let b1 = corners(s1).map(|c| transform(rt1, &c));
    let b2 = corners(s2).map(|c| transform(rt2, &c));
    // max/min "over axis 0" of the 3×8 array: per corner over x, y, z (8-vectors); over axis 1:
    // per coordinate over the corners (3-vectors).
    let extent = |b: &[Vector3<f64>; 8]| -> (Vec<f64>, Vec<f64>) {
        match variant {
            NocsIou::OriginalAxis0 => {
                (b.iter().map(|c| c.max()).collect(), b.iter().map(|c| c.min()).collect())
            }
            NocsIou::Axis1 => {
                let hi = (0..3).map(|k| b.iter().map(|c| c[k]).fold(f64::NEG_INFINITY, f64::max)).collect();
                let lo = (0..3).map(|k| b.iter().map(|c| c[k]).fold(f64::INFINITY, f64::min)).collect();
                (hi, lo)
            }
        }
    };
    let (max1, min1) = extent(&b1);
    let (max2, min2) = extent(&b2);
    let diff: Vec<f64> = (0..max1.len()).map(|k| max1[k].min(max2[k]) - min1[k].max(min2[k])).collect();
    let intersection =
        if diff.iter().copied().fold(f64::INFINITY, f64::min) < 0.0 { 0.0 } else { diff.iter().product() };
    let vol = |hi: &[f64], lo: &[f64]| hi.iter().zip(lo).map(|(h, l)| h - l).product::<f64>();
    let union = vol(&max1, &min1) + vol(&max2, &min2) - intersection;
    intersection / union
}

fn y_rotation(theta: f64) -> Matrix4<f64> {
    let (s, c) = theta.sin_cos();
    Matrix4::new(c, 0.0, s, 0.0, 0.0, 1.0, 0.0, 0.0, -s, 0.0, c, 0.0, 0.0, 0.0, 0.0, 1.0)
}

/// `compute_3d_iou_new(RT_pred, RT_gt, s_pred, s_gt, handle_visibility, name_pred, name_gt)`.
#[allow(clippy::too_many_arguments)]
pub fn iou_3d(
    rt_pred: &Matrix4<f64>,
    rt_gt: &Matrix4<f64>,
    s_pred: &Vector3<f64>,
    s_gt: &Vector3<f64>,
    handle_visibility: i64,
    name_pred: &str,
    name_gt: &str,
    variant: NocsIou,
) -> f64 {
    if name_pred == name_gt && is_y_symmetric(name_pred, handle_visibility) {
        let n = 20;
        let mut best = 0.0f64;
        for i in 0..n {
            let rotated = rt_pred * y_rotation(2.0 * PI * i as f64 / n as f64);
            best = best.max(asymmetric_iou(&rotated, rt_gt, s_pred, s_gt, variant));
        }
        best
    } else {
        asymmetric_iou(rt_pred, rt_gt, s_pred, s_gt, variant)
    }
}

/// `compute_RT_degree_cm_symmetry(RT_pred, RT_gt, gt_class, handle_visibility)`: `[deg, cm]`, no clip.
pub fn degree_cm(
    rt_pred: &Matrix4<f64>,
    rt_gt: &Matrix4<f64>,
    gt_class: &str,
    handle_visibility: i64,
) -> [f64; 2] {
    let unscaled = |rt: &Matrix4<f64>| -> Matrix3<f64> {
        let r: Matrix3<f64> = rt.fixed_view::<3, 3>(0, 0).into_owned();
        r / r.determinant().cbrt()
    };
    let (r1, r2) = (unscaled(rt_pred), unscaled(rt_gt));
    let t1 = rt_pred.fixed_view::<3, 1>(0, 3).into_owned();
    let t2 = rt_gt.fixed_view::<3, 1>(0, 3).into_owned();
    let theta = if is_y_symmetric(gt_class, handle_visibility) {
        let y = Vector3::y();
        let (y1, y2) = (r1 * y, r2 * y);
        (y1.dot(&y2) / (y1.norm() * y2.norm())).acos()
    } else if matches!(gt_class, "phone" | "eggbox" | "glue") {
        let flip = Matrix3::from_diagonal(&Vector3::new(-1.0, 1.0, -1.0));
        let a = (((r1 * r2.transpose()).trace() - 1.0) / 2.0).acos();
        let b = (((r1 * flip * r2.transpose()).trace() - 1.0) / 2.0).acos();
        // Python's min(a, b) returns a when the comparison b < a is false (NaN included).
        if b < a { b } else { a }
    } else {
        (((r1 * r2.transpose()).trace() - 1.0) / 2.0).acos()
    };
    [theta * (180.0 / PI), (t1 - t2).norm() * 100.0]
}

fn descending_order(scores: &[f64]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..scores.len()).collect();
    order.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]));
    order
}

/// `compute_ap_from_matches_scores`: VOC-style AP with the precision envelope, float32 recall.
pub fn ap_from_matches(pred_matched: &[bool], pred_scores: &[f64], n_gt: usize) -> f64 {
    let order = descending_order(pred_scores);
    let n = order.len();
    let mut precisions = Vec::with_capacity(n + 2);
    let mut recalls = Vec::with_capacity(n + 2);
    precisions.push(0.0);
    recalls.push(0.0);
    let mut tp = 0usize;
    for (i, &k) in order.iter().enumerate() {
        tp += usize::from(pred_matched[k]);
        precisions.push(tp as f64 / (i + 1) as f64);
        recalls.push(f64::from(tp as f32 / n_gt as f32));
    }
    precisions.push(0.0);
    recalls.push(1.0);
    for i in (0..precisions.len() - 1).rev() {
        precisions[i] = precisions[i].max(precisions[i + 1]);
    }
    let mut ap = 0.0;
    for i in 1..recalls.len() {
        if recalls[i - 1] != recalls[i] {
            ap += (recalls[i] - recalls[i - 1]) * precisions[i];
        }
    }
    ap
}

/// Per image and class: the IoU matches at every threshold (`compute_3d_matches`). Returns, for
/// predictions in descending score order, `pred_match[τ][i]` (GT index or none) and
/// `gt_match[τ][j]`, and the order.
#[allow(clippy::type_complexity)]
fn iou_matches(
    overlaps_f32: &[Vec<f32>],
    pred_order: &[usize],
    n_gt: usize,
    thresholds: &[f64],
) -> (Vec<Vec<Option<usize>>>, Vec<Vec<Option<usize>>>) {
    let n_pred = pred_order.len();
    let mut pred_match = vec![vec![None; n_pred]; thresholds.len()];
    let mut gt_match = vec![vec![None; n_gt]; thresholds.len()];
    for (s, &thres) in thresholds.iter().enumerate() {
        for (i, &p) in pred_order.iter().enumerate() {
            let row = &overlaps_f32[p];
            // np.argsort(row)[::-1]: descending; ties in reverse index order.
            let mut gts: Vec<usize> = (0..n_gt).collect();
            gts.sort_by(|&a, &b| row[b].total_cmp(&row[a]).then(b.cmp(&a)));
            for j in gts {
                if gt_match[s][j].is_some() {
                    continue;
                }
                let iou = f64::from(row[j]);
                if iou < thres {
                    break;
                }
                if iou > thres {
                    gt_match[s][j] = Some(i);
                    pred_match[s][i] = Some(j);
                    break;
                }
            }
        }
    }
    (pred_match, gt_match)
}

/// Pooled `(matched, score)` of one class's predictions at one threshold.
type Entries = Vec<(bool, f64)>;

/// `compute_degree_cm_mAP` over images.
pub fn degree_cm_map(images: &[NocsImage], config: &NocsConfig) -> NocsResult {
    let names = &config.synset_names;
    let n_classes = names.len();
    let mut degrees = config.degree_thresholds.clone();
    degrees.push(360.0);
    let mut shifts = config.shift_thresholds_cm.clone();
    shifts.push(100.0);
    let ious = &config.iou_thresholds;
    let pose_index = ious
        .iter()
        .position(|&t| t == config.iou_pose_threshold)
        .or_else(|| ious.iter().position(|&t| (t - config.iou_pose_threshold).abs() < 1e-12));

    // Pooled per class: (matched, score) per prediction and GT count, per threshold.
    let mut iou_preds: Vec<Vec<Entries>> = vec![vec![Vec::new(); ious.len()]; n_classes];
    let mut iou_gts: Vec<usize> = vec![0; n_classes];
    let mut pose_preds: Vec<Vec<Vec<Entries>>> =
        vec![vec![vec![Vec::new(); shifts.len()]; degrees.len()]; n_classes];
    let mut pose_gts: Vec<usize> = vec![0; n_classes];

    for image in images {
        if image.gt_class_ids.is_empty() && image.pred_class_ids.is_empty() {
            continue;
        }
        for cls in 1..n_classes {
            let gts: Vec<usize> =
                (0..image.gt_class_ids.len()).filter(|&j| image.gt_class_ids[j] == cls).collect();
            let preds: Vec<usize> =
                (0..image.pred_class_ids.len()).filter(|&i| image.pred_class_ids[i] == cls).collect();
            let hv = |j: usize| if names[cls] == "mug" { image.gt_handle_visibility[j] } else { 1 };
            let overlaps: Vec<Vec<f32>> = preds
                .iter()
                .map(|&i| {
                    gts.iter()
                        .map(|&j| {
                            iou_3d(
                                &image.pred_rts[i],
                                &image.gt_rts[j],
                                &image.pred_scales[i],
                                &image.gt_scales[j],
                                hv(j),
                                &names[cls],
                                &names[cls],
                                config.iou,
                            ) as f32
                        })
                        .collect()
                })
                .collect();
            let scores: Vec<f64> = preds.iter().map(|&i| image.pred_scores[i]).collect();
            let order = descending_order(&scores);
            let (pred_match, gt_match) = iou_matches(&overlaps, &order, gts.len(), ious);
            for s in 0..ious.len() {
                for (i, &p) in order.iter().enumerate() {
                    iou_preds[cls][s].push((pred_match[s][i].is_some(), scores[p]));
                }
            }
            iou_gts[cls] += gts.len();

            // Pose matching, in score order, optionally on the IoU matches only.
            let (pose_preds_idx, pose_gts_idx): (Vec<usize>, Vec<usize>) =
                match (config.use_matches_for_pose, pose_index) {
                    (true, Some(k)) => (
                        (0..order.len())
                            .filter(|&i| pred_match[k][i].is_some())
                            .map(|i| preds[order[i]])
                            .collect(),
                        (0..gts.len()).filter(|&j| gt_match[k][j].is_some()).map(|j| gts[j]).collect(),
                    ),
                    _ => (order.iter().map(|&i| preds[i]).collect(), gts.clone()),
                };
            let rt_overlaps: Vec<Vec<[f64; 2]>> = pose_preds_idx
                .iter()
                .map(|&i| {
                    pose_gts_idx
                        .iter()
                        .map(|&j| degree_cm(&image.pred_rts[i], &image.gt_rts[j], &names[cls], hv(j)))
                        .collect()
                })
                .collect();
            for (d, &deg_t) in degrees.iter().enumerate() {
                for (s, &shift_t) in shifts.iter().enumerate() {
                    let mut gt_taken = vec![false; pose_gts_idx.len()];
                    for (i, &p) in pose_preds_idx.iter().enumerate() {
                        let row = &rt_overlaps[i];
                        let mut js: Vec<usize> = (0..pose_gts_idx.len()).collect();
                        js.sort_by(|&a, &b| (row[a][0] + row[a][1]).total_cmp(&(row[b][0] + row[b][1])));
                        let mut matched = false;
                        for j in js {
                            if gt_taken[j] {
                                continue;
                            }
                            if row[j][0] > deg_t || row[j][1] > shift_t {
                                continue;
                            }
                            gt_taken[j] = true;
                            matched = true;
                            break;
                        }
                        pose_preds[cls][d][s].push((matched, image.pred_scores[p]));
                    }
                }
            }
            pose_gts[cls] += pose_gts_idx.len();
        }
    }

    let ap = |entries: &[(bool, f64)], n_gt: usize| {
        let matched: Vec<bool> = entries.iter().map(|e| e.0).collect();
        let scores: Vec<f64> = entries.iter().map(|e| e.1).collect();
        ap_from_matches(&matched, &scores, n_gt)
    };
    let mut iou_3d_aps = vec![vec![0.0; ious.len()]; n_classes + 1];
    let mut pose_aps = vec![vec![vec![0.0; shifts.len()]; degrees.len()]; n_classes + 1];
    for cls in 1..n_classes {
        for s in 0..ious.len() {
            iou_3d_aps[cls][s] = ap(&iou_preds[cls][s], iou_gts[cls]);
        }
        for d in 0..degrees.len() {
            for s in 0..shifts.len() {
                pose_aps[cls][d][s] = ap(&pose_preds[cls][d][s], pose_gts[cls]);
            }
        }
    }
    let real = (n_classes - 1) as f64;
    let mean_iou_row: Vec<f64> =
        (0..ious.len()).map(|s| (1..n_classes).map(|c| iou_3d_aps[c][s]).sum::<f64>() / real).collect();
    iou_3d_aps[n_classes] = mean_iou_row;
    let mean_pose_rows: Vec<Vec<f64>> = (0..degrees.len())
        .map(|d| {
            (0..shifts.len()).map(|s| (1..n_classes).map(|c| pose_aps[c][d][s]).sum::<f64>() / real).collect()
        })
        .collect();
    pose_aps[n_classes] = mean_pose_rows;
    NocsResult {
        degree_thresholds: degrees,
        shift_thresholds_cm: shifts,
        iou_thresholds: ious.clone(),
        iou_3d_aps,
        pose_aps,
    }
}
