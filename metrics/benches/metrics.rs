//! Throughput of the metric kernels: exact IoU, per-instance criteria (calibration + IoU), the full
//! aggregation of 100 000 instances in 50 classes, the scene bootstrap of a zero-shot-100-sized run
//! (2 500 instances, 100 scenes in 3 domains, 40 classes, 1 000 resamples), and ADD-S on a
//! 100 000-point model.
//!
//! Run: `cargo bench -p posebench-metrics --bench metrics`. Figures are recorded in
//! `reports/metrics-bench.md`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::{Rotation3, Vector3};
use posebench_core::{Axis, OrientedBox, Pose, SymmetryGroup};
use posebench_metrics::add::ModelPoints;
use posebench_metrics::aggregate::PoseErrors;
use posebench_metrics::bootstrap::{BootstrapOptions, bootstrap_intervals};
use posebench_metrics::{
    AggregateOptions, InstanceRecord, RotErrorKind, aggregate, box_iou, instance_errors,
};
use std::hint::black_box;

/// A small deterministic generator (SplitMix64), so the benchmark needs no RNG crate.
struct Rng(u64);

impl Rng {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }
}

/// GT and a nearby prediction, as a pose estimator would produce.
fn pairs(n: usize, seed: u64) -> Vec<(OrientedBox, OrientedBox)> {
    let mut rng = Rng(seed);
    (0..n)
        .map(|_| {
            let r = Rotation3::from_euler_angles(
                rng.range(-3.0, 3.0),
                rng.range(-1.5, 1.5),
                rng.range(-3.0, 3.0),
            );
            let size = Vector3::new(rng.range(0.03, 0.3), rng.range(0.03, 0.3), rng.range(0.03, 0.3));
            let gt = OrientedBox { pose: Pose::new(r, Vector3::new(0.0, 0.0, 1.0)), size_m: size };
            let noise = Rotation3::from_euler_angles(
                rng.range(-0.3, 0.3),
                rng.range(-0.3, 0.3),
                rng.range(-0.3, 0.3),
            );
            let t =
                Vector3::new(rng.range(-0.03, 0.03), rng.range(-0.03, 0.03), 1.0 + rng.range(-0.03, 0.03));
            let pred = OrientedBox { pose: Pose::new(noise * r, t), size_m: size * rng.range(0.8, 1.2) };
            (gt, pred)
        })
        .collect()
}

fn bench_iou(c: &mut Criterion) {
    let data = pairs(4096, 1);
    let mut g = c.benchmark_group("iou");
    g.throughput(Throughput::Elements(data.len() as u64));
    g.bench_function("oriented_box_pairs", |b| {
        b.iter(|| data.iter().map(|(a, p)| box_iou(black_box(a), black_box(p))).sum::<f64>())
    });
    g.finish();
}

fn bench_criteria(c: &mut Criterion) {
    let data = pairs(1024, 2);
    let mut g = c.benchmark_group("instance_criteria");
    g.throughput(Throughput::Elements(data.len() as u64));
    for group in
        [SymmetryGroup::None, SymmetryGroup::Box, SymmetryGroup::Cube, SymmetryGroup::Cylinder(Axis::Y)]
    {
        let label = group.canonical_label();
        g.bench_with_input(BenchmarkId::from_parameter(group.to_string()), &label, |b, &label| {
            b.iter(|| {
                data.iter()
                    .map(|(a, p)| {
                        instance_errors(black_box(a), black_box(p), label, RotErrorKind::Benchmark).iou
                    })
                    .sum::<f64>()
            })
        });
    }
    g.finish();
}

fn bench_aggregate(c: &mut Criterion) {
    let mut rng = Rng(3);
    let records: Vec<InstanceRecord<u32>> = (0..100_000)
        .map(|i| InstanceRecord {
            class: (i % 50) as u32,
            errors: Some(PoseErrors {
                rot_err_deg: rng.range(0.0, 30.0),
                trans_err_cm: rng.range(0.0, 12.0),
                iou: rng.next_f64(),
            }),
            detect_score: None,
        })
        .collect();
    let mut g = c.benchmark_group("aggregate");
    g.sample_size(20);
    g.throughput(Throughput::Elements(records.len() as u64));
    g.bench_function("100k_instances_50_classes", |b| {
        b.iter(|| aggregate(black_box(&records), &AggregateOptions::default()).class_means.vus[0])
    });
    g.finish();
}

fn bench_bootstrap(c: &mut Criterion) {
    let mut rng = Rng(5);
    let (n_scenes, per_scene) = (100, 25);
    let records: Vec<InstanceRecord<u32>> = (0..n_scenes * per_scene)
        .map(|i| InstanceRecord {
            class: ((i * 7) % 40) as u32,
            errors: Some(PoseErrors {
                rot_err_deg: rng.range(0.0, 30.0),
                trans_err_cm: rng.range(0.0, 12.0),
                iou: rng.next_f64(),
            }),
            detect_score: None,
        })
        .collect();
    let cluster: Vec<usize> = (0..records.len()).map(|i| i / per_scene).collect();
    let stratum: Vec<usize> = (0..n_scenes).map(|s| s * 3 / n_scenes).collect();
    let mut g = c.benchmark_group("bootstrap");
    g.sample_size(10);
    g.bench_function("zero_shot_100_sized_1000_resamples", |b| {
        b.iter(|| {
            bootstrap_intervals(
                black_box(&records),
                &cluster,
                &stratum,
                &AggregateOptions::default(),
                &BootstrapOptions::default(),
            )
            .overall["AUC_IoU50"]
        })
    });
    g.finish();
}

fn bench_adds(c: &mut Criterion) {
    let mut rng = Rng(4);
    // Points on an ellipsoid surface, like a scanned model.
    let points: Vec<Vector3<f64>> = (0..100_000)
        .map(|_| {
            let v =
                Vector3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)).normalize();
            Vector3::new(v.x * 0.08, v.y * 0.05, v.z * 0.12)
        })
        .collect();
    let mut g = c.benchmark_group("adds");
    g.sample_size(10);
    g.bench_function("model_index_100k_points", |b| b.iter(|| ModelPoints::new(black_box(points.clone()))));
    let model = ModelPoints::new(points).expect("points");
    let gt = Pose::new(Rotation3::from_euler_angles(0.1, 0.2, 0.3), Vector3::new(0.0, 0.0, 1.0));
    let pred = Pose::new(Rotation3::from_euler_angles(0.12, 0.18, 0.35), Vector3::new(0.005, 0.0, 1.01));
    g.throughput(Throughput::Elements(model.points().len() as u64));
    g.bench_function("adds_100k_points", |b| b.iter(|| model.adds_m(black_box(&gt), black_box(&pred))));
    g.finish();
}

criterion_group!(benches, bench_iou, bench_criteria, bench_aggregate, bench_bootstrap, bench_adds);
criterion_main!(benches);
