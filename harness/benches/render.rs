//! Rendering a settled 40-object scene at 640×480 on whatever adapter is present (lavapipe or
//! llvmpipe-GL on a CPU): RGB (procedural surfaces, the key light's shadows, the colour sensor's
//! exposure, noise and blur) + depth + instance mask, the same without the colour sensor, and the
//! same with amodal masks; every iteration is a fresh scene render (its shadow map drawn once and
//! shared by its views, as in a run); then each
//! depth-sensor model and the degraded segmenter on one of its views (stereo includes rendering
//! the right camera); and a sequence suite's frames (`render_sequence`: one camera orbiting over
//! 10 frames, the scene's meshes, textures and shadow map made once), whose throughput is frames
//! per second.
//!
//! Run: `cargo bench -p posebench --bench render`. The adapter name is printed; figures are in
//! `reports/render-bench.md` and `reports/sensors.md`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use posebench::run::render::{SceneAssets, render_scene, render_sequence, sensor_depth};
use posebench_core::Domain;
use posebench_render::segmenter::{SegmenterModel, segment};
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
        owed: Vec::new(),
        fridge: false,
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
    // The renderer alone (textures, shadows, no colour-sensor noise or blur).
    g.bench_function("rgb_depth_mask_without_rgb_camera", |b| {
        let p = RenderParams { amodal: false, rgb_camera: None, ..Default::default() };
        b.iter(|| render_scene(&mut renderer, &scene, &assets, &p, &DepthModel::Perfect).unwrap())
    });
    g.sample_size(10);
    g.bench_function("with_amodal_masks", |b| {
        b.iter(|| {
            render_scene(&mut renderer, &scene, &assets, &RenderParams::default(), &DepthModel::Perfect)
                .unwrap()
        })
    });
    g.finish();
    // A sequence: 10 frames of the main camera orbiting 20° (the run's render parameters: amodal
    // masks and the colour sensor), without and with the learned-stereo depth model.
    let sequence: posebench::plan::sequence::SequenceConfig =
        toml::from_str("frames = 10\nrate_hz = 15\ncamera = 'orbit'\norbit_arc_deg = 20").unwrap();
    let mut g = c.benchmark_group("sequence_640x480_40_objects");
    g.sample_size(10);
    g.throughput(Throughput::Elements(u64::from(sequence.frames)));
    for (name, model) in [
        ("orbit_10_frames", DepthModel::Perfect),
        ("orbit_10_frames_learned_stereo", DepthModel::LearnedStereo(Default::default())),
    ] {
        g.bench_function(name, |b| {
            b.iter(|| {
                render_sequence(
                    &mut renderer,
                    &scene,
                    (&assets, 0),
                    &RenderParams::default(),
                    &model,
                    &sequence,
                )
                .unwrap()
            })
        });
    }
    g.finish();
    let mut g = c.benchmark_group("sensor_640x480_per_view");
    g.sample_size(10);
    let v = &views[0];
    for (name, model) in [
        ("kinect", DepthModel::Kinect(Default::default())),
        ("stereo", DepthModel::Stereo(Default::default())),
        ("learned_stereo", DepthModel::LearnedStereo(Default::default())),
    ] {
        g.bench_function(name, |b| {
            b.iter(|| {
                sensor_depth(
                    &mut renderer,
                    &scene,
                    &assets,
                    (&v.camera, 0),
                    &v.view,
                    &RenderParams::default(),
                    &model,
                )
                .unwrap()
            })
        });
    }
    let category = scene.objects.iter().map(|o| (o.instance_id, o.category.clone())).collect();
    let degraded = SegmenterModel::Degraded(Default::default());
    g.bench_function("degraded_segmenter", |b| {
        b.iter(|| {
            let (w, h) = (v.view.width as usize, v.view.height as usize);
            segment(&v.view.instance_hxw, w, h, &v.view.visib_fract, &category, &degraded, 1)
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
