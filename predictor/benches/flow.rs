//! `flow` inference per object: encoder + 5 Heun steps (10 network evaluations) over 8 hypotheses +
//! merging, on the committed weights, for one object and for a batch of 16 (per object).
//!
//! Run on one core: `RAYON_NUM_THREADS=1 cargo bench -p posebench-predictor --bench flow`.
//! Figures are in `reports/flow-bench.md`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Rotation3, Vector3};
use posebench_core::rng::Rng;
use posebench_predictor::flow::{
    FlowConfig, FlowPredictor, ObjectInput, input_from_points, semantic_features,
};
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
    input_from_points(&pts, Rotation3::identity(), semantic, cfg, 1).unwrap()
}

fn bench(c: &mut Criterion) {
    let p = FlowPredictor::committed().expect("committed weights load");
    let cfg = FlowConfig::default();
    let one = object(1, &cfg);
    let many: Vec<ObjectInput> = (0..16).map(|s| object(s, &cfg)).collect();
    let mut g = c.benchmark_group("flow_inference");
    g.sample_size(30);
    g.bench_function("one_object_5_heun_steps_8_hypotheses", |b| {
        b.iter(|| {
            let mut rngs = vec![Rng::new(3)];
            p.estimate_f(&[black_box(&one)], &mut rngs).unwrap()
        })
    });
    g.bench_function("batch_of_16_objects", |b| {
        b.iter(|| {
            let refs: Vec<&ObjectInput> = many.iter().collect();
            let mut rngs: Vec<Rng> = (0..16).map(Rng::new).collect();
            p.estimate_f(black_box(&refs), &mut rngs).unwrap()
        })
    });
    g.bench_function("preprocess_one_object", |b| b.iter(|| object(black_box(1), &cfg)));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
