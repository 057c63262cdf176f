//! SO(3) for the flow: exponential and logarithm, uniform sampling, the training paths and their
//! velocity targets (`shared/notes/so3-flow.md`), symmetry-aware targets, Heun integration and the
//! merging of hypotheses into one rotation with a confidence.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use posebench_core::rng::Rng;
use posebench_core::{AxisSymmetry, SymLabel};

/// Which training path and velocity target.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PathKind {
    /// R(t) = R0·exp(tω), body velocity ω for all t (the consistent reading; default).
    Geodesic,
    /// The paper's literal schedule: R(t) = R0·exp(2tω) for t ≤ ½ and R1·exp(2(1−t)(−ω)) after, with
    /// the stated targets +2ω before ½ and −2ω after (which the note shows to be inconsistent).
    Paper,
}

/// `exp` of a rotation vector.
pub fn exp(w: &Vector3<f64>) -> Rotation3<f64> {
    Rotation3::new(*w)
}

/// `log` of a rotation: its rotation vector (angle in [0, π]).
pub fn log(r: &Rotation3<f64>) -> Vector3<f64> {
    r.scaled_axis()
}

/// Geodesic angle between two rotations, rad: 0 (not NaN) for two equal up to rounding, whose
/// relative rotation's trace may round above 3 (`Rotation3::angle` does not clamp its cosine).
pub fn angle(a: &Rotation3<f64>, b: &Rotation3<f64>) -> f64 {
    let r = a.inverse() * b;
    ((r.matrix().trace() - 1.0) / 2.0).clamp(-1.0, 1.0).acos()
}

/// A rotation drawn uniformly on SO(3) (normalised 4-D Gaussian quaternion).
pub fn uniform(rng: &mut Rng) -> Rotation3<f64> {
    loop {
        let q = nalgebra::Quaternion::new(rng.gauss(), rng.gauss(), rng.gauss(), rng.gauss());
        if q.norm() > 1e-6 {
            return UnitQuaternion::from_quaternion(q).to_rotation_matrix();
        }
    }
}

/// The point of the path at `t` and the velocity target there, from `r0` to `r1`.
pub fn path_point(
    kind: PathKind,
    r0: &Rotation3<f64>,
    r1: &Rotation3<f64>,
    t: f64,
) -> (Rotation3<f64>, Vector3<f64>) {
    let w = log(&(r0.inverse() * r1));
    match kind {
        // Evaluated from the nearer endpoint for accuracy.
        PathKind::Geodesic if t <= 0.5 => (r0 * exp(&(w * t)), w),
        PathKind::Geodesic => (r1 * exp(&(-w * (1.0 - t))), w),
        PathKind::Paper if t <= 0.5 => (r0 * exp(&(w * (2.0 * t))), w * 2.0),
        PathKind::Paper => (r1 * exp(&(-w * (2.0 * (1.0 - t)))), -w * 2.0),
    }
}

fn axis(k: usize) -> Vector3<f64> {
    let mut v = Vector3::zeros();
    v[k] = 1.0;
    v
}

/// The discrete part of a symmetry label's group, closed under composition (at most 24 elements).
/// Axes tagged `any` contribute their half-turn only (the continuous part is handled in closed form).
pub fn discrete_elements(label: &SymLabel) -> Vec<Rotation3<f64>> {
    let mut gens = Vec::new();
    for (k, tag) in [label.x, label.y, label.z].into_iter().enumerate() {
        match tag {
            AxisSymmetry::Half | AxisSymmetry::Any => gens.push(exp(&(axis(k) * std::f64::consts::PI))),
            AxisSymmetry::Quarter => gens.push(exp(&(axis(k) * std::f64::consts::FRAC_PI_2))),
            AxisSymmetry::None => {}
        }
    }
    let mut group = vec![Rotation3::identity()];
    let mut grew = true;
    while grew && group.len() < 48 {
        grew = false;
        for i in 0..group.len() {
            for g in &gens {
                let c = group[i] * g;
                if group.iter().all(|e| angle(e, &c) > 1e-6) {
                    group.push(c);
                    grew = true;
                }
            }
        }
    }
    group
}

/// The equivalent of `r1` under the object's symmetry that is nearest to `r0` (`R1* = argmin_g
/// d(R0, R1·g)`): discrete elements enumerated, a continuous axis solved in closed form.
pub fn symmetric_target(label: &SymLabel, r0: &Rotation3<f64>, r1: &Rotation3<f64>) -> Rotation3<f64> {
    if label.any {
        return *r0;
    }
    let continuous: Option<usize> = [label.x, label.y, label.z].iter().position(|t| *t == AxisSymmetry::Any);
    let mut best = *r1;
    let mut best_d = f64::INFINITY;
    for g in discrete_elements(label) {
        let mut c = r1 * g;
        if let Some(k) = continuous {
            // Maximise trace(R0ᵀ·C·Rot_a(θ)) over θ: A·cos θ + B·sin θ + const.
            let a = axis(k);
            let m: Matrix3<f64> = r0.matrix().transpose() * c.matrix();
            let aa = a.dot(&(m * a));
            let cross = Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0);
            let big_a = m.trace() - aa;
            let big_b = (m * cross).trace();
            let theta = big_b.atan2(big_a);
            c *= exp(&(a * theta));
        }
        let d = angle(r0, &c);
        if d < best_d {
            best_d = d;
            best = c;
        }
    }
    best
}

/// A velocity field: body-frame velocities at a batch of rotations and a time.
pub type Field<'a> = dyn FnMut(&[Rotation3<f64>], f64) -> Vec<Vector3<f64>> + 'a;

/// One Heun step of `dR/dt = R·[f(R, t)]×` with step `h`.
pub fn heun_step(r: &Rotation3<f64>, t: f64, h: f64, f: &mut Field<'_>) -> Rotation3<f64> {
    heun_steps(std::slice::from_ref(r), t, h, f)[0]
}

/// Heun steps for a batch of rotations (one network evaluation per stage for the whole batch).
pub fn heun_steps(rs: &[Rotation3<f64>], t: f64, h: f64, f: &mut Field<'_>) -> Vec<Rotation3<f64>> {
    let w1 = f(rs, t);
    let predicted: Vec<Rotation3<f64>> = rs.iter().zip(&w1).map(|(r, w)| r * exp(&(w * h))).collect();
    let w2 = f(&predicted, t + h);
    rs.iter().zip(w1.iter().zip(&w2)).map(|(r, (a, b))| r * exp(&((a + b) * (h / 2.0)))).collect()
}

/// Merges hypotheses: the one with the most others within `radius_rad` (ties: smallest summed
/// distance) and those neighbours averaged (chordal mean projected on SO(3)); the confidence is the
/// neighbours' share.
pub fn merge(hypotheses: &[Rotation3<f64>], radius_rad: f64) -> (Rotation3<f64>, f64) {
    if hypotheses.is_empty() {
        return (Rotation3::identity(), 0.0);
    }
    let n = hypotheses.len();
    let mut best = (0usize, 0usize, f64::INFINITY);
    for i in 0..n {
        let d: Vec<f64> = (0..n).map(|j| angle(&hypotheses[i], &hypotheses[j])).collect();
        let count = d.iter().filter(|&&x| x <= radius_rad).count();
        let sum: f64 = d.iter().sum();
        if count > best.1 || (count == best.1 && sum < best.2) {
            best = (i, count, sum);
        }
    }
    let centre = hypotheses[best.0];
    let mut m = Matrix3::zeros();
    for h in hypotheses.iter().filter(|h| angle(&centre, h) <= radius_rad) {
        m += h.matrix();
    }
    let svd = m.svd(true, true);
    let (Some(u), Some(vt)) = (svd.u, svd.v_t) else { return (centre, best.1 as f64 / n as f64) };
    let mut d = Matrix3::identity();
    if (u * vt).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    (Rotation3::from_matrix_unchecked(u * d * vt), best.1 as f64 / n as f64)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use posebench_core::Axis;

    #[test]
    fn both_paths_start_and_end_at_their_endpoints() {
        let mut rng = Rng::new(3);
        let (r0, r1) = (uniform(&mut rng), uniform(&mut rng));
        for kind in [PathKind::Geodesic, PathKind::Paper] {
            assert!(angle(&path_point(kind, &r0, &r1, 0.0).0, &r0) < 1e-6);
            assert!(angle(&path_point(kind, &r0, &r1, 1.0).0, &r1) < 1e-6);
        }
        // The geodesic path's finite-difference body velocity is its target.
        let (a, w) = path_point(PathKind::Geodesic, &r0, &r1, 0.3);
        let (b, _) = path_point(PathKind::Geodesic, &r0, &r1, 0.3 + 1e-4);
        assert!((log(&(a.inverse() * b)) / 1e-4 - w).norm() < 1e-3 * w.norm());
        // The paper's stated target after ½ (−2ω) disagrees with its own path (+2ω), as the note says.
        let (a, w) = path_point(PathKind::Paper, &r0, &r1, 0.7);
        let (b, _) = path_point(PathKind::Paper, &r0, &r1, 0.7 + 1e-4);
        assert!((log(&(a.inverse() * b)) / 1e-4 + w).norm() < 1e-3 * w.norm());
    }

    #[test]
    fn heun_on_the_true_field_reaches_the_target() {
        let mut rng = Rng::new(5);
        let (r0, r1) = (uniform(&mut rng), uniform(&mut rng));
        let w = log(&(r0.inverse() * r1));
        let mut r = r0;
        for k in 0..5 {
            r = heun_step(&r, f64::from(k) / 5.0, 0.2, &mut |rs, _| vec![w; rs.len()]);
        }
        assert!(angle(&r, &r1) < 1e-6);
    }

    #[test]
    fn symmetric_targets_are_equivalent_and_never_farther() {
        let mut rng = Rng::new(11);
        for label in [
            SymLabel::about(Axis::Y, AxisSymmetry::Any),
            SymLabel::about(Axis::Z, AxisSymmetry::Half),
            SymLabel::about(Axis::Y, AxisSymmetry::Quarter),
        ] {
            for _ in 0..50 {
                let (r0, r1) = (uniform(&mut rng), uniform(&mut rng));
                let t = symmetric_target(&label, &r0, &r1);
                assert!(angle(&r0, &t) <= angle(&r0, &r1) + 1e-9);
                // Equivalent: differs from r1 by a symmetry (same y axis for the cylinder).
                if label.y == AxisSymmetry::Any {
                    let dy = (t * Vector3::y()).dot(&(r1 * Vector3::y())).abs();
                    assert!((dy - 1.0).abs() < 1e-9);
                }
            }
        }
        assert_eq!(discrete_elements(&SymLabel::about(Axis::Y, AxisSymmetry::Quarter)).len(), 4);
    }

    #[test]
    fn merging_picks_the_largest_cluster() {
        let mut rng = Rng::new(2);
        let truth = uniform(&mut rng);
        let mut hs: Vec<Rotation3<f64>> =
            (0..6).map(|k| truth * exp(&(Vector3::new(0.01, -0.02, 0.015) * f64::from(k % 3)))).collect();
        hs.push(uniform(&mut rng));
        hs.push(uniform(&mut rng));
        let (r, conf) = merge(&hs, 0.3);
        assert!(angle(&r, &truth) < 0.05);
        assert!((conf - 0.75).abs() < 1e-9);
    }
}
