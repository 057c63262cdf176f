//! What a predictor is shown of a rendered view (the segmenter's masks, the sensor's depth), the
//! ground truth the oracle and the metrics use, and the per-view seeds.

use crate::run::options::PredictorChoice;
use crate::run::render::SceneView;
use posebench_core::{ObjectQuery, Observation, Scene, SequenceFrame};
use posebench_predictor::oracle::{GroundTruth, Oracle};
use posebench_predictor::{PosePredictor, PredictError};
use posebench_render::segmenter::{SegmenterModel, segment};

/// Fewest visible pixels for an object to be evaluated in a view.
pub const MIN_VISIBLE_PIXELS: usize = 100;
/// Smallest visible fraction for an object to be evaluated in a view (Omni6DPose-style "valid").
pub const MIN_VISIB_FRACT: f64 = 0.1;

/// The seed of view `view` of the scene at suite index `scene_index`: the segmenter's and the
/// predictor's for that view, in `run` and in `posebench sensors` alike.
pub fn view_seed(scene_seed: u64, scene_index: u64, view: usize) -> u64 {
    scene_seed ^ (scene_index << 20) ^ view as u64
}

/// The segmenter's masks of a rendered view and what the predictor is given.
pub fn observe(scene: &Scene, v: &SceneView, segmenter: &SegmenterModel, seed: u64) -> Observation {
    let (w, h) = (v.view.width as usize, v.view.height as usize);
    let category = scene.objects.iter().map(|o| (o.instance_id, o.category.clone())).collect();
    let masks = segment(&v.view.instance_hxw, w, h, &v.view.visib_fract, &category, segmenter, seed);
    let queries: Vec<ObjectQuery> = masks
        .iter()
        .filter(|(_, m)| m.iter().filter(|&&x| x).count() >= 20)
        .filter_map(|(id, m)| {
            scene
                .objects
                .iter()
                .find(|o| o.instance_id == *id)
                .map(|o| ObjectQuery::from_mask(*id, o.category.clone(), m.clone(), w))
        })
        .collect();
    Observation {
        scene_id: scene.scene_id.clone(),
        view: v.camera.name.clone(),
        intrinsics: v.camera.intrinsics,
        world_from_camera: v.camera.world_from_camera,
        rgb_hxwx3: v.view.rgb_hxwx3.clone(),
        depth_hxw_m: v.sensor_depth_m.clone().unwrap_or_else(|| v.view.depth_hxw_m.clone()),
        objects: queries,
    }
}

/// Every object's true `camera_from_object` and size in a view (for the oracle and the metrics).
pub fn ground_truth(scene: &Scene, v: &SceneView) -> GroundTruth {
    let camera_from_world = v.camera.world_from_camera.inverse();
    scene
        .objects
        .iter()
        .map(|o| (o.instance_id, (camera_from_world.compose(&o.world_from_object), o.size_m)))
        .collect()
}

/// The predictor's estimates for the queried objects of a view (the oracle from the ground truth,
/// with noise drawn afresh for every view and frame), in tracking mode for a sequence's frame.
pub fn predict(
    predictor: &mut PredictorChoice,
    observation: &Observation,
    gt: &GroundTruth,
    seed: u64,
    frame: Option<&SequenceFrame>,
) -> Vec<Result<posebench_core::PoseEstimate, PredictError>> {
    match (predictor, frame) {
        (PredictorChoice::Oracle(noise), _) => Oracle::new(gt.clone(), *noise, seed).predict(observation),
        (PredictorChoice::Registry(p), Some(f)) => p.predict_frame(observation, f),
        (PredictorChoice::Registry(p), None) => p.predict(observation),
    }
}

/// The observed depth as world points (every second pixel in each direction).
pub fn world_cloud(observation: &Observation) -> Vec<nalgebra::Vector3<f64>> {
    depth_cloud(&observation.intrinsics, &observation.depth_hxw_m, &observation.world_from_camera)
}

/// The rendered (true) depth of each view as world points, as [`world_cloud`] samples them: what
/// the evaluation-side labels judge against, so that they do not move with the sensor model. A view
/// without a sensor model borrows its observed cloud (`observed[k]`, the same points).
pub fn true_clouds<'a>(
    views: &[SceneView],
    observed: &'a [Vec<nalgebra::Vector3<f64>>],
) -> Vec<std::borrow::Cow<'a, [nalgebra::Vector3<f64>]>> {
    views
        .iter()
        .zip(observed)
        .map(|(v, seen)| match v.sensor_depth_m {
            None => std::borrow::Cow::Borrowed(seen.as_slice()),
            Some(_) => std::borrow::Cow::Owned(depth_cloud(
                &v.camera.intrinsics,
                &v.view.depth_hxw_m,
                &v.camera.world_from_camera,
            )),
        })
        .collect()
}

/// A z-depth image as world points (every second pixel in each direction).
fn depth_cloud(
    k: &posebench_core::CameraIntrinsics,
    depth_hxw_m: &[f32],
    world_from_camera: &posebench_core::Pose,
) -> Vec<nalgebra::Vector3<f64>> {
    let (w, h) = (k.width_px as usize, k.height_px as usize);
    let mut out = Vec::with_capacity(w * h / 4);
    for v in (0..h).step_by(2) {
        for u in (0..w).step_by(2) {
            let z = f64::from(depth_hxw_m[v * w + u]);
            if z.is_finite() && z > 0.0 {
                let p = k.backproject(u as f64, v as f64, z);
                out.push(world_from_camera.transform_point(&p).coords);
            }
        }
    }
    out
}
