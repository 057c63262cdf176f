//! ADD, ADD-S, the model diameter, and BOP's `re` / `te` (bop_toolkit `pose_error.py`, spec §5).
//!
//! ADD-S is exact: for every GT-posed point, the nearest prediction-posed point. Rigid motions keep
//! distances, so the query runs in the prediction's object frame against one k-d tree of the model
//! built once ([`ModelPoints`]), whatever the number of instances scored with it.

use crate::kdtree::KdTree;
use crate::rotation::cos_to_rad;
use nalgebra::{Matrix3, Vector3};
use posebench_core::Pose;

/// Model points (object frame, metres) with their k-d tree and diameter, built once per model.
#[derive(Clone, Debug)]
pub struct ModelPoints {
    points: Vec<Vector3<f64>>,
    tree: KdTree,
    diameter_m: f64,
}

/// A model without points cannot be scored.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("model has no points")]
pub struct EmptyModel;

impl ModelPoints {
    /// Indexes the points and computes the diameter.
    pub fn new(points: Vec<Vector3<f64>>) -> Result<Self, EmptyModel> {
        if points.is_empty() {
            return Err(EmptyModel);
        }
        let tree = KdTree::new(&points);
        let diameter_m = diameter(&points, &tree);
        Ok(ModelPoints { points, tree, diameter_m })
    }

    /// The points, object frame, metres.
    pub fn points(&self) -> &[Vector3<f64>] {
        &self.points
    }

    /// Largest distance between two model points (bop `calc_pts_diameter2`), metres.
    pub fn diameter_m(&self) -> f64 {
        self.diameter_m
    }

    /// ADD: mean distance between corresponding points under the two poses, metres.
    pub fn add_m(&self, gt: &Pose, pred: &Pose) -> f64 {
        let r_delta = pred.rotation.matrix() - gt.rotation.matrix();
        let t_delta = pred.translation_m - gt.translation_m;
        let sum: f64 = self.points.iter().map(|x| (r_delta * x + t_delta).norm()).sum();
        sum / self.points.len() as f64
    }

    /// ADD-S (`adi`): mean over GT-posed points of the distance to the nearest prediction-posed
    /// point, metres.
    pub fn adds_m(&self, gt: &Pose, pred: &Pose) -> f64 {
        // pred_from_gt maps a GT-posed model point into the prediction's object frame.
        let pred_from_gt = pred.inverse().compose(gt);
        let sum: f64 = self
            .points
            .iter()
            .map(|x| self.tree.nearest_dist2(&pred_from_gt.transform_point(&(*x).into()).coords).sqrt())
            .sum();
        sum / self.points.len() as f64
    }
}

/// Exact diameter: brute force for small sets, else farthest-point queries pruned by the best so far.
fn diameter(points: &[Vector3<f64>], tree: &KdTree) -> f64 {
    let mut best2 = 0.0f64;
    if points.len() <= 2048 {
        for (i, p) in points.iter().enumerate() {
            for q in &points[i + 1..] {
                best2 = best2.max((p - q).norm_squared());
            }
        }
    } else {
        for p in points {
            best2 = tree.farthest_dist2(p, best2);
        }
    }
    best2.sqrt()
}

/// BOP `re`: plain geodesic rotation error in degrees, no symmetry.
pub fn bop_re_deg(gt: &Matrix3<f64>, pred: &Matrix3<f64>) -> f64 {
    cos_to_rad((pred * gt.transpose()).trace()).to_degrees()
}

/// BOP `te`: translation error in metres.
pub fn bop_te_m(gt: &Vector3<f64>, pred: &Vector3<f64>) -> f64 {
    (gt - pred).norm()
}

/// The surface lattice of a box of full sides `size_m` used by the reference vectors: the points
/// `((i/(k−1) − ½)·sₓ, (j/(k−1) − ½)·s_y, (l/(k−1) − ½)·s_z)` for i, j, l in 0..k with at least one
/// index on the boundary. k = 5 gives 98 points.
pub fn box_surface_lattice(size_m: &Vector3<f64>, k: usize) -> Vec<Vector3<f64>> {
    let last = k.saturating_sub(1).max(1);
    let mut out = Vec::new();
    for i in 0..k {
        for j in 0..k {
            for l in 0..k {
                if [i, j, l].iter().any(|&x| x == 0 || x == last) {
                    let f = |x: usize| x as f64 / last as f64 - 0.5;
                    out.push(Vector3::new(f(i) * size_m.x, f(j) * size_m.y, f(l) * size_m.z));
                }
            }
        }
    }
    out
}
