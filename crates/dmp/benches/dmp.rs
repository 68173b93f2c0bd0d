//! Roll-out and fit throughput, in DoF-steps per second.
//!
//!     cargo bench -p dmp --bench dmp
//!
//! Shapes are those of DSDNet's cutting task: 2 DoF, 20 basis functions, dt 0.015 (66 steps);
//! one motion is 15 segments, a mini-batch is 1000 such DMPs.
#![allow(missing_docs)] // criterion_group! and criterion_main! define undocumented functions

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use dmp::{fit, BatchTrajectory, Dmp, DmpBatch, DmpConfig, Fitter, Integrator};

const DOFS: usize = 2;
const N_BFS: usize = 20;
const DT: f64 = 0.015;

fn config() -> DmpConfig {
    DmpConfig::new(DOFS, N_BFS, 7.0, DT).unwrap()
}

/// A deterministic batch; `distinct_tau` gives every DMP its own τ, the worst case for the
/// shared activation tables.
fn batch(size: usize, distinct_tau: bool) -> DmpBatch {
    let c = config();
    let value = |i: usize| ((i * 7919) % 1000) as f64 / 1000.0;
    let y0 = (0..size * DOFS).map(value).collect();
    let goal = (0..size * DOFS).map(|i| value(i + 13) + 0.5).collect();
    let w = (0..size * DOFS * N_BFS)
        .map(|i| 40.0 * value(i) - 20.0)
        .collect();
    let tau = (0..size)
        .map(|i| {
            if distinct_tau {
                1.0 + 0.05 * value(i + 1)
            } else {
                1.0
            }
        })
        .collect();
    DmpBatch::new(c, y0, goal, w, tau).unwrap()
}

fn dof_steps(b: &DmpBatch) -> u64 {
    let c = &b.config;
    b.tau
        .iter()
        .map(|&t| (c.steps_for_tau(t).unwrap() * c.n_dofs) as u64)
        .sum()
}

fn rollout(cr: &mut Criterion) {
    let mut group = cr.benchmark_group("rollout");
    for (name, size, distinct) in [
        ("single", 1, false),
        ("segments15", 15, false),
        ("batch1000", 1000, false),
        ("batch1000_distinct_tau", 1000, true),
    ] {
        let b = batch(size, distinct);
        let mut integ = Integrator::new(&b.config).unwrap();
        let mut out = BatchTrajectory::default();
        group.throughput(Throughput::Elements(dof_steps(&b)));
        group.bench_function(BenchmarkId::from_parameter(name), |bench| {
            bench.iter(|| integ.rollout_batch(&b, &mut out).unwrap())
        });
    }
    group.finish();
}

fn fitting(cr: &mut Criterion) {
    let c = config();
    // The cutting task's up-cut polyline, and a 15-segment motion fitted segment by segment.
    let segment = [0.1, 0.0, 0.1, 1.0, 0.3, 1.0];
    let mut group = cr.benchmark_group("fit");
    group.throughput(Throughput::Elements((c.timesteps() * DOFS) as u64));
    group.bench_function("single", |bench| bench.iter(|| fit(&c, &segment).unwrap()));
    group.throughput(Throughput::Elements((15 * c.timesteps() * DOFS) as u64));
    group.bench_function("segments15", |bench| {
        bench.iter(|| {
            (0..15)
                .map(|i| {
                    let s: Vec<f64> = segment.iter().map(|v| v + i as f64 * 0.2).collect();
                    fit(&c, &s).unwrap()
                })
                .collect::<Vec<Dmp>>()
        })
    });
    // A dataset's CIMEDNet(+) label: one 1000-basis DMP over 1000 steps for a whole cutting
    // motion, with the configuration's tables built once (`Fitter`), as `dsdnet generate` does.
    let plus = DmpConfig::new(DOFS, 1000, 200.0, 0.001).unwrap();
    let fitter = Fitter::new(&plus).unwrap();
    let motion: Vec<f64> = (0..5)
        .flat_map(|i| {
            let x = 0.1 + 0.2 * i as f64;
            [x, 1.0, x, 0.0, x, 0.0, x, 1.0, x + 0.2, 1.0]
        })
        .collect();
    group.throughput(Throughput::Elements((plus.timesteps() * DOFS) as u64));
    group.bench_function("cimednet_plus_cached", |bench| {
        bench.iter(|| fitter.fit(&motion).unwrap())
    });
    group.finish();
}

criterion_group!(benches, rollout, fitting);
criterion_main!(benches);
