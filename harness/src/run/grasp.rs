//! Grasps from predictions: one trial per evaluated object (planned from its prediction in the view
//! where it is most visible, executed in the true scene), and VGN-style clutter rounds.

use crate::plan::suite::SuitePlan;
use crate::run::observe::{ground_truth, observe, predict, true_clouds, world_cloud};
use crate::run::options::{GraspSettings, RunOptions};
use crate::run::render::{SceneAssets, SceneView, render_scene};
use crate::run::result::{ClutterResult, ClutterRound, GraspTrial, ObjectResult};
use posebench_core::Scene;
use posebench_predictor::validate;
use posebench_render::{RenderParams, Renderer};
use posebench_scenes::grasp::{GraspWorld, Tool};
use rayon::prelude::*;
use std::collections::BTreeMap;

/// VGN-style clutter removal on one scene: each round renders the current scene, predicts, plans a
/// grasp for every predicted object from the main view, executes the best-scoring one, takes out what
/// was lifted and settles the rest again; until nothing graspable is left, no grasp is feasible, or
/// two grasps fail in a row.
pub fn clutter_rounds(
    plan: &SuitePlan,
    renderer: &mut Renderer,
    options: &mut RunOptions,
    spec: &posebench_scenes::SceneSpec,
    scene: &Scene,
    settings: &GraspSettings,
) -> ClutterResult {
    let (set, choice) = (&settings.grippers, settings.choice);
    let graspable = |s: &Scene| -> Vec<u32> {
        s.objects
            .iter()
            .filter(|o| {
                o.attached_to.is_none()
                    && crate::grasp::ungraspable_choice(
                        choice,
                        set,
                        o,
                        &[],
                        settings.params.pre_grasp_m,
                        None,
                    )
                    .is_none()
            })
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
        let v = match views.as_ref().map(|v| v.first()) {
            Ok(Some(v)) => v,
            Ok(None) => {
                fail(
                    &mut result,
                    "no camera view of the scene left (its cameras need objects in view)".into(),
                );
                break;
            }
            Err(e) => {
                fail(&mut result, format!("render failed: {e}"));
                break;
            }
        };
        let seed = scene.seed ^ (spec.index << 20) ^ (0xC1u64 << 32) ^ round as u64;
        let observation = observe(&current, v, &options.segmenter, seed);
        let predictions =
            predict(&mut options.predictor, &observation, &ground_truth(&current, v), seed, None);
        let cloud = world_cloud(&observation);
        let mut best: Option<(u32, posebench_core::Grasp)> = None;
        let free = |id: u32| current.objects.iter().any(|o| o.instance_id == id && o.attached_to.is_none());
        for (q, p) in observation.objects.iter().zip(predictions) {
            let Ok(e) = p.and_then(|e| validate(&e).map(|()| e)) else { continue };
            if !free(q.instance_id) {
                continue;
            }
            let world_from_object = v.camera.world_from_camera.compose(&e.camera_from_object);
            let planned = crate::grasp::plan_choice(
                choice,
                set,
                &world_from_object,
                &e.size_m,
                &cloud,
                settings.params.pre_grasp_m,
            );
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
            .and_then(|w| w.execute_with_poses(id, &grasp, Tool::of(grasp.gripper, set), &settings.params));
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

/// What the grasp planner gets for one object: its prediction in the view where it is most visible.
pub struct GraspInput {
    /// Its visible fraction in that view.
    pub visib_fract: f64,
    /// The view's index in the scene.
    pub view_index: usize,
    /// The prediction, in the world frame.
    pub world_from_object: posebench_core::Pose,
    /// The predicted size, m.
    pub size_m: nalgebra::Vector3<f64>,
    /// Index of the matching [`ObjectResult`].
    pub result: usize,
}

/// Plans and executes one grasp per evaluated object of a scene (in parallel), each in a fresh copy of
/// the true settled scene.
#[allow(clippy::too_many_arguments)]
pub fn grasp_trials(
    plan: &SuitePlan,
    scene: &Scene,
    scene_index: u64,
    results: &[ObjectResult],
    inputs: &BTreeMap<u32, GraspInput>,
    clouds: &[Vec<nalgebra::Vector3<f64>>],
    views: &[SceneView],
    settings: &GraspSettings,
) -> Vec<GraspTrial> {
    let evaluated: std::collections::BTreeSet<u32> = results.iter().map(|r| r.instance_id).collect();
    let world = GraspWorld::from_scene(scene, &plan.catalog);
    let truth_clouds = true_clouds(views, clouds);
    scene
        .objects
        .par_iter()
        // A fixture's part (a drawer's front, a door) is no free object: the articulated tasks act
        // on it.
        .filter(|o| evaluated.contains(&o.instance_id) && o.attached_to.is_none())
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
            // Judged from the true box, against the true (rendered) depth of the view the prediction
            // comes from (or the first view when there is no prediction): which objects get a trial
            // does not move with the sensor model.
            let cloud = &truth_clouds[input.map_or(0, |i| i.view_index)];
            let seals =
                |tcp: &posebench_core::Pose, cup: &posebench_core::SuctionSpec| -> Result<(), String> {
                    let world = world.as_ref().map_err(|e| e.to_string())?;
                    world.seals(o.instance_id, tcp, cup, &settings.params).map_err(|e| e.to_string())?
                };
            trial.ungraspable = crate::grasp::ungraspable_choice(
                settings.choice,
                &settings.grippers,
                o,
                cloud,
                settings.params.pre_grasp_m,
                Some(&seals),
            );
            if trial.ungraspable.is_some() {
                return trial;
            }
            let Some(input) = input else {
                trial.failure = Some("no valid prediction in any view".into());
                return trial;
            };
            // The trial places what it lifts: a grasp that can set the object down upright first,
            // by the prediction's up direction under the category's symmetry (the category is the
            // segmenter's, its symmetry the catalog's).
            let cloud = &clouds[input.view_index];
            let planned = if settings.params.place {
                let up = o.symmetry.nearest_up(&input.world_from_object.rotation);
                crate::grasp::plan_choice_placing(
                    settings.choice,
                    &settings.grippers,
                    &input.world_from_object,
                    &input.size_m,
                    &up,
                    cloud,
                    settings.params.pre_grasp_m,
                )
            } else {
                crate::grasp::plan_choice(
                    settings.choice,
                    &settings.grippers,
                    &input.world_from_object,
                    &input.size_m,
                    cloud,
                    settings.params.pre_grasp_m,
                )
            };
            let Some(best) = planned.grasps.first() else {
                trial.failure = Some(format!("no feasible grasp: {}", planned.rejected.join("; ")));
                return trial;
            };
            trial.grasp = Some(best.clone());
            match world.as_ref().map_err(|e| e.to_string()).and_then(|w| {
                w.execute_with(o.instance_id, best, &settings.grippers, &settings.params)
                    .map_err(|e| e.to_string())
            }) {
                Ok(outcome) => trial.outcome = Some(outcome),
                Err(e) => trial.failure = Some(e),
            }
            trial
        })
        .collect()
}
