//! Object cutting (2 DoF: x right-left, y up-down, object units): a random polygon object,
//! its image, the authors' cutting motion and an automatic judge of each cut.
//!
//! Geometry and constants follow the authors' September 2022 generator (reference §5.1):
//! base shape `(0.25,0) (0,0) (0,h1) (1,h2) (1,0) (0.75,0)` with `h1, h2 ~ 0.5 + U/2`, one
//! random shift, Chaikin smoothing and jitter for the image only, and cuts every 0.2 units.
//! Unlike the authors, the jittered outline keeps the planned width by default
//! ([`CuttingConfig::image_keeps_width`]), so the image decides the cut count.

use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};
use tiny_skia::{FillRule, Pixmap};

use crate::geometry::{bounds, chaikin, contains, py_floordiv, top_at, top_over, Point};
use crate::raster::{fill_polygon, Canvas, Image, Rgb};
use crate::{expect_dofs, Judgement, Positions, TaskError};

/// The image window `[-0.1, 1.6]` on both axes (the authors' axis limits).
pub const WINDOW: [f64; 2] = [-0.1, 1.6];
/// Image side in pixels (one grey channel).
pub const IMAGE_SIZE: usize = 100;

names::value_enum! {
    /// How high the knife travels between cuts.
    #[derive(Default)]
    pub enum LiftRule : "lift rule" {
        /// The authors' dataset generator: `lift` above a straight line from the left top to the
        /// right top, rising by `(h_r - h_l) / cuts` per cut.
        #[default]
        Authors,
        /// The paper's description: `lift` above the highest point of the object between the two
        /// cuts a traverse joins (the "highest horizontally-closest" point).
        HighestClosest,
    }
}

/// Generator settings of the cutting world (defaults: the authors' values).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CuttingConfig {
    /// Distance between cuts.
    pub spacing: f64,
    /// Clearance of the knife above the object between cuts.
    pub lift: f64,
    /// Margin kept free at the object's sides (half on each side).
    pub side_padding: f64,
    /// Most cuts of a scene after the initial one; the motion has `2 * max_cuts + 1` segments.
    pub max_cuts: usize,
    /// How high the knife travels between cuts.
    pub lift_rule: LiftRule,
    /// Random shift of the base shape, as a fraction of its extent per axis.
    pub shift_magnitude: [f64; 2],
    /// Stretch the jittered image outline back to the planned width, so the drawn object
    /// spans exactly the width the cuts are planned on. The authors' generator does not
    /// (reference §7.3 #11): its image can be up to 2 % wider or narrower than the plan, and
    /// the count, which follows from the planned width, then cannot be read from the image
    /// on about 2 % of scenes. `false` is the authors' behaviour (and what a manifest without
    /// the field means).
    #[serde(default)]
    pub image_keeps_width: bool,
}

impl Default for CuttingConfig {
    fn default() -> Self {
        CuttingConfig {
            spacing: 0.2,
            lift: 0.2,
            side_padding: 0.05,
            // int(1.5 // 0.2)
            max_cuts: 7,
            lift_rule: LiftRule::Authors,
            shift_magnitude: [1.0, 0.5],
            image_keeps_width: true,
        }
    }
}

impl CuttingConfig {
    /// M, the segments every motion label has (real ones first).
    pub fn max_segments(&self) -> usize {
        2 * self.max_cuts + 1
    }
}

/// One cutting scene: the object, its image outline and the reference cutting motion.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CuttingScene {
    /// The object the motion is planned on (the shifted base shape).
    pub shape: Vec<Point>,
    /// The outline that is drawn and judged (smoothed and jittered; the real object).
    pub image_shape: Vec<Point>,
    /// The object's width (its left side is at x = 0).
    pub width: f64,
    /// Height of the object's top at its left side.
    pub top_left: f64,
    /// Height of the object's top at its right side.
    pub top_right: f64,
    /// x of every real down-cut, left to right (the initial cut included).
    pub cut_x: Vec<f64>,
    /// The polyline of every segment, `2 * max_cuts + 1` of them; the first `num_segments`
    /// are the motion, the rest continue the pattern past the object (the authors' labels).
    pub segments: Vec<Vec<Point>>,
    /// n, the segments of the motion: `2 * cuts - 1`.
    pub num_segments: usize,
}

/// Draws one scene: the object (the authors' `randomize_size`), its image outline
/// (`randomize_shape`) and the cutting motion planned on the object.
pub fn generate<R: Rng + ?Sized>(rng: &mut R, config: &CuttingConfig) -> CuttingScene {
    let shape = random_object(rng, config);
    let (slo, shi) = bounds(&shape);
    let width = shi[0];
    let top_of = |x: f64| {
        shape
            .iter()
            .filter(|p| p[0] == x)
            .map(|p| p[1])
            .fold(0.0, f64::max)
    };
    let (top_left, top_right) = (top_of(slo[0]), top_of(shi[0]));
    let image_shape = image_outline(rng, &shape, width, config);
    let (segments, cut_x) = cutting_motion(&shape, width, top_left, top_right, config);
    CuttingScene {
        num_segments: 2 * (cut_x.len() - 1) + 1,
        shape,
        image_shape,
        width,
        top_left,
        top_right,
        cut_x,
        segments,
    }
}

/// The authors' `randomize_size`: the base shape with random side heights, shifted once at
/// random, clipped at 0, then each axis' minimum set to 0.
fn random_object<R: Rng + ?Sized>(rng: &mut R, config: &CuttingConfig) -> Vec<Point> {
    let h1 = 0.5 + 0.5 * rng.random::<f64>();
    let h2 = 0.5 + 0.5 * rng.random::<f64>();
    let base: Vec<Point> = vec![
        [0.25, 0.0],
        [0.0, 0.0],
        [0.0, h1],
        [1.0, h2],
        [1.0, 0.0],
        [0.75, 0.0],
    ];
    let (lo, hi) = bounds(&base);
    let limit = [
        (hi[0] - lo[0]) * config.shift_magnitude[0],
        (hi[1] - lo[1]) * config.shift_magnitude[1],
    ];
    let shift = [
        -limit[0] / 2.0 + rng.random::<f64>() * limit[0],
        -limit[1] / 2.0 + rng.random::<f64>() * limit[1],
    ];
    let mut shape: Vec<Point> = base
        .iter()
        .map(|p| [(p[0] + shift[0]).max(0.0), (p[1] + shift[1]).max(0.0)])
        .collect();
    for k in 0..2 {
        let m = shape.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min);
        for p in &mut shape {
            if p[k] == m {
                p[k] = 0.0;
            }
        }
    }
    shape
}

/// The authors' `randomize_shape`, for the image only: the object `shape` smoothed a random
/// number of times and jittered, then moved to the origin and (with
/// [`CuttingConfig::image_keeps_width`]) stretched back to the planned `width`.
fn image_outline<R: Rng + ?Sized>(
    rng: &mut R,
    shape: &[Point],
    width: f64,
    config: &CuttingConfig,
) -> Vec<Point> {
    let (slo, shi) = bounds(shape);
    let refinements = rng.random_range(0..4);
    let mut image_shape = shape.to_vec();
    for _ in 0..refinements {
        image_shape = chaikin(&image_shape);
    }
    let jitter = [
        (shi[0] - slo[0]) * rng.random_range(0..3) as f64 / 100.0,
        (shi[1] - slo[1]) * rng.random_range(0..6) as f64 / 100.0,
    ];
    for p in &mut image_shape {
        for k in 0..2 {
            p[k] += -jitter[k] / 2.0 + rng.random::<f64>() * jitter[k];
        }
    }
    let (ilo, ihi) = bounds(&image_shape);
    // Smoothing keeps the vertical sides, so only the x jitter moves the extent.
    let stretch = if config.image_keeps_width && ihi[0] > ilo[0] {
        width / (ihi[0] - ilo[0])
    } else {
        1.0
    };
    for p in &mut image_shape {
        p[0] = (p[0] - ilo[0]) * stretch;
        p[1] -= ilo[1];
    }
    image_shape
}

/// The authors' `generate_cutting_traj`: an initial down-cut, then for every further cut an
/// up-and-right segment and a down segment. Returns all `2 * max_cuts + 1` segment polylines
/// and the x of the real down-cuts.
fn cutting_motion(
    shape: &[Point],
    width: f64,
    top_left: f64,
    top_right: f64,
    c: &CuttingConfig,
) -> (Vec<Vec<Point>>, Vec<f64>) {
    let length = width - c.side_padding;
    let cuts = (py_floordiv(length, c.spacing).max(1.0) as usize).min(c.max_cuts);
    let extra = length - c.spacing * cuts as f64;
    let x0 = c.side_padding / 2.0 + extra / 2.0;
    let slope = (top_right - top_left) / cuts as f64;
    let traverse_height = |i: usize, x: f64| match c.lift_rule {
        LiftRule::Authors => top_left + c.lift + i as f64 * slope,
        LiftRule::HighestClosest => top_over(shape, x, x + c.spacing).unwrap_or(0.0) + c.lift,
    };
    let start_y = match c.lift_rule {
        // The authors start at the height of a virtual traverse before the first cut,
        // h_l + lift - slope. On steeply rising objects that point lies inside the object, so
        // it is raised to at least half the lift above the object (a fix; see docs/tasks.md).
        LiftRule::Authors => {
            let top = top_at(shape, x0).unwrap_or(0.0);
            (top_left + c.lift - slope).max(top + c.lift / 2.0)
        }
        LiftRule::HighestClosest => top_at(shape, x0).unwrap_or(0.0) + c.lift,
    };
    let mut segments = vec![vec![[x0, start_y], [x0, 0.0]]];
    let mut x = x0;
    for i in 0..c.max_cuts {
        let h = traverse_height(i, x);
        let next = x + c.spacing;
        segments.push(vec![[x, 0.0], [x, h], [next, h]]);
        segments.push(vec![[next, h], [next, 0.0]]);
        x = next;
    }
    let cut_x = (0..=cuts).map(|j| x0 + c.spacing * j as f64).collect();
    (segments, cut_x)
}

/// World `(x, y)` to image `(col, row)` pixel coordinates (row 0 at the top).
pub fn world_to_pixel(p: Point) -> [f64; 2] {
    let span = WINDOW[1] - WINDOW[0];
    let s = IMAGE_SIZE as f64 / span;
    [(p[0] - WINDOW[0]) * s, (WINDOW[1] - p[1]) * s]
}

impl CuttingScene {
    /// The object white on black, anti-aliased by area coverage, `1 x 100 x 100`.
    pub fn render(&self) -> Image {
        let mut pixmap = Pixmap::new(IMAGE_SIZE as u32, IMAGE_SIZE as u32).expect("non-empty");
        pixmap.fill(tiny_skia::Color::BLACK);
        fill_polygon(
            &mut pixmap,
            self.image_shape.iter().map(|p| world_to_pixel(*p)),
            [255, 255, 255],
            FillRule::EvenOdd,
        );
        Image::from_pixmap(&pixmap, 1)
    }

    /// Judges every real cut of the scene; see [`CutJudge`].
    pub fn judge(&self, motion: Positions, judge: &CutJudge) -> Result<Judgement, TaskError> {
        let motion = expect_dofs(motion, 2)?;
        let tol_x = judge.position_tolerance;
        let mut passed = vec![false; self.cut_x.len()];
        if motion.iter().any(|v| !v.is_finite()) {
            return Ok(Judgement { passed });
        }
        let mut lifted = false;
        let mut at_depth = false;
        for p in motion.chunks_exact(2) {
            let (x, y) = (p[0], p[1]);
            if y <= judge.depth_tolerance {
                if !at_depth && lifted {
                    // The knife enters the bottom line here: credit the nearest cut.
                    let nearest = self
                        .cut_x
                        .iter()
                        .enumerate()
                        .map(|(j, &cx)| (j, (x - cx).abs()))
                        .min_by(|a, b| a.1.total_cmp(&b.1));
                    if let Some((j, dist)) = nearest {
                        if dist <= tol_x {
                            passed[j] = true;
                        }
                    }
                }
                if !at_depth {
                    lifted = false;
                }
                at_depth = true;
            } else {
                at_depth = false;
                let top = top_at(&self.image_shape, x).unwrap_or(0.0);
                if y > top + judge.clearance && !contains(&self.image_shape, [x, y]) {
                    lifted = true;
                }
            }
        }
        Ok(Judgement { passed })
    }

    /// Draws a 2-DoF motion over a canvas of this scene's image (see [`draw_motion`]).
    pub fn draw(&self, canvas: &mut Canvas, motion: Positions, color: Rgb) {
        draw_motion(canvas, motion, color);
    }
}

/// Draws a 2-DoF motion over a canvas of a cutting image, with the bottom line the cuts must
/// reach (dashed, as in the authors' plots). A motion of other DoFs draws nothing.
pub fn draw_motion(canvas: &mut Canvas, motion: Positions, color: Rgb) {
    if motion.dofs() != 2 {
        return;
    }
    let line = [
        world_to_pixel([WINDOW[0], 0.0]),
        world_to_pixel([WINDOW[1], 0.0]),
    ];
    canvas.polyline(&line, [200, 30, 30], 1.0, true);
    let px: Vec<[f64; 2]> = motion
        .rows()
        .map(|p| world_to_pixel([p[0], p[1]]))
        .collect();
    canvas.polyline(&px, color, 2.0, false);
    if let Some(first) = px.first() {
        canvas.dot(*first, 4.0, color);
    }
}

/// The automatic cutting judge (our own rule; the authors judged by eye).
///
/// Walking the motion in time, the knife is *lifted* when it is above the object (higher
/// than the outline at its x by `clearance`, and outside it). Each time it then *enters* the
/// bottom line (`y <= depth_tolerance`), the real cut nearest to the entry point is done if it
/// lies within `position_tolerance`; being at depth clears the lift, so one stroke serves one
/// cut and a knife dragged along the bottom cuts nothing new. Rate = cuts done / real cuts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CutJudge {
    /// How close to `y = 0` a cut must reach. The label DMPs stop 0.0035-0.0065 short of it.
    pub depth_tolerance: f64,
    /// How far from the cut's x the knife may enter the bottom line (half the spacing).
    pub position_tolerance: f64,
    /// How far above the object the knife must rise between cuts.
    pub clearance: f64,
}

impl Default for CutJudge {
    fn default() -> Self {
        CutJudge {
            depth_tolerance: 0.01,
            position_tolerance: 0.1,
            clearance: 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn p(y: &[f64]) -> Positions<'_> {
        Positions::new(y, 2).unwrap()
    }
    use rand_chacha::ChaCha8Rng;

    fn scene(seed: u64) -> CuttingScene {
        generate(
            &mut ChaCha8Rng::seed_from_u64(seed),
            &CuttingConfig::default(),
        )
    }

    fn polyline_motion(scene: &CuttingScene) -> Vec<f64> {
        scene.segments[..scene.num_segments]
            .iter()
            .flatten()
            .flat_map(|p| [p[0], p[1]])
            .collect()
    }

    #[test]
    fn geometry_stays_in_the_authors_ranges() {
        for seed in 0..500 {
            let s = scene(seed);
            assert!((0.5..1.5).contains(&s.width), "width {}", s.width);
            let cuts = s.cut_x.len() - 1;
            assert!((2..=7).contains(&cuts));
            assert_eq!(s.num_segments, 2 * cuts + 1);
            assert_eq!(s.segments.len(), 15);
            assert!(s.cut_x.iter().all(|&x| x > 0.0 && x < s.width));
            assert!(s.segments[0][0][1] > top_at(&s.shape, s.cut_x[0]).unwrap());
            let (lo, _) = bounds(&s.image_shape);
            assert_eq!(lo, [0.0, 0.0]);
        }
    }

    #[test]
    fn reference_polyline_cuts_everything_and_dragging_does_not() {
        let judge = CutJudge::default();
        for seed in 0..200 {
            let s = scene(seed);
            let motion = polyline_motion(&s);
            let j = s.judge(p(&motion), &judge).unwrap();
            assert_eq!(j.successes(), j.total(), "seed {seed}");
            // Along the bottom from the first cut to the last: only the first cut counts.
            let drag = [
                s.cut_x[0],
                2.0,
                s.cut_x[0],
                0.0,
                *s.cut_x.last().unwrap(),
                0.0,
            ];
            assert_eq!(s.judge(p(&drag), &judge).unwrap().successes(), 1);
            // Never reaching the bottom line cuts nothing.
            let shallow: Vec<f64> = motion
                .chunks(2)
                .flat_map(|p| [p[0], p[1].max(0.05)])
                .collect();
            assert_eq!(s.judge(p(&shallow), &judge).unwrap().successes(), 0);
        }
    }

    #[test]
    fn image_is_the_object() {
        let s = scene(3);
        let img = s.render();
        assert_eq!((img.channels, img.height, img.width), (1, 100, 100));
        // A point well inside the object is white, the window corner is black.
        let [c, r] = world_to_pixel([s.width / 2.0, 0.1]);
        assert_eq!(img.data[r as usize * 100 + c as usize], 255);
        assert_eq!(img.data[0], 0);
        let grey = img.data.iter().filter(|&&v| v > 0 && v < 255).count();
        assert!(grey > 20, "anti-aliased edge pixels: {grey}");
    }

    #[test]
    fn highest_closest_rule_clears_every_traverse() {
        let config = CuttingConfig {
            lift_rule: LiftRule::HighestClosest,
            ..CuttingConfig::default()
        };
        for seed in 0..200 {
            let s = generate(&mut ChaCha8Rng::seed_from_u64(seed), &config);
            for seg in &s.segments[1..s.num_segments] {
                if seg.len() == 3 {
                    let top = top_over(&s.shape, seg[1][0], seg[2][0]).unwrap_or(0.0);
                    assert!((seg[1][1] - top - 0.2).abs() < 1e-12);
                }
            }
        }
    }

    /// Share of 5000 scenes whose count the exact visible width gives, with the best rule
    /// `floor((w - padding - b) / spacing)` over b.
    fn count_from_visible_width(c: &CuttingConfig) -> f64 {
        let scenes: Vec<(f64, usize)> = (0..5000)
            .map(|i| {
                let s = generate(&mut ChaCha8Rng::seed_from_u64(i), c);
                let (lo, hi) = bounds(&s.image_shape);
                (hi[0] - lo[0], s.cut_x.len())
            })
            .collect();
        [-0.01, -0.005, 0.0, 0.005, 0.01]
            .iter()
            .map(|b| {
                scenes
                    .iter()
                    .filter(|(w, k)| {
                        let cuts = py_floordiv(w - c.side_padding - b, c.spacing).max(1.0) as usize;
                        cuts.min(c.max_cuts) + 1 == *k
                    })
                    .count() as f64
                    / scenes.len() as f64
            })
            .fold(0.0, f64::max)
    }

    /// The authors plan the count on the true width but draw a jittered outline: even its
    /// exact width fixes the count on only about 98 % of scenes, a ceiling for any model.
    /// Our default draws the outline at the planned width, and the image decides the count.
    #[test]
    fn the_drawn_width_decides_the_count_unless_drawn_as_the_authors() {
        let authors = CuttingConfig {
            image_keeps_width: false,
            ..CuttingConfig::default()
        };
        let a = count_from_visible_width(&authors);
        let ours = count_from_visible_width(&CuttingConfig::default());
        println!(
            "count right from the visible width: authors' image {:.2} %, ours {:.2} %",
            100.0 * a,
            100.0 * ours
        );
        assert!(a > 0.95 && a < 0.99, "{a}");
        assert_eq!(ours, 1.0);
    }
}
