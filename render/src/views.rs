//! Camera placement: several views per scene, chosen per domain from the scene's fixtures (facing the
//! shelf, oblique over the counter and table, overhead at the tote and bin), with realistic
//! RealSense-D435-like intrinsics. Camera frames are OpenCV (x right, y down, z forward).

use nalgebra::{Matrix3, Rotation3, Vector3};
use posebench_core::{CameraIntrinsics, Domain, Pose, Scene};
use serde::Serialize;

/// A named camera of a scene.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CameraView {
    /// Name, unique in the scene (`shelf_left`, `table`, `tote_top`, …).
    pub name: String,
    /// Intrinsics.
    pub intrinsics: CameraIntrinsics,
    /// Pose of the camera.
    pub world_from_camera: Pose,
}

/// 640×480, 605 px focal length (a RealSense D435 colour stream at that resolution).
pub fn default_intrinsics() -> CameraIntrinsics {
    CameraIntrinsics { width_px: 640, height_px: 480, fx_px: 605.0, fy_px: 605.0, cx_px: 319.5, cy_px: 239.5 }
}

/// `world_from_camera` for a camera at `eye` looking at `target`, world up +z (OpenCV axes).
pub fn look_at(eye: Vector3<f64>, target: Vector3<f64>) -> Pose {
    let z = (target - eye).normalize();
    let up = if z.z.abs() > 0.99 { Vector3::y() } else { Vector3::z() };
    let x = z.cross(&up).normalize();
    let y = z.cross(&x);
    Pose::new(Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z])), eye)
}

fn fixture_center(scene: &Scene, name: &str) -> Option<Vector3<f64>> {
    scene.fixtures.iter().find(|f| f.name == name).map(|f| f.world_from_fixture.translation_m)
}

/// The cameras of a scene, from its domain and fixtures.
pub fn views_for(scene: &Scene) -> Vec<CameraView> {
    let k = default_intrinsics();
    let mut out = Vec::new();
    let mut add = |name: &str, eye: Vector3<f64>, target: Vector3<f64>| {
        out.push(CameraView {
            name: name.to_owned(),
            intrinsics: k,
            world_from_camera: look_at(eye, target),
        });
    };
    match scene.domain {
        Domain::Supermarket => {
            let boards: Vec<f64> = scene
                .fixtures
                .iter()
                .filter(|f| f.name.starts_with("shelf/board"))
                .map(|f| f.world_from_fixture.translation_m.z)
                .collect();
            let mid =
                if boards.is_empty() { 0.8 } else { boards.iter().sum::<f64>() / boards.len() as f64 + 0.1 };
            add("shelf_left", Vector3::new(-0.3, -1.1, mid + 0.15), Vector3::new(-0.3, 0.0, mid));
            add("shelf_right", Vector3::new(0.3, -1.1, mid + 0.15), Vector3::new(0.3, 0.0, mid));
            if let Some(b) = fixture_center(scene, "basket/floor") {
                add("basket_top", b + Vector3::new(0.0, -0.35, 0.85), b);
            }
        }
        Domain::Household => {
            if let Some(t) = fixture_center(scene, "table/top") {
                add("table", t + Vector3::new(0.0, -0.85, 0.65), t + Vector3::new(0.0, 0.0, 0.05));
            }
            if let Some(c) = fixture_center(scene, "counter/top") {
                add("counter", c + Vector3::new(0.1, -0.8, 0.6), c + Vector3::new(0.0, -0.05, 0.05));
            }
        }
        Domain::Logistics => {
            for (name, fixture) in [("tote_top", "tote/floor"), ("bin_top", "bin/floor")] {
                if let Some(c) = fixture_center(scene, fixture) {
                    add(name, c + Vector3::new(0.0, -0.2, 0.95), c);
                }
            }
            if let Some(p) = fixture_center(scene, "pallet/deck") {
                add("pallet", p + Vector3::new(0.2, -1.3, 1.0), p + Vector3::new(0.0, 0.0, 0.25));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn look_at_uses_opencv_axes() {
        let p = look_at(Vector3::new(0.0, -1.0, 0.0), Vector3::zeros());
        let r = p.rotation.matrix();
        // z forward = +y world, x right = +x world, y down = −z world.
        assert!((r.column(2) - Vector3::y()).norm() < 1e-12);
        assert!((r.column(0) - Vector3::x()).norm() < 1e-12);
        assert!((r.column(1) + Vector3::z()).norm() < 1e-12);
        assert!((r.determinant() - 1.0).abs() < 1e-12);
    }
}
