//! What a run produced: per object and view ([`ObjectResult`]), per scene ([`SceneResult`], saved
//! as `scenes/<id>/result.json`), per grasp trial, and for the whole run ([`RunResult`]).

use posebench_core::Domain;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// One clutter round.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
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

/// One articulated task on one part (a drawer's front, a door): planned from the part's prediction
/// in the view where it is most visible, executed in the true scene against the fixture's joint.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ArticulatedTrial {
    /// Suite index of the scene.
    pub scene_index: u64,
    /// Scene.
    pub scene_id: String,
    /// Domain.
    pub domain: Domain,
    /// The task.
    pub task: posebench_core::ArticulatedTask,
    /// The part's instance.
    pub instance_id: u32,
    /// The part's category.
    pub category: String,
    /// The view whose prediction was used.
    pub view: Option<String>,
    /// That prediction's rotation error, degrees.
    pub rot_err_deg: Option<f64>,
    /// Translation error, cm.
    pub trans_err_cm: Option<f64>,
    /// Set when the task does not apply to this part as the true scene has it (a door opened
    /// less than 60°, a drawer with no room to open, nothing graspable in the drawer): listed,
    /// not counted as a trial.
    pub not_applicable: Option<String>,
    /// The planned drawer pull.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pull: Option<posebench_core::DrawerPull>,
    /// The planned door push.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub push: Option<posebench_core::DoorPush>,
    /// Drawer then pick: the pick's grasp.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grasp: Option<posebench_core::Grasp>,
    /// What it did; `None` when nothing was executed (see `failure`).
    pub outcome: Option<posebench_core::ArticulatedOutcome>,
    /// Why the trial failed before execution (no prediction, no feasible grasp, …).
    pub failure: Option<String>,
}

impl ArticulatedTrial {
    /// The task's success.
    pub fn success(&self) -> bool {
        self.outcome.as_ref().is_some_and(|o| o.success)
    }
}

impl SceneResult {
    /// The result of a scene before anything of it is known: no objects, no error.
    pub fn new(scene_id: &str, scene_index: u64) -> Self {
        SceneResult {
            scene_id: scene_id.to_owned(),
            scene_index,
            objects: Vec::new(),
            n_queries: 0,
            predict_ms: 0.0,
            invalid_predictions: 0,
            error: None,
            grasps: Vec::new(),
            articulated: Vec::new(),
            clutter: None,
            warnings: Vec::new(),
            stability: Vec::new(),
        }
    }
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
    /// Tier 4 success.
    pub fn transported(&self) -> bool {
        self.outcome.as_ref().is_some_and(|o| o.transported)
    }
    /// Tier 5 success.
    pub fn placed_upright(&self) -> bool {
        self.outcome.as_ref().is_some_and(|o| o.placed_upright)
    }
    /// The gripper of the executed (or planned) grasp.
    pub fn gripper(&self) -> Option<posebench_core::GripperKind> {
        self.grasp.as_ref().map(|g| g.gripper)
    }
    /// Whether the trial passed a tier by name (`lifted`, `held`, `survived_tug`, `transported`,
    /// `placed_upright`).
    pub fn passed(&self, tier: &str) -> bool {
        match tier {
            "lifted" => self.lifted(),
            "held" => self.held(),
            "survived_tug" => self.survived_tug(),
            "transported" => self.transported(),
            "placed_upright" => self.placed_upright(),
            _ => false,
        }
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
    /// Articulated tasks (empty when grasps did not run or the scene has no drawer or door).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub articulated: Vec<ArticulatedTrial>,
    /// Files of this scene that could not be written (thumbnails), one line each.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
    /// Sequence suites: each object's stability over the scene's frames (objects with at least one
    /// pair of consecutive evaluated frames).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stability: Vec<StabilityRow>,
}

/// One object's temporal stability over a scene's sequence (`posebench_metrics::stability`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StabilityRow {
    /// Index of the scene in the suite.
    pub scene_index: u64,
    /// Scene id.
    pub scene_id: String,
    /// Domain.
    pub domain: Domain,
    /// Instance id.
    pub instance_id: u32,
    /// Category.
    pub category: String,
    /// The object's symmetry group (as `metrics` names it).
    pub symmetry: String,
    /// Frames in which it was evaluated with a valid estimate.
    pub frames_estimated: usize,
    /// Its numbers.
    #[serde(flatten)]
    pub stability: posebench_metrics::stability::ObjectStability,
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
    /// Articulated tasks of every scene, in suite order.
    pub articulated: Vec<ArticulatedTrial>,
    /// Clutter rounds per scene, in suite order (when they ran).
    pub clutter: Vec<(String, ClutterResult)>,
    /// Files that could not be written (a scene's result, scene or thumbnails), one line each.
    pub warnings: Vec<String>,
    /// Why the run stopped before its last scene (`SIGINT`, `SIGTERM`), with the scenes it had.
    pub interrupted: Option<Interruption>,
    /// Sequence suites: every object's stability, scene by scene.
    pub stability: Vec<StabilityRow>,
}

/// A run stopped early: what stopped it and how far it got.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Interruption {
    /// `SIGINT`, `SIGTERM` or `stop requested`.
    pub cause: String,
    /// Scenes finished (resumed ones included).
    pub scenes_done: usize,
    /// Scenes of the run (its shard).
    pub scenes_total: usize,
}
