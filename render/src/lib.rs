#![doc = include_str!("../README.md")]
//!
//! Modules: [`gpu`] (the wgpu renderer), [`texture`] (PNG/JPEG/GLB texture decoding), [`views`]
//! (camera placement per domain), [`sensor`] (depth-sensor models), [`segmenter`] (mask models).

pub mod gpu;
mod noise;
pub mod segmenter;
pub mod sensor;
pub mod texture;
pub mod views;

pub use gpu::{BackendChoice, RenderError, RenderItem, RenderParams, RenderedView, Renderer};
