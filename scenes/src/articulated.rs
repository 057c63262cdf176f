//! Executes the articulated tasks in the **true** settled scene with rapier, against the fixture's
//! joint: the drawer on its prismatic runner, the door on its revolute hinge (both dynamic, with
//! the runner's and hinge's friction as a velocity motor towards rest), everything near them in
//! the world.
//!
//! **Open the drawer.** The hand (as a grasp's: kinematic palm, force-limited fingers) approaches
//! the handle's bar from `pre_grasp_m` out along the plan's approach, closes on it, and pulls along
//! the planned direction by the planned distance on a minimum-jerk profile of
//! [`PULL_S`] (peak 0.28 m/s and 0.72 m/s² for 18 cm); then it lets go, and the travel is read
//! once the fingers are off the bar. A pull off the runner's axis
//! drags the bar along the pads or out of them, as a stiff hand does. The travel is read from the
//! drawer's body along its true axis.
//!
//! **Close the door.** The closed hand's fingertips push, modelled as a compliant fingertip: a 2 cm
//! sphere of 0.5 kg driven towards the commanded point by a spring (8 Hz, critically damped) whose
//! force is capped at [`PUSH_MAX_N`], as an impedance-controlled arm pushes. It comes in along the
//! planned push direction to the believed face, sweeps about the believed hinge by the planned
//! angle over [`SWEEP_S`], holds, and backs off; the door's opening is read from its body about the
//! true hinge once it is at rest.

use crate::grasp::{
    GraspError, GraspParams, GraspWorld, Part, build_hand, couple_fingers, drive_fingers, finger_gap,
    min_jerk, ramp, set_kinematic, smoothstep, touches,
};
use crate::physics::{BodyInput, from_rapier, insert_bodies, insert_fixtures, new_world, turn_about, vec3};
use nalgebra::{Rotation3, Unit, Vector3};
use posebench_core::articulated::{DOOR_CLOSED_MAX_DEG, DRAWER_OPEN_MIN_M};
use posebench_core::{ArticulatedOutcome, DoorPush, DrawerPull, GripperSpec, Pose, Scene};
use rapier3d::prelude::*;

/// Duration of a drawer pull, s.
pub const PULL_S: f64 = 1.2;
/// Duration of a door's sweep, s.
pub const SWEEP_S: f64 = 2.5;
/// The pushing fingertip's force limit, N.
pub const PUSH_MAX_N: f64 = 30.0;
/// Bodies within this distance of the part's centre take part in its task, m (whatever the hand
/// or a door's swing could touch), and every body over a drawer's tray (its contents ride along).
const TASK_REACH_M: f64 = 0.35;

/// A part's joint as it is in the true scene: an evaluation-side label (which task applies, from
/// where), never used for planning.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PartJoint {
    /// A drawer (prismatic) or a door (revolute).
    pub prismatic: bool,
    /// How far open: from the joint's closing limit, m or rad.
    pub opening: f64,
    /// How far it can open further, m or rad.
    pub room: f64,
}

impl GraspWorld {
    fn part(&self, instance_id: u32) -> Result<Part, GraspError> {
        self.parts
            .iter()
            .find(|p| p.instance_id == instance_id)
            .copied()
            .ok_or(GraspError::UnknownInstance(instance_id))
    }

    /// The joint of the fixture the part `instance_id` belongs to, or `None` when that fixture has
    /// no joint.
    pub fn part_joint(&self, instance_id: u32) -> Result<Option<PartJoint>, GraspError> {
        let part = self.part(instance_id)?;
        Ok(self.fixtures[part.fixture].joint.as_ref().map(|j| PartJoint {
            prismatic: j.prismatic,
            opening: -j.limits[0],
            room: j.limits[1],
        }))
    }

    /// The direction the part's front (object +z) faces with its joint at the closing limit: what
    /// the workcell knows of a cabinet (where its door is when shut), not the door's state.
    pub fn closed_front(&self, instance_id: u32) -> Result<Option<Vector3<f64>>, GraspError> {
        let part = self.part(instance_id)?;
        let front = self.fixtures[part.index].world_from_fixture.rotation * Vector3::z();
        Ok(self.fixtures[part.fixture].joint.as_ref().map(|j| {
            if j.prismatic {
                front
            } else {
                Rotation3::from_axis_angle(&Unit::new_normalize(j.axis_world), j.limits[0]) * front
            }
        }))
    }

    /// The free objects resting in the drawer whose front is `instance_id` (their centres over its
    /// tray, below the tray's walls), by instance id: an evaluation-side label.
    pub fn in_drawer(&self, instance_id: u32) -> Result<Vec<u32>, GraspError> {
        let part = self.part(instance_id)?;
        let tray = &self.fixtures[part.fixture];
        let inv = tray.world_from_fixture.inverse();
        let h = tray.size_m / 2.0;
        Ok(self
            .bodies
            .iter()
            .zip(&self.instance_ids)
            .filter(|(b, _)| {
                let p = inv.transform_point(&b.world_from_object.translation_m.into());
                p.x.abs() < h.x && p.y.abs() < h.y && p.z > 0.0 && p.z < 0.2
            })
            .map(|(_, &id)| id)
            .collect())
    }

    /// The world for a task on part `part`: fixtures on their joints, the bodies near it.
    fn task_world(
        &self,
        part: &Part,
        p: &GraspParams,
    ) -> (PhysicsWorld, Vec<RigidBodyHandle>, Vec<usize>, Vec<RigidBodyHandle>) {
        let mut world = new_world(p.dt_s);
        world.integration_parameters.contact_softness =
            SpringCoefficients::new(p.contact_hz, p.contact_damping_ratio);
        world.integration_parameters.num_solver_iterations = p.solver_iterations;
        let fixture_handles = insert_fixtures(&mut world, &self.fixtures, false);
        let centre = self.fixtures[part.index].world_from_fixture.translation_m;
        let tray = &self.fixtures[part.fixture];
        let (inv, h) = (tray.world_from_fixture.inverse(), tray.size_m / 2.0);
        let chosen: Vec<usize> = (0..self.bodies.len())
            .filter(|&i| {
                let t = self.bodies[i].world_from_object.translation_m;
                let l = inv.transform_point(&t.into());
                let on_tray = tray.joint.as_ref().is_some_and(|j| j.prismatic)
                    && l.x.abs() < h.x + 0.05
                    && l.y.abs() < h.y + 0.05
                    && l.z > -0.05
                    && l.z < 0.3;
                on_tray || (t - centre).norm() <= TASK_REACH_M
            })
            .collect();
        let subset: Vec<BodyInput> = chosen.iter().map(|&i| self.bodies[i].clone()).collect();
        let handles = insert_bodies(&mut world, &subset, &crate::SettleParams::default());
        (world, fixture_handles, chosen, handles)
    }

    /// Opens the drawer whose front is `instance_id` as `plan` says, with the parallel-jaw hand
    /// `gripper`. Also returns this world as the task left it (the drawer and its contents moved),
    /// for a pick that follows.
    pub fn open_drawer(
        &self,
        instance_id: u32,
        plan: &DrawerPull,
        gripper: &GripperSpec,
        p: &GraspParams,
    ) -> Result<(ArticulatedOutcome, GraspWorld), GraspError> {
        let part = self.part(instance_id)?;
        let Some(joint) = self.fixtures[part.fixture].joint.clone().filter(|j| j.prismatic) else {
            return Err(GraspError::Model {
                scene_id: String::new(),
                model_id: format!("instance {instance_id}"),
                reason: "not the front of a drawer on a runner".into(),
            });
        };
        let (mut world, fixture_handles, chosen, handles) = self.task_world(&part, p);
        let drawer = fixture_handles[part.fixture];
        let part_collider = world.bodies[drawer].colliders().to_vec();
        world.bodies[drawer].wake_up(true);
        let start = from_rapier(world.bodies[drawer].position());
        let dt = f64::from(p.dt_s);
        let steps_for = |s: f64| (s / dt).round().max(1.0) as u32;
        let mut out = ArticulatedOutcome::default();

        let tcp = plan.world_from_tcp;
        let approach = tcp.rotation * Vector3::z();
        let pre = Pose::new(tcp.rotation, tcp.translation_m - approach * p.pre_grasp_m);
        let mut hand = build_hand(&mut world, &pre, gripper, gripper.preshape_m(plan.width_m));
        let palm = hand.palm;
        let step = |world: &mut PhysicsWorld,
                    hand: &crate::grasp::Hand,
                    pose: &Pose,
                    out: &mut ArticulatedOutcome| {
            set_kinematic(world, palm, pose);
            couple_fingers(world, hand, gripper);
            world.step();
            out.steps += 1;
        };
        for s in ramp(steps_for(p.approach_s), smoothstep) {
            let pose = Pose::new(tcp.rotation, pre.translation_m + approach * (p.pre_grasp_m * s));
            step(&mut world, &hand, &pose, &mut out);
        }
        drive_fingers(&mut world, &hand, gripper, true);
        let mut still = 0;
        for k in 0..steps_for(p.close_max_s) {
            step(&mut world, &hand, &tcp, &mut out);
            let speed = hand
                .fingers
                .iter()
                .map(|&f| f64::from((world.bodies[f].linvel() - world.bodies[palm].linvel()).length()))
                .fold(0.0, f64::max);
            still = if speed < 0.002 { still + 1 } else { 0 };
            if k >= steps_for(0.05) && still >= 5 {
                break;
            }
        }
        hand.coupled = Some(finger_gap(&world, &hand) / 2.0);
        for _ in 0..steps_for(p.squeeze_s) {
            step(&mut world, &hand, &tcp, &mut out);
        }
        let holds = |world: &PhysicsWorld, hand: &crate::grasp::Hand| {
            part_collider.iter().any(|&c| touches(world, hand, c))
        };
        if !holds(&world, &hand) {
            out.failure = Some("grasp: the fingers closed without touching the handle".into());
        }
        let pull = plan.pull_world.normalize();
        let mut pose = tcp;
        for s in ramp(steps_for(PULL_S), min_jerk) {
            pose = Pose::new(tcp.rotation, tcp.translation_m + pull * (plan.distance_m * s));
            step(&mut world, &hand, &pose, &mut out);
        }
        let held = holds(&world, &hand);
        hand.coupled = None;
        drive_fingers(&mut world, &hand, gripper, false);
        // 0.1 s: the fingers are off the bar (1 cm each); the drawer's runner holds it where it is.
        for _ in 0..steps_for(0.1) {
            step(&mut world, &hand, &pose, &mut out);
        }
        let now = from_rapier(world.bodies[drawer].position());
        let opened = (now.translation_m - start.translation_m).dot(&joint.axis_world);
        out.opened_m = Some(opened);
        out.success = opened >= DRAWER_OPEN_MIN_M;
        if !out.success && out.failure.is_none() {
            out.failure = Some(format!(
                "pull: the drawer ran out {:.1} cm of {:.0} ({})",
                opened * 100.0,
                DRAWER_OPEN_MIN_M * 100.0,
                if held { "the hand kept the handle" } else { "the handle slipped out of the hand" }
            ));
        }
        Ok((out, self.moved(&world, &fixture_handles, &chosen, &handles)))
    }

    /// Closes the door whose panel is `instance_id` as `plan` says, with the compliant fingertip.
    pub fn close_door(
        &self,
        instance_id: u32,
        plan: &DoorPush,
        p: &GraspParams,
    ) -> Result<ArticulatedOutcome, GraspError> {
        let part = self.part(instance_id)?;
        let Some(joint) = self.fixtures[part.fixture].joint.clone().filter(|j| !j.prismatic) else {
            return Err(GraspError::Model {
                scene_id: String::new(),
                model_id: format!("instance {instance_id}"),
                reason: "not the panel of a door on a hinge".into(),
            });
        };
        let (mut world, fixture_handles, _, _) = self.task_world(&part, p);
        let door = fixture_handles[part.fixture];
        world.bodies[door].wake_up(true);
        let start = from_rapier(world.bodies[door].position()).rotation;
        let opening = |world: &PhysicsWorld| {
            let now = from_rapier(world.bodies[door].position()).rotation;
            (turn_about(&(now * start.inverse()), &joint.axis_world) - joint.limits[0]).to_degrees()
        };
        let mut out = ArticulatedOutcome { door_start_deg: Some(opening(&world)), ..Default::default() };
        let dt = f64::from(p.dt_s);
        let steps_for = |s: f64| (s / dt).round().max(1.0) as u32;

        let push = plan.push_world.normalize();
        let contact = plan.contact_world_m + push * 0.01;
        let start_at = plan.contact_world_m - push * p.pre_grasp_m;
        let mass = 0.5;
        let tip = world.bodies.insert(
            RigidBodyBuilder::dynamic()
                .translation(vec3(&start_at))
                .gravity_scale(0.0)
                .lock_rotations()
                .can_sleep(false),
        );
        world.colliders.insert_with_parent(
            ColliderBuilder::ball(0.01).mass(mass as f32).friction(0.5).build(),
            tip,
            &mut world.bodies,
        );
        let k = mass * (2.0 * std::f64::consts::PI * 8.0).powi(2);
        let c = 2.0 * (k * mass).sqrt();
        let mut last = start_at;
        let mut drive = |world: &mut PhysicsWorld, target: Vector3<f64>, out: &mut ArticulatedOutcome| {
            let body = &mut world.bodies[tip];
            let x = Vector3::new(
                f64::from(body.translation().x),
                f64::from(body.translation().y),
                f64::from(body.translation().z),
            );
            let v = body.linvel();
            let v = Vector3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z));
            let v_cmd = (target - last) / dt;
            last = target;
            let mut f = (target - x) * k + (v_cmd - v) * c;
            if f.norm() > PUSH_MAX_N {
                f *= PUSH_MAX_N / f.norm();
            }
            body.reset_forces(false);
            body.add_force(vec3(&f), true);
            world.step();
            out.steps += 1;
        };
        for s in ramp(steps_for(p.approach_s), smoothstep) {
            drive(&mut world, start_at + (contact - start_at) * s, &mut out);
        }
        let axis = Unit::new_normalize(plan.hinge_axis_world);
        let arm = contact - plan.hinge_world_m;
        let mut at = contact;
        for s in ramp(steps_for(SWEEP_S), min_jerk) {
            at = plan.hinge_world_m + Rotation3::from_axis_angle(&axis, plan.sweep_rad * s) * arm;
            drive(&mut world, at, &mut out);
        }
        for _ in 0..steps_for(0.2) {
            drive(&mut world, at, &mut out);
        }
        let away = at - Rotation3::from_axis_angle(&axis, plan.sweep_rad) * push * p.pre_grasp_m;
        let from = at;
        for s in ramp(steps_for(p.retreat_s), smoothstep) {
            drive(&mut world, from + (away - from) * s, &mut out);
        }
        for _ in 0..steps_for(0.5) {
            drive(&mut world, away, &mut out);
        }
        let end = opening(&world);
        out.door_end_deg = Some(end);
        out.success = end < DOOR_CLOSED_MAX_DEG;
        if !out.success {
            out.failure =
                Some(format!("push: the door stayed {end:.1}° open (closed: < {DOOR_CLOSED_MAX_DEG}°)"));
        }
        Ok(out)
    }

    /// `scene` (the scene this world was built from) with every fixture, part and free object where
    /// this world has it: the scene to observe again after a task.
    pub fn scene_after(&self, scene: &Scene) -> Scene {
        let mut next = scene.clone();
        for (f, now) in next.fixtures.iter_mut().zip(&self.fixtures) {
            f.world_from_fixture = now.world_from_fixture;
            if let (Some(j), Some(jn)) = (f.joint.as_mut(), now.joint.as_ref()) {
                // This world's limits are relative to where the joint is now.
                j.position = j.limits[0] - jn.limits[0];
            }
        }
        for o in &mut next.objects {
            if let Some(p) = self.parts.iter().find(|p| p.instance_id == o.instance_id) {
                o.world_from_object = self.fixtures[p.index].world_from_fixture;
            } else if let Some(i) = self.instance_ids.iter().position(|&i| i == o.instance_id) {
                o.world_from_object = self.bodies[i].world_from_object;
            }
        }
        next
    }

    /// This world after a task: every fixture where the simulation left it (joint limits relative
    /// to that pose), the bodies that took part where they ended.
    fn moved(
        &self,
        world: &PhysicsWorld,
        fixture_handles: &[RigidBodyHandle],
        chosen: &[usize],
        handles: &[RigidBodyHandle],
    ) -> GraspWorld {
        let mut fixtures = self.fixtures.clone();
        for (i, f) in fixtures.iter_mut().enumerate() {
            let body = from_rapier(world.bodies[fixture_handles[i]].position());
            // A part of another fixture's body carries its offset from that body's pose.
            let now = match f.attached_to {
                Some(parent) => body.compose(
                    &self.fixtures[parent].world_from_fixture.inverse().compose(&f.world_from_fixture),
                ),
                None => body,
            };
            if let Some(j) = f.joint.as_mut() {
                let moved = if j.prismatic {
                    (now.translation_m - f.world_from_fixture.translation_m).dot(&j.axis_world)
                } else {
                    turn_about(&(now.rotation * f.world_from_fixture.rotation.inverse()), &j.axis_world)
                };
                j.limits = [j.limits[0] - moved, j.limits[1] - moved];
                if j.prismatic {
                    j.anchor_world_m += j.axis_world * moved;
                }
            }
            f.world_from_fixture = now;
        }
        let mut bodies = self.bodies.clone();
        for (&i, h) in chosen.iter().zip(handles) {
            bodies[i].world_from_object = from_rapier(world.bodies[*h].position());
        }
        GraspWorld {
            fixtures,
            bodies,
            instance_ids: self.instance_ids.clone(),
            sizes_m: self.sizes_m.clone(),
            symmetry: self.symmetry.clone(),
            parts: self.parts.clone(),
        }
    }
}
