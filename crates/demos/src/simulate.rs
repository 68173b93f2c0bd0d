//! A motion-capture simulator of cutting demonstrations, since no recordings ship with the
//! project.
//!
//! A person cuts a block of kinetic sand on a table into `k + 1` pieces with a tracked knife
//! (3 DoF, the blade tip in metres: x along the block, y across it, z up). The block's length
//! fixes k (3, 4 or 5 cuts, as in the paper's real data); it lies at a marked spot on the
//! table within a centimetre (the paper simplified its real task "to reduce variations given
//! the limited number of data"). The knife rests at a home point,
//! approaches the top of the first cut, pauses, cuts down to the table, pauses, rises and
//! moves over to the next cut in one stroke, pauses, cuts, and so on; after the last cut it
//! leaves and rests. Every stroke follows a minimum-jerk time course along its path. Pauses
//! last 0.3-1.0 s. The tracker samples at 120 Hz with about a millimetre of Gaussian noise
//! per axis and drops the occasional frame. A fixed oblique camera takes one grey 100x100
//! image of the block before the cut. The true pause intervals are written beside each
//! recording, so a segmentation can be scored.
//!
//! Two more families check the segmentation on recordings unlike those it was built on,
//! with a 100 Hz tracker and half a millimetre of noise: [`SimConfig::no_bottom_hold`]
//! (the down and up strokes of a cut meet at rest for an instant, with no hold) and
//! [`SimConfig::touching_strokes`] (also a stop with no hold between the rise out of a cut
//! and the traverse to the next); their hands hold only above the block, before each cut.

use std::path::Path;

use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};
use tasks::raster::fill_polygon;
use tasks::{Camera, CutSite, Image};
use tiny_skia::{FillRule, Pixmap};

use crate::error::{DemoError, Result};
use crate::import::{Sidecar, SimulatedInfo, CAMERA_FILE};
use crate::recording::Recording;

/// Simulator settings (defaults: the paper's setting as described in its §V).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimConfig {
    /// Tracker rate, Hz.
    pub rate_hz: f64,
    /// Marker noise, standard deviation per axis, metres.
    pub noise: f64,
    /// Chance that a frame is missing from the recording.
    pub drop_probability: f64,
    /// Cut counts, assigned to demonstrations in turn (20 each of 3/4/5 for 60).
    pub cuts: Vec<usize>,
    /// Nominal length of a cut-off piece, metres.
    pub spacing: f64,
    /// Relative spread of the block's length around `(k + 1) * spacing`.
    pub length_jitter: f64,
    /// How far from the marked spot the block lies, at most, in x and y (metres).
    pub placement: [f64; 2],
    /// Range of the knife's clearance above the block between cuts, metres.
    pub lift: [f64; 2],
    /// Range of a pause's length, seconds.
    pub pause: [f64; 2],
    /// Side of the square grey camera image, pixels.
    pub image_size: usize,
    /// The knife rests at the bottom of each cut before it goes back up. Without it (the
    /// second family, [`SimConfig::no_bottom_hold`]) the down and up strokes meet at rest
    /// for an instant only, and the hand holds only above the block, between cuts.
    #[serde(default = "bottom_hold_default")]
    pub bottom_hold: bool,
    /// Out of each cut the knife rises straight up, stops for an instant and traverses to
    /// the next cut (or to the exit) in a second stroke: two strokes that meet at rest with
    /// no hold ([`SimConfig::touching_strokes`]). Off, it rises and bends over in one stroke.
    #[serde(default)]
    pub stop_before_traverse: bool,
}

fn bottom_hold_default() -> bool {
    true
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            rate_hz: 120.0,
            noise: 0.001,
            drop_probability: 0.01,
            cuts: vec![3, 4, 5],
            spacing: 0.025,
            length_jitter: 0.03,
            placement: [0.01, 0.01],
            lift: [0.015, 0.03],
            pause: [0.3, 1.0],
            image_size: 100,
            bottom_hold: true,
            stop_before_traverse: false,
        }
    }
}

impl SimConfig {
    /// A second family of recordings, unlike the default one: a 100 Hz tracker with 0.5 mm
    /// noise, and strokes that meet at rest with no hold at the bottom of a cut (the knife
    /// goes straight back up); the hand holds only between cuts.
    pub fn no_bottom_hold() -> Self {
        SimConfig {
            rate_hz: 100.0,
            noise: 0.0005,
            bottom_hold: false,
            ..SimConfig::default()
        }
    }

    /// A third family, whose strokes meet at an instant of zero speed twice per cut: the
    /// second family's tracker (100 Hz, 0.5 mm noise); no hold at the bottom of a cut, and
    /// out of it the knife rises straight up, stops for an instant and traverses to the
    /// next cut ([`SimConfig::stop_before_traverse`]). The hand holds (0.3-1.0 s) only
    /// above the block, before each cut, so the true pauses are those holds and the rests
    /// at the ends.
    pub fn touching_strokes() -> Self {
        SimConfig {
            stop_before_traverse: true,
            ..SimConfig::no_bottom_hold()
        }
    }

    /// Checks every setting's range and that one demonstration fits the memory limits.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(DemoError::Config(m));
        if !(self.rate_hz.is_finite() && self.rate_hz >= 10.0) {
            return bad(format!("rate must be at least 10 Hz, got {}", self.rate_hz));
        }
        if !(self.noise.is_finite() && self.noise >= 0.0) {
            return bad(format!("noise must be >= 0, got {}", self.noise));
        }
        if !(0.0..0.5).contains(&self.drop_probability) {
            return bad(format!(
                "drop probability must be in [0, 0.5), got {}",
                self.drop_probability
            ));
        }
        if self.cuts.is_empty() || self.cuts.iter().any(|&k| k == 0 || k > 20) {
            return bad(format!("cut counts must be 1..=20, got {:?}", self.cuts));
        }
        if self.image_size < 16 {
            return bad(format!("image size must be >= 16, got {}", self.image_size));
        }
        if !(self.pause.iter().all(|p| p.is_finite() && *p >= 0.0)
            && self.pause[0] <= self.pause[1])
        {
            return bad(format!(
                "pause range must be 0 <= a <= b, got {:?}",
                self.pause
            ));
        }
        limits::check(self.demo_bytes(), || {
            format!(
                "one demonstration at {} Hz with {}x{} images",
                self.rate_hz, self.image_size, self.image_size
            )
        })?;
        Ok(())
    }

    /// At most what one demonstration holds in memory or writes: its longest recording
    /// (the most cuts, every pause at its longest) at three DoFs and its time, as numbers
    /// and as CSV text, and its image.
    pub fn demo_bytes(&self) -> u64 {
        let cuts = self.cuts.iter().copied().max().unwrap_or(1) as f64;
        let seconds = 10.0 + cuts * (4.0 + 2.0 * self.pause[1]);
        let frames = (seconds * self.rate_hz).min(u64::MAX as f64 / 256.0) as u64 + 1;
        let image = limits::bytes_of::<u8>(&[self.image_size, self.image_size]);
        limits::total(&[
            frames.saturating_mul(4 * (8 + 8 + 16)),
            image.saturating_mul(2),
            4096,
        ])
    }

    /// The fixed camera of every simulated demonstration.
    pub fn camera(&self) -> Camera {
        Camera {
            center: [0.0, 0.0, 0.02],
            metres_per_pixel: 0.26 / self.image_size as f64,
            elevation_deg: 60.0,
            image_size: [self.image_size, self.image_size],
        }
    }
}

/// The ranges a simulated demonstration draws its block, the knife's path and timing and
/// its image from, each `[low, high]` drawn uniformly unless said otherwise. What a user
/// would set is in [`SimConfig`]; these are the simulator's own choices, and
/// [`SimRanges::default`] holds the values [`simulate`] and [`write_demos`] use.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimRanges {
    /// The block's depth across the cuts (y), metres.
    pub depth: [f64; 2],
    /// The block's height, metres.
    pub height: [f64; 2],
    /// How far the hand cuts from the planned cut: the standard deviation of a Gaussian
    /// error in x and in y, metres.
    pub cut_error: [f64; 2],
    /// Height of the knife tip above the table at the bottom of a cut, metres.
    pub bottom: [f64; 2],
    /// The home point the knife starts from: how far before the block's start (x), to the
    /// near side of its centre line (-y), and above its top (z), metres.
    pub home: [[f64; 2]; 3],
    /// The exit point the knife leaves to: how far past the last cut (x), to its near side
    /// (-y), and above the block's top (z), metres.
    pub exit: [[f64; 2]; 3],
    /// How far above the exit point the leaving stroke's path bends in (its third Bezier
    /// control point), metres.
    pub exit_rise: f64,
    /// The rest at home at the start and at the exit at the end, seconds.
    pub rest: [f64; 2],
    /// Duration of the stroke from home to the top of the first cut, seconds.
    pub approach: [f64; 2],
    /// Duration of a cut, from its top down to the table, seconds.
    pub cut: [f64; 2],
    /// Duration of the stroke up out of a cut and over to the top of the next, seconds.
    pub travel: [f64; 2],
    /// Duration of the stroke out of the last cut to the exit, seconds.
    pub leave: [f64; 2],
    /// Duration of the straight rise out of a cut when the knife stops before the traverse
    /// ([`SimConfig::stop_before_traverse`]), seconds.
    #[serde(default = "rise_default")]
    pub rise: [f64; 2],
    /// Duration of the traverse to the next cut's top (or to the exit) after that stop,
    /// seconds.
    #[serde(default = "traverse_default")]
    pub traverse: [f64; 2],
    /// Grey level of the table (0-255).
    pub table_grey: [f64; 2],
    /// Grey level of the sand's lit top face (0-255).
    pub sand_grey: [f64; 2],
    /// Brightness of the block's front face relative to its top.
    pub front_shade: f64,
    /// The lighting gradient: grey levels added at the image's bottom row minus those at
    /// its top row.
    pub tilt: [f64; 2],
    /// Sensor noise, standard deviation per pixel, grey levels.
    pub pixel_noise: f64,
}

impl Default for SimRanges {
    fn default() -> Self {
        SimRanges {
            depth: [0.05, 0.07],
            height: [0.03, 0.045],
            cut_error: [0.0015, 0.002],
            bottom: [0.001, 0.002],
            home: [[0.02, 0.05], [0.03, 0.06], [0.05, 0.08]],
            exit: [[0.02, 0.04], [0.02, 0.05], [0.04, 0.07]],
            exit_rise: 0.01,
            rest: [0.4, 0.9],
            approach: [0.7, 1.0],
            cut: [0.5, 0.8],
            travel: [0.8, 1.1],
            leave: [0.7, 1.0],
            rise: rise_default(),
            traverse: traverse_default(),
            table_grey: [60.0, 95.0],
            sand_grey: [165.0, 215.0],
            front_shade: 0.7,
            tilt: [-12.0, 12.0],
            pixel_noise: 4.0,
        }
    }
}

fn rise_default() -> [f64; 2] {
    [0.5, 0.8]
}

fn traverse_default() -> [f64; 2] {
    [0.5, 0.8]
}

/// One simulated demonstration.
#[derive(Clone, Debug, PartialEq)]
pub struct SimDemo {
    /// The name it is written under (the file stem).
    pub name: String,
    /// How many cuts the person makes.
    pub cuts: usize,
    /// The tracked knife tip: x, y, z in metres.
    pub recording: Recording,
    /// Every interval the knife is at rest, seconds (the recording's own start and end
    /// included).
    pub true_pauses: Vec<[f64; 2]>,
    /// The block's planned cuts, for the cutting judge.
    pub site: CutSite,
    /// The camera's grey image of the block before the cut.
    pub image: Image,
}

type P3 = [f64; 3];

/// Intervals of the arc-length table of a stroke.
const ARC_TABLE: usize = 400;

/// A stroke: a cubic Bezier path traversed with a minimum-jerk course of its arc length.
struct Stroke {
    ctrl: [P3; 4],
    start: f64,
    duration: f64,
    /// Cumulative arc length at `u = i / (len - 1)`.
    arc: Vec<f64>,
}

impl Stroke {
    fn new(ctrl: [P3; 4], start: f64, duration: f64) -> Self {
        let n = ARC_TABLE;
        let mut arc = Vec::with_capacity(n + 1);
        let mut prev = bezier(&ctrl, 0.0);
        let mut acc = 0.0;
        arc.push(0.0);
        for i in 1..=n {
            let p = bezier(&ctrl, i as f64 / n as f64);
            acc += dist3(p, prev);
            arc.push(acc);
            prev = p;
        }
        Stroke {
            ctrl,
            start,
            duration,
            arc,
        }
    }

    fn line(a: P3, b: P3, start: f64, duration: f64) -> Self {
        let at = |f: f64| [0, 1, 2].map(|k| a[k] + f * (b[k] - a[k]));
        Stroke::new([a, at(1.0 / 3.0), at(2.0 / 3.0), b], start, duration)
    }

    fn end(&self) -> f64 {
        self.start + self.duration
    }

    fn at(&self, t: f64) -> P3 {
        let s = ((t - self.start) / self.duration).clamp(0.0, 1.0);
        let total = *self.arc.last().expect("table");
        let target = total * (10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5));
        let i = self
            .arc
            .partition_point(|&a| a < target)
            .clamp(1, self.arc.len() - 1);
        let (a0, a1) = (self.arc[i - 1], self.arc[i]);
        let f = if a1 > a0 {
            (target - a0) / (a1 - a0)
        } else {
            0.0
        };
        let n = (self.arc.len() - 1) as f64;
        bezier(&self.ctrl, ((i - 1) as f64 + f) / n)
    }
}

fn bezier(c: &[P3; 4], u: f64) -> P3 {
    let v = 1.0 - u;
    let w = [v * v * v, 3.0 * u * v * v, 3.0 * u * u * v, u * u * u];
    [0, 1, 2].map(|k| (0..4).map(|i| w[i] * c[i][k]).sum())
}

fn dist3(a: P3, b: P3) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn uniform<R: Rng + ?Sized>(rng: &mut R, range: [f64; 2]) -> f64 {
    range[0] + (range[1] - range[0]) * rng.random::<f64>()
}

/// A standard normal draw (Box-Muller).
fn normal<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    let u1 = rng.random::<f64>().max(1e-300);
    let u2 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The block: x and y extent and height, metres.
struct Block {
    x: [f64; 2],
    y: [f64; 2],
    height: f64,
    /// The y of its centre line, along which the cuts are planned.
    centre_y: f64,
    /// Length of a cut-off piece.
    spacing: f64,
}

/// Simulates demonstration `index` of a set made with `seed`, with the default
/// [`SimRanges`]. The same arguments give the same demonstration.
///
/// ```
/// use demos::{simulate, SimConfig};
/// let demo = simulate(&SimConfig::default(), 7, 0, "demo-000");
/// assert_eq!(demo.cuts, 3);
/// assert_eq!(demo.recording.dof_names(), ["x", "y", "z"]);
/// // A rest at home, above and below each cut, and at the end.
/// assert_eq!(demo.true_pauses.len(), 2 * demo.cuts + 2);
/// ```
pub fn simulate(config: &SimConfig, seed: u64, index: usize, name: &str) -> SimDemo {
    simulate_with(config, &SimRanges::default(), seed, index, name)
}

/// [`simulate`] with the simulator's own ranges given.
pub fn simulate_with(
    config: &SimConfig,
    ranges: &SimRanges,
    seed: u64,
    index: usize,
    name: &str,
) -> SimDemo {
    let mut rng = datasets::sample_rng(seed, index);
    let k = config.cuts[index % config.cuts.len()];
    let block = draw_block(config, ranges, k, &mut rng);
    let way = draw_waypoints(config, ranges, &block, k, &mut rng);
    let mut timeline = choreograph(config, ranges, &way, &mut rng);
    let (times, positions) = track(config, &timeline, way.home, &mut rng);
    // The recording ends with its last frame: the last rest ends there too.
    let end = *times.last().expect("frames");
    if let Some(p) = timeline.pauses.last_mut() {
        p[1] = end;
    }
    let image = render(config, ranges, &block, &mut rng);
    let dof_names = vec!["x".into(), "y".into(), "z".into()];
    SimDemo {
        name: name.into(),
        cuts: k,
        recording: Recording::new(dof_names, times, positions)
            .expect("frame times increase and every value is finite"),
        true_pauses: timeline.pauses,
        site: CutSite {
            cuts: way.planned,
            top: block.height,
            bottom: 0.0,
            spacing: block.spacing,
        },
        image,
    }
}

/// The block of `k + 1` pieces: its length, depth, height and where it lies.
fn draw_block<R: Rng + ?Sized>(
    config: &SimConfig,
    ranges: &SimRanges,
    k: usize,
    rng: &mut R,
) -> Block {
    let j = config.length_jitter;
    let length = (k + 1) as f64 * config.spacing * uniform(rng, [1.0 - j, 1.0 + j]);
    let depth = uniform(rng, ranges.depth);
    let height = uniform(rng, ranges.height);
    let cx = uniform(rng, [-config.placement[0], config.placement[0]]);
    let cy = uniform(rng, [-config.placement[1], config.placement[1]]);
    Block {
        x: [cx - length / 2.0, cx + length / 2.0],
        y: [cy - depth / 2.0, cy + depth / 2.0],
        height,
        centre_y: cy,
        spacing: length / (k + 1) as f64,
    }
}

/// Where the knife goes: the planned cuts, the top and bottom of each cut as the hand
/// really makes it, home and exit.
struct Waypoints {
    planned: Vec<[f64; 2]>,
    top: Vec<P3>,
    bottom: Vec<P3>,
    home: P3,
    exit: P3,
}

/// The `k` cuts evenly along the block, and where the hand takes the knife.
fn draw_waypoints<R: Rng + ?Sized>(
    config: &SimConfig,
    ranges: &SimRanges,
    block: &Block,
    k: usize,
    rng: &mut R,
) -> Waypoints {
    let (cy, height) = (block.centre_y, block.height);
    let planned: Vec<[f64; 2]> = (1..=k)
        .map(|j| [block.x[0] + j as f64 * block.spacing, cy])
        .collect();
    // Where the hand really cuts: a millimetre or two off the plan.
    let [ex, ey] = ranges.cut_error;
    let actual: Vec<[f64; 2]> = planned
        .iter()
        .map(|c| [c[0] + ex * normal(rng), c[1] + ey * normal(rng)])
        .collect();
    let top: Vec<P3> = actual
        .iter()
        .map(|c| [c[0], c[1], height + uniform(rng, config.lift)])
        .collect();
    let bottom: Vec<P3> = actual
        .iter()
        .map(|c| [c[0], c[1], uniform(rng, ranges.bottom)])
        .collect();
    let [hx, hy, hz] = ranges.home;
    let home = [
        block.x[0] - uniform(rng, hx),
        cy - uniform(rng, hy),
        height + uniform(rng, hz),
    ];
    let last = *actual.last().expect("k >= 1");
    let [xx, xy, xz] = ranges.exit;
    let exit = [
        last[0] + uniform(rng, xx),
        last[1] - uniform(rng, xy),
        height + uniform(rng, xz),
    ];
    Waypoints {
        planned,
        top,
        bottom,
        home,
        exit,
    }
}

/// The knife's strokes and rests in time order.
struct Timeline {
    strokes: Vec<Stroke>,
    pauses: Vec<[f64; 2]>,
    /// The end of the last stroke or rest so far: the recording's duration at the end.
    now: f64,
}

impl Timeline {
    fn rest<R: Rng + ?Sized>(&mut self, range: [f64; 2], rng: &mut R) {
        let len = uniform(rng, range);
        self.pauses.push([self.now, self.now + len]);
        self.now += len;
    }

    fn stroke(&mut self, s: Stroke) {
        self.now = s.end();
        self.strokes.push(s);
    }
}

/// The demonstration in time: rest at home, approach, then for each cut a rest at its top
/// and the cut down (with a rest at the bottom, unless [`SimConfig::bottom_hold`] is off),
/// up and over to the next (in two strokes with [`SimConfig::stop_before_traverse`]), and
/// after the last cut the exit and a rest.
fn choreograph<R: Rng + ?Sized>(
    config: &SimConfig,
    ranges: &SimRanges,
    way: &Waypoints,
    rng: &mut R,
) -> Timeline {
    let k = way.top.len();
    let mut tl = Timeline {
        strokes: Vec::new(),
        pauses: Vec::new(),
        now: 0.0,
    };
    tl.rest(ranges.rest, rng);
    let duration = uniform(rng, ranges.approach);
    tl.stroke(Stroke::line(way.home, way.top[0], tl.now, duration));
    for j in 0..k {
        if j > 0 {
            if config.bottom_hold {
                tl.rest(config.pause, rng);
            }
            let (a, b) = (way.bottom[j - 1], way.top[j]);
            if config.stop_before_traverse {
                rise_and_traverse(&mut tl, ranges, a, b, rng);
            } else {
                // Up out of the cut and over to the next one in one movement.
                // Straight up to the travel height, bending over to arrive level.
                let half = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), b[2]];
                let ctrl = [a, [a[0], a[1], b[2]], half, b];
                let duration = uniform(rng, ranges.travel);
                tl.stroke(Stroke::new(ctrl, tl.now, duration));
            }
        }
        tl.rest(config.pause, rng);
        let duration = uniform(rng, ranges.cut);
        tl.stroke(Stroke::line(way.top[j], way.bottom[j], tl.now, duration));
    }
    if config.bottom_hold {
        tl.rest(config.pause, rng);
    }
    let (a, exit) = (way.bottom[k - 1], way.exit);
    if config.stop_before_traverse {
        rise_and_traverse(&mut tl, ranges, a, exit, rng);
        tl.rest(ranges.rest, rng);
        return tl;
    }
    let ctrl = [
        a,
        [a[0], a[1], exit[2]],
        [exit[0], exit[1], exit[2] + ranges.exit_rise],
        exit,
    ];
    let duration = uniform(rng, ranges.leave);
    tl.stroke(Stroke::new(ctrl, tl.now, duration));
    tl.rest(ranges.rest, rng);
    tl
}

/// Straight up from `a` to the height of `b`, a stop for an instant (the two minimum-jerk
/// strokes meet at zero speed, with no hold), and level over to `b`.
fn rise_and_traverse<R: Rng + ?Sized>(
    tl: &mut Timeline,
    ranges: &SimRanges,
    a: P3,
    b: P3,
    rng: &mut R,
) {
    let up = [a[0], a[1], b[2]];
    let duration = uniform(rng, ranges.rise);
    tl.stroke(Stroke::line(a, up, tl.now, duration));
    let duration = uniform(rng, ranges.traverse);
    tl.stroke(Stroke::line(up, b, tl.now, duration));
}

/// The tracker's frames: the knife on the stroke in progress, or at the end of the last
/// one (resting), plus marker noise, with the occasional frame dropped (never the first or
/// the last). Returns the times and the row-major x, y, z.
fn track<R: Rng + ?Sized>(
    config: &SimConfig,
    timeline: &Timeline,
    home: P3,
    rng: &mut R,
) -> (Vec<f64>, Vec<f64>) {
    let strokes = &timeline.strokes;
    let frames = (timeline.now * config.rate_hz).floor() as usize + 1;
    let mut times = Vec::with_capacity(frames);
    let mut positions = Vec::with_capacity(frames * 3);
    let mut s = 0;
    for f in 0..frames {
        let tf = f as f64 / config.rate_hz;
        while s + 1 < strokes.len() && strokes[s + 1].start <= tf {
            s += 1;
        }
        let p = if tf < strokes[0].start {
            home
        } else {
            strokes[s].at(tf)
        };
        let noisy = p.map(|v| v + config.noise * normal(rng));
        let dropped = f > 0 && f + 1 < frames && rng.random::<f64>() < config.drop_probability;
        if !dropped {
            times.push(tf);
            positions.extend(noisy);
        }
    }
    (times, positions)
}

/// The camera's view of the block on the table: a lit top face, a darker front face, a
/// table with a lighting gradient, and sensor noise.
fn render<R: Rng + ?Sized>(
    config: &SimConfig,
    ranges: &SimRanges,
    block: &Block,
    rng: &mut R,
) -> Image {
    let cam = config.camera();
    let n = config.image_size;
    let mut pixmap = Pixmap::new(n as u32, n as u32).expect("non-empty image");
    let table = uniform(rng, ranges.table_grey);
    let sand = uniform(rng, ranges.sand_grey);
    pixmap.fill(tiny_skia::Color::from_rgba8(
        table as u8,
        table as u8,
        table as u8,
        255,
    ));
    let mut face = |corners: [P3; 4], shade: f64| {
        let v = shade.clamp(0.0, 255.0) as u8;
        fill_polygon(
            &mut pixmap,
            corners.iter().map(|c| cam.project(*c)),
            [v, v, v],
            FillRule::Winding,
        );
    };
    let ([x0, x1], [y0, y1], h) = (block.x, block.y, block.height);
    face(
        [[x0, y0, 0.0], [x1, y0, 0.0], [x1, y0, h], [x0, y0, h]],
        sand * ranges.front_shade,
    );
    face([[x0, y0, h], [x1, y0, h], [x1, y1, h], [x0, y1, h]], sand);
    let mut image = Image::from_pixmap(&pixmap, 1);
    let tilt = uniform(rng, ranges.tilt);
    for (i, v) in image.data.iter_mut().enumerate() {
        let row = (i / n) as f64 / n as f64 - 0.5;
        let noisy = *v as f64 + tilt * row + ranges.pixel_noise * normal(rng);
        *v = noisy.round().clamp(0.0, 255.0) as u8;
    }
    image
}

/// Writes `count` demonstrations into `dir` (`demo-000.png`, `.csv`, `.json`), the camera
/// (`camera.json`) and the settings (`simulation.json`). Everything is written to a
/// temporary sibling folder and renamed into place; an existing non-empty `dir` is an error.
/// `dir` is locked while it is written ([`fsio::FolderLock`]): a second writer is refused.
pub fn write_demos(
    dir: &Path,
    config: &SimConfig,
    count: usize,
    seed: u64,
    progress: &(dyn Fn() + Sync),
) -> Result<()> {
    use rayon::prelude::*;
    config.validate()?;
    if count == 0 {
        return Err(DemoError::Config("--count must be at least 1".into()));
    }
    limits::check(config.demo_bytes().saturating_mul(count as u64), || {
        format!("{count} simulated demonstrations")
    })?;
    // One writer: held until the recordings are published.
    let _lock = fsio::FolderLock::acquire(dir)?;
    if fsio::is_non_empty_dir(dir)? {
        return Err(crate::error::file_err(
            dir,
            None,
            "exists and is not empty (choose a new folder)".into(),
        ));
    }
    let tmp = fsio::staging_dir(dir, ".dsdnet-demos-")?;
    let width = count.saturating_sub(1).to_string().len().max(3);
    (0..count).into_par_iter().try_for_each(|i| -> Result<()> {
        let name = format!("demo-{i:0width$}");
        let demo = simulate(config, seed, i, &name);
        let base = tmp.path().join(&name);
        let png = tasks::raster::image_png(&demo.image)
            .map_err(|e| DemoError::Config(format!("{name}: {e}")))?;
        let write = |ext: &str, bytes: &[u8]| {
            let p = base.with_extension(ext);
            std::fs::write(&p, bytes).map_err(|e| DemoError::File(fsio::FileError::io(&p, e)))
        };
        write("png", &png)?;
        write("csv", demo.recording.to_csv("t").as_bytes())?;
        let sidecar = Sidecar {
            site: Some(demo.site.clone()),
            true_pauses: Some(demo.true_pauses.clone()),
            simulated: Some(SimulatedInfo {
                seed,
                index: i,
                cuts: demo.cuts,
            }),
        };
        write("json", &json_bytes(&sidecar)?)?;
        progress();
        Ok(())
    })?;
    let write_json = |file: &str, bytes: Vec<u8>| {
        let p = tmp.path().join(file);
        std::fs::write(&p, bytes).map_err(|e| DemoError::File(fsio::FileError::io(&p, e)))
    };
    write_json(CAMERA_FILE, json_bytes(&config.camera())?)?;
    write_json(
        "simulation.json",
        json_bytes(&serde_json::json!({
            "generator": format!("dsdnet {}", env!("CARGO_PKG_VERSION")),
            "count": count,
            "seed": seed,
            "config": config,
        }))?,
    )?;
    fsio::publish_dir(tmp, dir)?;
    Ok(())
}

pub(crate) fn json_bytes<T: Serialize>(value: &T) -> Result<Vec<u8>> {
    let mut v = serde_json::to_vec_pretty(value)
        .map_err(|e| DemoError::Config(format!("cannot write JSON: {e}")))?;
    v.push(b'\n');
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_demo_cuts_its_block_and_rests_where_it_says() {
        let c = SimConfig::default();
        for i in 0..3 {
            let d = simulate(&c, 7, i, "d");
            assert_eq!(d.cuts, [3, 4, 5][i]);
            assert_eq!(d.site.cuts.len(), d.cuts);
            // Rest at home, at the top and bottom of each cut, between up-over and down,
            // and at the end: 2k + 2 rests, 2k + 1 strokes.
            assert_eq!(d.true_pauses.len(), 2 * d.cuts + 2);
            let r = &d.recording;
            assert!(r.times().windows(2).all(|w| w[1] > w[0]));
            let expected = (r.end() * 120.0).round() as usize + 1;
            assert!(r.len() < expected + 1 && r.len() > expected * 9 / 10);
            // The knife gets to the table (through noise) and well above the block.
            let z: Vec<f64> = r.positions().rows().map(|p| p[2]).collect();
            assert!(z.iter().cloned().fold(f64::INFINITY, f64::min) < 0.002);
            assert!(z.iter().cloned().fold(0.0, f64::max) > d.site.top + 0.03);
            assert_eq!(d.image.data.len(), 100 * 100);
        }
        assert_eq!(simulate(&c, 7, 1, "d"), simulate(&c, 7, 1, "d"));
        let ranges = SimRanges::default();
        assert_eq!(
            simulate_with(&c, &ranges, 7, 1, "d"),
            simulate(&c, 7, 1, "d")
        );
        let slow = SimRanges {
            cut: [1.5, 2.0],
            ..SimRanges::default()
        };
        let longer = simulate_with(&c, &slow, 7, 1, "d");
        assert!(longer.recording.end() > simulate(&c, 7, 1, "d").recording.end() + 3.5);
        assert_ne!(simulate(&c, 7, 1, "d"), simulate(&c, 8, 1, "d"));
    }

    #[test]
    fn touching_strokes_hold_only_before_each_cut() {
        let c = SimConfig::touching_strokes();
        for i in 0..3 {
            let d = simulate(&c, 5, i, "d");
            // A rest at home, a hold above each cut and a rest at the end: k + 2 rests.
            assert_eq!(d.true_pauses.len(), d.cuts + 2);
            assert!(d.true_pauses[1..=d.cuts]
                .iter()
                .all(|p| p[1] - p[0] >= c.pause[0] - 1e-12));
            let r = &d.recording;
            let expected = (r.end() * 100.0).round() as usize + 1;
            assert!(r.len() < expected + 1 && r.len() > expected * 9 / 10);
            let z: Vec<f64> = r.positions().rows().map(|p| p[2]).collect();
            assert!(z.iter().cloned().fold(f64::INFINITY, f64::min) < 0.002);
        }
        // Between two holds: the cut, the rise and the traverse, meeting at rest with no
        // hold, take 1.5-2.4 s.
        let d = simulate(&c, 5, 0, "d");
        let between = d.true_pauses[2][0] - d.true_pauses[1][1];
        assert!((1.5..=2.4).contains(&between), "{between}");
    }

    #[test]
    fn the_image_shows_a_longer_block_for_more_cuts() {
        let c = SimConfig {
            noise: 0.0,
            ..SimConfig::default()
        };
        // Columns that show sand: the block's length in pixels.
        let columns = |i: usize| {
            let d = simulate(&c, 3, i, "d");
            (0..100)
                .filter(|&col| (0..100).any(|row| d.image.data[row * 100 + col] > 140))
                .count()
        };
        assert!(columns(0) < columns(1) && columns(1) < columns(2));
    }
}
