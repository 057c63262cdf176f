//! The articulated tasks of a scene: for each evaluated part of an articulated fixture (a
//! `drawer_front`, a `cabinet_door` or `fridge_door`), the task planned from its prediction in the
//! view where it is most visible and executed in the true scene against the joint (see
//! `posebench_scenes::articulated`).
//!
//! - **open_drawer**: a pull planned by [`DrawerPull::plan`] with the Franka hand; applies when the
//!   drawer has room to run out 15 cm.
//! - **drawer_then_pick**: that pull, then a new look at the scene as the pull left it (its own
//!   views and one down into the drawer) and a pick, with the run's gripper choice and from above
//!   only (`grasp::Approaches::FromAbove`: a side approach at the object's height meets the tray's
//!   walls), of an object lying in the drawer from its new prediction; executed in the scene as the
//!   pull left it.
//!   Which drawers count, and which object each picks, is settled on the true scene first
//!   (the rule on `drawer_then_pick`), so it is the same for every predictor. Success: the drawer
//!   opened and the object was lifted. Run in order, with the renderer and the predictor
//!   ([`drawer_then_pick_trials`]).
//! - **close_door**: a push planned by [`DoorPush::plan`] from the door's prediction and the
//!   direction its cabinet's front faces (the workcell's, as the place table's height is); applies
//!   when the door stands open at least 60°.

use crate::plan::suite::SuitePlan;
use crate::run::grasp::GraspInput;
use crate::run::observe::{
    MIN_VISIB_FRACT, MIN_VISIBLE_PIXELS, ground_truth, observe, predict, true_clouds, world_cloud,
};
use crate::run::options::{GraspSettings, RunOptions};
use crate::run::render::{SceneAssets, SceneView, render_cameras};
use crate::run::result::{ArticulatedTrial, ObjectResult};
use nalgebra::Vector3;
use posebench_core::articulated::{DOOR_START_MIN_DEG, DRAWER_OPEN_MIN_M};
use posebench_core::{
    ArticulatedOutcome, ArticulatedTask, DoorPush, DrawerPull, ObjectInstance, Observation, Scene,
};
use posebench_predictor::validate;
use posebench_render::views::{drawer_view, views_for_at};
use posebench_render::{RenderParams, Renderer};
use posebench_scenes::grasp::GraspWorld;
use rayon::prelude::*;
use std::collections::BTreeMap;

/// What a scene's run has when its tasks start: the scene, its evaluated objects' results, each
/// one's prediction in the view where it is most visible, and the views.
pub struct Evaluated<'a> {
    /// The true settled scene.
    pub scene: &'a Scene,
    /// Its suite index.
    pub scene_index: u64,
    /// Its evaluated objects.
    pub results: &'a [ObjectResult],
    /// The predictions the tasks are planned from, by instance.
    pub inputs: &'a BTreeMap<u32, GraspInput>,
    /// The scene's views.
    pub views: &'a [SceneView],
}

impl Evaluated<'_> {
    /// Whether an instance is evaluated.
    fn has(&self, instance_id: u32) -> bool {
        self.results.iter().any(|r| r.instance_id == instance_id)
    }
}

/// A task's trial before it runs: the part, and its prediction's view and errors.
fn blank_trial(ev: &Evaluated<'_>, task: ArticulatedTask, part: &ObjectInstance) -> ArticulatedTrial {
    let input = ev.inputs.get(&part.instance_id);
    let r = input.map(|i| &ev.results[i.result]);
    let (scene, scene_index, views) = (ev.scene, ev.scene_index, ev.views);
    ArticulatedTrial {
        scene_index,
        scene_id: scene.scene_id.clone(),
        domain: scene.domain,
        task,
        instance_id: part.instance_id,
        category: part.category.clone(),
        view: input.map(|i| views[i.view_index].camera.name.clone()),
        rot_err_deg: r.and_then(|r| r.rot_err_deg),
        trans_err_cm: r.and_then(|r| r.trans_err_cm),
        not_applicable: None,
        pull: None,
        push: None,
        grasp: None,
        outcome: None,
        failure: None,
    }
}

/// What a drawer's pull from its prediction did and the world it left (`Err`: it could not be
/// simulated): the pull that `drawer_then_pick` goes on from.
pub type Pulled = Result<(ArticulatedOutcome, GraspWorld), String>;

/// Each drawer's [`Pulled`], by the front's instance.
pub type Pulls = BTreeMap<u32, Pulled>;

/// The open-drawer and close-door tasks of a scene's evaluated parts (in parallel) in `world`, the
/// scene's grasp world; and the pulls, for [`drawer_then_pick_trials`].
pub fn articulated_trials(
    world: &GraspWorld,
    ev: &Evaluated<'_>,
    settings: &GraspSettings,
) -> (Vec<ArticulatedTrial>, Pulls) {
    let scene = ev.scene;
    let parts: Vec<&ObjectInstance> =
        scene.objects.iter().filter(|o| o.attached_to.is_some() && ev.has(o.instance_id)).collect();
    let jobs: Vec<(&posebench_core::ObjectInstance, ArticulatedTask)> = parts
        .iter()
        .flat_map(|o| {
            let tasks: &[ArticulatedTask] = match world.part_joint(o.instance_id) {
                Ok(Some(j)) if j.prismatic => &[ArticulatedTask::OpenDrawer],
                Ok(Some(_)) => &[ArticulatedTask::CloseDoor],
                _ => &[],
            };
            tasks.iter().map(move |&t| (*o, t))
        })
        .collect();
    let done: Vec<(ArticulatedTrial, Option<Pulled>)> = jobs
        .par_iter()
        .map(|&(o, task)| {
            let mut trial = blank_trial(ev, task, o);
            let mut pulled = None;
            run_task(&mut trial, world, o, ev.inputs.get(&o.instance_id), settings, &mut pulled);
            (trial, pulled)
        })
        .collect();
    let mut pulls = Pulls::new();
    let mut trials = Vec::with_capacity(done.len());
    for (trial, pulled) in done {
        if let Some(r) = pulled {
            pulls.insert(trial.instance_id, r);
        }
        trials.push(trial);
    }
    (trials, pulls)
}

/// Runs one task into `trial`; a drawer's pull also leaves what it did and the world it left in
/// `pulled`.
fn run_task(
    trial: &mut ArticulatedTrial,
    world: &GraspWorld,
    part: &ObjectInstance,
    input: Option<&GraspInput>,
    settings: &GraspSettings,
    pulled: &mut Option<Pulled>,
) {
    let id = part.instance_id;
    let joint = match world.part_joint(id) {
        Ok(Some(j)) => j,
        Ok(None) => return trial.not_applicable = Some("its fixture has no joint".into()),
        Err(e) => return trial.failure = Some(e.to_string()),
    };
    // Applicability, from the true scene.
    match trial.task {
        ArticulatedTask::CloseDoor if joint.opening.to_degrees() < DOOR_START_MIN_DEG => {
            trial.not_applicable = Some(format!(
                "the door stands open {:.0}°, under the task's {DOOR_START_MIN_DEG:.0}°",
                joint.opening.to_degrees()
            ));
            return;
        }
        ArticulatedTask::OpenDrawer | ArticulatedTask::DrawerThenPick if joint.room < DRAWER_OPEN_MIN_M => {
            trial.not_applicable = Some(format!(
                "the drawer can run out only {:.1} cm more, under the task's {:.0} cm",
                joint.room * 100.0,
                DRAWER_OPEN_MIN_M * 100.0
            ));
            return;
        }
        _ => {}
    }
    let Some(input) = input else {
        trial.failure = Some("no valid prediction of the part in any view".into());
        return;
    };
    let params = &settings.params;
    match trial.task {
        ArticulatedTask::CloseDoor => {
            let closed = match world.closed_front(id) {
                Ok(Some(c)) => c,
                Ok(None) => return trial.not_applicable = Some("its fixture has no joint".into()),
                Err(e) => return trial.failure = Some(e.to_string()),
            };
            let push = DoorPush::plan(&input.world_from_object, &input.size_m, &closed);
            match world.close_door(id, &push, params) {
                Ok(out) => trial.outcome = Some(out),
                Err(e) => trial.failure = Some(e.to_string()),
            }
            trial.push = Some(push);
        }
        ArticulatedTask::OpenDrawer | ArticulatedTask::DrawerThenPick => {
            let pull = DrawerPull::plan(&input.world_from_object, &input.size_m);
            let r =
                world.open_drawer(id, &pull, &settings.grippers.franka, params).map_err(|e| e.to_string());
            match &r {
                Ok((out, _)) => trial.outcome = Some(out.clone()),
                Err(e) => trial.failure = Some(e.clone()),
            }
            trial.pull = Some(pull);
            *pulled = Some(r);
        }
    }
}

/// The drawer-then-pick task of each evaluated drawer front of a scene, in order (each renders and
/// predicts the scene after its pull).
#[allow(clippy::too_many_arguments)]
pub fn drawer_then_pick_trials(
    plan: &SuitePlan,
    renderer: &mut Renderer,
    options: &mut RunOptions,
    world: &GraspWorld,
    pulls: &Pulls,
    ev: &Evaluated<'_>,
    settings: &GraspSettings,
) -> Vec<ArticulatedTrial> {
    let scene = ev.scene;
    let fronts: Vec<&ObjectInstance> = scene
        .objects
        .iter()
        .filter(|o| o.attached_to.is_some() && ev.has(o.instance_id))
        .filter(|o| matches!(world.part_joint(o.instance_id), Ok(Some(j)) if j.prismatic))
        .collect();
    let mut out = Vec::new();
    for front in fronts {
        let mut trial = blank_trial(ev, ArticulatedTask::DrawerThenPick, front);
        let input = ev.inputs.get(&front.instance_id);
        let pulled = pulls.get(&front.instance_id);
        drawer_then_pick(&mut trial, plan, renderer, options, scene, world, front, input, pulled, settings);
        out.push(trial);
    }
    out
}

/// What the robot sees of a scene after a pull: the scene's own views and a look down into the
/// drawer just opened, each observed through the run's sensors, with its points in the world.
struct Look {
    scene: Scene,
    views: Vec<SceneView>,
    observations: Vec<Observation>,
    clouds: Vec<Vec<Vector3<f64>>>,
}

impl Look {
    fn new(
        plan: &SuitePlan,
        renderer: &mut Renderer,
        options: &RunOptions,
        scene: Scene,
        seed: u64,
    ) -> Result<Look, String> {
        let params = RenderParams { resolution: options.resolution, ..Default::default() };
        let k = params.resolution.intrinsics();
        let mut cameras = views_for_at(&scene, k);
        if let Some(c) = drawer_view(&scene, k)
            && !cameras.iter().any(|v| v.name == c.name)
        {
            cameras.push(c);
        }
        let assets = SceneAssets::resolve(&scene, &plan.catalog)?;
        let views = render_cameras(renderer, &scene, &assets, &params, &options.depth_model, cameras)
            .map_err(|e| format!("render failed: {e}"))?;
        let observations: Vec<Observation> =
            views.iter().map(|v| observe(&scene, v, &options.segmenter, seed)).collect();
        let clouds = observations.iter().map(world_cloud).collect();
        Ok(Look { scene, views, observations, clouds })
    }

    /// The view where instance `i` is most visible, among those where it is evaluated.
    fn best_view(&self, i: u32) -> Option<usize> {
        let f = |v: &SceneView| v.view.visib_fract.get(&i).copied().unwrap_or(0.0);
        self.views
            .iter()
            .enumerate()
            .filter(|(_, v)| {
                f(v) >= MIN_VISIB_FRACT
                    && v.view.instance_hxw.iter().filter(|&&x| x == i).count() >= MIN_VISIBLE_PIXELS
            })
            .max_by(|a, b| f(a.1).total_cmp(&f(b.1)))
            .map(|(k, _)| k)
    }
}

/// Drawer then pick on one front. Whether the task applies, and which object it picks, is settled
/// on the true scene first: the pull planned from the front's **true** pose must open the drawer,
/// and after it some object in the drawer must be in view and graspable by the run's gripper
/// choice from above (true box, and for the cup the true surface, against the view's points): the first such
/// by instance is the target. So the trials counted and their targets are the same for every
/// predictor. Then the task runs from the predictions: the pull from the front's, the pick from the
/// target's in the view where it is most visible after that pull.
#[allow(clippy::too_many_arguments)]
fn drawer_then_pick(
    trial: &mut ArticulatedTrial,
    plan: &SuitePlan,
    renderer: &mut Renderer,
    options: &mut RunOptions,
    scene: &Scene,
    world: &GraspWorld,
    front: &ObjectInstance,
    input: Option<&GraspInput>,
    pulled: Option<&Pulled>,
    settings: &GraspSettings,
) {
    let id = front.instance_id;
    let (set, choice, params) = (&settings.grippers, settings.choice, &settings.params);
    let seed = scene.seed ^ (trial.scene_index << 20) ^ (0xD7u64 << 32) ^ u64::from(id);
    // Into the open drawer the hand comes from above (`Approaches::FromAbove`).
    let pick_plan = |pose: &posebench_core::Pose, size: &Vector3<f64>, cloud: &[Vector3<f64>]| {
        crate::grasp::plan_choice_where(
            choice,
            set,
            pose,
            size,
            cloud,
            params.pre_grasp_m,
            Some(crate::grasp::Approaches::FromAbove),
        )
    };
    // Judged from the true box (from above) and, for the cup, on the true surface of `w`.
    let graspable = |w: &GraspWorld, o: &ObjectInstance, cloud: &[Vector3<f64>]| {
        let seals = |tcp: &posebench_core::Pose, cup: &posebench_core::SuctionSpec| -> Result<(), String> {
            w.seals(o.instance_id, tcp, cup, params).map_err(|e| e.to_string())?
        };
        crate::grasp::ungraspable_choice(choice, set, o, cloud, params.pre_grasp_m, Some(&seals)).is_none()
            && !pick_plan(&o.world_from_object, &o.size_m, cloud).grasps.is_empty()
    };
    match world.part_joint(id) {
        Ok(Some(j)) if j.room < DRAWER_OPEN_MIN_M => {
            trial.not_applicable = Some(format!(
                "the drawer can run out only {:.1} cm more, under the task's {:.0} cm",
                j.room * 100.0,
                DRAWER_OPEN_MIN_M * 100.0
            ));
            return;
        }
        Err(e) => return trial.failure = Some(e.to_string()),
        _ => {}
    }
    // The true scene's answer: the pull from the true pose, a look, the target.
    let truth_pull = DrawerPull::plan(&front.world_from_object, &front.size_m);
    let target =
        match world.open_drawer(id, &truth_pull, &set.franka, params) {
            Ok((o, _)) if !o.success => {
                trial.not_applicable = Some(format!(
                    "even the pull from the front's true pose does not open it: {}",
                    o.failure.as_deref().unwrap_or("")
                ));
                return;
            }
            Ok((_, after)) => match Look::new(plan, renderer, options, after.scene_after(scene), seed) {
                Ok(look) => {
                    // Against the views' true depth, as the grasp trials' label is judged.
                    let truth = true_clouds(&look.views, &look.clouds);
                    after.in_drawer(id).unwrap_or_default().into_iter().find(|&i| {
                        look.scene.objects.iter().find(|o| o.instance_id == i).is_some_and(|o| {
                            look.best_view(i).is_some_and(|k| graspable(&after, o, &truth[k]))
                        })
                    })
                }
                Err(e) => return trial.failure = Some(format!("look: {e}")),
            },
            Err(e) => return trial.failure = Some(e.to_string()),
        };
    let Some(target) = target else {
        trial.not_applicable =
            Some("after the drawer opens, nothing in it is both in view and graspable (true boxes)".into());
        return;
    };
    // From the predictions.
    let Some(input) = input else {
        trial.failure = Some("no valid prediction of the part in any view".into());
        return;
    };
    // The open-drawer task's pull from the same prediction, in the same world: what it did.
    trial.pull = Some(DrawerPull::plan(&input.world_from_object, &input.size_m));
    let (mut out, after) = match pulled {
        Some(Ok((out, after))) => (out.clone(), after),
        Some(Err(e)) => return trial.failure = Some(e.clone()),
        None => return trial.failure = Some("the drawer's pull did not run".into()),
    };
    out.picked = Some((target, false));
    if !out.success {
        out.failure = Some(format!("open: {}", out.failure.as_deref().unwrap_or("did not open")));
        trial.outcome = Some(out);
        return;
    }
    out.success = false;
    let look = match Look::new(plan, renderer, options, after.scene_after(scene), seed) {
        Ok(l) => l,
        Err(e) => {
            out.failure = Some(format!("look again: {e}"));
            trial.outcome = Some(out);
            return;
        }
    };
    let Some(k) = look.best_view(target) else {
        out.failure = Some(format!("look again: instance {target} is not in view after this pull"));
        trial.outcome = Some(out);
        return;
    };
    let (v, observation) = (&look.views[k], &look.observations[k]);
    let predictions = predict(&mut options.predictor, observation, &ground_truth(&look.scene, v), seed, None);
    let estimate = observation
        .objects
        .iter()
        .zip(predictions)
        .find(|(q, _)| q.instance_id == target)
        .and_then(|(_, p)| p.ok())
        .filter(|e| validate(e).is_ok());
    let Some(e) = estimate else {
        out.failure = Some(format!("look again: no valid prediction of instance {target}"));
        trial.outcome = Some(out);
        return;
    };
    let believed = v.camera.world_from_camera.compose(&e.camera_from_object);
    let planned = pick_plan(&believed, &e.size_m, &look.clouds[k]);
    let Some(best) = planned.grasps.first() else {
        out.failure = Some(format!("pick: no feasible grasp: {}", planned.rejected.join("; ")));
        trial.outcome = Some(out);
        return;
    };
    match after.execute_with(target, best, set, params) {
        Ok(g) => {
            out.picked = Some((target, g.lifted));
            out.success = g.lifted;
            out.steps += g.steps;
            if !g.lifted {
                out.failure = Some(format!("pick: {}", g.failure.as_deref().unwrap_or("not lifted")));
            }
        }
        Err(e) => out.failure = Some(format!("pick: {e}")),
    }
    trial.grasp = Some(best.clone());
    trial.outcome = Some(out);
}
