//! Flat-field correction: each channel divided by an estimate of the light falling on a
//! bright table, so that a gradient across the table, a lens's vignetting or a dimmer corner
//! reach the network as a plain background.
//!
//! The estimate is a smooth surface through the table's brightest values: the image is cut
//! into `TILE x TILE` tiles, each tile's brightest value is taken (an object smaller than a
//! tile does not lower it), and a quadratic surface in x and y (which holds a linear fall-off
//! and a lens's vignetting exactly) is fitted by least squares to the tiles, then refitted
//! [`ROUNDS`] times without the tiles far below it (objects larger than a tile, shadows).
//! Where every tile is at 255 (a clean drawing) nothing changes; a plane whose tiles are
//! mostly dark (a silhouette on black, a dark table) is left alone too.

use nalgebra::{Matrix6, Vector6};

/// Side of a tile, pixels.
pub const TILE: usize = 5;
/// Refits without the tiles below the surface.
pub const ROUNDS: usize = 3;
/// Below this median tile level the plane is not a bright table: nothing is corrected.
pub const MIN_LEVEL: f64 = 32.0;

/// Corrects every `height x width` plane of `image` (channels first) in place.
///
/// ```
/// // A white table lit 30 % less on the right, with a dark block on it.
/// let (h, w) = (60, 60);
/// let mut plane: Vec<u8> = (0..h * w)
///     .map(|i| (255.0 * (1.0 - 0.3 * (i % w) as f64 / w as f64)) as u8)
///     .collect();
/// for r in 20..28 { for c in 30..38 { plane[r * w + c] = 20; } }
/// camera::flat_field(&mut plane, [1, h, w]);
/// assert!(plane[10 * w + 5] >= 250 && plane[10 * w + 55] >= 250);
/// assert!(plane[24 * w + 34] < 40);
/// ```
pub fn flat_field(image: &mut [u8], [channels, height, width]: [usize; 3]) {
    let plane = height * width;
    if plane == 0 || image.len() != channels * plane {
        return;
    }
    for chunk in image.chunks_mut(plane) {
        let tiles = Tiles::of(chunk, [height, width]);
        if tiles.all_white() {
            continue;
        }
        if let Some(surface) = tiles.fit() {
            correct(chunk, &surface, [height, width]);
        }
    }
}

/// The brightest value of every tile and the tile centres, in `[-1, 1]` image coordinates.
struct Tiles {
    level: Vec<f64>,
    at: Vec<[f64; 2]>,
}

/// Image coordinates in `[-1, 1]` of pixel `i` of `n`.
fn unit(i: f64, n: usize) -> f64 {
    2.0 * (i + 0.5) / n.max(1) as f64 - 1.0
}

fn basis([x, y]: [f64; 2]) -> Vector6<f64> {
    Vector6::new(1.0, x, y, x * x, x * y, y * y)
}

/// `basis([x, y]).dot(coef)` with the same products added in the same order (nalgebra adds a
/// 6-vector's products one after the other onto zero), so the same bits, without building
/// the vector.
fn surface(coef: &Vector6<f64>, [x, y]: [f64; 2]) -> f64 {
    0.0 + coef[0] + x * coef[1] + y * coef[2] + x * x * coef[3] + x * y * coef[4] + y * y * coef[5]
}

/// The `k`-th smallest of `values` (by `total_cmp`, as a sort would put it), reordering them.
fn kth(values: &mut [f64], k: usize) -> f64 {
    *values.select_nth_unstable_by(k, f64::total_cmp).1
}

impl Tiles {
    fn of(plane: &[u8], [h, w]: [usize; 2]) -> Tiles {
        let (rows, cols) = (h.div_ceil(TILE), w.div_ceil(TILE));
        let mut max = vec![0u8; rows * cols];
        // Each band of TILE lines: their column-wise maximum, then each tile's maximum of it.
        let mut band = vec![0u8; w];
        for (lines, row) in plane.chunks(w * TILE).zip(max.chunks_mut(cols)) {
            band.fill(0);
            for line in lines.chunks(w) {
                for (b, &v) in band.iter_mut().zip(line) {
                    *b = (*b).max(v);
                }
            }
            for (m, tile) in row.iter_mut().zip(band.chunks(TILE)) {
                *m = tile.iter().copied().max().unwrap_or(0);
            }
        }
        let centre = |t: usize, n: usize| {
            let lo = t * TILE;
            let hi = ((t + 1) * TILE).min(n);
            unit((lo + hi) as f64 / 2.0 - 0.5, n)
        };
        let at = (0..rows * cols)
            .map(|k| [centre(k % cols, w), centre(k / cols, h)])
            .collect();
        Tiles {
            level: max.into_iter().map(f64::from).collect(),
            at,
        }
    }

    fn all_white(&self) -> bool {
        self.level.iter().all(|&l| l >= 255.0)
    }

    /// The fitted surface's coefficients, or `None` when the plane is not a bright table
    /// (or the fit is degenerate).
    fn fit(&self) -> Option<Vector6<f64>> {
        let mut levels = self.level.clone();
        let mid = levels.len() / 2;
        if kth(&mut levels, mid) < MIN_LEVEL {
            return None;
        }
        let mut keep = vec![true; self.level.len()];
        let mut coef = self.solve(&keep)?;
        for _ in 0..ROUNDS {
            let resid: Vec<f64> = (0..self.level.len())
                .map(|k| self.level[k] - surface(&coef, self.at[k]))
                .collect();
            let mut spread: Vec<f64> = (0..resid.len())
                .filter(|&k| keep[k])
                .map(|k| resid[k].abs())
                .collect();
            let mid = spread.len() / 2;
            let median = if spread.is_empty() {
                0.0
            } else {
                kth(&mut spread, mid)
            };
            let sigma = 1.4826 * median;
            let floor = -(3.0 * sigma).max(6.0);
            keep = resid.iter().map(|&r| r >= floor).collect();
            coef = self.solve(&keep)?;
        }
        Some(coef)
    }

    fn solve(&self, keep: &[bool]) -> Option<Vector6<f64>> {
        // The sums of f fᵀ and f · level over the kept tiles, element by element in the order
        // `a += f * f.transpose(); b += f * level` adds them.
        let mut a = [[0.0f64; 6]; 6];
        let mut b = [0.0f64; 6];
        let mut n = 0;
        for k in (0..self.level.len()).filter(|&k| keep[k]) {
            let f = basis(self.at[k]);
            for i in 0..6 {
                for j in i..6 {
                    a[i][j] += f[i] * f[j];
                }
                b[i] += f[i] * self.level[k];
            }
            n += 1;
        }
        // f_i f_j and f_j f_i are the same product, added in the same order.
        let a = Matrix6::from_fn(|i, j| a[i.min(j)][i.max(j)]);
        let b = Vector6::from_column_slice(&b);
        if n < 12 {
            return None;
        }
        a.lu().solve(&b)
    }
}

/// Divides each pixel by the surface's level there. The level is [`surface`]'s sum, its
/// terms that depend on the column alone taken once per column and those of the row once
/// per row (the same values added in the same order), and each row is done in two passes
/// without branches, which the compiler vectorises.
fn correct(plane: &mut [u8], coef: &Vector6<f64>, [h, w]: [usize; 2]) {
    let xs: Vec<f64> = (0..w).map(|c| unit(c as f64, w)).collect();
    let head: Vec<f64> = xs.iter().map(|&x| 0.0 + coef[0] + x * coef[1]).collect();
    let square: Vec<f64> = xs.iter().map(|&x| x * x * coef[3]).collect();
    let mut level = vec![0.0f64; w];
    for (r, line) in plane.chunks_mut(w).enumerate().take(h) {
        let y = unit(r as f64, h);
        let (ty, tyy) = (y * coef[2], y * y * coef[5]);
        for (((l, &a), &s), &x) in level.iter_mut().zip(&head).zip(&square).zip(&xs) {
            *l = (a + ty + s + x * y * coef[4] + tyy).max(MIN_LEVEL);
        }
        for (v, &l) in line.iter_mut().zip(&level) {
            // A whole number in [0, 255] after the `min` (v >= 0, l >= MIN_LEVEL): plus 2^52 it
            // is exact and its low mantissa bits are the number, which, unlike `as u8`,
            // vectorises.
            let whole = (f64::from(*v) * 255.0 / l).round().min(255.0);
            let scaled = (whole + 4_503_599_627_370_496.0).to_bits() as u8;
            *v = if l < 255.0 { scaled } else { *v };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What the flat field costs a pick-and-place image (3 x 150 x 150) lit unevenly (the
    /// worst case: a clean drawing stops after the tiles): `cargo test --release -p camera
    /// --lib flat::tests::cost -- --ignored --nocapture`.
    #[test]
    #[ignore = "a timing, not a check"]
    fn cost() {
        let (h, w) = (150, 150);
        let lit: Vec<u8> = (0..3 * h * w)
            .map(|i| (255.0 * (1.0 - 0.3 * (i % w) as f64 / w as f64)) as u8)
            .collect();
        let runs = 2000;
        let start = std::time::Instant::now();
        for _ in 0..runs {
            let mut img = lit.clone();
            flat_field(&mut img, [3, h, w]);
            std::hint::black_box(&img);
        }
        let per = start.elapsed().as_secs_f64() / runs as f64;
        println!("flat field: {:.1} µs per 3x150x150 image", per * 1e6);
    }

    /// The plain form of the same arithmetic (each pixel's level through nalgebra's
    /// `basis · coef`, sorts for the medians, the normal equations as matrix sums), which
    /// the code above must match bit for bit: the networks read its output, and every
    /// stored run's figures depend on it.
    mod plain {
        use super::super::{basis, unit, Tiles, MIN_LEVEL, ROUNDS, TILE};
        use nalgebra::{Matrix6, Vector6};

        pub fn flat_field(image: &mut [u8], [_, h, w]: [usize; 3]) {
            for chunk in image.chunks_mut(h * w) {
                let tiles = tiles(chunk, [h, w]);
                if tiles.all_white() {
                    continue;
                }
                if let Some(coef) = fit(&tiles) {
                    let xs: Vec<f64> = (0..w).map(|c| unit(c as f64, w)).collect();
                    for (r, line) in chunk.chunks_mut(w).enumerate() {
                        let y = unit(r as f64, h);
                        for (v, &x) in line.iter_mut().zip(&xs) {
                            let level = basis([x, y]).dot(&coef).max(MIN_LEVEL);
                            if level < 255.0 {
                                *v = (f64::from(*v) * 255.0 / level).round().min(255.0) as u8;
                            }
                        }
                    }
                }
            }
        }

        fn tiles(plane: &[u8], [h, w]: [usize; 2]) -> Tiles {
            let mut t = Tiles::of(&vec![0; h * w], [h, w]);
            let cols = w.div_ceil(TILE);
            t.level.iter_mut().for_each(|l| *l = 0.0);
            for (r, line) in plane.chunks(w).enumerate() {
                for (c, &v) in line.iter().enumerate() {
                    let l = &mut t.level[(r / TILE) * cols + c / TILE];
                    *l = l.max(f64::from(v));
                }
            }
            t
        }

        fn median(mut v: Vec<f64>) -> f64 {
            v.sort_by(f64::total_cmp);
            v.get(v.len() / 2).copied().unwrap_or(0.0)
        }

        fn fit(t: &Tiles) -> Option<Vector6<f64>> {
            if median(t.level.clone()) < MIN_LEVEL {
                return None;
            }
            let mut keep = vec![true; t.level.len()];
            let mut coef = solve(t, &keep)?;
            for _ in 0..ROUNDS {
                let resid: Vec<f64> = (0..t.level.len())
                    .map(|k| t.level[k] - basis(t.at[k]).dot(&coef))
                    .collect();
                let spread = (0..resid.len()).filter(|&k| keep[k]);
                let sigma = 1.4826 * median(spread.map(|k| resid[k].abs()).collect());
                let floor = -(3.0 * sigma).max(6.0);
                keep = resid.iter().map(|&r| r >= floor).collect();
                coef = solve(t, &keep)?;
            }
            Some(coef)
        }

        fn solve(t: &Tiles, keep: &[bool]) -> Option<Vector6<f64>> {
            let mut a = Matrix6::<f64>::zeros();
            let mut b = Vector6::<f64>::zeros();
            let kept: Vec<usize> = (0..t.level.len()).filter(|&k| keep[k]).collect();
            for &k in &kept {
                let f = basis(t.at[k]);
                a += f * f.transpose();
                b += f * t.level[k];
            }
            if kept.len() < 12 {
                return None;
            }
            a.lu().solve(&b)
        }
    }

    /// Lit tables with blocks, shadows and noise, of the pick-and-place size and of sizes
    /// that are no multiple of a tile: the same bytes as the plain arithmetic.
    #[test]
    fn the_same_bytes_as_the_plain_arithmetic() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for case in 0..120 {
            let [h, w] = match case % 3 {
                0 => [150, 150],
                1 => [37, 53],
                _ => [64, 101],
            };
            let (gx, gy, vig) = (
                rng.random_range(-0.3..0.3),
                rng.random_range(-0.3..0.3),
                rng.random_range(0.0..0.25),
            );
            let base = rng.random_range(150.0..262.0);
            let mut image: Vec<u8> = (0..3 * h * w)
                .map(|i| {
                    let (x, y) = (unit((i % w) as f64, w), unit((i / w % h) as f64, h));
                    let light = 1.0 + gx * x + gy * y - vig * (x * x + y * y);
                    (base * light + rng.random_range(-6.0..6.0)).clamp(0.0, 255.0) as u8
                })
                .collect();
            for _ in 0..rng.random_range(0..8) {
                let (r0, c0) = (rng.random_range(0..h), rng.random_range(0..w));
                let (dr, dc) = (rng.random_range(1..h / 3), rng.random_range(1..w / 3));
                let v: u8 = rng.random_range(0..200);
                for r in r0..(r0 + dr).min(h) {
                    for c in c0..(c0 + dc).min(w) {
                        image[(case % 3) * h * w + r * w + c] = v;
                    }
                }
            }
            let mut plain_out = image.clone();
            plain::flat_field(&mut plain_out, [3, h, w]);
            flat_field(&mut image, [3, h, w]);
            assert_eq!(image, plain_out, "case {case}: {h}x{w}");
        }
    }

    #[test]
    fn a_gradient_is_divided_out_and_white_is_left_alone() {
        let (h, w) = (60, 60);
        let mut white = vec![255u8; h * w];
        flat_field(&mut white, [1, h, w]);
        assert!(white.iter().all(|&v| v == 255));
        let mut lit: Vec<u8> = (0..h * w)
            .map(|i| (200.0 * (1.0 - 0.2 * (i / w) as f64 / h as f64)) as u8)
            .collect();
        flat_field(&mut lit, [1, h, w]);
        let (lo, hi) = (lit.iter().min().unwrap(), lit.iter().max().unwrap());
        assert!(*lo >= 245 && *hi >= 250, "{lo}..{hi}");
    }
}
