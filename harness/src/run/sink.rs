//! Per-view outputs of a run: every evaluated view is handed to each sink (the MCAP recorder, the
//! thumbnail writer) after prediction; a sink's error becomes a warning of the scene and the run goes
//! on.

use crate::run::render::SceneView;
use posebench_core::{Observation, PoseEstimate, Scene, SequenceFrame};
use posebench_predictor::oracle::GroundTruth;

/// One evaluated view, as the sinks see it.
pub struct ViewFrame<'a> {
    /// The scene.
    pub scene: &'a Scene,
    /// The rendered view (camera, RGB, depth, instance ids, visible fractions).
    pub view: &'a SceneView,
    /// What the predictor was given (the sensor's depth, the segmenter's masks).
    pub observation: &'a Observation,
    /// Every object's true `camera_from_object` and size in this view.
    pub truth: &'a GroundTruth,
    /// The predictor's valid estimates, in query order.
    pub predictions: Vec<&'a PoseEstimate>,
    /// Sequence suites: where this view is in its scene's sequence.
    pub sequence: Option<&'a SequenceFrame>,
}

/// Takes the views of a run one at a time.
pub trait ViewSink: Send {
    /// One view; `Err` is recorded as a warning of its scene.
    fn view(&mut self, frame: &ViewFrame<'_>) -> Result<(), String>;
    /// The run is over (the recorder writes its summary here).
    fn finish(self: Box<Self>) -> anyhow::Result<()> {
        Ok(())
    }
}
