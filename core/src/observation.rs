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

impl ObjectQuery {
    /// A query from a row-major mask `width_px` wide, its box the mask's bounding box (`[0; 4]` for an
    /// empty mask).
    pub fn from_mask(
        instance_id: u32,
        category: impl Into<String>,
        mask_hxw: Vec<bool>,
        width_px: usize,
    ) -> Self {
        let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
        for (i, _) in mask_hxw.iter().enumerate().filter(|(_, m)| **m) {
            (x0, y0, x1, y1) =
                (x0.min(i % width_px), y0.min(i / width_px), x1.max(i % width_px), y1.max(i / width_px));
        }
        let bbox_xywh = if x0 == usize::MAX {
            [0; 4]
        } else {
            [x0 as u32, y0 as u32, (x1 - x0 + 1) as u32, (y1 - y0 + 1) as u32]
        };
        ObjectQuery { instance_id, category: category.into(), bbox_xywh, mask_hxw }
    }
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

/// Where an observation sits in a sequence (tracking mode): frames of one sequence arrive in order,
/// `frame_index` 0 first, and a predictor may keep state from one frame to the next. The camera
/// moves between frames (its pose is the observation's `world_from_camera`); the scene does not.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SequenceFrame {
    /// The sequence's id (unique within a run; the scene id).
    pub sequence: String,
    /// This frame's index, from 0.
    pub frame_index: u32,
    /// Frames in the sequence.
    pub frames: u32,
    /// Time of this frame since the sequence's first, s.
    pub timestamp_s: f64,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_query_boxes_its_mask() {
        // 4 wide, 3 tall: pixels (1, 0) and (2, 2).
        let mut mask = vec![false; 12];
        mask[1] = true;
        mask[2 * 4 + 2] = true;
        let q = ObjectQuery::from_mask(7, "cup", mask, 4);
        assert_eq!((q.instance_id, q.category.as_str(), q.bbox_xywh), (7, "cup", [1, 0, 2, 3]));
        assert_eq!(ObjectQuery::from_mask(1, "cup", vec![false; 12], 4).bbox_xywh, [0; 4]);
    }
}
