//! `posebench run`: scenes → settle → render → segment → predict → metrics → report, for one suite
//! and one predictor. A failed scene is recorded with its error and the run goes on.

use crate::render_scene::{SceneAssets, render_scene};
use crate::suite::SuitePlan;
use posebench_core::{Domain, ObjectQuery, Observation, Scene};
use posebench_metrics::aggregate::PoseErrors;
use posebench_metrics::bootstrap::{BootstrapOptions, Intervals, bootstrap_intervals};
use posebench_metrics::{
    AggregateOptions, InstanceRecord, MissingPolicy, RotErrorKind, Summary, aggregate, instance_errors,
};
use posebench_predictor::oracle::{GroundTruth, Oracle, OracleNoise};
use posebench_predictor::{PosePredictor, PredictError, validate};
use posebench_render::segmenter::{SegmenterModel, segment};
use posebench_render::sensor::DepthModel;
use posebench_render::{RenderParams, Renderer};
use posebench_scenes::grasp::{GraspParams, GraspWorld};
use posebench_scenes::{SettleParams, generate_scene};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

/// Fewest visible pixels for an object to be evaluated in a view.
pub const MIN_VISIBLE_PIXELS: usize = 100;
/// Smallest visible fraction for an object to be evaluated in a view (Omni6DPose-style "valid").
pub const MIN_VISIB_FRACT: f64 = 0.1;

/// Which predictor runs.
pub enum PredictorChoice {
    /// The oracle with its noise (labelled oracle in every output).
    Oracle(OracleNoise),
    /// A registry predictor.
    Registry(Box<dyn PosePredictor>),
}

/// Options of a run.
pub struct RunOptions {
    /// The predictor.
    pub predictor: PredictorChoice,
    /// Depth-sensor model.
    pub depth_model: DepthModel,
    /// Segmenter model.
    pub segmenter: SegmenterModel,
    /// The RGB stream's resolution.
    pub resolution: posebench_render::camera::Resolution,
    /// Missing-prediction policy.
    pub missing: MissingPolicy,
    /// `(i, n)`: run only the scenes whose suite index is `i` modulo `n`.
    pub shard: Option<(u64, u64)>,
    /// Reuse the per-scene results already in the output folder (`--resume`).
    pub resume: bool,
    /// When recording: the open `recording.mcap`, and the predictor's name for its channels.
    pub recorder: Option<(crate::recording::Recorder, String)>,
    /// Grasp trials, when enabled (`--grasp` or the suite's `[grasp]` table).
    pub grasp: Option<GraspSettings>,
    /// Set to stop after the scene in flight (Ctrl-C, `SIGTERM`): the run returns what finished.
    pub stop: crate::interrupt::StopFlag,
}

/// How grasp trials run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GraspSettings {
    /// The gripper.
    pub gripper: posebench_core::GripperSpec,
    /// The simulation of each trial.
    pub params: GraspParams,
    /// Also run clutter rounds (VGN): observe, predict, grasp the best candidate, take out what was
    /// lifted, settle again, until the scene is cleared or two grasps fail in a row.
    pub clutter: bool,
}

/// One clutter round.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ClutterRound {
    /// The object grasped (`None` when no feasible grasp was found, which ends the rounds).
    pub instance_id: Option<u32>,
    /// Its category.
    pub category: Option<String>,
    /// Whether it was lifted (and so taken out).
    pub lifted: bool,
    /// Why the round failed.
    pub failure: Option<String>,
}

/// The clutter rounds of one scene.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ClutterResult {
    /// Graspable objects at the start (not too wide, thin or flat for the hand).
    pub n_graspable: usize,
    /// Graspable objects lifted out.
    pub cleared: usize,
    /// The rounds, in order.
    pub rounds: Vec<ClutterRound>,
}

/// One object's grasp trial: planned from its prediction in one view, executed in the true scene.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GraspTrial {
    /// Suite index of the scene.
    pub scene_index: u64,
    /// Scene.
    pub scene_id: String,
    /// Domain.
    pub domain: Domain,
    /// Instance.
    pub instance_id: u32,
    /// Category.
    pub category: String,
    /// The view whose prediction was used (the one where the object is most visible).
    pub view: Option<String>,
    /// That prediction's errors.
    pub rot_err_deg: Option<f64>,
    /// Translation error, cm.
    pub trans_err_cm: Option<f64>,
    /// IoU.
    pub iou: Option<f64>,
    /// Set when no grasp of this gripper can take the object (judged from the true box): the object
    /// is listed, not counted as a trial.
    pub ungraspable: Option<String>,
    /// The executed grasp.
    pub grasp: Option<posebench_core::Grasp>,
    /// What it did; `None` when no grasp was executed (see `failure`).
    pub outcome: Option<posebench_core::GraspOutcome>,
    /// Why the trial failed before or during execution (no prediction, no feasible grasp, …).
    pub failure: Option<String>,
}

impl GraspTrial {
    /// Tier 1 success.
    pub fn lifted(&self) -> bool {
        self.outcome.as_ref().is_some_and(|o| o.lifted)
    }
    /// Tier 2 success.
    pub fn held(&self) -> bool {
        self.outcome.as_ref().is_some_and(|o| o.held)
    }
    /// Tier 3 success.
    pub fn survived_tug(&self) -> bool {
        self.outcome.as_ref().is_some_and(|o| o.survived_tug)
    }
}

/// What one scene produced, saved as `scenes/<id>/result.json` as soon as the scene is done, so that
/// an interrupted run resumes and shards merge.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SceneResult {
    /// Scene id.
    pub scene_id: String,
    /// Suite index.
    pub scene_index: u64,
    /// Evaluated objects.
    pub objects: Vec<ObjectResult>,
    /// Objects sent to the predictor.
    pub n_queries: usize,
    /// Predictor time, ms.
    pub predict_ms: f64,
    /// Invalid predictions.
    pub invalid_predictions: usize,
    /// The error, when the scene failed.
    pub error: Option<String>,
    /// Grasp trials (empty when grasps did not run).
    #[serde(default)]
    pub grasps: Vec<GraspTrial>,
    /// Clutter rounds, when they ran.
    #[serde(default)]
    pub clutter: Option<ClutterResult>,
    /// Files of this scene that could not be written (thumbnails), one line each.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
}

/// One evaluated object in one view.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ObjectResult {
    /// The scene's index in the suite (orders results deterministically across shards).
    pub scene_index: u64,
    /// The view's index in the scene.
    pub view_index: usize,
    /// Scene.
    pub scene_id: String,
    /// Domain.
    pub domain: Domain,
    /// Camera.
    pub view: String,
    /// Instance.
    pub instance_id: u32,
    /// Category.
    pub category: String,
    /// Visible fraction.
    pub visib_fract: f64,
    /// Errors, or `None` when the prediction is missing.
    pub rot_err_deg: Option<f64>,
    /// Translation error, cm.
    pub trans_err_cm: Option<f64>,
    /// IoU.
    pub iou: Option<f64>,
    /// Why the prediction is missing.
    pub failure: Option<String>,
}

/// Everything a run produced, before it is written.
pub struct RunResult {
    /// Per object and view.
    pub objects: Vec<ObjectResult>,
    /// Scenes that failed, with the error.
    pub failed_scenes: Vec<(String, String)>,
    /// Predictions the predictor returned but that were not poses (NaN, not a rotation…).
    pub invalid_predictions: usize,
    /// Stage timings, ms.
    pub stage_ms: BTreeMap<&'static str, f64>,
    /// Predictor time per object, ms.
    pub time_ms_per_object: f64,
    /// The render adapter.
    pub adapter: String,
    /// The scenes in this result, in suite order.
    pub scene_ids: Vec<String>,
    /// What the predictor recovered from (restarts, protocol errors).
    pub predictor_events: Vec<String>,
    /// Scenes taken from an earlier, interrupted run (`--resume`).
    pub resumed_scenes: usize,
    /// Grasp trials of every scene, in suite order (empty when grasps did not run).
    pub grasps: Vec<GraspTrial>,
    /// Clutter rounds per scene, in suite order (when they ran).
    pub clutter: Vec<(String, ClutterResult)>,
    /// Files that could not be written (a scene's result, scene or thumbnails), one line each.
    pub warnings: Vec<String>,
    /// Why the run stopped before its last scene (`SIGINT`, `SIGTERM`), with the scenes it had.
    pub interrupted: Option<Interruption>,
}

/// A run stopped early: what stopped it and how far it got.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Interruption {
    /// `SIGINT`, `SIGTERM` or `stop requested`.
    pub cause: String,
    /// Scenes finished (resumed ones included).
    pub scenes_done: usize,
    /// Scenes of the run (its shard).
    pub scenes_total: usize,
}

/// Progress of a run, reported by stage. Every method defaults to nothing (`&()` observes nothing); the
/// CLI implements it with indicatif bars.
pub trait RunObserver: Sync {
    /// A scene was generated and settled (`done` of `total`; called from worker threads).
    fn settled(&self, _scene_id: &str, _done: usize, _total: usize) {}
    /// A scene was rendered, segmented, predicted and scored.
    fn scored(&self, _scene_id: &str, _done: usize, _total: usize) {}
}

impl RunObserver for () {}

/// Runs the suite (or its shard), writing `scenes/<id>/scene.json` and `result.json` into `out` as each
/// scene finishes. Scene generation and settling run in parallel on all cores (rayon); rendering and
/// prediction then go scene by scene on the one adapter. Results are independent of the thread count:
/// every scene has its own seed, and results are ordered by suite index.
pub fn run(
    plan: &SuitePlan,
    renderer: &mut Renderer,
    options: &mut RunOptions,
    out: &Path,
    observer: &dyn RunObserver,
) -> RunResult {
    let mut stage_ms: BTreeMap<&'static str, f64> = BTreeMap::new();
    let specs: Vec<&posebench_scenes::SceneSpec> =
        plan.scenes.iter().filter(|s| options.shard.is_none_or(|(i, n)| s.index % n == i)).collect();
    let result_path = |id: &str| out.join("scenes").join(id).join("result.json");
    let scene_path = |id: &str| out.join("scenes").join(id).join("scene.json");
    // A finished scene has its result and its scene file (the scene file read to be sure it is whole).
    let load = |id: &str| -> Option<SceneResult> {
        let r = serde_json::from_slice(&std::fs::read(result_path(id)).ok()?).ok()?;
        serde_json::from_slice::<Scene>(&std::fs::read(scene_path(id)).ok()?).ok()?;
        Some(r)
    };
    let mut done: BTreeMap<u64, SceneResult> = BTreeMap::new();
    if options.resume {
        for spec in &specs {
            if let Some(r) = load(&spec.scene_id).filter(|r| r.error.is_none()) {
                done.insert(spec.index, r);
            }
        }
    }
    let resumed = done.len();
    let todo: Vec<&&posebench_scenes::SceneSpec> =
        specs.iter().filter(|s| !done.contains_key(&s.index)).collect();
    let settled = std::sync::atomic::AtomicUsize::new(resumed);
    let mut warnings = Vec::new();
    let write = |path: &Path, bytes: Vec<u8>, warnings: &mut Vec<String>| {
        if let Err(e) = crate::fsutil::write_atomic(path, &bytes) {
            tracing::error!("{}: cannot write: {e}", path.display());
            warnings.push(format!("{}: cannot write: {e}", path.display()));
        }
    };
    // Scenes are generated and settled a batch at a time (two per worker thread), so that memory
    // stays flat however long the suite is, and a stop request waits for one batch at most.
    let batch = 2 * rayon::current_num_threads().max(1);
    let mut finished = resumed;
    'batches: for chunk in todo.chunks(batch) {
        if options.stop.is_set() {
            break;
        }
        let t = Instant::now();
        let generated: Vec<Result<Scene, String>> = chunk
            .par_iter()
            .map(|spec| {
                let r =
                    generate_scene(spec, &plan.catalog, &SettleParams::default()).map_err(|e| e.to_string());
                let k = settled.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                observer.settled(&spec.scene_id, k, specs.len());
                r
            })
            .collect();
        *stage_ms.entry("scenes+settle").or_default() += t.elapsed().as_secs_f64() * 1e3;
        for (spec, scene) in chunk.iter().zip(generated) {
            if options.stop.is_set() {
                break 'batches;
            }
            let result = match scene {
                Ok(scene) => {
                    let r = run_scene(plan, renderer, options, spec, &scene, out, &mut stage_ms);
                    write(
                        &scene_path(&scene.scene_id),
                        serde_json::to_vec_pretty(&scene).unwrap_or_default(),
                        &mut warnings,
                    );
                    r
                }
                Err(e) => SceneResult {
                    scene_id: spec.scene_id.clone(),
                    scene_index: spec.index,
                    objects: Vec::new(),
                    n_queries: 0,
                    predict_ms: 0.0,
                    invalid_predictions: 0,
                    error: Some(e),
                    grasps: Vec::new(),
                    clutter: None,
                    warnings: Vec::new(),
                },
            };
            write(
                &result_path(&spec.scene_id),
                serde_json::to_vec_pretty(&result).unwrap_or_default(),
                &mut warnings,
            );
            finished += 1;
            tracing::info!(
                scene_id = %spec.scene_id,
                objects = result.objects.len(),
                error = result.error.as_deref().unwrap_or(""),
                "scene {finished} of {} done",
                specs.len()
            );
            observer.scored(&spec.scene_id, finished, specs.len());
            done.insert(spec.index, result);
        }
    }
    let predictor_events = match &options.predictor {
        PredictorChoice::Registry(p) => p.events(),
        PredictorChoice::Oracle(_) => Vec::new(),
    };
    let mut result = combine(done.into_values().collect(), renderer.adapter_name());
    result.stage_ms.extend(stage_ms);
    result.predictor_events = predictor_events;
    result.resumed_scenes = resumed;
    result.warnings.extend(warnings);
    if finished < specs.len() {
        result.interrupted = Some(Interruption {
            cause: options.stop.cause(),
            scenes_done: finished,
            scenes_total: specs.len(),
        });
    }
    result
}

/// Joins per-scene results (from one run, a resumed run, or several shards) in suite order.
pub fn combine(mut scenes: Vec<SceneResult>, adapter: String) -> RunResult {
    scenes.sort_by_key(|s| s.scene_index);
    let mut objects: Vec<ObjectResult> = scenes.iter().flat_map(|s| s.objects.iter().cloned()).collect();
    objects.sort_by(|a, b| {
        (a.scene_index, a.view_index, a.instance_id).cmp(&(b.scene_index, b.view_index, b.instance_id))
    });
    let (queries, ms): (usize, f64) =
        scenes.iter().fold((0, 0.0), |(q, m), s| (q + s.n_queries, m + s.predict_ms));
    RunResult {
        objects,
        failed_scenes: scenes
            .iter()
            .filter_map(|s| s.error.clone().map(|e| (s.scene_id.clone(), e)))
            .collect(),
        invalid_predictions: scenes.iter().map(|s| s.invalid_predictions).sum(),
        stage_ms: BTreeMap::new(),
        time_ms_per_object: if queries > 0 { ms / queries as f64 } else { 0.0 },
        adapter,
        scene_ids: scenes.iter().map(|s| s.scene_id.clone()).collect(),
        predictor_events: Vec::new(),
        resumed_scenes: 0,
        grasps: scenes.iter().flat_map(|s| s.grasps.iter().cloned()).collect(),
        clutter: scenes.iter().filter_map(|s| s.clutter.clone().map(|c| (s.scene_id.clone(), c))).collect(),
        warnings: scenes.iter().flat_map(|s| s.warnings.iter().cloned()).collect(),
        interrupted: None,
    }
}

fn run_scene(
    plan: &SuitePlan,
    renderer: &mut Renderer,
    options: &mut RunOptions,
    spec: &posebench_scenes::SceneSpec,
    scene: &Scene,
    out_dir: &Path,
    stage_ms: &mut BTreeMap<&'static str, f64>,
) -> SceneResult {
    let mut add = |stage: &'static str, t: Instant| {
        *stage_ms.entry(stage).or_default() += t.elapsed().as_secs_f64() * 1e3
    };
    let mut out = SceneResult {
        scene_id: scene.scene_id.clone(),
        scene_index: spec.index,
        objects: Vec::new(),
        n_queries: 0,
        predict_ms: 0.0,
        invalid_predictions: 0,
        error: None,
        grasps: Vec::new(),
        clutter: None,
        warnings: Vec::new(),
    };
    let t = Instant::now();
    let views = SceneAssets::resolve(scene, &plan.catalog).and_then(|assets| {
        render_scene(
            renderer,
            scene,
            &assets,
            &RenderParams { resolution: options.resolution, ..Default::default() },
            &options.depth_model,
        )
        .map_err(|e| e.to_string())
    });
    add("render", t);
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
    for (vi, v) in views.iter().enumerate() {
        let t = Instant::now();
        let (w, h) = (v.view.width as usize, v.view.height as usize);
        let seed = view_seed(scene.seed, spec.index, vi);
        let observation = observe(scene, v, &options.segmenter, seed);
        add("segment", t);
        let gt = ground_truth(scene, v);
        let t = Instant::now();
        let predictions = predict(&mut options.predictor, &observation, &gt, seed);
        out.predict_ms += t.elapsed().as_secs_f64() * 1e3;
        out.n_queries += observation.objects.len();
        add("predict", t);
        let t = Instant::now();
        let mut by_query: BTreeMap<u32, Result<posebench_core::PoseEstimate, PredictError>> = BTreeMap::new();
        for (q, p) in observation.objects.iter().zip(predictions) {
            let checked = p.and_then(|e| validate(&e).map(|()| e));
            if matches!(checked, Err(PredictError::Invalid { .. })) {
                out.invalid_predictions += 1;
            }
            by_query.insert(q.instance_id, checked);
        }
        if let Some((rec, predictor)) = options.recorder.as_mut() {
            let visible: Vec<&posebench_core::ObjectInstance> = scene
                .objects
                .iter()
                .filter(|o| v.view.visib_fract.get(&o.instance_id).copied().unwrap_or(0.0) >= MIN_VISIB_FRACT)
                .collect();
            let truth: Vec<crate::recording::BoxMarker<'_>> = visible
                .iter()
                .map(|o| {
                    let (p, s) = &gt[&o.instance_id];
                    crate::recording::BoxMarker {
                        camera_from_object: p,
                        size_m: s,
                        id: format!("{}", o.instance_id),
                    }
                })
                .collect();
            let predicted: Vec<crate::recording::BoxMarker<'_>> = by_query
                .values()
                .flatten()
                .map(|e| crate::recording::BoxMarker {
                    camera_from_object: &e.camera_from_object,
                    size_m: &e.size_m,
                    id: format!("{}", e.instance_id),
                })
                .collect();
            if let Err(e) = rec.frame(
                &scene.scene_id,
                &v.camera.name,
                &v.camera.intrinsics,
                &v.camera.world_from_camera,
                &v.view.rgb_hxwx3,
                &observation.depth_hxw_m,
                &truth,
                predictor,
                &predicted,
            ) {
                tracing::error!("{e}");
            }
        }
        // A thumbnail for the HTML report: ground truth green, predictions red.
        let mut picture = v.view.rgb_hxwx3.clone();
        for o in &scene.objects {
            if v.view.visib_fract.get(&o.instance_id).copied().unwrap_or(0.0) >= MIN_VISIB_FRACT {
                let (p, sz) = gt[&o.instance_id];
                crate::html::draw_box(&mut picture, &v.camera.intrinsics, &p, &sz, [40, 220, 60]);
            }
        }
        for e in by_query.values().flatten() {
            crate::html::draw_box(
                &mut picture,
                &v.camera.intrinsics,
                &e.camera_from_object,
                &e.size_m,
                [230, 40, 40],
            );
        }
        let depth_rgb = crate::html::depth_picture(&observation.depth_hxw_m);
        let mask_rgb = crate::html::mask_picture(&v.view.instance_hxw);
        for (suffix, img) in [("thumb", &picture), ("depth_thumb", &depth_rgb), ("mask_thumb", &mask_rgb)] {
            let (small, sw, sh) = crate::html::downscale(img, w, h, 4);
            if let Ok(bytes) = crate::images::rgb_png_bytes(sw as u32, sh as u32, &small) {
                let file = out_dir
                    .join("scenes")
                    .join(&scene.scene_id)
                    .join(format!("{}_{suffix}.png", v.camera.name));
                if let Err(e) = crate::fsutil::write_atomic(&file, &bytes) {
                    tracing::warn!("{}: cannot write: {e}", file.display());
                    out.warnings.push(format!("{}: cannot write: {e}", file.display()));
                }
            }
        }
        // Evaluate every sufficiently visible object; a missed one is a missing prediction.
        let mut visible_px = BTreeMap::<u32, usize>::new();
        for &i in &v.view.instance_hxw {
            *visible_px.entry(i).or_default() += 1;
        }
        for o in &scene.objects {
            let vf = v.view.visib_fract.get(&o.instance_id).copied().unwrap_or(0.0);
            if vf < MIN_VISIB_FRACT
                || visible_px.get(&o.instance_id).copied().unwrap_or(0) < MIN_VISIBLE_PIXELS
            {
                continue;
            }
            let (gt_pose, gt_size) = gt[&o.instance_id];
            let gt_box = posebench_core::OrientedBox { pose: gt_pose, size_m: gt_size };
            let (errors, failure) = match by_query.get(&o.instance_id) {
                Some(Ok(e)) => {
                    let pred = posebench_core::OrientedBox { pose: e.camera_from_object, size_m: e.size_m };
                    (Some(instance_errors(&gt_box, &pred, o.symmetry, RotErrorKind::Benchmark)), None)
                }
                Some(Err(e)) => (None, Some(e.to_string())),
                None => (None, Some("not segmented".to_owned())),
            };
            out.objects.push(ObjectResult {
                scene_index: spec.index,
                view_index: vi,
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
            if options.grasp.is_some()
                && let Some(Ok(e)) = by_query.get(&o.instance_id)
                && grasp_inputs.get(&o.instance_id).is_none_or(|g| vf > g.visib_fract)
            {
                grasp_inputs.insert(
                    o.instance_id,
                    GraspInput {
                        visib_fract: vf,
                        view_index: vi,
                        world_from_object: v.camera.world_from_camera.compose(&e.camera_from_object),
                        size_m: e.size_m,
                        result: out.objects.len() - 1,
                    },
                );
            }
        }
        if options.grasp.is_some() {
            clouds.push(world_cloud(&observation));
        }
        add("metrics", t);
    }
    if let Some(settings) = &options.grasp {
        let t = Instant::now();
        out.grasps =
            grasp_trials(plan, scene, spec.index, &out.objects, &grasp_inputs, &clouds, &views, settings);
        add("grasp", t);
        if settings.clutter {
            let t = Instant::now();
            out.clutter = Some(clutter_rounds(plan, renderer, options, spec, scene, &settings.clone()));
            add("clutter", t);
        }
    }
    out
}

/// VGN-style clutter removal on one scene: each round renders the current scene, predicts, plans a
/// grasp for every predicted object from the main view, executes the best-scoring one, takes out what
/// was lifted and settles the rest again; until nothing graspable is left, no grasp is feasible, or
/// two grasps fail in a row.
fn clutter_rounds(
    plan: &SuitePlan,
    renderer: &mut Renderer,
    options: &mut RunOptions,
    spec: &posebench_scenes::SceneSpec,
    scene: &Scene,
    settings: &GraspSettings,
) -> ClutterResult {
    let g = &settings.gripper;
    let graspable = |s: &Scene| -> Vec<u32> {
        s.objects
            .iter()
            .filter(|o| crate::grasp::ungraspable(o, g, &[], settings.params.pre_grasp_m).is_none())
            .map(|o| o.instance_id)
            .collect()
    };
    let start = graspable(scene);
    let mut result = ClutterResult { n_graspable: start.len(), cleared: 0, rounds: Vec::new() };
    let mut current = scene.clone();
    let mut failed_in_a_row = 0;
    let fail = |result: &mut ClutterResult, why: String| {
        result.rounds.push(ClutterRound {
            instance_id: None,
            category: None,
            lifted: false,
            failure: Some(why),
        });
    };
    for round in 0..scene.objects.len() + 2 {
        if failed_in_a_row >= 2 || !graspable(&current).iter().any(|id| start.contains(id)) {
            break;
        }
        let views = SceneAssets::resolve(&current, &plan.catalog).and_then(|assets| {
            render_scene(
                renderer,
                &current,
                &assets,
                &RenderParams { resolution: options.resolution, ..Default::default() },
                &options.depth_model,
            )
            .map_err(|e| e.to_string())
        });
        let Some(v) = views.as_ref().ok().and_then(|v| v.first()) else {
            fail(&mut result, format!("render failed: {}", views.err().unwrap_or_default()));
            break;
        };
        let seed = scene.seed ^ (spec.index << 20) ^ (0xC1u64 << 32) ^ round as u64;
        let observation = observe(&current, v, &options.segmenter, seed);
        let predictions = predict(&mut options.predictor, &observation, &ground_truth(&current, v), seed);
        let cloud = world_cloud(&observation);
        let mut best: Option<(u32, posebench_core::Grasp)> = None;
        for (q, p) in observation.objects.iter().zip(predictions) {
            let Ok(e) = p.and_then(|e| validate(&e).map(|()| e)) else { continue };
            let world_from_object = v.camera.world_from_camera.compose(&e.camera_from_object);
            let planned =
                crate::grasp::plan(&world_from_object, &e.size_m, &cloud, g, settings.params.pre_grasp_m);
            if let Some(top) = planned.grasps.into_iter().next()
                && best.as_ref().is_none_or(|(_, b)| top.score > b.score)
            {
                best = Some((q.instance_id, top));
            }
        }
        let Some((id, grasp)) = best else {
            fail(&mut result, "no feasible grasp for any predicted object".into());
            break;
        };
        let category = current.objects.iter().find(|o| o.instance_id == id).map(|o| o.category.clone());
        let executed = GraspWorld::from_scene(&current, &plan.catalog)
            .and_then(|w| w.execute_with_poses(id, &grasp, g, &settings.params));
        let (outcome, moved) = match executed {
            Ok(x) => x,
            Err(e) => {
                fail(&mut result, e.to_string());
                break;
            }
        };
        let lifted = outcome.lifted;
        if lifted && start.contains(&id) {
            result.cleared += 1;
        }
        failed_in_a_row = if lifted { 0 } else { failed_in_a_row + 1 };
        result.rounds.push(ClutterRound {
            instance_id: Some(id),
            category,
            lifted,
            failure: outcome.failure,
        });
        match posebench_scenes::grasp::resettle(&current, &plan.catalog, &moved, lifted.then_some(id)) {
            Ok(next) => current = next,
            Err(e) => {
                fail(&mut result, e.to_string());
                break;
            }
        }
    }
    result
}

/// The seed of view `view` of the scene at suite index `scene_index`: the segmenter's and the
/// predictor's for that view, in `run` and in `posebench sensors` alike.
pub fn view_seed(scene_seed: u64, scene_index: u64, view: usize) -> u64 {
    scene_seed ^ (scene_index << 20) ^ view as u64
}

/// The segmenter's masks of a rendered view and what the predictor is given.
pub(crate) fn observe(
    scene: &Scene,
    v: &crate::render_scene::SceneView,
    segmenter: &SegmenterModel,
    seed: u64,
) -> Observation {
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
fn ground_truth(scene: &Scene, v: &crate::render_scene::SceneView) -> GroundTruth {
    let camera_from_world = v.camera.world_from_camera.inverse();
    scene
        .objects
        .iter()
        .map(|o| (o.instance_id, (camera_from_world.compose(&o.world_from_object), o.size_m)))
        .collect()
}

fn predict(
    predictor: &mut PredictorChoice,
    observation: &Observation,
    gt: &GroundTruth,
    seed: u64,
) -> Vec<Result<posebench_core::PoseEstimate, PredictError>> {
    match predictor {
        PredictorChoice::Oracle(noise) => Oracle::new(gt.clone(), *noise, seed).predict(observation),
        PredictorChoice::Registry(p) => p.predict(observation),
    }
}

/// What the grasp planner gets for one object: its prediction in the view where it is most visible.
struct GraspInput {
    visib_fract: f64,
    view_index: usize,
    world_from_object: posebench_core::Pose,
    size_m: nalgebra::Vector3<f64>,
    /// Index of the matching [`ObjectResult`].
    result: usize,
}

/// The observed depth as world points (every second pixel in each direction).
fn world_cloud(observation: &Observation) -> Vec<nalgebra::Vector3<f64>> {
    let k = &observation.intrinsics;
    let (w, h) = (k.width_px as usize, k.height_px as usize);
    let mut out = Vec::with_capacity(w * h / 4);
    for v in (0..h).step_by(2) {
        for u in (0..w).step_by(2) {
            let z = f64::from(observation.depth_hxw_m[v * w + u]);
            if z.is_finite() && z > 0.0 {
                let p = k.backproject(u as f64, v as f64, z);
                out.push(observation.world_from_camera.transform_point(&p).coords);
            }
        }
    }
    out
}

/// Plans and executes one grasp per evaluated object of a scene (in parallel), each in a fresh copy of
/// the true settled scene.
#[allow(clippy::too_many_arguments)]
fn grasp_trials(
    plan: &SuitePlan,
    scene: &Scene,
    scene_index: u64,
    results: &[ObjectResult],
    inputs: &BTreeMap<u32, GraspInput>,
    clouds: &[Vec<nalgebra::Vector3<f64>>],
    views: &[crate::render_scene::SceneView],
    settings: &GraspSettings,
) -> Vec<GraspTrial> {
    let evaluated: std::collections::BTreeSet<u32> = results.iter().map(|r| r.instance_id).collect();
    let world = GraspWorld::from_scene(scene, &plan.catalog);
    scene
        .objects
        .par_iter()
        .filter(|o| evaluated.contains(&o.instance_id))
        .map(|o| {
            let input = inputs.get(&o.instance_id);
            let r = input.map(|i| &results[i.result]);
            let mut trial = GraspTrial {
                scene_index,
                scene_id: scene.scene_id.clone(),
                domain: scene.domain,
                instance_id: o.instance_id,
                category: o.category.clone(),
                view: input.map(|i| views[i.view_index].camera.name.clone()),
                rot_err_deg: r.and_then(|r| r.rot_err_deg),
                trans_err_cm: r.and_then(|r| r.trans_err_cm),
                iou: r.and_then(|r| r.iou),
                ungraspable: None,
                grasp: None,
                outcome: None,
                failure: None,
            };
            // Judged from the true box, against the cloud of the view the prediction comes from (or
            // the first view when there is no prediction).
            let cloud = &clouds[input.map_or(0, |i| i.view_index)];
            trial.ungraspable =
                crate::grasp::ungraspable(o, &settings.gripper, cloud, settings.params.pre_grasp_m);
            if trial.ungraspable.is_some() {
                return trial;
            }
            let Some(input) = input else {
                trial.failure = Some("no valid prediction in any view".into());
                return trial;
            };
            let planned = crate::grasp::plan(
                &input.world_from_object,
                &input.size_m,
                &clouds[input.view_index],
                &settings.gripper,
                settings.params.pre_grasp_m,
            );
            let Some(best) = planned.grasps.first() else {
                trial.failure = Some(format!("no feasible grasp: {}", planned.rejected.join("; ")));
                return trial;
            };
            trial.grasp = Some(best.clone());
            match world.as_ref().map_err(|e| e.to_string()).and_then(|w| {
                w.execute(o.instance_id, best, &settings.gripper, &settings.params).map_err(|e| e.to_string())
            }) {
                Ok(outcome) => trial.outcome = Some(outcome),
                Err(e) => trial.failure = Some(e),
            }
            trial
        })
        .collect()
}

/// Whether a bootstrap of these objects resamples scenes (every domain has at least two) rather than
/// objects (a domain with one scene shows no scene-to-scene variation).
pub(crate) fn resample_by_scene(objects: &[ObjectResult]) -> bool {
    let mut per_domain: BTreeMap<Domain, std::collections::BTreeSet<&str>> = BTreeMap::new();
    for o in objects {
        per_domain.entry(o.domain).or_default().insert(&o.scene_id);
    }
    per_domain.values().all(|s| s.len() >= 2)
}

/// A run's missing-prediction policy, from the text of its `config.resolved.toml` (`fail` unless it
/// says `Drop`).
pub fn missing_policy_in(resolved_toml: &str) -> MissingPolicy {
    if resolved_toml.contains("missing = \"Drop\"") { MissingPolicy::Drop } else { MissingPolicy::Fail }
}

/// The aggregation's records of evaluated objects (a missing error makes a missing prediction).
pub(crate) fn records<'a>(rows: impl Iterator<Item = &'a ObjectResult>) -> Vec<InstanceRecord<String>> {
    rows.map(|r| InstanceRecord {
        class: r.category.clone(),
        errors: match (r.rot_err_deg, r.trans_err_cm, r.iou) {
            (Some(d), Some(c), Some(i)) => Some(PoseErrors { rot_err_deg: d, trans_err_cm: c, iou: i }),
            _ => None,
        },
        detect_score: None,
    })
    .collect()
}

/// `metrics.json`: `summary` (the score keys plus `time_ms_per_object`, `n_objects`, `n_missing`),
/// `per_domain` and `per_category` (each a map to the same keys). With `bootstrap > 0` resamples,
/// each of them also has `intervals_95` (the headline keys → `[lo, hi]`, `null` where undefined),
/// from a scene-level bootstrap stratified by domain (object level when a domain has one scene),
/// and a top-level `bootstrap` says how.
pub fn metrics_json(result: &RunResult, missing: MissingPolicy, bootstrap: usize) -> serde_json::Value {
    let opts = AggregateOptions { missing, gt_counts: None };
    let with_counts = |summary: &Summary, n: usize, n_missing: usize, time: f64| {
        let mut v = serde_json::to_value(summary).unwrap_or_default();
        if let Some(o) = v.as_object_mut() {
            o.insert("time_ms_per_object".into(), time.into());
            o.insert("n_objects".into(), n.into());
            o.insert("n_missing".into(), n_missing.into());
        }
        v
    };
    let all = records(result.objects.iter());
    let overall = aggregate(&all, &opts);
    let n_missing = |rs: &[InstanceRecord<String>]| rs.iter().filter(|r| r.errors.is_none()).count();
    // Scenes are the resampled unit (objects of one scene share its layout and cameras); domains are
    // strata, as a suite fixes its scenes per domain. A domain with a single scene cannot show
    // scene-to-scene variation, so then objects are the unit (`bootstrap.unit` says which).
    let b_opts = BootstrapOptions { resamples: bootstrap, ..BootstrapOptions::default() };
    let domain_index = |d: Domain| Domain::ALL.iter().position(|x| *x == d).unwrap_or(0);
    let by_scene = resample_by_scene(&result.objects);
    let intervals = (bootstrap > 0 && !all.is_empty()).then(|| {
        let mut scene_index: BTreeMap<&str, usize> = BTreeMap::new();
        let mut stratum = Vec::new();
        let cluster: Vec<usize> = result
            .objects
            .iter()
            .enumerate()
            .map(|(i, o)| {
                if !by_scene {
                    stratum.push(domain_index(o.domain));
                    return i;
                }
                let next = scene_index.len();
                *scene_index.entry(o.scene_id.as_str()).or_insert_with(|| {
                    stratum.push(domain_index(o.domain));
                    next
                })
            })
            .collect();
        // Dense stratum numbers, in domain order.
        let present: Vec<usize> = {
            let mut v = stratum.clone();
            v.sort_unstable();
            v.dedup();
            v
        };
        let dense: Vec<usize> =
            stratum.iter().map(|s| present.iter().position(|p| p == s).unwrap_or(0)).collect();
        let iv = bootstrap_intervals(&all, &cluster, &dense, &opts, &b_opts);
        let per_domain: BTreeMap<String, Intervals> = present
            .iter()
            .zip(iv.per_stratum.iter())
            .map(|(&d, i)| (Domain::ALL[d].to_string(), i.clone()))
            .collect();
        (iv, per_domain)
    });
    let attach = |v: &mut serde_json::Value, iv: Option<&Intervals>| {
        if let (Some(o), Some(iv)) = (v.as_object_mut(), iv) {
            o.insert("intervals_95".into(), serde_json::to_value(iv).unwrap_or_default());
        }
    };
    let mut per_domain = serde_json::Map::new();
    for d in Domain::ALL {
        let rs = records(result.objects.iter().filter(|o| o.domain == d));
        if rs.is_empty() {
            continue;
        }
        let a = aggregate(&rs, &opts);
        let mut v =
            with_counts(&Summary::from(&a.class_means), rs.len(), n_missing(&rs), result.time_ms_per_object);
        attach(&mut v, intervals.as_ref().and_then(|(_, pd)| pd.get(&d.to_string())));
        per_domain.insert(d.to_string(), v);
    }
    let mut per_category = serde_json::Map::new();
    for (cat, m) in &overall.per_class {
        let rs: Vec<_> = all.iter().filter(|r| &r.class == cat).cloned().collect();
        let mut v = with_counts(&Summary::from(m), rs.len(), n_missing(&rs), result.time_ms_per_object);
        attach(&mut v, intervals.as_ref().and_then(|(iv, _)| iv.per_class.get(cat)));
        per_category.insert(cat.clone(), v);
    }
    let mut summary = with_counts(
        &Summary::from(&overall.class_means),
        all.len(),
        n_missing(&all),
        result.time_ms_per_object,
    );
    attach(&mut summary, intervals.as_ref().map(|(iv, _)| &iv.overall));
    let mut out = serde_json::json!({
        "summary": summary,
        "per_domain": per_domain,
        "per_category": per_category,
    });
    if intervals.is_some() {
        out["bootstrap"] = serde_json::json!({
            "resamples": b_opts.resamples,
            "seed": b_opts.seed,
            "level": b_opts.level,
            "unit": if by_scene { "scene" } else { "object" },
            "strata": "domain",
            "method": "percentile",
        });
    }
    if !result.grasps.is_empty() {
        out["grasp"] = grasp_json(&result.grasps);
        if !result.clutter.is_empty() {
            let (n, k): (usize, usize) =
                result.clutter.iter().fold((0, 0), |(n, k), (_, c)| (n + c.n_graspable, k + c.cleared));
            out["grasp"]["percent_cleared"] =
                serde_json::json!(if n > 0 { 100.0 * k as f64 / n as f64 } else { 0.0 });
            out["grasp"]["clutter"] = serde_json::json!({
                "n_graspable": n,
                "cleared": k,
                "rounds": result.clutter.iter().map(|(_, c)| c.rounds.len()).sum::<usize>(),
                "per_scene": result.clutter.iter().map(|(id, c)| serde_json::json!({
                    "scene_id": id, "n_graspable": c.n_graspable, "cleared": c.cleared, "rounds": c.rounds,
                })).collect::<Vec<_>>(),
            });
        }
    }
    out
}

/// Rotation-error bin edges of the grasp-versus-error table, degrees (the last bin is open).
pub const GRASP_ROT_BINS_DEG: [f64; 6] = [0.0, 5.0, 10.0, 20.0, 45.0, 90.0];
/// Translation-error bin edges, cm (the last bin is open).
pub const GRASP_TRANS_BINS_CM: [f64; 6] = [0.0, 1.0, 2.0, 3.0, 5.0, 10.0];

/// The `grasp` section of `metrics.json`: success per tier with 95 % Wilson intervals over the
/// graspable objects, the ungraspable ones listed with their reason, and success against pose error.
pub fn grasp_json(trials: &[GraspTrial]) -> serde_json::Value {
    use posebench_core::wilson_ci95;
    use serde_json::json;
    let counted: Vec<&GraspTrial> = trials.iter().filter(|t| t.ungraspable.is_none()).collect();
    let n = counted.len();
    let tier = |f: &dyn Fn(&GraspTrial) -> bool| {
        let k = counted.iter().filter(|t| f(t)).count();
        json!({
            "n_success": k,
            "rate": if n > 0 { k as f64 / n as f64 } else { 0.0 },
            "ci95": wilson_ci95(k, n),
        })
    };
    let lifted = counted.iter().filter(|t| t.lifted()).count();
    let binned = |edges: &[f64], value: &dyn Fn(&GraspTrial) -> Option<f64>| {
        let mut rows = Vec::new();
        for (i, lo) in edges.iter().enumerate() {
            let hi = edges.get(i + 1).copied();
            let in_bin: Vec<&&GraspTrial> = counted
                .iter()
                .filter(|t| value(t).is_some_and(|v| v >= *lo && hi.is_none_or(|h| v < h)))
                .collect();
            let k = in_bin.iter().filter(|t| t.lifted()).count();
            rows.push(json!({
                "from": lo,
                "to": hi,
                "n_trials": in_bin.len(),
                "lifted": k,
                "rate": if in_bin.is_empty() { serde_json::Value::Null } else { json!(k as f64 / in_bin.len() as f64) },
                "ci95": wilson_ci95(k, in_bin.len()),
            }));
        }
        rows
    };
    let mut per_category = serde_json::Map::new();
    for t in &counted {
        let e = per_category.entry(t.category.clone()).or_insert_with(|| json!({"n_trials": 0, "lifted": 0}));
        e["n_trials"] = json!(e["n_trials"].as_u64().unwrap_or(0) + 1);
        e["lifted"] = json!(e["lifted"].as_u64().unwrap_or(0) + u64::from(t.lifted()));
    }
    let mut failures = BTreeMap::<String, usize>::new();
    for t in &counted {
        let stage = match (&t.failure, &t.outcome) {
            (Some(f), _) if f.starts_with("no feasible grasp") => "no feasible grasp",
            (Some(_), _) => "no prediction",
            (None, Some(o)) => match o.failure.as_deref().and_then(|f| f.split(':').next()) {
                Some(stage) => match stage {
                    "lift" => "dropped at lift",
                    "hold" => "dropped while holding",
                    _ => "pulled out by the tug",
                },
                None => continue,
            },
            (None, None) => "not executed",
        };
        *failures.entry(stage.to_owned()).or_default() += 1;
    }
    json!({
        "n_trials": n,
        "success_rate": if n > 0 { lifted as f64 / n as f64 } else { 0.0 },
        "success_rate_ci95": wilson_ci95(lifted, n),
        "tiers": {
            "lifted": tier(&|t| t.lifted()),
            "held": tier(&|t| t.held()),
            "survived_tug": tier(&|t| t.survived_tug()),
        },
        "percent_cleared": serde_json::Value::Null,
        "failures": failures,
        "ungraspable": trials.iter().filter_map(|t| t.ungraspable.as_ref().map(|r| json!({
            "scene_id": t.scene_id, "instance_id": t.instance_id, "category": t.category, "reason": r,
        }))).collect::<Vec<_>>(),
        "by_rot_err_deg": binned(&GRASP_ROT_BINS_DEG, &|t| t.rot_err_deg),
        "by_trans_err_cm": binned(&GRASP_TRANS_BINS_CM, &|t| t.trans_err_cm),
        "per_category": per_category,
    })
}

/// Parses `--oracle-noise ROT_DEG,TRANS_M,SIZE_REL`.
pub fn parse_noise(s: &str) -> Result<OracleNoise, String> {
    let parts: Vec<&str> = s.split(',').collect();
    let nums: Result<Vec<f64>, _> = parts.iter().map(|p| p.trim().parse::<f64>()).collect();
    match nums.as_deref() {
        Ok([r, t, sz]) if [*r, *t, *sz].iter().all(|x| x.is_finite() && *x >= 0.0) => {
            Ok(OracleNoise { rot_sigma_deg: *r, trans_sigma_m: *t, size_sigma_rel: *sz })
        }
        _ => Err(format!(
            "--oracle-noise {s:?}: expected ROT_DEG,TRANS_M,SIZE_REL, three non-negative numbers"
        )),
    }
}

/// Parses `--shard I/N` (0 ≤ I < N).
pub fn parse_shard(s: &str) -> Result<(u64, u64), String> {
    let bad = || format!("--shard {s:?}: expected I/N with 0 <= I < N, e.g. 0/3");
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let (i, n): (u64, u64) = (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
    if n == 0 || i >= n {
        return Err(bad());
    }
    Ok((i, n))
}
