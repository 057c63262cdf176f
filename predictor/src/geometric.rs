//! `geometric`: a training-free baseline. Back-project the masked depth, trim outliers, fit the
//! support plane (RANSAC on a ring of pixels around the mask, normal near world up, which a robot
//! knows from its camera calibration), take the minimum-area rectangle of the object's points on that
//! plane, and use the category's up axis: every catalog category is y-up in its canonical frame and
//! rests upright, so object y = plane normal, x = the rectangle's long side, z = x × y, turned so that
//! +z (front) faces the camera. Height is the highest point above the plane. Without a plane (no
//! support visible) it falls back to a PCA box of the points.

use crate::fit::{Plane, min_area_rect, support_plane, trim_outliers};
use crate::{PosePredictor, PredictError, Prediction};
use nalgebra::{Matrix3, Rotation3, SymmetricEigen, Vector2, Vector3};
use posebench_core::{ObjectQuery, Observation, Pose, PoseEstimate};

/// Parameters. `Default` is what the benchmark runs.
#[derive(Clone, Debug, PartialEq)]
pub struct Geometric {
    /// Fewest valid depth points to attempt a fit. Default 30.
    pub min_points: usize,
    /// Ring width around the mask used for the support plane, px. Default 10.
    pub ring_px: usize,
    /// Outlier trim, robust standard deviations. Default 3.
    pub trim_k: f64,
    /// RANSAC inlier tolerance, m. Default 0.006.
    pub plane_tol_m: f64,
}

impl Default for Geometric {
    fn default() -> Self {
        Geometric { min_points: 30, ring_px: 10, trim_k: 3.0, plane_tol_m: 0.006 }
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
        let ring = points_under(obs, |u, v| !q.mask_hxw[v * w + u], ring_box);
        let ring_w: Vec<Vector3<f64>> = ring.iter().map(to_world).collect();
        // The support is below the object: keep ring points not above the object's lowest part.
        let low = object_w.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
        let below: Vec<Vector3<f64>> = ring_w.into_iter().filter(|p| p.z < low + 0.02).collect();
        let up = Vector3::z();
        let plane = support_plane(&below, &up, 25.0, self.plane_tol_m, u64::from(q.instance_id))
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

/// A PCA box: axes from the covariance, extents from the projections.
fn pca_box(pts: &[Vector3<f64>]) -> (Pose, Vector3<f64>) {
    let mean = pts.iter().sum::<Vector3<f64>>() / pts.len() as f64;
    let mut cov = Matrix3::zeros();
    for p in pts {
        let d = p - mean;
        cov += d * d.transpose();
    }
    let eig = SymmetricEigen::new(cov / pts.len() as f64);
    let mut axes = eig.eigenvectors;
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
