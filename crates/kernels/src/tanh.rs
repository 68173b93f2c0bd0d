//! tanh in one vectorised pass, with its own backward pass (CPU backend).
//!
//! burn's `flex` backend takes tanh one value at a time from the C library (`tanhf`, through
//! `expm1f`), and burn's backward pass computes it again from the kept input, then squares,
//! negates, adds one and multiplies, four more passes over the values. Every hidden layer of
//! both presets and DSDNet's weight decoder end in tanh, and in the compact preset, whose
//! layers are small, that was about a twelfth of a training step (docs/performance.md). Here
//! the forward pass is a branch-free formula the compiler vectorises, and the backward pass
//! is `dy (1 - y^2)` in one pass from the kept output, the formula burn's takes.
//!
//! The formula, for `a = |x|`:
//!
//! - `a < 0.625`: `a + a^3 P(a^2)`, `P` a degree-5 polynomial fitted to tanh's series there;
//! - otherwise: `1 - 2 / (e^(2a) + 1)`, with `e^(2a) = 2^n 2^f` (`n` the nearest integer to
//!   `2a log2 e`, `|f| <= 1/2`, `2^f` a degree-6 polynomial, `2^n` written into the exponent
//!   bits), `a` clamped to 10 (tanh rounds to 1 in `f32` past 9.01);
//!
//! with `x`'s sign, and a NaN passed through. It is within 2 ulp of tanh on 2.2 million
//! values compared with `f64`'s tanh (a unit test; another checks every `f32` in [0, 10]),
//! as the C library's `tanhf` is within 1-2 ulp, so training differs from burn's
//! only in rounding.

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

use crate::conv::values;

/// The tensor to take tanh of.
#[derive(ExtensionType)]
pub struct TanhInput<B: burn::backend::Backend> {
    /// Any shape.
    pub x: FloatTensor<B>,
}

/// The vectorised tanh as a burn backend extension (the CPU backend, with and without
/// autodiff).
#[backend_extension(Flex, Autodiff)]
pub trait FastTanh: burn::backend::Backend {
    /// `tanh(x)`, value by value.
    fn fast_tanh(#[extension_type] input: TanhInput<Self>) -> FloatTensor<Self>;
}

/// `tanh(x)` value by value: in one vectorised pass on the CPU backend (within 2 ulp of the
/// true tanh), through burn's tanh elsewhere.
///
/// ```
/// use burn::prelude::*;
/// let device = Device::flex();
/// let x = Tensor::<2>::from_floats([[0.0, 0.5], [-20.0, 1.0]], &device);
/// let y = kernels::tanh::tanh(x).into_data().try_to_vec::<f32>().unwrap();
/// assert_eq!(y[0], 0.0);
/// assert!((y[1] - 0.5f32.tanh()).abs() < 1e-7);
/// assert_eq!(y[2], -1.0);
/// assert!((y[3] - 1.0f32.tanh()).abs() < 1e-7);
/// ```
pub fn tanh<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    let on_cpu = matches!(x.device().inner().as_dispatch(), DispatchDevice::Flex(_));
    if on_cpu && x.dtype() == DType::F32 {
        let input = TanhInput {
            x: x.into_dispatch(),
        };
        Tensor::from_dispatch(<Dispatch as FastTanh>::fast_tanh(input))
    } else {
        burn::tensor::activation::tanh(x)
    }
}

/// Where the polynomial gives way to the exponential.
const SMALL: f32 = 0.625;

/// `P`'s coefficients, constant term first: `tanh(a) = a + a^3 P(a^2)` for `a < SMALL`
/// (least squares on Chebyshev nodes, weighted for relative error).
const TANH_SERIES: [f32; 6] = [
    -0.333_333_3,
    0.133_332_12,
    -0.053_947_452,
    0.021_703_99,
    -0.008_184_633,
    0.002_148_957_5,
];

/// `2^f` for `|f| <= 1/2`, constant term first (fitted as [`TANH_SERIES`]).
const EXP2: [f32; 7] = [
    1.0,
    std::f32::consts::LN_2,
    0.240_226_46,
    0.055_503_29,
    0.009_618_52,
    0.001_339_986_6,
    0.000_153_375_8,
];

/// Past this `|x|` tanh rounds to 1 in `f32`.
const SATURATED: f32 = 10.0;

/// `tanh(x)` (see the module's documentation), written without branches so that a loop of
/// it vectorises.
#[inline(always)]
pub fn tanh_f32(x: f32) -> f32 {
    let a = x.abs();
    let u = a * a;
    let mut p = TANH_SERIES[5];
    for &c in TANH_SERIES[..5].iter().rev() {
        p = p * u + c;
    }
    let small = a + a * u * p;
    let y = a.min(SATURATED) * (2.0 * std::f32::consts::LOG2_E);
    let n = y.round_ties_even();
    let f = y - n;
    let mut q = EXP2[6];
    for &c in EXP2[..6].iter().rev() {
        q = q * f + c;
    }
    // `n` is in 0..=29 here, so `n + 127` is a normal exponent.
    let scale = f32::from_bits(((n as i32 + 127) as u32) << 23);
    let large = 1.0 - 2.0 / (q * scale + 1.0);
    let t = if a < SMALL { small } else { large };
    if x.is_nan() {
        x
    } else {
        t.copysign(x)
    }
}

/// Values per parallel task: below it a pass runs on one thread.
const CHUNK: usize = 1 << 14;

fn forward(x: &FlexTensor) -> FlexTensor {
    let shape = x.layout().shape().clone();
    let x = values(x);
    let mut y = vec![0.0f32; x.len()];
    y.par_chunks_mut(CHUNK)
        .zip(x.par_chunks(CHUNK))
        .for_each(|(y, x)| {
            for (y, &x) in y.iter_mut().zip(x) {
                *y = tanh_f32(x);
            }
        });
    FlexTensor::from_data(TensorData::new(y, shape))
}

/// The input gradient `dy (1 - y^2)` from the output `y`.
fn backward(y: &FlexTensor, dy: &FlexTensor) -> FlexTensor {
    let shape = y.layout().shape().clone();
    let (y, dy) = (values(y), values(dy));
    let mut dx = vec![0.0f32; y.len()];
    dx.par_chunks_mut(CHUNK)
        .zip(y.par_chunks(CHUNK).zip(dy.par_chunks(CHUNK)))
        .for_each(|(dx, (y, dy))| {
            for ((dx, &y), &dy) in dx.iter_mut().zip(y).zip(dy) {
                *dx = dy * (1.0 - y * y);
            }
        });
    FlexTensor::from_data(TensorData::new(dx, shape))
}

impl FastTanh for Flex {
    fn fast_tanh(input: TanhInput<Self>) -> FloatTensor<Self> {
        forward(&input.x)
    }
}

/// The backward step of [`FastTanh::fast_tanh`] in burn's autodiff graph.
#[derive(Debug)]
struct TanhBackward;

impl Backward<Flex, 1> for TanhBackward {
    /// The output.
    type State = FlexTensor;

    fn backward(self, ops: Ops<Self::State, 1>, grads: &mut Gradients, _: &mut Checkpointer) {
        let [node] = ops.parents;
        let dy = grads.consume::<Flex>(&ops.node);
        if let Some(node) = node {
            grads.register::<Flex>(node.id, backward(&ops.state, &dy));
        }
    }
}

impl<C: CheckpointStrategy> FastTanh for Autodiff<Flex, C> {
    fn fast_tanh(input: TanhInput<Self>) -> FloatTensor<Self> {
        match TanhBackward
            .prepare::<C>([input.x.node()])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => {
                let y = forward(input.x.primitive());
                prep.finish(y.clone(), y)
            }
            OpsKind::UnTracked(prep) => prep.finish(forward(input.x.primitive())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in units in the last place of `f32` from `f64`'s tanh: the smaller spacing
    /// of the two `f32`s around it (below a power of two it halves).
    fn ulps(x: f32) -> f64 {
        let want = (x as f64).tanh();
        let ulp = {
            let w = want.abs() as f32;
            let up = f32::from_bits(w.to_bits() + 1) - w;
            let down = if w > 0.0 {
                w - f32::from_bits(w.to_bits() - 1)
            } else {
                up
            };
            up.min(down) as f64
        };
        ((tanh_f32(x) as f64) - want).abs() / ulp.max(f32::MIN_POSITIVE as f64)
    }

    /// Every `f32` in [0, 10] (tanh is odd, and 1 past it): about 8 s on 2 cores, in the
    /// suite so that the module's "within 2 ulp" claim is checked by CI.
    #[test]
    fn every_float() {
        let (first, last) = (0.0f32.to_bits(), 10.0f32.to_bits());
        let worst = (first..=last)
            .into_par_iter()
            .map(|b| (ulps(f32::from_bits(b)), b))
            .reduce(|| (0.0, 0), |a, b| if b.0 > a.0 { b } else { a });
        assert!(
            worst.0 <= 2.0,
            "{} ulp at {}",
            worst.0,
            f32::from_bits(worst.1)
        );
    }

    #[test]
    fn within_two_ulp_of_tanh() {
        let grid = (-1_000_000..=1_000_000).map(|i| i as f32 * 1.2e-5);
        let tiny = (0..100_000).map(|i| 10f32.powf(-8.0 + i as f32 * 9e-5));
        let mut worst = (0.0f64, 0.0f32);
        for x in grid.chain(tiny).flat_map(|x| [x, -x]) {
            let e = ulps(x);
            if e > worst.0 {
                worst = (e, x);
            }
        }
        assert!(worst.0 <= 2.0, "{} ulp at {}", worst.0, worst.1);
    }

    #[test]
    fn edges() {
        assert_eq!(tanh_f32(0.0).to_bits(), 0.0f32.to_bits());
        assert_eq!(tanh_f32(-0.0).to_bits(), (-0.0f32).to_bits());
        assert_eq!(tanh_f32(f32::INFINITY), 1.0);
        assert_eq!(tanh_f32(f32::NEG_INFINITY), -1.0);
        assert_eq!(tanh_f32(1e30), 1.0);
        assert_eq!(tanh_f32(-12.0), -1.0);
        assert!(tanh_f32(f32::NAN).is_nan());
        assert_eq!(tanh_f32(1e-30), 1e-30);
        // Odd, and at most 1 in size.
        for i in 0..10_000 {
            let x = i as f32 * 1e-3;
            assert_eq!(tanh_f32(-x), -tanh_f32(x));
            assert!(tanh_f32(x).abs() <= 1.0);
        }
    }

    /// The values and the gradient match burn's tanh within a few ulp, with and without
    /// autodiff, on a 3-D tensor with a non-contiguous view as input.
    #[test]
    fn matches_burns_tanh_and_its_gradient() {
        let device = Device::flex().autodiff();
        let n = 2 * 3 * 50;
        let v: Vec<f32> = (0..n).map(|i| (i as f32 - 150.0) * 0.05).collect();
        let x = Tensor::<3>::from_data(TensorData::new(v, [2, 50, 3]), &device)
            .swap_dims(1, 2)
            .require_grad();
        let up = Tensor::<3>::from_data(
            TensorData::new((0..n).map(|i| (i % 7) as f32 - 3.0).collect(), [2, 3, 50]),
            &device,
        );
        let ours = tanh(x.clone());
        let theirs = burn::tensor::activation::tanh(x.clone());
        let flat = |t: Tensor<3>| t.into_data().try_to_vec::<f32>().unwrap();
        let close = |a: Vec<f32>, b: Vec<f32>, what: &str| {
            assert_eq!(a.len(), b.len());
            for (i, (a, b)) in a.iter().zip(&b).enumerate() {
                assert!(
                    (a - b).abs() <= 4e-7 * b.abs().max(1.0),
                    "{what}[{i}]: {a} vs {b}"
                );
            }
        };
        close(flat(ours.clone()), flat(theirs.clone()), "value");
        let g1 = (ours * up.clone()).sum().backward();
        let g2 = (theirs * up).sum().backward();
        let dx = |g| Tensor::<3>::from_inner(x.grad(g).unwrap());
        close(flat(dx(&g1)), flat(dx(&g2)), "gradient");
        let plain = Tensor::<1>::from_floats([0.3, -2.0, 8.0], &Device::flex());
        let y = tanh(plain).into_data().try_to_vec::<f32>().unwrap();
        close(
            y,
            vec![0.3f32.tanh(), (-2.0f32).tanh(), 8.0f32.tanh()],
            "inference",
        );
    }

    /// Forward and backward against burn's on the compact DSDNet's decoder activations (one
    /// micro-batch): `cargo test --release -p kernels --lib tanh::tests::timing -- --ignored
    /// --nocapture`.
    #[test]
    #[ignore]
    fn timing() {
        let device = Device::flex().autodiff();
        let x = Tensor::<2>::random([16 * 15, 64], burn::tensor::Distribution::Default, &device)
            .require_grad();
        for round in 0..3 {
            let time = |f: &dyn Fn(Tensor<2>) -> Tensor<2>| {
                let t = std::time::Instant::now();
                for _ in 0..200 {
                    let _ = f(x.clone()).sum().backward();
                }
                t.elapsed().as_secs_f64() * 1e3 / 200.0
            };
            let ours = time(&|x| tanh(x));
            let theirs = time(&|x| burn::tensor::activation::tanh(x));
            println!(
                "round {round}: ours {ours:.3} ms, burn {theirs:.3} ms (forward, sum, backward)"
            );
        }
    }
}
