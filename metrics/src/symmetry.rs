//! The rotation sets of the 19 symmetry groups, and symmetry calibration of a predicted rotation.
//!
//! Elements are applied on the right, in the object frame: a prediction `R_p` is equivalent to
//! `R_p·g` for every `g` of the group. The element order is cutoop's (spec §2); it matters only for
//! breaking exact ties, where the first minimum wins.

use crate::rotation::{cos_to_rad, geodesic_rad, trace_abt};
use nalgebra::{Matrix3, Vector3};
use posebench_core::{Axis, SymmetryGroup};
use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::sync::OnceLock;

/// Number of steps a continuous symmetry is discretised into for calibration (cutoop `split=100`).
pub const CONTINUOUS_SPLIT: usize = 100;

fn unit(a: Axis) -> Vector3<f64> {
    let mut v = Vector3::zeros();
    v[a.index()] = 1.0;
    v
}

/// Rotation by `angle_rad` about an object axis.
pub fn axis_rotation(a: Axis, angle_rad: f64) -> Matrix3<f64> {
    let (s, c) = angle_rad.sin_cos();
    match a {
        Axis::X => Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c),
        Axis::Y => Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c),
        Axis::Z => Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0),
    }
}

/// `Q_a`, the exact 90° rotation about `a`.
fn quarter(a: Axis) -> Matrix3<f64> {
    match a {
        Axis::X => Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0),
        Axis::Y => Matrix3::new(0.0, 0.0, 1.0, 0.0, 1.0, 0.0, -1.0, 0.0, 0.0),
        Axis::Z => Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0),
    }
}

/// `H_a`, the exact 180° rotation about `a`.
fn half(a: Axis) -> Matrix3<f64> {
    let mut d = Vector3::repeat(-1.0);
    d[a.index()] = 1.0;
    Matrix3::from_diagonal(&d)
}

fn box_group() -> Vec<Matrix3<f64>> {
    vec![Matrix3::identity(), half(Axis::X), half(Axis::Y), half(Axis::Z)]
}

fn cone(a: Axis) -> Vec<Matrix3<f64>> {
    (0..CONTINUOUS_SPLIT).map(|k| axis_rotation(a, 2.0 * PI * k as f64 / CONTINUOUS_SPLIT as f64)).collect()
}

fn build(group: SymmetryGroup) -> Vec<Matrix3<f64>> {
    let id = Matrix3::identity();
    match group {
        SymmetryGroup::None | SymmetryGroup::Any => vec![id],
        SymmetryGroup::Flip(a) => vec![id, half(a)],
        SymmetryGroup::Box => box_group(),
        SymmetryGroup::SquarePyramid(a) => {
            vec![id, quarter(a), half(a), quarter(a).transpose()]
        }
        SymmetryGroup::SquareTube(a) => {
            let b = box_group();
            [id, quarter(a)].iter().flat_map(|g| b.iter().map(move |h| g * h)).collect()
        }
        SymmetryGroup::Cube => {
            let (qx, qy, qz) = (quarter(Axis::X), quarter(Axis::Y), quarter(Axis::Z));
            let b = box_group();
            let mut out = Vec::with_capacity(24);
            for s in [id, qx] {
                for g in [qx * qy, qx * qz, id] {
                    for h in &b {
                        out.push(s * g * h);
                    }
                }
            }
            out
        }
        SymmetryGroup::Cone(a) => cone(a),
        SymmetryGroup::Cylinder(a) => {
            let b = if a == Axis::Y { Axis::X } else { Axis::Y };
            let c = cone(a);
            let flipped: Vec<_> = c.iter().map(|r| r * half(b)).collect();
            c.into_iter().chain(flipped).collect()
        }
    }
}

/// The rotation set `G` of a group, in cutoop's order. For `any` this is `[I]`: it is handled in
/// closed form by [`calibrate_rotation`].
pub fn group_elements(group: SymmetryGroup) -> &'static [Matrix3<f64>] {
    static CACHE: OnceLock<BTreeMap<SymmetryGroup, Vec<Matrix3<f64>>>> = OnceLock::new();
    let cache = CACHE.get_or_init(|| SymmetryGroup::all().into_iter().map(|g| (g, build(g))).collect());
    cache.get(&group).map(Vec::as_slice).unwrap_or(&[])
}

/// The symmetry-calibrated prediction `R_cal` (cutoop `DetectMatch.calibrate_rotation`):
/// `R_p·G_k*` with `k* = argmin_k θ(R_g, R_p·G_k)` (first index on ties); for `any`, `R_p·(R_pᵀ·R_g)`.
pub fn calibrate_rotation(group: SymmetryGroup, gt: &Matrix3<f64>, pred: &Matrix3<f64>) -> Matrix3<f64> {
    if group == SymmetryGroup::Any {
        return pred * (pred.transpose() * gt);
    }
    let elements = group_elements(group);
    let mut best = (f64::INFINITY, 0usize);
    for (k, g) in elements.iter().enumerate() {
        let theta = geodesic_rad(gt, &(pred * g));
        if theta < best.0 {
            best = (theta, k);
        }
    }
    pred * elements[best.1]
}

/// The analytic symmetric rotation error in radians (cutoop `rot_diff_sym`, used with
/// `criterion(use_precise_rot_error=True)`; not the benchmark's "Deg").
pub fn precise_rot_error_rad(group: SymmetryGroup, gt: &Matrix3<f64>, pred: &Matrix3<f64>) -> f64 {
    match group {
        SymmetryGroup::Any => 0.0,
        SymmetryGroup::Cone(a) | SymmetryGroup::Cylinder(a) => {
            let e = unit(a);
            let cos = (gt * e).dot(&(pred * e)).clamp(-1.0, 1.0);
            let alpha = cos.acos();
            if matches!(group, SymmetryGroup::Cylinder(_)) { alpha.min(PI - alpha) } else { alpha }
        }
        _ => group_elements(group)
            .iter()
            .map(|g| cos_to_rad(trace_abt(gt, &(pred * g))))
            .fold(f64::INFINITY, f64::min),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::geodesic_deg;

    #[test]
    fn group_sizes_match_the_spec() {
        let sizes: BTreeMap<String, usize> =
            SymmetryGroup::all().into_iter().map(|g| (g.to_string(), group_elements(g).len())).collect();
        assert_eq!(sizes["none"], 1);
        assert_eq!(sizes["y-flip"], 2);
        assert_eq!(sizes["box"], 4);
        assert_eq!(sizes["z-square-pyramid"], 4);
        assert_eq!(sizes["x-square-tube"], 8);
        assert_eq!(sizes["cube"], 24);
        assert_eq!(sizes["y-cone"], 100);
        assert_eq!(sizes["z-cylinder"], 200);
    }

    #[test]
    fn every_element_is_a_distinct_rotation() {
        for g in SymmetryGroup::all() {
            let el = group_elements(g);
            for (i, a) in el.iter().enumerate() {
                assert!((a.determinant() - 1.0).abs() < 1e-12);
                for b in &el[..i] {
                    assert!(geodesic_deg(a, b) > 1.0, "{g}: duplicate element");
                }
            }
        }
    }

    #[test]
    fn a_37_degree_spin_on_a_cone_leaves_one_degree() {
        // spec §3.1, Consequence 1.
        let gt = Matrix3::identity();
        let pred = axis_rotation(Axis::Y, 37f64.to_radians());
        let cal = calibrate_rotation(SymmetryGroup::Cone(Axis::Y), &gt, &pred);
        assert!((geodesic_deg(&gt, &cal) - 1.0).abs() < 1e-9);
        assert!(precise_rot_error_rad(SymmetryGroup::Cone(Axis::Y), &gt, &pred).abs() < 1e-9);
    }
}
