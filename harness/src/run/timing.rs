//! Stage timings of a run: each stage is timed through [`StageTimes::time`], which also opens a
//! `tracing` span named for the stage (inside the run's and the scene's spans, so a subscriber sees
//! `run{suite, predictor_id} › scene{scene_id} › stage{stage}`). The totals are `manifest.json`'s
//! `stage_ms`.

use std::collections::BTreeMap;
use std::time::Instant;

/// A stage of a run, with its key in `stage_ms`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// Generating and settling scenes (a batch at a time, in parallel).
    ScenesSettle,
    /// Rendering a scene's views.
    Render,
    /// The segmenter's masks and the predictor's observation.
    Segment,
    /// The predictor.
    Predict,
    /// Checking predictions, the per-view sinks, and scoring.
    Metrics,
    /// Grasp trials.
    Grasp,
    /// Clutter rounds.
    Clutter,
}

impl Stage {
    /// The stage's key in `stage_ms`.
    pub fn key(self) -> &'static str {
        match self {
            Stage::ScenesSettle => "scenes+settle",
            Stage::Render => "render",
            Stage::Segment => "segment",
            Stage::Predict => "predict",
            Stage::Metrics => "metrics",
            Stage::Grasp => "grasp",
            Stage::Clutter => "clutter",
        }
    }
}

/// Time spent per stage, ms.
#[derive(Clone, Debug, Default)]
pub struct StageTimes(BTreeMap<&'static str, f64>);

impl StageTimes {
    /// Runs `f` as `stage` (in its span) and adds its time; returns what `f` returned and the time
    /// it took, ms.
    pub fn time<R>(&mut self, stage: Stage, f: impl FnOnce() -> R) -> (R, f64) {
        let _span = tracing::debug_span!("stage", stage = stage.key()).entered();
        let t = Instant::now();
        let r = f();
        let ms = t.elapsed().as_secs_f64() * 1e3;
        *self.0.entry(stage.key()).or_default() += ms;
        (r, ms)
    }

    /// Adds another run's or scene's times.
    pub fn extend(&mut self, other: StageTimes) {
        for (k, v) in other.0 {
            *self.0.entry(k).or_default() += v;
        }
    }

    /// The totals by key.
    pub fn into_map(self) -> BTreeMap<&'static str, f64> {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_add_up_per_stage_and_keep_their_keys() {
        let mut t = StageTimes::default();
        let (x, ms) = t.time(Stage::Render, || 7);
        assert_eq!(x, 7);
        assert!(ms >= 0.0);
        t.time(Stage::Render, || std::thread::sleep(std::time::Duration::from_millis(2)));
        t.time(Stage::ScenesSettle, || ());
        let mut other = StageTimes::default();
        other.time(Stage::Render, || ());
        t.extend(other);
        let m = t.into_map();
        assert_eq!(m.keys().copied().collect::<Vec<_>>(), ["render", "scenes+settle"]);
        assert!(m["render"] >= 2.0, "{m:?}");
    }
}
