//! Executes a planned grasp in the **true** settled scene with rapier: a parallel-jaw hand (the
//! Franka hand or the wide gripper) or a suction cup (the flat cup, the soft bellows cup or the
//! vacuum pad: one model, each with its own `SuctionSpec`).
//!
//! **Parallel jaw.** The hand is a kinematic (position-driven) palm; the two fingers are dynamic
//! bodies on prismatic joints, pre-shaped to the planned width plus 1 cm each side, closed by
//! velocity motors whose force is capped at the gripper's force limit (70 N for the Franka hand), so
//! the squeeze is force-limited as on the real hand; once closed they are coupled (held symmetric
//! about the TCP, as the hands' linkages hold them). *Holding*:
//! both pads touch the object and either have not met or squeeze it with their inner faces (each
//! pad's contact normal within 45° of the closing axis, pointing at the other pad). VGN's rule,
//! fingers more than 10 % open, would call a 6 mm domino squeezed between the pads dropped:
//! rapier's soft contacts let a 70 N squeeze sink the pads in by a few millimetres, until they
//! meet inside a thin object.
//!
//! **Suction cup** (the flat cup, the bellows cup and the pad are one model with their own
//! `SuctionSpec`). The tool is a kinematic rigid cylinder behind the cup's bellows. At the end of
//! the approach the cup stops where its axis meets the true surface, and the **seal** is judged on
//! the true geometry under the lip: 31 rays along the axis (24 on the lip, 6 at half its radius, the
//! centre) must all meet the target first; the lip's points must fit a plane within
//! `seal_flatness_m`, tilted at most `seal_max_tilt_deg` from the axis and within the bellows'
//! stroke, and the surface inside may rise into the cup by at most `cup_depth_m` (a fruit seals; a
//! hole, an edge or a step under the lip does not). A sealed cup holds the object at the lip by a stiff spring (25 Hz, critically damped)
//! whose force is limited as the vacuum limits it: the pull towards the tool to `ΔP·πr²`, the shear
//! to `μ·N` with `N = ΔP·πr² − pull` the lip's load on the surface, the twist to `μ·N·⅔r` and the
//! peeling moment to `N·r/2`. A load beyond these lets the object drift; a drift of `seal_break_m` at
//! the lip or a tilt of `seal_break_deg` breaks the seal, and the object falls. *Holding*: the seal
//! is intact.
//!
//! Stages, each checked before the next one runs (the tiers nest):
//!
//! 1. **approach**: the open hand moves from the pre-grasp (`pre_grasp_m` back along the approach
//!    axis) to the grasp pose (the cup: to the true surface);
//! 2. **close**: the fingers close until they stop, then squeeze for a short settle time (the cup:
//!    seal, or fail with the reason);
//! 3. **lift** by `lift_m` (10 cm) straight up — tier 1, *lifted*: the object rose with the hand by at
//!    least half the lift and is held;
//! 4. **hold** for `hold_s` (1 s) — tier 2, *held*, by the same test;
//! 5. **tug**: a force of m·g on the object along +x, −x, +y, −y and −z of the world, in turn, for
//!    `tug_s` each — tier 3, *survived the tug*;
//! 6. **transport**: the hand moves `transport_m` (30 cm) along +x of the world and turns by
//!    `transport_turn_deg` (90°) about the vertical through the TCP, on one minimum-jerk profile of
//!    `transport_s` (1 s: peak 1.7 m/s², 2.4 rad/s) — tier 4, *transported*. From here on the rest of
//!    the scene is out of the world (the tier measures the hold under a realistic move, not path
//!    planning);
//! 7. **place upright** (when the grasp carries the planner's belief, `tcp_from_object`): a place
//!    table (60 × 60 cm) appears under the hand with its top at the height of the support the object
//!    was taken from (the workcell is known to the robot; the object's pose is not). From the belief
//!    alone, the hand turns the object about its believed centre so that its believed up axis
//!    points up — of the directions object y takes under the category's symmetries, the one nearest
//!    vertical (`SymLabel::nearest_up`: a lying marker would roll to no purpose otherwise) — raised
//!    so that its believed bottom clears the table by 3 cm; lowers it until its believed bottom is
//!    `place_clearance_m` above the table, creeps on down until the object touches the table (a
//!    guarded move: what the wrist's force sensor feels; at most `place_creep_m` further), releases
//!    (fingers open, or vacuum off), retreats 10 cm and the object settles for `place_settle_s` —
//!    tier 5, *placed upright*: it rests with its up axis (any of those directions) within
//!    `upright_tol_deg` (10°) of vertical and its centre within `place_tol_m` (2 cm) horizontally of
//!    the spot the plan set it down on.
//!
//! Only objects near the target (and every fixture) take part: far objects cannot touch the hand
//! within 10 cm of lift, and leaving them out keeps a trial fast. Deterministic: a fresh world per
//! trial, inserted in a fixed order, with rapier's enhanced determinism.

use crate::Catalog;
use crate::physics::{
    BodyInput, FixtureInput, JointInput, PartShape, SettleParams, from_rapier, insert_bodies,
    insert_fixtures, new_world, to_rapier, vec3,
};
use nalgebra::Vector3;
use posebench_core::{
    Grasp, GraspOutcome, GripperKind, GripperSet, GripperSpec, PlaceOutcome, Pose, Scene, SuctionSpec,
    SymLabel,
};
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
    /// Transport distance along +x of the world, m. Default 0.30.
    pub transport_m: f64,
    /// Turn about the vertical during the transport, degrees. Default 90.
    pub transport_turn_deg: f64,
    /// Transport duration (one minimum-jerk profile), s. Default 1.0.
    pub transport_s: f64,
    /// Run the place stage (when the grasp carries the planner's belief). Default true.
    pub place: bool,
    /// Turning the object upright, s. Default 0.8.
    pub place_turn_s: f64,
    /// Lowering it onto the table, s. Default 0.6.
    pub place_lower_s: f64,
    /// Gap between the believed bottom and the table at release, m. Default 0.005.
    pub place_clearance_m: f64,
    /// How far below `place_clearance_m` the hand creeps at most, at
    /// [`PLACE_CREEP_SPEED_M_S`], until the object touches the table, m. Default 0.01.
    pub place_creep_m: f64,
    /// Opening the fingers or venting the cup, s. Default 0.3.
    pub release_s: f64,
    /// Retreat of the hand after release (back along its approach axis), m. Default 0.10.
    pub retreat_m: f64,
    /// Retreat duration, s. Default 0.4.
    pub retreat_s: f64,
    /// Settling after the retreat, s. Default 1.0.
    pub place_settle_s: f64,
    /// Largest angle of the up axis from vertical for *placed upright*, degrees. Default 10.
    pub upright_tol_deg: f64,
    /// Largest horizontal distance from the planned spot for *placed upright*, m. Default 0.02.
    pub place_tol_m: f64,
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
            transport_m: 0.30,
            transport_turn_deg: 90.0,
            transport_s: 1.0,
            place: true,
            place_turn_s: 0.8,
            place_lower_s: 0.6,
            place_clearance_m: 0.005,
            place_creep_m: 0.01,
            release_s: 0.3,
            retreat_m: 0.10,
            retreat_s: 0.4,
            place_settle_s: 1.0,
            upright_tol_deg: 10.0,
            place_tol_m: 0.02,
            contact_hz: 240.0,
            contact_damping_ratio: 1.0,
            solver_iterations: 8,
        }
    }
}

/// The scene's physical content, resolved once (colliders from the catalog) for many trials.
pub struct GraspWorld {
    pub(crate) fixtures: Vec<FixtureInput>,
    pub(crate) bodies: Vec<BodyInput>,
    pub(crate) instance_ids: Vec<u32>,
    pub(crate) sizes_m: Vec<Vector3<f64>>,
    pub(crate) symmetry: Vec<SymLabel>,
    /// The objects that are parts of articulated fixtures (colliders of their fixture's body, among
    /// `fixtures`), not free bodies.
    pub(crate) parts: Vec<Part>,
}

/// An object that is a part of an articulated fixture's body.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Part {
    pub(crate) instance_id: u32,
    /// The fixture it is attached to (index into `fixtures`).
    pub(crate) fixture: usize,
    /// Its own entry in `fixtures`.
    pub(crate) index: usize,
}

/// The tool a trial runs with.
#[derive(Clone, Copy, Debug)]
pub enum Tool<'a> {
    /// A parallel-jaw hand.
    Jaw(&'a GripperSpec),
    /// A suction cup.
    Suction(&'a SuctionSpec),
}

impl<'a> Tool<'a> {
    /// The tool of a grasp's gripper kind.
    pub fn of(kind: GripperKind, set: &'a GripperSet) -> Tool<'a> {
        match kind {
            GripperKind::Franka => Tool::Jaw(&set.franka),
            GripperKind::Wide => Tool::Jaw(&set.wide),
            GripperKind::Suction => Tool::Suction(&set.suction),
            GripperKind::Bellows => Tool::Suction(&set.bellows),
            GripperKind::Pad => Tool::Suction(&set.pad),
        }
    }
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
        let mut fixtures: Vec<FixtureInput> = scene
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
                shape: None,
            })
            .collect();
        let mut shapes: BTreeMap<String, SharedShape> = BTreeMap::new();
        let mut bodies = Vec::with_capacity(scene.objects.len());
        let mut parts = Vec::new();
        let mut free = Vec::with_capacity(scene.objects.len());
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
            if let Some(name) = &o.attached_to {
                let &fixture = index
                    .get(name.as_str())
                    .ok_or_else(|| model_err(format!("attached to {name:?}, which is not in the scene")))?;
                parts.push(Part { instance_id: o.instance_id, fixture, index: fixtures.len() });
                fixtures.push(FixtureInput {
                    world_from_fixture: o.world_from_object,
                    size_m: o.size_m,
                    joint: None,
                    attached_to: Some(fixture),
                    shape: Some(PartShape {
                        shape,
                        density_kg_m3: o.material.density_kg_m3,
                        friction: o.material.friction,
                    }),
                });
                continue;
            }
            free.push(o);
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
            instance_ids: free.iter().map(|o| o.instance_id).collect(),
            sizes_m: free.iter().map(|o| o.size_m).collect(),
            symmetry: free.iter().map(|o| o.symmetry).collect(),
            parts,
        })
    }

    /// Simulates one parallel-jaw grasp of `instance_id`, planned elsewhere, in this world.
    pub fn execute(
        &self,
        instance_id: u32,
        grasp: &Grasp,
        gripper: &GripperSpec,
        params: &GraspParams,
    ) -> Result<GraspOutcome, GraspError> {
        self.execute_with_poses(instance_id, grasp, Tool::Jaw(gripper), params).map(|(o, _)| o)
    }

    /// Simulates one grasp with the gripper it was planned for (`grasp.gripper`).
    pub fn execute_with(
        &self,
        instance_id: u32,
        grasp: &Grasp,
        grippers: &GripperSet,
        params: &GraspParams,
    ) -> Result<GraspOutcome, GraspError> {
        self.execute_with_poses(instance_id, grasp, Tool::of(grasp.gripper, grippers), params).map(|(o, _)| o)
    }

    /// As [`GraspWorld::execute`], and the final pose of every object that took part (by instance
    /// id), for clutter rounds that go on from the disturbed scene.
    pub fn execute_with_poses(
        &self,
        instance_id: u32,
        grasp: &Grasp,
        tool: Tool<'_>,
        params: &GraspParams,
    ) -> Result<(GraspOutcome, Vec<(u32, Pose)>), GraspError> {
        let (target, chosen, subset, target_local) = self.neighbourhood(instance_id, params)?;
        let (outcome, poses) =
            simulate(&self.fixtures, &subset, target_local, self.symmetry[target], grasp, tool, params);
        Ok((outcome, chosen.iter().zip(poses).map(|(&i, p)| (self.instance_ids[i], p)).collect()))
    }

    /// The target's index, the indices of the bodies that take part in its trial (the target and
    /// its neighbours within `neighbourhood_m` plus its half diagonal), those bodies, and the
    /// target's index among them.
    fn neighbourhood(
        &self,
        instance_id: u32,
        params: &GraspParams,
    ) -> Result<(usize, Vec<usize>, Vec<BodyInput>, usize), GraspError> {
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
        let subset: Vec<BodyInput> = chosen.iter().map(|&i| self.bodies[i].clone()).collect();
        let target_local = chosen.iter().position(|&i| i == target).unwrap_or(0);
        Ok((target, chosen, subset, target_local))
    }

    /// Whether a suction cup at `world_from_tcp` (lip centre, axis z into the surface), approached
    /// from `pre_grasp_m` back, would seal on the object's **true** geometry in the settled scene:
    /// the same approach and seal test as a trial's, without running it. An evaluation-side label
    /// (which objects the cup could take), never used for planning.
    pub fn seals(
        &self,
        instance_id: u32,
        world_from_tcp: &Pose,
        cup: &SuctionSpec,
        params: &GraspParams,
    ) -> Result<Result<(), String>, GraspError> {
        let (_, _, subset, target) = self.neighbourhood(instance_id, params)?;
        let mut world = new_world(params.dt_s);
        insert_fixtures(&mut world, &self.fixtures, true);
        let handles = insert_bodies(&mut world, &subset, &SettleParams::default());
        let target_collider = world.bodies[handles[target]].colliders()[0];
        let axis = world_from_tcp.rotation * Vector3::z();
        let pre =
            Pose::new(world_from_tcp.rotation, world_from_tcp.translation_m - axis * params.pre_grasp_m);
        let tool = build_cup(&mut world, &pre, cup);
        // One collision pass, so that the scene's queries see every collider (nothing moves).
        world.detect_collisions(&(), &());
        let at = cup_contact(&world, &tool, &pre, world_from_tcp, params);
        Ok(seal_test(&world, &tool, &at, target_collider).map(|_| ()))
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
    let mut settled_bodies = outcome.bodies.into_iter();
    for mut o in next.objects {
        // A fixture's part stays on its fixture (held where it is while the rest settles).
        if o.attached_to.is_some() {
            kept.push(o);
            continue;
        }
        let Some(b) = settled_bodies.next() else { break };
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

pub(crate) struct Hand {
    /// Once closed: half the opening between the finger centres when they stopped, about which they
    /// are then held symmetric (see [`couple_fingers`]).
    pub(crate) coupled: Option<f64>,
    pub(crate) palm: RigidBodyHandle,
    pub(crate) fingers: [RigidBodyHandle; 2],
    finger_colliders: [ColliderHandle; 2],
    joints: [ImpulseJointHandle; 2],
}

pub(crate) fn build_hand(
    world: &mut PhysicsWorld,
    world_from_tcp: &Pose,
    g: &GripperSpec,
    opening_m: f64,
) -> Hand {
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
    let preshape = (opening_m.min(g.max_opening_m) / 2.0 + g.finger_thickness_m / 2.0) as f32;
    let mut fingers = Vec::new();
    let mut colliders = Vec::new();
    let mut joints = Vec::new();
    for side in [1.0f32, -1.0] {
        let tcp_from_finger =
            Pose::new(nalgebra::Rotation3::identity(), Vector3::new(0.0, f64::from(side * preshape), 0.0));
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
            .motor_position(side * preshape, 2_000.0, 100.0)
            .motor_max_force(g.max_force_n as f32);
        joints.push(world.impulse_joints.insert(palm, handle, joint, true));
        fingers.push(handle);
    }
    Hand {
        coupled: None,
        palm,
        fingers: [fingers[0], fingers[1]],
        finger_colliders: [colliders[0], colliders[1]],
        joints: [joints[0], joints[1]],
    }
}

/// Distance between the finger centres along the closing axis, m.
pub(crate) fn finger_gap(world: &PhysicsWorld, hand: &Hand) -> f64 {
    let palm = from_rapier(world.bodies[hand.palm].position()).inverse();
    let y = |h: RigidBodyHandle| {
        let p = from_rapier(world.bodies[h].position()).translation_m;
        palm.transform_point(&p.into()).y
    };
    y(hand.fingers[0]) - y(hand.fingers[1])
}

/// Distance between the finger pads, m.
fn opening(world: &PhysicsWorld, hand: &Hand, g: &GripperSpec) -> f64 {
    finger_gap(world, hand) - g.finger_thickness_m
}

pub(crate) fn touches(world: &PhysicsWorld, hand: &Hand, target: ColliderHandle) -> bool {
    pads_touching(world, hand, target) > 0
}

/// How many of the two finger pads touch the target.
fn pads_touching(world: &PhysicsWorld, hand: &Hand, target: ColliderHandle) -> usize {
    hand.finger_colliders
        .iter()
        .filter(|&&f| world.narrow_phase.contact_pair(f, target).is_some_and(|p| p.has_any_active_contact()))
        .count()
}

/// How many of the two pads press on the target with their inner face: a contact normal (from the
/// finger to the target) within 45° of the closing axis, pointing towards the other finger.
fn pads_squeezing(world: &PhysicsWorld, hand: &Hand, target: ColliderHandle) -> usize {
    let closing = from_rapier(world.bodies[hand.palm].position()).rotation * Vector3::y();
    let cos_max = std::f64::consts::FRAC_PI_4.cos();
    hand.finger_colliders
        .iter()
        .zip([1.0, -1.0])
        .filter(|&(&f, side)| {
            let Some(pair) = world.narrow_phase.contact_pair(f, target) else { return false };
            let sign = if pair.collider1 == f { 1.0 } else { -1.0 };
            pair.manifolds().iter().any(|m| {
                !m.data.solver_contacts.is_empty()
                    && (v64(m.data.normal) * sign).dot(&(-side * closing)) >= cos_max
            })
        })
        .count()
}

/// The speed of the place's guarded creep towards the table, m/s.
pub const PLACE_CREEP_SPEED_M_S: f64 = 0.02;

/// How close the object's nearest point comes to the table for the guarded creep to stop, m.
const PLACE_TOUCH_M: f64 = 0.0005;

/// Least opening of a hand that holds something between its pads unless both pads squeeze it
/// ([`pads_squeezing`]), m: closed flatter, the pads meet and whatever they touch may be at their
/// edge.
pub const MIN_HOLD_OPENING_M: f64 = 0.001;

/// Drives the finger motors: closing (`close`) or opening, at the gripper's speed and force limit.
pub(crate) fn drive_fingers(world: &mut PhysicsWorld, hand: &Hand, g: &GripperSpec, close: bool) {
    for (k, &j) in hand.joints.iter().enumerate() {
        let side = if (k == 0) == close { -1.0 } else { 1.0 };
        if let Some(joint) = world.impulse_joints.get_mut(j, true) {
            joint.data.set_motor_velocity(JointAxis::LinX, side * g.closing_speed_mps as f32, 2_000.0);
            joint.data.set_motor_max_force(JointAxis::LinX, g.max_force_n as f32);
        }
    }
}

/// Mechanically coupled fingers, as on the Franka hand and the 2F-140: once closed, both fingers are
/// held symmetric about the TCP by position motors 2 mm inside where they stopped (squeezing with
/// 90 % of the force limit each when centred; fixed targets, so the pads do not ratchet into a
/// thin object), so the object stays centred between them as the linkage keeps it,
/// instead of drifting between two saturated force motors (measured: a can moved 2–3 cm in the wide
/// gripper's hand during a slow 90° turn without this).
pub(crate) fn couple_fingers(world: &mut PhysicsWorld, hand: &Hand, g: &GripperSpec) {
    let Some(half) = hand.coupled else { return };
    let squeeze = 0.002;
    let stiffness = (0.9 * g.max_force_n / squeeze) as f32;
    for (k, &j) in hand.joints.iter().enumerate() {
        let side = if k == 0 { 1.0 } else { -1.0 };
        if let Some(joint) = world.impulse_joints.get_mut(j, false) {
            joint.data.set_motor_position(
                JointAxis::LinX,
                (side * (half - squeeze)) as f32,
                stiffness,
                200.0,
            );
            joint.data.set_motor_max_force(JointAxis::LinX, g.max_force_n as f32);
        }
    }
}

pub(crate) fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// Sets a kinematic body's next pose, with the quaternion on the same side as its current one: a
/// sign flip between steps (a TCP pointing down sits near `w = 0`) would read as a full turn in one
/// step and fling whatever the body holds.
pub(crate) fn set_kinematic(world: &mut PhysicsWorld, body: RigidBodyHandle, pose: &Pose) {
    let mut next = to_rapier(pose);
    let now = world.bodies[body].position().rotation;
    if now.dot(next.rotation) < 0.0 {
        next.rotation = -next.rotation;
    }
    world.bodies[body].set_next_kinematic_position(next);
}

/// The `n` steps of a move on `profile`: its value at `k / n` for `k = 1..=n`.
pub(crate) fn ramp(n: u32, profile: fn(f64) -> f64) -> impl Iterator<Item = f64> {
    (1..=n).map(move |k| profile(f64::from(k) / f64::from(n)))
}

/// The minimum-jerk profile `10τ³ − 15τ⁴ + 6τ⁵` (peak acceleration 5.77·D/T² over a move D in T).
pub(crate) fn min_jerk(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * x * (10.0 + x * (-15.0 + 6.0 * x))
}

/// The rotation vector (axis × angle) of a rotation, rad.
fn rotvec(r: &nalgebra::Rotation3<f64>) -> Vector3<f64> {
    nalgebra::UnitQuaternion::from_rotation_matrix(r).scaled_axis()
}

fn v64(v: Vector) -> Vector3<f64> {
    Vector3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z))
}

/// A suction cup: its kinematic tool and, once sealed, the spring that holds the object at the lip.
struct Cup {
    tool: RigidBodyHandle,
    spec: SuctionSpec,
    /// The attachment: the lip's point on the object (object frame) and the object in the cup's
    /// frame, set when the cup seals.
    attached: Option<(Vector3<f64>, Pose)>,
    /// Why the seal broke.
    broken: Option<String>,
    /// The cup's pose commanded for the previous step (for its velocity).
    previous: Pose,
}

fn build_cup(world: &mut PhysicsWorld, world_from_tcp: &Pose, s: &SuctionSpec) -> Cup {
    let tool =
        world.bodies.insert(RigidBodyBuilder::kinematic_position_based().pose(to_rapier(world_from_tcp)));
    let half = (s.tool_length_m / 2.0) as f32;
    // A cylinder along the TCP z axis, behind the bellows.
    let collider = ColliderBuilder::cylinder(half, s.tool_radius_m as f32)
        .rotation(Vector::new(std::f32::consts::FRAC_PI_2, 0.0, 0.0))
        .translation(Vector::new(0.0, 0.0, -(s.bellows_m as f32 + half)))
        .friction(0.5);
    world.colliders.insert_with_parent(collider.build(), tool, &mut world.bodies);
    Cup { tool, spec: s.clone(), attached: None, broken: None, previous: *world_from_tcp }
}

/// Where a cup approaching from `pre` towards `planned` stops: where its axis meets the first
/// surface within the pre-grasp distance and the bellows' stroke, else `planned` pushed on by the
/// stroke.
fn cup_contact(world: &PhysicsWorld, cup: &Cup, pre: &Pose, planned: &Pose, p: &GraspParams) -> Pose {
    let axis = planned.rotation * Vector3::z();
    let filter = QueryFilter::default().exclude_rigid_body(cup.tool);
    let reach = p.pre_grasp_m + cup.spec.bellows_m;
    let ray = Ray::new(vec3(&pre.translation_m), vec3(&axis));
    match world.cast_ray(&ray, reach as f32, true, filter) {
        Some((_, toi)) => Pose::new(planned.rotation, pre.translation_m + axis * f64::from(toi)),
        None => Pose::new(planned.rotation, planned.translation_m + axis * cup.spec.bellows_m),
    }
}

/// Judges the seal of a cup at `at` (the lip's centre, axis z into the surface) on the true
/// geometry: `Ok(d)` with the lip plane's distance at the centre along the axis, or why it does not
/// seal. The lip (24 rays on its circle) must meet the target everywhere and close: its points lie
/// within `seal_flatness_m` of a plane tilted at most `seal_max_tilt_deg` from the axis, over no
/// more than the bellows' stroke; inside the lip (the centre and 6 rays at half the radius) the
/// surface must be the target's too and may rise into the cup by at most `cup_depth_m` (a curved
/// surface such as a fruit's seals, as a bellows cup seals on one; a surface with a hole or an edge
/// under the lip does not).
fn seal_test(world: &PhysicsWorld, cup: &Cup, at: &Pose, target: ColliderHandle) -> Result<f64, String> {
    let s = &cup.spec;
    let back = 0.05;
    let reach = back + s.bellows_m + 0.02;
    let axis = at.rotation * Vector3::z();
    let filter = QueryFilter::default().exclude_rigid_body(cup.tool);
    let mut lip = Vec::new();
    for k in 0..24 {
        let a = f64::from(k) * std::f64::consts::TAU / 24.0;
        lip.push((s.cup_radius_m * a.cos(), s.cup_radius_m * a.sin()));
    }
    let mut inner = vec![(0.0, 0.0)];
    for k in 0..6 {
        let a = (f64::from(k) + 0.5) * std::f64::consts::TAU / 6.0;
        inner.push((0.5 * s.cup_radius_m * a.cos(), 0.5 * s.cup_radius_m * a.sin()));
    }
    let n_rays = lip.len() + inner.len();
    let mut other = 0;
    let mut miss = 0;
    let mut cast = |pts: &[(f64, f64)]| -> Vec<[f64; 3]> {
        let mut out = Vec::new();
        for &(x, y) in pts {
            let origin = at.transform_point(&nalgebra::Point3::new(x, y, -back)).coords;
            let ray = Ray::new(vec3(&origin), vec3(&axis));
            match world.cast_ray(&ray, reach as f32, true, filter) {
                Some((h, toi)) if h == target => out.push([x, y, f64::from(toi) - back]),
                Some(_) => other += 1,
                None => miss += 1,
            }
        }
        out
    };
    let ring = cast(&lip);
    let inside = cast(&inner);
    if other > 0 {
        return Err(format!("{other} of {n_rays} points under the cup lie on another body"));
    }
    if miss > 0 {
        return Err(format!(
            "{miss} of {n_rays} points under the cup meet no surface within the bellows' reach"
        ));
    }
    // The plane z = a·x + b·y + c through the lip's points (cup frame).
    let Some(coef) = posebench_core::lip_plane(ring.iter().map(|p| Vector3::new(p[0], p[1], p[2]))) else {
        return Err("degenerate surface under the cup".into());
    };
    let plane = |p: &[f64; 3]| coef.x * p[0] + coef.y * p[1] + coef.z;
    let residual = ring.iter().map(|p| (p[2] - plane(p)).abs()).fold(0.0, f64::max);
    let tilt_deg = coef.xy().norm().atan().to_degrees();
    let span = ring.iter().map(|p| p[2]).fold(f64::MIN, f64::max)
        - ring.iter().map(|p| p[2]).fold(f64::MAX, f64::min);
    // How far the surface inside the lip rises into the cup (towards the tool: smaller z).
    let rise = inside.iter().map(|p| plane(p) - p[2]).fold(0.0, f64::max);
    if residual > s.seal_flatness_m {
        return Err(format!(
            "surface under the lip not closed: {:.1} mm from a plane (seal needs ≤ {:.1} mm)",
            residual * 1e3,
            s.seal_flatness_m * 1e3
        ));
    }
    if tilt_deg > s.seal_max_tilt_deg {
        return Err(format!(
            "surface tilted {tilt_deg:.0}° from the cup's axis (seal needs ≤ {:.0}°)",
            s.seal_max_tilt_deg
        ));
    }
    if span > s.bellows_m {
        return Err(format!("lip would have to conform over {:.1} mm, beyond the bellows", span * 1e3));
    }
    if rise > s.cup_depth_m {
        return Err(format!(
            "surface rises {:.1} mm into the cup (its depth is {:.1} mm)",
            rise * 1e3,
            s.cup_depth_m * 1e3
        ));
    }
    Ok(coef.z)
}

/// Adds the sealed cup's force and torque on the object for the next step, limited as the vacuum limits
/// them (module docs); breaks the seal on too large a drift. The spring pulls the lip's point on the
/// object to the cup and the object's orientation towards where the cup took it (the force applied
/// at the centre of mass, stable whatever the lip's lever); the limits apply to the wrench this
/// makes at the lip.
fn cup_forces(world: &mut PhysicsWorld, cup: &mut Cup, target: RigidBodyHandle, now: &Pose, dt: f64) {
    let Some((lip_on_object, cup_from_object)) = cup.attached else { return };
    let body = &world.bodies[target];
    let x = from_rapier(body.position());
    let mass = f64::from(body.mass());
    let inertia = v64(body.mass_properties().local_mprops.principal_inertia());
    let i_min = inertia.x.min(inertia.y).min(inertia.z).max(1e-9);
    let com = v64(body.center_of_mass());
    let (v, w) = (v64(body.linvel()), v64(body.angvel()));
    let s = &cup.spec;
    let a = x.transform_point(&lip_on_object.into()).coords;
    let drift = (now.translation_m - a).norm();
    let desired = now.compose(&cup_from_object);
    let theta = rotvec(&(desired.rotation * x.rotation.inverse()));
    if drift > s.seal_break_m || theta.norm().to_degrees() > s.seal_break_deg {
        cup.broken = Some(format!(
            "seal broke: the object drifted {:.1} mm and tilted {:.1}° at the lip",
            drift * 1e3,
            theta.norm().to_degrees()
        ));
        cup.attached = None;
        return;
    }
    let omega = 2.0 * std::f64::consts::PI * 25.0;
    let v_cup = (now.translation_m - cup.previous.translation_m) / dt;
    let w_cup = rotvec(&(now.rotation * cup.previous.rotation.inverse())) / dt;
    // The translation spring holds the lip's point on the object at the cup (the object turns about
    // the lip as the bellows lets it, not about its centre of mass: a spring on the centre's position
    // would demand, for any tilt, a sideways force whose moment about a lip far above the centre
    // peels the cup off a resting box before it rises). Applied at the centre of mass; the lip's
    // moment that this takes is limited below with the orientation spring's.
    let v_lip = v + w.cross(&(a - com));
    let mut f = mass * omega * omega * (now.translation_m - a) + 2.0 * mass * omega * (v_cup - v_lip);
    let tau = i_min * omega * omega * theta + 2.0 * i_min * omega * (w_cup - w);
    // The wrench at the lip, limited in the cup's frame (z into the surface: a pull is −z).
    let lever = com - a;
    let moment = tau + lever.cross(&f);
    let n = now.rotation * Vector3::z();
    let f_vac = s.max_pull_n();
    let f_axial = f.dot(&n);
    let pull = (-f_axial).clamp(-2.0 * f_vac, f_vac);
    let load = f_vac - pull;
    let mut shear = f - f_axial * n;
    let shear_max = s.lip_friction * load;
    if shear.norm() > shear_max {
        shear *= shear_max / shear.norm();
    }
    f = shear - pull * n;
    let twist = moment.dot(&n);
    let twist_max = s.lip_friction * load * 2.0 / 3.0 * s.cup_radius_m;
    let mut peel = moment - twist * n;
    let peel_max = load * s.cup_radius_m / 2.0;
    if peel.norm() > peel_max {
        peel *= peel_max / peel.norm();
    }
    let moment = peel + twist.clamp(-twist_max, twist_max) * n;
    let tau = moment - lever.cross(&f);
    let body = &mut world.bodies[target];
    body.add_force(vec3(&f), true);
    body.add_torque(vec3(&tau), true);
}

/// The tool of a running trial.
enum Effector {
    Jaw(Hand, GripperSpec),
    Suction(Cup),
}

impl Effector {
    fn body(&self) -> RigidBodyHandle {
        match self {
            Effector::Jaw(h, _) => h.palm,
            Effector::Suction(c) => c.tool,
        }
    }

    /// Whether it holds the target (both pads touch it and they have not met, or the cup is
    /// sealed), and a description for a failure message.
    fn holds(&self, world: &PhysicsWorld, target: ColliderHandle) -> (bool, String) {
        match self {
            Effector::Jaw(hand, g) => {
                let open = opening(world, hand, g);
                let pads = pads_touching(world, hand, target);
                let squeezed = open > MIN_HOLD_OPENING_M || pads_squeezing(world, hand, target) == 2;
                (pads == 2 && squeezed, format!("fingers {:.1} mm open, {pads} of 2 pads touch", open * 1e3))
            }
            Effector::Suction(cup) => (
                cup.attached.is_some(),
                cup.broken.clone().unwrap_or_else(|| {
                    if cup.attached.is_some() { "sealed".into() } else { "not sealed".into() }
                }),
            ),
        }
    }
}

/// The rotation that turns `u` onto world up; `fallback` is the axis used when `u` points down.
fn to_up(u: &Vector3<f64>, fallback: &Vector3<f64>) -> nalgebra::Rotation3<f64> {
    let z = Vector3::z();
    let u = u.normalize();
    let axis = u.cross(&z);
    if axis.norm() > 1e-6 {
        let angle = u.dot(&z).clamp(-1.0, 1.0).acos();
        return nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle);
    }
    if u.z > 0.0 {
        return nalgebra::Rotation3::identity();
    }
    let h = Vector3::new(fallback.x, fallback.y, 0.0);
    let h = if h.norm() > 1e-6 { h } else { Vector3::x() };
    nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(h), std::f64::consts::PI)
}

/// Half the extent along world z of a box of full sides `size` at rotation `r`.
fn half_height(r: &nalgebra::Rotation3<f64>, size: &Vector3<f64>) -> f64 {
    (0..3).map(|k| r.matrix()[(2, k)].abs() * size[k] / 2.0).sum()
}

#[allow(clippy::too_many_lines)]
fn simulate(
    fixtures: &[FixtureInput],
    bodies: &[BodyInput],
    target: usize,
    symmetry: SymLabel,
    grasp: &Grasp,
    tool: Tool<'_>,
    p: &GraspParams,
) -> (GraspOutcome, Vec<Pose>) {
    let settle = SettleParams::default();
    let mut world = new_world(p.dt_s);
    // Stiffer contacts than settling's default (30 Hz, ζ = 10): a 70 N squeeze on a light finger
    // otherwise sinks centimetres into the object.
    world.integration_parameters.contact_softness =
        SpringCoefficients::new(p.contact_hz, p.contact_damping_ratio);
    world.integration_parameters.num_solver_iterations = p.solver_iterations;
    let fixture_handles = insert_fixtures(&mut world, fixtures, false);
    let handles = insert_bodies(&mut world, bodies, &settle);
    let target_body = handles[target];
    world.bodies[target_body].wake_up(true);
    let target_collider = world.bodies[target_body].colliders()[0];
    let mass = f64::from(world.bodies[target_body].mass());
    // The lowest point of the object where it rests: the top of the place table.
    let true_bottom = f64::from(world.colliders[target_collider].compute_aabb().mins.z);

    let world_from_tcp = grasp.world_from_tcp;
    let approach_axis = world_from_tcp.rotation * Vector3::z();
    let pre =
        Pose::new(world_from_tcp.rotation, world_from_tcp.translation_m - approach_axis * p.pre_grasp_m);
    let mut effector = match tool {
        Tool::Jaw(g) => {
            Effector::Jaw(build_hand(&mut world, &pre, g, g.preshape_m(grasp.width_m)), g.clone())
        }
        Tool::Suction(s) => Effector::Suction(build_cup(&mut world, &pre, s)),
    };
    let tool_body = effector.body();
    let dt = f64::from(p.dt_s);
    let steps_for = |s: f64| (s / dt).round().max(1.0) as u32;
    let mut out = GraspOutcome::default();
    // One step with the tool at `pose` and, during the tug, a force on the object. The object's
    // forces are set afresh each step: the cup's hold, then the tug.
    let step_with = |world: &mut PhysicsWorld,
                     effector: &mut Effector,
                     pose: Pose,
                     tug: Option<Vector>,
                     out: &mut GraspOutcome| {
        set_kinematic(world, tool_body, &pose);
        // Without waking it: a resting object may sleep (the cup's and the tug's forces wake it).
        let body = &mut world.bodies[target_body];
        body.reset_forces(false);
        body.reset_torques(false);
        match effector {
            Effector::Suction(cup) => {
                cup_forces(world, cup, target_body, &pose, dt);
                cup.previous = pose;
            }
            Effector::Jaw(hand, g) => couple_fingers(world, hand, g),
        }
        if let Some(f) = tug {
            world.bodies[target_body].add_force(f, true);
        }
        world.step();
        out.steps += 1;
    };
    let step = |world: &mut PhysicsWorld, effector: &mut Effector, pose: Pose, out: &mut GraspOutcome| {
        step_with(world, effector, pose, None, out);
    };
    let poses = |world: &PhysicsWorld| -> Vec<Pose> {
        handles.iter().map(|h| from_rapier(world.bodies[*h].position())).collect()
    };

    // 1. Approach (the cup: to where its axis meets the true surface, within the bellows' reach).
    let mut grasp_pose = world_from_tcp;
    if let Effector::Suction(cup) = &effector {
        world.step();
        out.steps += 1;
        grasp_pose = cup_contact(&world, cup, &pre, &world_from_tcp, p);
    }
    let travel = (grasp_pose.translation_m - pre.translation_m).dot(&approach_axis);
    for s in ramp(steps_for(p.approach_s), smoothstep) {
        let pose = Pose::new(world_from_tcp.rotation, pre.translation_m + approach_axis * (travel * s));
        step(&mut world, &mut effector, pose, &mut out);
    }
    // 2. Close (force-limited velocity motors until the fingers stop, then squeeze) or seal.
    match &mut effector {
        Effector::Jaw(hand, g) => {
            drive_fingers(&mut world, hand, g, true);
            let (fingers, palm) = (hand.fingers, hand.palm);
            let mut still = 0;
            let min_close = steps_for(0.05);
            for k in 0..steps_for(p.close_max_s) {
                step(&mut world, &mut effector, grasp_pose, &mut out);
                let speed = fingers
                    .iter()
                    .map(|&f| {
                        let v = world.bodies[f].linvel() - world.bodies[palm].linvel();
                        f64::from(v.length())
                    })
                    .fold(0.0, f64::max);
                still = if speed < 0.002 { still + 1 } else { 0 };
                if k >= min_close && still >= 5 {
                    break;
                }
            }
            if let Effector::Jaw(hand, _) = &mut effector {
                hand.coupled = Some(finger_gap(&world, hand) / 2.0);
            }
        }
        Effector::Suction(cup) => match seal_test(&world, cup, &grasp_pose, target_collider) {
            Ok(d) => {
                let x = from_rapier(world.bodies[target_body].position());
                let lip = grasp_pose.translation_m + approach_axis * d;
                let lip_on_object = x.inverse().transform_point(&lip.into()).coords;
                // The lip's point, not the tool, is what the spring holds at the cup's pose.
                grasp_pose = Pose::new(grasp_pose.rotation, lip);
                cup.attached = Some((lip_on_object, grasp_pose.inverse().compose(&x)));
                cup.previous = grasp_pose;
            }
            Err(why) => {
                out.failure = Some(format!("lift: no seal: {why}"));
                return (out, poses(&world));
            }
        },
    }
    for _ in 0..steps_for(p.squeeze_s) {
        step(&mut world, &mut effector, grasp_pose, &mut out);
    }
    let z0 = f64::from(world.bodies[target_body].translation().z);
    // The tier test: rose with the hand and is held.
    let check = |world: &PhysicsWorld, effector: &Effector, out: &mut GraspOutcome, stage: &str| -> bool {
        let rise = f64::from(world.bodies[target_body].translation().z) - z0;
        let (holds, how) = effector.holds(world, target_collider);
        let ok = rise >= p.lift_m / 2.0 && holds;
        if !ok && out.failure.is_none() {
            out.failure = Some(format!("{stage}: object rose {:.1} cm, {how}", rise * 100.0));
        }
        ok
    };
    // 3. Lift.
    let mut lifted_pose = grasp_pose;
    for s in ramp(steps_for(p.lift_s), smoothstep) {
        lifted_pose =
            Pose::new(grasp_pose.rotation, grasp_pose.translation_m + Vector3::z() * (p.lift_m * s));
        step(&mut world, &mut effector, lifted_pose, &mut out);
    }
    if let Effector::Jaw(hand, g) = &effector {
        out.opening_after_lift_m = opening(&world, hand, g);
    }
    out.object_rise_m = f64::from(world.bodies[target_body].translation().z) - z0;
    out.lifted = check(&world, &effector, &mut out, "lift");
    if !out.lifted {
        return (out, poses(&world));
    }
    // 4. Hold.
    for _ in 0..steps_for(p.hold_s) {
        step(&mut world, &mut effector, lifted_pose, &mut out);
    }
    out.held = check(&world, &effector, &mut out, "hold");
    if !out.held {
        return (out, poses(&world));
    }
    // 5. Tug: m·g along five directions in turn.
    let weight = (mass * 9.81) as f32;
    let directions = [Vector::X, -Vector::X, Vector::Y, -Vector::Y, -Vector::Z];
    let names = ["+x", "-x", "+y", "-y", "-z"];
    for (dir, name) in directions.iter().zip(names) {
        for _ in 0..steps_for(p.tug_s) {
            step_with(&mut world, &mut effector, lifted_pose, Some(*dir * weight), &mut out);
        }
        if !check(&world, &effector, &mut out, &format!("tug {name}")) {
            return (out, poses(&world));
        }
    }
    out.survived_tug = true;
    // 6. Transport, alone with the object: the rest of the scene leaves the world.
    for (k, h) in handles.iter().enumerate() {
        if k != target {
            world.bodies[*h].set_enabled(false);
        }
    }
    for h in &fixture_handles {
        world.bodies[*h].set_enabled(false);
    }
    let mut carried = lifted_pose;
    for s in ramp(steps_for(p.transport_s), min_jerk) {
        let yaw =
            nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), p.transport_turn_deg.to_radians() * s);
        carried = Pose::new(
            yaw * lifted_pose.rotation,
            lifted_pose.translation_m + Vector3::x() * (p.transport_m * s),
        );
        step(&mut world, &mut effector, carried, &mut out);
    }
    out.transported = check(&world, &effector, &mut out, "transport");
    if !out.transported {
        return (out, poses(&world));
    }
    // 7. Place upright, from the planner's belief only.
    let (Some(tcp_from_object), Some(size)) = (grasp.tcp_from_object, grasp.object_size_m) else {
        return (out, poses(&world));
    };
    if !p.place {
        return (out, poses(&world));
    }
    let believed = carried.compose(&tcp_from_object);
    let centre = believed.translation_m;
    let up = to_up(&symmetry.nearest_up(&believed.rotation), &(carried.rotation * Vector3::x()));
    let (axis, angle) = up.axis_angle().unwrap_or((Vector3::z_axis(), 0.0));
    let half_up = size.y / 2.0;
    let table_top = true_bottom;
    let table = world.bodies.insert(RigidBodyBuilder::fixed().translation(Vector::new(
        centre.x as f32,
        centre.y as f32,
        (table_top - 0.025) as f32,
    )));
    let table_collider = world.colliders.insert_with_parent(
        ColliderBuilder::cuboid(0.3, 0.3, 0.025).friction(0.7).build(),
        table,
        &mut world.bodies,
    );
    let raised = Vector3::new(
        centre.x,
        centre.y,
        centre.z.max(table_top + 0.03 + half_up.max(half_height(&believed.rotation, &size))),
    );
    let hand_at = |r: &nalgebra::Rotation3<f64>, c: &Vector3<f64>| {
        Pose::new(r * carried.rotation, c + r * (carried.translation_m - centre))
    };
    let mut held_pose = carried;
    for s in ramp(steps_for(p.place_turn_s), smoothstep) {
        let r = nalgebra::Rotation3::from_axis_angle(&axis, angle * s);
        held_pose = hand_at(&r, &(centre + (raised - centre) * s));
        step(&mut world, &mut effector, held_pose, &mut out);
    }
    let spot = Vector3::new(raised.x, raised.y, table_top + half_up + p.place_clearance_m);
    for s in ramp(steps_for(p.place_lower_s), smoothstep) {
        held_pose = hand_at(&up, &(raised + (spot - raised) * s));
        step(&mut world, &mut effector, held_pose, &mut out);
    }
    // A guarded move: creep down until the object touches the table (what the wrist's force
    // sensor feels), at most `place_creep_m` further, so that nothing drops onto a narrow end.
    let touching = |world: &PhysicsWorld| {
        world.narrow_phase.contact_pair(table_collider, target_collider).is_some_and(|c| {
            c.manifolds().iter().any(|m| m.points.iter().any(|q| q.dist <= PLACE_TOUCH_M as f32))
        })
    };
    let creep_step = PLACE_CREEP_SPEED_M_S * dt;
    let mut crept = 0.0;
    while !touching(&world) && crept < p.place_creep_m {
        crept += creep_step;
        held_pose = Pose::new(held_pose.rotation, held_pose.translation_m - Vector3::z() * creep_step);
        step(&mut world, &mut effector, held_pose, &mut out);
    }
    match &mut effector {
        Effector::Jaw(hand, g) => {
            hand.coupled = None;
            drive_fingers(&mut world, hand, g, false);
        }
        Effector::Suction(cup) => cup.attached = None,
    }
    for _ in 0..steps_for(p.release_s) {
        step(&mut world, &mut effector, held_pose, &mut out);
    }
    let back = held_pose.rotation * Vector3::z();
    let mut retreated = held_pose;
    for s in ramp(steps_for(p.retreat_s), smoothstep) {
        retreated = Pose::new(held_pose.rotation, held_pose.translation_m - back * (p.retreat_m * s));
        step(&mut world, &mut effector, retreated, &mut out);
    }
    for _ in 0..steps_for(p.place_settle_s) {
        step(&mut world, &mut effector, retreated, &mut out);
    }
    let fin = from_rapier(world.bodies[target_body].position());
    let err = symmetry.upright_err_deg(&fin.rotation);
    let off = (fin.translation_m - spot).xy().norm();
    out.place = Some(PlaceOutcome { upright_err_deg: err, target_err_cm: off * 100.0 });
    out.placed_upright = err <= p.upright_tol_deg && off <= p.place_tol_m;
    if !out.placed_upright && out.failure.is_none() {
        out.failure =
            Some(format!("place: rests {err:.1}° from upright, {:.1} cm from the spot", off * 100.0));
    }
    (out, poses(&world))
}
