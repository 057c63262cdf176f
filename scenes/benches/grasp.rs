//! One grasp trial (approach, close or seal, lift 10 cm, hold 1 s, five tugs, the 30 cm transport and
//! the place stage) in a settled 30-object scene of each domain: the Franka hand top-down on the
//! true box of each upright object narrow enough for it (`grasp_trial`), the flat suction cup and the
//! bellows cup on the top face of each upright object at least 5 cm across (`suction_trial`,
//! `bellows_trial`), and the vacuum pad on each at least 9 cm across (`pad_trial`).
//!
//! The articulated tasks from the parts' true poses in household scenes: `articulated_task`.
//!
//! Run: `cargo bench -p posebench-scenes --bench grasp`. Figures are in `reports/grasp-bench.md`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use nalgebra::{Matrix3, Rotation3, Vector3};
use posebench_core::{
    Approach, Domain, DoorPush, DrawerPull, Grasp, GripperKind, GripperSpec, ObjectInstance, Pose,
    SuctionSpec,
};
use posebench_scenes::grasp::{GraspParams, GraspWorld, Tool};
use posebench_scenes::{Catalog, SceneSpec, SettleParams, generate_scene};
use std::hint::black_box;

/// Top-down, centred, closing across the narrower horizontal object axis (objects stand y-up).
fn top_down(o: &ObjectInstance) -> Option<Grasp> {
    let r = o.world_from_object.rotation;
    let (ax, az) = (r * Vector3::x(), r * Vector3::z());
    if ax.z.abs() > 0.3 || az.z.abs() > 0.3 {
        return None; // not upright
    }
    let (closing, width) = if o.size_m.x <= o.size_m.z { (ax, o.size_m.x) } else { (az, o.size_m.z) };
    if !(0.012..=0.074).contains(&width) {
        return None;
    }
    let closing = Vector3::new(closing.x, closing.y, 0.0).normalize();
    let approach = -Vector3::z();
    let m = Matrix3::from_columns(&[closing.cross(&approach), closing, approach]);
    let c = o.world_from_object.translation_m;
    let top = c.z + o.size_m.y / 2.0;
    let world_from_tcp = Pose::new(Rotation3::from_matrix_unchecked(m), Vector3::new(c.x, c.y, top - 0.02));
    Some(Grasp {
        world_from_tcp,
        approach: Approach::TopDown,
        width_m: width,
        score: 1.0,
        gripper: posebench_core::GripperKind::Franka,
        tcp_from_object: Some(world_from_tcp.inverse().compose(&o.world_from_object)),
        object_size_m: Some(o.size_m),
    })
}

/// The cup on the centre of the top face of an upright object at least 5 cm across.
fn cup_on_top(o: &ObjectInstance) -> Option<Grasp> {
    cup_on_top_of(o, 0.05)
}

/// The pad on the centre of the top face of an upright object at least 9 cm across.
fn pad_on_top(o: &ObjectInstance) -> Option<Grasp> {
    cup_on_top_of(o, 0.09)
}

/// A cup on the centre of the top face of an upright object at least `min_width_m` across.
fn cup_on_top_of(o: &ObjectInstance, min_width_m: f64) -> Option<Grasp> {
    let r = o.world_from_object.rotation;
    if (r * Vector3::y()).z < 0.95 || o.size_m.x.min(o.size_m.z) < min_width_m {
        return None;
    }
    let top = o.world_from_object.translation_m + Vector3::z() * o.size_m.y / 2.0;
    let m = Matrix3::from_columns(&[Vector3::x(), -Vector3::y(), -Vector3::z()]);
    let world_from_tcp = Pose::new(Rotation3::from_matrix_unchecked(m), top);
    Some(Grasp {
        world_from_tcp,
        approach: Approach::SuctionTop,
        width_m: o.size_m.x.min(o.size_m.z),
        score: 1.0,
        gripper: GripperKind::Suction,
        tcp_from_object: Some(world_from_tcp.inverse().compose(&o.world_from_object)),
        object_size_m: Some(o.size_m),
    })
}

/// The bench's settled 30-object scene of a domain and its grasp world.
fn bench_scene(catalog: &Catalog, i: usize, d: Domain) -> (posebench_core::Scene, GraspWorld) {
    let spec = SceneSpec {
        scene_id: format!("{d}-{i}"),
        domain: d,
        seed: 20261212,
        index: i as u64,
        max_objects: 30,
        categories: catalog.category_names().into_iter().map(|c| c.0).collect(),
        owed: Vec::new(),
        fridge: false,
    };
    let scene = generate_scene(&spec, catalog, &SettleParams::default()).unwrap();
    let world = GraspWorld::from_scene(&scene, catalog).unwrap();
    (scene, world)
}

/// One benchmark group: in each domain's scene, the trials `make` plans, executed with `tool`.
fn bench_group(
    c: &mut Criterion,
    catalog: &Catalog,
    name: &str,
    make: fn(&ObjectInstance) -> Option<Grasp>,
    tool: Tool<'_>,
) {
    let mut g = c.benchmark_group(name);
    g.sample_size(30);
    let params = GraspParams::default();
    for (i, d) in Domain::ALL.into_iter().enumerate() {
        let (scene, world) = bench_scene(catalog, i, d);
        let trials: Vec<(u32, Grasp)> = scene
            .objects
            .iter()
            .filter(|o| o.attached_to.is_none())
            .filter_map(|o| make(o).map(|g| (o.instance_id, g)))
            .collect();
        let run = |id: u32, g: &Grasp| world.execute_with_poses(id, g, tool, &params).unwrap().0;
        let lifted = trials.iter().filter(|(id, g)| run(*id, g).lifted).count();
        eprintln!("{name} {d}: {} objects, {} trials, {lifted} lifted", scene.objects.len(), trials.len());
        if trials.is_empty() {
            continue;
        }
        let mut k = 0;
        g.bench_with_input(BenchmarkId::from_parameter(d), &trials, |b, trials| {
            b.iter(|| {
                let (id, grasp) = &trials[k % trials.len()];
                k += 1;
                run(black_box(*id), grasp)
            })
        });
    }
    g.finish();
}

fn bench_trial(c: &mut Criterion) {
    let catalog = Catalog::builtin();
    bench_group(c, &catalog, "grasp_trial", top_down, Tool::Jaw(&GripperSpec::default()));
    bench_group(c, &catalog, "suction_trial", cup_on_top, Tool::Suction(&SuctionSpec::default()));
    bench_group(c, &catalog, "bellows_trial", cup_on_top, Tool::Suction(&SuctionSpec::bellows()));
    bench_group(c, &catalog, "pad_trial", pad_on_top, Tool::Suction(&SuctionSpec::pad()));
    bench_articulated(c, &catalog);
}

/// The articulated tasks from the parts' true poses in four household scenes: the drawer pulled
/// 18 cm by its handle (`articulated_task/open_drawer`), the door pushed shut
/// (`articulated_task/close_door`).
fn bench_articulated(c: &mut Criterion, catalog: &Catalog) {
    let params = GraspParams::default();
    let worlds: Vec<(posebench_core::Scene, GraspWorld)> =
        (0..4).map(|i| bench_scene(catalog, 10 + i, Domain::Household)).collect();
    let part =
        |s: &posebench_core::Scene, cat: &str| s.objects.iter().find(|o| o.category == cat).cloned().unwrap();
    let mut g = c.benchmark_group("articulated_task");
    g.sample_size(20);
    let mut k = 0;
    let opened = worlds
        .iter()
        .filter(|(s, w)| {
            let f = part(s, "drawer_front");
            let plan = DrawerPull::plan(&f.world_from_object, &f.size_m);
            w.open_drawer(f.instance_id, &plan, &GripperSpec::franka(), &params).unwrap().0.success
        })
        .count();
    eprintln!("open_drawer: {opened} of {} opened", worlds.len());
    g.bench_function("open_drawer", |b| {
        b.iter(|| {
            let (s, w) = &worlds[k % worlds.len()];
            k += 1;
            let f = part(s, "drawer_front");
            let plan = DrawerPull::plan(&f.world_from_object, &f.size_m);
            w.open_drawer(black_box(f.instance_id), &plan, &GripperSpec::franka(), &params).unwrap().0
        })
    });
    let closed = worlds
        .iter()
        .filter(|(s, w)| {
            let d = part(s, "cabinet_door");
            let shut = w.closed_front(d.instance_id).unwrap().unwrap();
            w.close_door(d.instance_id, &DoorPush::plan(&d.world_from_object, &d.size_m, &shut), &params)
                .unwrap()
                .success
        })
        .count();
    eprintln!("close_door: {closed} of {} closed", worlds.len());
    g.bench_function("close_door", |b| {
        b.iter(|| {
            let (s, w) = &worlds[k % worlds.len()];
            k += 1;
            let d = part(s, "cabinet_door");
            let shut = w.closed_front(d.instance_id).unwrap().unwrap();
            w.close_door(
                black_box(d.instance_id),
                &DoorPush::plan(&d.world_from_object, &d.size_m, &shut),
                &params,
            )
            .unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, bench_trial);
criterion_main!(benches);
