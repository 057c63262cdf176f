//! What a predictor sees, and what it returns. Ground truth is never part of an [`Observation`].

use crate::camera::CameraIntrinsics;
use crate::pose::Pose;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// One object to estimate: the segmenter's mask and the category text (open vocabulary).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectQuery {
    /// Instance id (the segmenter's label; ids are stable within a scene).
    pub instance_id: u32,
    /// Category name as text.
    pub category: String,
    /// 2D box `[x, y, w, h]` of the mask, px.
    pub bbox_xywh: [u32; 4],
    /// Row-major H×W mask.
    pub mask_hxw: Vec<bool>,
}

/// A camera frame as the predictor gets it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    /// Scene id.
    pub scene_id: String,
    /// Camera name.
    pub view: String,
    /// Intrinsics (OpenCV).
    pub intrinsics: CameraIntrinsics,
    /// Camera pose (known to a robot through its calibration).
    pub world_from_camera: Pose,
    /// Row-major RGB8.
    pub rgb_hxwx3: Vec<u8>,
    /// z-depth in metres from the sensor model, 0 = no data.
    pub depth_hxw_m: Vec<f32>,
    /// Objects to estimate.
    pub objects: Vec<ObjectQuery>,
}

/// A predicted 6D pose and box for one object.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PoseEstimate {
    /// The query's instance id.
    pub instance_id: u32,
    /// Predicted `camera_from_object` (box centre, object axes).
    pub camera_from_object: Pose,
    /// Predicted full box side lengths, m.
    pub size_m: Vector3<f64>,
    /// Confidence in [0, 1].
    pub score: f64,
}
