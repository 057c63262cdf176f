//! Rendering a settled 40-object scene at 640×480 on whatever adapter is present (lavapipe or
//! llvmpipe-GL on a CPU): RGB + depth + instance mask, and the same with amodal masks.
//!
//! Run: `cargo bench -p posebench --bench render`. The adapter name is printed; figures are in
//! `reports/render-bench.md`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use posebench::render_scene::{SceneAssets, render_scene};
use posebench_core::Domain;
use posebench_render::sensor::DepthModel;
use posebench_render::{BackendChoice, RenderParams, Renderer};
use posebench_scenes::{Catalog, SceneSpec, SettleParams, generate_scene};

fn bench(c: &mut Criterion) {
    let catalog = Catalog::builtin();
    let spec = SceneSpec {
        scene_id: "bench".into(),
        domain: Domain::Household,
        seed: 20261212,
        index: 0,
        max_objects: 40,
        categories: catalog.category_names().into_iter().map(|c| c.0).collect(),
    };
    let scene = generate_scene(&spec, &catalog, &SettleParams::default()).unwrap();
    let assets = SceneAssets::resolve(&scene, &catalog).unwrap();
    let mut renderer = Renderer::new(BackendChoice::from_env().unwrap()).unwrap();
    let triangles: usize =
        scene.objects.iter().map(|o| catalog.model_by_id(&o.model_id).unwrap().mesh.triangles.len()).sum();
    eprintln!(
        "adapter: {}; {} objects, {} object triangles",
        renderer.adapter_name(),
        scene.objects.len(),
        triangles
    );
    // One render per camera; the household scene has two cameras, so time per frame = time / 2.
    let views = render_scene(
        &mut renderer,
        &scene,
        &assets,
        &RenderParams { amodal: false, ..Default::default() },
        &DepthModel::Perfect,
    )
    .unwrap();
    let frames = views.len() as u64;
    let mut g = c.benchmark_group("render_640x480_40_objects");
    g.sample_size(20);
    g.throughput(Throughput::Elements(frames));
    g.bench_function("rgb_depth_mask", |b| {
        b.iter(|| {
            render_scene(
                &mut renderer,
                &scene,
                &assets,
                &RenderParams { amodal: false, ..Default::default() },
                &DepthModel::Perfect,
            )
            .unwrap()
        })
    });
    g.sample_size(10);
    g.bench_function("with_amodal_masks", |b| {
        b.iter(|| {
            render_scene(&mut renderer, &scene, &assets, &RenderParams::default(), &DepthModel::Perfect)
                .unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
