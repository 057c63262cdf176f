//! `flow` inference per object: encoder + 5 Heun steps (10 network evaluations) over 8 hypotheses +
//! merging, on the committed weights, for one object and for a batch of 16 (per object); and the whole
//! `predict` of one object from a rendered-like observation (back-projection, preprocessing — farthest
//! points, grouping, the masked crop — and the network), next to the `geometric+flow` hybrid's
//! (with the `geometric` fit that gives its working frame, and its refinement) and `geometric` alone; and
//! tracking mode's warm start (enter at t = 0.6, 1 Heun step: 2 network evaluations) for one object
//! and a batch of 16.
//!
//! The committed flow-v6 regresses its rotation (6-D head) and is followed by its refiner's
//! `refine_passes` (2): with it the "5 Heun steps, 8 hypotheses" and warm-start entries measure the
//! encoder and that head, then the refiner's passes (no flow to integrate), and
//! `one_object_network_without_refiner` the first network alone; a flow-head model's figures are in
//! `reports/archive/flow-v5.md`.
//!
//! Run on one core: `RAYON_NUM_THREADS=1 cargo bench -p posebench-predictor --bench flow`.
//! Figures are in `reports/flow.md` and, for the warm start, `reports/stability.md`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Matrix3, Rotation3, Vector3};
use posebench_core::rng::Rng;
use posebench_core::{CameraIntrinsics, ObjectQuery, Observation, Pose};
use posebench_predictor::PosePredictor;
use posebench_predictor::flow::{
    FlowConfig, FlowPredictor, ObjectInput, WarmStart, input_from_points, semantic_features,
};
use posebench_predictor::geometric::Geometric;
use std::hint::black_box;

/// The visible surface of a 6 × 12 × 6 cm box 0.8 m in front of the camera, as depth points would give.
fn object(seed: u64, cfg: &FlowConfig) -> ObjectInput {
    let mut rng = Rng::new(seed);
    let pts: Vec<Vector3<f64>> = (0..1500)
        .map(|_| {
            let (u, v) = (rng.range(-0.03, 0.03), rng.range(-0.06, 0.06));
            match rng.below(2) {
                0 => Vector3::new(u, v, 0.77),
                _ => Vector3::new(0.03, v, 0.8 + u),
            }
        })
        .collect();
    let semantic = semantic_features("tea_box", [0.5, 0.4, 0.3, 0.1, 0.1, 0.1]);
    let mut input = input_from_points(&pts, Rotation3::identity(), semantic, cfg, 1).unwrap();
    input.crop = vec![128; cfg.image_px.map_or(0, |p| p * p * 3)];
    input
}

/// A 320 × 240 z-depth view of a 6 × 6 × 12 cm box standing on the floor (z up), ray-cast from a
/// camera 0.75 m away looking down at it; the box's pixels are its mask.
fn observation() -> Observation {
    let k = CameraIntrinsics {
        width_px: 320,
        height_px: 240,
        fx_px: 300.0,
        fy_px: 300.0,
        cx_px: 160.0,
        cy_px: 120.0,
    };
    let eye = Vector3::new(0.1, -0.6, 0.45);
    let forward = (Vector3::new(0.0, 0.0, 0.06) - eye).normalize();
    let right = forward.cross(&Vector3::z()).normalize();
    let down = forward.cross(&right);
    let world_from_camera =
        Pose::new(Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[right, down, forward])), eye);
    let (lo, hi) = (Vector3::new(-0.03, -0.03, 0.0), Vector3::new(0.03, 0.03, 0.12));
    let (w, h) = (k.width_px as usize, k.height_px as usize);
    let (mut depth, mut mask) = (vec![0f32; w * h], vec![false; w * h]);
    for v in 0..h {
        for u in 0..w {
            let ray_c = Vector3::new((u as f64 - k.cx_px) / k.fx_px, (v as f64 - k.cy_px) / k.fy_px, 1.0);
            let d = world_from_camera.rotation * ray_c;
            // Slab test against the box, then the floor z = 0; t is the z-depth (ray_c.z = 1).
            let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
            for a in 0..3 {
                let (ta, tb) = ((lo[a] - eye[a]) / d[a], (hi[a] - eye[a]) / d[a]);
                t0 = t0.max(ta.min(tb));
                t1 = t1.min(ta.max(tb));
            }
            let i = v * w + u;
            if t0 <= t1 {
                depth[i] = t0 as f32;
                mask[i] = true;
            } else if d.z < 0.0 {
                depth[i] = (-eye.z / d.z) as f32;
            }
        }
    }
    Observation {
        scene_id: "bench".into(),
        view: "front".into(),
        intrinsics: k,
        world_from_camera,
        rgb_hxwx3: vec![128; w * h * 3],
        depth_hxw_m: depth,
        objects: vec![ObjectQuery::from_mask(1, "tea_box", mask, w)],
    }
}

fn bench(c: &mut Criterion) {
    let p = FlowPredictor::committed().expect("committed weights load");
    let cfg: FlowConfig = p.config().clone();
    let one = object(1, &cfg);
    let many: Vec<ObjectInput> = (0..16).map(|s| object(s, &cfg)).collect();
    let mut g = c.benchmark_group("flow_inference");
    g.sample_size(30);
    g.bench_function("one_object_5_heun_steps_8_hypotheses", |b| {
        b.iter(|| {
            let mut rngs = vec![Rng::new(3)];
            p.estimate_f(&[black_box(&one)], &mut rngs, None).unwrap()
        })
    });
    g.bench_function("batch_of_16_objects", |b| {
        b.iter(|| {
            let refs: Vec<&ObjectInput> = many.iter().collect();
            let mut rngs: Vec<Rng> = (0..16).map(Rng::new).collect();
            p.estimate_f(black_box(&refs), &mut rngs, None).unwrap()
        })
    });
    // Tracking mode's warm start (`warm_start`, t = 0.6, 1 Heun step) against the cold start above.
    let warm = WarmStart::default();
    let prior = [Rotation3::from_euler_angles(0.1, 0.2, 0.3)];
    g.bench_function("one_object_warm_start_8_hypotheses", |b| {
        b.iter(|| {
            let mut rngs = vec![Rng::new(3)];
            p.estimate_f(&[black_box(&one)], &mut rngs, Some((warm, &prior))).unwrap()
        })
    });
    let priors: Vec<Rotation3<f64>> = (0..16).map(|_| prior[0]).collect();
    g.bench_function("batch_of_16_objects_warm_start", |b| {
        b.iter(|| {
            let refs: Vec<&ObjectInput> = many.iter().collect();
            let mut rngs: Vec<Rng> = (0..16).map(Rng::new).collect();
            p.estimate_f(black_box(&refs), &mut rngs, Some((warm, &priors))).unwrap()
        })
    });
    // The network without its refiner's passes (`refine_passes = 0`), and one pass of the refiner.
    let mut alone = FlowPredictor::committed().expect("committed weights load");
    alone.config_mut().refine_passes = 0;
    g.bench_function("one_object_network_without_refiner", |b| {
        b.iter(|| {
            let mut rngs = vec![Rng::new(3)];
            alone.estimate_f(&[black_box(&one)], &mut rngs, None).unwrap()
        })
    });
    g.bench_function("preprocess_one_object", |b| b.iter(|| object(black_box(1), &cfg)));
    let obs = observation();
    let mut flow = FlowPredictor::committed().expect("committed weights load");
    assert!(flow.predict(&obs)[0].is_ok(), "the committed model estimates the bench box");
    g.bench_function("predict_one_object_from_observation", |b| b.iter(|| flow.predict(black_box(&obs))));
    let mut hybrid = FlowPredictor::committed_as("geometric+flow").expect("committed weights load");
    assert!(hybrid.predict(&obs)[0].is_ok(), "the committed hybrid estimates the bench box");
    g.bench_function("geometric_flow_predict_one_object_from_observation", |b| {
        b.iter(|| hybrid.predict(black_box(&obs)))
    });
    let mut geometric = Geometric::default();
    g.bench_function("geometric_predict_one_object", |b| b.iter(|| geometric.predict(black_box(&obs))));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
