//! The three kernels against burn's own operations on the same tensors: a convolution layer,
//! the fused pooling with ReLU, and tanh, with the largest difference and the time of each.
//!
//! `cargo run --release -p kernels --example kernels`

use std::time::Instant;

use burn::nn::conv::Conv2dConfig;
use burn::nn::PaddingConfig2d;
use burn::prelude::*;
use burn::tensor::activation::relu;
use burn::tensor::Distribution;

fn largest_difference<const D: usize>(a: Tensor<D>, b: Tensor<D>) -> f32 {
    (a - b).abs().max().into_scalar()
}

/// The result of `work` and its shortest time of five, milliseconds.
fn timed<T>(work: impl Fn() -> T) -> (T, f64) {
    let mut best = f64::INFINITY;
    let mut out = None;
    for _ in 0..5 {
        let start = Instant::now();
        out = Some(work());
        best = best.min(start.elapsed().as_secs_f64() * 1e3);
    }
    (out.expect("five runs"), best)
}

fn main() {
    let device = Device::flex();
    let x = Tensor::<4>::random([8, 16, 48, 48], Distribution::Normal(0.0, 1.0), &device);
    let conv = Conv2dConfig::new([16, 32], [5, 5])
        .with_padding(PaddingConfig2d::Explicit(2, 2, 2, 2))
        .init(&device);
    let (ours, t_ours) = timed(|| kernels::conv2d(&conv, x.clone()));
    let (burns, t_burn) = timed(|| conv.forward(x.clone()));
    println!(
        "conv 16->32, 5x5, 8x48x48: kernels {t_ours:.1} ms, burn {t_burn:.1} ms, largest difference {:.2e}",
        largest_difference(ours, burns)
    );
    let (ours, t_ours) = timed(|| kernels::pool_relu(x.clone()));
    let (burns, t_burn) = timed(|| {
        let pool = burn::nn::pool::MaxPool2dConfig::new([2, 2])
            .with_strides([2, 2])
            .init();
        relu(pool.forward(x.clone()))
    });
    println!(
        "pool 2x2 + ReLU: kernels {t_ours:.1} ms, burn {t_burn:.1} ms, largest difference {:.2e}",
        largest_difference(ours, burns)
    );
    let (ours, t_ours) = timed(|| kernels::tanh(x.clone()));
    let (burns, t_burn) = timed(|| x.clone().tanh());
    println!(
        "tanh: kernels {t_ours:.1} ms, burn {t_burn:.1} ms, largest difference {:.2e}",
        largest_difference(ours, burns)
    );
}
