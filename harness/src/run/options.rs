//! What a run is asked to do: the predictor, the sensors, shards and resume, grasps, the per-view
//! sinks, and how it reports progress.

use crate::run::interrupt::StopFlag;
use crate::run::sink::ViewSink;
use posebench_metrics::MissingPolicy;
use posebench_predictor::PosePredictor;
use posebench_predictor::oracle::OracleNoise;
use posebench_render::segmenter::SegmenterModel;
use posebench_render::sensor::DepthModel;
use posebench_scenes::grasp::GraspParams;

/// Which predictor runs.
pub enum PredictorChoice {
    /// The oracle with its noise (labelled oracle in every output).
    Oracle(OracleNoise),
    /// A registry predictor.
    Registry(Box<dyn PosePredictor>),
}

impl PredictorChoice {
    /// The predictor's id (`oracle` for the oracle).
    pub fn id(&self) -> &str {
        match self {
            PredictorChoice::Registry(p) => p.id(),
            PredictorChoice::Oracle(_) => "oracle",
        }
    }

    /// What the predictor recovered from (restarts, protocol errors; none for the oracle).
    pub fn events(&self) -> Vec<String> {
        match self {
            PredictorChoice::Registry(p) => p.events(),
            PredictorChoice::Oracle(_) => Vec::new(),
        }
    }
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
    /// Where each evaluated view goes besides the run folder's thumbnails (the MCAP recorder with
    /// `--record`); finished by the caller after the run.
    pub sinks: Vec<Box<dyn ViewSink>>,
    /// Grasp trials, when enabled (`--grasp` or the suite's `[grasp]` table).
    pub grasp: Option<GraspSettings>,
    /// Set to stop after the scene in flight (Ctrl-C, `SIGTERM`): the run returns what finished.
    pub stop: StopFlag,
}

/// How grasp trials run. `Default`: the standard grippers, franka, the benchmark's trial.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GraspSettings {
    /// The grippers' specifications.
    pub grippers: posebench_core::GripperSet,
    /// Which of them the trials use (`auto`: per object, from its prediction).
    pub choice: posebench_core::GripperChoice,
    /// The simulation of each trial.
    pub params: GraspParams,
    /// Also run clutter rounds (VGN): observe, predict, grasp the best candidate, take out what was
    /// lifted, settle again, until the scene is cleared or two grasps fail in a row.
    pub clutter: bool,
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
