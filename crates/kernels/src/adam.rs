//! Adam in one pass over each parameter (the CPU backend's optimiser; the `training` crate
//! picks it for runs on the CPU).
//!
//! burn's Adam updates a parameter with a dozen whole-tensor operations, each reading and
//! writing every value (and allocating its result): on the 45 M-parameter paper network that
//! was a second per step. [`FusedAdam`] does the same arithmetic, in the same order and the
//! same `f32` rounding (bit for bit, a test), in one pass over the values, eight at a time,
//! in place where the buffers are not shared. It keeps burn's [`AdamState`], so optimiser checkpoints of
//! either load in the other.

use burn::optim::{AdamState, AdaptiveMomentumState, LearningRate, ModuleOptimizer, Optimizer};
use burn::prelude::*;
use burn::tensor::DType;
use rayon::prelude::*;
use wide::f32x8;

/// Values per task of the parallel update.
const CHUNK: usize = 1 << 15;

/// Adam (Kingma & Ba 2015) with burn's defaults (betas 0.9 and 0.999) and no weight decay.
#[derive(Clone, Debug)]
pub struct FusedAdam {
    beta_1: f32,
    beta_2: f32,
    epsilon: f32,
}

impl FusedAdam {
    /// Adam with this epsilon.
    pub fn new(epsilon: f32) -> Self {
        FusedAdam {
            beta_1: 0.9,
            beta_2: 0.999,
            epsilon,
        }
    }

    /// As a whole-module optimiser (what `ModuleOptimizer::step` takes).
    pub fn init(self) -> ModuleOptimizer {
        ModuleOptimizer::from(self)
    }

    /// burn's own Adam with the same settings (for values that are not `f32`).
    fn burn(&self) -> burn::optim::Adam {
        burn::optim::AdamConfig::new()
            .with_beta_1(self.beta_1)
            .with_beta_2(self.beta_2)
            .with_epsilon(self.epsilon)
            .build()
    }
}

/// A tensor's values, in place when its buffer is not shared.
fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .try_into_vec::<f32>()
        .expect("checked to be f32")
}

/// The per-step constants of one Adam update, each already rounded to `f32`.
#[derive(Clone, Copy)]
struct Constants {
    b1: f32,
    b2: f32,
    f1: f32,
    f2: f32,
    combined: f32,
    eps: f32,
    lr: f32,
    first: bool,
}

/// Values of one vector lane group of [`Constants::update`].
const LANES: usize = 8;

impl Constants {
    /// One Adam step over these values, eight at a time (the same operations in the same
    /// order as one at a time: multiplies and adds apart, IEEE square root and division, so
    /// the same bits), then the rest one at a time.
    fn update(&self, x: &mut [f32], g: &[f32], m1: &mut [f32], m2: &mut [f32]) {
        let whole = x.len() / LANES * LANES;
        let (xv, xs) = x.split_at_mut(whole);
        let (gv, gs) = g.split_at(whole);
        let (m1v, m1s) = m1.split_at_mut(whole);
        let (m2v, m2s) = m2.split_at_mut(whole);
        let lanes = xv
            .chunks_exact_mut(LANES)
            .zip(gv.chunks_exact(LANES))
            .zip(m1v.chunks_exact_mut(LANES))
            .zip(m2v.chunks_exact_mut(LANES));
        let splat = f32x8::splat;
        for (((x, g), m1), m2) in lanes {
            let load = |v: &[f32]| f32x8::new(v.try_into().unwrap_or([0.0; LANES]));
            let (g, old1, old2) = (load(g), load(m1), load(m2));
            let (new1, new2) = if self.first {
                (g * splat(self.f1), (g * g) * splat(self.f2))
            } else {
                (
                    old1 * splat(self.b1) + g * splat(self.f1),
                    old2 * splat(self.b2) + (g * g) * splat(self.f2),
                )
            };
            let step = (new1 * splat(self.combined)) / (new2.sqrt() + splat(self.eps));
            let new_x = load(x) - step * splat(self.lr);
            m1.copy_from_slice(&new1.to_array());
            m2.copy_from_slice(&new2.to_array());
            x.copy_from_slice(&new_x.to_array());
        }
        for (((x, &g), m1), m2) in xs.iter_mut().zip(gs).zip(m1s).zip(m2s) {
            if self.first {
                *m1 = g * self.f1;
                *m2 = (g * g) * self.f2;
            } else {
                *m1 = *m1 * self.b1 + g * self.f1;
                *m2 = *m2 * self.b2 + (g * g) * self.f2;
            }
            let step = (*m1 * self.combined) / (m2.sqrt() + self.eps);
            *x -= step * self.lr;
        }
    }
}

impl Optimizer for FusedAdam {
    type State<const D: usize> = AdamState<D>;

    fn step<const D: usize>(
        &self,
        lr: LearningRate,
        tensor: Tensor<D>,
        grad: Tensor<D>,
        state: Option<Self::State<D>>,
    ) -> (Tensor<D>, Option<Self::State<D>>) {
        let f32_only = tensor.dtype() == DType::F32
            && grad.dtype() == DType::F32
            && state.as_ref().is_none_or(|s| {
                s.momentum.max_moment_2.is_none()
                    && s.momentum.moment_1.dtype() == DType::F32
                    && s.momentum.moment_2.dtype() == DType::F32
            });
        if !f32_only {
            return self.burn().step(lr, tensor, grad, state);
        }
        let (device, shape) = (tensor.device(), tensor.shape());
        let mut x = values(tensor);
        let g = values(grad);
        let (time, mut m1, mut m2, first) = match state {
            Some(s) => (
                s.momentum.time + 1,
                values(s.momentum.moment_1),
                values(s.momentum.moment_2),
                false,
            ),
            None => (1, vec![0.0; g.len()], vec![0.0; g.len()], true),
        };
        let (b1, b2) = (self.beta_1, self.beta_2);
        let (f1, f2) = (1.0 - b1, 1.0 - b2);
        // burn's order of operations, each rounded to f32 as a tensor operation would be.
        let bias2_sqrt = (1.0 - b2.powi(time as i32)).sqrt();
        let combined = bias2_sqrt / (1.0 - b1.powi(time as i32));
        let eps = self.epsilon * bias2_sqrt;
        let lr = lr as f32;
        let k = Constants {
            b1,
            b2,
            f1,
            f2,
            combined,
            eps,
            lr,
            first,
        };
        let update =
            |x: &mut [f32], g: &[f32], m1: &mut [f32], m2: &mut [f32]| k.update(x, g, m1, m2);
        x.par_chunks_mut(CHUNK)
            .zip(g.par_chunks(CHUNK))
            .zip(m1.par_chunks_mut(CHUNK))
            .zip(m2.par_chunks_mut(CHUNK))
            .for_each(|(((x, g), m1), m2)| update(x, g, m1, m2));
        let tensor_of =
            |v: Vec<f32>| Tensor::<D>::from_data(TensorData::new(v, shape.clone()), &device);
        let state = AdamState::new(AdaptiveMomentumState::new(
            time,
            tensor_of(m1),
            tensor_of(m2),
        ));
        (tensor_of(x), Some(state))
    }

    fn to_device<const D: usize>(mut state: Self::State<D>, device: &Device) -> Self::State<D> {
        state.momentum.moment_1 = state.momentum.moment_1.to_device(device);
        state.momentum.moment_2 = state.momentum.moment_2.to_device(device);
        state
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Five steps of both optimisers on the same values and gradients, bit for bit.
    #[test]
    fn the_fused_step_is_burns_adam_bit_for_bit() {
        let device = Device::flex();
        let n = CHUNK + 1234;
        let value = |k: usize, s: f32| (k as f32 * 0.37 + s).sin() * 3.0;
        let tensor = |s: f32| {
            Tensor::<2>::from_data(
                TensorData::new(
                    (0..n).map(|k| value(k, s)).collect::<Vec<f32>>(),
                    [n / 2, 2],
                ),
                &device,
            )
        };
        let fused = FusedAdam::new(1e-8);
        let burn = fused.burn();
        let (mut a, mut b) = (tensor(0.0), tensor(0.0));
        let (mut sa, mut sb) = (None, None);
        for step in 1..=5 {
            let g = tensor(step as f32);
            (a, sa) = fused.step(1e-3, a, g.clone(), sa);
            (b, sb) = burn.step(1e-3, b, g, sb);
        }
        let bits = |t: Tensor<2>| -> Vec<u32> {
            t.into_data()
                .try_into_vec::<f32>()
                .unwrap()
                .iter()
                .map(|v| v.to_bits())
                .collect()
        };
        assert_eq!(bits(a), bits(b));
        let (sa, sb) = (sa.unwrap().momentum, sb.unwrap().momentum);
        assert_eq!(sa.time, sb.time);
        assert_eq!(bits(sa.moment_2), bits(sb.moment_2));
        assert_eq!(bits(sa.moment_1), bits(sb.moment_1));
    }
}
