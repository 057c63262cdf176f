#![doc = include_str!("../README.md")]
//!
//! Module map: [`rotation`] (geodesic angles), [`symmetry`] (group elements, calibration),
//! [`iou`] (exact oriented-box IoU), [`criteria`] (per-instance errors), [`grid`] (numpy threshold
//! grids), [`aggregate`] (per-class and macro-mean benchmark numbers), [`bootstrap`] (scene-level intervals and
//! paired differences), [`add`] (ADD, ADD-S, BOP errors),
//! [`stability`] (jitter over frame sequences), [`ycb`] (VOCap AUC), [`nocs`] (NOCS mAP), [`kdtree`] (the spatial index behind ADD-S).

pub mod add;
pub mod aggregate;
pub mod bootstrap;
pub mod criteria;
pub mod grid;
pub mod iou;
pub mod kdtree;
pub mod nocs;
pub mod rotation;
pub mod stability;
pub mod symmetry;
pub mod ycb;

pub use aggregate::{
    Aggregate, AggregateOptions, ClassMetrics, InstanceRecord, MissingPolicy, Summary, aggregate,
};
pub use criteria::{InstanceErrors, RotErrorKind, instance_errors};
pub use iou::box_iou;
