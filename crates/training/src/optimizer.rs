//! The optimiser of a run: Adam, fused into one pass per parameter on the CPU.

use burn::optim::ModuleOptimizer;
use models::Backend;

/// Adam with `epsilon` for a run on `backend`: [`kernels::adam::FusedAdam`] on the CPU,
/// where a tensor's values are at hand; burn's elsewhere (a GPU keeps them on the device).
pub fn adam(backend: Backend, epsilon: f64) -> ModuleOptimizer {
    match backend {
        Backend::Cpu => kernels::adam::FusedAdam::new(epsilon as f32).init(),
        _ => burn::optim::AdamConfig::new()
            .with_epsilon(epsilon as f32)
            .init(),
    }
}
