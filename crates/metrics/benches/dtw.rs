//! Both DTW figures of one evaluated sample, against augurs-dtw on the same work.
//!
//!     cargo bench -p metrics --bench dtw
//!
//! Shapes are those of the cutting evaluation: a 2-DoF label of 3000 steps against a
//! prediction of 600 steps (DSDNet) or 1000 steps (CIMEDNet). `augurs per DoF` computes only
//! the authors' figure; `fused` computes it and the multi-DoF one in the same sweep.
#![allow(missing_docs)] // criterion_group! and criterion_main! define undocumented functions

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};

const DOFS: usize = 2;

fn trajectory(steps: usize, phase: f64) -> Vec<f64> {
    (0..steps * DOFS)
        .map(|i| {
            let t = (i / DOFS) as f64 / steps as f64;
            (6.0 * t + phase + (i % DOFS) as f64).sin()
        })
        .collect()
}

fn column(y: &[f64], k: usize) -> Vec<f64> {
    y.iter().skip(k).step_by(DOFS).copied().collect()
}

fn bench(c: &mut Criterion) {
    let label = trajectory(3000, 0.0);
    let mut group = c.benchmark_group("dtw");
    group.sample_size(10);
    for steps in [600usize, 1000] {
        let pred = trajectory(steps, 0.1);
        group.throughput(Throughput::Elements((3000 * steps) as u64));
        group.bench_with_input(BenchmarkId::new("fused", steps), &pred, |b, pred| {
            let (label, pred) = (
                metrics::Positions::new(&label, DOFS).unwrap(),
                metrics::Positions::new(pred, DOFS).unwrap(),
            );
            b.iter(|| metrics::dtw(label, pred).unwrap())
        });
        let dtw = augurs_dtw::Dtw::euclidean();
        let (la, pa): (Vec<_>, Vec<_>) = (0..DOFS)
            .map(|k| (column(&label, k), column(&pred, k)))
            .unzip();
        group.bench_function(BenchmarkId::new("augurs per DoF", steps), |b| {
            b.iter(|| (0..DOFS).map(|k| dtw.distance(&la[k], &pa[k])).sum::<f64>())
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
