//! Geodesic angles between rotations.

use nalgebra::Matrix3;

/// `θ(A, B) = arccos(clip((tr(A·Bᵀ) − 1)/2, −1, 1))` in radians (cutoop `rot_diff_theta`).
pub fn geodesic_rad(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    cos_to_rad(trace_abt(a, b))
}

/// `θ(A, B)` in degrees.
pub fn geodesic_deg(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    geodesic_rad(a, b).to_degrees()
}

/// `tr(A·Bᵀ) = Σᵢⱼ Aᵢⱼ Bᵢⱼ`, summed row by row as a matrix product's diagonal would be.
pub fn trace_abt(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    let mut tr = 0.0;
    for i in 0..3 {
        tr += a[(i, 0)] * b[(i, 0)] + a[(i, 1)] * b[(i, 1)] + a[(i, 2)] * b[(i, 2)];
    }
    tr
}

/// `arccos(clip((trace − 1)/2, −1, 1))`.
pub fn cos_to_rad(trace: f64) -> f64 {
    ((trace - 1.0) / 2.0).clamp(-1.0, 1.0).acos()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Vector3};

    #[test]
    fn known_angles() {
        let a = Rotation3::from_axis_angle(&Vector3::y_axis(), 0.7).into_inner();
        assert!((geodesic_rad(&a, &Matrix3::identity()) - 0.7).abs() < 1e-12);
        assert_eq!(geodesic_deg(&a, &a), 0.0);
        let flip = Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI).into_inner();
        assert!((geodesic_deg(&flip, &Matrix3::identity()) - 180.0).abs() < 1e-9);
    }
}
