//! `geometric`: a training-free baseline. Back-project the masked depth, trim outliers, fit the
//! support plane (RANSAC on a ring of pixels around the mask, below the object: the highest level
//! that holds a fifth of those points, horizontal — world up is known from the camera calibration),
//! take the minimum-area rectangle of the object's points on that plane, and use the category's up
//! axis: every catalog category is y-up in its canonical frame and rests upright, so object y = plane
//! normal, x = the rectangle's long side, z = x × y, turned so that +z (front) faces the camera.
//! Height is the highest point above the plane. Without a plane (no support visible) it falls back to
//! a PCA box of the points.

use crate::fit::{Plane, Support, min_area_rect, scatter, support_plane, trim_outliers};
use crate::{PosePredictor, PredictError, Prediction};
use nalgebra::{Matrix3, Rotation3, SymmetricEigen, Vector2, Vector3};
use posebench_core::{ObjectQuery, Observation, Pose, PoseEstimate};
use serde::{Deserialize, Serialize};

/// Parameters. `Default` is what the benchmark runs (and what a `flow` configuration's `fit` defaults
/// to); `posebench run --predictor geometric --geometric-set KEY=VALUE` changes one for a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Geometric {
    /// Fewest valid depth points to attempt a fit. Default 30.
    pub min_points: usize,
    /// Ring width around the mask used for the support plane, px. Default 10.
    pub ring_px: usize,
    /// Outlier trim, robust standard deviations. Default 3.
    pub trim_k: f64,
    /// RANSAC inlier tolerance, m. Default 0.006.
    pub plane_tol_m: f64,
    /// Largest tilt of the support from world up, degrees; 0 = horizontal supports only. Default 0:
    /// shelves, tables, floors and box lids are level, and a free normal fitted to a thin strip of
    /// shelf left standing objects tilted 10–25° (see `reports/geometric.md`).
    pub max_tilt_deg: f64,
    /// Which RANSAC level is the support. Default the highest holding a fifth of the ring's points.
    pub support: Support,
    /// Ring points count for the support only where the depth surface faces up within this angle,
    /// degrees (90 = every point). Default 45: a vertical face (a shelf board's front edge, a
    /// neighbour's side) is not something to stand on, and where the real support is out of view its
    /// points would otherwise make a level of their own.
    pub support_facing_deg: f64,
    /// With `max_tilt_deg > 0`: refit the RANSAC normal to its inliers by least squares. Default true.
    pub refine_normal: bool,
}

impl Default for Geometric {
    fn default() -> Self {
        Geometric {
            min_points: 30,
            ring_px: 10,
            trim_k: 3.0,
            plane_tol_m: 0.006,
            max_tilt_deg: 0.0,
            support: Support::Highest,
            support_facing_deg: 45.0,
            refine_normal: true,
        }
    }
}

impl Geometric {
    /// The parameters before the support fixes of `reports/geometric.md` (any tilt up to 25°, normal
    /// not refitted, the most-populated plane, every ring point): what `flow` models trained before
    /// them were trained against, used for a saved model that names no fit.
    pub fn legacy() -> Self {
        Geometric {
            max_tilt_deg: 25.0,
            support: Support::Largest,
            support_facing_deg: 90.0,
            refine_normal: false,
            ..Geometric::default()
        }
    }
}

fn points_under(
    obs: &Observation,
    mask: impl Fn(usize, usize) -> bool,
    bbox: [usize; 4],
) -> Vec<Vector3<f64>> {
    let k = &obs.intrinsics;
    let w = k.width_px as usize;
    let mut out = Vec::new();
    for v in bbox[1]..bbox[3] {
        for u in bbox[0]..bbox[2] {
            let d = obs.depth_hxw_m[v * w + u];
            if d > 0.0 && mask(u, v) {
                out.push(k.backproject(u as f64, v as f64, f64::from(d)).coords);
            }
        }
    }
    out
}

impl Geometric {
    /// The estimate of one queried object (what `predict` returns for it).
    pub fn estimate(&self, obs: &Observation, q: &ObjectQuery) -> Prediction {
        let (w, h) = (obs.intrinsics.width_px as usize, obs.intrinsics.height_px as usize);
        let [bx, by, bw, bh] = q.bbox_xywh.map(|x| x as usize);
        let inside = [bx, by, (bx + bw).min(w), (by + bh).min(h)];
        let object = points_under(obs, |u, v| q.mask_hxw[v * w + u], inside);
        if object.len() < self.min_points {
            return Err(PredictError::TooFewPoints {
                instance_id: q.instance_id,
                points: object.len(),
                needed: self.min_points,
            });
        }
        let object = trim_outliers(&object, self.trim_k, 0.01);
        // Work in the world frame, where up is known.
        let world_from_camera = obs.world_from_camera;
        let to_world = |p: &Vector3<f64>| world_from_camera.rotation * p + world_from_camera.translation_m;
        let object_w: Vec<Vector3<f64>> = object.iter().map(to_world).collect();
        let r = self.ring_px;
        let ring_box =
            [bx.saturating_sub(r), by.saturating_sub(r), (bx + bw + r).min(w), (by + bh + r).min(h)];
        let up_c = world_from_camera.rotation.inverse() * Vector3::z();
        let cos_facing = self.support_facing_deg.to_radians().cos();
        let facing = |u: usize, v: usize| {
            self.support_facing_deg >= 90.0 || faces(obs, u, v, &up_c).is_some_and(|c| c >= cos_facing)
        };
        let ring = points_under(obs, |u, v| !q.mask_hxw[v * w + u] && facing(u, v), ring_box);
        let ring_w: Vec<Vector3<f64>> = ring.iter().map(to_world).collect();
        // The support is below the object: keep ring points not above the object's lowest part.
        let low = object_w.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
        let below: Vec<Vector3<f64>> = ring_w.into_iter().filter(|p| p.z < low + 0.02).collect();
        let up = Vector3::z();
        let plane = support_plane(
            &below,
            &up,
            self.max_tilt_deg,
            self.plane_tol_m,
            self.support,
            self.refine_normal,
            u64::from(q.instance_id),
        )
        .filter(|pl| pl.offset <= low + 0.01)
        .unwrap_or(Plane { normal: up, offset: low });
        let world_from_object = match self.upright_box(&object_w, &plane, &world_from_camera) {
            Some(b) => b,
            None => pca_box(&object_w),
        };
        let (pose, size) = world_from_object;
        let camera_from_object = world_from_camera.inverse().compose(&pose);
        Ok(PoseEstimate {
            instance_id: q.instance_id,
            camera_from_object,
            size_m: size,
            score: (object.len() as f64 / 400.0).min(1.0),
        })
    }

    /// Upright box on the support plane: y along its normal, x along the rectangle's long side.
    fn upright_box(
        &self,
        pts: &[Vector3<f64>],
        plane: &Plane,
        world_from_camera: &Pose,
    ) -> Option<(Pose, Vector3<f64>)> {
        let n = plane.normal;
        let helper = if n.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
        let e1 = n.cross(&helper).normalize();
        let e2 = n.cross(&e1);
        let flat: Vec<Vector2<f64>> = pts.iter().map(|p| Vector2::new(p.dot(&e1), p.dot(&e2))).collect();
        let rect = min_area_rect(&flat)?;
        let height = pts.iter().map(|p| n.dot(p) - plane.offset).fold(0.0, f64::max).max(0.005);
        let (long, short, axis2) = if rect.extent[0] >= rect.extent[1] {
            (rect.extent[0], rect.extent[1], rect.axis)
        } else {
            (rect.extent[1], rect.extent[0], Vector2::new(-rect.axis.y, rect.axis.x))
        };
        let mut x = (e1 * axis2.x + e2 * axis2.y).normalize();
        let y = n;
        let mut z = x.cross(&y);
        let base = e1 * rect.center.x + e2 * rect.center.y + n * plane.offset;
        let center = base + n * (height / 2.0);
        if z.dot(&(world_from_camera.translation_m - center)) < 0.0 {
            x = -x;
            z = -z;
        }
        let rotation = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
        Some((Pose::new(rotation, center), Vector3::new(long.max(0.005), height, short.max(0.005))))
    }
}

/// Cosine between the depth surface's normal at pixel (u, v) (from its neighbours 2 px right and
/// down) and `up_c` (camera frame); `None` without depth there.
fn faces(obs: &Observation, u: usize, v: usize, up_c: &Vector3<f64>) -> Option<f64> {
    const STEP: usize = 2;
    let k = &obs.intrinsics;
    let (w, h) = (k.width_px as usize, k.height_px as usize);
    let at = |u: usize, v: usize| {
        let d = obs.depth_hxw_m[v * w + u];
        (d > 0.0).then(|| k.backproject(u as f64, v as f64, f64::from(d)).coords)
    };
    let (u0, v0) = (u.min(w - 1 - STEP), v.min(h - 1 - STEP));
    let p = at(u0, v0)?;
    let n = (at(u0 + STEP, v0)? - p).cross(&(at(u0, v0 + STEP)? - p));
    let norm = n.norm();
    (norm > 0.0).then(|| (n.dot(up_c) / norm).abs())
}

/// A PCA box: axes from the covariance, extents from the projections.
fn pca_box(pts: &[Vector3<f64>]) -> (Pose, Vector3<f64>) {
    let mean = pts.iter().sum::<Vector3<f64>>() / pts.len() as f64;
    let mut axes = SymmetricEigen::new(scatter(pts, &mean) / pts.len() as f64).eigenvectors;
    if axes.determinant() < 0.0 {
        let c = -axes.column(2);
        axes.set_column(2, &c);
    }
    let (mut lo, mut hi) = (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY));
    for p in pts {
        let q = axes.transpose() * (p - mean);
        lo = lo.inf(&q);
        hi = hi.sup(&q);
    }
    let center = mean + axes * ((lo + hi) / 2.0);
    (Pose::new(Rotation3::from_matrix_unchecked(axes), center), (hi - lo).map(|s| s.max(0.005)))
}

impl PosePredictor for Geometric {
    fn id(&self) -> &str {
        "geometric"
    }

    fn predict(&mut self, observation: &Observation) -> Vec<Prediction> {
        observation.objects.iter().map(|q| self.estimate(observation, q)).collect()
    }
}

/// The registry's `geometric` with settings: each `--geometric-set KEY=VALUE` applied in order to
/// the defaults; it loads no model.
pub fn configure(settings: &crate::settings::Settings) -> Result<Box<dyn crate::PosePredictor>, String> {
    if let Some(dir) = &settings.model_dir {
        return Err(format!("geometric is training-free: it takes no model folder ({})", dir.display()));
    }
    let mut g = Geometric::default();
    for kv in &settings.set {
        g = crate::settings::set_field("--geometric-set", &g, kv)?;
    }
    Ok(Box::new(g))
}

#[cfg(test)]
mod tests {
    use super::*;
    use posebench_core::CameraIntrinsics;
    use posebench_core::rng::Rng;

    /// A box: `world_from_box` at its centre, full side lengths.
    struct Solid {
        world_from_box: Pose,
        size_m: Vector3<f64>,
    }

    impl Solid {
        /// Ray parameter of the first hit (slab test in the box's frame).
        fn hit(&self, origin: &Vector3<f64>, dir: &Vector3<f64>) -> Option<f64> {
            let r = self.world_from_box.rotation.inverse();
            let (o, d) = (r * (origin - self.world_from_box.translation_m), r * dir);
            let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
            for i in 0..3 {
                let half = self.size_m[i] / 2.0;
                if d[i].abs() < 1e-12 {
                    if o[i].abs() > half {
                        return None;
                    }
                    continue;
                }
                let (a, b) = ((-half - o[i]) / d[i], (half - o[i]) / d[i]);
                lo = lo.max(a.min(b));
                hi = hi.min(a.max(b));
            }
            (lo <= hi && lo > 0.0).then_some(lo)
        }
    }

    fn axis_aligned(lo: [f64; 3], hi: [f64; 3]) -> Solid {
        let (lo, hi) = (Vector3::from(lo), Vector3::from(hi));
        Solid { world_from_box: Pose::new(Rotation3::identity(), (lo + hi) / 2.0), size_m: hi - lo }
    }

    /// Ray-cast z-depth (with seeded Gaussian noise) and the mask of solid 0.
    fn observe(solids: &[Solid], world_from_camera: Pose, noise_m: f64) -> Observation {
        let k = CameraIntrinsics {
            width_px: 320,
            height_px: 240,
            fx_px: 300.0,
            fy_px: 300.0,
            cx_px: 159.5,
            cy_px: 119.5,
        };
        let (w, h) = (k.width_px as usize, k.height_px as usize);
        let mut rng = Rng::new(3);
        let (mut depth, mut mask) = (vec![0.0f32; w * h], vec![false; w * h]);
        for v in 0..h {
            for u in 0..w {
                let ray_c = Vector3::new((u as f64 - k.cx_px) / k.fx_px, (v as f64 - k.cy_px) / k.fy_px, 1.0);
                let ray_w = world_from_camera.rotation * ray_c;
                let hits = solids.iter().map(|s| s.hit(&world_from_camera.translation_m, &ray_w));
                let first = hits
                    .enumerate()
                    .filter_map(|(i, t)| t.map(|t| (i, t)))
                    .min_by(|a, b| a.1.total_cmp(&b.1));
                if let Some((i, t)) = first {
                    // z-depth: the ray's camera z is 1, so the parameter is the depth.
                    depth[v * w + u] = (t + noise_m * rng.gauss()) as f32;
                    mask[v * w + u] = i == 0;
                }
            }
        }
        Observation {
            scene_id: "synthetic".into(),
            view: "oblique".into(),
            intrinsics: k,
            world_from_camera,
            rgb_hxwx3: vec![128; w * h * 3],
            depth_hxw_m: depth,
            objects: vec![ObjectQuery::from_mask(1, "box", mask, w)],
        }
    }

    fn look_at(eye: Vector3<f64>, target: Vector3<f64>) -> Pose {
        let z = (target - eye).normalize();
        let x = z.cross(&Vector3::z()).normalize();
        Pose::new(Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, z.cross(&x), z])), eye)
    }

    /// The estimate of a 16 × 12 × 8 cm box (object y up, 12 cm tall) turned 30° about up, on a board
    /// whose top is at 0.72 m (2 cm thick, its front edge 12 cm before the box) above a floor, seen
    /// from `eye`; asserts tilt, yaw, centre and size.
    fn assert_recovers_the_box_from(eye: Vector3<f64>, fit: &Geometric) {
        let yaw = Rotation3::from_axis_angle(&Vector3::z_axis(), 30f64.to_radians());
        let y_up =
            Rotation3::from_matrix_unchecked(Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0));
        let truth = Pose::new(yaw * y_up, Vector3::new(0.02, 0.1, 0.78));
        let size = Vector3::new(0.16, 0.12, 0.08);
        let solids = [
            Solid { world_from_box: truth, size_m: size },
            axis_aligned([-0.4, -0.02, 0.70], [0.4, 0.4, 0.72]),
            axis_aligned([-3.0, -3.0, -0.1], [3.0, 3.0, 0.0]),
        ];
        let obs = observe(&solids, look_at(eye, Vector3::new(0.02, 0.1, 0.76)), 0.0015);
        let est = fit.estimate(&obs, &obs.objects[0]).unwrap();
        let world_from_object = obs.world_from_camera.compose(&est.camera_from_object);
        let up = world_from_object.rotation * Vector3::y();
        let tilt_deg = up.angle(&Vector3::z()).to_degrees();
        assert!(tilt_deg < 1.0, "from {eye:?}: tilt {tilt_deg}°");
        // The box is symmetric under a half turn about y: compare x up to sign.
        let x = world_from_object.rotation * Vector3::x();
        let yaw_err = x.dot(&(truth.rotation * Vector3::x())).abs().acos().to_degrees();
        assert!(yaw_err < 3.0, "from {eye:?}: yaw error {yaw_err}°");
        let centre_err = (world_from_object.translation_m - truth.translation_m).norm();
        assert!(centre_err < 0.01, "from {eye:?}: centre off by {centre_err} m");
        assert!((est.size_m - size).abs().max() < 0.01, "from {eye:?}: size {:?}", est.size_m);
    }

    #[test]
    fn an_upright_box_on_a_board_from_above_and_from_shelf_height() {
        let fit = Geometric::default();
        // From above: the board's top fills the ring; the floor shows beyond its front edge.
        assert_recovers_the_box_from(Vector3::new(0.0, -0.45, 1.05), &fit);
        // From just above the board (a shelf camera): its top is a thin strip in front of the box,
        // above its front face.
        assert_recovers_the_box_from(Vector3::new(-0.1, -0.55, 0.9), &fit);
    }

    #[test]
    fn a_boards_top_faces_up_and_its_front_edge_does_not() {
        let board = axis_aligned([-0.4, -0.02, 0.70], [0.4, 0.4, 0.72]);
        let floor = axis_aligned([-3.0, -3.0, -0.1], [3.0, 3.0, 0.0]);
        let camera = look_at(Vector3::new(0.0, -0.5, 0.9), Vector3::new(0.0, 0.1, 0.70));
        let obs = observe(&[board, floor], camera, 0.0015);
        let up_c = camera.rotation.inverse() * Vector3::z();
        let cos_at = |p: Vector3<f64>| {
            let c = camera.inverse().rotation * (p - camera.translation_m);
            let px = obs.intrinsics.project(&c.into()).unwrap();
            faces(&obs, px.x.round() as usize, px.y.round() as usize, &up_c).unwrap()
        };
        assert!(cos_at(Vector3::new(0.05, 0.1, 0.72)) > 45f64.to_radians().cos(), "board top");
        assert!(cos_at(Vector3::new(0.05, -0.02, 0.71)) < 45f64.to_radians().cos(), "front edge");
        assert!(cos_at(Vector3::new(0.05, -0.3, 0.0)) > 45f64.to_radians().cos(), "floor");
    }
}
