//! Physical settling with rapier3d: objects are placed (dropped from a small height or packed) and
//! simulated until every body is at rest by a stated rule, with a cap on simulated time.
//!
//! **Rest rule** ([`SettleParams`]): a body is at rest once its linear speed is below
//! `rest_speed_mps` (5 mm/s) *and* its angular speed below `rest_angular_radps` (0.05 rad/s) for
//! `rest_steps` (30) consecutive steps; the scene is settled when all bodies are, or stops at
//! `max_steps`. Sleep is not used as the stop rule (round objects rarely sleep); a small angular
//! damping stands in for rolling resistance, which rapier lacks.
//!
//! Bodies that leave the workspace are removed as soon as they do. At the end, of every contact
//! deeper than `max_penetration_m` one side is removed: the object in an object–fixture contact,
//! the later-placed object (the one that came down on the other) of two; a contact with a body
//! already removed no longer counts. Both kinds of removal are recorded with the reason.
//!
//! Determinism: rapier's `enhanced-determinism`, no parallel solver, bodies and colliders inserted in
//! a fixed order, and every input derived from the scene seed: the same seed gives bitwise-identical
//! poses, whatever the thread count.

use nalgebra::{Quaternion, Rotation3, UnitQuaternion, Vector3};
use posebench_core::{Pose, SettleQuality};
use rapier3d::prelude::*;

/// How settling runs. `Default` is the benchmark's setting.
#[derive(Clone, Debug, PartialEq)]
pub struct SettleParams {
    /// Time step, s. Default 1/120 s.
    pub dt_s: f32,
    /// Step cap. Default 960 (8 s simulated).
    pub max_steps: u32,
    /// Rest threshold on linear speed, m/s. Default 0.005.
    pub rest_speed_mps: f32,
    /// Rest threshold on angular speed, rad/s. Default 0.05.
    pub rest_angular_radps: f32,
    /// Consecutive steps below both thresholds. Default 30.
    pub rest_steps: u32,
    /// Linear damping of objects, 1/s. Default 0.05.
    pub linear_damping: f32,
    /// Angular damping of objects (stands in for rolling resistance), 1/s. Default 2.0.
    pub angular_damping: f32,
    /// Penetration above which a body counts as interpenetrating at the end, m. Default 0.005.
    pub max_penetration_m: f32,
    /// Displacement from the placement above which `moved_far` is set, m. Default 0.05.
    pub moved_far_m: f32,
}

impl Default for SettleParams {
    fn default() -> Self {
        SettleParams {
            dt_s: 1.0 / 120.0,
            max_steps: 960,
            rest_speed_mps: 0.005,
            rest_angular_radps: 0.05,
            rest_steps: 30,
            linear_damping: 0.05,
            angular_damping: 2.0,
            max_penetration_m: 0.005,
            moved_far_m: 0.05,
        }
    }
}

/// An axis-aligned region of the world; bodies outside it are removed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Workspace {
    /// Lower corner, m.
    pub min_m: [f64; 3],
    /// Upper corner, m.
    pub max_m: [f64; 3],
}

impl Workspace {
    fn contains(&self, p: &Vector3<f64>) -> bool {
        (0..3).all(|k| p[k] >= self.min_m[k] && p[k] <= self.max_m[k])
    }
}

/// One dynamic object to settle.
#[derive(Clone)]
pub struct BodyInput {
    /// Collider shape (object frame).
    pub shape: SharedShape,
    /// Placement.
    pub world_from_object: Pose,
    /// Density, kg/m³.
    pub density_kg_m3: f32,
    /// Friction.
    pub friction: f32,
    /// Restitution.
    pub restitution: f32,
}

/// A joint that makes a fixture articulated.
#[derive(Clone, Debug)]
pub struct JointInput {
    /// True: prismatic (drawer); false: revolute (door).
    pub prismatic: bool,
    /// Index of the static parent fixture.
    pub parent: usize,
    /// Axis in the world frame.
    pub axis_world: Vector3<f64>,
    /// Anchor in the world frame, m.
    pub anchor_world_m: Vector3<f64>,
    /// Limits (m or rad), relative to the pose the fixture is given.
    pub limits: [f64; 2],
}

/// A box-shaped fixture: static, or articulated when it has a joint.
#[derive(Clone, Debug)]
pub struct FixtureInput {
    /// Pose of the box centre.
    pub world_from_fixture: Pose,
    /// Full side lengths, m.
    pub size_m: Vector3<f64>,
    /// The joint, for a drawer or a door.
    pub joint: Option<JointInput>,
    /// Part of the rigid body of this earlier fixture (index): moves with it, has no joint of its own.
    pub attached_to: Option<usize>,
    /// A collider of this shape instead of the box (an evaluated object that is part of an
    /// articulated fixture: a drawer's front, a door's panel; `size_m` is then its bounding box).
    pub shape: Option<PartShape>,
}

/// The collider of a fixture part that is an object model (see [`FixtureInput::shape`]).
#[derive(Clone, Debug)]
pub struct PartShape {
    /// Collider shape (object frame).
    pub shape: SharedShape,
    /// Density, kg/m³.
    pub density_kg_m3: f32,
    /// Friction.
    pub friction: f32,
}

impl FixtureInput {
    fn collider(&self) -> ColliderBuilder {
        match &self.shape {
            Some(p) => ColliderBuilder::new(p.shape.clone()).friction(p.friction).density(p.density_kg_m3),
            None => {
                let h = self.size_m / 2.0;
                ColliderBuilder::cuboid(h.x as f32, h.y as f32, h.z as f32).friction(0.7).density(400.0)
            }
        }
    }
}

/// What became of one body.
#[derive(Clone, Debug, PartialEq)]
pub struct BodyOutcome {
    /// Final pose.
    pub world_from_object: Pose,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Settle quality.
    pub quality: SettleQuality,
    /// `Some((reason, detail))` when removed.
    pub removed: Option<(String, String)>,
}

/// The result of [`settle`].
#[derive(Clone, Debug, PartialEq)]
pub struct SettleOutcome {
    /// Per body, in input order.
    pub bodies: Vec<BodyOutcome>,
    /// Final fixture poses, in input order.
    pub fixtures: Vec<Pose>,
    /// Joint positions of articulated fixtures (m or rad, relative to the given pose), by fixture.
    pub joint_positions: Vec<Option<f64>>,
    /// Steps simulated.
    pub steps: u32,
    /// Whether all remaining bodies met the rest rule.
    pub settled: bool,
}

pub(crate) fn to_rapier(p: &Pose) -> rapier3d::math::Pose {
    let q = UnitQuaternion::from_rotation_matrix(&p.rotation);
    let t = p.translation_m;
    rapier3d::math::Pose::from_parts(
        Vector::new(t.x as f32, t.y as f32, t.z as f32),
        Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32),
    )
}

pub(crate) fn from_rapier(p: &rapier3d::math::Pose) -> Pose {
    let (r, t) = (p.rotation, p.translation);
    let q = UnitQuaternion::from_quaternion(Quaternion::new(
        f64::from(r.w),
        f64::from(r.x),
        f64::from(r.y),
        f64::from(r.z),
    ));
    Pose::new(q.to_rotation_matrix(), Vector3::new(f64::from(t.x), f64::from(t.y), f64::from(t.z)))
}

/// The turn of `rel` about the unit `axis`, rad, in (−π, π]: from its quaternion, which stays
/// finite where `Rotation3::scaled_axis` returns NaN (a rotation within rounding of the identity).
pub(crate) fn turn_about(rel: &Rotation3<f64>, axis: &Vector3<f64>) -> f64 {
    let q = UnitQuaternion::from_rotation_matrix(rel);
    2.0 * q.imag().dot(axis).atan2(q.w)
}

pub(crate) fn vec3(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

/// Builds a collider shape from convex pieces (object frame). `None` if no piece has a hull.
pub fn shape_from_parts(parts: &[Vec<[f32; 3]>]) -> Option<SharedShape> {
    let hulls: Vec<SharedShape> = parts
        .iter()
        .filter_map(|pts| {
            let v: Vec<Vector> = pts.iter().map(|p| Vector::new(p[0], p[1], p[2])).collect();
            SharedShape::convex_hull(&v)
        })
        .collect();
    match hulls.len() {
        0 => None,
        1 => hulls.into_iter().next(),
        _ => Some(SharedShape::compound(
            hulls.into_iter().map(|h| (rapier3d::math::Pose::IDENTITY, h)).collect(),
        )),
    }
}

/// An empty world with gravity along −z and the benchmark's solver settings.
pub(crate) fn new_world(dt_s: f32) -> PhysicsWorld {
    let mut world = PhysicsWorld::new();
    world.gravity = Vector::new(0.0, 0.0, -9.81);
    world.integration_parameters.dt = dt_s;
    // Recycled contact points made many-sided hulls (a standing can) walk and never rest at 120 Hz;
    // fresh manifolds every step rest them (measured: a lone can, 6 s, 0.66 rad/s → 5e-4 rad/s).
    world.integration_parameters.contact_recycling = false;
    world
}

/// Inserts the fixtures (static boxes; articulated ones dynamic, on their joints, unless
/// `hold_joints`: then they are held where they are, as a hinge's or runner's friction holds a real
/// door or drawer while things settle around it), in order.
pub(crate) fn insert_fixtures(
    world: &mut PhysicsWorld,
    fixtures: &[FixtureInput],
    hold_joints: bool,
) -> Vec<RigidBodyHandle> {
    let mut fixture_handles: Vec<RigidBodyHandle> = Vec::with_capacity(fixtures.len());
    for f in fixtures {
        if let Some(p) = f.attached_to.filter(|&p| p < fixture_handles.len()) {
            // A further collider of the parent's body, placed relative to the parent's pose.
            let rel = fixtures[p].world_from_fixture.inverse().compose(&f.world_from_fixture);
            let collider = f.collider().position(to_rapier(&rel));
            world.colliders.insert_with_parent(collider.build(), fixture_handles[p], &mut world.bodies);
            fixture_handles.push(fixture_handles[p]);
            continue;
        }
        let builder = if f.joint.is_some() && !hold_joints {
            RigidBodyBuilder::dynamic().linear_damping(2.0).angular_damping(2.0)
        } else {
            RigidBodyBuilder::fixed()
        };
        let handle = world.bodies.insert(builder.pose(to_rapier(&f.world_from_fixture)).build());
        world.colliders.insert_with_parent(f.collider().build(), handle, &mut world.bodies);
        fixture_handles.push(handle);
    }
    for (i, f) in fixtures.iter().enumerate() {
        let Some(j) = f.joint.as_ref().filter(|_| !hold_joints) else { continue };
        let parent = &fixtures[j.parent];
        let parent_inv = parent.world_from_fixture.inverse();
        let child_inv = f.world_from_fixture.inverse();
        let anchor1 = parent_inv.transform_point(&j.anchor_world_m.into()).coords;
        let anchor2 = child_inv.transform_point(&j.anchor_world_m.into()).coords;
        let axis1 = parent_inv.rotation * j.axis_world;
        let limits = [j.limits[0] as f32, j.limits[1] as f32];
        let mut joint: GenericJoint = if j.prismatic {
            PrismaticJointBuilder::new(vec3(&axis1))
                .local_anchor1(vec3(&anchor1))
                .local_anchor2(vec3(&anchor2))
                .limits(limits)
                .motor_velocity(0.0, 5.0)
                .into()
        } else {
            RevoluteJointBuilder::new(vec3(&axis1))
                .local_anchor1(vec3(&anchor1))
                .local_anchor2(vec3(&anchor2))
                .limits(limits)
                .motor_velocity(0.0, 5.0)
                .into()
        };
        // The builders give the axis in both bodies' frames: the joint's zero would be where the
        // child's frame is turned as the parent's, not where the child is now (a door turned
        // ajar would be limited relative to shut-and-beyond). Its frame on the child is the
        // parent's frame carried over, so that now is zero and the limits are relative to it.
        joint.local_frame2 = to_rapier(&child_inv.compose(&parent.world_from_fixture)) * joint.local_frame1;
        world.impulse_joints.insert(fixture_handles[j.parent], fixture_handles[i], joint, true);
    }
    fixture_handles
}

/// Inserts the dynamic objects, in order.
pub(crate) fn insert_bodies(
    world: &mut PhysicsWorld,
    bodies: &[BodyInput],
    params: &SettleParams,
) -> Vec<RigidBodyHandle> {
    let mut handles = Vec::with_capacity(bodies.len());
    for b in bodies {
        let rb = RigidBodyBuilder::dynamic()
            .pose(to_rapier(&b.world_from_object))
            .linear_damping(params.linear_damping)
            .angular_damping(params.angular_damping)
            .build();
        let handle = world.bodies.insert(rb);
        let collider = ColliderBuilder::new(b.shape.clone())
            .density(b.density_kg_m3)
            .friction(b.friction)
            .restitution(b.restitution);
        world.colliders.insert_with_parent(collider.build(), handle, &mut world.bodies);
        handles.push(handle);
    }
    handles
}

/// Simulates until rest (or the cap) and reports every body's final pose and quality.
pub fn settle(
    fixtures: &[FixtureInput],
    bodies: &[BodyInput],
    params: &SettleParams,
    workspace: &Workspace,
) -> SettleOutcome {
    let mut world = new_world(params.dt_s);
    // Settling holds doors and drawers where the layout set them (measured: free doors swung
    // shut by 20–50° while a household scene settled).
    let fixture_handles = insert_fixtures(&mut world, fixtures, true);
    let mut handles: Vec<Option<RigidBodyHandle>> =
        insert_bodies(&mut world, bodies, params).into_iter().map(Some).collect();

    let mut rest_count = vec![0u32; bodies.len()];
    let mut removed: Vec<Option<(String, String)>> = vec![None; bodies.len()];
    let mut last_pose: Vec<Option<Pose>> = vec![None; bodies.len()];
    let mut steps = 0;
    let mut settled = bodies.is_empty();
    while steps < params.max_steps && !settled {
        world.step();
        steps += 1;
        let mut all = true;
        for (i, h) in handles.iter_mut().enumerate() {
            let Some(handle) = *h else { continue };
            let Some(body) = world.bodies.get(handle) else { continue };
            let t = body.translation();
            let pos = Vector3::new(f64::from(t.x), f64::from(t.y), f64::from(t.z));
            if !workspace.contains(&pos) {
                removed[i] = Some((
                    "left_workspace".into(),
                    format!("at [{:.3}, {:.3}, {:.3}] m after {steps} steps", pos.x, pos.y, pos.z),
                ));
                last_pose[i] = Some(from_rapier(body.position()));
                world.bodies.remove(
                    handle,
                    &mut world.islands,
                    &mut world.colliders,
                    &mut world.impulse_joints,
                    &mut world.multibody_joints,
                    &mut world.soft_bodies,
                    true,
                );
                *h = None;
                continue;
            }
            let still = body.linvel().length() < params.rest_speed_mps
                && body.angvel().length() < params.rest_angular_radps;
            rest_count[i] = if still { rest_count[i] + 1 } else { 0 };
            all &= rest_count[i] >= params.rest_steps;
        }
        settled = all;
    }

    // Contacts deeper than the limit, by body: an object in a fixture loses the object; two
    // objects lose the one placed later (it came down on the other), so that one bad contact costs
    // one object, not both. Pairs are taken in a fixed order (deepest first, then by index).
    let body_of = |c: ColliderHandle| {
        let parent = world.colliders.get(c)?.parent()?;
        handles.iter().position(|h| *h == Some(parent))
    };
    // (depth, object, the later-placed other object or None for a fixture)
    let mut pairs: Vec<(f32, usize, Option<usize>)> = Vec::new();
    for pair in world.narrow_phase.contact_pairs() {
        if let Some((_, contact)) = pair.find_deepest_contact() {
            let d = (-contact.dist).max(0.0);
            pairs.push(match (body_of(pair.collider1), body_of(pair.collider2)) {
                (Some(a), Some(b)) => (d, a.min(b), Some(a.max(b))),
                (Some(a), None) | (None, Some(a)) => (d, a, None),
                (None, None) => continue,
            });
        }
    }
    pairs.sort_by(|x, y| y.0.total_cmp(&x.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
    let mut too_deep = vec![false; bodies.len()];
    for &(_, a, b) in pairs.iter().take_while(|p| p.0 > params.max_penetration_m) {
        match b {
            Some(b) if !too_deep[a] && !too_deep[b] => too_deep[b] = true,
            Some(_) => {}
            None => too_deep[a] = true,
        }
    }
    // Each body's deepest contact with what stays (fixtures and the objects not removed); a removed
    // body keeps its deepest contact of all, for the record.
    let mut depth = vec![0.0f32; bodies.len()];
    for &(d, a, b) in &pairs {
        if too_deep[a] || b.is_none_or(|b| !too_deep[b]) {
            depth[a] = depth[a].max(d);
        }
        if let Some(b) = b
            && (too_deep[b] || !too_deep[a])
        {
            depth[b] = depth[b].max(d);
        }
    }

    let mut out = Vec::with_capacity(bodies.len());
    for (i, b) in bodies.iter().enumerate() {
        let placed = &b.world_from_object;
        match handles[i].and_then(|h| world.bodies.get(h)) {
            Some(body) => {
                let pose = from_rapier(body.position());
                let penetration = depth[i];
                let displacement = (pose.translation_m - placed.translation_m).norm();
                let quality = SettleQuality {
                    at_rest: rest_count[i] >= params.rest_steps,
                    residual_speed_mps: f64::from(body.linvel().length()),
                    residual_angular_radps: f64::from(body.angvel().length()),
                    penetration_m: f64::from(penetration),
                    displacement_m: displacement,
                    moved_far: displacement > f64::from(params.moved_far_m),
                };
                tracing::trace!(body = i, penetration, "final penetration");
                let removed = too_deep[i].then(|| {
                    (
                        "interpenetrating".to_owned(),
                        format!("penetration {penetration:.4} m > {} m", params.max_penetration_m),
                    )
                });
                out.push(BodyOutcome {
                    world_from_object: pose,
                    mass_kg: f64::from(body.mass()),
                    quality,
                    removed,
                });
            }
            None => {
                let pose = last_pose[i].unwrap_or(*placed);
                out.push(BodyOutcome {
                    world_from_object: pose,
                    mass_kg: 0.0,
                    quality: SettleQuality {
                        displacement_m: (pose.translation_m - placed.translation_m).norm(),
                        moved_far: true,
                        ..Default::default()
                    },
                    removed: removed[i].clone(),
                });
            }
        }
    }
    let fixture_poses: Vec<Pose> = fixture_handles
        .iter()
        .zip(fixtures)
        .enumerate()
        .map(|(i, (h, f))| {
            let Some(body) = world.bodies.get(*h) else { return f.world_from_fixture };
            let now = from_rapier(body.position());
            // As inserted: a part of an earlier fixture's body only.
            match f.attached_to.filter(|&p| p < i).map(|p| &fixtures[p]) {
                // The body's pose is the parent's: carry the part's offset along.
                Some(parent) => {
                    now.compose(&parent.world_from_fixture.inverse().compose(&f.world_from_fixture))
                }
                None => now,
            }
        })
        .collect();
    let joint_positions = fixtures
        .iter()
        .zip(&fixture_poses)
        .map(|(f, now)| {
            f.joint.as_ref().map(|j| {
                if j.prismatic {
                    (now.translation_m - f.world_from_fixture.translation_m).dot(&j.axis_world)
                } else {
                    turn_about(&(now.rotation * f.world_from_fixture.rotation.inverse()), &j.axis_world)
                }
            })
        })
        .collect();
    SettleOutcome { bodies: out, fixtures: fixture_poses, joint_positions, steps, settled }
}
