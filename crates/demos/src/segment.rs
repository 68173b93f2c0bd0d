//! Segmentation of a recording at pauses.
//!
//! 1. The recording is resampled to a uniform step (the median step of its timestamps), so
//!    dropped frames and uneven rates do not matter, and smoothed with a Gaussian.
//! 2. The speed is the norm of the smoothed velocity. A candidate pause is where it stays
//!    below a threshold for at least `min_pause`; motion between pauses shorter than
//!    `min_segment`, or travelling less than ten times the marker noise (measured from the
//!    middle of the rest before it to the middle of the rest after, since a stroke's slow
//!    ends lie below the threshold), joins the pause.
//! 3. Each boundary is then refined: the speed of a human point-to-point stroke follows the
//!    minimum-jerk bell `30 s^2 (1 - s)^2` (Flash & Hogan 1985), whose slow start and end
//!    stay below any threshold for tens of milliseconds. A least-squares fit of that bell
//!    (squared, plus a constant: the noise variance; times chosen by the residual of the
//!    speed itself) places a stroke's start and end where the motion really begins and
//!    stops. A piece may hold several strokes joined end to end at an instant of zero speed
//!    (the knife going back up at the bottom of a cut): they meet in the valleys of its
//!    speed (below half the peak on either side, with a stroke on each side that lasts and
//!    travels as a motion piece must), and the piece's start comes from the fit of its
//!    first stroke, its end from that of its last. A poor fit (R^2 < 0.8) keeps the
//!    threshold crossing.
//! 4. A pause is a hold, not a touch: a candidate pause that lasts less than `min_pause`
//!    between the fitted strokes around it is an instant of rest between two strokes (the
//!    low-speed stretch around a touch can pass `min_pause` between the threshold
//!    crossings), and its neighbours become one piece. The test needs no tuning: the
//!    fitted strokes of a touch meet, those of a hold are apart by the hold.
//!
//! Default threshold: the larger of 10 % of the 95th percentile of the speed (a fraction of
//! the typical stroke speed) and three times its 10th percentile (the noise floor of the
//! pauses). Both follow the data, so recordings in millimetres or metres need no flag.

use serde::{Deserialize, Serialize};

use crate::recording::Recording;

/// Segmentation settings; `None` derives the value from the recording.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SegmentConfig {
    /// Speed below which the hand rests (position units per second).
    pub pause_speed: Option<f64>,
    /// Shortest pause, seconds.
    pub min_pause: f64,
    /// Shortest motion piece, seconds.
    pub min_segment: f64,
    /// Standard deviation of the Gaussian smoothing, seconds.
    pub smoothing: f64,
    /// Refine boundaries with the minimum-jerk fit.
    pub refine: bool,
}

impl Default for SegmentConfig {
    fn default() -> Self {
        SegmentConfig {
            pause_speed: None,
            min_pause: 0.15,
            min_segment: 0.15,
            smoothing: 0.04,
            refine: true,
        }
    }
}

impl SegmentConfig {
    /// Checks that every duration is positive and finite, and a given pause speed too;
    /// the error names the setting as its flag does.
    pub fn validate(&self) -> Result<(), String> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!(
                    "{name} must be a positive number of seconds, got {v}"
                ))
            }
        };
        positive("min-pause", self.min_pause)?;
        positive("min-segment", self.min_segment)?;
        positive("smoothing", self.smoothing)?;
        if let Some(v) = self.pause_speed {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("pause-speed must be positive, got {v}"));
            }
        }
        Ok(())
    }
}

/// A recording split at its pauses.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Segmentation {
    /// Resampling step, seconds.
    pub dt: f64,
    /// Time of the first resampled sample.
    pub start: f64,
    /// Position DoFs per sample.
    pub n_dofs: usize,
    /// The pause threshold used.
    pub threshold: f64,
    /// Marker noise estimate (RMS of raw minus smoothed positions).
    pub noise: f64,
    /// Speed of every resampled sample.
    pub speed: Vec<f64>,
    /// Resampled, smoothed positions, row-major.
    pub smoothed: Vec<f64>,
    /// Every pause `[start, end]`, seconds, including rests at the recording's ends.
    pub pauses: Vec<[f64; 2]>,
    /// Every motion piece `[start, end]`, seconds, in order.
    pub pieces: Vec<[f64; 2]>,
    /// Whether both of each piece's boundaries come from the minimum-jerk fit.
    pub refined: Vec<bool>,
}

impl Segmentation {
    /// The time of resampled sample `k`, seconds.
    pub fn time(&self, k: usize) -> f64 {
        self.start + k as f64 * self.dt
    }

    /// Positions of motion piece `i` (row-major), the smoothed samples inside its interval.
    pub fn piece_positions(&self, i: usize) -> Vec<f64> {
        let [a, b] = self.pieces[i];
        let n = self.speed.len();
        let first = (((a - self.start) / self.dt).ceil().max(0.0) as usize).min(n - 1);
        let last = (((b - self.start) / self.dt).floor().max(0.0) as usize).min(n - 1);
        let last = last.max((first + 1).min(n - 1));
        let d = self.n_dofs;
        self.smoothed[first * d..(last + 1) * d].to_vec()
    }

    /// The boundaries between motion and pause (piece starts and ends), excluding the
    /// recording's own first and last instants.
    pub fn boundaries(&self) -> Vec<f64> {
        let end = self.time(self.speed.len() - 1);
        self.pieces
            .iter()
            .flat_map(|p| [p[0], p[1]])
            .filter(|&t| t > self.start + 1e-3 && t < end - 1e-3)
            .collect()
    }
}

/// Splits a recording at its pauses.
///
/// ```
/// use demos::{segment, Recording, SegmentConfig};
/// // Rest, a smooth 5 cm stroke over 0.6 s, rest; 120 Hz.
/// let times: Vec<f64> = (0..240).map(|k| k as f64 / 120.0).collect();
/// let x = |t: f64| {
///     let s = ((t - 0.5) / 0.6).clamp(0.0, 1.0);
///     0.05 * (10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5))
/// };
/// let positions = times.iter().map(|&t| x(t)).collect();
/// let rec = Recording::new(vec!["x".into()], times, positions).unwrap();
/// let s = segment(&rec, &SegmentConfig::default());
/// assert_eq!(s.pieces.len(), 1);
/// assert!((s.pieces[0][0] - 0.5).abs() < 0.02 && (s.pieces[0][1] - 1.1).abs() < 0.02);
/// ```
pub fn segment(rec: &Recording, config: &SegmentConfig) -> Segmentation {
    let d = rec.n_dofs();
    let (dt, raw) = resample(rec);
    let n = raw.len() / d;
    let sigma = (config.smoothing / dt).max(0.5);
    let smoothed = gaussian_smooth(&raw, d, sigma);
    let speed = speed_of(&smoothed, d, dt);
    let noise = noise_estimate(&raw, &smoothed, d);
    let threshold = config
        .pause_speed
        .unwrap_or_else(|| default_threshold(&speed));
    let start = rec.start();
    let time = |k: usize| start + k as f64 * dt;

    let runs = motion_runs(&speed, &smoothed, d, dt, threshold, noise, config);
    let pieces: Vec<[usize; 2]> = runs
        .iter()
        .filter(|r| !r.0)
        .map(|r| [r.1, r.2 - 1])
        .collect();
    let mut intervals: Vec<[f64; 2]> = pieces.iter().map(|p| [time(p[0]), time(p[1])]).collect();
    // Whether each piece's start and end come from the minimum-jerk fit.
    let mut fitted = vec![[false; 2]; pieces.len()];
    if config.refine {
        let motion = Motion {
            speed: &speed,
            smoothed: &smoothed,
            d,
            dt,
        };
        // A stroke lasts and travels at least as long and as far as a motion piece.
        let rule = StrokeRule {
            min_samples: ((config.min_segment / dt).round() as usize).max(1),
            min_travel: 10.0 * noise,
        };
        for (i, piece) in pieces.iter().enumerate() {
            let window = fit_window(&pieces, i, n);
            let ends = fit_ends(&motion, window, *piece, &rule);
            for (e, t) in ends.into_iter().enumerate() {
                if let Some(t) = t {
                    intervals[i][e] = start + t;
                    fitted[i][e] = true;
                }
            }
        }
        merge_short_pauses(&mut intervals, &mut fitted, config.min_pause);
    }
    let end = time(n - 1);
    for iv in intervals.iter_mut() {
        iv[0] = iv[0].clamp(start, end);
        iv[1] = iv[1].clamp(iv[0], end);
    }
    let pauses = pauses_between(&intervals, start, end);
    Segmentation {
        dt,
        start,
        n_dofs: d,
        threshold,
        noise,
        speed,
        smoothed,
        pauses,
        pieces: intervals,
        refined: fitted.iter().map(|f| f[0] && f[1]).collect(),
    }
}

/// Marker noise: the median absolute residual of raw minus smoothed positions per
/// coordinate, as a Gaussian sigma, times sqrt(D).
fn noise_estimate(raw: &[f64], smoothed: &[f64], d: usize) -> f64 {
    let mut r: Vec<f64> = raw
        .iter()
        .zip(smoothed)
        .map(|(a, b)| (a - b).abs())
        .collect();
    1.4826 * median(&mut r) * (d as f64).sqrt()
}

/// The pause threshold derived from the speed: the larger of 10 % of its 95th percentile
/// and three times its 10th percentile.
fn default_threshold(speed: &[f64]) -> f64 {
    let mut s = speed.to_vec();
    s.sort_by(f64::total_cmp);
    let q = |p: f64| s[((s.len() - 1) as f64 * p).round() as usize];
    (0.1 * q(0.95)).max(3.0 * q(0.10))
}

/// Runs of rest (true) and motion (false) of the resampled speed, cleaned: short pauses
/// and short motions flip, and motion that does not travel ten times the noise is rest.
fn motion_runs(
    speed: &[f64],
    smoothed: &[f64],
    d: usize,
    dt: f64,
    threshold: f64,
    noise: f64,
    config: &SegmentConfig,
) -> Vec<(bool, usize, usize)> {
    let rest: Vec<bool> = speed.iter().map(|&v| v < threshold).collect();
    let mut runs = run_lengths(&rest);
    let min_pause = (config.min_pause / dt).round() as usize;
    let min_segment = (config.min_segment / dt).round() as usize;
    flip_short(&mut runs, true, min_pause);
    flip_short(&mut runs, false, min_segment);
    // Motion that does not travel is noise: it joins the pauses around it. A stroke's slow
    // start and end lie below the threshold, so its travel is measured from the middle of
    // the rest before it to the middle of the rest after.
    let min_travel = 10.0 * noise;
    let still: Vec<bool> = (0..runs.len())
        .map(|i| {
            let (rest, a, b) = runs[i];
            if rest {
                return true;
            }
            let a = if i > 0 { (runs[i - 1].1 + a) / 2 } else { a };
            let b = runs.get(i + 1).map_or(b, |next| (b + next.2) / 2);
            travel(smoothed, d, a, b) < min_travel
        })
        .collect();
    for (r, still) in runs.iter_mut().zip(still) {
        r.0 |= still;
    }
    merge(runs)
}

/// The samples the fit of piece `i` of `pieces` (sample ranges) may look at: into the
/// neighbouring pauses up to their middles, or to the recording's ends.
fn fit_window(pieces: &[[usize; 2]], i: usize, n: usize) -> [usize; 2] {
    let lo = if i == 0 {
        0
    } else {
        (pieces[i - 1][1] + pieces[i][0]) / 2
    };
    let hi = if i + 1 == pieces.len() {
        n - 1
    } else {
        (pieces[i][1] + pieces[i + 1][0]) / 2
    };
    [lo, hi]
}

/// How far the positions (`smoothed`, row-major, `d` per sample) get from sample `a`'s over
/// the samples `a..b`.
fn travel(smoothed: &[f64], d: usize, a: usize, b: usize) -> f64 {
    let p0 = &smoothed[a * d..(a + 1) * d];
    (a..b)
        .map(|k| dist(&smoothed[k * d..(k + 1) * d], p0))
        .fold(0.0, f64::max)
}

/// The resampled motion whose strokes are fitted.
struct Motion<'a> {
    /// Speed per sample.
    speed: &'a [f64],
    /// Smoothed positions, row-major.
    smoothed: &'a [f64],
    /// Position DoFs per sample.
    d: usize,
    /// Sampling step, seconds.
    dt: f64,
}

/// The least a stroke lasts (samples) and travels (position units).
struct StrokeRule {
    min_samples: usize,
    min_travel: f64,
}

/// The start and end of the motion piece `piece` (samples) from the minimum-jerk fits of
/// its first and last strokes on `window` (seconds from the first sample; `None` where the
/// fit is poor). One stroke is fitted whole; in a piece of strokes joined end to end
/// ([`stroke_joins`]) the first is fitted up to the first join and the last from the last.
fn fit_ends(
    motion: &Motion,
    window: [usize; 2],
    piece: [usize; 2],
    rule: &StrokeRule,
) -> [Option<f64>; 2] {
    let (speed, dt) = (motion.speed, motion.dt);
    let t = |k: usize| k as f64 * dt;
    let ([lo, hi], [a, b]) = (window, piece);
    // t0 from 0.3 s before the first crossing to 0.1 s after; t1 the mirror image.
    let r0 = |a: usize, b: usize| ((t(a) - 0.3).max(t(lo)), (t(a) + 0.1).min(t(b)));
    let r1 = |a: usize, b: usize| ((t(b) - 0.1).max(t(a)), (t(b) + 0.3).min(t(hi)));
    let joins = stroke_joins(motion, piece, rule);
    match (joins.first(), joins.last()) {
        (Some(&first), Some(&last)) => {
            // The first stroke ends, and the last begins, within 0.1 s of its join.
            let near = |j: usize| (t(j) - 0.1, t(j) + 0.1);
            let start = fit_bell(speed, dt, [lo, first], r0(a, first), near(first));
            let end = fit_bell(speed, dt, [last, hi], near(last), r1(last, b));
            [start.map(|f| f.0), end.map(|f| f.1)]
        }
        _ => match fit_bell(speed, dt, [lo, hi], r0(a, b), r1(a, b)) {
            Some((t0, t1)) => [Some(t0), Some(t1)],
            None => [None, None],
        },
    }
}

/// Where the strokes of the motion piece `[a, b]` (samples) meet: the lowest sample of each
/// valley of its speed, a stretch below half the highest speed before it and half the
/// highest after it in the piece, with a stroke on either side: at least
/// `rule.min_samples` of the piece between the valley and the piece's ends or its
/// neighbouring valleys, travelling at least `rule.min_travel` (a stroke lasts and travels
/// no less than a motion piece). Strokes joined end to end at an instant of zero speed (the
/// knife going back up at the bottom of a cut) make such valleys; the speed of one
/// minimum-jerk stroke rises and falls once and makes none, and a blip of marker noise at a
/// piece's end is no stroke.
fn stroke_joins(motion: &Motion, piece: [usize; 2], rule: &StrokeRule) -> Vec<usize> {
    let [a, b] = piece;
    let v = &motion.speed[a..=b];
    let mut before = v.to_vec();
    for k in 1..before.len() {
        before[k] = before[k].max(before[k - 1]);
    }
    let mut after = v.to_vec();
    for k in (0..after.len().saturating_sub(1)).rev() {
        after[k] = after[k].max(after[k + 1]);
    }
    let low = |k: usize| v[k] < 0.5 * before[k].min(after[k]);
    let stroke = |from: usize, to: usize| {
        to >= from + rule.min_samples
            && travel(motion.smoothed, motion.d, a + from, a + to + 1) >= rule.min_travel
    };
    let mut joins = Vec::new();
    // Where the stroke before the next valley starts: the piece's start, or the last join.
    let mut stroke_from = 0;
    let mut k = 0;
    while k < v.len() {
        if !low(k) {
            k += 1;
            continue;
        }
        let (first, mut lowest) = (k, k);
        while k < v.len() && low(k) {
            if v[k] < v[lowest] {
                lowest = k;
            }
            k += 1;
        }
        let last = k - 1;
        if stroke(stroke_from, first) && stroke(last, v.len() - 1) {
            joins.push(a + lowest);
            stroke_from = lowest;
        }
    }
    joins
}

/// The pauses around and between the motion pieces `intervals` of `[start, end]`.
fn pauses_between(intervals: &[[f64; 2]], start: f64, end: f64) -> Vec<[f64; 2]> {
    let mut pauses = Vec::new();
    let mut at = start;
    for iv in intervals {
        if iv[0] > at + 1e-12 {
            pauses.push([at, iv[0]]);
        }
        at = iv[1];
    }
    if end > at + 1e-12 {
        pauses.push([at, end]);
    }
    pauses
}

/// A pause shorter than `min_pause` after refinement is no pause but a touch: two strokes
/// that meet at rest for an instant (the knife at the bottom of a cut going straight back
/// up, or stopping before it traverses) leave a low-speed stretch that can pass `min_pause`
/// between the threshold crossings, which the fitted strokes shrink to tens of
/// milliseconds, or overlap. Such neighbours become one piece. An end the fit could not
/// place keeps its crossing, which lies inside its stroke: a gap shorter than `min_pause`
/// with it is shorter still in truth. `fitted` says which ends come from the fit.
fn merge_short_pauses(intervals: &mut Vec<[f64; 2]>, fitted: &mut Vec<[bool; 2]>, min_pause: f64) {
    let mut i = 1;
    while i < intervals.len() {
        if intervals[i][0] - intervals[i - 1][1] < min_pause {
            intervals[i - 1][1] = intervals[i][1];
            fitted[i - 1][1] = fitted[i][1];
            intervals.remove(i);
            fitted.remove(i);
        } else {
            i += 1;
        }
    }
}

/// Linear interpolation onto `t0 + k * dt` with `dt` the median timestamp step.
fn resample(rec: &Recording) -> (f64, Vec<f64>) {
    let d = rec.n_dofs();
    let (times, positions) = (rec.times(), rec.positions().as_slice());
    let mut steps: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    let dt = median(&mut steps);
    let (t0, t_end) = (rec.start(), rec.end());
    let n = ((t_end - t0) / dt + 1e-9).floor() as usize + 1;
    let mut out = Vec::with_capacity(n * d);
    let mut j = 0;
    for k in 0..n {
        let t = t0 + k as f64 * dt;
        while j + 2 < times.len() && times[j + 1] < t {
            j += 1;
        }
        let (ta, tb) = (times[j], times[j + 1]);
        let u = ((t - ta) / (tb - ta)).clamp(0.0, 1.0);
        for c in 0..d {
            let (a, b) = (positions[j * d + c], positions[(j + 1) * d + c]);
            out.push(a + u * (b - a));
        }
    }
    (dt, out)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        return 0.0;
    }
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

/// Gaussian smoothing along time (sigma in samples), renormalised at the ends.
fn gaussian_smooth(x: &[f64], d: usize, sigma: f64) -> Vec<f64> {
    let n = x.len() / d;
    let r = (3.0 * sigma).ceil() as isize;
    let kernel: Vec<f64> = (-r..=r)
        .map(|k| (-0.5 * (k as f64 / sigma).powi(2)).exp())
        .collect();
    let mut out = vec![0.0; x.len()];
    for i in 0..n {
        let mut wsum = 0.0;
        let mut acc = vec![0.0; d];
        for (ki, k) in (-r..=r).enumerate() {
            let j = i as isize + k;
            if j < 0 || j >= n as isize {
                continue;
            }
            let w = kernel[ki];
            wsum += w;
            for c in 0..d {
                acc[c] += w * x[j as usize * d + c];
            }
        }
        for c in 0..d {
            out[i * d + c] = acc[c] / wsum;
        }
    }
    out
}

fn dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// Central differences (one-sided at the ends), as a speed.
fn speed_of(x: &[f64], d: usize, dt: f64) -> Vec<f64> {
    let n = x.len() / d;
    (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
            let span = (b - a).max(1) as f64 * dt;
            dist(&x[b * d..(b + 1) * d], &x[a * d..(a + 1) * d]) / span
        })
        .collect()
}

/// `(is_rest, start, end_exclusive)` runs.
fn run_lengths(rest: &[bool]) -> Vec<(bool, usize, usize)> {
    let mut runs: Vec<(bool, usize, usize)> = Vec::new();
    for (i, &r) in rest.iter().enumerate() {
        match runs.last_mut() {
            Some(last) if last.0 == r => last.2 = i + 1,
            _ => runs.push((r, i, i + 1)),
        }
    }
    runs
}

/// Interior runs of kind `kind` shorter than `min` samples become the other kind.
fn flip_short(runs: &mut Vec<(bool, usize, usize)>, kind: bool, min: usize) {
    let last = runs.len().saturating_sub(1);
    for (i, r) in runs.iter_mut().enumerate() {
        // A rest at the recording's ends is a rest, however short; motion is motion.
        let edge = i == 0 || i == last;
        if r.0 == kind && r.2 - r.1 < min && !(edge && kind) {
            r.0 = !kind;
        }
    }
    *runs = merge(std::mem::take(runs));
}

fn merge(runs: Vec<(bool, usize, usize)>) -> Vec<(bool, usize, usize)> {
    let mut out: Vec<(bool, usize, usize)> = Vec::new();
    for r in runs {
        match out.last_mut() {
            Some(last) if last.0 == r.0 => last.2 = r.2,
            _ => out.push(r),
        }
    }
    out
}

/// The minimum-jerk speed bell, `30 s^2 (1 - s)^2` on `0 < s < 1`.
fn bell(s: f64) -> f64 {
    if s <= 0.0 || s >= 1.0 {
        0.0
    } else {
        30.0 * s * s * (1.0 - s) * (1.0 - s)
    }
}

/// Fits the speed on the samples of `window` with the minimum-jerk bell from `t0` to `t1`,
/// `sqrt(A bell((t - t0) / (t1 - t0))^2 + c)`, searching `t0` in `r0` and `t1` in `r1`
/// (seconds from the recording's first sample). `None` when the fit explains less than
/// 80 % of the speed's variance.
///
/// Marker noise adds a constant `c` (its variance) to the expected squared speed
/// `E[|v + n|^2]`, so for given `t0` and `t1`, `A` and `c` are the least-squares fit of the
/// squared speed, which is linear in them. The times are chosen by the residual of the speed
/// itself: the noise of a squared speed grows with the speed and would let the fast middle
/// of the stroke outweigh its slow ends, where the boundaries are.
fn fit_bell(
    speed: &[f64],
    dt: f64,
    window: [usize; 2],
    r0: (f64, f64),
    r1: (f64, f64),
) -> Option<(f64, f64)> {
    let [lo, hi] = window;
    let ts: Vec<f64> = (lo..=hi).map(|k| k as f64 * dt).collect();
    let v = &speed[lo..=hi];
    let vs: Vec<f64> = v.iter().map(|v| v * v).collect();
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var: f64 = v.iter().map(|v| (v - mean).powi(2)).sum();
    if var <= 0.0 {
        return None;
    }
    let sv: f64 = vs.iter().sum();
    let sse = |t0: f64, t1: f64| -> f64 {
        let span = t1 - t0;
        if span <= 2.0 * dt {
            return f64::INFINITY;
        }
        let model = |t: f64| bell((t - t0) / span).powi(2);
        let (mut sm, mut smm, mut svm) = (0.0, 0.0, 0.0);
        for (&t, &v2) in ts.iter().zip(&vs) {
            let m = model(t);
            sm += m;
            smm += m * m;
            svm += v2 * m;
        }
        let det = n * smm - sm * sm;
        if det <= 0.0 {
            return f64::INFINITY;
        }
        let a = (n * svm - sm * sv) / det;
        if a <= 0.0 {
            return f64::INFINITY;
        }
        let c = (sv - a * sm) / n;
        ts.iter()
            .zip(v)
            .map(|(&t, &v)| (v - (a * model(t) + c).max(0.0).sqrt()).powi(2))
            .sum()
    };
    let search = |r0: (f64, f64), r1: (f64, f64), step: f64| {
        let mut best = (f64::INFINITY, r0.0, r1.0);
        let mut t0 = r0.0;
        while t0 <= r0.1 + 1e-12 {
            let mut t1 = r1.0;
            while t1 <= r1.1 + 1e-12 {
                let e = sse(t0, t1);
                if e < best.0 {
                    best = (e, t0, t1);
                }
                t1 += step;
            }
            t0 += step;
        }
        best
    };
    let coarse = search(r0, r1, 0.01);
    if !coarse.0.is_finite() {
        return None;
    }
    let fine = search(
        (coarse.1 - 0.01, coarse.1 + 0.01),
        (coarse.2 - 0.01, coarse.2 + 0.01),
        0.001,
    );
    let best = if fine.0 < coarse.0 { fine } else { coarse };
    (1.0 - best.0 / var >= 0.8).then_some((best.1, best.2))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rest, a minimum-jerk stroke of 5 cm over 0.6 s, rest; 120 Hz, noise-free.
    fn stroke() -> Recording {
        let mj = |s: f64| {
            let s = s.clamp(0.0, 1.0);
            10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5)
        };
        let times: Vec<f64> = (0..240).map(|k| k as f64 / 120.0).collect();
        let positions = times
            .iter()
            .flat_map(|&t| [0.05 * mj((t - 0.5) / 0.6), 0.0])
            .collect();
        Recording::new(vec!["x".into(), "z".into()], times, positions).unwrap()
    }

    #[test]
    fn a_clean_stroke_is_found_where_it_starts_and_stops() {
        let s = segment(&stroke(), &SegmentConfig::default());
        assert_eq!(s.pieces.len(), 1, "{:?}", s.pieces);
        assert!(s.refined[0]);
        let [a, b] = s.pieces[0];
        assert!((a - 0.5).abs() < 0.02 && (b - 1.1).abs() < 0.02, "{a} {b}");
        assert_eq!(s.pauses.len(), 2);
        // Without refinement the threshold crossings lie well inside the stroke.
        let cfg = SegmentConfig {
            refine: false,
            ..SegmentConfig::default()
        };
        let raw = segment(&stroke(), &cfg);
        assert!(raw.pieces[0][0] > a + 0.02, "{:?}", raw.pieces);
    }

    #[test]
    fn resampling_fills_dropped_frames() {
        let full = stroke();
        let mut times = full.times().to_vec();
        let mut positions = full.positions().as_slice().to_vec();
        times.remove(100);
        positions.drain(200..202);
        let r = Recording::new(full.dof_names().to_vec(), times, positions).unwrap();
        let (dt, x) = resample(&r);
        assert!((dt - 1.0 / 120.0).abs() < 1e-12);
        assert_eq!(x.len(), 240 * 2);
    }

    /// Two minimum-jerk strokes at 100 Hz, noise-free: 5 cm along x over 0.6 s from 0.5 s,
    /// a hold of `hold` seconds, then 3 cm up over 0.5 s, and a rest to 2.6 s + `hold`.
    fn two_strokes(hold: f64) -> Recording {
        let mj = |s: f64| {
            let s = s.clamp(0.0, 1.0);
            10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5)
        };
        let times: Vec<f64> = (0..((260.0 + 100.0 * hold) as usize))
            .map(|k| k as f64 / 100.0)
            .collect();
        let positions = times
            .iter()
            .flat_map(|&t| {
                [
                    0.05 * mj((t - 0.5) / 0.6),
                    0.03 * mj((t - 1.1 - hold) / 0.5),
                ]
            })
            .collect();
        Recording::new(vec!["x".into(), "z".into()], times, positions).unwrap()
    }

    #[test]
    fn an_instant_of_zero_speed_is_no_pause_and_a_hold_is() {
        // The strokes meet at rest for an instant: one piece from the first stroke's start
        // to the second's end.
        let s = segment(&two_strokes(0.0), &SegmentConfig::default());
        assert_eq!(s.pieces.len(), 1, "{:?}", s.pieces);
        let [a, b] = s.pieces[0];
        assert!((a - 0.5).abs() < 0.02 && (b - 1.6).abs() < 0.02, "{a} {b}");
        // A hold of 0.3 s between them is a pause.
        let s = segment(&two_strokes(0.3), &SegmentConfig::default());
        assert_eq!(s.pieces.len(), 2, "{:?}", s.pieces);
        let pause = [s.pieces[0][1], s.pieces[1][0]];
        assert!(
            (pause[0] - 1.1).abs() < 0.02 && (pause[1] - 1.4).abs() < 0.02,
            "{pause:?}"
        );
    }

    #[test]
    fn strokes_meet_in_the_valleys_of_the_speed() {
        // Two bells end to end, the second half as fast: one join, where they meet.
        let speed: Vec<f64> = (0..200)
            .map(|k| {
                let t = k as f64 / 100.0;
                bell(t / 1.0) + 0.5 * bell((t - 1.0) / 0.8)
            })
            .collect();
        let joins_of = |speed: &[f64], min_travel: f64| {
            // The positions of a motion along one axis at that speed.
            let smoothed: Vec<f64> = speed
                .iter()
                .scan(0.0, |x, v| {
                    *x += v * 0.01;
                    Some(*x)
                })
                .collect();
            let motion = Motion {
                speed,
                smoothed: &smoothed,
                d: 1,
                dt: 0.01,
            };
            let rule = StrokeRule {
                min_samples: 15,
                min_travel,
            };
            stroke_joins(&motion, [0, speed.len() - 1], &rule)
        };
        let joins = joins_of(&speed, 0.1);
        assert_eq!(joins.len(), 1, "{joins:?}");
        assert!(joins[0].abs_diff(100) <= 1, "{joins:?}");
        // Unless the second stroke is too short a way to be one (it travels 0.4).
        assert!(joins_of(&speed, 0.5).is_empty());
        // One bell has none, nor a shallow dip between two bells that overlap.
        assert!(joins_of(&speed[..100], 0.1).is_empty());
        let overlapping: Vec<f64> = (0..200)
            .map(|k| bell(k as f64 / 120.0) + bell((k as f64 - 70.0) / 120.0))
            .collect();
        assert!(joins_of(&overlapping, 0.1).is_empty());
    }

    #[test]
    fn short_flickers_are_cleaned() {
        let mut runs = vec![
            (true, 0, 50),
            (false, 50, 52),
            (true, 52, 100),
            (false, 100, 200),
        ];
        flip_short(&mut runs, true, 10);
        flip_short(&mut runs, false, 10);
        assert_eq!(runs, vec![(true, 0, 100), (false, 100, 200)]);
    }
}
