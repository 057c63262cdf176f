//! Grasp execution in the true scene: a good grasp lifts, holds and survives the tug, is carried and
//! placed upright from the planner's belief (a lying can is turned up; a wrong belief sets it down
//! lying); a grasp beside the object lifts nothing; the wide gripper spans a box the Franka hand
//! cannot; a suction cup lifts a carton by its top (a weak vacuum does not) and does not seal across a
//! curved side; a domino squeezed across its 6 mm is held though the pads meet; the same trial
//! twice gives the same outcome.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::{Matrix3, Rotation3, Vector3};
use posebench_core::{
    Approach, Domain, Fixture, Grasp, GripperKind, GripperSet, GripperSpec, ObjectInstance, Pose, Scene,
    SuctionSpec,
};
use posebench_scenes::Catalog;
use posebench_scenes::grasp::{GraspParams, GraspWorld, Tool};
use posebench_scenes::layout::upright;

const TABLE_TOP_M: f64 = 0.75;

/// One object of `category` standing upright on a table.
fn lone_object(catalog: &Catalog, category: &str) -> Scene {
    let model = catalog
        .assets()
        .iter()
        .find(|a| a.category == category)
        .cloned()
        .unwrap_or_else(|| catalog.model(category, 0).unwrap());
    let size =
        Vector3::new(f64::from(model.size_m[0]), f64::from(model.size_m[1]), f64::from(model.size_m[2]));
    Scene {
        scene_id: format!("lone-{category}"),
        domain: Domain::Household,
        seed: 0,
        objects: vec![ObjectInstance {
            instance_id: 1,
            category: category.into(),
            model_id: model.model_id.clone(),
            world_from_object: Pose::new(upright(0.0), Vector3::new(0.0, 0.0, TABLE_TOP_M + size.y / 2.0)),
            size_m: size,
            symmetry: model.symmetry,
            split: model.split,
            material: model.material.clone(),
            mass_kg: 0.0,
            settle: Default::default(),
            attached_to: None,
        }],
        fixtures: vec![Fixture {
            name: "table".into(),
            world_from_fixture: Pose::new(Rotation3::identity(), Vector3::new(0.0, 0.0, TABLE_TOP_M - 0.02)),
            size_m: Vector3::new(1.0, 1.0, 0.04),
            color_rgba: [1.0; 4],
            joint: None,
            attached_to: None,
        }],
        lights: Vec::new(),
        removed: Vec::new(),
        settle_steps: 0,
        settled: true,
    }
}

/// A top-down grasp at `centre`, closing along world x, TCP `depth_m` below the object's top.
fn top_down(scene: &Scene, offset: Vector3<f64>, depth_m: f64) -> Grasp {
    let o = &scene.objects[0];
    let top = o.world_from_object.translation_m.z + o.size_m.y / 2.0;
    let c = o.world_from_object.translation_m + offset;
    // Close across the narrower horizontal side (object x is world x, object z is world −y);
    // TCP z (approach) = −world z, x = y × z.
    let across_x = (o.size_m.x <= o.size_m.z && o.size_m.x >= 0.012) || o.size_m.z < 0.012;
    let m = if across_x {
        Matrix3::from_columns(&[Vector3::y(), Vector3::x(), -Vector3::z()])
    } else {
        Matrix3::from_columns(&[-Vector3::x(), Vector3::y(), -Vector3::z()])
    };
    let world_from_tcp =
        Pose::new(Rotation3::from_matrix_unchecked(m), Vector3::new(c.x, c.y, top - depth_m));
    Grasp {
        world_from_tcp,
        approach: Approach::TopDown,
        width_m: if across_x { o.size_m.x } else { o.size_m.z },
        score: 1.0,
        gripper: GripperKind::Franka,
        // The oracle's belief: the true box.
        tcp_from_object: Some(world_from_tcp.inverse().compose(&o.world_from_object)),
        object_size_m: Some(o.size_m),
    }
}

/// A suction grasp on the centre of the object's top face (TCP z down), with the oracle's belief.
fn cup_on_top(scene: &Scene) -> Grasp {
    let o = &scene.objects[0];
    let top = o.world_from_object.translation_m + Vector3::z() * o.size_m.y / 2.0;
    let m = Matrix3::from_columns(&[Vector3::x(), -Vector3::y(), -Vector3::z()]);
    let world_from_tcp = Pose::new(Rotation3::from_matrix_unchecked(m), top);
    Grasp {
        world_from_tcp,
        approach: Approach::SuctionTop,
        width_m: o.size_m.x.min(o.size_m.z),
        score: 1.0,
        gripper: GripperKind::Suction,
        tcp_from_object: Some(world_from_tcp.inverse().compose(&o.world_from_object)),
        object_size_m: Some(o.size_m),
    }
}

/// A can lying on its side on the table, its axis (object y) along world x; and its radius.
fn lying_can(catalog: &Catalog) -> (Scene, f64) {
    let mut scene = lone_object(catalog, "can");
    let o = &mut scene.objects[0];
    let lying =
        Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[Vector3::z(), Vector3::x(), Vector3::y()]));
    let radius = o.size_m.x / 2.0;
    o.world_from_object = Pose::new(lying, Vector3::new(0.0, 0.0, TABLE_TOP_M + radius));
    (scene, radius)
}

fn catalog() -> Catalog {
    let mut catalog = Catalog::builtin();
    let manifest = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/assets/manifest.json");
    let warnings = catalog.add_assets(posebench_scenes::assets::load_manifest(&manifest).unwrap().0);
    assert!(warnings.is_empty(), "the pack's splits agree with the procedural catalog: {warnings:?}");
    catalog
}

#[test]
fn a_centred_top_down_grasp_lifts_holds_and_survives_the_tug() {
    let catalog = catalog();
    for category in ["can", "tea_box", "salt_shaker", "soda_can", "bread_loaf"] {
        let scene = lone_object(&catalog, category);
        let world = GraspWorld::from_scene(&scene, &catalog).unwrap();
        let g = GripperSpec::default();
        let out =
            world.execute(1, &top_down(&scene, Vector3::zeros(), 0.02), &g, &GraspParams::default()).unwrap();
        eprintln!("{category}: size {:?} {out:?}", scene.objects[0].size_m);
        assert!(out.lifted && out.held && out.survived_tug, "{category}: {out:?}");
        let width = top_down(&scene, Vector3::zeros(), 0.02).width_m;
        // The pads rest on the object: no wider than the box, and (convex or nearly) not deep inside it.
        assert!(
            out.opening_after_lift_m <= width + 0.003 && out.opening_after_lift_m > 0.4 * width,
            "{category}: opening {} vs width {width}",
            out.opening_after_lift_m
        );
    }
}

#[test]
fn a_domino_on_edge_squeezed_across_its_6_mm_is_held_though_the_pads_meet() {
    let catalog = catalog();
    let scene = lone_object(&catalog, "domino");
    let o = &scene.objects[0];
    assert!(o.size_m.z < 0.01, "a domino is thin along its z: {:?}", o.size_m);
    let world = GraspWorld::from_scene(&scene, &catalog).unwrap();
    // Closing along world y, across the domino's thickness (object z).
    let top = o.world_from_object.translation_m.z + o.size_m.y / 2.0;
    let m = Matrix3::from_columns(&[-Vector3::x(), Vector3::y(), -Vector3::z()]);
    let c = o.world_from_object.translation_m;
    let grasp = Grasp {
        world_from_tcp: Pose::new(Rotation3::from_matrix_unchecked(m), Vector3::new(c.x, c.y, top - 0.02)),
        approach: Approach::TopDown,
        width_m: o.size_m.z,
        score: 1.0,
        gripper: GripperKind::Franka,
        tcp_from_object: None,
        object_size_m: None,
    };
    let out = world.execute(1, &grasp, &GripperSpec::default(), &GraspParams::default()).unwrap();
    // The 70 N squeeze sinks the pads into the thin plate until they (nearly) meet: still held, as
    // both pads press on it with their inner faces.
    assert!(out.lifted && out.held && out.survived_tug, "{out:?}");
    assert!(out.opening_after_lift_m < o.size_m.z, "{out:?}");
}

#[test]
fn a_grasp_beside_the_object_lifts_nothing_and_says_why() {
    let catalog = catalog();
    let scene = lone_object(&catalog, "can");
    let world = GraspWorld::from_scene(&scene, &catalog).unwrap();
    let miss = top_down(&scene, Vector3::new(0.0, 0.12, 0.0), 0.02);
    let out = world.execute(1, &miss, &GripperSpec::default(), &GraspParams::default()).unwrap();
    assert!(!out.lifted && !out.held && !out.survived_tug, "{out:?}");
    assert!(out.failure.as_deref().unwrap().starts_with("lift:"), "{out:?}");
    assert!(out.object_rise_m.abs() < 0.01, "{out:?}");
}

#[test]
fn a_weak_gripper_drops_what_a_strong_one_holds() {
    // 2 N of squeeze with friction 0.4–1.0 cannot carry a 0.3 kg can (needs ≈ 3 N per pad).
    let catalog = catalog();
    let scene = lone_object(&catalog, "can");
    let world = GraspWorld::from_scene(&scene, &catalog).unwrap();
    let weak = GripperSpec { max_force_n: 2.0, ..Default::default() };
    let grasp = top_down(&scene, Vector3::zeros(), 0.02);
    let out = world.execute(1, &grasp, &weak, &GraspParams::default()).unwrap();
    assert!(!out.survived_tug, "{out:?}");
    // The same grasp with the default hand's force holds the can through the tug.
    let strong = world.execute(1, &grasp, &GripperSpec::default(), &GraspParams::default()).unwrap();
    assert!(strong.lifted && strong.held && strong.survived_tug, "{strong:?}");
}

#[test]
fn the_same_trial_twice_gives_the_same_outcome() {
    let catalog = catalog();
    let scene = lone_object(&catalog, "salt_shaker");
    let world = GraspWorld::from_scene(&scene, &catalog).unwrap();
    let grasp = top_down(&scene, Vector3::new(0.004, -0.003, 0.0), 0.03);
    let a = world.execute(1, &grasp, &GripperSpec::default(), &GraspParams::default()).unwrap();
    let b = world.execute(1, &grasp, &GripperSpec::default(), &GraspParams::default()).unwrap();
    assert_eq!(a, b);
    assert_eq!(a.opening_after_lift_m.to_bits(), b.opening_after_lift_m.to_bits());
}

#[test]
fn an_unknown_instance_is_an_error() {
    let catalog = catalog();
    let scene = lone_object(&catalog, "can");
    let world = GraspWorld::from_scene(&scene, &catalog).unwrap();
    let err = world.execute(
        9,
        &top_down(&scene, Vector3::zeros(), 0.02),
        &GripperSpec::default(),
        &GraspParams::default(),
    );
    assert_eq!(err.unwrap_err().to_string(), "instance 9 is not in the scene");
}

#[test]
fn a_centred_grasp_carries_the_object_and_places_it_upright_on_target() {
    let catalog = catalog();
    for category in ["can", "tea_box"] {
        let scene = lone_object(&catalog, category);
        let world = GraspWorld::from_scene(&scene, &catalog).unwrap();
        let out = world
            .execute(
                1,
                &top_down(&scene, Vector3::zeros(), 0.02),
                &GripperSpec::franka(),
                &GraspParams::default(),
            )
            .unwrap();
        assert!(out.transported && out.placed_upright, "{category}: {out:?}");
        let place = out.place.clone().unwrap();
        assert!(place.upright_err_deg < 10.0 && place.target_err_cm < 2.0, "{category}: {place:?}");
        // Without the planner's belief there is no place stage: the tiers stop at the transport.
        let mut blind = top_down(&scene, Vector3::zeros(), 0.02);
        blind.tcp_from_object = None;
        let out = world.execute(1, &blind, &GripperSpec::franka(), &GraspParams::default()).unwrap();
        assert!(out.transported && !out.placed_upright && out.place.is_none(), "{category}: {out:?}");
    }
}

#[test]
fn a_can_lying_on_its_side_is_turned_upright_from_the_belief() {
    let catalog = catalog();
    let (scene, radius) = lying_can(&catalog);
    let world = GraspWorld::from_scene(&scene, &catalog).unwrap();
    let o = &scene.objects[0];
    let c = o.world_from_object.translation_m;
    // Top-down, closing across the can (world y), the pads 2 cm over its middle.
    let m = Matrix3::from_columns(&[-Vector3::x(), Vector3::y(), -Vector3::z()]);
    let world_from_tcp =
        Pose::new(Rotation3::from_matrix_unchecked(m), Vector3::new(c.x, c.y, c.z + radius - 0.02));
    let grasp = Grasp {
        world_from_tcp,
        approach: Approach::TopDown,
        width_m: 2.0 * radius,
        score: 1.0,
        gripper: GripperKind::Franka,
        tcp_from_object: Some(world_from_tcp.inverse().compose(&o.world_from_object)),
        object_size_m: Some(o.size_m),
    };
    let out = world.execute(1, &grasp, &GripperSpec::franka(), &GraspParams::default()).unwrap();
    assert!(out.placed_upright, "{out:?}");
    // A belief that has the can standing already: the hand does not turn it, and the can, set down
    // as it lies, is not upright.
    let mut wrong = grasp.clone();
    let standing = Pose::new(posebench_scenes::layout::upright(0.0), c);
    wrong.tcp_from_object = Some(world_from_tcp.inverse().compose(&standing));
    let out = world.execute(1, &wrong, &GripperSpec::franka(), &GraspParams::default()).unwrap();
    assert!(out.transported && !out.placed_upright, "{out:?}");
    assert!(out.place.as_ref().unwrap().upright_err_deg > 60.0, "{out:?}");
}

#[test]
fn the_wide_gripper_spans_what_the_franka_hand_cannot() {
    let catalog = catalog();
    // A procedural box between the hands' openings: 8 cm < narrowest side < 13 cm.
    let category = catalog
        .categories()
        .iter()
        .map(|c| c.name.to_owned())
        .find(|name| {
            name.contains("box")
                && catalog.model(name, 0).is_ok_and(|m| {
                    let w = m.size_m[0].min(m.size_m[2]);
                    (0.085..0.13).contains(&w) && m.size_m[1] > 0.05
                })
        })
        .expect("a box 8.5–13 cm wide");
    let scene = lone_object(&catalog, &category);
    let world = GraspWorld::from_scene(&scene, &catalog).unwrap();
    let mut grasp = top_down(&scene, Vector3::zeros(), 0.03);
    grasp.gripper = GripperKind::Wide;
    let set = GripperSet::default();
    let wide = world.execute_with(1, &grasp, &set, &GraspParams::default()).unwrap();
    assert!(wide.lifted && wide.held, "{category} with the wide gripper: {wide:?}");
    assert!(wide.transported && wide.placed_upright, "{category} with the wide gripper: {wide:?}");
    assert!(scene.objects[0].size_m.x.min(scene.objects[0].size_m.z) > GripperSpec::franka().max_opening_m);
}

#[test]
fn a_suction_cup_lifts_a_carton_by_its_top_and_a_weak_vacuum_does_not() {
    let catalog = catalog();
    let scene = lone_object(&catalog, "shipping_box");
    let world = GraspWorld::from_scene(&scene, &catalog).unwrap();
    let grasp = cup_on_top(&scene);
    let cup = SuctionSpec::default();
    // The label's judgement without a trial agrees.
    assert_eq!(world.seals(1, &grasp.world_from_tcp, &cup, &GraspParams::default()).unwrap(), Ok(()));
    let out = world.execute_with_poses(1, &grasp, Tool::Suction(&cup), &GraspParams::default()).unwrap().0;
    assert!(out.lifted && out.held, "{out:?}");
    assert_eq!(out.opening_after_lift_m, 0.0);
    // 1 kPa over a 40 mm cup is 1.3 N: it seals, but cannot lift the carton.
    let weak = SuctionSpec { vacuum_pa: 1_000.0, ..SuctionSpec::default() };
    let out = world.execute_with_poses(1, &grasp, Tool::Suction(&weak), &GraspParams::default()).unwrap().0;
    assert!(!out.lifted, "{out:?}");
    assert!(out.failure.as_deref().unwrap().contains("seal broke"), "{out:?}");
    // The same suction trial twice: the same outcome.
    let a = world.execute_with_poses(1, &grasp, Tool::Suction(&cup), &GraspParams::default()).unwrap();
    let b = world.execute_with_poses(1, &grasp, Tool::Suction(&cup), &GraspParams::default()).unwrap();
    assert_eq!(a, b);
}

#[test]
fn a_suction_cup_does_not_seal_across_a_lying_cans_side_and_says_why() {
    let catalog = catalog();
    let (scene, radius) = lying_can(&catalog);
    let world = GraspWorld::from_scene(&scene, &catalog).unwrap();
    // The cup straight down on the top of the lying can: its lip spans the curved side.
    let top = Vector3::new(0.0, 0.0, TABLE_TOP_M + 2.0 * radius);
    let m = Matrix3::from_columns(&[Vector3::x(), -Vector3::y(), -Vector3::z()]);
    let grasp = Grasp {
        world_from_tcp: Pose::new(Rotation3::from_matrix_unchecked(m), top),
        approach: Approach::SuctionTop,
        width_m: 2.0 * radius,
        score: 1.0,
        gripper: GripperKind::Suction,
        tcp_from_object: None,
        object_size_m: None,
    };
    let out = world
        .execute_with_poses(1, &grasp, Tool::Suction(&SuctionSpec::default()), &GraspParams::default())
        .unwrap()
        .0;
    assert!(!out.lifted, "{out:?}");
    let why = out.failure.unwrap();
    assert!(why.starts_with("lift: no seal: surface under the lip not closed"), "{why}");
    let label =
        world.seals(1, &grasp.world_from_tcp, &SuctionSpec::default(), &GraspParams::default()).unwrap();
    assert!(label.unwrap_err().starts_with("surface under the lip not closed"));
    // The soft bellows cup closes its lip over the same curve, and lifts the can.
    let bellows = SuctionSpec::bellows();
    assert!(radius > 0.025, "a can of {radius} m radius: the bellows' lip would not close over it");
    assert_eq!(world.seals(1, &grasp.world_from_tcp, &bellows, &GraspParams::default()).unwrap(), Ok(()));
    let grasp = Grasp { gripper: GripperKind::Bellows, ..grasp };
    let out =
        world.execute_with_poses(1, &grasp, Tool::Suction(&bellows), &GraspParams::default()).unwrap().0;
    assert!(out.lifted && out.held, "{out:?}");
}
