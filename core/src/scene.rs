//! A settled scene: the value every later stage (render, predict, grasp) reads.
//!
//! World frame: z up, metres, gravity along −z. Object frames: origin at the centre of the object's
//! bounding box in its canonical pose, **y up** (the Omni6DPose / NOCS convention, so that bodies of
//! revolution are y-cones or y-cylinders), +z front; each category documents what "front" is.

use crate::mesh::Material;
use crate::pose::Pose;
use crate::symmetry::SymLabel;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The three kinds of layout of the benchmark.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Domain {
    /// Shelving units with products in facings, end caps, a basket.
    Supermarket,
    /// Counter, table and cabinet with clutter; an articulated drawer and door.
    Household,
    /// Pallets with stacked boxes, totes, a bin-picking pile, a conveyor.
    Logistics,
}

impl Domain {
    /// All domains.
    pub const ALL: [Domain; 3] = [Domain::Supermarket, Domain::Household, Domain::Logistics];

    /// The snake_case name.
    pub fn name(self) -> &'static str {
        match self {
            Domain::Supermarket => "supermarket",
            Domain::Household => "household",
            Domain::Logistics => "logistics",
        }
    }
}

impl fmt::Display for Domain {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Domain {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Domain::ALL
            .into_iter()
            .find(|d| d.name() == s)
            .ok_or_else(|| format!("unknown domain {s:?}; allowed: supermarket, household, logistics"))
    }
}

/// Whether a category may be used to train a predictor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Split {
    /// Training categories.
    Train,
    /// Held out: evaluated zero-shot, never trained on.
    ZeroShot,
}

/// How well one object came to rest.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SettleQuality {
    /// Whether the rest rule held when settling stopped.
    pub at_rest: bool,
    /// Linear speed at the end, m/s.
    pub residual_speed_mps: f64,
    /// Angular speed at the end, rad/s.
    pub residual_angular_radps: f64,
    /// Deepest penetration into any other body at the end, m.
    pub penetration_m: f64,
    /// Distance from the placement to the settled position, m.
    pub displacement_m: f64,
    /// Whether it moved more than the layout's tolerance from where it was placed.
    pub moved_far: bool,
}

/// One object of a scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectInstance {
    /// Instance id, unique in the scene, ≥ 1 (0 is background in masks).
    pub instance_id: u32,
    /// Category name (the open-vocabulary text a predictor is given).
    pub category: String,
    /// The catalog model this instance uses (category + variant), so meshes can be rebuilt.
    pub model_id: String,
    /// Settled pose.
    pub world_from_object: Pose,
    /// Full box side lengths along the object axes, metres.
    pub size_m: Vector3<f64>,
    /// Omni6DPose symmetry label.
    pub symmetry: SymLabel,
    /// Train or zero-shot category.
    pub split: Split,
    /// Material (colour, density, friction, restitution).
    pub material: Material,
    /// Mass, kg.
    pub mass_kg: f64,
    /// How it settled.
    pub settle: SettleQuality,
    /// A part of an articulated fixture's rigid body (a drawer's front, a door's panel): that
    /// fixture's name. It moves with the fixture on its joint and is no free object: it is
    /// evaluated like any other, and the articulated tasks, not the grasp trials, act on it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub attached_to: Option<String>,
}

/// A static or articulated part of the environment (shelf, table, cabinet, drawer, door, pallet).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fixture {
    /// Name, unique in the scene, e.g. `shelf0/board2`.
    pub name: String,
    /// Pose of the box centre.
    pub world_from_fixture: Pose,
    /// Full side lengths, metres.
    pub size_m: Vector3<f64>,
    /// Colour, linear RGBA.
    pub color_rgba: [f32; 4],
    /// For articulated parts: the joint.
    pub joint: Option<FixtureJoint>,
    /// A part of another fixture's rigid body (a drawer's walls move with the drawer): its name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub attached_to: Option<String>,
}

/// A joint between an articulated fixture and its static parent.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FixtureJoint {
    /// `prismatic` (drawer) or `revolute` (door).
    pub kind: String,
    /// Parent fixture name.
    pub parent: String,
    /// Joint axis in the world frame.
    pub axis_world: Vector3<f64>,
    /// Joint anchor in the world frame, metres.
    pub anchor_world_m: Vector3<f64>,
    /// Limits: metres for prismatic, radians for revolute.
    pub limits: [f64; 2],
    /// Position after settling (m or rad).
    pub position: f64,
}

/// A light of the scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Light {
    /// `key`, `fill` or `ambient`.
    pub role: String,
    /// Direction the light travels, world frame (unit); zero for ambient.
    pub direction_world: Vector3<f64>,
    /// Linear RGB intensity.
    pub intensity_rgb: [f32; 3],
}

/// An object removed while settling, and why.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RemovedObject {
    /// Category.
    pub category: String,
    /// Model id.
    pub model_id: String,
    /// `left_workspace` or `interpenetrating`.
    pub reason: String,
    /// The value that triggered it (position or depth), for the record.
    pub detail: String,
}

/// A generated and settled scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    /// Scene id, unique in the suite.
    pub scene_id: String,
    /// Layout kind.
    pub domain: Domain,
    /// The seed this scene was generated from.
    pub seed: u64,
    /// The objects, by instance id.
    pub objects: Vec<ObjectInstance>,
    /// Environment.
    pub fixtures: Vec<Fixture>,
    /// Lights.
    pub lights: Vec<Light>,
    /// Objects removed while settling.
    pub removed: Vec<RemovedObject>,
    /// Simulated steps until rest (or the cap).
    pub settle_steps: u32,
    /// Whether every remaining object met the rest rule.
    pub settled: bool,
}
