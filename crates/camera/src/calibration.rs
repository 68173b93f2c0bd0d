//! A camera's calibration: the pinhole intrinsics and lens distortion (OpenCV's model and
//! conventions), the camera's pose, and where the task's plane lies in the world.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{CameraError, Result};
use crate::frame::Frame;

/// The largest photograph side accepted, pixels.
pub const MAX_SIDE: usize = 16_384;

/// The largest calibration file read, bytes.
pub const MAX_FILE_BYTES: u64 = 1 << 20;

/// Pinhole intrinsics in pixels, OpenCV's convention: the centre of the top-left pixel is
/// `(0, 0)`, x to the right, y down.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Intrinsics {
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point, x (pixels).
    pub cx: f64,
    /// Principal point, y (pixels).
    pub cy: f64,
}

/// The camera's pose: a world point `p` is at `rotation · p + translation` in the camera's
/// frame (OpenCV's: x right, y down, z forward along the optical axis).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pose {
    /// World-to-camera rotation, row-major (a proper rotation: orthonormal, determinant 1).
    pub rotation: [[f64; 3]; 3],
    /// World-to-camera translation, in the world's length unit.
    pub translation: [f64; 3],
}

/// Where the task's 2-D frame lies in the world: task point `(u, v)` (task units: object
/// units for cutting, map units for pick-and-place) is the world point
/// `origin + u · x_axis + v · y_axis`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plane {
    /// World point of the task frame's `(0, 0)`.
    pub origin: [f64; 3],
    /// World vector of one task unit along the task's x.
    pub x_axis: [f64; 3],
    /// World vector of one task unit along the task's y.
    pub y_axis: [f64; 3],
}

/// A calibrated camera looking at a task's plane (the file `camera.json`).
///
/// ```
/// let calib = camera::Calibration::look_at(
///     [480, 640],
///     45.0,
///     [50.0, 50.0, 140.0],
///     [50.0, 50.0, 0.0],
///     [0.0, 1.0, 0.0],
///     camera::Plane { origin: [0.0; 3], x_axis: [1.0, 0.0, 0.0], y_axis: [0.0, 1.0, 0.0] },
/// );
/// calib.validate().unwrap();
/// // The point straight below the camera is at the principal point.
/// let [u, v] = calib.project([50.0, 50.0, 0.0]).unwrap();
/// assert!((u - 319.5).abs() < 1e-9 && (v - 239.5).abs() < 1e-9);
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    /// `[height, width]` of the photographs, pixels.
    pub image_size: [usize; 2],
    /// The pinhole intrinsics.
    pub intrinsics: Intrinsics,
    /// Lens distortion `[k1, k2, p1, p2, k3]` (OpenCV's order and model); zeros if absent.
    #[serde(default)]
    pub distortion: [f64; 5],
    /// The camera's pose in the world.
    pub pose: Pose,
    /// The task's plane in the world.
    pub plane: Plane,
}

fn bad(field: &str, problem: impl Into<String>) -> CameraError {
    CameraError::Calibration {
        field: field.to_string(),
        problem: problem.into(),
    }
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn normalized(a: [f64; 3]) -> [f64; 3] {
    let n = dot(a, a).sqrt();
    [a[0] / n, a[1] / n, a[2] / n]
}

impl Calibration {
    /// Reads and checks a calibration file: the error names the file and the field.
    pub fn load(path: &Path) -> Result<Calibration> {
        let calib: Calibration = fsio::read_json(path, MAX_FILE_BYTES)?;
        calib.validate().map_err(|e| e.in_file(path))?;
        Ok(calib)
    }

    /// A distortion-free camera of `image_size` (`[height, width]`) with a vertical field of
    /// view of `fovy_deg` at `eye`, looking at `target`, `up` pointing up in its image.
    pub fn look_at(
        image_size: [usize; 2],
        fovy_deg: f64,
        eye: [f64; 3],
        target: [f64; 3],
        up: [f64; 3],
        plane: Plane,
    ) -> Calibration {
        let [h, w] = image_size;
        let f = h as f64 / 2.0 / (fovy_deg.to_radians() / 2.0).tan();
        let forward = normalized([target[0] - eye[0], target[1] - eye[1], target[2] - eye[2]]);
        let right = normalized(cross(forward, up));
        let down = cross(forward, right);
        let rotation = [right, down, forward];
        let translation = [-dot(right, eye), -dot(down, eye), -dot(forward, eye)];
        Calibration {
            image_size,
            intrinsics: Intrinsics {
                fx: f,
                fy: f,
                cx: w as f64 / 2.0 - 0.5,
                cy: h as f64 / 2.0 - 0.5,
            },
            distortion: [0.0; 5],
            pose: Pose {
                rotation,
                translation,
            },
            plane,
        }
    }

    /// Checks every field: sizes within limits, finite numbers, positive focal lengths, a
    /// proper rotation, a plane of two independent axes in front of the camera.
    pub fn validate(&self) -> Result<()> {
        let [h, w] = self.image_size;
        if h == 0 || w == 0 || h > MAX_SIDE || w > MAX_SIDE {
            return Err(bad(
                "image_size",
                format!("[{h}, {w}]: each side must be 1 to {MAX_SIDE} pixels"),
            ));
        }
        let k = self.intrinsics;
        for (name, v) in [("fx", k.fx), ("fy", k.fy), ("cx", k.cx), ("cy", k.cy)] {
            if !v.is_finite() {
                return Err(bad(
                    &format!("intrinsics.{name}"),
                    format!("{v} is not finite"),
                ));
            }
        }
        if k.fx <= 0.0 || k.fy <= 0.0 {
            return Err(bad(
                "intrinsics.fx/fy",
                format!("focal lengths must be positive (got {}, {})", k.fx, k.fy),
            ));
        }
        if let Some(v) = self.distortion.iter().find(|v| !v.is_finite()) {
            return Err(bad("distortion", format!("{v} is not finite")));
        }
        self.validate_pose()?;
        self.validate_plane()
    }

    fn validate_pose(&self) -> Result<()> {
        let r = self.pose.rotation;
        if r.iter()
            .flatten()
            .chain(&self.pose.translation)
            .any(|v| !v.is_finite())
        {
            return Err(bad("pose", "every value must be finite"));
        }
        for i in 0..3 {
            for j in 0..3 {
                let want = if i == j { 1.0 } else { 0.0 };
                if (dot(r[i], r[j]) - want).abs() > 1e-4 {
                    return Err(bad(
                        "pose.rotation",
                        format!("rows {i} and {j} are not orthonormal (R·Rᵀ must be the identity)"),
                    ));
                }
            }
        }
        if dot(cross(r[0], r[1]), r[2]) < 0.0 {
            return Err(bad(
                "pose.rotation",
                "determinant -1: a reflection, not a rotation",
            ));
        }
        Ok(())
    }

    fn validate_plane(&self) -> Result<()> {
        let p = self.plane;
        if [p.origin, p.x_axis, p.y_axis]
            .iter()
            .flatten()
            .any(|v| !v.is_finite())
        {
            return Err(bad("plane", "every value must be finite"));
        }
        let (xx, yy) = (dot(p.x_axis, p.x_axis), dot(p.y_axis, p.y_axis));
        let c = cross(p.x_axis, p.y_axis);
        if xx == 0.0 || yy == 0.0 || dot(c, c) <= 1e-12 * xx * yy {
            return Err(bad(
                "plane.x_axis/y_axis",
                "the axes must be non-zero and not parallel",
            ));
        }
        Ok(())
    }

    /// The world point `p` in the camera's frame.
    pub fn to_camera(&self, p: [f64; 3]) -> [f64; 3] {
        let r = self.pose.rotation;
        let t = self.pose.translation;
        [
            dot(r[0], p) + t[0],
            dot(r[1], p) + t[1],
            dot(r[2], p) + t[2],
        ]
    }

    /// The world point of task point `(u, v)` on the plane.
    pub fn on_plane(&self, [u, v]: [f64; 2]) -> [f64; 3] {
        let p = self.plane;
        std::array::from_fn(|k| p.origin[k] + u * p.x_axis[k] + v * p.y_axis[k])
    }

    /// Pixel of a point in the camera's frame (lens distortion applied); `None` behind the
    /// camera.
    pub fn camera_to_pixel(&self, c: [f64; 3]) -> Option<[f64; 2]> {
        if c[2] <= 1e-12 || !c.iter().all(|v| v.is_finite()) {
            return None;
        }
        let (x, y) = (c[0] / c[2], c[1] / c[2]);
        let [k1, k2, p1, p2, k3] = self.distortion;
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        let k = self.intrinsics;
        Some([k.fx * xd + k.cx, k.fy * yd + k.cy])
    }

    /// The same camera with its plane moved `depth` task units (one unit: the length of the
    /// plane's x axis) away from the camera, along the plane's normal: for pick-and-place,
    /// the table under the blocks' tops (`depth` = the block's height).
    ///
    /// ```
    /// let calib = camera::Calibration::look_at(
    ///     [480, 640], 45.0, [0.5, 0.5, 1.4], [0.5, 0.5, 0.0], [0.0, 1.0, 0.0],
    ///     camera::Plane { origin: [0.0, 0.0, 0.06], x_axis: [0.01, 0.0, 0.0], y_axis: [0.0, 0.01, 0.0] },
    /// );
    /// let table = calib.plane_below(6.0);
    /// assert!((table.plane.origin[2] - 0.0).abs() < 1e-12);
    /// ```
    pub fn plane_below(&self, depth: f64) -> Calibration {
        let p = self.plane;
        let n = cross(p.x_axis, p.y_axis);
        let norm = dot(n, n).sqrt().max(f64::MIN_POSITIVE);
        let unit = dot(p.x_axis, p.x_axis).sqrt();
        // The camera's centre in the world: -R^T t.
        let r = self.pose.rotation;
        let t = self.pose.translation;
        let centre: [f64; 3] =
            std::array::from_fn(|j| -(0..3).map(|i| r[i][j] * t[i]).sum::<f64>());
        let to_camera: [f64; 3] = std::array::from_fn(|i| centre[i] - p.origin[i]);
        let away = if dot(n, to_camera) > 0.0 { -1.0 } else { 1.0 };
        let mut out = self.clone();
        out.plane.origin = std::array::from_fn(|i| p.origin[i] + away * depth * unit * n[i] / norm);
        out
    }

    /// Pixel `(x, y)` of world point `p` in the photograph; `None` behind the camera.
    pub fn project(&self, p: [f64; 3]) -> Option<[f64; 2]> {
        self.camera_to_pixel(self.to_camera(p))
    }

    /// The homography from the canonical image's pixels (`frame`) to the photograph's pixels
    /// without lens distortion, row-major: `[x, y, 1] ~ H · [col, row, 1]`, both in OpenCV's
    /// pixel convention (the top-left pixel's centre at `(0, 0)`).
    pub fn homography(&self, frame: &Frame) -> [[f64; 3]; 3] {
        let a = self.plane_to_camera(frame);
        let k = self.intrinsics;
        let kk = [[k.fx, 0.0, k.cx], [0.0, k.fy, k.cy], [0.0, 0.0, 1.0]];
        std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|m| kk[i][m] * a[m][j]).sum()))
    }

    /// The map from canonical pixels `[col, row, 1]` to the camera frame, row-major.
    pub(crate) fn plane_to_camera(&self, frame: &Frame) -> [[f64; 3]; 3] {
        let r = self.pose.rotation;
        let rot = |v: [f64; 3]| [dot(r[0], v), dot(r[1], v), dot(r[2], v)];
        let p = self.plane;
        // Canonical pixel (col, row) is task point origin + (col + 0.5, row + 0.5) * scale.
        let [su, sv] = frame.units_per_pixel;
        let [u0, v0] = [frame.origin[0] + 0.5 * su, frame.origin[1] + 0.5 * sv];
        let cu = rot(p.x_axis.map(|v| v * su));
        let cv = rot(p.y_axis.map(|v| v * sv));
        let c0 = self.to_camera(self.on_plane([u0, v0]));
        std::array::from_fn(|i| [cu[i], cv[i], c0[i]])
    }

    /// Checks that the whole canonical window of `frame` lies in front of the camera and
    /// inside the photograph; the error names the corner that does not.
    pub fn check_view(&self, frame: &Frame) -> Result<()> {
        let [h, w] = self.image_size;
        let [fh, fw] = frame.size;
        for (name, col, row) in [
            ("top-left", 0.0, 0.0),
            ("top-right", fw as f64, 0.0),
            ("bottom-left", 0.0, fh as f64),
            ("bottom-right", fw as f64, fh as f64),
        ] {
            let task = frame.task_point([col - 0.5, row - 0.5]);
            let seen = self.project(self.on_plane(task));
            let inside = seen.is_some_and(|[x, y]| {
                x >= -0.5 && y >= -0.5 && x <= w as f64 - 0.5 && y <= h as f64 - 0.5
            });
            if !inside {
                let at = match seen {
                    Some([x, y]) => format!("pixel ({x:.1}, {y:.1}) of a {w}x{h} photograph"),
                    None => "behind the camera".to_string(),
                };
                return Err(CameraError::NotInView(format!(
                    "the {name} corner of the task's frame (task point ({:.3}, {:.3})) is {at}",
                    task[0], task[1]
                )));
            }
        }
        Ok(())
    }
}
