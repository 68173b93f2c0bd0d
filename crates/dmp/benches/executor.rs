//! One [`dmp::Executor`] step, in nanoseconds, for 2, 4 and 7 DoF with 50 basis functions.
//!
//!     cargo bench -p dmp --bench executor
//!
//! `nominal`: stepped at the DMP's own dt with no measured state (the precomputed activation
//! table); `controller`: a 1 kHz controller with a measured state (phase stopping on; the basis
//! is evaluated at every step); `arrive`: the same controller with smooth joining on arrival
//! (the distance to the goal checked at every step).
#![allow(missing_docs)] // criterion_group! and criterion_main! define undocumented functions

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use dmp::{DmpBatch, DmpConfig, Executor, ExecutorConfig};

const N_BFS: usize = 50;
const SEGMENTS: usize = 4;

fn segments(d: usize) -> DmpBatch {
    let c = DmpConfig::new(d, N_BFS, 25.0, 0.01).unwrap();
    let v = |i: usize| ((i * 7919) % 1000) as f64 / 1000.0;
    DmpBatch::new(
        c,
        (0..SEGMENTS * d).map(v).collect(),
        (0..SEGMENTS * d).map(|i| v(i + 5) + 1.0).collect(),
        (0..SEGMENTS * d * N_BFS)
            .map(|i| 20.0 * v(i) - 10.0)
            .collect(),
        vec![1.0; SEGMENTS],
    )
    .unwrap()
}

fn step(cr: &mut Criterion) {
    let mut group = cr.benchmark_group("executor_step");
    for d in [2, 4, 7] {
        let b = segments(d);
        for (name, dt, measure, options) in [
            ("nominal", 0.01, false, ExecutorConfig::smooth(0.75)),
            ("controller", 0.001, true, ExecutorConfig::smooth(0.75)),
            ("arrive", 0.001, true, ExecutorConfig::arrive(0.01)),
        ] {
            let mut ex = Executor::new(&b, SEGMENTS, options).unwrap();
            let mut measured = b.y0[..d].to_vec();
            group.bench_function(BenchmarkId::new(name, format!("{d}dof")), |bench| {
                bench.iter(|| {
                    if ex.is_finished() {
                        ex.restart();
                    }
                    let m = measure.then_some(&measured[..]);
                    let s = ex.step(dt, m).unwrap();
                    let y0 = s.y[0];
                    measured[0] = y0;
                    y0
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, step);
criterion_main!(benches);
