//! `manifest.json`, typed: what a run was (suite, predictor, sensors, scenes, machine, code) and how
//! it went (stage timings, failed scenes, invalid predictions, predictor events, warnings, an
//! interruption). Written by [`crate::report::write_outputs`], read by `posebench merge`.

use crate::plan::suite::PerceptionConfig;
use crate::run::result::Interruption;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The manifest of a run folder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The harness's version.
    pub posebench_version: String,
    /// `git rev-parse HEAD` where the run ran (`null` outside a checkout).
    pub code_version: Option<String>,
    /// Suite name.
    pub suite: String,
    /// Absolute suite path.
    pub suite_path: PathBuf,
    /// Suite seed.
    pub seed: u64,
    /// Predictor id (or `--name`).
    pub predictor: String,
    /// Whether it is the oracle.
    pub oracle: bool,
    /// The sensors the predictor saw (absent from folders written before the field existed).
    #[serde(default)]
    pub perception: Option<PerceptionConfig>,
    /// `I/N` when the run is a shard.
    pub shard: Option<String>,
    /// The scenes of the run, in suite order.
    pub scenes: Vec<String>,
    /// Scenes taken from an interrupted run (`--resume`).
    #[serde(default)]
    pub resumed_scenes: usize,
    /// The render adapter.
    pub render_adapter: String,
    /// Where it ran.
    pub machine: Machine,
    /// Time per stage, ms.
    pub stage_ms: BTreeMap<String, f64>,
    /// Wall time, ms.
    pub total_ms: f64,
    /// Scenes that failed, with the error.
    pub failed_scenes: Vec<(String, String)>,
    /// Predictions that were not poses.
    pub invalid_predictions: usize,
    /// What the predictor recovered from.
    #[serde(default)]
    pub predictor_events: Vec<String>,
    /// Files that could not be written.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
    /// Why the run stopped early.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interrupted: Option<Interruption>,
}

/// The machine of a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Machine {
    /// Logical CPUs available.
    pub cpus: usize,
    /// `std::env::consts::OS`.
    pub os: String,
    /// `std::env::consts::ARCH`.
    pub arch: String,
}

impl Machine {
    /// This machine.
    pub fn this() -> Self {
        Machine {
            cpus: std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
            os: std::env::consts::OS.into(),
            arch: std::env::consts::ARCH.into(),
        }
    }
}

impl Manifest {
    /// The file's bytes: pretty JSON with sorted keys.
    pub fn to_json(&self) -> serde_json::Result<Vec<u8>> {
        crate::fsutil::sorted_pretty_json(self)
    }

    /// Reads `DIR/manifest.json`; errors name the file (and the field serde names).
    pub fn read(dir: &Path) -> anyhow::Result<Manifest> {
        let path = dir.join("manifest.json");
        let bytes = std::fs::read(&path)
            .map_err(|e| anyhow::anyhow!("{}: cannot read (is this a run folder?): {e}", path.display()))?;
        serde_json::from_slice(&bytes)
            .map_err(|e| anyhow::anyhow!("{}: not a run manifest: {e}", path.display()))
    }
}

/// The code version of the working directory (`git rev-parse HEAD`), when it is a checkout.
pub fn code_version() -> Option<String> {
    std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_owned())
}
