//! Pick-and-place (4 DoF: x, y, z and gripper opening, map units): blocks on a 100³ map, a
//! target, the authors' waypoint motion, a simulator with their grasp rules, and a judge.
//!
//! Constants follow the authors' generator (reference §5.2): 6-unit blocks red, yellow and
//! blue, a magenta target of radius 5, the gripper starting at (50, 50, 50) open at 100, and
//! the blocks stacked on the target at heights 0, 6 and 12.

use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};
use tiny_skia::{FillRule, PathBuilder, Pixmap, Rect, Transform};

use crate::raster::{paint, Canvas, Image, Rgb};
pub use crate::view::View;
use crate::{expect_dofs, Judgement, Positions, TaskError};

/// Side of the square map, in map units.
pub const MAP_SIZE: f64 = 100.0;
/// Edge of a cubic block.
pub const BLOCK_SIZE: f64 = 6.0;
/// Radius of the target disc.
pub const TARGET_RADIUS: f64 = 5.0;
/// The gripper's start: (x, y, z, opening).
pub const START: [f64; 4] = [50.0, 50.0, 50.0, 100.0];
/// Travel height between picks and places.
pub const SAFE_HEIGHT: f64 = 50.0;
/// The gripper's opening when open.
pub const OPEN: f64 = 100.0;
/// The gripper's opening when closed.
pub const CLOSED: f64 = 0.0;
/// The gripper holds when its opening falls below this and releases above it.
pub const GRIP_OPENING: f64 = 50.0;
/// Waypoint segments per block.
pub const SEGMENTS_PER_BLOCK: usize = 8;
/// Image side in pixels (RGB).
pub const IMAGE_SIZE: usize = 150;

/// Where blocks and target are.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Layout {
    /// Blocks at (23, 25), (23, 50), (23, 75), target at (80, 50): three distinct scenes.
    Fixed,
    /// Block corners uniform in [10, 54] x [0, 94], apart by more than 16 in x or y; target
    /// centre uniform in [60, 94] x [3, 97].
    Random,
}

/// Block colours in pick order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BlockColor {
    /// Picked first.
    Red,
    /// Picked second.
    Yellow,
    /// Picked third.
    Blue,
}

impl BlockColor {
    /// The colours in pick order.
    pub const ORDER: [BlockColor; 3] = [BlockColor::Red, BlockColor::Yellow, BlockColor::Blue];

    /// matplotlib's base colours 'r', 'y', 'b', as the authors drew them.
    pub fn rgb(self) -> Rgb {
        match self {
            BlockColor::Red => [255, 0, 0],
            BlockColor::Yellow => [191, 191, 0],
            BlockColor::Blue => [0, 0, 255],
        }
    }
}

/// The target colour, matplotlib 'm'.
pub const TARGET_RGB: Rgb = [191, 0, 191];

/// Generator settings of the pick-and-place world.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PickPlaceConfig {
    /// Where blocks and target are.
    pub layout: Layout,
    /// Scenes have 1 to `max_objects` blocks (sample `i` has `1 + i % max_objects`); M is
    /// `8 * max_objects`.
    pub max_objects: usize,
    /// How the scenes are drawn (the authors' way for a new spec: `docs/tasks.md`); a
    /// manifest written before views had a name reads as ours.
    #[serde(default)]
    pub view: View,
}

impl PickPlaceConfig {
    /// The authors' settings with `layout`: up to 3 blocks, drawn as the authors' generator
    /// draws them ([`View::Authors`]; [`View::Ours`] is an option).
    pub fn new(layout: Layout) -> Self {
        PickPlaceConfig {
            layout,
            max_objects: 3,
            view: View::Authors,
        }
    }

    /// M, the segments every motion label has: 8 per block.
    pub fn max_segments(&self) -> usize {
        SEGMENTS_PER_BLOCK * self.max_objects
    }
}

/// A block: its colour and lower-left corner on the map.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Block {
    /// Its colour, which fixes its place in the pick order.
    pub color: BlockColor,
    /// Its lower-left corner (x, y) on the map.
    pub corner: [f64; 2],
}

impl Block {
    /// The block's centre (x, y) on the map.
    pub fn centre(&self) -> [f64; 2] {
        [
            self.corner[0] + BLOCK_SIZE / 2.0,
            self.corner[1] + BLOCK_SIZE / 2.0,
        ]
    }
}

/// One scene: blocks in pick order, the target, and the reference waypoints (start first).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PickPlaceScene {
    /// The blocks, in pick order.
    pub blocks: Vec<Block>,
    /// The target disc's centre (x, y).
    pub target: [f64; 2],
    /// `1 + 8 * blocks` waypoints (x, y, z, opening); segment `m` joins waypoints m and m+1.
    pub waypoints: Vec<[f64; 4]>,
    /// How the scene is drawn.
    #[serde(default)]
    pub view: View,
}

/// Draws one scene with `objects` blocks (1 to `config.max_objects`).
pub fn generate<R: Rng + ?Sized>(
    rng: &mut R,
    config: &PickPlaceConfig,
    objects: usize,
) -> PickPlaceScene {
    let objects = objects.clamp(1, config.max_objects.min(BlockColor::ORDER.len()));
    let (corners, target) = match config.layout {
        Layout::Fixed => {
            let n = config.max_objects;
            let corners = (0..objects)
                .map(|i| {
                    let y = MAP_SIZE * (i + 1) as f64 / (n + 1) as f64;
                    [20.0, y - BLOCK_SIZE / 2.0]
                })
                .collect();
            (corners, [80.0, 50.0])
        }
        Layout::Random => {
            let corners = random_corners(rng, objects);
            let target = [
                60.0 + 34.0 * rng.random::<f64>(),
                3.0 + 94.0 * rng.random::<f64>(),
            ];
            (corners, target)
        }
    };
    let blocks: Vec<Block> = corners
        .into_iter()
        .zip(BlockColor::ORDER)
        .map(|(corner, color)| Block { color, corner })
        .collect();
    let waypoints = waypoints(&blocks, target);
    PickPlaceScene {
        blocks,
        target,
        waypoints,
        view: config.view,
    }
}

/// Rejection sampling as the authors do it: up to 100 tries per block, then start over.
fn random_corners<R: Rng + ?Sized>(rng: &mut R, objects: usize) -> Vec<[f64; 2]> {
    const MIN_GAP: f64 = BLOCK_SIZE + 10.0;
    'restart: loop {
        let mut corners: Vec<[f64; 2]> = Vec::with_capacity(objects);
        for _ in 0..objects {
            let mut placed = false;
            for _ in 0..100 {
                let c = [
                    10.0 + 44.0 * rng.random::<f64>(),
                    94.0 * rng.random::<f64>(),
                ];
                let apart = corners
                    .iter()
                    .all(|o| (c[0] - o[0]).abs() > MIN_GAP || (c[1] - o[1]).abs() > MIN_GAP);
                if apart {
                    corners.push(c);
                    placed = true;
                    break;
                }
            }
            if !placed {
                continue 'restart;
            }
        }
        return corners;
    }
}

/// The authors' `moveObjectByGripper2`: per block, above it, down, close, up, above the
/// target, down to the stack height, open, up.
fn waypoints(blocks: &[Block], target: [f64; 2]) -> Vec<[f64; 4]> {
    let mut out = vec![START];
    let mut opening = START[3];
    for (k, block) in blocks.iter().enumerate() {
        let [ox, oy] = block.centre();
        let [tx, ty] = target;
        let z = BLOCK_SIZE * k as f64;
        out.extend([
            [ox, oy, SAFE_HEIGHT, opening],
            [ox, oy, 0.0, opening],
            [ox, oy, 0.0, CLOSED],
            [ox, oy, SAFE_HEIGHT, CLOSED],
            [tx, ty, SAFE_HEIGHT, CLOSED],
            [tx, ty, z, CLOSED],
            [tx, ty, z, OPEN],
            [tx, ty, SAFE_HEIGHT, OPEN],
        ]);
        opening = OPEN;
    }
    out
}

/// Map `(x, y)` to image `(col, row)` pixels of the top view (row 0 at y = 100).
pub fn world_to_pixel(x: f64, y: f64) -> [f64; 2] {
    let s = IMAGE_SIZE as f64 / MAP_SIZE;
    [x * s, (MAP_SIZE - y) * s]
}

/// Where a block ended and what happened to it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BlockOutcome {
    /// Centre x, y and bottom z at the end.
    pub position: [f64; 3],
    /// Still in the gripper at the end.
    pub held: bool,
    /// The step of its last release, if it was ever picked and let go.
    pub released_at: Option<usize>,
}

/// The result of replaying a motion.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Simulation {
    /// Each block's outcome, in pick order.
    pub blocks: Vec<BlockOutcome>,
    /// The motion left the map by far (|value| >= `divergence_limit`) or was not finite; the
    /// replay stopped there.
    pub diverged: bool,
}

impl PickPlaceScene {
    /// Replays a 4-DoF motion (row-major, one row per step) on the initial scene with the
    /// authors' grasp rules: when nothing is held and the opening falls below 50, the block
    /// whose centre is nearest in xy, if within `grip_threshold` (z is not checked), is held
    /// (the authors take the first in pick order, which grabs a block already stacked on a
    /// target that lies within the threshold of the block being picked); when
    /// the opening rises above 50 it is released where it is (there is no gravity). A held
    /// block's centre follows the gripper.
    pub fn simulate(
        &self,
        motion: Positions,
        grip_threshold: f64,
        divergence_limit: f64,
    ) -> Result<Simulation, TaskError> {
        let motion = expect_dofs(motion, 4)?;
        let mut blocks: Vec<BlockOutcome> = self
            .blocks
            .iter()
            .map(|b| {
                let [x, y] = b.centre();
                BlockOutcome {
                    position: [x, y, 0.0],
                    held: false,
                    released_at: None,
                }
            })
            .collect();
        let mut holding: Option<usize> = None;
        let mut diverged = false;
        for (t, g) in motion.chunks_exact(4).enumerate() {
            if g.iter()
                .any(|v| !v.is_finite() || v.abs() >= divergence_limit)
            {
                diverged = true;
                break;
            }
            if let Some(h) = holding {
                blocks[h].position = [g[0], g[1], g[2]];
            }
            let opening = g[3];
            match holding {
                Some(h) if opening > GRIP_OPENING => {
                    blocks[h].held = false;
                    blocks[h].released_at = Some(t);
                    holding = None;
                }
                None if opening < GRIP_OPENING => {
                    let hit = blocks
                        .iter()
                        .enumerate()
                        .map(|(i, b)| (i, (b.position[0] - g[0]).hypot(b.position[1] - g[1])))
                        .filter(|&(_, dist)| dist < grip_threshold)
                        .min_by(|a, b| a.1.total_cmp(&b.1))
                        .map(|(i, _)| i);
                    if let Some(h) = hit {
                        blocks[h].held = true;
                        holding = Some(h);
                    }
                }
                _ => {}
            }
        }
        Ok(Simulation { blocks, diverged })
    }

    /// Judges a motion; see [`PlaceJudge`].
    pub fn judge(&self, motion: Positions, judge: &PlaceJudge) -> Result<Judgement, TaskError> {
        let sim = self.simulate(motion, judge.grip_threshold, judge.divergence_limit)?;
        let mut passed = vec![false; self.blocks.len()];
        if sim.diverged {
            return Ok(Judgement { passed });
        }
        let reach = TARGET_RADIUS + judge.tolerance;
        let mut previous: Option<usize> = None;
        for (k, b) in sim.blocks.iter().enumerate() {
            let on_target = !b.held
                && (b.position[0] - self.target[0]).hypot(b.position[1] - self.target[1]) <= reach;
            let in_order = k == 0 || (passed[k - 1] && b.released_at > previous);
            passed[k] = on_target && b.released_at.is_some() && in_order;
            previous = b.released_at;
        }
        Ok(Judgement { passed })
    }

    /// Our view: white map with a black frame, the target disc, the blocks over it
    /// ([`PickPlaceScene::render`] draws the scene's own view).
    pub(crate) fn render_ours(&self) -> Image {
        let size = IMAGE_SIZE as u32;
        let mut pixmap = Pixmap::new(size, size).expect("non-empty");
        pixmap.fill(tiny_skia::Color::WHITE);
        let s = (IMAGE_SIZE as f64 / MAP_SIZE) as f32;
        let [cx, cy] = world_to_pixel(self.target[0], self.target[1]);
        if let Some(disc) = PathBuilder::from_circle(cx as f32, cy as f32, TARGET_RADIUS as f32 * s)
        {
            pixmap.fill_path(
                &disc,
                &paint(TARGET_RGB),
                FillRule::Winding,
                Transform::identity(),
                None,
            );
        }
        for b in &self.blocks {
            let [left, top] = world_to_pixel(b.corner[0], b.corner[1] + BLOCK_SIZE);
            let side = BLOCK_SIZE as f32 * s;
            if let Some(rect) = Rect::from_xywh(left as f32, top as f32, side, side) {
                pixmap.fill_rect(rect, &paint(b.color.rgb()), Transform::identity(), None);
            }
        }
        // The axes frame matplotlib keeps: one black pixel around the map.
        let n = IMAGE_SIZE;
        let data = pixmap.data_mut();
        for i in 0..n {
            for (r, c) in [(0, i), (n - 1, i), (i, 0), (i, n - 1)] {
                data[(r * n + c) * 4..(r * n + c) * 4 + 3].fill(0);
            }
        }
        Image::from_pixmap(&pixmap, 3)
    }

    /// Draws a 4-DoF motion over a canvas of this scene's image (see [`draw_motion`]).
    pub fn draw(&self, canvas: &mut Canvas, motion: Positions, color: Rgb) {
        draw_motion(canvas, motion, color);
    }
}

/// Draws a 4-DoF motion's top view over a canvas of a pick-and-place image: thin where the
/// gripper is open, thick where it is closed. A motion of other DoFs draws nothing.
pub fn draw_motion(canvas: &mut Canvas, motion: Positions, color: Rgb) {
    if motion.dofs() != 4 {
        return;
    }
    let rows: Vec<&[f64]> = motion.rows().collect();
    let mut start = 0;
    while start < rows.len() {
        let closed = rows[start][3] < GRIP_OPENING;
        let mut end = start;
        while end + 1 < rows.len() && (rows[end + 1][3] < GRIP_OPENING) == closed {
            end += 1;
        }
        // Include the next row so that the runs join up.
        let stop = (end + 2).min(rows.len());
        let px: Vec<[f64; 2]> = rows[start..stop]
            .iter()
            .map(|g| world_to_pixel(g[0], g[1]))
            .collect();
        canvas.polyline(&px, color, if closed { 3.0 } else { 1.5 }, false);
        start = end + 1;
    }
    if let Some(g) = rows.first() {
        canvas.dot(world_to_pixel(g[0], g[1]), 4.0, color);
    }
}

/// The automatic pick-and-place judge (our own rule; the authors judged by eye).
///
/// The motion is replayed with [`PickPlaceScene::simulate`]. A block counts when, at the
/// end, it is released (not held) with its centre within the target radius plus `tolerance`
/// of the target centre, and every block before it in the order red, yellow, blue counts
/// and was released earlier. A motion that diverges places nothing.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlaceJudge {
    /// Added to the target radius: half a block, so a block whose edge overlaps the disc
    /// counts ("on or near the target").
    pub tolerance: f64,
    /// xy distance within which a closing gripper takes a block (the authors' test value).
    pub grip_threshold: f64,
    /// The authors' divergence guard, 1.5 x the map size.
    pub divergence_limit: f64,
}

impl Default for PlaceJudge {
    fn default() -> Self {
        PlaceJudge {
            tolerance: BLOCK_SIZE / 2.0,
            grip_threshold: 5.0,
            divergence_limit: 1.5 * MAP_SIZE,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn p(y: &[f64]) -> Positions<'_> {
        Positions::new(y, 4).unwrap()
    }
    use rand_chacha::ChaCha8Rng;

    fn flat(w: &[[f64; 4]]) -> Vec<f64> {
        w.iter().flatten().copied().collect()
    }

    #[test]
    fn fixed_scenes_are_the_authors() {
        let c = PickPlaceConfig::new(Layout::Fixed);
        let s = generate(&mut ChaCha8Rng::seed_from_u64(0), &c, 3);
        let centres: Vec<[f64; 2]> = s.blocks.iter().map(Block::centre).collect();
        assert_eq!(centres, vec![[23.0, 25.0], [23.0, 50.0], [23.0, 75.0]]);
        assert_eq!(s.target, [80.0, 50.0]);
        assert_eq!(s.waypoints.len(), 25);
        assert_eq!(s.waypoints[1], [23.0, 25.0, 50.0, 100.0]);
        assert_eq!(s.waypoints[22], [80.0, 50.0, 12.0, 0.0]);
    }

    #[test]
    fn random_blocks_keep_apart() {
        let c = PickPlaceConfig::new(Layout::Random);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..300 {
            let s = generate(&mut rng, &c, 3);
            for (i, a) in s.blocks.iter().enumerate() {
                assert!(
                    (10.0..=54.0).contains(&a.corner[0]) && (0.0..=94.0).contains(&a.corner[1])
                );
                for b in &s.blocks[i + 1..] {
                    let dx = (a.corner[0] - b.corner[0]).abs();
                    let dy = (a.corner[1] - b.corner[1]).abs();
                    assert!(dx > 16.0 || dy > 16.0);
                }
            }
            assert!((60.0..=94.0).contains(&s.target[0]));
        }
    }

    #[test]
    fn waypoints_stack_every_block_and_wrong_orders_fail() {
        let c = PickPlaceConfig::new(Layout::Random);
        let judge = PlaceJudge::default();
        for seed in 0..100 {
            let s = generate(&mut ChaCha8Rng::seed_from_u64(seed), &c, 3);
            let sim = s.simulate(p(&flat(&s.waypoints)), 5.0, 150.0).unwrap();
            for (k, b) in sim.blocks.iter().enumerate() {
                assert_eq!(
                    b.position,
                    [s.target[0], s.target[1], BLOCK_SIZE * k as f64]
                );
            }
            assert_eq!(
                s.judge(p(&flat(&s.waypoints)), &judge).unwrap().successes(),
                3
            );
            // Staying at the start places nothing; blue before yellow breaks the order.
            assert_eq!(s.judge(p(&START), &judge).unwrap().successes(), 0);
            let mut swapped = s.waypoints[..9].to_vec();
            swapped.extend_from_slice(&s.waypoints[17..25]);
            swapped.extend_from_slice(&s.waypoints[9..17]);
            // Blue came before yellow: yellow still follows red, blue is out of order.
            assert_eq!(
                s.judge(p(&flat(&swapped)), &judge).unwrap().passed,
                [true, true, false]
            );
            let far: Vec<f64> = flat(&s.waypoints).iter().map(|v| v * 2.0).collect();
            assert_eq!(s.judge(p(&far), &judge).unwrap().successes(), 0);
        }
    }

    #[test]
    fn a_target_next_to_a_block_keeps_its_stack() {
        // Blue's centre lies 4.7 from the target: closing on blue must not take the stacked red.
        let blocks: Vec<Block> = [[48.75, 2.80], [18.44, 18.17], [53.58, 46.33]]
            .into_iter()
            .zip(BlockColor::ORDER)
            .map(|(corner, color)| Block { color, corner })
            .collect();
        let target = [60.43, 52.05];
        let s = PickPlaceScene {
            waypoints: waypoints(&blocks, target),
            blocks,
            target,
            view: View::Ours,
        };
        let judged = s
            .judge(p(&flat(&s.waypoints)), &PlaceJudge::default())
            .unwrap();
        assert_eq!(judged.passed, [true, true, true]);
    }

    #[test]
    fn image_shows_blocks_and_target() {
        let c = PickPlaceConfig {
            view: View::Ours,
            ..PickPlaceConfig::new(Layout::Fixed)
        };
        let s = generate(&mut ChaCha8Rng::seed_from_u64(0), &c, 2);
        let img = s.render();
        assert_eq!((img.channels, img.height, img.width), (3, 150, 150));
        let at = |x: f64, y: f64| {
            let [c, r] = world_to_pixel(x, y);
            img.rgb(r as usize, c as usize)
        };
        assert_eq!(at(23.0, 25.0), [255, 0, 0]);
        assert_eq!(at(23.0, 50.0), [191, 191, 0]);
        assert_eq!(at(23.0, 75.0), [255, 255, 255], "only two blocks");
        assert_eq!(at(80.0, 50.0), TARGET_RGB);
        assert_eq!(img.rgb(0, 0), [0, 0, 0], "frame");
    }
}
