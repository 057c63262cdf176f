#![doc = include_str!("../README.md")]
//!
//! Modules: [`recording`] (recording.mcap), [`html`] (report.html), [`compare`] (CI tracking), [`export`] (BOP datasets), [`images`] (PNG and NPY files), [`render_scene`] (a scene through the renderer),
//! [`pipeline`] (`posebench run`), [`outputs`] (the run folder's files), [`input`] (reading JSON input into validated types, with errors that name the file, the
//! record and the field), [`score`] (the `posebench score` job: Omni6DPose cases and NOCS images),
//! [`suite`] (suite files, read and resolved), [`table`] (the headline table in the paper's column
//! order), [`sensor_stats`] (fill, error and mask IoU of the sensor models), [`fsutil`] (atomic writes), [`interrupt`] (Ctrl-C and `SIGTERM`: stop after the scene in
//! flight), [`runlock`] (one run per output folder, checked writable before work starts).

pub mod bop_results;
pub mod compare;
pub mod export;
pub mod fsutil;
pub mod grasp;
pub mod html;
/// PNG and NPY files (from `posebench-predictor`, shared with the process protocol).
pub use posebench_predictor::files as images;
pub mod input;
pub mod interrupt;
pub mod outputs;
pub mod pipeline;
pub mod poses;
pub mod recording;
pub mod render_scene;
pub mod runlock;
pub mod score;
pub mod sensor_stats;
pub mod suite;
pub mod table;
pub mod train;
