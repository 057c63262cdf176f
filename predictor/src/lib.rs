#![doc = include_str!("../README.md")]
//!
//! Modules: [`oracle`], [`geometric`] (with its plane and rectangle fitting in [`fit`]), [`exec`]
//! (external predictors over the JSON Lines process protocol, `docs/protocol.md`), [`files`] (PNG/NPY),
//! [`flow`] (the OMNI-PoseX-style flow-matching model, candle on the CPU).

pub mod exec;
pub mod files;
pub mod fit;
pub mod flow;
pub mod geometric;
pub mod oracle;
mod registry;
pub mod settings;

pub use registry::{Entry, registry};

use posebench_core::{Observation, PoseEstimate, SequenceFrame};

/// Why a prediction for one object failed. A failure is a value: the run records it and goes on.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PredictError {
    /// Not enough valid depth under the mask.
    #[error("instance {instance_id}: {points} valid depth points under the mask (need {needed})")]
    TooFewPoints {
        /// Instance.
        instance_id: u32,
        /// Points found.
        points: usize,
        /// Points needed.
        needed: usize,
    },
    /// The predictor returned something that is not a pose (NaN, not a rotation, bad size).
    #[error("instance {instance_id}: invalid prediction: {problem}")]
    Invalid {
        /// Instance.
        instance_id: u32,
        /// What is wrong.
        problem: String,
    },
    /// Anything else the predictor reports.
    #[error("instance {instance_id}: {message}")]
    Failed {
        /// Instance.
        instance_id: u32,
        /// Message.
        message: String,
    },
}

/// One object's outcome.
pub type Prediction = Result<PoseEstimate, PredictError>;

/// A pose predictor: one result per queried object, in query order.
pub trait PosePredictor {
    /// The stable id (appears in run folders, recordings and reports).
    fn id(&self) -> &str;

    /// True only for the oracle, which sees ground truth; reports label it.
    fn is_oracle(&self) -> bool {
        false
    }

    /// Estimates every queried object of the observation.
    fn predict(&mut self, observation: &Observation) -> Vec<Prediction>;

    /// Tracking mode: estimates every queried object of one frame of a sequence. Frames of a
    /// sequence come in order (`frame_index` 0 starts one, and ends any state of the one before);
    /// a predictor may keep state between them. The default forgets the sequence and estimates
    /// each frame alone, as [`PosePredictor::predict`].
    fn predict_frame(&mut self, observation: &Observation, frame: &SequenceFrame) -> Vec<Prediction> {
        let _ = frame;
        self.predict(observation)
    }

    /// Problems the predictor recovered from (restarts, protocol errors), for the run's record.
    fn events(&self) -> Vec<String> {
        Vec::new()
    }
}

/// Checks a prediction before it is scored: finite, a proper rotation, positive size.
pub fn validate(p: &PoseEstimate) -> Result<(), PredictError> {
    let invalid = |problem: String| PredictError::Invalid { instance_id: p.instance_id, problem };
    let m = p.camera_from_object.rotation.matrix();
    if let Err(e) = posebench_core::check_rotation(m) {
        return Err(invalid(format!("rotation: {e}")));
    }
    if p.camera_from_object.translation_m.iter().any(|x| !x.is_finite()) {
        return Err(invalid(format!("translation {:?} is not finite", p.camera_from_object.translation_m)));
    }
    if p.size_m.iter().any(|s| !s.is_finite() || *s <= 0.0) {
        return Err(invalid(format!("size {:?} must be finite and positive", p.size_m)));
    }
    if !p.score.is_finite() {
        return Err(invalid(format!("score {} is not finite", p.score)));
    }
    Ok(())
}
