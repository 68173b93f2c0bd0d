//! Hand-written CPU kernels for burn's `flex` backend, each with its own backward pass, and
//! the small typed API the networks of the `models` crate call:
//!
//! - [`conv2d`]: a convolution layer's forward pass as im2col and matrix products
//!   ([`conv`]), or in the frequency domain where its sizes say that is cheaper (the paper
//!   preset's large kernels), and burn's own convolution everywhere else;
//! - [`pool_relu`]: `relu(max_pool_2x2(x))` in one pass ([`pool`]);
//! - [`tanh()`]: tanh in one vectorised pass within 2 ulp ([`mod@tanh`]);
//! - [`adam::FusedAdam`]: Adam in one pass over each parameter, bit for bit burn's.
//!
//! Each takes and gives burn tensors on the workspace's dispatch backend, with and without
//! autodiff, and falls back to burn's operation on any other backend (wgpu, tch). Every sum
//! runs in a fixed order, so results do not depend on the thread count. This is the only
//! crate of the workspace with `unsafe` code besides `limits` (one `mallopt` call): the
//! kernels hand raw slices to gemm's products, and each block says why that holds.
//!
//! ```
//! use burn::prelude::*;
//! let x = Tensor::<2>::from_floats([[0.0f32, 0.5], [-2.0, 20.0]], &Default::default());
//! let y = kernels::tanh(x).into_data().to_vec::<f32>().unwrap();
//! assert!((y[1] - 0.5f32.tanh()).abs() < 1e-6 && y[3] == 1.0);
//! ```

pub mod adam;
pub mod conv;
pub mod pool;
mod spectral;
pub mod tanh;

pub use conv::{burn_convolution_asked, conv2d};
pub use pool::pool_relu;
pub use tanh::{tanh, tanh_f32};
