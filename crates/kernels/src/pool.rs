//! 2x2 max pooling and a ReLU in one pass, with its own backward pass (CPU backend).
//!
//! The paper preset follows every convolution with `relu(max_pool_2x2(y))`. burn's `flex`
//! backend pools through its general 3-D pooling, one window at a time with its bounds
//! worked out per output and an `i64` index kept per output, then the ReLU reads and writes
//! the map again: about a sixth of a batch-1 pass of the paper network
//! (docs/performance.md). Here one pass over the map gives the output and, for the backward
//! pass, one byte per output saying which of its four inputs carries the gradient (none
//! where the ReLU cut it).
//!
//! The values and the gradients are burn's bit for bit: the maximum is the first largest
//! value of the window in row-major order (a NaN wins), the ReLU gives `+0` where that is at
//! most zero, and its gradient passes only where the output is above zero (a unit test
//! compares both with burn's pooling and ReLU, ties and negative maps included).

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::autodiff::Autodiff;
use burn::backend::tensor::FloatTensor;
use burn::backend::{backend_extension, Dispatch, DispatchDevice, ExtensionType, Flex};
use burn::prelude::*;
use burn::tensor::DType;
use burn_flex::FlexTensor;
use rayon::prelude::*;

use crate::conv::{dims4, tensor, values};

/// The map to pool.
#[derive(ExtensionType)]
pub struct PoolInput<B: burn::backend::Backend> {
    /// `(B, C, H, W)`.
    pub x: FloatTensor<B>,
}

/// The fused pooling as a burn backend extension (the CPU backend, with and without
/// autodiff).
#[backend_extension(Flex, Autodiff)]
pub trait PoolRelu: burn::backend::Backend {
    /// `relu(max_pool2d(x, 2x2, stride 2))`, `(B, C, H / 2, W / 2)`.
    fn pool_relu(#[extension_type] input: PoolInput<Self>) -> FloatTensor<Self>;
}

/// `relu(max_pool2d(x))` with a 2x2 window and stride 2 (no padding, odd last rows and
/// columns dropped), in one pass on the CPU backend and through burn's pooling and ReLU
/// elsewhere.
///
/// ```
/// use burn::prelude::*;
/// let device = Device::flex();
/// let x = Tensor::<4>::from_floats([[[[1.0, -2.0, -1.0, -3.0], [0.5, 3.0, -4.0, -0.5]]]], &device);
/// let y = kernels::pool::pool_relu(x);
/// assert_eq!(y.into_data().try_to_vec::<f32>().unwrap(), vec![3.0, 0.0]);
/// ```
pub fn pool_relu(x: Tensor<4>) -> Tensor<4> {
    let on_cpu = matches!(x.device().inner().as_dispatch(), DispatchDevice::Flex(_));
    let [_, _, h, w] = x.dims();
    if on_cpu && x.dtype() == DType::F32 && h >= 2 && w >= 2 {
        let input = PoolInput {
            x: x.into_dispatch(),
        };
        Tensor::from_dispatch(<Dispatch as PoolRelu>::pool_relu(input))
    } else {
        let pool = burn::nn::pool::MaxPool2dConfig::new([2, 2])
            .with_strides([2, 2])
            .init();
        burn::tensor::activation::relu(pool.forward(x))
    }
}

/// Which input of a window carries its output's gradient: 0-3 in row-major order.
const NO_GRADIENT: u8 = 4;

/// The pooled map's sizes: `(B, C, H / 2, W / 2)` of `(B, C, H, W)`.
fn pooled([b, c, h, w]: [usize; 4]) -> [usize; 4] {
    [b, c, h / 2, w / 2]
}

/// The output and, when `sources` is asked for, the input each output's gradient goes to.
fn forward(x: &FlexTensor, sources: bool) -> (FlexTensor, Option<Vec<u8>>) {
    let shape = dims4(x);
    let [_, _, h, w] = shape;
    let out = pooled(shape);
    let [_, _, ho, wo] = out;
    let x = values(x);
    let planes = out[0] * out[1];
    let mut y = vec![0.0f32; planes * ho * wo];
    let mut from = vec![0u8; if sources { planes * ho * wo } else { 0 }];
    let plane = |(p, (y, from)): (usize, (&mut [f32], &mut [u8]))| {
        let x = &x[p * h * w..(p + 1) * h * w];
        for i in 0..ho {
            let (top, bottom) = (&x[2 * i * w..][..w], &x[(2 * i + 1) * w..][..w]);
            let row = i * wo..(i + 1) * wo;
            let from = (!from.is_empty()).then(|| &mut from[row.clone()]);
            pool_row([top, bottom], &mut y[row], from);
        }
    };
    if sources {
        y.par_chunks_mut((ho * wo).max(1))
            .zip(from.par_chunks_mut((ho * wo).max(1)))
            .enumerate()
            .for_each(plane);
    } else {
        y.par_chunks_mut((ho * wo).max(1))
            .enumerate()
            .for_each(|(p, y)| plane((p, (y, &mut []))));
    }
    (tensor(y, out), sources.then_some(from))
}

/// One output row from its two input rows.
fn pool_row([top, bottom]: [&[f32]; 2], y: &mut [f32], from: Option<&mut [u8]>) {
    let window = |j: usize| [top[2 * j], top[2 * j + 1], bottom[2 * j], bottom[2 * j + 1]];
    let best = |v: [f32; 4]| {
        let (mut m, mut k) = (v[0], 0u8);
        for (i, &value) in v.iter().enumerate().skip(1) {
            if value > m || value.is_nan() {
                (m, k) = (value, i as u8);
            }
        }
        // The ReLU: `+0` and no gradient where the maximum is at most zero.
        if m <= 0.0 {
            (0.0, NO_GRADIENT)
        } else {
            (m, k)
        }
    };
    match from {
        Some(from) => {
            for (j, (y, from)) in y.iter_mut().zip(from.iter_mut()).enumerate() {
                (*y, *from) = best(window(j));
            }
        }
        None => {
            for (j, y) in y.iter_mut().enumerate() {
                *y = best(window(j)).0;
            }
        }
    }
}

/// The input gradient, `(B, C, H, W)`, of the output gradient `dy` through `from`.
fn backward(shape: [usize; 4], from: &[u8], dy: &FlexTensor) -> FlexTensor {
    let [_, _, h, w] = shape;
    let [_, _, ho, wo] = pooled(shape);
    let dy = values(dy);
    let mut dx = vec![0.0f32; shape.iter().product()];
    dx.par_chunks_mut((h * w).max(1))
        .enumerate()
        .for_each(|(p, dx)| {
            let (dy, from) = (
                &dy[p * ho * wo..][..ho * wo],
                &from[p * ho * wo..][..ho * wo],
            );
            for i in 0..ho {
                for j in 0..wo {
                    let k = from[i * wo + j];
                    if k != NO_GRADIENT {
                        let (r, c) = (2 * i + usize::from(k / 2), 2 * j + usize::from(k % 2));
                        dx[r * w + c] = dy[i * wo + j];
                    }
                }
            }
        });
    tensor(dx, shape)
}

impl PoolRelu for Flex {
    fn pool_relu(input: PoolInput<Self>) -> FloatTensor<Self> {
        forward(&input.x, false).0
    }
}

/// The backward step of [`PoolRelu::pool_relu`] in burn's autodiff graph.
#[derive(Debug)]
struct PoolBackward;

impl Backward<Flex, 1> for PoolBackward {
    /// The input's shape and the source of each output's gradient.
    type State = ([usize; 4], Vec<u8>);

    fn backward(self, ops: Ops<Self::State, 1>, grads: &mut Gradients, _: &mut Checkpointer) {
        let [node] = ops.parents;
        let dy = grads.consume::<Flex>(&ops.node);
        let (shape, from) = ops.state;
        if let Some(node) = node {
            grads.register::<Flex>(node.id, backward(shape, &from, &dy));
        }
    }
}

impl<C: CheckpointStrategy> PoolRelu for Autodiff<Flex, C> {
    fn pool_relu(input: PoolInput<Self>) -> FloatTensor<Self> {
        match PoolBackward
            .prepare::<C>([input.x.node()])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => {
                let x = input.x.primitive();
                let (y, from) = forward(x, true);
                prep.finish((dims4(x), from.unwrap_or_default()), y)
            }
            OpsKind::UnTracked(prep) => prep.finish(forward(input.x.primitive(), false).0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// Values on a coarse grid (many ties), about half of them negative, with odd sizes.
    fn map(shape: [usize; 4], seed: u64, device: &Device) -> Tensor<4> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let n = shape.iter().product();
        let v: Vec<f32> = (0..n)
            .map(|_| rng.random_range(-4i32..5) as f32 * 0.5)
            .collect();
        Tensor::from_data(TensorData::new(v, shape), device)
    }

    fn bits(t: Tensor<4>) -> Vec<u32> {
        let v = t.into_data().try_to_vec::<f32>().unwrap();
        v.iter().map(|f| f.to_bits()).collect()
    }

    /// burn's pooling then ReLU.
    fn burns(x: Tensor<4>) -> Tensor<4> {
        let pool = burn::nn::pool::MaxPool2dConfig::new([2, 2])
            .with_strides([2, 2])
            .init();
        burn::tensor::activation::relu(pool.forward(x))
    }

    #[test]
    fn equals_burns_pooling_and_relu_bit_for_bit() {
        let device = Device::flex().autodiff();
        for (n, shape) in [[2, 3, 9, 7], [1, 2, 2, 2], [3, 1, 10, 12]]
            .into_iter()
            .enumerate()
        {
            let x = map(shape, n as u64, &device).require_grad();
            let ours = pool_relu(x.clone());
            let theirs = burns(x.clone());
            assert_eq!(ours.dims(), theirs.dims());
            assert_eq!(bits(ours.clone()), bits(theirs.clone()), "output {shape:?}");
            let up = map(ours.dims(), 10 + n as u64, &device);
            let ours = (ours * up.clone()).sum().backward();
            let theirs = (theirs * up).sum().backward();
            let dx = |g| Tensor::<4>::from_inner(x.grad(g).unwrap());
            assert_eq!(bits(dx(&ours)), bits(dx(&theirs)), "gradient {shape:?}");
        }
        // Without autodiff too.
        let x = map([2, 4, 11, 8], 7, &Device::flex());
        assert_eq!(bits(pool_relu(x.clone())), bits(burns(x)));
    }

    #[test]
    fn a_nan_wins_its_window() {
        let device = Device::flex();
        let x = Tensor::<4>::from_floats([[[[1.0, f32::NAN], [2.0, -1.0]]]], &device);
        let y = pool_relu(x).into_data().try_to_vec::<f32>().unwrap();
        assert!(y[0].is_nan());
    }
}

#[cfg(test)]
mod timing {
    use super::*;

    /// `cargo test --release -p kernels --lib pool::timing -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn against_burn() {
        limits::keep_all_freed_memory();
        let device = Device::flex().autodiff();
        for shape in [[10, 128, 146, 146], [10, 128, 91, 91]] {
            let x = Tensor::<4>::random(shape, burn::tensor::Distribution::Default, &device)
                .require_grad();
            let burns = |x: Tensor<4>| {
                let pool = burn::nn::pool::MaxPool2dConfig::new([2, 2])
                    .with_strides([2, 2])
                    .init();
                burn::tensor::activation::relu(pool.forward(x))
            };
            for round in 0..3 {
                let time = |f: &dyn Fn(Tensor<4>) -> Tensor<4>| {
                    let t = std::time::Instant::now();
                    let y = f(x.clone());
                    let forward = t.elapsed().as_secs_f64() * 1e3;
                    let _ = y.sum().backward();
                    (forward, t.elapsed().as_secs_f64() * 1e3 - forward)
                };
                let ours = time(&|x| pool_relu(x));
                let theirs = time(&burns);
                println!("{shape:?} round {round}: ours {ours:.1?} ms, burn {theirs:.1?} ms (forward, backward)");
            }
        }
    }
}
