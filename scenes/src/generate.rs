//! A scene spec to a settled [`Scene`]: plan the layout, build colliders, settle, record.

use crate::catalog::Catalog;
use crate::layout::plan;
use crate::physics::{BodyInput, FixtureInput, PartShape, SettleParams, settle};
use crate::rng::Rng;
use nalgebra::Vector3;
use posebench_core::{Domain, Fixture, FixtureJoint, ObjectInstance, RemovedObject, Scene, SettleQuality};
use rapier3d::prelude::SharedShape;

/// What to generate.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneSpec {
    /// Scene id.
    pub scene_id: String,
    /// Layout kind.
    pub domain: Domain,
    /// The suite seed.
    pub seed: u64,
    /// The scene's index in the suite (mixed into every stage's seed).
    pub index: u64,
    /// At most this many objects are placed.
    pub max_objects: usize,
    /// Category names to draw objects from.
    pub categories: Vec<String>,
    /// Categories this scene owes a category-balanced suite ([`crate::balance::owe`]), drawn first
    /// wherever they fit; empty for the layouts' own draws.
    pub owed: Vec<String>,
    /// A supermarket scene with a reach-in cooler and its opened door (`crate::layout`); ignored
    /// for the other domains.
    pub fridge: bool,
}

/// Why a scene could not be generated.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum GenerateError {
    /// The category pool is empty or unknown.
    #[error("scene {scene_id}: no usable category in the pool {pool:?}")]
    NoCategories {
        /// Scene.
        scene_id: String,
        /// The pool given.
        pool: Vec<String>,
    },
    /// A model has no collider.
    #[error("scene {scene_id}: model {model_id} has no collider (no convex hull could be built)")]
    NoCollider {
        /// Scene.
        scene_id: String,
        /// Model.
        model_id: String,
    },
}

/// Generates and settles one scene.
pub fn generate_scene(
    spec: &SceneSpec,
    catalog: &Catalog,
    params: &SettleParams,
) -> Result<Scene, GenerateError> {
    let known: Vec<String> = catalog.category_names().into_iter().map(|c| c.0).collect();
    let pool: Vec<String> = spec.categories.iter().filter(|c| known.contains(c)).cloned().collect();
    if pool.is_empty() {
        return Err(GenerateError::NoCategories {
            scene_id: spec.scene_id.clone(),
            pool: spec.categories.clone(),
        });
    }
    let layout_rng = Rng::for_stage(spec.seed, spec.index, "layout");
    let planned = plan(spec.domain, layout_rng, catalog, &pool, &spec.owed, spec.max_objects, spec.fridge);

    let mut cache: Vec<(String, SharedShape)> = Vec::new();
    let mut shape_of = |model: &crate::ObjectModel| -> Result<SharedShape, GenerateError> {
        if let Some((_, s)) = cache.iter().find(|(id, _)| *id == model.model_id) {
            return Ok(s.clone());
        }
        let s = catalog.collider(model).ok_or_else(|| GenerateError::NoCollider {
            scene_id: spec.scene_id.clone(),
            model_id: model.model_id.clone(),
        })?;
        cache.push((model.model_id.clone(), s.clone()));
        Ok(s)
    };
    let mut fixtures: Vec<FixtureInput> = planned
        .fixtures
        .iter()
        .map(|f| FixtureInput {
            world_from_fixture: f.world_from_fixture,
            size_m: f.size_m,
            joint: f.joint.clone(),
            attached_to: f.attached_to,
            shape: None,
        })
        .collect();
    // Free objects become bodies; the parts of articulated fixtures (a drawer's front, a door's
    // panel) further colliders of their fixture's body, after the planned fixtures.
    enum Slot {
        Body(usize),
        Part(usize, f64),
    }
    let mut bodies = Vec::with_capacity(planned.placements.len());
    let mut slots = Vec::with_capacity(planned.placements.len());
    for p in &planned.placements {
        let shape = shape_of(&p.model)?;
        let m = &p.model.material;
        match p.attached_to {
            Some(parent) => {
                let mass = f64::from(shape.mass_properties(m.density_kg_m3).mass());
                slots.push(Slot::Part(fixtures.len(), mass));
                let s = p.model.size_m;
                fixtures.push(FixtureInput {
                    world_from_fixture: p.world_from_object,
                    size_m: Vector3::new(f64::from(s[0]), f64::from(s[1]), f64::from(s[2])),
                    joint: None,
                    attached_to: Some(parent),
                    shape: Some(PartShape { shape, density_kg_m3: m.density_kg_m3, friction: m.friction }),
                });
            }
            None => {
                slots.push(Slot::Body(bodies.len()));
                bodies.push(BodyInput {
                    shape,
                    world_from_object: p.world_from_object,
                    density_kg_m3: m.density_kg_m3,
                    friction: m.friction,
                    restitution: m.restitution,
                });
            }
        }
    }
    let outcome = settle(&fixtures, &bodies, params, &planned.workspace);

    let mut objects = Vec::new();
    let mut removed = Vec::new();
    for (p, slot) in planned.placements.iter().zip(&slots) {
        let (pose, mass_kg, settle_quality) = match *slot {
            Slot::Body(i) => {
                let o = &outcome.bodies[i];
                if let Some((reason, detail)) = &o.removed {
                    removed.push(RemovedObject {
                        category: p.model.category.clone(),
                        model_id: p.model.model_id.clone(),
                        reason: reason.clone(),
                        detail: detail.clone(),
                    });
                    continue;
                }
                (o.world_from_object, o.mass_kg, o.quality)
            }
            Slot::Part(k, mass) => {
                let pose = outcome.fixtures[k];
                let quality = SettleQuality {
                    at_rest: true,
                    displacement_m: (pose.translation_m - p.world_from_object.translation_m).norm(),
                    ..Default::default()
                };
                (pose, mass, quality)
            }
        };
        let s = p.model.size_m;
        objects.push(ObjectInstance {
            instance_id: objects.len() as u32 + 1,
            category: p.model.category.clone(),
            model_id: p.model.model_id.clone(),
            world_from_object: pose,
            size_m: Vector3::new(f64::from(s[0]), f64::from(s[1]), f64::from(s[2])),
            symmetry: p.model.symmetry,
            split: p.model.split,
            material: p.model.material.clone(),
            mass_kg,
            settle: settle_quality,
            attached_to: p.attached_to.map(|k| planned.fixtures[k].name.clone()),
        });
    }
    let fixtures_out = planned
        .fixtures
        .iter()
        .zip(&outcome.fixtures)
        .zip(&outcome.joint_positions)
        .map(|((f, pose), q)| Fixture {
            name: f.name.clone(),
            world_from_fixture: *pose,
            size_m: f.size_m,
            color_rgba: f.color_rgba,
            joint: f.joint.as_ref().map(|j| FixtureJoint {
                kind: if j.prismatic { "prismatic" } else { "revolute" }.into(),
                parent: planned.fixtures[j.parent].name.clone(),
                axis_world: j.axis_world,
                anchor_world_m: j.anchor_world_m,
                limits: j.limits,
                position: q.unwrap_or(0.0),
            }),
            attached_to: f.attached_to.map(|p| planned.fixtures[p].name.clone()),
        })
        .collect();
    tracing::debug!(scene_id = %spec.scene_id, objects = objects.len(), removed = removed.len(), steps = outcome.steps, "settled");
    Ok(Scene {
        scene_id: spec.scene_id.clone(),
        domain: spec.domain,
        seed: spec.seed,
        objects,
        fixtures: fixtures_out,
        lights: planned.lights,
        removed,
        settle_steps: outcome.steps,
        settled: outcome.settled,
    })
}
