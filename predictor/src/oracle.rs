//! The oracle: ground-truth pose and size, optionally perturbed by seeded noise. It is the one
//! predictor that sees ground truth; the harness builds it and every report labels it `oracle`.

use crate::{PosePredictor, PredictError, Prediction};
use nalgebra::{Rotation3, Unit, Vector3};
use posebench_core::rng::Rng;
use posebench_core::{Observation, Pose, PoseEstimate};
use std::collections::BTreeMap;

/// Noise added to the ground truth. `Default`: none.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct OracleNoise {
    /// Rotation noise: angle ~ |N(0, σ)| about a uniform random axis, degrees.
    pub rot_sigma_deg: f64,
    /// Translation noise per axis ~ N(0, σ), metres.
    pub trans_sigma_m: f64,
    /// Relative size noise per axis ~ N(0, σ).
    pub size_sigma_rel: f64,
}

/// Ground truth of the objects of one view: `camera_from_object` and size.
pub type GroundTruth = BTreeMap<u32, (Pose, Vector3<f64>)>;

/// The oracle predictor.
pub struct Oracle {
    truth: GroundTruth,
    noise: OracleNoise,
    rng: Rng,
}

impl Oracle {
    /// An oracle for one view, with its ground truth, noise and seed.
    pub fn new(truth: GroundTruth, noise: OracleNoise, seed: u64) -> Self {
        Oracle { truth, noise, rng: Rng::for_stage(seed, 0, "oracle") }
    }

    fn gauss(&mut self) -> f64 {
        self.rng.gauss()
    }
}

impl PosePredictor for Oracle {
    fn id(&self) -> &str {
        "oracle"
    }

    fn is_oracle(&self) -> bool {
        true
    }

    fn predict(&mut self, observation: &Observation) -> Vec<Prediction> {
        let queries: Vec<u32> = observation.objects.iter().map(|q| q.instance_id).collect();
        queries
            .into_iter()
            .map(|id| {
                let Some((pose, size)) = self.truth.get(&id).copied() else {
                    return Err(PredictError::Failed {
                        instance_id: id,
                        message: "no ground truth for this instance".into(),
                    });
                };
                let axis = Unit::new_normalize(Vector3::new(self.gauss(), self.gauss(), self.gauss()));
                let angle = (self.gauss() * self.noise.rot_sigma_deg).abs().to_radians();
                let dt = Vector3::new(self.gauss(), self.gauss(), self.gauss()) * self.noise.trans_sigma_m;
                let ds = Vector3::new(self.gauss(), self.gauss(), self.gauss()) * self.noise.size_sigma_rel;
                let rotation = Rotation3::from_axis_angle(&axis, angle) * pose.rotation;
                Ok(PoseEstimate {
                    instance_id: id,
                    camera_from_object: Pose::new(rotation, pose.translation_m + dt),
                    size_m: size.component_mul(&(Vector3::repeat(1.0) + ds)).map(|s| s.max(1e-3)),
                    score: 1.0,
                })
            })
            .collect()
    }
}
