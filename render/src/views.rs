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

/// The default cameras' intrinsics: a RealSense D435 colour stream at 640×480 (`camera::Resolution`).
pub fn default_intrinsics() -> CameraIntrinsics {
    crate::camera::Resolution::default().intrinsics()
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

/// The least number of objects a used camera evaluates: it must see one more of its place (centres
/// in the image, not behind a nearer object) to be used.
pub const MIN_OBJECTS_PER_VIEW: usize = 3;

/// Pixels an object's centre must lie inside the image border to count as in view.
const IN_VIEW_MARGIN_PX: f64 = 24.0;

/// An object as a camera sees it.
#[derive(Clone, Copy)]
struct Projected {
    /// Its centre in the image.
    centre_px: (f64, f64),
    /// Its centre's z-depth.
    depth_m: f64,
    /// Its box's image rectangle, shrunk by a sixth on each side: `[u0, v0, u1, v1]`.
    rect_px: [f64; 4],
}

/// How many of the scene's objects have their centre in the world box `[lo, hi]`, in the image of
/// `camera` (in front of it, at least [`IN_VIEW_MARGIN_PX`] inside the border) and not behind a
/// nearer object (its centre inside the image rectangle of the nearer object's box, shrunk by a
/// sixth on each side): a geometric stand-in for "visible", from the scene alone.
fn objects_in_view(scene: &Scene, lo: Vector3<f64>, hi: Vector3<f64>, camera: &CameraView) -> usize {
    let camera_from_world = camera.world_from_camera.inverse();
    let k = &camera.intrinsics;
    let project = |p: nalgebra::Point3<f64>| (k.fx_px * p.x / p.z + k.cx_px, k.fy_px * p.y / p.z + k.cy_px);
    // Per object in front of the camera: its centre (u, v), depth, and image rectangle.
    let projected: Vec<Option<Projected>> = scene
        .objects
        .iter()
        .map(|o| {
            let camera_from_object = camera_from_world.compose(&o.world_from_object);
            let c = camera_from_object.transform_point(&nalgebra::Point3::origin());
            let h = o.size_m / 2.0;
            let mut rect = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
            for corner in 0..8 {
                let sign = |bit: usize| if corner & bit == 0 { -1.0 } else { 1.0 };
                let q = nalgebra::Point3::new(sign(1) * h.x, sign(2) * h.y, sign(4) * h.z);
                let p = camera_from_object.transform_point(&q);
                if p.z <= 0.05 {
                    return None;
                }
                let (u, v) = project(p);
                rect = [rect[0].min(u), rect[1].min(v), rect[2].max(u), rect[3].max(v)];
            }
            let (du, dv) = ((rect[2] - rect[0]) / 6.0, (rect[3] - rect[1]) / 6.0);
            Some(Projected {
                centre_px: project(c),
                depth_m: c.z,
                rect_px: [rect[0] + du, rect[1] + dv, rect[2] - du, rect[3] - dv],
            })
        })
        .collect();
    let m = IN_VIEW_MARGIN_PX;
    scene
        .objects
        .iter()
        .zip(&projected)
        .filter(|(o, proj)| {
            let t = o.world_from_object.translation_m;
            let Some(Projected { centre_px: (u, v), depth_m: z, .. }) = **proj else { return false };
            let hidden = projected.iter().flatten().any(|n| {
                let r = n.rect_px;
                n.depth_m < z - 1e-6 && (r[0]..=r[2]).contains(&u) && (r[1]..=r[3]).contains(&v)
            });
            (0..3).all(|i| t[i] >= lo[i] && t[i] <= hi[i])
                && (m..=f64::from(k.width_px) - m).contains(&u)
                && (m..=f64::from(k.height_px) - m).contains(&v)
                && !hidden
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

/// The camera looking down into the pulled-out part of a household scene's drawer (`None` without
/// one), whatever it holds: the view a robot takes of a drawer it has just opened.
pub fn drawer_view(scene: &Scene, k: CameraIntrinsics) -> Option<CameraView> {
    let (eye, target) = drawer_eye(scene)?;
    Some(CameraView { name: "drawer".to_owned(), intrinsics: k, world_from_camera: look_at(eye, target) })
}

/// The drawer camera's eye and target: above and in front of the drawer's front wall (7.4 cm over
/// its floor's centre), looking down into its pulled-out part.
fn drawer_eye(scene: &Scene) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let tray = scene.fixtures.iter().find(|f| f.name == "cabinet/drawer")?;
    let d = tray.world_from_fixture.translation_m + Vector3::new(0.0, -tray.size_m.y / 2.0 + 0.006, 0.074);
    let target = d + Vector3::new(0.0, 0.11, -0.06);
    Some((target + Vector3::new(0.03, -0.17, 0.75), target))
}

/// The cameras of a scene, from its domain and fixtures. Each looks at one place (a shelf, a table,
/// a container, the drawer); a camera that sees fewer than [`MIN_OBJECTS_PER_VIEW`] objects of its
/// place after settling (centres inside the image) is left out, so that no view shows an empty
/// container.
pub fn views_for(scene: &Scene) -> Vec<CameraView> {
    views_for_at(scene, default_intrinsics())
}

/// [`views_for`] with the cameras' intrinsics `k` (the RGB stream's resolution).
pub fn views_for_at(scene: &Scene, k: CameraIntrinsics) -> Vec<CameraView> {
    let mut out = Vec::new();
    let mut add = |name: &str,
                   eye: Vector3<f64>,
                   target: Vector3<f64>,
                   region: Option<(Vector3<f64>, Vector3<f64>)>| {
        let Some((lo, hi)) = region else { return };
        let view =
            CameraView { name: name.to_owned(), intrinsics: k, world_from_camera: look_at(eye, target) };
        // One to spare: the geometric check cannot see partial occlusion or the 100-pixel floor.
        if objects_in_view(scene, lo, hi, &view) > MIN_OBJECTS_PER_VIEW {
            out.push(view);
        }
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
            // Aimed at the median height of the products in that half (the unit's middle when it
            // holds none): a robot looks where the products are.
            let aim = |region: Option<(Vector3<f64>, Vector3<f64>)>| {
                let mut zs: Vec<f64> = region
                    .map(|(lo, hi)| {
                        scene
                            .objects
                            .iter()
                            .map(|o| o.world_from_object.translation_m)
                            .filter(|t| (0..3).all(|i| t[i] >= lo[i] && t[i] <= hi[i]))
                            .map(|t| t.z)
                            .collect()
                    })
                    .unwrap_or_default();
                zs.sort_by(f64::total_cmp);
                zs.get(zs.len() / 2).copied().unwrap_or(mid)
            };
            for (name, x, left) in [("shelf_left", -0.3, true), ("shelf_right", 0.3, false)] {
                let z = aim(half(left));
                add(name, Vector3::new(x, -1.1, z + 0.15), Vector3::new(x, 0.0, z), half(left));
            }
            // The end cap beside the unit, from the front and above.
            if let Some(t) = fixture_center(scene, "endcap/top") {
                let region = region_of(scene, "endcap/top", 0.0, 0.4);
                add("endcap", t + Vector3::new(0.0, -0.45, 0.8), t + Vector3::new(0.0, -0.03, 0.05), region);
            }
            // The cooler (where the suite has one), from the front and a little left of its middle:
            // its shelves past the opened door, hinged on the right.
            if let Some((lo, hi)) = region_of(scene, "fridge/plinth", 0.0, 1.6) {
                let c = (lo + hi) / 2.0;
                let target = Vector3::new(c.x, c.y, 0.7);
                add("fridge", target + Vector3::new(-0.25, -2.1, 0.25), target, Some((lo, hi)));
            }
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
            if let Some((eye, target)) = drawer_eye(scene) {
                let region = region_of(scene, "cabinet/drawer", 0.02, 0.2);
                add("drawer", eye, target, region);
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
                // Far and high enough that the belt's whole 1.6 m fits the image width.
                add("conveyor", c + Vector3::new(0.0, -1.1, 1.05), c, region);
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
