#![doc = include_str!("../README.md")]
//!
//! Modules: [`camera`] (RGB camera: resolution, intrinsics, exposure, noise, blur), [`gpu`] (the wgpu renderer), [`material`] (procedural surfaces and finishes), [`texture`] (PNG/JPEG/GLB texture decoding), [`views`]
//! (camera placement per domain), [`sensor`] (depth-sensor models), [`segmenter`] (mask models).

pub mod camera;
pub mod gpu;
pub mod material;
mod noise;
pub mod segmenter;
pub mod sensor;
pub mod texture;
pub mod views;

pub use gpu::{BackendChoice, RenderError, RenderItem, RenderParams, RenderedView, Renderer};
