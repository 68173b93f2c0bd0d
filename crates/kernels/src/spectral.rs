//! Convolution in the frequency domain, for the paper preset's large kernels (CPU backend).
//!
//! A stride-1 convolution of a `C`-channel map with `O x C` kernels of `kh x kw` costs
//! `2 C O kh kw Ho Wo` operations per image as a product ([`super::conv`]'s im2col path).
//! In the frequency domain each map and each kernel is transformed once to an `Nh x Nw`
//! grid (`Nh >= H + 2p`, so that no circular sum wraps), and each frequency bin is one small
//! complex product: `O C` multiply-adds per bin and image, whatever the kernel's size. The
//! three passes map to the same bins:
//!
//! - forward, a correlation: `Y = conj(W) X` per bin, `O x C` times `C x B`;
//! - input gradient, a convolution: `dX = W^T dY`, `C x O` times `O x B`;
//! - weight gradient, a correlation summed over images: `dW = conj(dY) X^T`, `O x B` times
//!   `B x C`.
//!
//! The grids are small (40 points a side for the paper's 10x10 layer), so each 2-D
//! transform is two products with a DFT matrix, one along each axis, for all planes at once,
//! through gemm's kernels: they read only the rows a plane has (a 10x10 kernel in a 40x40
//! grid) and compute only the window an inverse needs (a 10x10 weight gradient). A first
//! version through rustfft, one plane at a time, took 2-3x as long for the same spectra.
//!
//! Every product sums in a fixed order and the threads split only whole outputs, so the
//! result does not depend on the thread count. [`pays`] decides per layer from its sizes and
//! the pass: in inference ([`infer`]) the weight's spectra are kept between calls, found
//! again by the weight's values, so one image pays only its own transforms.

use gemm::c32;
use rayon::prelude::*;
use std::sync::Arc;

/// The sizes of one stride-1 convolution, `(B, C, H, W)` by `(O, C, kh, kw)` with zero
/// padding `pad` on every side.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Shape {
    pub b: usize,
    pub c: usize,
    pub h: usize,
    pub w: usize,
    pub o: usize,
    pub kh: usize,
    pub kw: usize,
    pub pad: usize,
}

impl Shape {
    fn ho(&self) -> usize {
        self.h + 2 * self.pad + 1 - self.kh
    }

    fn wo(&self) -> usize {
        self.w + 2 * self.pad + 1 - self.kw
    }

    /// The grid: the padded input's sizes, inside which no circular sum wraps.
    fn grid(&self) -> Grid {
        Grid {
            nh: self.h + 2 * self.pad,
            nw: self.w + 2 * self.pad,
        }
    }
}

/// Where a convolution runs, for [`pays`]: a training step, whose weight changes every
/// step, or inference, whose weight's spectra are kept between calls ([`infer`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Pass {
    Training,
    Inference,
}

/// Whether the frequency domain is cheaper than im2col and a product for this layer: an
/// estimate of each one's forward pass (the backward passes reuse the forward's spectra, so
/// they follow). In inference the weight's spectra are kept ([`infer`]), so their transform
/// is not counted, but only where they fit in [`KEPT_BYTES`]. Depends on the sizes and the
/// pass alone, so a run takes the same path whatever its thread count and whatever was kept
/// before.
pub(crate) fn pays(s: &Shape, pass: Pass) -> bool {
    if s.b == 0 || s.c == 0 || s.o == 0 || s.kh == 0 || s.kw == 0 {
        return false;
    }
    let g = s.grid();
    if g.nh < s.kh || g.nw < s.kw || g.nh > MAX_GRID || g.nw > MAX_GRID {
        return false;
    }
    if pass == Pass::Inference && 2 * kept_bytes(s) > KEPT_BYTES {
        return false;
    }
    let f = |v: usize| v as f64;
    // The product and its im2col matrix (written, then read by the product).
    let positions = f(s.b) * f(s.c) * f(s.kh * s.kw) * f(s.ho() * s.wo());
    let direct = 2.0 * f(s.o) * positions / DIRECT_RATE + 4.0 * positions / MEMORY_RATE;
    let weight = match pass {
        Pass::Training => g.cost(f(s.o) * f(s.c), [s.kh, s.kw]),
        Pass::Inference => 0.0,
    };
    let transforms =
        g.cost(f(s.b) * f(s.c), [s.h, s.w]) + weight + g.cost(f(s.b) * f(s.o), [s.ho(), s.wo()]);
    let operations = 8.0 * f(s.b) * f(s.o) * f(s.c) * f(g.bins()) / rate(2 * s.c);
    let products = match pass {
        Pass::Training => operations,
        // Few images make the per-bin products a pass over the kept weight spectra.
        Pass::Inference => operations.max(8.0 * f(s.o) * f(s.c) * f(g.bins()) / MEMORY_RATE),
    };
    direct > transforms + products
}

/// Grids larger than this a side stay with im2col (the DFT matrices grow with the square).
const MAX_GRID: usize = 64;

/// Operations per second of the im2col path's products and bytes per second of its im2col
/// matrix, on 2 threads of the machine of docs/performance.md: orders of magnitude, for
/// [`pays`].
const DIRECT_RATE: f64 = 340e9;
const MEMORY_RATE: f64 = 19e9;

/// Operations per second of a product of depth `depth` (in real values) through gemm, for
/// the transforms and the per-bin products: a shallow product stores its outputs after few
/// operations each (measured on the paper preset's layers, docs/performance.md).
fn rate(depth: usize) -> f64 {
    100e9 * (depth as f64 / 80.0).min(1.0)
}

/// A transform grid, `Nh x Nw`, of which `Nw / 2 + 1` column frequencies are kept (the
/// others are the complex conjugates of these: every plane is real).
#[derive(Clone, Copy, Debug)]
struct Grid {
    nh: usize,
    nw: usize,
}

/// `e^(sign 2 pi i (a b mod n) / n)` as its real and imaginary parts.
fn twiddle64(a: usize, b: usize, n: usize, sign: f64) -> [f64; 2] {
    let angle = sign * std::f64::consts::TAU * ((a * b) % n.max(1)) as f64 / n.max(1) as f64;
    [angle.cos(), angle.sin()]
}

/// [`twiddle64`] rounded to `f32`.
fn twiddle(a: usize, b: usize, n: usize, sign: f64) -> c32 {
    let [re, im] = twiddle64(a, b, n, sign);
    c32::new(re as f32, im as f32)
}

impl Grid {
    fn half(&self) -> usize {
        self.nw / 2 + 1
    }

    /// Frequency bins of one plane.
    fn bins(&self) -> usize {
        self.nh * self.half()
    }

    /// Estimated seconds of a forward or inverse transform of `n` planes of `dims`: the
    /// product along the rows (real by complex) and the one along the columns (complex).
    fn cost(&self, n: f64, [hh, ww]: [usize; 2]) -> f64 {
        let f = |v: usize| v as f64;
        let along_w = 4.0 * f(self.half() * ww * hh) * n / rate(ww);
        let along_h = 8.0 * f(self.nh * hh * self.half()) * n / rate(2 * hh);
        along_w + along_h
    }

    /// The forward DFT along the rows, for `count` input columns from `from`: `(Nw / 2 + 1)
    /// x count`, real and imaginary parts apart.
    fn along_w(&self, from: usize, count: usize) -> [Vec<f32>; 2] {
        let mut parts = [
            vec![0.0f32; self.half() * count],
            vec![0.0f32; self.half() * count],
        ];
        for q in 0..self.half() {
            for j in 0..count {
                let t = twiddle(q, from + j, self.nw, -1.0);
                parts[0][q * count + j] = t.re;
                parts[1][q * count + j] = t.im;
            }
        }
        parts
    }

    /// The forward DFT along the columns, for `count` input rows from `from`: `Nh x count`.
    fn along_h(&self, from: usize, count: usize) -> Vec<c32> {
        (0..self.nh)
            .flat_map(|r| (0..count).map(move |y| twiddle(r, from + y, self.nh, -1.0)))
            .collect()
    }

    /// The inverse along the columns, to `count` output rows from `from`: `count x Nh`.
    fn inverse_h(&self, from: usize, count: usize) -> Vec<c32> {
        (0..count)
            .flat_map(|y| (0..self.nh).map(move |r| twiddle(r, from + y, self.nh, 1.0)))
            .collect()
    }

    /// The inverse along the rows to `count` real output columns from `from`, with the
    /// weight of each kept frequency (2 for those whose conjugate was dropped) and the
    /// `1 / (Nh Nw)` of the whole inverse: `count x (Nw / 2 + 1)`, real and imaginary parts
    /// apart, the imaginary part negated (the real part of a product is `re re - im im`).
    fn inverse_w(&self, from: usize, count: usize) -> [Vec<f32>; 2] {
        let half = self.half();
        let scale = 1.0 / (self.nh * self.nw) as f64;
        let mut parts = [vec![0.0f32; count * half], vec![0.0f32; count * half]];
        for x in 0..count {
            for q in 0..half {
                let paired = q != 0 && 2 * q != self.nw;
                let weight = if paired { 2.0 * scale } else { scale };
                let [re, im] = twiddle64(q, from + x, self.nw, 1.0);
                parts[0][x * half + q] = (re * weight) as f32;
                parts[1][x * half + q] = -(im * weight) as f32;
            }
        }
        parts
    }

    /// The spectra of `n` real planes of `dims` (one after another), each placed at `at` in
    /// a zero grid: bin-major, bin `(r, q)`'s values of every plane at `((r half + q) n)..`.
    fn forward(
        &self,
        planes: &[f32],
        n: usize,
        dims: [usize; 2],
        [oy, ox]: [usize; 2],
    ) -> Vec<c32> {
        assert_eq!(
            planes.len(),
            n * dims[0] * dims[1],
            "spectra: planes of the wrong size"
        );
        let t = self.rows_forward(planes, n, dims, ox);
        self.columns_forward(&t, n, dims[0], oy)
    }

    /// Along the rows: `t[q][plane hh + y]`, the spectrum of each plane's row `y` (rows
    /// placed at column `ox`), one real product for each part of `t`.
    fn rows_forward(&self, planes: &[f32], n: usize, [hh, ww]: [usize; 2], ox: usize) -> Vec<c32> {
        let half = self.half();
        let mut t = vec![c32::new(0.0, 0.0); half * n * hh];
        for (part, f) in self.along_w(ox, ww).iter().enumerate() {
            let dst = Strided::new(t.as_mut_ptr() as *const f32, 2 * n * hh, 2).offset(part);
            // SAFETY: `t`'s `part`-th floats are `half x (n hh)` with these strides; `f` is
            // `half x ww`; `planes` is `(n hh) x ww` row-major (checked), read transposed.
            unsafe {
                product(
                    [half, n * hh, ww],
                    dst,
                    Strided::new(f.as_ptr(), ww, 1),
                    Strided::new(planes.as_ptr(), 1, ww),
                    (false, [0.0, 1.0], [false; 2]),
                    parallelism(),
                )
            }
        }
        t
    }

    /// Along the columns: `out[r][q n + plane] = sum_y f[r][y] t[q n + plane][y]` for the
    /// rows from `oy`, as two real products (one per part of `out`) over `t`'s floats, whose
    /// real and imaginary parts alternate along the depth: gemm's real kernels are faster on
    /// a depth this small than its complex ones.
    fn columns_forward(&self, t: &[c32], n: usize, hh: usize, oy: usize) -> Vec<c32> {
        let width = self.half() * n;
        let f = self.along_h(oy, hh);
        let mut out = vec![c32::new(0.0, 0.0); self.nh * width];
        for part in 0..2 {
            let lhs: Vec<f32> = f
                .iter()
                .flat_map(|v| {
                    if part == 0 {
                        [v.re, -v.im]
                    } else {
                        [v.im, v.re]
                    }
                })
                .collect();
            let dst = Strided::new(out.as_mut_ptr() as *const f32, 2 * width, 2).offset(part);
            // SAFETY: `out`'s `part`-th floats are `Nh x width` with these strides; `lhs` is
            // `Nh x 2 hh`; `t`'s floats (`half n` planes' `hh` values) are read as `2 hh x
            // width`.
            unsafe {
                product(
                    [self.nh, width, 2 * hh],
                    dst,
                    Strided::new(lhs.as_ptr(), 2 * hh, 1),
                    Strided::new(t.as_ptr() as *const f32, 1, 2 * hh),
                    (false, [0.0, 1.0], [false; 2]),
                    parallelism(),
                )
            }
        }
        out
    }

    /// The inverse of [`Grid::forward`] for `n` planes: the real `hh x ww` window at `at` of
    /// each, one after another.
    fn inverse(
        &self,
        spectra: &[c32],
        n: usize,
        dims: [usize; 2],
        [oy, ox]: [usize; 2],
    ) -> Vec<f32> {
        assert_eq!(
            spectra.len(),
            self.bins() * n,
            "inverse: spectra of the wrong size"
        );
        let u = self.columns_inverse(spectra, n, dims[0], oy);
        self.rows_inverse(&u, n, dims, ox)
    }

    /// Along the columns, one column frequency at a time: `u[q][plane hh + y]` for the `hh`
    /// rows from `oy`.
    fn columns_inverse(&self, spectra: &[c32], n: usize, hh: usize, oy: usize) -> Vec<c32> {
        let half = self.half();
        let g = self.inverse_h(oy, hh);
        let mut u = vec![c32::new(0.0, 0.0); half * n * hh];
        u.par_chunks_mut((n * hh).max(1))
            .enumerate()
            .for_each(|(q, uq)| {
                // SAFETY: `uq` is `hh x n` (row stride 1, column stride `hh`), this task's
                // own; `g` is `hh x Nh`; the spectra (`Nh half n` values, checked) are read as
                // `Nh x n` from column `q n` with row stride `half n`.
                unsafe {
                    product(
                        [hh, n, self.nh],
                        Strided::new(uq.as_mut_ptr() as *const c32, 1, hh),
                        Strided::new(g.as_ptr(), self.nh, 1),
                        Strided::new(spectra.as_ptr(), half * n, 1).offset(q * n),
                        (false, [c32::new(0.0, 0.0), c32::new(1.0, 0.0)], [false; 2]),
                        gemm::Parallelism::None,
                    )
                }
            });
        u
    }

    /// Along the rows, the real part: `out[plane hh + y][x] = sum_q re(g)[x][q] re(u) -
    /// im(g)[x][q] im(u)` for the `ww` columns from `ox`.
    fn rows_inverse(&self, u: &[c32], n: usize, [hh, ww]: [usize; 2], ox: usize) -> Vec<f32> {
        let half = self.half();
        let mut out = vec![0.0f32; n * hh * ww];
        for (part, g) in self.inverse_w(ox, ww).iter().enumerate() {
            // SAFETY: `out` is `ww x (n hh)` with row stride 1 and column stride `ww`; `g` is
            // `ww x half`; `u`'s `part`-th floats are `half x (n hh)` with these strides.
            unsafe {
                product(
                    [ww, n * hh, half],
                    Strided::new(out.as_mut_ptr() as *const f32, 1, ww),
                    Strided::new(g.as_ptr(), half, 1),
                    Strided::new(u.as_ptr() as *const f32, 2 * n * hh, 2).offset(part),
                    (part == 1, [1.0, 1.0], [false; 2]),
                    parallelism(),
                )
            }
        }
        out
    }
}

/// A matrix for [`product`]: element `(r, c)` at `ptr + r rs + c cs`.
#[derive(Clone, Copy)]
struct Strided<T> {
    ptr: *const T,
    rs: usize,
    cs: usize,
}

impl<T> Strided<T> {
    fn new(ptr: *const T, rs: usize, cs: usize) -> Self {
        Strided { ptr, rs, cs }
    }

    /// The same strides from `by` elements further.
    fn offset(self, by: usize) -> Self {
        Strided {
            ptr: self.ptr.wrapping_add(by),
            ..self
        }
    }
}

/// `dst (m x n) = alpha dst (when accumulating) + beta lhs (m x k) rhs (k x n)` through
/// gemm, with `lhs` and `rhs` conjugated as `conj` says; `how` is (accumulate, [alpha,
/// beta], conj).
///
/// # Safety
/// Every element of the three matrices must lie inside its allocation, `dst` must be
/// writable and alias neither operand, and no other thread may touch its elements.
unsafe fn product<T: 'static>(
    [m, n, k]: [usize; 3],
    dst: Strided<T>,
    lhs: Strided<T>,
    rhs: Strided<T>,
    (accumulate, [alpha, beta], [conj_lhs, conj_rhs]): (bool, [T; 2], [bool; 2]),
    parallelism: gemm::Parallelism,
) {
    // SAFETY: the caller's contract.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.ptr as *mut T,
            dst.cs as isize,
            dst.rs as isize,
            accumulate,
            lhs.ptr,
            lhs.cs as isize,
            lhs.rs as isize,
            rhs.ptr,
            rhs.cs as isize,
            rhs.rs as isize,
            alpha,
            beta,
            false,
            conj_lhs,
            conj_rhs,
            parallelism,
        )
    }
}

/// gemm's threading on the rayon pool (the same values on any thread count).
fn parallelism() -> gemm::Parallelism {
    match rayon::current_num_threads() {
        0 | 1 => gemm::Parallelism::None,
        n => gemm::Parallelism::Rayon(n),
    }
}

/// How [`per_bin`] reads a bin's complex matrix: element `(r, c)` at `r * rs + c * cs`,
/// conjugated when `conj`.
#[derive(Clone, Copy)]
struct Operand {
    rs: usize,
    cs: usize,
    conj: bool,
}

impl Operand {
    fn new(rs: usize, cs: usize, conj: bool) -> Self {
        Operand { rs, cs, conj }
    }
}

/// One `m x n = (m x k) (k x n)` complex product per frequency bin: `dst[f * m n..]`
/// (row stride `dst_rs`, column stride `dst_cs`) from `lhs[f * m k..]` and `rhs[f * k n..]`.
fn per_bin(
    bins: usize,
    [m, n, k]: [usize; 3],
    lhs: (&[c32], Operand),
    rhs: (&[c32], Operand),
    [dst_rs, dst_cs]: [usize; 2],
) -> Vec<c32> {
    let mut dst = vec![c32::new(0.0, 0.0); bins * m * n];
    let (lhs, l) = lhs;
    let (rhs, r) = rhs;
    let fits = |len: usize, rows: usize, cols: usize, rs: usize, cs: usize| {
        rows == 0 || cols == 0 || (rows - 1) * rs + (cols - 1) * cs < len
    };
    assert!(
        lhs.len() == bins * m * k
            && rhs.len() == bins * k * n
            && fits(m * k, m, k, l.rs, l.cs)
            && fits(k * n, k, n, r.rs, r.cs)
            && fits(m * n, m, n, dst_rs, dst_cs),
        "per-bin product: operand out of bounds"
    );
    if m * n == 0 {
        return dst;
    }
    dst.par_chunks_mut(m * n).enumerate().for_each(|(f, out)| {
        // SAFETY: the assert above keeps every element of bin `f`'s three matrices inside
        // `out` (this task's own) and the bin's `m k` and `k n` values of `lhs` and `rhs`.
        unsafe {
            product(
                [m, n, k],
                Strided::new(out.as_mut_ptr() as *const c32, dst_rs, dst_cs),
                Strided::new(lhs.as_ptr(), l.rs, l.cs).offset(f * m * k),
                Strided::new(rhs.as_ptr(), r.rs, r.cs).offset(f * k * n),
                (
                    false,
                    [c32::new(0.0, 0.0), c32::new(1.0, 0.0)],
                    [l.conj, r.conj],
                ),
                gemm::Parallelism::None,
            )
        }
    });
    dst
}

/// The spectra of a forward pass's input and weight, kept for its backward pass.
pub(crate) struct Spectra {
    x: Vec<c32>,
    weight: Vec<c32>,
}

impl std::fmt::Debug for Spectra {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Spectra {{ x: {} values, weight: {} values }}",
            self.x.len(),
            self.weight.len()
        )
    }
}

/// The forward pass: `(B, O, Ho, Wo)` values without the bias, and the spectra its backward
/// pass can reuse.
pub(crate) fn forward(s: &Shape, x: &[f32], weight: &[f32]) -> (Vec<f32>, Spectra) {
    let grid = s.grid();
    let spectra = Spectra {
        x: grid.forward(x, s.b * s.c, [s.h, s.w], [s.pad, s.pad]),
        weight: weight_spectra(s, weight),
    };
    let y = output(s, &spectra.x, &spectra.weight);
    (y, spectra)
}

/// The forward pass of inference: [`forward`]'s values, bit for bit, with the weight's
/// spectra kept between calls and found again by the weight's values (a network's weights do
/// not change between predictions; a changed weight is transformed afresh).
pub(crate) fn infer(s: &Shape, x: &[f32], weight: &[f32]) -> Vec<f32> {
    let key = Key::new(s);
    let kept = KEPT
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .find(&key, weight);
    let spectra = kept.unwrap_or_else(|| {
        let fresh = Arc::new(weight_spectra(s, weight));
        KEPT.lock()
            .unwrap_or_else(|e| e.into_inner())
            .keep(key, weight, Arc::clone(&fresh));
        fresh
    });
    let xs = s.grid().forward(x, s.b * s.c, [s.h, s.w], [s.pad, s.pad]);
    output(s, &xs, &spectra)
}

fn weight_spectra(s: &Shape, weight: &[f32]) -> Vec<c32> {
    s.grid().forward(weight, s.o * s.c, [s.kh, s.kw], [0, 0])
}

/// The output's values from the spectra of the input and of the weight.
fn output(s: &Shape, xs: &[c32], ws: &[c32]) -> Vec<f32> {
    let grid = s.grid();
    let (b, c, o) = (s.b, s.c, s.o);
    // Per bin: the input's spectra hold `B x C` (row-major), the weight's `O x C`; the
    // output is `B x O`.
    let ys = per_bin(
        grid.bins(),
        [o, b, c],
        (ws, Operand::new(c, 1, true)),
        (xs, Operand::new(1, c, false)),
        [1, o],
    );
    grid.inverse(&ys, b * o, [s.ho(), s.wo()], [0, 0])
}

/// At most this many bytes of weights and their spectra are kept for [`infer`]: a paper
/// cutting network keeps up to 127 MB (its 10x10 layer 59 MB, its 5x5 layer 71 MB when it
/// predicts more than one image at a time), so three networks side by side fit.
pub(crate) const KEPT_BYTES: usize = 512 << 20;

/// Bytes [`infer`] keeps for one layer: the weight (to recognise it) and its spectra.
fn kept_bytes(s: &Shape) -> usize {
    let planes = s.o * s.c;
    planes * (s.kh * s.kw * 4 + s.grid().bins() * 8)
}

/// A layer's sizes as far as its weight's spectra depend on them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Key {
    o: usize,
    c: usize,
    kernel: [usize; 2],
    grid: [usize; 2],
}

impl Key {
    fn new(s: &Shape) -> Self {
        let g = s.grid();
        Key {
            o: s.o,
            c: s.c,
            kernel: [s.kh, s.kw],
            grid: [g.nh, g.nw],
        }
    }
}

/// Weight spectra kept for [`infer`], the least recently used dropped first past `budget`
/// bytes.
struct Kept {
    budget: usize,
    clock: u64,
    entries: Vec<Entry>,
}

struct Entry {
    key: Key,
    weight: Vec<f32>,
    spectra: Arc<Vec<c32>>,
    used: u64,
}

impl Entry {
    fn bytes(&self) -> usize {
        self.weight.len() * 4 + self.spectra.len() * 8
    }
}

/// Whether two weights hold the same bits (NaN equals itself, `-0` differs from `+0`).
fn same_bits(a: &[f32], b: &[f32]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

static KEPT: std::sync::Mutex<Kept> = std::sync::Mutex::new(Kept::new(KEPT_BYTES));

impl Kept {
    const fn new(budget: usize) -> Self {
        Kept {
            budget,
            clock: 0,
            entries: Vec::new(),
        }
    }

    /// The spectra kept for this layer and these weight values, if any.
    fn find(&mut self, key: &Key, weight: &[f32]) -> Option<Arc<Vec<c32>>> {
        self.clock += 1;
        let clock = self.clock;
        let entry = self
            .entries
            .iter_mut()
            .find(|e| e.key == *key && same_bits(&e.weight, weight))?;
        entry.used = clock;
        Some(Arc::clone(&entry.spectra))
    }

    /// Keeps `spectra` for `key` and `weight`, dropping the least recently used entries to
    /// stay within the budget; an entry larger than the budget is not kept.
    fn keep(&mut self, key: Key, weight: &[f32], spectra: Arc<Vec<c32>>) {
        self.clock += 1;
        let entry = Entry {
            key,
            weight: weight.to_vec(),
            spectra,
            used: self.clock,
        };
        let bytes = entry.bytes();
        if bytes > self.budget {
            return;
        }
        self.entries
            .retain(|e| !(e.key == key && same_bits(&e.weight, &entry.weight)));
        while self.entries.iter().map(Entry::bytes).sum::<usize>() + bytes > self.budget {
            let Some(oldest) = (0..self.entries.len()).min_by_key(|&i| self.entries[i].used) else {
                break;
            };
            self.entries.swap_remove(oldest);
        }
        self.entries.push(entry);
    }
}

/// The input gradient (`(B, C, H, W)`, when `want_x`) and the weight gradient
/// (`(O, C, kh, kw)`) for the output gradient `dy`, from the forward pass's `spectra` (or
/// from `x` and `weight` again).
pub(crate) fn backward(
    s: &Shape,
    [x, weight]: [&[f32]; 2],
    dy: &[f32],
    want_x: bool,
    spectra: Option<&Spectra>,
) -> (Option<Vec<f32>>, Vec<f32>) {
    let grid = s.grid();
    let (b, c, o) = (s.b, s.c, s.o);
    let dys = grid.forward(dy, b * o, [s.ho(), s.wo()], [0, 0]);
    let fresh;
    let spectra = match spectra {
        Some(spectra) => spectra,
        None => {
            fresh = Spectra {
                x: grid.forward(x, b * c, [s.h, s.w], [s.pad, s.pad]),
                weight: if want_x {
                    grid.forward(weight, o * c, [s.kh, s.kw], [0, 0])
                } else {
                    Vec::new()
                },
            };
            &fresh
        }
    };
    // Per bin: the output gradient's spectra hold `B x O`; the weight gradient `O x C`
    // sums over the images.
    let dws = per_bin(
        grid.bins(),
        [o, c, b],
        (&dys, Operand::new(1, o, true)),
        (&spectra.x, Operand::new(c, 1, false)),
        [c, 1],
    );
    let dw = grid.inverse(&dws, o * c, [s.kh, s.kw], [0, 0]);
    drop(dws);
    let dx = want_x.then(|| {
        let dxs = per_bin(
            grid.bins(),
            [c, b, o],
            (&spectra.weight, Operand::new(1, c, false)),
            (&dys, Operand::new(1, o, false)),
            [1, c],
        );
        grid.inverse(&dxs, b * c, [s.h, s.w], [s.pad, s.pad])
    });
    (dx, dw)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(len: usize, seed: u32) -> Vec<f32> {
        (0..len as u32)
            .map(|i| ((i.wrapping_mul(2654435761) ^ seed) % 2001) as f32 / 1000.0 - 1.0)
            .collect()
    }

    /// The three passes as plain sums in f64: output, input gradient, weight gradient.
    fn direct(s: &Shape, x: &[f32], w: &[f32], dy: &[f32]) -> [Vec<f64>; 3] {
        let (ho, wo) = (s.ho(), s.wo());
        let mut y = vec![0.0; s.b * s.o * ho * wo];
        let mut dx = vec![0.0; x.len()];
        let mut dw = vec![0.0; w.len()];
        for b in 0..s.b {
            for o in 0..s.o {
                for i in 0..ho {
                    for j in 0..wo {
                        let yi = ((b * s.o + o) * ho + i) * wo + j;
                        for c in 0..s.c {
                            for u in 0..s.kh {
                                for v in 0..s.kw {
                                    let (r, q) = (i + u, j + v);
                                    if r < s.pad
                                        || q < s.pad
                                        || r - s.pad >= s.h
                                        || q - s.pad >= s.w
                                    {
                                        continue;
                                    }
                                    let xi = ((b * s.c + c) * s.h + r - s.pad) * s.w + q - s.pad;
                                    let wi = ((o * s.c + c) * s.kh + u) * s.kw + v;
                                    y[yi] += x[xi] as f64 * w[wi] as f64;
                                    dx[xi] += dy[yi] as f64 * w[wi] as f64;
                                    dw[wi] += dy[yi] as f64 * x[xi] as f64;
                                }
                            }
                        }
                    }
                }
            }
        }
        [y, dx, dw]
    }

    fn close(ours: &[f32], exact: &[f64], what: &str) {
        assert_eq!(ours.len(), exact.len(), "{what}");
        let scale = exact.iter().fold(1e-3f64, |m, v| m.max(v.abs()));
        for (i, (&a, &e)) in ours.iter().zip(exact).enumerate() {
            assert!(
                (a as f64 - e).abs() <= 2e-5 * scale,
                "{what}[{i}]: {a} against {e}"
            );
        }
    }

    /// All three passes equal the plain sums, for padded and unpadded layers, square and
    /// oblong kernels and grids, one channel and many.
    #[test]
    fn equals_the_plain_sums() {
        let cases = [
            // b, c, h, w, o, kh, kw, pad
            (2, 3, 11, 9, 4, 3, 3, 1),
            (1, 1, 20, 20, 5, 10, 10, 0),
            (3, 4, 12, 10, 3, 3, 2, 2),
            (2, 2, 17, 13, 6, 9, 3, 0),
            (2, 5, 7, 7, 2, 7, 7, 0),
        ];
        for (n, &(b, c, h, w, o, kh, kw, pad)) in cases.iter().enumerate() {
            let s = Shape {
                b,
                c,
                h,
                w,
                o,
                kh,
                kw,
                pad,
            };
            let x = values(b * c * h * w, n as u32);
            let wt = values(o * c * kh * kw, 50 + n as u32);
            let dy = values(b * o * s.ho() * s.wo(), 100 + n as u32);
            let [y, dx, dw] = direct(&s, &x, &wt, &dy);
            let (ours_y, spectra) = forward(&s, &x, &wt);
            close(&ours_y, &y, "output");
            for saved in [Some(&spectra), None] {
                let (ours_dx, ours_dw) = backward(&s, [&x, &wt], &dy, true, saved);
                close(&ours_dx.unwrap(), &dx, "input gradient");
                close(&ours_dw, &dw, "weight gradient");
                let (none, only_dw) = backward(&s, [&x, &wt], &dy, false, saved);
                assert!(none.is_none());
                close(&only_dw, &dw, "weight gradient alone");
            }
        }
    }

    /// The output and both gradients, bit for bit the same on 1, 2 and 3 threads.
    #[test]
    fn the_thread_count_does_not_change_a_bit() {
        let s = Shape {
            b: 3,
            c: 8,
            h: 24,
            w: 20,
            o: 6,
            kh: 5,
            kw: 5,
            pad: 1,
        };
        let x = values(s.b * s.c * s.h * s.w, 1);
        let wt = values(s.o * s.c * s.kh * s.kw, 2);
        let dy = values(s.b * s.o * s.ho() * s.wo(), 3);
        let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<u32>>();
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let (y, spectra) = forward(&s, &x, &wt);
                let (dx, dw) = backward(&s, [&x, &wt], &dy, true, Some(&spectra));
                [bits(&y), bits(&dx.unwrap()), bits(&dw)]
            })
        };
        let one = run(1);
        assert_eq!(run(2), one);
        assert_eq!(run(3), one);
    }

    /// The paper preset's 10x10 layer over 128 channels takes the frequency domain at its
    /// batch size; its 5x5 layer, a batch of one, a small kernel over a small map and a
    /// grid past the limit do not, nor does an empty batch.
    #[test]
    fn pays_for_large_kernels_only() {
        let layer = |b, c, h, o, k| Shape {
            b,
            c,
            h,
            w: h,
            o,
            kh: k,
            kw: k,
            pad: 0,
        };
        let training = |s: Shape| pays(&s, Pass::Training);
        assert!(training(layer(10, 128, 40, 64, 10)));
        assert!(!training(layer(10, 128, 45, 64, 5)));
        assert!(!training(layer(1, 128, 40, 64, 10)));
        assert!(!training(layer(10, 1, 100, 128, 20)));
        assert!(!training(layer(10, 32, 25, 64, 3)));
        assert!(!training(layer(0, 128, 40, 64, 10)));
        // In inference the weight's spectra are kept: one image takes the 10x10 layer too,
        // not the 5x5 one (a pass over its weight's 68 MB of spectra costs more than im2col).
        let inference = |s: Shape| pays(&s, Pass::Inference);
        assert!(inference(layer(1, 128, 40, 64, 10)));
        assert!(inference(layer(10, 128, 40, 64, 10)));
        assert!(!inference(layer(1, 128, 45, 64, 5)));
        assert!(!inference(layer(1, 1, 100, 128, 20)));
        assert!(!inference(layer(0, 128, 40, 64, 10)));
        // Spectra that would not fit twice in the budget are never kept.
        assert!(2 * kept_bytes(&layer(1, 512, 40, 128, 10)) > KEPT_BYTES);
        assert!(!inference(layer(1, 512, 40, 128, 10)));
    }

    /// Inference gives the training pass's output bit for bit, with the weight's spectra
    /// kept between calls, and a changed weight is not answered from what was kept.
    #[test]
    fn inference_keeps_the_weight_spectra_and_notices_a_changed_weight() {
        let s = Shape {
            b: 2,
            c: 3,
            h: 13,
            w: 11,
            o: 4,
            kh: 4,
            kw: 3,
            pad: 1,
        };
        let x = values(s.b * s.c * s.h * s.w, 21);
        let mut wt = values(s.o * s.c * s.kh * s.kw, 22);
        let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<u32>>();
        for _ in 0..2 {
            assert_eq!(bits(&infer(&s, &x, &wt)), bits(&forward(&s, &x, &wt).0));
        }
        let key = Key::new(&s);
        let kept = |w: &[f32]| KEPT.lock().unwrap().find(&key, w).is_some();
        assert!(kept(&wt));
        wt[5] += 0.25;
        assert!(!kept(&wt));
        let changed = infer(&s, &x, &wt);
        assert_eq!(bits(&changed), bits(&forward(&s, &x, &wt).0));
        assert!(kept(&wt));
    }

    /// The least recently used spectra go first past the budget; spectra larger than the
    /// whole budget are not kept.
    #[test]
    fn kept_spectra_stay_within_the_budget() {
        let key = |o| Key {
            o,
            c: 1,
            kernel: [1, 1],
            grid: [1, 1],
        };
        let spectra = |n| Arc::new(vec![c32::new(0.0, 0.0); n]);
        // Each entry: one weight (4 bytes) and 9 spectra values (72 bytes).
        let mut kept = Kept::new(3 * 76);
        for o in 1..=3 {
            kept.keep(key(o), &[o as f32], spectra(9));
        }
        assert!(kept.find(&key(1), &[1.0]).is_some());
        kept.keep(key(4), &[4.0], spectra(9));
        assert!(
            kept.find(&key(2), &[2.0]).is_none(),
            "the least recently used"
        );
        for o in [1, 3, 4] {
            assert!(kept.find(&key(o), &[o as f32]).is_some());
        }
        assert!(kept.find(&key(1), &[1.5]).is_none(), "another weight");
        kept.keep(key(5), &[5.0], spectra(100));
        assert!(kept.find(&key(5), &[5.0]).is_none());
        assert_eq!(kept.entries.len(), 3);
        // Weights are told apart by their bits: a NaN weight is found again, -0 is not +0.
        kept.keep(key(6), &[f32::NAN], spectra(9));
        assert!(kept.find(&key(6), &[f32::NAN]).is_some());
        kept.keep(key(7), &[0.0], spectra(9));
        assert!(kept.find(&key(7), &[-0.0]).is_none());
    }
}

#[cfg(test)]
mod timing {
    use super::*;

    /// Where the forward pass of one layer goes, at batch 10 (`B=1` for one image):
    /// `cargo test --release -p kernels --lib spectral::timing -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn phases() {
        if std::env::var("KEEP").is_ok() {
            limits::keep_all_freed_memory();
        }
        let b = std::env::var("B")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(10);
        for (c, h, o, k) in [
            (128usize, 45usize, 64usize, 5usize),
            (128, 40, 64, 10),
            (1, 100, 128, 10),
        ] {
            let s = Shape {
                b,
                c,
                h,
                w: h,
                o,
                kh: k,
                kw: k,
                pad: 0,
            };
            let x = vec![0.5f32; s.b * c * h * h];
            let w = vec![0.1f32; o * c * k * k];
            let time = |f: &mut dyn FnMut()| {
                f();
                let t = std::time::Instant::now();
                for _ in 0..3 {
                    f();
                }
                t.elapsed().as_secs_f64() / 3.0 * 1e3
            };
            let grid = s.grid();
            let mut xs = Vec::new();
            let mut ws = Vec::new();
            let tx = time(&mut || xs = grid.forward(&x, s.b * c, [h, h], [0, 0]));
            let tw = time(&mut || ws = grid.forward(&w, o * c, [k, k], [0, 0]));
            let mut ys = Vec::new();
            let tp = time(&mut || {
                ys = per_bin(
                    grid.bins(),
                    [o, s.b, c],
                    (
                        &ws,
                        Operand {
                            rs: c,
                            cs: 1,
                            conj: true,
                        },
                    ),
                    (
                        &xs,
                        Operand {
                            rs: 1,
                            cs: c,
                            conj: false,
                        },
                    ),
                    [1, o],
                )
            });
            let ti = time(&mut || {
                let _ = grid.inverse(&ys, s.b * o, [s.ho(), s.wo()], [0, 0]);
            });
            let tt = time(&mut || {
                let _ = grid.inverse(&ws, o * c, [k, k], [0, 0]);
            });
            println!(
                "{c}->{o} {h}x{h} k{k} grid {}x{}: x spectra {tx:.1} ms, w spectra {tw:.1}, per-bin {tp:.1}, inverse {ti:.1} (weight gradient's inverse: {tt:.1})",
                grid.nh, grid.nw
            );
        }
    }
}
