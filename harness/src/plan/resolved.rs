//! `config.resolved.toml`, typed: the suite as read and what the run added to it (predictor,
//! sensors, resolution, missing-prediction policy, grasps). The sensor and grasp models are written
//! in their Rust debug form, every parameter spelled out.

use crate::plan::suite::SuiteConfig;
use serde::{Deserialize, Serialize};

/// A run's resolved configuration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResolvedConfig {
    /// The suite file, validated.
    pub suite: SuiteConfig,
    /// What the run's arguments resolved to.
    pub run: ResolvedRun,
}

/// What a run's arguments resolved to.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResolvedRun {
    /// `--predictor`.
    pub predictor: String,
    /// The predictor's settings as given (`--flow-model DIR`, `--flow-steps N`, `--flow-hypotheses
    /// N`, `--flow-set K=V`, `--geometric-set K=V`), in order; absent when none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub predictor_settings: Vec<String>,
    /// `--oracle-noise`, or `none`.
    pub oracle_noise: String,
    /// The depth-sensor model with its parameters.
    pub depth_model: String,
    /// The segmenter model with its parameters.
    pub segmenter: String,
    /// The RGB stream's resolution (`640x480`).
    pub resolution: String,
    /// The missing-prediction policy: `Fail` or `Drop` (what `merge` and `compare` read back).
    pub missing: String,
    /// The grasp settings, or `off`.
    pub grasp: String,
}

impl ResolvedConfig {
    /// The file's text (tables and keys sorted, as it has always been written).
    pub fn to_toml(&self) -> anyhow::Result<String> {
        Ok(toml::to_string_pretty(&serde_json::to_value(self)?)?)
    }
}
