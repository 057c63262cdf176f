//! Temporal stability of pose estimates over a sequence of frames: how far each estimated
//! frame-to-frame change departs from the true change, modulo the object's symmetry. No reference
//! toolkit measures this (cutoop, the BOP toolkit and GenPose++'s tracking evaluation score each
//! frame alone); the definitions are posebench's, stated here and in `docs/stability.md`.
//!
//! For consecutive frames `a`, `b` in which an object has an estimate, the estimates are taken to
//! the world frame through the known camera poses (`world_from_object = world_from_camera ·
//! camera_from_object`), and the estimate at `b` is carried back by the object's true motion
//! (`a_from_b = world_from_true_a · (world_from_true_b)⁻¹`, the identity for an object at rest):
//! - **rotation residual**: the symmetric angle between the two rotations
//!   ([`precise_rot_error_rad`]: the minimum over the symmetry group, in closed form for the
//!   continuous groups, 0 for `any`), degrees;
//! - **translation residual**: the distance between the two box centres, mm;
//! - **size residual**: `100 · |s_b − s_a| / |s_true|`, percent;
//! - a **flip**: a rotation residual above [`FLIP_DEG`].
//!
//! Per object: the RMS and the 95th percentile (type 7) of the residuals over its pairs, the size
//! residual's RMS, and the flip rate (flips over pairs, percent). A pair needs both frames: an
//! object missed in a frame breaks the chain there. Aggregated like the benchmark numbers: the mean
//! over each category's objects, then the unweighted mean over categories, with percentile
//! intervals from resampling scenes within domains ([`stability_intervals`]).

use crate::bootstrap::{BootstrapOptions, draw, quantile, strata_of};
use crate::symmetry::precise_rot_error_rad;
use nalgebra::Vector3;
use posebench_core::{Pose, SymmetryGroup};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A rotation residual above this is a flip, degrees.
pub const FLIP_DEG: f64 = 20.0;

/// The stability numbers, in the order of [`ObjectStability::values`].
pub const STABILITY_KEYS: [&str; 6] = [
    "rot_jitter_rms_deg",
    "rot_jitter_p95_deg",
    "trans_jitter_rms_mm",
    "trans_jitter_p95_mm",
    "size_jitter_rms_pct",
    "flip_rate_pct",
];

/// One frame's estimate of an object, in the world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameEstimate {
    /// `world_from_object` of the estimate.
    pub world_from_object: Pose,
    /// Estimated full box sides, m.
    pub size_m: Vector3<f64>,
}

/// The residual of one pair of consecutive frames.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairResidual {
    /// Symmetric rotation residual, degrees.
    pub rot_deg: f64,
    /// Centre residual, mm.
    pub trans_mm: f64,
    /// Size residual, percent of the true size's norm.
    pub size_pct: f64,
}

/// The residual between the estimated change from frame `a` to frame `b` and the true change
/// (`true_a`, `true_b`: the object's true `world_from_object` in each frame).
pub fn pair_residual(
    group: SymmetryGroup,
    (a, b): (&FrameEstimate, &FrameEstimate),
    (true_a, true_b): (&Pose, &Pose),
    true_size_m: &Vector3<f64>,
) -> PairResidual {
    // An object at rest (the same true pose in both frames) needs no carrying back.
    let b_back = if true_a == true_b {
        b.world_from_object
    } else {
        true_a.compose(&true_b.inverse()).compose(&b.world_from_object)
    };
    let rot = precise_rot_error_rad(group, a.world_from_object.rotation.matrix(), b_back.rotation.matrix());
    PairResidual {
        rot_deg: rot.to_degrees(),
        trans_mm: (b_back.translation_m - a.world_from_object.translation_m).norm() * 1e3,
        size_pct: 100.0 * (b.size_m - a.size_m).norm() / true_size_m.norm().max(1e-9),
    }
}

/// One object's stability over a sequence.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectStability {
    /// Pairs of consecutive frames with both estimates.
    pub pairs: usize,
    /// RMS rotation residual, degrees.
    pub rot_jitter_rms_deg: f64,
    /// 95th percentile of the rotation residual, degrees.
    pub rot_jitter_p95_deg: f64,
    /// RMS centre residual, mm.
    pub trans_jitter_rms_mm: f64,
    /// 95th percentile of the centre residual, mm.
    pub trans_jitter_p95_mm: f64,
    /// RMS size residual, percent.
    pub size_jitter_rms_pct: f64,
    /// Pairs whose rotation residual exceeds [`FLIP_DEG`], percent of the pairs.
    pub flip_rate_pct: f64,
}

impl ObjectStability {
    /// The numbers in [`STABILITY_KEYS`] order.
    pub fn values(&self) -> [f64; 6] {
        [
            self.rot_jitter_rms_deg,
            self.rot_jitter_p95_deg,
            self.trans_jitter_rms_mm,
            self.trans_jitter_p95_mm,
            self.size_jitter_rms_pct,
            self.flip_rate_pct,
        ]
    }
}

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    if n == 0 { f64::NAN } else { (s / n as f64).sqrt() }
}

fn p95(v: impl Iterator<Item = f64>) -> f64 {
    let mut v: Vec<f64> = v.collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    quantile(&v, 0.95)
}

/// An object's stability from its pair residuals (`None` without a pair).
pub fn object_stability(residuals: &[PairResidual]) -> Option<ObjectStability> {
    if residuals.is_empty() {
        return None;
    }
    let rot = || residuals.iter().map(|r| r.rot_deg);
    let trans = || residuals.iter().map(|r| r.trans_mm);
    let flips = residuals.iter().filter(|r| r.rot_deg > FLIP_DEG).count();
    Some(ObjectStability {
        pairs: residuals.len(),
        rot_jitter_rms_deg: rms(rot()),
        rot_jitter_p95_deg: p95(rot()),
        trans_jitter_rms_mm: rms(trans()),
        trans_jitter_p95_mm: p95(trans()),
        size_jitter_rms_pct: rms(residuals.iter().map(|r| r.size_pct)),
        flip_rate_pct: 100.0 * flips as f64 / residuals.len() as f64,
    })
}

/// The residuals of consecutive frames of one object: `frames[k]` is frame `k`'s estimate (`None`
/// where there is none) and `truth[k]` the object's true pose then.
pub fn sequence_residuals(
    group: SymmetryGroup,
    frames: &[Option<FrameEstimate>],
    truth: &[Pose],
    true_size_m: &Vector3<f64>,
) -> Vec<PairResidual> {
    frames
        .windows(2)
        .zip(truth.windows(2))
        .filter_map(|(f, t)| match (&f[0], &f[1]) {
            (Some(a), Some(b)) => Some(pair_residual(group, (a, b), (&t[0], &t[1]), true_size_m)),
            _ => None,
        })
        .collect()
}

/// One object's stability with its class and cluster (scene), for aggregation.
#[derive(Clone, Debug, PartialEq)]
pub struct StabilityRecord<K> {
    /// Class (category).
    pub class: K,
    /// Cluster index (dense from 0): the scene.
    pub cluster: usize,
    /// The object's numbers ([`ObjectStability::values`]).
    pub values: [f64; 6],
}

/// The macro means: per class the mean over its objects, then the unweighted mean over classes
/// (NaN when there is no record).
pub fn macro_stability<K: Ord + Clone>(records: &[StabilityRecord<K>]) -> [f64; 6] {
    macro_of(records.iter())
}

fn macro_of<'a, K: Ord + Clone + 'a>(records: impl Iterator<Item = &'a StabilityRecord<K>>) -> [f64; 6] {
    let mut by_class: BTreeMap<&K, ([f64; 6], usize)> = BTreeMap::new();
    for r in records {
        let e = by_class.entry(&r.class).or_insert(([0.0; 6], 0));
        for (s, v) in e.0.iter_mut().zip(r.values) {
            *s += v;
        }
        e.1 += 1;
    }
    let mut out = [0.0; 6];
    if by_class.is_empty() {
        return [f64::NAN; 6];
    }
    for (sums, n) in by_class.values() {
        for (o, s) in out.iter_mut().zip(sums) {
            *o += s / *n as f64;
        }
    }
    out.map(|x| x / by_class.len() as f64)
}

/// Percentile intervals of [`macro_stability`] under stratified cluster resampling
/// (`stratum[c]` is cluster `c`'s stratum, as in [`crate::bootstrap::bootstrap_intervals`]);
/// `None` where fewer than 90 % of resamples have a value.
pub fn stability_intervals<K: Ord + Clone>(
    records: &[StabilityRecord<K>],
    stratum: &[usize],
    b: &BootstrapOptions,
) -> [Option<[f64; 2]>; 6] {
    let mut by_cluster: Vec<Vec<&StabilityRecord<K>>> = vec![Vec::new(); stratum.len()];
    for r in records {
        if let Some(c) = by_cluster.get_mut(r.cluster) {
            c.push(r);
        }
    }
    let strata = strata_of(stratum);
    let mut samples: [Vec<f64>; 6] = Default::default();
    for i in 0..b.resamples {
        let picks = draw(&strata, b.seed, i).concat();
        let m = macro_of(picks.iter().flat_map(|&c| by_cluster[c].iter().copied()));
        for (s, x) in samples.iter_mut().zip(m) {
            s.push(x);
        }
    }
    percentile_intervals(samples, b)
}

/// Percentile intervals of each class's mean under the same resampling as [`stability_intervals`]
/// (clusters of the whole run drawn within strata; a class absent from a resample has no value
/// there), so that a class seen in few scenes gets the spread of the run's scenes, not of its own.
pub fn class_stability_intervals<K: Ord + Clone>(
    records: &[StabilityRecord<K>],
    stratum: &[usize],
    b: &BootstrapOptions,
) -> BTreeMap<K, [Option<[f64; 2]>; 6]> {
    let mut by_cluster: Vec<Vec<&StabilityRecord<K>>> = vec![Vec::new(); stratum.len()];
    for r in records {
        if let Some(c) = by_cluster.get_mut(r.cluster) {
            c.push(r);
        }
    }
    let classes: Vec<&K> = {
        let mut v: Vec<&K> = records.iter().map(|r| &r.class).collect();
        v.sort();
        v.dedup();
        v
    };
    let strata = strata_of(stratum);
    let mut samples: BTreeMap<&K, [Vec<f64>; 6]> = classes.iter().map(|k| (*k, Default::default())).collect();
    for i in 0..b.resamples {
        let picks = draw(&strata, b.seed, i).concat();
        let mut sums: BTreeMap<&K, ([f64; 6], usize)> = BTreeMap::new();
        for r in picks.iter().flat_map(|&c| by_cluster[c].iter()) {
            let e = sums.entry(&r.class).or_insert(([0.0; 6], 0));
            for (s, v) in e.0.iter_mut().zip(r.values) {
                *s += v;
            }
            e.1 += 1;
        }
        for (k, out) in samples.iter_mut() {
            let v = sums.get(k).map_or([f64::NAN; 6], |(s, n)| s.map(|x| x / *n as f64));
            for (o, x) in out.iter_mut().zip(v) {
                o.push(x);
            }
        }
    }
    samples.into_iter().map(|(k, v)| (k.clone(), percentile_intervals(v, b))).collect()
}

/// Percentile intervals of `new − base` of [`macro_stability`] under a paired bootstrap: both
/// runs' records name clusters of one numbering (`stratum[c]` cluster `c`'s stratum), and each
/// resample picks the same clusters for both.
pub fn paired_stability_differences<K: Ord + Clone>(
    base: &[StabilityRecord<K>],
    new: &[StabilityRecord<K>],
    stratum: &[usize],
    b: &BootstrapOptions,
) -> [Option<[f64; 2]>; 6] {
    let by_cluster = |records: &[StabilityRecord<K>]| {
        let mut out: Vec<Vec<usize>> = vec![Vec::new(); stratum.len()];
        for (i, r) in records.iter().enumerate() {
            if let Some(c) = out.get_mut(r.cluster) {
                c.push(i);
            }
        }
        out
    };
    let (cb, cn) = (by_cluster(base), by_cluster(new));
    let strata = strata_of(stratum);
    let mut samples: [Vec<f64>; 6] = Default::default();
    for i in 0..b.resamples {
        let picks = draw(&strata, b.seed, i).concat();
        let mb = macro_of(picks.iter().flat_map(|&c| cb[c].iter().map(|&k| &base[k])));
        let mn = macro_of(picks.iter().flat_map(|&c| cn[c].iter().map(|&k| &new[k])));
        for (s, (x, y)) in samples.iter_mut().zip(mb.into_iter().zip(mn)) {
            s.push(y - x);
        }
    }
    percentile_intervals(samples, b)
}

/// Percentile intervals of per-key samples (`None` where fewer than 90 % are finite).
fn percentile_intervals(samples: [Vec<f64>; 6], b: &BootstrapOptions) -> [Option<[f64; 2]>; 6] {
    samples.map(|mut v| {
        v.retain(|x| x.is_finite());
        if v.is_empty() || (v.len() as f64) < 0.9 * b.resamples as f64 {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let a = (1.0 - b.level) / 2.0;
        Some([quantile(&v, a), quantile(&v, 1.0 - a)])
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Unit};
    use posebench_core::Axis;
    use posebench_core::rng::Rng;

    fn est(r: Rotation3<f64>, t: Vector3<f64>, s: Vector3<f64>) -> FrameEstimate {
        FrameEstimate { world_from_object: Pose::new(r, t), size_m: s }
    }

    #[test]
    fn equal_estimates_have_no_residual() {
        let p = Pose::new(Rotation3::from_euler_angles(0.3, -0.2, 1.0), Vector3::new(0.1, 0.2, 0.3));
        let e = est(p.rotation, p.translation_m, Vector3::new(0.1, 0.2, 0.05));
        let r = pair_residual(SymmetryGroup::None, (&e, &e), (&p, &p), &e.size_m);
        assert_eq!((r.rot_deg, r.trans_mm, r.size_pct), (0.0, 0.0, 0.0));
    }

    #[test]
    fn a_symmetric_turn_is_no_flip_but_an_asymmetric_one_is() {
        let p = Pose::identity();
        let s = Vector3::new(0.07, 0.12, 0.07);
        let a = est(Rotation3::identity(), Vector3::zeros(), s);
        // Half a turn about y: nothing for a cylinder about y, 180° for an asymmetric object.
        let b = est(Rotation3::from_axis_angle(&Vector3::y_axis(), 3.0), Vector3::zeros(), s);
        let cyl = pair_residual(SymmetryGroup::Cylinder(Axis::Y), (&a, &b), (&p, &p), &s);
        let none = pair_residual(SymmetryGroup::None, (&a, &b), (&p, &p), &s);
        assert!(cyl.rot_deg < 1e-9, "{cyl:?}");
        assert!((none.rot_deg - 3f64.to_degrees()).abs() < 1e-9, "{none:?}");
        let st = object_stability(&[cyl, none]).unwrap();
        assert_eq!(st.flip_rate_pct, 50.0);
    }

    #[test]
    fn the_true_motion_is_taken_out() {
        // The object really turns 10° about z and moves 5 cm; the estimate follows exactly.
        let ta = Pose::new(Rotation3::from_euler_angles(0.1, 0.2, 0.3), Vector3::new(0.5, 0.0, 0.1));
        let motion =
            Pose::new(Rotation3::from_axis_angle(&Vector3::z_axis(), 0.1745), Vector3::new(0.05, 0.0, 0.0));
        let tb = motion.compose(&ta);
        let s = Vector3::new(0.1, 0.1, 0.2);
        let a = est(ta.rotation, ta.translation_m, s);
        let b = est(tb.rotation, tb.translation_m, s);
        let r = pair_residual(SymmetryGroup::None, (&a, &b), (&ta, &tb), &s);
        assert!(r.rot_deg < 1e-5 && r.trans_mm < 1e-9, "{r:?}");
        // Read as an object at rest, the same estimates jitter by the motion.
        let still = pair_residual(SymmetryGroup::None, (&a, &b), (&ta, &ta), &s);
        assert!((still.rot_deg - 10.0).abs() < 0.01, "{still:?}");
    }

    #[test]
    fn a_missed_frame_breaks_the_chain() {
        let p = Pose::identity();
        let s = Vector3::repeat(0.1);
        let e = Some(est(Rotation3::identity(), Vector3::zeros(), s));
        let r = sequence_residuals(SymmetryGroup::None, &[e, None, e, e], &[p; 4], &s);
        assert_eq!(r.len(), 1);
        assert!(object_stability(&[]).is_none());
    }

    /// Independent per-frame noise of known size has the jitter that theory gives: a rotation of
    /// angle |N(0, σ)| about a uniform axis is an isotropic rotation vector with E|ω|² = σ², so the
    /// difference of two has RMS √2·σ (to O(σ³)); per-axis N(0, σ) translation noise differs by
    /// RMS √6·σ; relative size noise N(0, σ) by RMS √2·σ of the size.
    #[test]
    fn independent_noise_has_the_theoretical_jitter() {
        let mut rng = Rng::for_stage(7, 0, "stability-test");
        let (sigma_rot_deg, sigma_t_m, sigma_s) = (2.0f64, 0.004, 0.03);
        let truth = Pose::new(Rotation3::from_euler_angles(0.4, 0.1, -0.7), Vector3::new(0.2, 0.1, 0.8));
        let size = Vector3::new(0.08, 0.15, 0.05);
        let n = 20_000;
        let frames: Vec<Option<FrameEstimate>> = (0..n)
            .map(|_| {
                let axis = Unit::new_normalize(Vector3::new(rng.gauss(), rng.gauss(), rng.gauss()));
                let angle = (rng.gauss() * sigma_rot_deg).abs().to_radians();
                let dt = Vector3::new(rng.gauss(), rng.gauss(), rng.gauss()) * sigma_t_m;
                let ds = Vector3::new(rng.gauss(), rng.gauss(), rng.gauss()) * sigma_s;
                Some(est(
                    Rotation3::from_axis_angle(&axis, angle) * truth.rotation,
                    truth.translation_m + dt,
                    size.component_mul(&(Vector3::repeat(1.0) + ds)),
                ))
            })
            .collect();
        let r = sequence_residuals(SymmetryGroup::None, &frames, &vec![truth; n], &size);
        let st = object_stability(&r).unwrap();
        let close = |got: f64, want: f64| (got / want - 1.0).abs() < 0.02;
        assert!(close(st.rot_jitter_rms_deg, 2f64.sqrt() * sigma_rot_deg), "{st:?}");
        assert!(close(st.trans_jitter_rms_mm, 6f64.sqrt() * sigma_t_m * 1e3), "{st:?}");
        // |Δs|² = Σ s_i² (ds_b − ds_a)_i²: E = 2σ²·|s|².
        assert!(close(st.size_jitter_rms_pct, 100.0 * 2f64.sqrt() * sigma_s), "{st:?}");
        assert_eq!(st.flip_rate_pct, 0.0);
    }

    #[test]
    fn macro_means_weigh_classes_equally_and_intervals_cover_them() {
        let rec = |class: &str, cluster: usize, x: f64| StabilityRecord {
            class: class.to_owned(),
            cluster,
            values: [x; 6],
        };
        let records = vec![rec("a", 0, 1.0), rec("a", 1, 1.0), rec("a", 2, 1.0), rec("b", 2, 3.0)];
        assert_eq!(macro_stability(&records), [2.0; 6]);
        let iv = stability_intervals(&records, &[0, 0, 0], &BootstrapOptions::default());
        let [lo, hi] = iv[0].unwrap();
        assert!(lo <= 2.0 && 2.0 <= hi && lo >= 1.0 && hi <= 2.0 + 1e-12, "{lo} {hi}");
        // Per class: `a` is 1 in every resample; `b` (one cluster of three) is absent from 30 % of
        // them, too many for an interval.
        let by_class = class_stability_intervals(&records, &[0, 0, 0], &BootstrapOptions::default());
        assert_eq!(by_class["a"][0], Some([1.0, 1.0]));
        assert_eq!(by_class["b"][0], None);
        let empty: Vec<StabilityRecord<String>> = Vec::new();
        assert!(macro_stability(&empty)[0].is_nan());
        // Paired: the same records shifted by 1 differ by exactly 1 in every resample.
        let shifted: Vec<StabilityRecord<String>> = records
            .iter()
            .map(|r| StabilityRecord { values: r.values.map(|v| v + 1.0), ..r.clone() })
            .collect();
        let d = paired_stability_differences(&records, &shifted, &[0, 0, 0], &BootstrapOptions::default());
        let [lo, hi] = d[0].unwrap();
        assert!((lo - 1.0).abs() < 1e-12 && (hi - 1.0).abs() < 1e-12, "{lo} {hi}");
    }
}
