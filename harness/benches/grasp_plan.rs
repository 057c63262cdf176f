//! Grasp planning, the part of a grasp trial before the physics: in a settled 30-object scene of
//! each domain, rendered from its cameras (perfect depth), every free object they see, from the
//! camera it covers most pixels in, is planned for with `--gripper auto` as the trial plans it
//! (`plan_choice_placing`: franka, wide, pad, bellows, suction, grasps that can place upright first)
//! from its true box against that view's point cloud (`plan_auto`), and labelled as the run labels it
//! (`ungraspable_choice` from the true box, the cups' seal judged on the true surface of the settled
//! scene: `label_auto`). Throughput is objects.
//!
//! Run: `cargo bench -p posebench --bench grasp_plan`. Figures are in `reports/grasp-bench.md`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use posebench::grasp::{plan_choice_placing, ungraspable_choice};
use posebench::run::observe::{observe, world_cloud};
use posebench::run::render::{SceneAssets, render_scene};
use posebench_core::{Domain, GripperChoice, GripperSet, ObjectInstance, Scene};
use posebench_render::segmenter::SegmenterModel;
use posebench_render::sensor::DepthModel;
use posebench_render::{BackendChoice, RenderParams, Renderer};
use posebench_scenes::grasp::{GraspParams, GraspWorld};
use posebench_scenes::{Catalog, SceneSpec, SettleParams, generate_scene};
use std::hint::black_box;

/// A scene, the world cloud of each of its cameras, and its objects with the camera of each.
type BenchScene = (Scene, Vec<Vec<nalgebra::Vector3<f64>>>, Vec<(ObjectInstance, usize)>);

/// A settled scene of a domain, the world cloud of each of its cameras, and each free object it
/// renders with the camera it covers most pixels in (as a run picks the view of a prediction).
fn bench_scene(catalog: &Catalog, renderer: &mut Renderer, d: Domain) -> BenchScene {
    let spec = SceneSpec {
        scene_id: format!("plan-{d}"),
        domain: d,
        seed: 20261223,
        index: 0,
        max_objects: 30,
        categories: catalog.category_names().into_iter().map(|c| c.0).collect(),
        owed: Vec::new(),
        fridge: false,
    };
    let scene = generate_scene(&spec, catalog, &SettleParams::default()).unwrap();
    let assets = SceneAssets::resolve(&scene, catalog).unwrap();
    let params = RenderParams { amodal: false, rgb_camera: None, ..Default::default() };
    let views = render_scene(renderer, &scene, &assets, &params, &DepthModel::Perfect).unwrap();
    let clouds =
        views.iter().map(|v| world_cloud(&observe(&scene, v, &SegmenterModel::Perfect, 1))).collect();
    let objects = scene
        .objects
        .iter()
        .filter(|o| o.attached_to.is_none())
        .filter_map(|o| {
            let pixels =
                |k: usize| views[k].view.instance_hxw.iter().filter(|&&id| id == o.instance_id).count();
            let best = (0..views.len()).max_by_key(|&k| (pixels(k), std::cmp::Reverse(k)))?;
            (pixels(best) > 0).then(|| (o.clone(), best))
        })
        .collect();
    (scene, clouds, objects)
}

fn bench(c: &mut Criterion) {
    let catalog = Catalog::builtin();
    let mut renderer = Renderer::new(BackendChoice::from_env().unwrap()).unwrap();
    let set = GripperSet::default();
    let params = GraspParams::default();
    let mut g = c.benchmark_group("grasp_plan");
    g.sample_size(10);
    for d in [Domain::Supermarket, Domain::Household, Domain::Logistics] {
        let (scene, clouds, objects) = bench_scene(&catalog, &mut renderer, d);
        let world = GraspWorld::from_scene(&scene, &catalog).unwrap();
        eprintln!("{d}: {} objects planned for, {} views", objects.len(), clouds.len());
        g.throughput(Throughput::Elements(objects.len() as u64));
        g.bench_function(BenchmarkId::new("plan_auto", d), |b| {
            b.iter(|| {
                for (o, k) in &objects {
                    let up = o.symmetry.nearest_up(&o.world_from_object.rotation);
                    black_box(plan_choice_placing(
                        GripperChoice::Auto,
                        &set,
                        &o.world_from_object,
                        &o.size_m,
                        &up,
                        &clouds[*k],
                        params.pre_grasp_m,
                    ));
                }
            })
        });
        g.bench_function(BenchmarkId::new("label_auto", d), |b| {
            b.iter(|| {
                for (o, k) in &objects {
                    let seals = |tcp: &posebench_core::Pose, cup: &posebench_core::SuctionSpec| {
                        world.seals(o.instance_id, tcp, cup, &params).map_err(|e| e.to_string())?
                    };
                    black_box(ungraspable_choice(
                        GripperChoice::Auto,
                        &set,
                        o,
                        &clouds[*k],
                        params.pre_grasp_m,
                        Some(&seals),
                    ));
                }
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
