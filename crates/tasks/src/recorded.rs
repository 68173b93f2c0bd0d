//! Recorded demonstrations as a world: the scenes `dsdnet import` makes from recordings, an
//! optional camera to draw motions over their images, and the 3-D cutting judge.
//!
//! A recorded scene cannot be generated or re-rendered: its image and motion come from the
//! recording. What it keeps is what evaluation needs later: the segment paths (pauses removed),
//! and, when the recording came with a description of the object (`<stem>.json`), the cut
//! sites that the judge scores a motion against.

use serde::{Deserialize, Serialize};

use crate::raster::{Canvas, Rgb};
use crate::{expect_dofs, Judgement, Positions, TaskError};

/// The settings of a dataset of recordings (nothing is random: they are fixed by the files).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RecordedWorld {
    /// Degrees of freedom of the recordings.
    pub n_dofs: usize,
    /// Column names of the recordings' position columns.
    pub dof_names: Vec<String>,
    /// `[C, H, W]` of the images (all recordings share it).
    pub image_shape: [usize; 3],
    /// M: the segment slots of every label.
    pub max_segments: usize,
    /// How world positions map to image pixels, when the recordings came with a `camera.json`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<Camera>,
}

/// A pinhole-free oblique camera: x runs along image columns; y (depth, away from the camera)
/// and z (up) both move a point up the image, by `sin` and `cos` of the elevation. Enough to
/// draw a 3-DoF knife path over a table-top image so that a human can read it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    /// The world point at the image centre, metres.
    pub center: [f64; 3],
    /// Metres per pixel of the input image.
    pub metres_per_pixel: f64,
    /// Angle of the view above the table plane, degrees (90 = straight down).
    pub elevation_deg: f64,
    /// `[H, W]` of the input image.
    pub image_size: [usize; 2],
}

impl Camera {
    /// Pixel `(col, row)` of a world point `(x, y, z)`.
    pub fn project(&self, p: [f64; 3]) -> [f64; 2] {
        let e = self.elevation_deg.to_radians();
        let [h, w] = self.image_size;
        let up = (p[1] - self.center[1]) * e.sin() + (p[2] - self.center[2]) * e.cos();
        [
            w as f64 / 2.0 + (p[0] - self.center[0]) / self.metres_per_pixel,
            h as f64 / 2.0 - up / self.metres_per_pixel,
        ]
    }
}

/// Where an object is to be cut: every cut's `(x, y)` on the table, the object's top and the
/// table height (z, metres). Cuts run along x; the knife goes down in z.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CutSite {
    /// Each cut's (x, y) on the table, metres.
    pub cuts: Vec<[f64; 2]>,
    /// Height of the object's top surface.
    pub top: f64,
    /// Height of the table: a cut is through when the knife gets down to it.
    pub bottom: f64,
    /// Distance between neighbouring cuts (the judge's position tolerance is a fraction of it).
    pub spacing: f64,
}

/// The 3-D cutting judge: the 2-D rule in the x-z plane of the cut site.
///
/// Walking the motion in time, the knife is *lifted* once it is higher than the object's top
/// by `clearance`. Each time it then *enters* the bottom (`z <= bottom + depth_tolerance`),
/// the cut nearest to the entry point on the table plane is done if it lies within
/// `position_fraction` of the spacing. One stroke serves one cut. Rate = cuts done / cuts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cut3dJudge {
    /// Metres above the table that count as through (the demonstrations stop about 1 mm above
    /// it, and marker noise is about 1 mm).
    pub depth_tolerance: f64,
    /// How far from the cut the knife may enter the bottom, as a fraction of the spacing.
    pub position_fraction: f64,
    /// How far above the object the knife must rise between cuts, metres.
    pub clearance: f64,
}

impl Default for Cut3dJudge {
    fn default() -> Self {
        Cut3dJudge {
            depth_tolerance: 0.003,
            position_fraction: 0.5,
            clearance: 0.0,
        }
    }
}

/// One imported demonstration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RecordedScene {
    /// The file stem the recording came from.
    pub name: String,
    /// Degrees of freedom of the recording.
    pub n_dofs: usize,
    /// Each segment's positions (row-major, uniform in time), pauses removed.
    pub segments: Vec<Vec<f64>>,
    /// The object to cut, when the recording described it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cutting: Option<CutSite>,
    /// How world positions map to the image's pixels, when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<Camera>,
}

impl RecordedScene {
    /// Judges the cuts of the site; a recording without a site has nothing to judge.
    pub fn judge(&self, motion: Positions, judge: &Cut3dJudge) -> Result<Judgement, TaskError> {
        let d = self.n_dofs;
        let motion = expect_dofs(motion, d)?;
        let Some(site) = &self.cutting else {
            return Ok(Judgement { passed: Vec::new() });
        };
        if d != 3 {
            return Err(TaskError::WrongDofs {
                expected: 3,
                found: d,
            });
        }
        let mut passed = vec![false; site.cuts.len()];
        if motion.iter().any(|v| !v.is_finite()) {
            return Ok(Judgement { passed });
        }
        let tol = judge.position_fraction * site.spacing;
        let (mut lifted, mut at_depth) = (false, false);
        for p in motion.chunks_exact(3) {
            if p[2] <= site.bottom + judge.depth_tolerance {
                if !at_depth && lifted {
                    let nearest = site
                        .cuts
                        .iter()
                        .enumerate()
                        .map(|(j, c)| (j, (p[0] - c[0]).hypot(p[1] - c[1])))
                        .min_by(|a, b| a.1.total_cmp(&b.1));
                    if let Some((j, dist)) = nearest {
                        if dist <= tol {
                            passed[j] = true;
                        }
                    }
                }
                lifted = false;
                at_depth = true;
            } else {
                at_depth = false;
                if p[2] > site.top + judge.clearance {
                    lifted = true;
                }
            }
        }
        Ok(Judgement { passed })
    }

    /// Draws a motion over a canvas of this recording's image (nothing for a motion of other
    /// DoFs than the recording's).
    pub fn draw(&self, canvas: &mut Canvas, motion: Positions, color: Rgb) {
        let reference: Vec<f64> = self.segments.concat();
        let reference = Positions::new(&reference, self.n_dofs).ok();
        if motion.dofs() == self.n_dofs {
            draw_motion(self.camera.as_ref(), reference, canvas, motion, color);
        }
    }
}

/// Draws a motion over a recording's image: through the camera when there is one, else the
/// first and last DoF fitted into the image by the bounds of `reference` (a side view; the
/// motion's own bounds without one, or where it has other DoFs).
pub fn draw_motion(
    camera: Option<&Camera>,
    reference: Option<Positions>,
    canvas: &mut Canvas,
    motion: Positions,
    color: Rgb,
) {
    let n_dofs = motion.dofs();
    let px: Vec<[f64; 2]> = match camera {
        Some(c) if n_dofs == 3 => motion
            .rows()
            .map(|p| c.project([p[0], p[1], p[2]]))
            .collect(),
        _ => {
            let (a, b) = (0, n_dofs - 1);
            let bounds = |k: usize| {
                let src = reference
                    .filter(|r| r.dofs() == n_dofs && !r.is_empty())
                    .unwrap_or(motion);
                src.rows()
                    .map(|p| p[k])
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                        (lo.min(v), hi.max(v))
                    })
            };
            let ((xa, xb), (ya, yb)) = (bounds(a), bounds(b));
            let [w, h] = canvas.base_size();
            let span = ((xb - xa).max(yb - ya)).max(1e-9) * 1.2;
            let s = (w.min(h) as f64) / span;
            let (cx, cy) = ((xa + xb) / 2.0, (ya + yb) / 2.0);
            motion
                .rows()
                .map(|p| {
                    [
                        w as f64 / 2.0 + (p[a] - cx) * s,
                        h as f64 / 2.0 - (p[b] - cy) * s,
                    ]
                })
                .collect()
        }
    };
    canvas.polyline(&px, color, 2.0, false);
    if let Some(first) = px.first() {
        canvas.dot(*first, 4.0, color);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(y: &[f64]) -> Positions<'_> {
        Positions::new(y, 3).unwrap()
    }

    fn scene() -> RecordedScene {
        RecordedScene {
            name: "demo".into(),
            n_dofs: 3,
            segments: vec![],
            cutting: Some(CutSite {
                cuts: vec![[0.0, 0.0], [0.03, 0.0]],
                top: 0.04,
                bottom: 0.0,
                spacing: 0.03,
            }),
            camera: None,
        }
    }

    fn path(points: &[[f64; 3]]) -> Vec<f64> {
        // Dense straight lines between the points, 20 steps each.
        let mut out = Vec::new();
        for w in points.windows(2) {
            for i in 0..20 {
                let t = i as f64 / 20.0;
                out.extend((0..3).map(|k| w[0][k] + t * (w[1][k] - w[0][k])));
            }
        }
        out.extend(points.last().unwrap());
        out
    }

    #[test]
    fn two_lifted_strokes_cut_both_and_dragging_cuts_one() {
        let s = scene();
        let j = Cut3dJudge::default();
        let good = path(&[
            [0.0, 0.0, 0.06],
            [0.0, 0.0, 0.001],
            [0.0, 0.0, 0.06],
            [0.03, 0.0, 0.06],
            [0.03, 0.0, 0.001],
        ]);
        assert_eq!(s.judge(p(&good), &j).unwrap().passed, vec![true, true]);
        // Along the bottom to the second cut: no lift, so only the first cut.
        let drag = path(&[[0.0, 0.0, 0.06], [0.0, 0.0, 0.001], [0.03, 0.0, 0.001]]);
        assert_eq!(s.judge(p(&drag), &j).unwrap().passed, vec![true, false]);
        // Rising only to the object's top (not above it) between the cuts.
        let low = path(&[
            [0.0, 0.0, 0.06],
            [0.0, 0.0, 0.001],
            [0.03, 0.0, 0.039],
            [0.03, 0.0, 0.001],
        ]);
        assert_eq!(s.judge(p(&low), &j).unwrap().passed, vec![true, false]);
        // Stopping 5 mm above the table cuts nothing.
        let short = path(&[[0.0, 0.0, 0.06], [0.0, 0.0, 0.005]]);
        assert_eq!(s.judge(p(&short), &j).unwrap().passed, vec![false, false]);
        // Off to the side by more than half the spacing.
        let off = path(&[[0.0, 0.02, 0.06], [0.0, 0.02, 0.001]]);
        assert_eq!(s.judge(p(&off), &j).unwrap().passed, vec![false, false]);
    }

    #[test]
    fn shapes_are_checked_and_no_site_judges_nothing() {
        let mut s = scene();
        let j = Cut3dJudge::default();
        let two = Positions::new(&[0.0; 4], 2).unwrap();
        let wrong = TaskError::WrongDofs {
            expected: 3,
            found: 2,
        };
        assert_eq!(s.judge(two, &j), Err(wrong));
        s.cutting = None;
        assert_eq!(s.judge(p(&[0.0; 6]), &j).unwrap().total(), 0);
    }

    #[test]
    fn camera_puts_the_centre_in_the_middle_and_height_upwards() {
        let c = Camera {
            center: [0.0, 0.0, 0.0],
            metres_per_pixel: 0.002,
            elevation_deg: 60.0,
            image_size: [100, 100],
        };
        assert_eq!(c.project([0.0, 0.0, 0.0]), [50.0, 50.0]);
        let up = c.project([0.0, 0.0, 0.02]);
        assert!((up[1] - 45.0).abs() < 1e-9, "{up:?}");
        assert!((c.project([0.02, 0.0, 0.0])[0] - 60.0).abs() < 1e-9);
    }
}
