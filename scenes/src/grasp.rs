//! Executes a planned parallel-jaw grasp in the **true** settled scene with rapier.
//!
//! The hand is a kinematic (position-driven) palm; the two fingers are dynamic bodies on prismatic
//! joints, closed by velocity motors whose force is capped at the gripper's force limit (70 N for the
//! Franka hand), so the squeeze is force-limited as on the real hand. Stages, each checked before the
//! next one runs:
//!
//! 1. **approach**: the open hand moves from the pre-grasp (`pre_grasp_m` back along the approach
//!    axis) to the grasp pose;
//! 2. **close**: the fingers close until they stop, then squeeze for a short settle time;
//! 3. **lift** by `lift_m` (10 cm) straight up — tier 1, *lifted*: the object rose with the hand by at
//!    least half the lift, still touches a finger, and the fingers are more than 10 % open (VGN);
//! 4. **hold** for `hold_s` (1 s) — tier 2, *held*, by the same test;
//! 5. **tug**: a force of m·g on the object along +x, −x, +y, −y and −z of the world, in turn, for
//!    `tug_s` each — tier 3, *survived the tug*.
//!
//! Only objects near the target (and every fixture) take part: far objects cannot touch the hand
//! within 10 cm of lift, and leaving them out keeps a trial fast. Deterministic: a fresh world per
//! trial, inserted in a fixed order, with rapier's enhanced determinism.

use crate::Catalog;
use crate::physics::{
    BodyInput, FixtureInput, JointInput, SettleParams, from_rapier, insert_bodies, insert_fixtures,
    new_world, to_rapier,
};
use nalgebra::Vector3;
use posebench_core::{Grasp, GraspOutcome, GripperSpec, Pose, Scene};
use rapier3d::prelude::*;
use std::collections::BTreeMap;

/// How a trial is simulated. `Default` is the benchmark's setting.
#[derive(Clone, Debug, PartialEq)]
pub struct GraspParams {
    /// Time step, s. Default 1/240 s.
    pub dt_s: f32,
    /// Pre-grasp distance back along the approach axis, m. Default 0.10.
    pub pre_grasp_m: f64,
    /// Approach duration, s. Default 0.25.
    pub approach_s: f64,
    /// Longest closing time, s. Default 0.6.
    pub close_max_s: f64,
    /// Squeeze time after the fingers stop, s. Default 0.1.
    pub squeeze_s: f64,
    /// Lift height, m. Default 0.10.
    pub lift_m: f64,
    /// Lift duration, s. Default 0.5.
    pub lift_s: f64,
    /// Hold duration, s. Default 1.0.
    pub hold_s: f64,
    /// Duration of each of the five tugs, s. Default 0.2.
    pub tug_s: f64,
    /// Natural frequency of contacts, Hz. Default 240.
    pub contact_hz: f32,
    /// Damping ratio of contacts. Default 1.
    pub contact_damping_ratio: f32,
    /// Solver iterations per step. Default 8.
    pub solver_iterations: usize,
    /// Objects whose centre lies farther than this from the target's (plus the target's half
    /// diagonal) are left out of the trial, m. Default 0.30.
    pub neighbourhood_m: f64,
}

impl Default for GraspParams {
    fn default() -> Self {
        GraspParams {
            dt_s: 1.0 / 240.0,
            pre_grasp_m: 0.10,
            approach_s: 0.25,
            close_max_s: 0.6,
            squeeze_s: 0.1,
            lift_m: 0.10,
            lift_s: 0.5,
            hold_s: 1.0,
            tug_s: 0.2,
            neighbourhood_m: 0.30,
            contact_hz: 240.0,
            contact_damping_ratio: 1.0,
            solver_iterations: 8,
        }
    }
}

/// The scene's physical content, resolved once (colliders from the catalog) for many trials.
pub struct GraspWorld {
    fixtures: Vec<FixtureInput>,
    bodies: Vec<BodyInput>,
    instance_ids: Vec<u32>,
    sizes_m: Vec<Vector3<f64>>,
}

/// Why a trial could not be simulated.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum GraspError {
    /// A model of the scene has no collider.
    #[error("scene {scene_id}: model {model_id}: {reason}")]
    Model {
        /// Scene.
        scene_id: String,
        /// Model.
        model_id: String,
        /// What went wrong.
        reason: String,
    },
    /// The instance is not in the scene.
    #[error("instance {0} is not in the scene")]
    UnknownInstance(u32),
}

impl GraspWorld {
    /// The physical content of a settled scene: fixtures (articulated ones on their joints, at their
    /// settled positions) and every object at its settled pose.
    pub fn from_scene(scene: &Scene, catalog: &Catalog) -> Result<Self, GraspError> {
        let index: BTreeMap<&str, usize> =
            scene.fixtures.iter().enumerate().map(|(i, f)| (f.name.as_str(), i)).collect();
        let fixtures = scene
            .fixtures
            .iter()
            .map(|f| FixtureInput {
                world_from_fixture: f.world_from_fixture,
                size_m: f.size_m,
                joint: f.joint.as_ref().and_then(|j| {
                    index.get(j.parent.as_str()).map(|&parent| JointInput {
                        prismatic: j.kind == "prismatic",
                        parent,
                        axis_world: j.axis_world,
                        anchor_world_m: j.anchor_world_m,
                        // Limits are relative to the pose the joint is built in: the settled one.
                        limits: [j.limits[0] - j.position, j.limits[1] - j.position],
                    })
                }),
                attached_to: f.attached_to.as_deref().and_then(|name| index.get(name).copied()),
            })
            .collect();
        let mut shapes: BTreeMap<String, SharedShape> = BTreeMap::new();
        let mut bodies = Vec::with_capacity(scene.objects.len());
        for o in &scene.objects {
            let model_err = |reason: String| GraspError::Model {
                scene_id: scene.scene_id.clone(),
                model_id: o.model_id.clone(),
                reason,
            };
            let shape = match shapes.get(&o.model_id) {
                Some(s) => s.clone(),
                None => {
                    let model = catalog.model_by_id(&o.model_id).map_err(|e| model_err(e.to_string()))?;
                    let s = catalog.collider(&model).ok_or_else(|| model_err("no collider".into()))?;
                    shapes.insert(o.model_id.clone(), s.clone());
                    s
                }
            };
            bodies.push(BodyInput {
                shape,
                world_from_object: o.world_from_object,
                density_kg_m3: o.material.density_kg_m3,
                friction: o.material.friction,
                restitution: o.material.restitution,
            });
        }
        Ok(GraspWorld {
            fixtures,
            bodies,
            instance_ids: scene.objects.iter().map(|o| o.instance_id).collect(),
            sizes_m: scene.objects.iter().map(|o| o.size_m).collect(),
        })
    }

    /// Simulates one grasp of `instance_id`, planned elsewhere, in this world.
    pub fn execute(
        &self,
        instance_id: u32,
        grasp: &Grasp,
        gripper: &GripperSpec,
        params: &GraspParams,
    ) -> Result<GraspOutcome, GraspError> {
        self.execute_with_poses(instance_id, grasp, gripper, params).map(|(o, _)| o)
    }

    /// As [`GraspWorld::execute`], and the final pose of every object that took part (by instance
    /// id), for clutter rounds that go on from the disturbed scene.
    pub fn execute_with_poses(
        &self,
        instance_id: u32,
        grasp: &Grasp,
        gripper: &GripperSpec,
        params: &GraspParams,
    ) -> Result<(GraspOutcome, Vec<(u32, Pose)>), GraspError> {
        let target = self
            .instance_ids
            .iter()
            .position(|&i| i == instance_id)
            .ok_or(GraspError::UnknownInstance(instance_id))?;
        let centre = self.bodies[target].world_from_object.translation_m;
        let reach = params.neighbourhood_m + self.sizes_m[target].norm() / 2.0;
        let chosen: Vec<usize> = (0..self.bodies.len())
            .filter(|&i| {
                i == target || (self.bodies[i].world_from_object.translation_m - centre).norm() <= reach
            })
            .collect();
        let subset: Vec<BodyInput> = chosen
            .iter()
            .map(|&i| {
                let b = &self.bodies[i];
                BodyInput { shape: b.shape.clone(), ..*b }
            })
            .collect();
        let target_local = chosen.iter().position(|&i| i == target).unwrap_or(0);
        let (outcome, poses) = simulate(&self.fixtures, &subset, target_local, grasp, gripper, params);
        Ok((outcome, chosen.iter().zip(poses).map(|(&i, p)| (self.instance_ids[i], p)).collect()))
    }
}

/// The scene after a clutter round: the objects at `moved` poses (from a trial), `lifted` taken
/// out, and the rest settled again (objects that then leave the workspace or interpenetrate are
/// removed and recorded, as in generation).
pub fn resettle(
    scene: &Scene,
    catalog: &Catalog,
    moved: &[(u32, Pose)],
    lifted: Option<u32>,
) -> Result<Scene, GraspError> {
    let mut next = scene.clone();
    next.objects.retain(|o| Some(o.instance_id) != lifted);
    for o in &mut next.objects {
        if let Some((_, p)) = moved.iter().find(|(id, _)| *id == o.instance_id) {
            o.world_from_object = *p;
        }
    }
    let world = GraspWorld::from_scene(&next, catalog)?;
    let workspace = crate::physics::Workspace { min_m: [-3.0, -3.0, -0.2], max_m: [3.0, 3.0, 3.0] };
    let outcome =
        crate::physics::settle(&world.fixtures, &world.bodies, &SettleParams::default(), &workspace);
    let mut kept = Vec::new();
    for (mut o, b) in next.objects.into_iter().zip(outcome.bodies) {
        if let Some((reason, detail)) = b.removed {
            next.removed.push(posebench_core::RemovedObject {
                category: o.category.clone(),
                model_id: o.model_id.clone(),
                reason,
                detail,
            });
            continue;
        }
        o.world_from_object = b.world_from_object;
        kept.push(o);
    }
    next.objects = kept;
    for (f, p) in next.fixtures.iter_mut().zip(outcome.fixtures) {
        f.world_from_fixture = p;
    }
    next.settle_steps = outcome.steps;
    next.settled = outcome.settled;
    Ok(next)
}

struct Hand {
    palm: RigidBodyHandle,
    fingers: [RigidBodyHandle; 2],
    finger_colliders: [ColliderHandle; 2],
    joints: [ImpulseJointHandle; 2],
}

fn build_hand(world: &mut PhysicsWorld, world_from_tcp: &Pose, g: &GripperSpec) -> Hand {
    let d = g.finger_depth_m as f32;
    let t = g.finger_thickness_m as f32;
    let [px, py, pz] = g.palm_size_m.map(|x| x as f32);
    let palm =
        world.bodies.insert(RigidBodyBuilder::kinematic_position_based().pose(to_rapier(world_from_tcp)));
    let palm_collider = ColliderBuilder::cuboid(px / 2.0, py / 2.0, pz / 2.0)
        .translation(Vector::new(0.0, 0.0, -(d / 2.0 + pz / 2.0)))
        .friction(0.5);
    world.colliders.insert_with_parent(palm_collider.build(), palm, &mut world.bodies);
    let open_centre = (g.max_opening_m / 2.0 + g.finger_thickness_m / 2.0) as f32;
    let mut fingers = Vec::new();
    let mut colliders = Vec::new();
    let mut joints = Vec::new();
    for side in [1.0f32, -1.0] {
        let tcp_from_finger =
            Pose::new(nalgebra::Rotation3::identity(), Vector3::new(0.0, f64::from(side * open_centre), 0.0));
        let body = RigidBodyBuilder::dynamic()
            .pose(to_rapier(&world_from_tcp.compose(&tcp_from_finger)))
            .gravity_scale(0.0)
            .can_sleep(false);
        let handle = world.bodies.insert(body);
        let collider = ColliderBuilder::cuboid(g.finger_width_m as f32 / 2.0, t / 2.0, d / 2.0)
            .mass(g.finger_mass_kg as f32)
            .friction(g.pad_friction as f32)
            .friction_combine_rule(CoefficientCombineRule::Average);
        colliders.push(world.colliders.insert_with_parent(collider.build(), handle, &mut world.bodies));
        let limits = if side > 0.0 { [t / 2.0, open_centre] } else { [-open_centre, -t / 2.0] };
        let joint = PrismaticJointBuilder::new(Vector::Y)
            .local_anchor1(Vector::ZERO)
            .local_anchor2(Vector::ZERO)
            .limits(limits)
            .contacts_enabled(false)
            .motor_model(MotorModel::ForceBased)
            .motor_position(side * open_centre, 2_000.0, 100.0)
            .motor_max_force(g.max_force_n as f32);
        joints.push(world.impulse_joints.insert(palm, handle, joint, true));
        fingers.push(handle);
    }
    Hand {
        palm,
        fingers: [fingers[0], fingers[1]],
        finger_colliders: [colliders[0], colliders[1]],
        joints: [joints[0], joints[1]],
    }
}

/// Distance between the finger pads, m.
fn opening(world: &PhysicsWorld, hand: &Hand, g: &GripperSpec) -> f64 {
    let palm = from_rapier(world.bodies[hand.palm].position()).inverse();
    let y = |h: RigidBodyHandle| {
        let p = from_rapier(world.bodies[h].position()).translation_m;
        palm.transform_point(&p.into()).y
    };
    y(hand.fingers[0]) - y(hand.fingers[1]) - g.finger_thickness_m
}

fn touches(world: &PhysicsWorld, hand: &Hand, target: ColliderHandle) -> bool {
    hand.finger_colliders
        .iter()
        .any(|&f| world.narrow_phase.contact_pair(f, target).is_some_and(|p| p.has_any_active_contact()))
}

fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

fn simulate(
    fixtures: &[FixtureInput],
    bodies: &[BodyInput],
    target: usize,
    grasp: &Grasp,
    g: &GripperSpec,
    p: &GraspParams,
) -> (GraspOutcome, Vec<Pose>) {
    let settle = SettleParams::default();
    let mut world = new_world(p.dt_s);
    // Stiffer contacts than settling's default (30 Hz, ζ = 10): a 70 N squeeze on a light finger
    // otherwise sinks centimetres into the object.
    world.integration_parameters.contact_softness =
        SpringCoefficients::new(p.contact_hz, p.contact_damping_ratio);
    world.integration_parameters.num_solver_iterations = p.solver_iterations;
    insert_fixtures(&mut world, fixtures, false);
    let handles = insert_bodies(&mut world, bodies, &settle);
    let target_body = handles[target];
    world.bodies[target_body].wake_up(true);
    let target_collider = world.bodies[target_body].colliders()[0];
    let mass = f64::from(world.bodies[target_body].mass());

    let world_from_tcp = grasp.world_from_tcp;
    let approach_axis = world_from_tcp.rotation * Vector3::z();
    let pre =
        Pose::new(world_from_tcp.rotation, world_from_tcp.translation_m - approach_axis * p.pre_grasp_m);
    let hand = build_hand(&mut world, &pre, g);
    let dt = f64::from(p.dt_s);
    let steps_for = |s: f64| (s / dt).round().max(1.0) as u32;
    let mut out = GraspOutcome::default();
    let step = |world: &mut PhysicsWorld, palm_pose: Option<Pose>, out: &mut GraspOutcome| {
        if let Some(pose) = palm_pose {
            world.bodies[hand.palm].set_next_kinematic_position(to_rapier(&pose));
        }
        world.step();
        out.steps += 1;
    };

    // 1. Approach.
    let n = steps_for(p.approach_s);
    for k in 1..=n {
        let s = smoothstep(f64::from(k) / f64::from(n));
        let pose =
            Pose::new(world_from_tcp.rotation, pre.translation_m + approach_axis * (p.pre_grasp_m * s));
        step(&mut world, Some(pose), &mut out);
    }
    // 2. Close with force-limited velocity motors, until the fingers stop; then squeeze.
    for (k, &j) in hand.joints.iter().enumerate() {
        let side = if k == 0 { -1.0 } else { 1.0 };
        if let Some(joint) = world.impulse_joints.get_mut(j, true) {
            joint.data.set_motor_velocity(JointAxis::LinX, side * g.closing_speed_mps as f32, 2_000.0);
            joint.data.set_motor_max_force(JointAxis::LinX, g.max_force_n as f32);
        }
    }
    let mut still = 0;
    let min_close = steps_for(0.05);
    for k in 0..steps_for(p.close_max_s) {
        step(&mut world, Some(world_from_tcp), &mut out);
        let speed = hand
            .fingers
            .iter()
            .map(|&f| {
                let v = world.bodies[f].linvel() - world.bodies[hand.palm].linvel();
                f64::from(v.length())
            })
            .fold(0.0, f64::max);
        still = if speed < 0.002 { still + 1 } else { 0 };
        if k >= min_close && still >= 5 {
            break;
        }
    }
    for _ in 0..steps_for(p.squeeze_s) {
        step(&mut world, Some(world_from_tcp), &mut out);
    }
    let z0 = f64::from(world.bodies[target_body].translation().z);
    // The tier test: rose with the hand, touches a finger, fingers more than 10 % open.
    let check = |world: &PhysicsWorld, out: &mut GraspOutcome, stage: &str| -> bool {
        let rise = f64::from(world.bodies[target_body].translation().z) - z0;
        let open = opening(world, &hand, g);
        let ok =
            rise >= p.lift_m / 2.0 && touches(world, &hand, target_collider) && open > 0.1 * g.max_opening_m;
        if !ok && out.failure.is_none() {
            out.failure = Some(format!(
                "{stage}: object rose {:.1} cm, fingers {:.1} mm open, contact {}",
                rise * 100.0,
                open * 1e3,
                touches(world, &hand, target_collider)
            ));
        }
        ok
    };
    // 3. Lift.
    let n = steps_for(p.lift_s);
    let mut lifted_pose = world_from_tcp;
    for k in 1..=n {
        let s = smoothstep(f64::from(k) / f64::from(n));
        lifted_pose =
            Pose::new(world_from_tcp.rotation, world_from_tcp.translation_m + Vector3::z() * (p.lift_m * s));
        step(&mut world, Some(lifted_pose), &mut out);
    }
    out.opening_after_lift_m = opening(&world, &hand, g);
    out.object_rise_m = f64::from(world.bodies[target_body].translation().z) - z0;
    let poses = |world: &PhysicsWorld| -> Vec<Pose> {
        handles.iter().map(|h| from_rapier(world.bodies[*h].position())).collect()
    };
    out.lifted = check(&world, &mut out, "lift");
    if !out.lifted {
        return (out, poses(&world));
    }
    // 4. Hold.
    for _ in 0..steps_for(p.hold_s) {
        step(&mut world, Some(lifted_pose), &mut out);
    }
    out.held = check(&world, &mut out, "hold");
    if !out.held {
        return (out, poses(&world));
    }
    // 5. Tug: m·g along five directions in turn.
    let weight = (mass * 9.81) as f32;
    let directions = [Vector::X, -Vector::X, Vector::Y, -Vector::Y, -Vector::Z];
    let names = ["+x", "-x", "+y", "-y", "-z"];
    for (dir, name) in directions.iter().zip(names) {
        for _ in 0..steps_for(p.tug_s) {
            let body = &mut world.bodies[target_body];
            body.reset_forces(true);
            body.add_force(*dir * weight, true);
            step(&mut world, Some(lifted_pose), &mut out);
        }
        world.bodies[target_body].reset_forces(true);
        if !check(&world, &mut out, &format!("tug {name}")) {
            return (out, poses(&world));
        }
    }
    out.survived_tug = true;
    (out, poses(&world))
}
