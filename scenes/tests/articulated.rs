//! The articulated tasks in generated household scenes: the drawer's front and the door's panel are
//! evaluated objects on their fixtures' bodies; planned from their true poses, the drawer opens by
//! its handle past 15 cm (its contents ride along) and the door is pushed shut from ≥ 60°; a plan
//! from a pose turned 30° off fails; the same task twice gives the same outcome. A supermarket's
//! cooler (`fridge = true`) stands stocked with its `fridge_door` opened, and is pushed shut the
//! same way.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::{Rotation3, Vector3};
use posebench_core::articulated::{DOOR_START_MIN_DEG, DRAWER_OPEN_MIN_M};
use posebench_core::{Domain, DoorPush, DrawerPull, GripperSpec, Pose, Scene};
use posebench_scenes::grasp::{GraspParams, GraspWorld};
use posebench_scenes::{Catalog, SceneSpec, SettleParams, generate_scene};

fn household(index: u64) -> (Catalog, Scene) {
    generated(Domain::Household, index, false)
}

fn generated(domain: Domain, index: u64, fridge: bool) -> (Catalog, Scene) {
    let catalog = Catalog::builtin();
    let spec = SceneSpec {
        scene_id: format!("{domain}-{index}"),
        domain,
        seed: 7,
        index,
        max_objects: if fridge { 40 } else { 30 },
        categories: catalog.category_names().into_iter().map(|c| c.0).collect(),
        owed: Vec::new(),
        fridge,
    };
    let scene = generate_scene(&spec, &catalog, &SettleParams::default()).unwrap();
    (catalog, scene)
}

fn part<'a>(scene: &'a Scene, category: &str) -> &'a posebench_core::ObjectInstance {
    scene.objects.iter().find(|o| o.category == category).unwrap()
}

#[test]
fn the_parts_are_evaluated_objects_on_their_fixtures() {
    let (_, scene) = household(0);
    let front = part(&scene, "drawer_front");
    assert_eq!(front.attached_to.as_deref(), Some("cabinet/drawer"));
    let door = part(&scene, "cabinet_door");
    assert_eq!(door.attached_to.as_deref(), Some("cabinet/door"));
    // The front faces the room (−y), the door's front turned out with it by its opening.
    let n = front.world_from_object.rotation * Vector3::z();
    assert!(n.dot(&-Vector3::y()) > 0.999, "front normal {n:?}");
    let j = scene.fixtures.iter().find(|f| f.name == "cabinet/door").unwrap().joint.clone().unwrap();
    assert!(-j.limits[0] >= DOOR_START_MIN_DEG.to_radians() - 1e-9, "door opened {:?}", j.limits);
}

#[test]
fn the_drawer_opens_by_its_handle_and_its_contents_ride_along() {
    let (catalog, scene) = household(1);
    let world = GraspWorld::from_scene(&scene, &catalog).unwrap();
    let front = part(&scene, "drawer_front");
    let inside = world.in_drawer(front.instance_id).unwrap();
    assert!(!inside.is_empty(), "something lies in the drawer");
    let plan = DrawerPull::plan(&front.world_from_object, &front.size_m);
    let params = GraspParams::default();
    let (out, after) = world.open_drawer(front.instance_id, &plan, &GripperSpec::franka(), &params).unwrap();
    eprintln!("open: {out:?}");
    assert!(out.success, "{out:?}");
    assert!(out.opened_m.unwrap() >= DRAWER_OPEN_MIN_M);
    // Its contents are still in it, where it is now.
    assert_eq!(after.in_drawer(front.instance_id).unwrap(), inside);
    // Deterministic.
    let (again, _) = world.open_drawer(front.instance_id, &plan, &GripperSpec::franka(), &params).unwrap();
    assert_eq!(again, out);
}

#[test]
fn a_pull_planned_from_a_turned_pose_loses_the_handle() {
    let (catalog, scene) = household(1);
    let world = GraspWorld::from_scene(&scene, &catalog).unwrap();
    let front = part(&scene, "drawer_front");
    let turned = Rotation3::from_axis_angle(&Vector3::x_axis(), 30f64.to_radians());
    let wrong = Pose::new(front.world_from_object.rotation * turned, front.world_from_object.translation_m);
    let plan = DrawerPull::plan(&wrong, &front.size_m);
    let (out, _) =
        world.open_drawer(front.instance_id, &plan, &GripperSpec::franka(), &GraspParams::default()).unwrap();
    eprintln!("turned: {out:?}");
    assert!(!out.success, "{out:?}");
    assert!(out.failure.is_some());
}

#[test]
fn the_door_is_pushed_shut_from_its_pose_and_a_wrong_hinge_fails() {
    let (catalog, scene) = household(2);
    let world = GraspWorld::from_scene(&scene, &catalog).unwrap();
    let door = part(&scene, "cabinet_door");
    let closed = world.closed_front(door.instance_id).unwrap().unwrap();
    assert!(closed.dot(&-Vector3::y()) > 0.999, "closed front {closed:?}");
    let params = GraspParams::default();
    let plan = DoorPush::plan(&door.world_from_object, &door.size_m, &closed);
    let out = world.close_door(door.instance_id, &plan, &params).unwrap();
    eprintln!("door: {out:?}");
    assert!(out.door_start_deg.unwrap() >= DOOR_START_MIN_DEG - 1e-6, "{out:?}");
    assert!(out.success, "{out:?}");
    // Believed turned by 180° about its up axis: the hinge on the wrong edge, the face behind.
    let flipped = Rotation3::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI);
    let wrong = Pose::new(door.world_from_object.rotation * flipped, door.world_from_object.translation_m);
    let out =
        world.close_door(door.instance_id, &DoorPush::plan(&wrong, &door.size_m, &closed), &params).unwrap();
    eprintln!("flipped door: {out:?}");
    assert!(!out.success, "{out:?}");
}

#[test]
fn a_stocked_cooler_stands_with_its_door_open_and_is_pushed_shut() {
    let (catalog, scene) = generated(Domain::Supermarket, 3, true);
    let door = part(&scene, "fridge_door");
    assert_eq!(door.attached_to.as_deref(), Some("fridge/door"));
    let j = scene.fixtures.iter().find(|f| f.name == "fridge/door").unwrap().joint.clone().unwrap();
    let opened = -j.limits[0];
    assert!((60f64.to_radians() - 1e-9..=80f64.to_radians() + 1e-9).contains(&opened), "{:?}", j.limits);
    // Stocked: free objects settled inside the cabinet (between its sides, over its plinth).
    let fixture = |name: &str| scene.fixtures.iter().find(|f| f.name == name).unwrap();
    let (plinth, back) = (fixture("fridge/plinth"), fixture("fridge/back"));
    let (c, h) = (plinth.world_from_fixture.translation_m, plinth.size_m / 2.0);
    let inside = scene
        .objects
        .iter()
        .filter(|o| o.attached_to.is_none())
        .filter(|o| {
            let t = o.world_from_object.translation_m;
            (t.x - c.x).abs() < h.x && (t.y - c.y).abs() < h.y && t.z > c.z + h.z
        })
        .count();
    assert!(inside >= 4, "{inside} objects in the cooler");
    assert!(back.world_from_fixture.translation_m.z > 0.5);
    // Shut from its true pose.
    let world = GraspWorld::from_scene(&scene, &catalog).unwrap();
    let closed = world.closed_front(door.instance_id).unwrap().unwrap();
    assert!(closed.dot(&-Vector3::y()) > 0.999, "closed front {closed:?}");
    let plan = DoorPush::plan(&door.world_from_object, &door.size_m, &closed);
    let out = world.close_door(door.instance_id, &plan, &GraspParams::default()).unwrap();
    eprintln!("cooler door: {out:?}");
    assert!(out.success, "{out:?}");
}
