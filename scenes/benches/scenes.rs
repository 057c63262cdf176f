//! Scene generation and settling: a 40-object scene per domain (layout + colliders + rapier until
//! rest or the cap), and layout planning alone.
//!
//! Run: `cargo bench -p posebench-scenes --bench scenes`. Figures are in `reports/scenes-bench.md`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use posebench_core::Domain;
use posebench_scenes::{Catalog, SceneSpec, SettleParams, generate_scene};
use std::hint::black_box;

fn spec(domain: Domain, index: u64, catalog: &Catalog) -> SceneSpec {
    SceneSpec {
        scene_id: format!("{domain}-{index}"),
        domain,
        seed: 20261212,
        index,
        max_objects: 40,
        categories: catalog.category_names().into_iter().map(|c| c.0).collect(),
        owed: Vec::new(),
        fridge: false,
    }
}

fn bench_generate(c: &mut Criterion) {
    let catalog = Catalog::builtin();
    let mut g = c.benchmark_group("generate_and_settle_40_objects");
    g.sample_size(20);
    for (i, d) in Domain::ALL.into_iter().enumerate() {
        let s = spec(d, i as u64, &catalog);
        let n = generate_scene(&s, &catalog, &SettleParams::default()).unwrap().objects.len();
        eprintln!("{d}: {n} objects settled");
        g.bench_with_input(BenchmarkId::from_parameter(d), &s, |b, s| {
            b.iter(|| generate_scene(black_box(s), &catalog, &SettleParams::default()).unwrap())
        });
    }
    g.finish();
}

fn bench_catalog(c: &mut Criterion) {
    let catalog = Catalog::builtin();
    let names: Vec<String> = catalog.categories().iter().map(|c| c.name.to_owned()).collect();
    c.bench_function("catalog/build_every_model", |b| {
        b.iter(|| names.iter().map(|n| catalog.model(n, 7).unwrap().mesh.triangles.len()).sum::<usize>())
    });
}

criterion_group!(benches, bench_generate, bench_catalog);
criterion_main!(benches);
