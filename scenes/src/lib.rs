#![doc = include_str!("../README.md")]
//!
//! Modules: [`shapes`] (mesh builders with convex collider
//! pieces), [`catalog`] (categories and models), [`assets`] (manifest, glTF and OBJ import with
//! validation), [`balance`] (which scene owes which categories in a category-balanced suite), [`layout`] (the three domain generators), [`physics`] (rapier settling), [`generate`]
//! (a scene spec to a settled [`posebench_core::Scene`]), [`grasp`] (a planned grasp executed in the
//! true scene).

pub mod articulated;
pub mod assets;
pub mod balance;
pub mod catalog;
pub mod generate;
pub mod grasp;
pub mod layout;
pub mod physics;
pub mod shapes;

pub use catalog::{Catalog, ObjectModel};
pub use generate::{GenerateError, SceneSpec, generate_scene};
pub use physics::SettleParams;
/// Portable seeded randomness (re-exported from `posebench-core`).
pub use posebench_core::rng;
