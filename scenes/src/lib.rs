#![doc = include_str!("../README.md")]
//!
//! Modules: [`rng`] (portable seeded randomness), [`shapes`] (mesh builders with convex collider
//! pieces), [`catalog`] (categories and models), [`assets`] (manifest, glTF and OBJ import with
//! validation), [`layout`] (the three domain generators), [`physics`] (rapier settling), [`generate`]
//! (a scene spec to a settled [`posebench_core::Scene`]).

pub mod assets;
pub mod catalog;
pub mod generate;
pub mod layout;
pub mod physics;
pub mod rng;
pub mod shapes;

pub use catalog::{Catalog, ObjectModel};
pub use generate::{GenerateError, SceneSpec, generate_scene};
pub use physics::SettleParams;
