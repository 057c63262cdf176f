//! Rigid poses and oriented boxes.
//!
//! A [`Pose`] is a rigid transform `target_from_source`: it maps a point given in the source frame to
//! the target frame, `p_target = rotation · p_source + translation_m`. The variable that holds it carries
//! both frame names (`camera_from_object`, `world_from_camera`), never the bare word "pose".

use nalgebra::{Matrix3, Point3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

/// Largest accepted `|det R − 1|` and `max |RᵀR − I|` for a matrix read from outside to count as a
/// rotation. Matrices printed with 6 significant digits pass; anything with a scale or shear does not.
pub const ROTATION_TOLERANCE: f64 = 1e-6;

/// A rigid transform `target_from_source` in metres.
///
/// Serialised as `{"R": [[r00, r01, r02], [r10, …], […]], "t_m": [x, y, z]}` (row-major rotation,
/// as in the reference vectors and BOP files).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Rotation part, a proper orthonormal matrix.
    pub rotation: Rotation3<f64>,
    /// Translation part in metres.
    pub translation_m: Vector3<f64>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PoseRepr {
    #[serde(rename = "R")]
    r: [[f64; 3]; 3],
    t_m: [f64; 3],
}

impl Serialize for Pose {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let m = self.rotation.matrix();
        let r = [0, 1, 2].map(|i| [m[(i, 0)], m[(i, 1)], m[(i, 2)]]);
        let t = self.translation_m;
        PoseRepr { r, t_m: [t.x, t.y, t.z] }.serialize(s)
    }
}

impl<'de> Deserialize<'de> for Pose {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let repr = PoseRepr::deserialize(d)?;
        let m = Matrix3::from_fn(|i, j| repr.r[i][j]);
        let rotation = check_rotation(&m).map_err(serde::de::Error::custom)?;
        Ok(Pose { rotation, translation_m: Vector3::from(repr.t_m) })
    }
}

impl Pose {
    /// The identity transform.
    pub fn identity() -> Self {
        Self { rotation: Rotation3::identity(), translation_m: Vector3::zeros() }
    }

    /// A pose from a rotation and a translation in metres.
    pub fn new(rotation: Rotation3<f64>, translation_m: Vector3<f64>) -> Self {
        Self { rotation, translation_m }
    }

    /// Maps a point from the source frame to the target frame.
    pub fn transform_point(&self, p: &Point3<f64>) -> Point3<f64> {
        self.rotation * p + self.translation_m
    }

    /// `source_from_target`.
    pub fn inverse(&self) -> Self {
        let r_inv = self.rotation.inverse();
        Self { rotation: r_inv, translation_m: -(r_inv * self.translation_m) }
    }

    /// Composition: `self` is `a_from_b`, `other` is `b_from_c`, the result is `a_from_c`.
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose {
            rotation: self.rotation * other.rotation,
            translation_m: self.rotation * other.translation_m + self.translation_m,
        }
    }
}

/// An oriented 3D box: the object frame's pose and the box's full side lengths along the object's
/// x, y and z axes (Omni6DPose `bbox_side_len`). The object frame's origin is the box centre.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OrientedBox {
    /// `camera_from_object` (or `world_from_object`; the holder's name says which).
    pub pose: Pose,
    /// Full side lengths in metres, all positive.
    pub size_m: Vector3<f64>,
}

impl OrientedBox {
    /// Volume in cubic metres.
    pub fn volume_m3(&self) -> f64 {
        self.size_m.x * self.size_m.y * self.size_m.z
    }
}

/// Why a matrix read from outside is not a rotation.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum RotationCheckError {
    /// An entry is NaN or infinite.
    #[error("entry [{row}][{col}] is not finite ({value})")]
    NotFinite {
        /// Row of the bad entry.
        row: usize,
        /// Column of the bad entry.
        col: usize,
        /// The value found.
        value: f64,
    },
    /// The determinant is not 1 within [`ROTATION_TOLERANCE`].
    #[error("determinant is {det}, not 1 (tolerance {tolerance})")]
    Determinant {
        /// The determinant found.
        det: f64,
        /// The tolerance applied.
        tolerance: f64,
    },
    /// `RᵀR` is not the identity within [`ROTATION_TOLERANCE`].
    #[error("not orthonormal: max |RᵀR − I| = {deviation} (tolerance {tolerance})")]
    NotOrthonormal {
        /// Largest entry of `|RᵀR − I|`.
        deviation: f64,
        /// The tolerance applied.
        tolerance: f64,
    },
}

/// Accepts `m` as a rotation if it is finite, orthonormal and proper within [`ROTATION_TOLERANCE`].
/// The matrix is kept as given (not re-orthonormalised), so metrics see exactly the numbers supplied.
pub fn check_rotation(m: &Matrix3<f64>) -> Result<Rotation3<f64>, RotationCheckError> {
    for row in 0..3 {
        for col in 0..3 {
            let value = m[(row, col)];
            if !value.is_finite() {
                return Err(RotationCheckError::NotFinite { row, col, value });
            }
        }
    }
    let deviation = (m.transpose() * m - Matrix3::identity()).abs().max();
    if deviation > ROTATION_TOLERANCE {
        return Err(RotationCheckError::NotOrthonormal { deviation, tolerance: ROTATION_TOLERANCE });
    }
    let det = m.determinant();
    if (det - 1.0).abs() > ROTATION_TOLERANCE {
        return Err(RotationCheckError::Determinant { det, tolerance: ROTATION_TOLERANCE });
    }
    Ok(Rotation3::from_matrix_unchecked(*m))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn serialises_row_major_and_round_trips() {
        let p = Pose::new(Rotation3::from_euler_angles(0.1, 0.2, 0.3), Vector3::new(1.0, 2.0, 3.0));
        let json = serde_json::to_string(&p).unwrap();
        assert!(json.starts_with(r#"{"R":[["#) && json.contains(r#""t_m":[1.0,2.0,3.0]"#), "{json}");
        let back: Pose = serde_json::from_str(&json).unwrap();
        assert_eq!(back, p);
        let m = p.rotation.matrix();
        assert!(json.contains(&format!("[{},{},{}]", m[(0, 0)], m[(0, 1)], m[(0, 2)])));
    }

    #[test]
    fn inverse_composes_to_identity() {
        let r = Rotation3::from_euler_angles(0.3, -1.2, 2.0);
        let a_from_b = Pose::new(r, Vector3::new(0.1, -0.2, 1.5));
        let id = a_from_b.compose(&a_from_b.inverse());
        assert!((id.rotation.matrix() - Matrix3::identity()).abs().max() < 1e-15);
        assert!(id.translation_m.norm() < 1e-15);
    }

    #[test]
    fn rejects_scaled_reflected_and_nan_matrices() {
        assert!(check_rotation(&Matrix3::identity()).is_ok());
        assert!(matches!(
            check_rotation(&(Matrix3::identity() * 1.01)),
            Err(RotationCheckError::NotOrthonormal { .. })
        ));
        let reflection = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
        assert!(matches!(check_rotation(&reflection), Err(RotationCheckError::Determinant { .. })));
        let mut nan = Matrix3::identity();
        nan[(1, 2)] = f64::NAN;
        assert!(matches!(check_rotation(&nan), Err(RotationCheckError::NotFinite { row: 1, col: 2, .. })));
    }
}
