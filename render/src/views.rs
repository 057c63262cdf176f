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

/// The least number of objects that must rest in the place a camera looks at for it to be used.
pub const MIN_OBJECTS_PER_VIEW: usize = 3;

/// How many of the scene's objects have their centre in the world box `[lo, hi]`.
fn objects_in(scene: &Scene, lo: Vector3<f64>, hi: Vector3<f64>) -> usize {
    scene
        .objects
        .iter()
        .filter(|o| {
            let t = o.world_from_object.translation_m;
            (0..3).all(|k| t[k] >= lo[k] && t[k] <= hi[k])
        })
        .count()
}

/// The world box that a fixture's footprint spans, from `below` under its centre to `above` over it.
fn region_of(scene: &Scene, name: &str, below: f64, above: f64) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let f = scene.fixtures.iter().find(|f| f.name == name)?;
    let c = f.world_from_fixture.translation_m;
    let r = f.world_from_fixture.rotation.matrix();
    let h = f.size_m / 2.0;
    let half = Vector3::from_fn(|i, _| (0..3).map(|k| r[(i, k)].abs() * h[k]).sum::<f64>());
    Some((
        Vector3::new(c.x - half.x, c.y - half.y, c.z - below),
        Vector3::new(c.x + half.x, c.y + half.y, c.z + above),
    ))
}

/// The cameras of a scene, from its domain and fixtures. Each looks at one place (a shelf, a table,
/// a container, the drawer); a camera whose place holds fewer than [`MIN_OBJECTS_PER_VIEW`] objects
/// after settling is left out, so that no view shows an empty container.
pub fn views_for(scene: &Scene) -> Vec<CameraView> {
    let k = default_intrinsics();
    let mut out = Vec::new();
    let mut add = |name: &str,
                   eye: Vector3<f64>,
                   target: Vector3<f64>,
                   region: Option<(Vector3<f64>, Vector3<f64>)>| {
        let Some((lo, hi)) = region else { return };
        if objects_in(scene, lo, hi) < MIN_OBJECTS_PER_VIEW {
            return;
        }
        out.push(CameraView {
            name: name.to_owned(),
            intrinsics: k,
            world_from_camera: look_at(eye, target),
        });
    };
    // Containers: the floor's footprint, up to 0.5 m above it.
    let container = |name: &str| region_of(scene, &format!("{name}/floor"), 0.05, 0.5);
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
            // Each shelf camera looks at its half of the unit.
            let unit =
                region_of(scene, "shelf/back", 3.0, 3.0).map(|(lo, hi)| (Vector3::new(lo.x, -0.5, lo.z), hi));
            let half = |left: bool| {
                unit.map(|(lo, hi)| {
                    if left {
                        (lo, Vector3::new(0.1, hi.y, hi.z))
                    } else {
                        (Vector3::new(-0.1, lo.y, lo.z), hi)
                    }
                })
            };
            add("shelf_left", Vector3::new(-0.3, -1.1, mid + 0.15), Vector3::new(-0.3, 0.0, mid), half(true));
            add("shelf_right", Vector3::new(0.3, -1.1, mid + 0.15), Vector3::new(0.3, 0.0, mid), half(false));
            for (view, name, offset) in [
                ("basket_top", "basket", Vector3::new(0.0, -0.35, 0.85)),
                ("crate_top", "crate", Vector3::new(0.0, -0.35, 0.8)),
                ("bargain_top", "bargain", Vector3::new(0.0, -0.4, 0.9)),
            ] {
                if let Some(c) = fixture_center(scene, &format!("{name}/floor")) {
                    add(view, c + offset, c, container(name));
                }
            }
        }
        Domain::Household => {
            if let Some(t) = fixture_center(scene, "table/top") {
                let region = region_of(scene, "table/top", 0.0, 0.4);
                add("table", t + Vector3::new(0.0, -0.85, 0.65), t + Vector3::new(0.0, 0.0, 0.05), region);
            }
            if let Some(c) = fixture_center(scene, "counter/top") {
                let region = region_of(scene, "counter/top", 0.0, 0.4);
                add("counter", c + Vector3::new(0.1, -0.8, 0.6), c + Vector3::new(0.0, -0.05, 0.05), region);
            }
            if let Some(d) = fixture_center(scene, "cabinet/drawer/front") {
                // Looking down into the pulled-out part of the drawer.
                let region = region_of(scene, "cabinet/drawer", 0.02, 0.2);
                let target = d + Vector3::new(0.0, 0.11, -0.06);
                add("drawer", target + Vector3::new(0.03, -0.17, 0.75), target, region);
            }
            if let (Some(b), Some(div)) =
                (fixture_center(scene, "cabinet/bottom"), fixture_center(scene, "cabinet/divider"))
            {
                // The right bay, behind the door.
                let region = region_of(scene, "cabinet/bottom", 0.0, 0.75)
                    .map(|(lo, hi)| (Vector3::new(div.x, lo.y, lo.z), hi));
                let target = Vector3::new(div.x + 0.3, b.y, b.z + 0.15);
                add("cabinet", target + Vector3::new(-0.05, -0.7, 0.3), target, region);
            }
        }
        Domain::Logistics => {
            for (name, fixture) in [("tote_top", "tote"), ("bin_top", "bin")] {
                if let Some(c) = fixture_center(scene, &format!("{fixture}/floor")) {
                    add(name, c + Vector3::new(0.0, -0.2, 0.95), c, container(fixture));
                }
            }
            if let Some(p) = fixture_center(scene, "pallet/deck") {
                let region = region_of(scene, "pallet/deck", 0.0, 1.5);
                // From the front left, clear of the conveyor in front of the pallet.
                add("pallet", p + Vector3::new(-1.0, -0.75, 1.1), p + Vector3::new(0.0, 0.0, 0.25), region);
            }
            if let Some(c) = fixture_center(scene, "conveyor/belt") {
                let region = region_of(scene, "conveyor/belt", 0.0, 0.4);
                add("conveyor", c + Vector3::new(0.0, -0.75, 0.65), c, region);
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
