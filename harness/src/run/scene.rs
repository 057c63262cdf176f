//! One scene of a run: render its views, observe, predict, pass each view to the sinks, and score
//! every sufficiently visible object; then its grasp trials and clutter rounds.

use crate::plan::suite::SuitePlan;
use crate::run::articulated::{Evaluated, articulated_trials, drawer_then_pick_trials};
use crate::run::grasp::{GraspInput, clutter_rounds, grasp_trials};
use crate::run::observe::{
    MIN_VISIB_FRACT, MIN_VISIBLE_PIXELS, ground_truth, observe, predict, view_seed, world_cloud,
};
use crate::run::options::RunOptions;
use crate::run::render::{SceneAssets, SceneView, render_scene, render_sequence};
use crate::run::result::{ObjectResult, SceneResult, StabilityRow};
use crate::run::sink::{ViewFrame, ViewSink};
use crate::run::thumbnails::ThumbnailWriter;
use crate::run::timing::{Stage, StageTimes};
use posebench_core::{OrientedBox, PoseEstimate, Scene, SequenceFrame};
use posebench_metrics::stability::{FrameEstimate, object_stability, sequence_residuals};
use posebench_metrics::{RotErrorKind, instance_errors};
use posebench_predictor::oracle::GroundTruth;
use posebench_predictor::{PredictError, validate};
use posebench_render::{RenderParams, Renderer};
use posebench_scenes::grasp::GraspWorld;
use std::collections::BTreeMap;

/// Renders, observes, predicts and scores one settled scene (its views in camera order), handing
/// every view to `sinks` (and to the run folder's thumbnail writer); then its grasp trials and
/// clutter rounds when the run asks for them. Never fails: a scene that cannot be rendered has its
/// `error` set, a sink's failure is one of its `warnings`.
#[allow(clippy::too_many_arguments)]
pub fn run_scene(
    plan: &SuitePlan,
    renderer: &mut Renderer,
    options: &mut RunOptions,
    spec: &posebench_scenes::SceneSpec,
    scene: &Scene,
    thumbnails: &mut ThumbnailWriter,
    stages: &mut StageTimes,
) -> SceneResult {
    let mut out = SceneResult::new(&scene.scene_id, spec.index);
    let sequence = plan.config.sequence.as_ref();
    let (views, _) = stages.time(Stage::Render, || {
        SceneAssets::resolve(scene, &plan.catalog).and_then(|assets| {
            let params = RenderParams { resolution: options.resolution, ..Default::default() };
            match sequence {
                Some(seq) => render_sequence(
                    renderer,
                    scene,
                    (&assets, spec.index),
                    &params,
                    &options.depth_model,
                    seq,
                ),
                None => render_scene(renderer, scene, &assets, &params, &options.depth_model),
            }
            .map_err(|e| e.to_string())
        })
    });
    let views = match views {
        Ok(v) => v,
        Err(e) => {
            out.error = Some(e);
            return out;
        }
    };
    // For grasping: per object, the view where it is most visible with a valid prediction.
    let mut grasp_inputs: BTreeMap<u32, GraspInput> = BTreeMap::new();
    let mut clouds: Vec<Vec<nalgebra::Vector3<f64>>> = Vec::new();
    // Sequence suites: each evaluated object's world-frame estimate per frame.
    let mut tracks: BTreeMap<u32, Vec<Option<FrameEstimate>>> = BTreeMap::new();
    for (vi, v) in views.iter().enumerate() {
        let seed = view_seed(scene.seed, spec.index, vi);
        let frame = sequence.map(|s| SequenceFrame {
            sequence: scene.scene_id.clone(),
            frame_index: vi as u32,
            frames: views.len() as u32,
            timestamp_s: s.timestamp_s(vi as u32),
        });
        let (observation, _) = stages.time(Stage::Segment, || observe(scene, v, &options.segmenter, seed));
        let gt = ground_truth(scene, v);
        let (predictions, ms) = stages.time(Stage::Predict, || {
            predict(&mut options.predictor, &observation, &gt, seed, frame.as_ref())
        });
        out.predict_ms += ms;
        out.n_queries += observation.objects.len();
        stages.time(Stage::Metrics, || {
            let mut by_query: BTreeMap<u32, Result<PoseEstimate, PredictError>> = BTreeMap::new();
            for (q, p) in observation.objects.iter().zip(predictions) {
                let checked = p.and_then(|e| validate(&e).map(|()| e));
                if matches!(checked, Err(PredictError::Invalid { .. })) {
                    out.invalid_predictions += 1;
                }
                by_query.insert(q.instance_id, checked);
            }
            let frame = ViewFrame {
                scene,
                view: v,
                observation: &observation,
                truth: &gt,
                predictions: by_query.values().flatten().collect(),
                sequence: frame.as_ref(),
            };
            let sinks = options.sinks.iter_mut().map(|s| &mut **s as &mut dyn ViewSink);
            for sink in sinks.chain(std::iter::once(thumbnails as &mut dyn ViewSink)) {
                if let Err(e) = sink.view(&frame) {
                    tracing::warn!("{e}");
                    out.warnings.push(e);
                }
            }
            score_view(scene, spec.index, vi, v, &gt, &by_query, &mut out.objects, |o, vf, e, row| {
                if sequence.is_some() {
                    tracks.entry(o).or_insert_with(|| vec![None; views.len()])[vi] = Some(FrameEstimate {
                        world_from_object: v.camera.world_from_camera.compose(&e.camera_from_object),
                        size_m: e.size_m,
                    });
                }
                if options.grasp.is_some() && grasp_inputs.get(&o).is_none_or(|g| vf > g.visib_fract) {
                    grasp_inputs.insert(
                        o,
                        GraspInput {
                            visib_fract: vf,
                            view_index: vi,
                            world_from_object: v.camera.world_from_camera.compose(&e.camera_from_object),
                            size_m: e.size_m,
                            result: row,
                        },
                    );
                }
            });
            if options.grasp.is_some() {
                clouds.push(world_cloud(&observation));
            }
        });
    }
    out.stability = stability_rows(scene, spec.index, &tracks, views.len());
    if let Some(settings) = options.grasp.clone() {
        let (grasps, _) = stages.time(Stage::Grasp, || {
            grasp_trials(plan, scene, spec.index, &out.objects, &grasp_inputs, &clouds, &views, &settings)
        });
        out.grasps = grasps;
        let (articulated, _) = stages.time(Stage::Grasp, || {
            let ev = Evaluated {
                scene,
                scene_index: spec.index,
                results: &out.objects,
                inputs: &grasp_inputs,
                views: &views,
            };
            let world = match GraspWorld::from_scene(scene, &plan.catalog) {
                Ok(w) => w,
                Err(e) => {
                    tracing::warn!("{}: articulated tasks: {e}", scene.scene_id);
                    return Vec::new();
                }
            };
            let (mut trials, pulls) = articulated_trials(&world, &ev, &settings);
            trials.extend(drawer_then_pick_trials(plan, renderer, options, &world, &pulls, &ev, &settings));
            trials
        });
        out.articulated = articulated;
        if settings.clutter {
            let (clutter, _) = stages
                .time(Stage::Clutter, || clutter_rounds(plan, renderer, options, spec, scene, &settings));
            out.clutter = Some(clutter);
        }
    }
    out
}

/// Scores every sufficiently visible object of one view into `rows` (a missed one is a missing
/// prediction), calling `valid` with each object that has a valid estimate, its visible fraction,
/// the estimate and the index of its row.
#[allow(clippy::too_many_arguments)]
fn score_view(
    scene: &Scene,
    scene_index: u64,
    view_index: usize,
    v: &SceneView,
    gt: &GroundTruth,
    by_query: &BTreeMap<u32, Result<PoseEstimate, PredictError>>,
    rows: &mut Vec<ObjectResult>,
    mut valid: impl FnMut(u32, f64, &PoseEstimate, usize),
) {
    let mut visible_px = BTreeMap::<u32, usize>::new();
    for &i in &v.view.instance_hxw {
        *visible_px.entry(i).or_default() += 1;
    }
    for o in &scene.objects {
        let vf = v.view.visib_fract.get(&o.instance_id).copied().unwrap_or(0.0);
        if vf < MIN_VISIB_FRACT || visible_px.get(&o.instance_id).copied().unwrap_or(0) < MIN_VISIBLE_PIXELS {
            continue;
        }
        let Some(&(gt_pose, gt_size)) = gt.get(&o.instance_id) else { continue };
        let gt_box = OrientedBox { pose: gt_pose, size_m: gt_size };
        let (errors, failure) = match by_query.get(&o.instance_id) {
            Some(Ok(e)) => {
                let pred = OrientedBox { pose: e.camera_from_object, size_m: e.size_m };
                (Some(instance_errors(&gt_box, &pred, o.symmetry, RotErrorKind::Benchmark)), None)
            }
            Some(Err(e)) => (None, Some(e.to_string())),
            None => (None, Some("not segmented".to_owned())),
        };
        rows.push(ObjectResult {
            scene_index,
            view_index,
            scene_id: scene.scene_id.clone(),
            domain: scene.domain,
            view: v.camera.name.clone(),
            instance_id: o.instance_id,
            category: o.category.clone(),
            visib_fract: vf,
            rot_err_deg: errors.map(|e| e.rot_err_deg),
            trans_err_cm: errors.map(|e| e.trans_err_cm),
            iou: errors.map(|e| e.iou),
            failure,
        });
        if let Some(Ok(e)) = by_query.get(&o.instance_id) {
            valid(o.instance_id, vf, e, rows.len() - 1);
        }
    }
}

/// Each tracked object's stability over the scene's `frames` frames (objects at rest: their true
/// pose is the settled one in every frame); objects without a pair of consecutive estimated frames
/// have none.
fn stability_rows(
    scene: &Scene,
    scene_index: u64,
    tracks: &BTreeMap<u32, Vec<Option<FrameEstimate>>>,
    frames: usize,
) -> Vec<StabilityRow> {
    scene
        .objects
        .iter()
        .filter_map(|o| {
            let track = tracks.get(&o.instance_id)?;
            let group = o.symmetry.group();
            let truth = vec![o.world_from_object; frames];
            let stability = object_stability(&sequence_residuals(group, track, &truth, &o.size_m))?;
            Some(StabilityRow {
                scene_index,
                scene_id: scene.scene_id.clone(),
                domain: scene.domain,
                instance_id: o.instance_id,
                category: o.category.clone(),
                symmetry: group.to_string(),
                frames_estimated: track.iter().flatten().count(),
                stability,
            })
        })
        .collect()
}
