//! Convolution as im2col and matrix products, with its own backward pass (CPU backend).
//!
//! burn's `flex` backend computes a convolution's weight gradient as another convolution,
//! with the output gradient as its kernel; for the paper preset's large kernels (10x10 and
//! 20x20 over full-size maps, 5x5 and 10x10 over 128 channels) that im2col gathers one
//! value at a time and was about half of a training step (docs/performance.md). Here every
//! pass is one product per image through the `gemm` crate (burn's own matrix kernels):
//!
//! - forward: `y[b] = W (O x K) * cols[b] (K x P)`, with `cols` the im2col matrix of the
//!   input, `K = C kh kw` in the weight's (channel, row, column) order, `P = Ho Wo`;
//! - weight gradient: `dW = sum_b dy[b] (O x P) * cols[b]^T (P x K)`, with the columns the
//!   forward pass kept when they are small (the compact preset's layers) and built again
//!   from the saved input otherwise (they are `kh kw` times the input: hundreds of MB for
//!   the paper preset's);
//! - input gradient: `dcols[b] = W^T (K x O) * dy[b] (O x P)`, then added back into place
//!   (col2im), only when the input needs it (a first layer's image does not);
//! - bias gradient: `dy` summed over images and positions.
//!
//! A layer with more than 64 output channels writes each image's output straight from its
//! product and reads its output gradient as it is; a narrower one goes through
//! position-major copies, so that its products can be split into row bands.
//! A layer whose sizes say the frequency domain is cheaper (the crate's `spectral` module)
//! takes that path instead, for all three passes.
//!
//! Every sum runs in a fixed order, so the result does not depend on the thread count.
//! [`conv2d`] takes this path on the CPU backend for `f32` convolutions with the same stride
//! along both axes, one group, no dilation and symmetric padding (every layer of the paper
//! preset, and the compact preset's 3x3 stride-2 layers, whose training steps took 1.2-1.35x
//! the images per second of burn's convolution: docs/performance.md), and burn's convolution
//! everywhere else. The tests check stride 2 against burn's. Without autodiff (inference) a
//! strided layer takes burn-flex's own convolution, faster on one image, whatever
//! `DSDNET_CONV` says.

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::autodiff::Autodiff;
use burn::backend::ops::ModuleOps;
use burn::backend::tensor::FloatTensor;
use burn::backend::{backend_extension, Dispatch, DispatchDevice, ExtensionType, Flex};
use burn::nn::conv::Conv2d;
use burn::nn::PaddingConfig2d;
use burn::prelude::*;
use burn::tensor::ops::ConvOptions;
use burn::tensor::DType;
use burn_flex::FlexTensor;
use rayon::prelude::*;

use crate::spectral;
use std::sync::Arc;

/// The three tensors of a convolution.
#[derive(ExtensionType)]
pub struct ConvInputs<B: burn::backend::Backend> {
    /// `(B, C, H, W)`.
    pub x: FloatTensor<B>,
    /// `(O, C, kh, kw)`.
    pub weight: FloatTensor<B>,
    /// `(O)`.
    pub bias: FloatTensor<B>,
}

/// The im2col convolution as a burn backend extension (the CPU backend, with and without
/// autodiff).
#[backend_extension(Flex, Autodiff)]
pub trait GemmConv: burn::backend::Backend {
    /// `conv2d(x, weight, bias)` with this stride and zero padding on every side.
    fn gemm_conv2d(
        #[extension_type] inputs: ConvInputs<Self>,
        stride: usize,
        padding: usize,
    ) -> FloatTensor<Self>;
}

/// `conv.forward(x)`, through the im2col path where it applies (see the module docs).
pub fn conv2d(conv: &Conv2d, x: Tensor<4>) -> Tensor<4> {
    let padding = match conv.padding {
        PaddingConfig2d::Valid => Some(0),
        PaddingConfig2d::Explicit(a, b, c, d) if a == b && b == c && c == d => Some(a),
        _ => None,
    };
    let on_cpu = matches!(x.device().inner().as_dispatch(), DispatchDevice::Flex(_))
        && !burn_convolution_asked();
    let [b, c, h, w] = x.dims();
    // Empty tensors and kernels larger than the padded input stay with burn's convolution.
    let [kh, kw] = conv.kernel_size;
    let fits = |p: usize| b * c * h * w > 0 && h + 2 * p >= kh && w + 2 * p >= kw;
    match (padding, &conv.bias) {
        (Some(padding), Some(bias))
            if on_cpu
                && fits(padding)
                && x.dtype() == DType::F32
                && conv.groups == 1
                && conv.dilation == [1, 1]
                && conv.stride[0] == conv.stride[1] =>
        {
            let inputs = ConvInputs {
                x: x.into_dispatch(),
                weight: conv.weight.val().into_dispatch(),
                bias: bias.val().into_dispatch(),
            };
            Tensor::from_dispatch(<Dispatch as GemmConv>::gemm_conv2d(
                inputs,
                conv.stride[0],
                padding,
            ))
        }
        _ => conv.forward(x),
    }
}

/// Whether `DSDNET_CONV=burn` asks for burn's own convolution everywhere (to compare the
/// paths in one sitting, docs/performance.md). Read once.
pub fn burn_convolution_asked() -> bool {
    conv_asked() == Some("burn")
}

/// Whether `DSDNET_CONV=im2col` asks for the im2col path on every layer it takes (every
/// stride-1 layer, and strided ones in training), the frequency domain on none. Read once.
fn im2col_asked() -> bool {
    conv_asked() == Some("im2col")
}

fn conv_asked() -> Option<&'static str> {
    static ASKED: std::sync::OnceLock<Option<String>> = std::sync::OnceLock::new();
    ASKED
        .get_or_init(|| std::env::var("DSDNET_CONV").ok())
        .as_deref()
}

/// Sizes of one convolution.
#[derive(Clone, Copy, Debug)]
struct Geometry {
    b: usize,
    c: usize,
    h: usize,
    w: usize,
    o: usize,
    kh: usize,
    kw: usize,
    stride: usize,
    pad: usize,
    ho: usize,
    wo: usize,
}

impl Geometry {
    fn new(x: &FlexTensor, weight: &FlexTensor, stride: usize, pad: usize) -> Self {
        let [b, c, h, w] = dims4(x);
        let [o, _, kh, kw] = dims4(weight);
        let out = |n: usize, k: usize| match (n + 2 * pad).checked_sub(k) {
            Some(room) => room / stride.max(1) + 1,
            None => 0,
        };
        Geometry {
            b,
            c,
            h,
            w,
            o,
            kh,
            kw,
            stride: stride.max(1),
            pad,
            ho: out(h, kh),
            wo: out(w, kw),
        }
    }

    /// Rows of the im2col matrix.
    fn k(&self) -> usize {
        self.c * self.kh * self.kw
    }

    /// Output positions per image.
    fn p(&self) -> usize {
        self.ho * self.wo
    }

    /// The frequency domain's sizes, when it takes this layer in `pass`: stride 1 and
    /// cheaper by [`spectral::pays`], unless `DSDNET_CONV=im2col`.
    fn spectral(&self, pass: spectral::Pass) -> Option<spectral::Shape> {
        let s = spectral::Shape {
            b: self.b,
            c: self.c,
            h: self.h,
            w: self.w,
            o: self.o,
            kh: self.kh,
            kw: self.kw,
            pad: self.pad,
        };
        (self.stride == 1 && !im2col_asked() && spectral::pays(&s, pass)).then_some(s)
    }
}

pub(crate) fn dims4(t: &FlexTensor) -> [usize; 4] {
    let s = t.layout().shape();
    [s[0], s[1], s[2], s[3]]
}

/// A tensor's values in row-major order (a copy only if it is not laid out so).
pub(crate) fn values(t: &FlexTensor) -> std::borrow::Cow<'_, [f32]> {
    match t.as_slice::<f32>() {
        Some(v) => std::borrow::Cow::Borrowed(v),
        None => {
            std::borrow::Cow::Owned(t.to_contiguous().as_slice::<f32>().unwrap_or(&[]).to_vec())
        }
    }
}

pub(crate) fn tensor(values: Vec<f32>, shape: [usize; 4]) -> FlexTensor {
    FlexTensor::from_data(TensorData::new(values, shape))
}

/// Values an im2col buffer may hold (32 MiB): a layer whose image needs more takes one image
/// at a time, a small one takes many, so that each pass has enough work for every thread.
const COLUMN_BUDGET: usize = 8 << 20;

thread_local! {
    /// The largest im2col buffer this thread used, kept for the next call: a fresh one of
    /// the paper preset's 10x10 layer (49 MB per image) costs more in page faults than the
    /// product it feeds at batch 1.
    static SCRATCH: std::cell::Cell<Vec<f32>> = const { std::cell::Cell::new(Vec::new()) };
}

/// An im2col buffer of at least `len` values, taken from this thread's [`SCRATCH`] (or
/// freshly allocated when that is smaller or in use by an outer call on the same thread) and
/// given back when dropped. Its values are whatever was there: every user writes each value
/// before reading it.
struct Scratch {
    buffer: Vec<f32>,
    len: usize,
}

impl Scratch {
    fn take(len: usize) -> Self {
        let mut buffer = SCRATCH.with(|s| s.take());
        if buffer.len() < len {
            buffer = vec![0.0f32; len];
        }
        Scratch { buffer, len }
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let mine = std::mem::take(&mut self.buffer);
        SCRATCH.with(|s| {
            let kept = s.take();
            s.set(if kept.len() >= mine.len() { kept } else { mine });
        });
    }
}

impl std::ops::Deref for Scratch {
    type Target = [f32];
    fn deref(&self) -> &[f32] {
        &self.buffer[..self.len]
    }
}

impl std::ops::DerefMut for Scratch {
    fn deref_mut(&mut self) -> &mut [f32] {
        &mut self.buffer[..self.len]
    }
}

/// Images per im2col pass.
fn group_size(g: &Geometry) -> usize {
    (COLUMN_BUDGET / (g.k() * g.p()).max(1)).clamp(1, g.b.max(1))
}

/// Kernel column `j` at stride 1: the output columns whose input column is inside the image
/// are `first..last`, and output column `first` reads input column `start`.
fn stride_one_span(g: &Geometry, j: usize) -> (usize, usize, usize) {
    let first = g.pad.saturating_sub(j).min(g.wo);
    let last = (g.w + g.pad).saturating_sub(j).clamp(first, g.wo);
    (first, last, first + j - g.pad.min(first + j))
}

/// The input row output row `oh` reads through kernel row `i` at stride 1, if not in the
/// padding.
fn stride_one_row(g: &Geometry, oh: usize, i: usize) -> Option<usize> {
    (oh + i).checked_sub(g.pad).filter(|&v| v < g.h)
}

/// A strided layer's input planes with their zero padding written out (`hp x wp` each), and
/// the value of such a plane each output position reads through kernel tap `(0, 0)`; tap
/// `(i, j)` reads `i wp + j` further on. At stride > 1 im2col and col2im go through this
/// table, one pass per tap and image with no bound to test: the output rows there are short
/// (13, 7 and 4 values in the compact preset), and a copy or a test per row took 0.2-0.3 ms
/// per layer and micro-batch, three times the layer's product
/// (`conv::tests::compact_phases`).
struct Padded {
    hp: usize,
    wp: usize,
    at: Vec<usize>,
}

impl Padded {
    fn new(g: &Geometry) -> Self {
        let (hp, wp) = (g.h + 2 * g.pad, g.w + 2 * g.pad);
        let at = (0..g.ho)
            .flat_map(|oh| (0..g.wo).map(move |ow| (oh * wp + ow) * g.stride))
            .collect();
        Padded { hp, wp, at }
    }

    /// Values of one padded plane.
    fn plane(&self) -> usize {
        self.hp * self.wp
    }

    /// Where tap `(i, j)` reads, past what tap `(0, 0)` reads.
    fn shift(&self, i: usize, j: usize) -> usize {
        i * self.wp + j
    }

    /// The planes of `images`, padded (`n C` planes).
    fn pad(&self, g: &Geometry, x: &[f32], images: std::ops::Range<usize>) -> Vec<f32> {
        let plane = g.h * g.w;
        let x = &x[images.start * g.c * plane..images.end * g.c * plane];
        let mut out = vec![0.0f32; images.len() * g.c * self.plane()];
        out.par_chunks_mut(self.plane().max(1))
            .zip(x.par_chunks(plane.max(1)))
            .for_each(|(padded, src)| {
                for (ih, src) in src.chunks(g.w).enumerate() {
                    padded[(ih + g.pad) * self.wp + g.pad..][..g.w].copy_from_slice(src);
                }
            });
        out
    }

    /// The inside of every padded plane of `padded` written to its plane in `planes`.
    fn crop(&self, g: &Geometry, padded: &[f32], planes: &mut [f32]) {
        planes
            .par_chunks_mut((g.h * g.w).max(1))
            .zip(padded.par_chunks(self.plane().max(1)))
            .for_each(|(dst, padded)| {
                for (ih, dst) in dst.chunks_mut(g.w).enumerate() {
                    dst.copy_from_slice(&padded[(ih + g.pad) * self.wp + g.pad..][..g.w]);
                }
            });
    }
}

/// The im2col matrix of images `images` into `cols` (`K x (n P)`, `n` images side by side):
/// row `(c, i, j)` holds the input value each output position reads through kernel tap
/// `(i, j)` of channel `c` (0 in the padding).
fn im2col(g: &Geometry, x: &[f32], images: std::ops::Range<usize>, cols: &mut [f32]) {
    if g.stride > 1 {
        return strided_im2col(g, x, images, cols);
    }
    let (p, n) = (g.p(), images.len());
    cols[..g.k() * n * p]
        .par_chunks_mut(n * p)
        .enumerate()
        .for_each(|(r, row)| {
            let (c, i, j) = (r / (g.kh * g.kw), (r / g.kw) % g.kh, r % g.kw);
            let (first, last, start) = stride_one_span(g, j);
            for (slot, b) in images.clone().enumerate() {
                let plane = &x[(b * g.c + c) * g.h * g.w..][..g.h * g.w];
                for oh in 0..g.ho {
                    let dst = &mut row[slot * p + oh * g.wo..][..g.wo];
                    let Some(ih) = stride_one_row(g, oh, i) else {
                        dst.fill(0.0);
                        continue;
                    };
                    let src = &plane[ih * g.w..][..g.w];
                    dst[..first].fill(0.0);
                    dst[last..].fill(0.0);
                    dst[first..last].copy_from_slice(&src[start..start + last - first]);
                }
            }
        });
}

/// [`im2col`] at stride > 1, through the padded planes.
fn strided_im2col(g: &Geometry, x: &[f32], images: std::ops::Range<usize>, cols: &mut [f32]) {
    let (p, n, table) = (g.p(), images.len(), Padded::new(g));
    let padded = table.pad(g, x, images);
    cols[..g.k() * n * p]
        .par_chunks_mut(n * p)
        .enumerate()
        .for_each(|(r, row)| {
            let (c, i, j) = (r / (g.kh * g.kw), (r / g.kw) % g.kh, r % g.kw);
            for (slot, dst) in row.chunks_mut(p).enumerate() {
                let plane = &padded[(slot * g.c + c) * table.plane()..][..table.plane()];
                let plane = &plane[table.shift(i, j)..];
                assert!(table.at.last().is_none_or(|&last| last < plane.len()));
                for (d, &at) in dst.iter_mut().zip(&table.at) {
                    // SAFETY: `at` grows along the table, whose last entry is in `plane`.
                    *d = unsafe { *plane.get_unchecked(at) };
                }
            }
        });
}

/// The adjoint of [`im2col`]: every value of the column gradient `cols` of `n` images added
/// back to the input value it was read from, into `dx` (those images' `n x C x H x W`
/// values, zero on entry: at stride > 1 the sums replace them). Each input value sums its
/// taps in one fixed order, `(i, j)`.
fn col2im(g: &Geometry, cols: &[f32], n: usize, dx: &mut [f32]) {
    if g.stride > 1 {
        return strided_col2im(g, cols, n, dx);
    }
    dx.par_chunks_mut(g.h * g.w)
        .enumerate()
        .for_each(|(index, plane)| {
            for i in 0..g.kh {
                for j in 0..g.kw {
                    let row = tap_row(g, cols, n, index, [i, j]);
                    let (first, last, start) = stride_one_span(g, j);
                    for oh in 0..g.ho {
                        let Some(ih) = stride_one_row(g, oh, i) else {
                            continue;
                        };
                        let dst = &mut plane[ih * g.w + start..][..last - first];
                        let src = &row[oh * g.wo + first..][..last - first];
                        for (d, &v) in dst.iter_mut().zip(src) {
                            *d += v;
                        }
                    }
                }
            }
        });
}

/// The row of kernel tap `[i, j]` in the column gradient `cols` of `n` images, for plane
/// `index` (image `index / C`, channel `index % C`).
fn tap_row<'a>(
    g: &Geometry,
    cols: &'a [f32],
    n: usize,
    index: usize,
    [i, j]: [usize; 2],
) -> &'a [f32] {
    let (p, slot, c) = (g.p(), index / g.c, index % g.c);
    let r = (c * g.kh + i) * g.kw + j;
    &cols[r * n * p + slot * p..][..p]
}

/// [`col2im`] at stride > 1: the taps added into padded planes, whose insides then replace
/// `dx` (zero on entry, so the sums are the same as added in place).
fn strided_col2im(g: &Geometry, cols: &[f32], n: usize, dx: &mut [f32]) {
    let table = Padded::new(g);
    let mut padded = vec![0.0f32; n * g.c * table.plane()];
    padded
        .par_chunks_mut(table.plane())
        .enumerate()
        .for_each(|(index, plane)| {
            for i in 0..g.kh {
                for j in 0..g.kw {
                    let row = tap_row(g, cols, n, index, [i, j]);
                    let plane = &mut plane[table.shift(i, j)..];
                    assert!(table.at.last().is_none_or(|&last| last < plane.len()));
                    for (&v, &at) in row.iter().zip(&table.at) {
                        // SAFETY: `at` grows along the table, whose last entry is in `plane`.
                        unsafe { *plane.get_unchecked_mut(at) += v };
                    }
                }
            }
        });
    table.crop(g, &padded, dx);
}

/// The image groups of one pass: `0..n`, `n..2n`, ...
fn groups(g: &Geometry) -> impl Iterator<Item = std::ops::Range<usize>> {
    let (b, n) = (g.b, group_size(g));
    (0..b.div_ceil(n)).map(move |i| i * n..((i + 1) * n).min(b))
}

/// A strided matrix view: element `(r, c)` is `data[offset + r * rs + c * cs]`.
#[derive(Clone, Copy)]
struct View<'a> {
    data: &'a [f32],
    offset: usize,
    rs: usize,
    cs: usize,
}

impl<'a> View<'a> {
    /// The transpose (`K x O`) of a weight stored `O x K`.
    fn transposed(w: &'a [f32], k: usize) -> Self {
        View {
            data: w,
            offset: 0,
            rs: 1,
            cs: k,
        }
    }

    /// Whether every element of a `rows x cols` matrix lies inside the slice.
    fn fits(&self, rows: usize, cols: usize) -> bool {
        rows == 0
            || cols == 0
            || self.offset + (rows - 1) * self.rs + (cols - 1) * self.cs < self.data.len()
    }
}

/// `dst[offset..] (m x n, row stride dst_rs, unit column stride) (+)= lhs (m x k) * rhs (k x n)`,
/// adding to what is there when `accumulate`. Panics if a view does not fit its slice (the
/// callers size every buffer from one [`Geometry`]).
#[allow(clippy::too_many_arguments)]
fn matmul(
    m: usize,
    n: usize,
    k: usize,
    dst: &mut [f32],
    dst_offset: usize,
    dst_rs: usize,
    lhs: View<'_>,
    rhs: View<'_>,
    accumulate: bool,
) {
    if m == 0 || n == 0 {
        return;
    }
    assert!(
        dst_offset + (m - 1) * dst_rs + n <= dst.len(),
        "gemm: destination out of bounds"
    );
    assert!(
        lhs.fits(m, k) && rhs.fits(k, n),
        "gemm: operand out of bounds"
    );
    if k == 0 {
        if !accumulate {
            for r in 0..m {
                dst[dst_offset + r * dst_rs..][..n].fill(0.0);
            }
        }
        return;
    }
    let threads = rayon::current_num_threads();
    let bands = if dst_rs >= n {
        row_bands(m, n, threads)
    } else {
        1
    };
    if bands > 1 {
        let dst = &mut dst[dst_offset..];
        return matmul_in_bands(bands, [m, n, k], dst, dst_rs, lhs, rhs, accumulate);
    }
    let parallelism = if threads > 1 {
        gemm::Parallelism::Rayon(threads)
    } else {
        gemm::Parallelism::None
    };
    // SAFETY: the asserts above keep every element the three views address inside its
    // slice; `dst` is borrowed mutably and does not alias `lhs` or `rhs`.
    unsafe {
        gemm_raw(
            m,
            n,
            k,
            dst.as_mut_ptr().add(dst_offset),
            dst_rs,
            lhs,
            rhs,
            accumulate,
            parallelism,
        )
    }
}

/// [`matmul`] as `bands` bands of rows side by side, each band's product on its own: gemm
/// splits a product this narrow poorly between threads (docs/performance.md). A band's
/// values are those of the whole product bit for bit (gemm's depth blocking does not depend
/// on the row count; a test checks it), so the result does not depend on the split. `dst`
/// starts at the first row; the caller has checked every view.
fn matmul_in_bands(
    bands: usize,
    [m, n, k]: [usize; 3],
    dst: &mut [f32],
    dst_rs: usize,
    lhs: View<'_>,
    rhs: View<'_>,
    accumulate: bool,
) {
    let rows = m.div_ceil(bands).next_multiple_of(BAND_ROWS);
    let used = (m - 1) * dst_rs + n;
    dst[..used]
        .par_chunks_mut(rows * dst_rs)
        .enumerate()
        .for_each(|(i, band)| {
            let start = i * rows;
            let take = rows.min(m - start);
            let lhs = View {
                offset: lhs.offset + start * lhs.rs,
                ..lhs
            };
            // SAFETY: `band` holds rows `start..start + take` of the destination, which the
            // caller checked to lie inside it, and `lhs` is moved to the band's first row.
            unsafe {
                gemm_raw(
                    take,
                    n,
                    k,
                    band.as_mut_ptr(),
                    dst_rs,
                    lhs,
                    rhs,
                    accumulate,
                    gemm::Parallelism::None,
                )
            }
        });
}

/// Rows of a band are a multiple of this (gemm's widest row tile of `f32` on AVX-512).
const BAND_ROWS: usize = 48;

/// Widest product (columns) that is split into row bands, one per thread.
const BAND_MAX_COLUMNS: usize = 64;

/// How many row bands [`matmul`] splits an `m x n` product into on `threads` threads: one
/// per thread for a narrow product with at least two bands' worth of rows, else 1 (gemm's
/// own threading).
fn row_bands(m: usize, n: usize, threads: usize) -> usize {
    if threads < 2 || n > BAND_MAX_COLUMNS || m < 2 * 4 * BAND_ROWS {
        1
    } else {
        threads.min(m / (4 * BAND_ROWS))
    }
}

/// `gemm::gemm` on raw parts: `dst (m x n, row stride dst_rs) (+)= lhs * rhs`.
///
/// # Safety
/// Every element of the three `m x k`, `k x n` and `m x n` matrices must lie inside its
/// allocation, and `dst` must not alias `lhs` or `rhs`.
#[allow(clippy::too_many_arguments)]
unsafe fn gemm_raw(
    m: usize,
    n: usize,
    k: usize,
    dst: *mut f32,
    dst_rs: usize,
    lhs: View<'_>,
    rhs: View<'_>,
    accumulate: bool,
    parallelism: gemm::Parallelism,
) {
    // SAFETY: the caller's contract.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst,
            1,
            dst_rs as isize,
            accumulate,
            lhs.data.as_ptr().add(lhs.offset),
            lhs.cs as isize,
            lhs.rs as isize,
            rhs.data.as_ptr().add(rhs.offset),
            rhs.cs as isize,
            rhs.rs as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            parallelism,
        );
    }
}

/// What a training pass keeps for its backward pass, besides the input and the weight.
#[derive(Clone, Debug)]
enum Kept {
    /// The spectra of the input and the weight, when it went through the frequency domain.
    Spectra(Arc<spectral::Spectra>),
    /// The im2col matrix of the whole batch, when [`keeps_columns`].
    Columns(Arc<Vec<f32>>),
}

/// Values of an im2col matrix a training pass keeps for its backward pass rather than
/// building it again (16 MiB).
const KEPT_COLUMNS: usize = 4 << 20;

/// Whether a training pass keeps its im2col matrix: the whole batch in one pass and within
/// [`KEPT_COLUMNS`]: the compact preset's layers (1.5 MB at most per micro-batch of 16),
/// and of the paper preset's, whose matrices are tens to hundreds of MB over a batch, only
/// the last, smallest layer of a pipeline.
fn keeps_columns(g: &Geometry) -> bool {
    g.b * g.p() > 0 && group_size(g) >= g.b && g.k() * g.b * g.p() <= KEPT_COLUMNS
}

/// The convolution's output in `pass`, `(B, O, Ho, Wo)`, and what its backward pass reuses
/// from a training pass that `keep`s it.
fn forward(
    x: &FlexTensor,
    weight: &FlexTensor,
    bias: &FlexTensor,
    [stride, pad]: [usize; 2],
    pass: spectral::Pass,
    keep: bool,
) -> (FlexTensor, Option<Kept>) {
    let g = Geometry::new(x, weight, stride, pad);
    let (x, w, bias) = (values(x), values(weight), values(bias));
    let (mut y, kept) = match (g.spectral(pass), pass) {
        (Some(s), spectral::Pass::Training) => {
            let (y, spectra) = spectral::forward(&s, &x, &w);
            (y, keep.then(|| Kept::Spectra(Arc::new(spectra))))
        }
        (Some(s), spectral::Pass::Inference) => (spectral::infer(&s, &x, &w), None),
        (None, spectral::Pass::Training) if keep && keeps_columns(&g) => {
            let mut cols = vec![0.0f32; g.k() * g.b * g.p()];
            im2col(&g, &x, 0..g.b, &mut cols);
            let mut y = vec![0.0f32; g.b * g.o * g.p()];
            products(&g, &w, &cols, 0..g.b, &mut y);
            (y, Some(Kept::Columns(Arc::new(cols))))
        }
        (None, _) => (direct(&g, &x, &w), None),
    };
    for out in y.chunks_mut(g.o * g.p()) {
        for (row, &bias) in out.chunks_mut(g.p()).zip(bias.iter()) {
            row.iter_mut().for_each(|v| *v += bias);
        }
    }
    (tensor(y, [g.b, g.o, g.ho, g.wo]), kept)
}

/// The output without the bias through im2col and products.
fn direct(g: &Geometry, x: &[f32], w: &[f32]) -> Vec<f32> {
    let (k, p, n) = (g.k(), g.p(), group_size(g));
    let mut cols = Scratch::take(k * n * p);
    let mut y = vec![0.0f32; g.b * g.o * p];
    for images in groups(g) {
        im2col(g, x, images.clone(), &mut cols);
        products(g, w, &cols, images, &mut y);
    }
    y
}

/// The outputs of `images` from their im2col matrix `cols`.
fn products(g: &Geometry, w: &[f32], cols: &[f32], images: std::ops::Range<usize>, y: &mut [f32]) {
    if g.o > BAND_MAX_COLUMNS {
        wide_products(g, w, cols, images, y);
    } else {
        narrow_products(g, w, cols, images, y);
    }
}

/// The outputs of `images` from their im2col matrix `cols`, for more output channels than
/// [`row_bands`] splits: each image's `O x P` block straight from its columns, through
/// gemm's threading.
fn wide_products(
    g: &Geometry,
    w: &[f32],
    cols: &[f32],
    images: std::ops::Range<usize>,
    y: &mut [f32],
) {
    let (k, p) = (g.k(), g.p());
    let width = images.len() * p;
    let w_v = View {
        data: w,
        offset: 0,
        rs: k,
        cs: 1,
    };
    for (slot, b) in images.enumerate() {
        let cols_v = View {
            data: cols,
            offset: slot * p,
            rs: width,
            cs: 1,
        };
        matmul(g.o, p, k, y, b * g.o * p, p, w_v, cols_v, false);
    }
}

/// The outputs of `images` for few output channels: the group's output made position-major
/// (`n P x O`, one product split into row bands, the orientation gemm runs fastest in
/// here, docs/performance.md) and each image's block turned into `O x P`.
fn narrow_products(
    g: &Geometry,
    w: &[f32],
    cols: &[f32],
    images: std::ops::Range<usize>,
    y: &mut [f32],
) {
    let (k, p) = (g.k(), g.p());
    let width = images.len() * p;
    let mut yt = vec![0.0f32; width * g.o];
    let w_t = View::transposed(w, k);
    let cols_t = View {
        data: cols,
        offset: 0,
        rs: 1,
        cs: width,
    };
    matmul(width, g.o, k, &mut yt, 0, g.o, cols_t, w_t, false);
    for (slot, b) in images.enumerate() {
        let out = &mut y[b * g.o * p..][..g.o * p];
        transpose_into(&yt[slot * p * g.o..][..p * g.o], p, g.o, out);
    }
}

/// A row-major `rows x cols` matrix transposed into `out` (`cols x rows`), in tiles that
/// stay in the cache.
fn transpose_into(m: &[f32], rows: usize, cols: usize, out: &mut [f32]) {
    const TILE: usize = 32;
    for r0 in (0..rows).step_by(TILE) {
        for c0 in (0..cols).step_by(TILE) {
            for c in c0..(c0 + TILE).min(cols) {
                let dst = &mut out[c * rows..][r0..(r0 + TILE).min(rows)];
                for (i, v) in dst.iter_mut().enumerate() {
                    *v = m[(r0 + i) * cols + c];
                }
            }
        }
    }
}

/// The gradients of the input (when asked for), the weight and the bias.
struct Grads {
    x: Option<FlexTensor>,
    weight: FlexTensor,
    bias: FlexTensor,
}

fn backward(
    x: &FlexTensor,
    weight: &FlexTensor,
    dy: &FlexTensor,
    stride: usize,
    pad: usize,
    want_x: bool,
    kept: Option<&Kept>,
) -> Grads {
    let g = Geometry::new(x, weight, stride, pad);
    let (x, w, dy) = (values(x), values(weight), values(dy));
    if let Some(s) = g.spectral(spectral::Pass::Training) {
        let spectra = match kept {
            Some(Kept::Spectra(spectra)) => Some(&**spectra),
            _ => None,
        };
        let (dx, dw) = spectral::backward(&s, [&x, &w], &dy, want_x, spectra);
        return Grads {
            x: dx.map(|dx| tensor(dx, [g.b, g.c, g.h, g.w])),
            weight: tensor(dw, [g.o, g.c, g.kh, g.kw]),
            bias: FlexTensor::from_data(TensorData::new(bias_gradient(&g, &dy), [g.o])),
        };
    }
    let columns = match kept {
        Some(Kept::Columns(cols)) => Some(&cols[..]),
        _ => None,
    };
    let (dx, dw) = gradients(&g, [&x, &w], &dy, want_x, columns);
    Grads {
        x: dx.map(|dx| tensor(dx, [g.b, g.c, g.h, g.w])),
        weight: tensor(dw, [g.o, g.c, g.kh, g.kw]),
        bias: FlexTensor::from_data(TensorData::new(bias_gradient(&g, &dy), [g.o])),
    }
}

/// The input gradient (when `want_x`) and the weight gradient (`O x K`). The weight
/// gradient is summed tap-major (`K x O`, gemm's fast orientation) and turned into the
/// weight's layout at the end. How a group's products read the output gradient:
///
/// - more output channels than [`row_bands`] splits: each image's gradient as it is (`O x
///   P`), one product per image (summed `O x K` from it instead, the 1 -> 128 layer with
///   20x20 kernels took 87-119 ms forward and backward at batch 10 against 64-105);
/// - fewer: the group's gradient copied position-major (`n P x O`), one product for the
///   whole group.
///
/// `kept` is the forward pass's im2col matrix of the whole batch, if it kept it.
fn gradients(
    g: &Geometry,
    [x, w]: [&[f32]; 2],
    dy: &[f32],
    want_x: bool,
    kept: Option<&[f32]>,
) -> (Option<Vec<f32>>, Vec<f32>) {
    let (k, p, n) = (g.k(), g.p(), group_size(g));
    // Kept columns are the whole batch's, so the batch is one group.
    let kept = kept.filter(|cols| n >= g.b && cols.len() == k * g.b * p);
    let image = g.c * g.h * g.w;
    let wide = g.o > BAND_MAX_COLUMNS;
    let mut cols = Scratch::take(k * n * p);
    let mut dyt = vec![0.0f32; if wide { 0 } else { n * p * g.o }];
    let mut dwt = vec![0.0f32; k * g.o];
    let mut dx = vec![0.0f32; if want_x { g.b * image } else { 0 }];
    let w_t = View::transposed(w, k);
    for images in groups(g) {
        let built: &[f32] = match kept {
            Some(kept) => kept,
            None => {
                im2col(g, x, images.clone(), &mut cols);
                &cols
            }
        };
        let width = images.len() * p;
        if !wide {
            for (slot, b) in images.clone().enumerate() {
                let block = &mut dyt[slot * p * g.o..][..p * g.o];
                transpose_into(&dy[b * g.o * p..][..g.o * p], g.o, p, block);
            }
        }
        let parts = gradient_parts(g, dy, &dyt, images.clone());
        for (i, part) in parts.iter().enumerate() {
            let cols_v = View {
                data: built,
                offset: part.column,
                rs: width,
                cs: 1,
            };
            let first = images.start == 0 && i == 0;
            matmul(
                k,
                g.o,
                part.columns,
                &mut dwt,
                0,
                g.o,
                cols_v,
                part.dy_t,
                !first,
            );
        }
        if want_x {
            for part in &parts {
                let (at, columns) = (part.column, part.columns);
                matmul(k, columns, g.o, &mut cols, at, width, w_t, part.dy, false);
            }
            let dx = &mut dx[images.start * image..images.end * image];
            col2im(g, &cols, images.len(), dx);
        }
    }
    let mut dw = vec![0.0f32; g.o * k];
    transpose_into(&dwt, k, g.o, &mut dw);
    (want_x.then_some(dx), dw)
}

/// One product of [`gradients`]: the group's im2col columns `column..column + columns` and
/// the output gradient over them, as `columns x O` (`dy_t`) and `O x columns` (`dy`).
struct GradientPart<'a> {
    column: usize,
    columns: usize,
    dy_t: View<'a>,
    dy: View<'a>,
}

/// The products of a group: one per image, reading `dy` as it is, for a wide layer; one for
/// the whole group, reading its position-major copy `dyt`, otherwise.
fn gradient_parts<'a>(
    g: &Geometry,
    dy: &'a [f32],
    dyt: &'a [f32],
    images: std::ops::Range<usize>,
) -> Vec<GradientPart<'a>> {
    let p = g.p();
    if g.o > BAND_MAX_COLUMNS {
        let view = |b: usize, rs: usize, cs: usize| View {
            data: dy,
            offset: b * g.o * p,
            rs,
            cs,
        };
        images
            .enumerate()
            .map(|(slot, b)| GradientPart {
                column: slot * p,
                columns: p,
                dy_t: view(b, 1, p),
                dy: view(b, p, 1),
            })
            .collect()
    } else {
        let view = |rs: usize, cs: usize| View {
            data: dyt,
            offset: 0,
            rs,
            cs,
        };
        vec![GradientPart {
            column: 0,
            columns: images.len() * p,
            dy_t: view(g.o, 1),
            dy: view(1, g.o),
        }]
    }
}

/// The bias gradient: the output gradient summed over images and positions.
fn bias_gradient(g: &Geometry, dy: &[f32]) -> Vec<f32> {
    let mut db = vec![0.0f32; g.o];
    for out in dy.chunks(g.o * g.p()) {
        for (o, row) in out.chunks(g.p()).enumerate() {
            db[o] += row.iter().sum::<f32>();
        }
    }
    db
}

/// burn-flex's own convolution: inference of a strided layer, where its direct loop beat the
/// im2col path's threading overhead on a single image (0.19 ms against 0.25-0.37 for the
/// compact DSDNet, `dsdnet bench models --repeats 300`).
fn burn_flex_conv(inputs: ConvInputs<Flex>, stride: usize, padding: usize) -> FlexTensor {
    let options = ConvOptions::new([stride; 2], [padding; 2], [1, 1], 1);
    <Flex as ModuleOps<Flex>>::conv2d(inputs.x, inputs.weight, Some(inputs.bias), options)
}

impl GemmConv for Flex {
    fn gemm_conv2d(inputs: ConvInputs<Self>, stride: usize, padding: usize) -> FloatTensor<Self> {
        if stride != 1 {
            return burn_flex_conv(inputs, stride, padding);
        }
        let how = [stride, padding];
        forward(
            &inputs.x,
            &inputs.weight,
            &inputs.bias,
            how,
            spectral::Pass::Inference,
            false,
        )
        .0
    }
}

/// The backward step of [`GemmConv::gemm_conv2d`] in burn's autodiff graph.
#[derive(Debug)]
struct ConvBackward {
    stride: usize,
    padding: usize,
}

impl Backward<Flex, 3> for ConvBackward {
    /// The input, the weight, and what the forward pass kept.
    type State = (FlexTensor, FlexTensor, Option<Kept>);

    fn backward(self, ops: Ops<Self::State, 3>, grads: &mut Gradients, _: &mut Checkpointer) {
        let [node_x, node_w, node_b] = ops.parents;
        let dy = grads.consume::<Flex>(&ops.node);
        let (x, weight, kept) = ops.state;
        let g = backward(
            &x,
            &weight,
            &dy,
            self.stride,
            self.padding,
            node_x.is_some(),
            kept.as_ref(),
        );
        if let (Some(node), Some(dx)) = (node_x, g.x) {
            grads.register::<Flex>(node.id, dx);
        }
        if let Some(node) = node_w {
            grads.register::<Flex>(node.id, g.weight);
        }
        if let Some(node) = node_b {
            grads.register::<Flex>(node.id, g.bias);
        }
    }
}

impl<C: CheckpointStrategy> GemmConv for Autodiff<Flex, C> {
    fn gemm_conv2d(inputs: ConvInputs<Self>, stride: usize, padding: usize) -> FloatTensor<Self> {
        let step = ConvBackward { stride, padding };
        match step
            .prepare::<C>([inputs.x.node(), inputs.weight.node(), inputs.bias.node()])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => {
                let x = inputs.x.primitive().clone();
                let weight = inputs.weight.primitive().clone();
                let how = [stride, padding];
                let bias = inputs.bias.primitive();
                let (y, kept) = forward(&x, &weight, bias, how, spectral::Pass::Training, true);
                prep.finish((x, weight, kept), y)
            }
            OpsKind::UnTracked(prep) => prep.finish(
                forward(
                    inputs.x.primitive(),
                    inputs.weight.primitive(),
                    inputs.bias.primitive(),
                    [stride, padding],
                    spectral::Pass::Training,
                    false,
                )
                .0,
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::conv::Conv2dConfig;
    use rand::{RngExt, SeedableRng};

    fn random(shape: [usize; 4], seed: u64, device: &Device) -> Tensor<4> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let n = shape.iter().product();
        let v: Vec<f32> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
        Tensor::from_data(TensorData::new(v, shape), device)
    }

    /// The im2col path whatever the stride.
    fn gemm_conv(conv: &Conv2d, x: Tensor<4>, stride: usize, padding: usize) -> Tensor<4> {
        let inputs = ConvInputs {
            x: x.into_dispatch(),
            weight: conv.weight.val().into_dispatch(),
            bias: conv.bias.as_ref().unwrap().val().into_dispatch(),
        };
        Tensor::from_dispatch(<Dispatch as GemmConv>::gemm_conv2d(inputs, stride, padding))
    }

    /// The output and the three gradients, bit for bit the same on 1 and 2 threads, for few
    /// output channels (row bands) and many (`wide_products`).
    #[test]
    fn the_thread_count_does_not_change_a_bit() {
        for o in [32, 72] {
            thread_count_check(o);
        }
    }

    fn thread_count_check(o: usize) {
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let device = Device::flex().autodiff();
                // Large enough for gemm to split the products between threads.
                let mut conv = Conv2dConfig::new([16, o], [5, 5]).init(&device);
                conv.weight = burn::module::Param::from_tensor(random([o, 16, 5, 5], 9, &device));
                let bias: Vec<f32> = (0..o).map(|i| i as f32 / o as f32 - 0.5).collect();
                let bias = Tensor::<1>::from_floats(bias.as_slice(), &device);
                conv.bias = Some(burn::module::Param::from_tensor(bias));
                let x = random([3, 16, 40, 40], 7, &device).require_grad();
                let y = gemm_conv(&conv, x.clone(), 1, 0);
                let up = random(y.dims(), 8, &device);
                let grads = (y.clone() * up).sum().backward();
                let bits = |t: Tensor<4>| {
                    let v = t.into_data().try_to_vec::<f32>().unwrap();
                    v.iter().map(|f| f.to_bits()).collect::<Vec<u32>>()
                };
                let dx = Tensor::<4>::from_inner(x.grad(&grads).unwrap());
                let dw = Tensor::<4>::from_inner(conv.weight.val().grad(&grads).unwrap());
                [bits(y), bits(dx), bits(dw)]
            })
        };
        assert_eq!(run(1), run(2));
    }

    /// A product split into row bands, one per thread, equals the whole product of one
    /// thread bit for bit: with a depth past gemm's blocking, both layouts of the left
    /// matrix, accumulating or not, and a band count that does not divide the rows.
    #[test]
    fn row_bands_equal_the_whole_product() {
        let (m, n, k) = (1000, 64, 3000);
        let values = |len: usize, seed: u32| -> Vec<f32> {
            (0..len as u32)
                .map(|i| ((i.wrapping_mul(2654435761) ^ seed) % 2001) as f32 / 1000.0 - 1.0)
                .collect()
        };
        let (a, b, start) = (values(m * k, 1), values(k * n, 2), values(m * n, 3));
        let product = |threads: usize, transposed: bool, accumulate: bool| {
            assert_eq!(row_bands(m, n, threads) > 1, threads > 1);
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let lhs = if transposed {
                View {
                    data: &a,
                    offset: 0,
                    rs: 1,
                    cs: m,
                }
            } else {
                View {
                    data: &a,
                    offset: 0,
                    rs: k,
                    cs: 1,
                }
            };
            let rhs = View {
                data: &b,
                offset: 0,
                rs: n,
                cs: 1,
            };
            let mut dst = start.clone();
            pool.install(|| matmul(m, n, k, &mut dst, 0, n, lhs, rhs, accumulate));
            dst.iter().map(|v| v.to_bits()).collect::<Vec<u32>>()
        };
        for transposed in [false, true] {
            for accumulate in [false, true] {
                let whole = product(1, transposed, accumulate);
                assert_eq!(product(2, transposed, accumulate), whole);
                assert_eq!(product(3, transposed, accumulate), whole);
            }
        }
    }

    /// The input value output `(oh, ow)` reads through tap `(i, j)` of channel `c` of image
    /// `b`, one index at a time (0 in the padding).
    fn read(g: &Geometry, b: usize, c: usize, [i, j, oh, ow]: [usize; 4]) -> Option<usize> {
        let ih = (oh * g.stride + i)
            .checked_sub(g.pad)
            .filter(|&v| v < g.h)?;
        let iw = (ow * g.stride + j)
            .checked_sub(g.pad)
            .filter(|&v| v < g.w)?;
        Some(((b * g.c + c) * g.h + ih) * g.w + iw)
    }

    /// im2col and col2im through the split planes equal the gather and scatter of one value
    /// at a time bit for bit (col2im adds each value's taps in the same order), at strides 1
    /// to 3, with and without padding, odd and even sizes, for a group of images inside the
    /// batch.
    #[test]
    fn split_planes_equal_one_value_at_a_time() {
        let cases = [
            // c, h, w, kernel, stride, pad
            (3, 11, 9, [3, 3], 2, 1),
            (2, 25, 25, [3, 3], 2, 1),
            (2, 10, 7, [4, 2], 2, 0),
            (1, 13, 12, [5, 3], 3, 2),
            (2, 8, 9, [3, 3], 1, 1),
            (1, 5, 6, [2, 2], 2, 1),
            // Stride past the kernel, padding past the kernel, planes smaller than it.
            (1, 3, 3, [2, 2], 3, 2),
            (2, 2, 5, [3, 3], 2, 2),
        ];
        for &(c, h, w, [kh, kw], stride, pad) in &cases {
            let (b, o) = (4, 3);
            let x: Vec<f32> = (0..b * c * h * w).map(|i| i as f32 * 0.5 - 7.0).collect();
            let xt = tensor(x.clone(), [b, c, h, w]);
            let g = Geometry::new(
                &xt,
                &tensor(vec![0.0; o * c * kh * kw], [o, c, kh, kw]),
                stride,
                pad,
            );
            let (k, p, images) = (g.k(), g.p(), 1..3);
            let n = images.len();
            let mut cols = vec![f32::NAN; k * n * p];
            im2col(&g, &x, images.clone(), &mut cols);
            let mut want = vec![0.0f32; k * n * p];
            let mut dx_want = vec![0.0f32; n * c * h * w];
            let dcols: Vec<f32> = (0..k * n * p)
                .map(|v| ((v * 37) % 101) as f32 / 7.0 - 5.0)
                .collect();
            for (slot, b) in images.clone().enumerate() {
                for ch in 0..c {
                    for i in 0..kh {
                        for j in 0..kw {
                            let r = (ch * kh + i) * kw + j;
                            for oh in 0..g.ho {
                                for ow in 0..g.wo {
                                    let at = r * n * p + slot * p + oh * g.wo + ow;
                                    if let Some(v) = read(&g, b, ch, [i, j, oh, ow]) {
                                        want[at] = x[v];
                                        dx_want[v - images.start * c * h * w] += dcols[at];
                                    }
                                }
                            }
                        }
                    }
                }
            }
            let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<u32>>();
            let case = format!("{c}x{h}x{w}, {kh}x{kw} /{stride} pad {pad}");
            assert_eq!(bits(&cols), bits(&want), "im2col {case}");
            let mut dx = vec![0.0f32; n * c * h * w];
            col2im(&g, &dcols, n, &mut dx);
            assert_eq!(bits(&dx), bits(&dx_want), "col2im {case}");
        }
    }

    fn close(a: Tensor<4>, b: Tensor<4>, what: &str) {
        let a = a.into_data().try_to_vec::<f32>().unwrap();
        let b = b.into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(a.len(), b.len(), "{what}");
        let scale = b.iter().fold(1e-3f32, |m, v| m.max(v.abs()));
        for (i, (x, y)) in a.iter().zip(&b).enumerate() {
            assert!(
                (x - y).abs() <= 1e-4 * scale,
                "{what}[{i}]: {x} vs burn's {y}"
            );
        }
    }

    /// Forward values and all three gradients equal burn's convolution's, for the shapes
    /// the presets use (strided and padded, large kernels, one input channel).
    #[test]
    fn equals_burns_convolution_and_its_gradients() {
        let device = Device::flex().autodiff();
        let cases = [
            // c, o, h, w, kernel, stride, padding
            (3, 5, 11, 9, [3, 3], 2, 1),
            (1, 4, 20, 20, [5, 5], 1, 0),
            (4, 3, 12, 10, [3, 2], 1, 2),
            (2, 6, 9, 9, [9, 3], 1, 0),
            // Columns over the budget: one image per pass; and the frequency domain
            // (`spectral::pays`), with the spectra kept for the backward pass.
            (64, 2, 49, 49, [10, 10], 1, 0),
            // More output channels than the row bands take (`wide_products`).
            (2, 72, 10, 10, [3, 3], 1, 1),
            (1, 80, 30, 30, [9, 9], 1, 0),
        ];
        for (n, &(c, o, h, w, kernel, stride, pad)) in cases.iter().enumerate() {
            let conv = Conv2dConfig::new([c, o], kernel)
                .with_stride([stride, stride])
                .with_padding(PaddingConfig2d::Explicit(pad, pad, pad, pad))
                .init(&device);
            let x = random([2, c, h, w], n as u64, &device).require_grad();
            let up = random(conv.forward(x.clone()).dims(), 100 + n as u64, &device);
            let ours = gemm_conv(&conv, x.clone(), stride, pad);
            let theirs = conv.forward(x.clone());
            close(ours.clone(), theirs.clone(), "forward");
            let g1 = (ours * up.clone()).sum().backward();
            let g2 = (theirs * up).sum().backward();
            let grad = |t: &Tensor<4>, g| Tensor::<4>::from_inner(t.grad(g).unwrap());
            close(grad(&x, &g1), grad(&x, &g2), "input gradient");
            let wv = conv.weight.val();
            close(grad(&wv, &g1), grad(&wv, &g2), "weight gradient");
            let bv = conv.bias.as_ref().unwrap().val();
            let b1 = bv
                .grad(&g1)
                .unwrap()
                .into_data()
                .try_to_vec::<f32>()
                .unwrap();
            let b2 = bv
                .grad(&g2)
                .unwrap()
                .into_data()
                .try_to_vec::<f32>()
                .unwrap();
            for (x, y) in b1.iter().zip(&b2) {
                assert!((x - y).abs() <= 1e-3 * y.abs().max(1.0), "bias gradient");
            }
        }
    }

    /// Forward + backward times of the paper preset's convolutions, ours against burn's:
    /// `cargo test --release -p kernels --lib conv::tests::timings -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn timings() {
        // As `dsdnet train` and `dsdnet bench models` run the paper preset.
        limits::keep_all_freed_memory();
        let device = Device::flex().autodiff();
        // c, o, h, w, kernel, input needs a gradient
        let cases = [
            (1, 128, 100, 100, [10, 10], false),
            (128, 64, 45, 45, [5, 5], true),
            (1, 128, 100, 100, [20, 20], false),
            (128, 64, 40, 40, [10, 10], true),
            (64, 64, 15, 15, [5, 5], true),
            (1, 32, 100, 100, [90, 20], false),
            (32, 64, 25, 25, [3, 3], true),
        ];
        for (c, o, h, w, kernel, grad_x) in cases {
            let conv = Conv2dConfig::new([c, o], kernel).init(&device);
            let mut x = random([10, c, h, w], 1, &device);
            if grad_x {
                x = x.require_grad();
            }
            let time = |ours: bool| {
                let t = std::time::Instant::now();
                for _ in 0..3 {
                    let y = if ours {
                        conv2d(&conv, x.clone())
                    } else {
                        conv.forward(x.clone())
                    };
                    let _ = y.sum().backward();
                }
                t.elapsed().as_secs_f64() / 3.0 * 1e3
            };
            let (a, b) = (time(true), time(false));
            let forward_only = |ours: bool, n: usize| {
                let x1 = random([n, c, h, w], 2, &Device::flex());
                let conv1 = Conv2dConfig::new([c, o], kernel).init(&Device::flex());
                let t = std::time::Instant::now();
                for _ in 0..5 {
                    let y = if ours {
                        conv2d(&conv1, x1.clone())
                    } else {
                        conv1.forward(x1.clone())
                    };
                    let _ = y.into_data();
                }
                t.elapsed().as_secs_f64() / 5.0 * 1e3
            };
            println!(
                "{c}->{o} forward only, batch 1: ours {:.1} ms, burn {:.1} ms; batch 10: ours {:.1} ms, burn {:.1} ms",
                forward_only(true, 1),
                forward_only(false, 1),
                forward_only(true, 10),
                forward_only(false, 10)
            );
            println!(
                "{c}->{o} {h}x{w} k{kernel:?}: ours {a:.1} ms, burn {b:.1} ms ({:.2}x)",
                b / a
            );
        }
    }

    /// Where the time of one layer of the paper preset goes, per image, in the orientations
    /// `forward` and `backward` use: `LAYER=first` (1 -> 128 channels, 10x10 over 100x100),
    /// `LAYER=second` (128 -> 64, 5x5 over 45x45) or the default (128 -> 64, 10x10 over
    /// 40x40), `cargo test --release --workspace --lib -- conv::tests::phases --ignored
    /// --nocapture`.
    #[test]
    #[ignore]
    fn phases() {
        let layer = std::env::var("LAYER").unwrap_or_default();
        let (c, o, h, w, kk) = match layer.as_str() {
            "first" => (1usize, 128usize, 100usize, 100usize, 10usize),
            "second" => (128, 64, 45, 45, 5),
            _ => (128, 64, 40, 40, 10),
        };
        let x = FlexTensor::from_data(TensorData::new(vec![0.5f32; c * h * w], [1, c, h, w]));
        let weight = vec![0.1f32; o * c * kk * kk];
        let wt = FlexTensor::from_data(TensorData::new(weight, [o, c, kk, kk]));
        let g = Geometry::new(&x, &wt, 1, 0);
        let (k, p) = (g.k(), g.p());
        let (xv, wv) = (values(&x), values(&wt));
        let mut cols = vec![0.0f32; k * p];
        let mut yt = vec![0.0f32; p * o];
        let mut dwt = vec![0.0f32; k * o];
        let mut dx = vec![0.0f32; c * h * w];
        let time = |f: &mut dyn FnMut()| {
            let start = std::time::Instant::now();
            for _ in 0..5 {
                f();
            }
            start.elapsed().as_secs_f64() / 5.0 * 1e3
        };
        let w_t = View {
            data: &wv,
            offset: 0,
            rs: 1,
            cs: k,
        };
        let im2col_ms = time(&mut || im2col(&g, &xv, 0..1, &mut cols));
        let cols_t = View {
            data: &cols,
            offset: 0,
            rs: 1,
            cs: p,
        };
        let forward_ms = time(&mut || matmul(p, o, k, &mut yt, 0, o, cols_t, w_t, false));
        // The same product as one gemm call through gemm's own threading (what `matmul` did
        // before the row bands).
        let threads = rayon::current_num_threads();
        let whole_ms = time(&mut || {
            // SAFETY: the views and `yt` are sized from the geometry above.
            unsafe {
                gemm_raw(
                    p,
                    o,
                    k,
                    yt.as_mut_ptr(),
                    o,
                    cols_t,
                    w_t,
                    false,
                    gemm::Parallelism::Rayon(threads),
                )
            }
        });
        let weight_ms = time(&mut || {
            let cols_v = View {
                data: &cols,
                offset: 0,
                rs: p,
                cs: 1,
            };
            let dyt = View {
                data: &yt,
                offset: 0,
                rs: o,
                cs: 1,
            };
            matmul(k, o, p, &mut dwt, 0, o, cols_v, dyt, true)
        });
        let column_ms = time(&mut || {
            let dy = View {
                data: &yt,
                offset: 0,
                rs: 1,
                cs: o,
            };
            matmul(k, p, o, &mut cols, 0, p, w_t, dy, false)
        });
        let col2im_ms = time(&mut || col2im(&g, &cols, 1, &mut dx));
        println!(
            "{c} -> {o}, {kk}x{kk} over {h}x{w}, per image: im2col {im2col_ms:.2} ms, \
             forward product {forward_ms:.2} (as one gemm call on {threads} threads \
             {whole_ms:.2}), weight gradient {weight_ms:.2}, \
             column gradient {column_ms:.2}, col2im {col2im_ms:.2}"
        );
    }

    /// im2col, col2im and the forward product of the compact preset's three strided layers
    /// on one micro-batch, per call: `B=16 RAYON_NUM_THREADS=1 cargo test --release -p models
    /// --lib conv::tests::compact_phases -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn compact_phases() {
        // From inside the pool, as a training step's micro-batches run (a call from outside
        // hands every parallel loop to the pool's threads and waits).
        rayon::ThreadPoolBuilder::new()
            .build()
            .unwrap()
            .install(compact_phases_in_pool);
    }

    fn compact_phases_in_pool() {
        let b: usize = std::env::var("B")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(16);
        for (c, o, hw) in [(16usize, 32usize, 25usize), (32, 64, 13), (64, 64, 7)] {
            let x = tensor(vec![0.5f32; b * c * hw * hw], [b, c, hw, hw]);
            let wt = tensor(vec![0.1f32; o * c * 9], [o, c, 3, 3]);
            let g = Geometry::new(&x, &wt, 2, 1);
            let (xv, wv) = (values(&x), values(&wt));
            let mut cols = vec![0.0f32; g.k() * b * g.p()];
            let mut dx = vec![0.0f32; b * c * hw * hw];
            let reps = 300;
            let time = |f: &mut dyn FnMut()| {
                let start = std::time::Instant::now();
                for _ in 0..reps {
                    f();
                }
                start.elapsed().as_secs_f64() / reps as f64 * 1e3
            };
            let im2col_ms = time(&mut || im2col(&g, &xv, 0..b, &mut cols));
            let col2im_ms = time(&mut || {
                dx.fill(0.0);
                col2im(&g, &cols, b, &mut dx)
            });
            let direct_ms = time(&mut || {
                std::hint::black_box(direct(&g, &xv, &wv));
            });
            println!(
                "{c} -> {o} over {hw}x{hw}, {b} images: im2col {im2col_ms:.3} ms, col2im \
                 {col2im_ms:.3}, im2col and product {direct_ms:.3}"
            );
        }
    }
}
