//! Per-instance criteria: symmetry calibration, then rotation error, translation error and IoU
//! (cutoop `DetectMatch.calibrate_rotation` → `DetectMatch.criterion`, spec §3).

use crate::iou::box_iou;
use crate::rotation::geodesic_deg;
use crate::symmetry::{calibrate_rotation, precise_rot_error_rad};
use nalgebra::{Matrix3, Rotation3};
use posebench_core::{OrientedBox, Pose, SymLabel};
use serde::{Deserialize, Serialize};

/// Which rotation error goes into "Deg".
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RotErrorKind {
    /// The benchmark's: geodesic angle to the calibrated rotation, continuous symmetries searched on
    /// a 3.6° grid (GenPose2's `criterion()` defaults). This is what papers report.
    #[default]
    Benchmark,
    /// The analytic symmetric error (`use_precise_rot_error=True`): exact for cones and cylinders.
    Precise,
}

/// The errors of one prediction against its ground truth.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct InstanceErrors {
    /// The predicted rotation after symmetry calibration (`camera_from_object`).
    pub calibrated_rotation: Matrix3<f64>,
    /// Rotation error in degrees, of the kind asked for.
    pub rot_err_deg: f64,
    /// Translation error `‖t_g − t_p‖` in centimetres.
    pub trans_err_cm: f64,
    /// Exact oriented-box 3D IoU with the calibrated rotation.
    pub iou: f64,
}

/// Scores one prediction (`camera_from_object` boxes) against the ground truth with the GT's symmetry.
pub fn instance_errors(
    gt: &OrientedBox,
    pred: &OrientedBox,
    sym: SymLabel,
    kind: RotErrorKind,
) -> InstanceErrors {
    let group = sym.group();
    let r_g = gt.pose.rotation.matrix();
    let r_p = pred.pose.rotation.matrix();
    let calibrated = calibrate_rotation(group, r_g, r_p);
    let rot_err_deg = match kind {
        RotErrorKind::Benchmark => geodesic_deg(r_g, &calibrated),
        RotErrorKind::Precise => precise_rot_error_rad(group, r_g, r_p).to_degrees(),
    };
    let trans_err_cm = (gt.pose.translation_m - pred.pose.translation_m).norm() * 100.0;
    let calibrated_box = OrientedBox {
        pose: Pose::new(Rotation3::from_matrix_unchecked(calibrated), pred.pose.translation_m),
        size_m: pred.size_m,
    };
    InstanceErrors {
        calibrated_rotation: calibrated,
        rot_err_deg,
        trans_err_cm,
        iou: box_iou(gt, &calibrated_box),
    }
}
