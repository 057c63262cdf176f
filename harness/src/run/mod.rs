//! `posebench run`: scenes → settle → render → segment → predict → metrics, for one suite and one
//! predictor, scene by scene; a failed scene is recorded with its error and the run goes on. The
//! files of the run folder are written from its [`RunResult`] by [`crate::report`].
//!
//! Files: [`options`] (what a run is asked to do), [`result`] (what it produced, per object, scene
//! and run), [`scene`] (one scene's views evaluated), [`observe`] (what a predictor is shown),
//! [`grasp`] (grasp trials and clutter rounds), [`sink`] (per-view outputs: [`recording`] and
//! [`thumbnails`] implement it), [`render`] (a scene through the renderer), [`sequence`] (a sequence suite's camera motion), [`interrupt`] and
//! [`runlock`].

pub mod articulated;
pub mod grasp;
pub mod interrupt;
pub mod observe;
pub mod options;
pub mod recording;
pub mod render;
pub mod result;
pub mod runlock;
pub mod scene;
pub mod sequence;
pub mod sink;
pub mod thumbnails;
pub mod timing;

use crate::plan::suite::SuitePlan;
use options::{RunObserver, RunOptions};
use posebench_core::Scene;
use posebench_render::Renderer;
use posebench_scenes::{SettleParams, generate_scene};
use rayon::prelude::*;
use result::{Interruption, ObjectResult, RunResult, SceneResult};
use scene::run_scene;
use std::collections::BTreeMap;
use std::path::Path;
use thumbnails::ThumbnailWriter;
use timing::{Stage, StageTimes};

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
    let predictor_id = options.predictor.id().to_owned();
    let _run_span =
        tracing::info_span!("run", suite = %plan.config.name, predictor_id = %predictor_id).entered();
    let mut stages = StageTimes::default();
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
    // A scene's own files that cannot be written are the run's warnings (the scene's result cannot
    // carry them: it is one of those files).
    let mut warnings = Vec::new();
    let mut write = |path: &Path, bytes: serde_json::Result<Vec<u8>>| {
        let written = bytes
            .map_err(|e| e.to_string())
            .and_then(|bytes| crate::fsutil::write_atomic(path, &bytes).map_err(|e| e.to_string()));
        if let Err(e) = written {
            tracing::warn!("{}: cannot write: {e}", path.display());
            warnings.push(format!("{}: cannot write: {e}", path.display()));
        }
    };
    let mut thumbnails = ThumbnailWriter::new(out);
    // Scenes are generated and settled a batch at a time (two per worker thread), so that memory
    // stays flat however long the suite is, and a stop request waits for one batch at most.
    let batch = 2 * rayon::current_num_threads().max(1);
    let mut finished = resumed;
    'batches: for chunk in todo.chunks(batch) {
        if options.stop.is_set() {
            break;
        }
        let (generated, _) = stages.time(Stage::ScenesSettle, || {
            chunk
                .par_iter()
                .map(|spec| {
                    let r = generate_scene(spec, &plan.catalog, &SettleParams::default())
                        .map_err(|e| e.to_string());
                    let k = settled.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                    observer.settled(&spec.scene_id, k, specs.len());
                    r
                })
                .collect::<Vec<Result<Scene, String>>>()
        });
        for (spec, scene) in chunk.iter().zip(generated) {
            if options.stop.is_set() {
                break 'batches;
            }
            let _scene_span =
                tracing::info_span!("scene", scene_id = %spec.scene_id, predictor_id = %predictor_id)
                    .entered();
            let result = match scene {
                Ok(scene) => {
                    let r = run_scene(plan, renderer, options, spec, &scene, &mut thumbnails, &mut stages);
                    write(&scene_path(&scene.scene_id), serde_json::to_vec_pretty(&scene));
                    r
                }
                Err(e) => SceneResult { error: Some(e), ..SceneResult::new(&spec.scene_id, spec.index) },
            };
            write(&result_path(&spec.scene_id), serde_json::to_vec_pretty(&result));
            finished += 1;
            match &result.error {
                Some(e) => tracing::warn!("scene {finished} of {} failed: {e}", specs.len()),
                None => {
                    tracing::info!(objects = result.objects.len(), "scene {finished} of {} done", specs.len())
                }
            }
            observer.scored(&spec.scene_id, finished, specs.len());
            done.insert(spec.index, result);
        }
    }
    let predictor_events = options.predictor.events();
    let mut result = combine(done.into_values().collect(), renderer.adapter_name());
    result.stage_ms.extend(stages.into_map());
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
        articulated: scenes.iter().flat_map(|s| s.articulated.iter().cloned()).collect(),
        clutter: scenes.iter().filter_map(|s| s.clutter.clone().map(|c| (s.scene_id.clone(), c))).collect(),
        warnings: scenes.iter().flat_map(|s| s.warnings.iter().cloned()).collect(),
        interrupted: None,
        stability: scenes.iter().flat_map(|s| s.stability.iter().cloned()).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use posebench_core::Domain;

    fn object(scene: u64, view: usize, id: u32) -> ObjectResult {
        ObjectResult {
            scene_index: scene,
            view_index: view,
            scene_id: format!("s{scene}"),
            domain: Domain::Logistics,
            view: format!("cam{view}"),
            instance_id: id,
            category: "box".into(),
            visib_fract: 1.0,
            rot_err_deg: Some(1.0),
            trans_err_cm: Some(1.0),
            iou: Some(0.9),
            failure: None,
        }
    }

    fn scene(index: u64, objects: Vec<ObjectResult>, queries: usize, ms: f64) -> SceneResult {
        SceneResult {
            objects,
            n_queries: queries,
            predict_ms: ms,
            invalid_predictions: 1,
            warnings: vec![format!("w{index}")],
            ..SceneResult::new(&format!("s{index}"), index)
        }
    }

    #[test]
    fn combine_orders_by_suite_index_whatever_order_the_scenes_come_in() {
        let mut failed = scene(1, Vec::new(), 0, 0.0);
        failed.error = Some("settle exploded".into());
        let scenes = vec![
            scene(2, vec![object(2, 1, 5), object(2, 0, 7), object(2, 0, 3)], 3, 30.0),
            failed,
            scene(0, vec![object(0, 0, 2)], 1, 10.0),
        ];
        let r = combine(scenes.clone(), "adapter".into());
        let order: Vec<(u64, usize, u32)> =
            r.objects.iter().map(|o| (o.scene_index, o.view_index, o.instance_id)).collect();
        assert_eq!(order, [(0, 0, 2), (2, 0, 3), (2, 0, 7), (2, 1, 5)]);
        assert_eq!(r.scene_ids, ["s0", "s1", "s2"]);
        assert_eq!(r.failed_scenes, [("s1".to_owned(), "settle exploded".to_owned())]);
        assert_eq!(r.invalid_predictions, 3);
        assert_eq!(r.time_ms_per_object, 10.0, "40 ms over 4 queries");
        assert_eq!(r.warnings, ["w0", "w1", "w2"]);
        assert_eq!(r.adapter, "adapter");
        // The same scenes in another order give the same result.
        let mut reversed = scenes;
        reversed.reverse();
        let again = combine(reversed, "adapter".into());
        assert_eq!(
            serde_json::to_string(&again.objects).unwrap(),
            serde_json::to_string(&r.objects).unwrap()
        );
        // No queries: no time per object (not NaN).
        assert_eq!(combine(Vec::new(), String::new()).time_ms_per_object, 0.0);
    }
}
