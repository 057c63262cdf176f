#![doc = include_str!("../README.md")]
//!
//! The library behind the `posebench` binary, by job, data flowing one way
//! (`cli → plan → run → report`):
//! - [`plan`]: suite files read and resolved, arguments with their own syntax;
//! - [`run`]: the benchmark itself, scene by scene (render, observe, predict, score, grasp), its
//!   per-view sinks (MCAP recording, thumbnails), Ctrl-C and the run lock;
//! - [`report`]: the run folder's files from a run's results (`metrics.json`, `report.md`,
//!   `report.html`, …) and `compare`;
//! - [`formats`]: other files in and out (JSON input, `score` cases, BOP results, exports);
//! - [`analysis`]: `posebench poses` and `posebench sensors`;
//! - [`grasp`] (the grasp planner), [`train`] (the `flow` model's training data and loop),
//!   [`fsutil`] (atomic writes), [`images`] (PNG and NPY files).

pub mod analysis;
pub mod formats;
pub mod fsutil;
pub mod grasp;
/// PNG and NPY files (from `posebench-predictor`, shared with the process protocol).
pub use posebench_predictor::files as images;
pub mod plan;
pub mod report;
pub mod run;
pub mod train;
