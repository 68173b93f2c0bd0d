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

impl Tiles {
    fn of(plane: &[u8], [h, w]: [usize; 2]) -> Tiles {
        let (rows, cols) = (h.div_ceil(TILE), w.div_ceil(TILE));
        let mut max = vec![0u8; rows * cols];
        for (r, line) in plane.chunks(w).enumerate() {
            let row = &mut max[(r / TILE) * cols..(r / TILE + 1) * cols];
            for (c, &v) in line.iter().enumerate() {
                row[c / TILE] = row[c / TILE].max(v);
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
        let mut sorted = self.level.clone();
        sorted.sort_by(f64::total_cmp);
        if sorted[sorted.len() / 2] < MIN_LEVEL {
            return None;
        }
        let mut keep = vec![true; self.level.len()];
        let mut coef = self.solve(&keep)?;
        for _ in 0..ROUNDS {
            let resid: Vec<f64> = (0..self.level.len())
                .map(|k| self.level[k] - basis(self.at[k]).dot(&coef))
                .collect();
            let mut spread: Vec<f64> = (0..resid.len())
                .filter(|&k| keep[k])
                .map(|k| resid[k].abs())
                .collect();
            spread.sort_by(f64::total_cmp);
            let sigma = 1.4826 * spread.get(spread.len() / 2).copied().unwrap_or(0.0);
            let floor = -(3.0 * sigma).max(6.0);
            keep = resid.iter().map(|&r| r >= floor).collect();
            coef = self.solve(&keep)?;
        }
        Some(coef)
    }

    fn solve(&self, keep: &[bool]) -> Option<Vector6<f64>> {
        let mut a = Matrix6::<f64>::zeros();
        let mut b = Vector6::<f64>::zeros();
        let mut n = 0;
        for k in (0..self.level.len()).filter(|&k| keep[k]) {
            let f = basis(self.at[k]);
            a += f * f.transpose();
            b += f * self.level[k];
            n += 1;
        }
        if n < 12 {
            return None;
        }
        a.lu().solve(&b)
    }
}

fn correct(plane: &mut [u8], coef: &Vector6<f64>, [h, w]: [usize; 2]) {
    let xs: Vec<f64> = (0..w).map(|c| unit(c as f64, w)).collect();
    for (r, line) in plane.chunks_mut(w).enumerate().take(h) {
        let y = unit(r as f64, h);
        for (v, &x) in line.iter_mut().zip(&xs) {
            let level = basis([x, y]).dot(coef).max(MIN_LEVEL);
            if level < 255.0 {
                *v = (f64::from(*v) * 255.0 / level).round().min(255.0) as u8;
            }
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
