//! What a camera's light and mounting bring to a view that a drawing has not: light falling
//! off across the table, a lens's vignetting, soft shadows beside the objects, and a camera
//! pitched off straight (keystone). Each works on a `channels x height x width` image in
//! place, channels first.

use image::{GrayImage, Luma};
use imageproc::geometric_transformations::{warp, Border, Interpolation, Projection};

/// Light falling off linearly by `strength` (0.3: 30 % darker) from one side of the image to
/// the other, along the direction `angle` (radians; 0 darkens towards the right).
pub fn gradient(image: &mut [u8], [c, h, w]: [usize; 3], strength: f64, angle: f64) {
    let (dx, dy) = (angle.cos(), angle.sin());
    let (cx, cy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
    // The projection's range over the image, so the darkening spans exactly `strength`.
    let reach = (cx * dx.abs() + cy * dy.abs()).max(1e-9);
    scale_by(image, [c, h, w], |r, col| {
        let t = ((col as f64 - cx) * dx + (r as f64 - cy) * dy) / reach; // -1 .. 1
        1.0 - strength * (t + 1.0) / 2.0
    });
}

/// A lens's vignetting: `strength` (0.2: 20 % darker) at the corners, falling off with the
/// square of the distance from the centre.
pub fn vignette(image: &mut [u8], [c, h, w]: [usize; 3], strength: f64) {
    let (cx, cy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
    let corner = (cx * cx + cy * cy).max(1e-9);
    scale_by(image, [c, h, w], |r, col| {
        let (x, y) = (col as f64 - cx, r as f64 - cy);
        1.0 - strength * (x * x + y * y) / corner
    });
}

fn scale_by(image: &mut [u8], [c, h, w]: [usize; 3], factor: impl Fn(usize, usize) -> f64) {
    let factors: Vec<f64> = (0..h * w).map(|i| factor(i / w, i % w)).collect();
    for plane in image.chunks_mut(h * w).take(c) {
        for (v, f) in plane.iter_mut().zip(&factors) {
            *v = (*v as f64 * f).round().clamp(0.0, 255.0) as u8;
        }
    }
}

/// The per-channel median bytes of an image (its background).
pub fn background(image: &[u8], [c, h, w]: [usize; 3]) -> Vec<u8> {
    image
        .chunks(h * w)
        .take(c)
        .map(|plane| {
            let mut counts = [0usize; 256];
            plane.iter().for_each(|&v| counts[v as usize] += 1);
            let half = plane.len().div_ceil(2);
            let mut seen = 0;
            (0..256)
                .find(|&v| {
                    seen += counts[v];
                    seen >= half
                })
                .unwrap_or(255) as u8
        })
        .collect()
}

/// Soft shadows beside the objects: every pixel that differs from the background by more
/// than 40 grey levels in some channel casts a shadow `offset` pixels away (`[dx, dy]`),
/// blurred by `softness` pixels, that darkens the background by up to `darkness`.
pub fn shadows(
    image: &mut [u8],
    [c, h, w]: [usize; 3],
    offset: [f64; 2],
    darkness: f64,
    softness: f32,
) {
    let bg = background(image, [c, h, w]);
    let object: Vec<bool> = (0..h * w)
        .map(|i| (0..c).any(|k| (image[k * h * w + i] as i32 - bg[k] as i32).abs() > 40))
        .collect();
    let (ox, oy) = (offset[0].round() as isize, offset[1].round() as isize);
    let cast = GrayImage::from_fn(w as u32, h as u32, |x, y| {
        let (sx, sy) = (x as isize - ox, y as isize - oy);
        let inside = sx >= 0 && sy >= 0 && (sx as usize) < w && (sy as usize) < h;
        Luma([if inside && object[sy as usize * w + sx as usize] {
            255
        } else {
            0
        }])
    });
    let soft = image::imageops::blur(&cast, softness);
    for plane in image.chunks_mut(h * w).take(c) {
        for (i, v) in plane.iter_mut().enumerate() {
            if !object[i] {
                let s = soft.as_raw()[i] as f64 / 255.0;
                *v = (*v as f64 * (1.0 - darkness * s)).round() as u8;
            }
        }
    }
}

/// The view of a camera pitched by `degrees` about an axis in the image plane at `axis`
/// radians (0: about the horizontal axis), with a field of view of `fov_deg` across the
/// image; re-centred so that the image centre stays where it was (keystone only). What comes
/// into view from outside is the background.
pub fn pitch(image: &mut [u8], [c, h, w]: [usize; 3], degrees: f64, axis: f64, fov_deg: f64) {
    let Some(projection) = keystone([h, w], degrees, axis, fov_deg) else {
        return;
    };
    let bg = background(image, [c, h, w]);
    for (plane, &fill) in image.chunks_mut(h * w).take(c).zip(&bg) {
        let Some(grey) = GrayImage::from_raw(w as u32, h as u32, plane.to_vec()) else {
            return;
        };
        let out = warp(
            &grey,
            projection,
            Interpolation::Bilinear,
            Border::Constant(Luma([fill])),
        );
        plane.copy_from_slice(out.as_raw());
    }
}

/// The homography of a camera turned by `degrees` about an image-plane axis, re-centred.
fn keystone([h, w]: [usize; 2], degrees: f64, axis: f64, fov_deg: f64) -> Option<Projection> {
    let f = w.max(h) as f64 / 2.0 / (fov_deg.to_radians() / 2.0).tan();
    let (cx, cy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
    let (t, a) = (degrees.to_radians(), [axis.cos(), axis.sin(), 0.0]);
    // Rodrigues' rotation about unit axis `a` by `t`.
    let (s, co) = (t.sin(), t.cos());
    let r: [[f64; 3]; 3] = std::array::from_fn(|i| {
        std::array::from_fn(|j| {
            let k = [[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]];
            let kk: f64 = (0..3).map(|m| k[i][m] * k[m][j]).sum();
            (i == j) as u8 as f64 + s * k[i][j] + (1.0 - co) * kk
        })
    });
    let kmat = [[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]];
    let kinv = [
        [1.0 / f, 0.0, -cx / f],
        [0.0, 1.0 / f, -cy / f],
        [0.0, 0.0, 1.0],
    ];
    let mul = |a: [[f64; 3]; 3], b: [[f64; 3]; 3]| -> [[f64; 3]; 3] {
        std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|m| a[i][m] * b[m][j]).sum()))
    };
    let hm = mul(kmat, mul(r, kinv));
    let centre = [cx, cy, 1.0];
    let moved: [f64; 3] = std::array::from_fn(|i| (0..3).map(|j| hm[i][j] * centre[j]).sum());
    let (mx, my) = (moved[0] / moved[2], moved[1] / moved[2]);
    let shift = [[1.0, 0.0, cx - mx], [0.0, 1.0, cy - my], [0.0, 0.0, 1.0]];
    let m = mul(shift, hm);
    let flat: [f32; 9] = std::array::from_fn(|k| m[k / 3][k % 3] as f32);
    Projection::from_matrix(flat)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradient_and_vignette_darken_by_their_strength() {
        let shape = [1, 50, 50];
        let mut img = vec![200u8; 2500];
        gradient(&mut img, shape, 0.3, 0.0);
        assert_eq!(img[25 * 50], 200);
        assert_eq!(img[25 * 50 + 49], 140);
        let mut img = vec![200u8; 2500];
        vignette(&mut img, shape, 0.2);
        assert_eq!(img[0], 160);
        assert!(img[25 * 50 + 25] >= 199);
    }

    #[test]
    fn shadows_fall_beside_objects_and_pitch_keeps_the_centre() {
        let shape = [1, 40, 40];
        let mut img = vec![250u8; 1600];
        for r in 15..20 {
            for c in 15..20 {
                img[r * 40 + c] = 20;
            }
        }
        let clean = img.clone();
        shadows(&mut img, shape, [3.0, 3.0], 0.4, 1.0);
        assert!(
            img[21 * 40 + 21] < 230,
            "shadow below right: {}",
            img[21 * 40 + 21]
        );
        assert_eq!(img[5 * 40 + 5], 250);
        assert_eq!(img[17 * 40 + 17], 20);
        let mut tilted = clean.clone();
        pitch(&mut tilted, shape, 5.0, 0.0, 45.0);
        assert_eq!(tilted[17 * 40 + 17], 20);
        assert_ne!(tilted, clean);
    }
}
