//! Inference refinement in the fitted box's frame: snapping a merged rotation to the box's 24 axis
//! permutations, which relabellings are accepted, and the size targets of a labelling.

use super::config::{BoxSource, FlowConfig, Refine, Relabel};
use super::input::ObjectInput;
use super::so3;
use nalgebra::{Matrix3, Rotation3, Vector3};

/// One estimate in F: rotation `F_from_object`, confidence, box centre (m) and size (m).
pub type EstimateF = (Rotation3<f64>, f64, Vector3<f64>, Vector3<f64>);

/// The 24 rotations that map the coordinate axes onto signed coordinate axes (the cube's group).
pub fn axis_permutations() -> Vec<Rotation3<f64>> {
    let mut out = Vec::with_capacity(24);
    for perm in [[0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]] {
        for signs in 0..8u8 {
            let mut m = Matrix3::zeros();
            for (col, &row) in perm.iter().enumerate() {
                m[(row, col)] = if signs >> col & 1 == 1 { -1.0 } else { 1.0 };
            }
            if m.determinant() > 0.0 {
                out.push(Rotation3::from_matrix_unchecked(m));
            }
        }
    }
    out
}

/// The size target of a sample: the box's extents along the object's own axes, or — in the fitted
/// frame — along the fitted box's axes (`Σ_j |R_ij| size_j`), so that the size head completes the
/// fitted box whatever labelling the rotation head chooses.
pub fn size_target(inp: &ObjectInput, rotation: &Rotation3<f64>, size_m: &Vector3<f64>) -> Vector3<f64> {
    if inp.in_fitted_frame { rotation.matrix().abs() * size_m } else { *size_m }
}

/// What the size head's output scales: it regresses `ln(size / reference)` per axis, the reference
/// being the fitted box's extents in its frame (so zero means "the fit is right" and the head learns
/// only what the depth could not see) and the points' radius otherwise.
pub fn size_reference(inp: &ObjectInput) -> Vector3<f64> {
    if inp.in_fitted_frame { inp.prior.size_m.map(|x| x.max(1e-3)) } else { Vector3::repeat(inp.radius_m) }
}

/// The inference refinement ([`Refine`], [`BoxSource`]) of one estimate in the working frame (`s`:
/// the size head's output, along the fitted box's axes when the input is in its frame).
pub fn refine(cfg: &FlowConfig, inp: &ObjectInput, est: EstimateF) -> EstimateF {
    let out = refine_fitted(cfg, inp, est);
    if cfg.box_source == BoxSource::Cover { cover(inp, out) } else { out }
}

/// The box of `est` grown along its rotation's axes to cover the input's points between their 2nd
/// and 98th percentile along each axis (the points: farthest point samples in the working frame).
pub fn cover(inp: &ObjectInput, est: EstimateF) -> EstimateF {
    let (r, conf, t, s) = est;
    let pts = super::input::points_of(&inp.points);
    if pts.len() < 10 {
        return est;
    }
    let inv = r.inverse();
    let local: Vec<Vector3<f64>> =
        pts.iter().map(|p| inv * (inp.centroid_f_m + p * inp.radius_m - t)).collect();
    let mut lo = -s / 2.0;
    let mut hi = s / 2.0;
    for a in 0..3 {
        let mut v: Vec<f64> = local.iter().map(|p| p[a]).collect();
        v.sort_by(f64::total_cmp);
        let q = |f: f64| v[((v.len() - 1) as f64 * f).round() as usize];
        lo[a] = lo[a].min(q(0.02));
        hi[a] = hi[a].max(q(0.98));
    }
    (r, conf, t + r * ((lo + hi) / 2.0), hi - lo)
}

fn refine_fitted(cfg: &FlowConfig, inp: &ObjectInput, est: EstimateF) -> EstimateF {
    let (r, conf, t, s) = est;
    if !inp.in_fitted_frame {
        return (r, conf, t, s);
    }
    let (nearest, d) = axis_permutations()
        .into_iter()
        .map(|p| (p, so3::angle(&r, &p)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap_or((Rotation3::identity(), 0.0));
    let relabel = |g: &Vector3<f64>, p: &Rotation3<f64>| {
        let row = box_axes(p);
        Vector3::new(g[row[0]], g[row[1]], g[row[2]])
    };
    let snapped = match cfg.refine {
        Refine::Snap if conf < cfg.min_confidence => Rotation3::identity(),
        // The object's y stays on the box's y: it stands as the fit found it.
        Refine::Snap
            if cfg.relabel == Relabel::UpAxis && !tips(cfg, &inp.prior.size_m, box_axes(&nearest)[1]) =>
        {
            Rotation3::identity()
        }
        Refine::Snap if d <= cfg.snap_deg.to_radians() => nearest,
        _ => return (r, conf, t, relabel(&s, &nearest)),
    };
    match cfg.box_source {
        BoxSource::Learned | BoxSource::Cover => (snapped, conf, t, relabel(&s, &snapped)),
        BoxSource::Fitted => (snapped, conf, inp.prior.centre_f_m, relabel(&inp.prior.size_m, &snapped)),
        BoxSource::Centre => (snapped, conf, t, relabel(&inp.prior.size_m, &snapped)),
        BoxSource::Completed => {
            let mut size = inp.prior.size_m;
            let mut centre = inp.prior.centre_f_m;
            // Never along the support normal (the fitted box's y): its height is measured from the plane.
            for i in [0, 2] {
                if s[i] <= size[i] {
                    continue;
                }
                let axis = Vector3::from_fn(|k, _| if k == i { 1.0 } else { 0.0 });
                // The camera is the origin of the working frame: grow away from it.
                let away = if centre.dot(&axis) >= 0.0 { 1.0 } else { -1.0 };
                centre += axis * (away * (s[i] - size[i]) / 2.0);
                size[i] = s[i];
            }
            (snapped, conf, centre, relabel(&size, &snapped))
        }
    }
}

/// For each object axis j, the working-frame axis it lies nearest (sign ignored).
fn box_axes(r: &Rotation3<f64>) -> [usize; 3] {
    let m = r.matrix();
    [0, 1, 2].map(|j| (0..3).max_by(|&a, &b| m[(a, j)].abs().total_cmp(&m[(b, j)].abs())).unwrap_or(j))
}

/// The confidence of `relabel = "up_axis"`, which decides only which box axis the object's y lies
/// along: the share of hypotheses that put it along the same axis as the merged rotation.
pub fn up_axis_agreement(hypotheses: &[Rotation3<f64>], merged: &Rotation3<f64>) -> f64 {
    let up = box_axes(merged)[1];
    hypotheses.iter().filter(|h| box_axes(h)[1] == up).count() as f64 / hypotheses.len().max(1) as f64
}

/// Whether `relabel = "up_axis"` accepts making the fitted box's axis `up` the object's y: another
/// axis than the support normal (1), at least `tip_ratio` × as long as each of the other two.
fn tips(cfg: &FlowConfig, fitted_m: &Vector3<f64>, up: usize) -> bool {
    up != 1 && (0..3).filter(|&i| i != up).all(|i| fitted_m[up] >= cfg.tip_ratio * fitted_m[i])
}
