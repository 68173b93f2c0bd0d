//! The canonical frame of a task's image: which task point each pixel of the image the
//! network reads shows.

use serde::{Deserialize, Serialize};
use tasks::TaskKind;

use crate::error::{CameraError, Result};

/// A task's canonical image: `size` pixels, the task point at the top-left corner of the
/// top-left pixel, and the task units each pixel spans along the image's x (columns) and y
/// (rows; negative where the task's y points up).
///
/// ```
/// let frame = camera::Frame::of(tasks::TaskKind::PickplaceRandom).unwrap();
/// assert_eq!(frame.size, [150, 150]);
/// // The centre of the top-left pixel shows map point (1/3, 99 2/3).
/// let [x, y] = frame.task_point([0.0, 0.0]);
/// assert!((x - 1.0 / 3.0).abs() < 1e-12 && (y - (100.0 - 1.0 / 3.0)).abs() < 1e-12);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// `[height, width]`, pixels.
    pub size: [usize; 2],
    /// Task point at the image's top-left corner.
    pub origin: [f64; 2],
    /// Task units per pixel along columns and rows.
    pub units_per_pixel: [f64; 2],
    /// Grey (1) or colour (3) channels.
    pub channels: usize,
}

impl Frame {
    /// The frame the task's drawings are made in (the training images).
    pub fn of(task: TaskKind) -> Result<Frame> {
        use tasks::{cutting, pickplace};
        match task {
            TaskKind::Cutting => {
                let [lo, hi] = cutting::WINDOW;
                let s = (hi - lo) / cutting::IMAGE_SIZE as f64;
                Ok(Frame {
                    size: [cutting::IMAGE_SIZE; 2],
                    origin: [lo, hi],
                    units_per_pixel: [s, -s],
                    channels: 1,
                })
            }
            TaskKind::PickplaceFixed | TaskKind::PickplaceRandom => {
                let s = pickplace::MAP_SIZE / pickplace::IMAGE_SIZE as f64;
                Ok(Frame {
                    size: [pickplace::IMAGE_SIZE; 2],
                    origin: [0.0, pickplace::MAP_SIZE],
                    units_per_pixel: [s, -s],
                    channels: 3,
                })
            }
            TaskKind::Recorded => Err(CameraError::Unsupported(
                "recorded tasks have no canonical frame: their images are the camera's own".into(),
            )),
        }
    }

    /// The task point at canonical pixel `(col, row)` (OpenCV's convention: the centre of the
    /// top-left pixel is `(0, 0)`).
    pub fn task_point(&self, [col, row]: [f64; 2]) -> [f64; 2] {
        [
            self.origin[0] + (col + 0.5) * self.units_per_pixel[0],
            self.origin[1] + (row + 0.5) * self.units_per_pixel[1],
        ]
    }

    /// The canonical pixel `(col, row)` of task point `(x, y)` (the inverse of
    /// [`Frame::task_point`]).
    pub fn pixel(&self, [x, y]: [f64; 2]) -> [f64; 2] {
        [
            (x - self.origin[0]) / self.units_per_pixel[0] - 0.5,
            (y - self.origin[1]) / self.units_per_pixel[1] - 0.5,
        ]
    }
}
