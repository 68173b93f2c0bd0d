//! Executing a segmented motion online: a dynamical system that a controller steps at its own
//! rate, with phase stopping and two ways of joining segments.
//!
//! The offline roll-out ([`crate::rollout_motions`]) starts every segment from rest, at its own
//! predicted start or at the previous end. A robot cannot follow a position jump and is slowed
//! by a stop at every boundary; [`Executor`] instead holds the motion's segments and advances
//! one step per call:
//!
//! * [`Joining::Stop`]: the next segment starts where the current one is, at rest, when the
//!   current one has run its roll-out's steps (or, optionally, once it has converged). Stepped
//!   at the DMP's own `dt` with no measured state, this gives the `PreviousEnd` roll-out bit for
//!   bit. With blend zones ([`Blend`]) the boundaries in free space are rounded instead: the
//!   next segment starts before the current one ends and the command blends the two.
//! * [`Joining::Smooth`]: the next segment starts from the current position **and velocity**,
//!   when the current segment has run a fraction of its roll-out ([`SwitchAt::Phase`]) or
//!   when its position has **arrived** within a distance of its goal ([`SwitchAt::Arrive`],
//!   or at the end of its roll-out if it never does). Position and
//!   velocity are continuous across every boundary; the next segment's forcing term is unchanged
//!   (under pydmps, its amplitude `g - y0` keeps the predicted y0), only its initial state
//!   differs, and the spring-damper carries the difference away.
//!
//! With a measured robot state, time slows when the robot lags (phase stopping, Ijspeert et al.
//! 2013): each step advances the DMP by `dt / (1 + k |measured - y|²)`, the canonical system and
//! the transformation system alike (as pydmps' `error_coupling`), so the commanded state waits
//! for the robot and resumes when it has caught up.
//!
//! ```
//! use dmp::{DmpBatch, DmpConfig, Executor, ExecutorConfig};
//! let c = DmpConfig::new(2, 5, 25.0, 0.01).unwrap();
//! // Two segments of 2 DoF: (0, 0) -> (1, 0), then -> (1, 1).
//! let segments = DmpBatch::new(
//!     c,
//!     vec![0.0, 0.0, 1.0, 0.0],
//!     vec![1.0, 0.0, 1.0, 1.0],
//!     vec![0.0; 2 * 2 * 5],
//!     vec![1.0, 1.0],
//! )
//! .unwrap();
//! let mut executor = Executor::new(&segments, 2, ExecutorConfig::smooth(0.8)).unwrap();
//! let dt = 0.002; // a 500 Hz controller
//! while !executor.is_finished() {
//!     let state = executor.step(dt, None).unwrap();
//!     assert!(state.y.iter().all(|v| v.is_finite()));
//! }
//! assert_eq!(executor.boundaries().len(), 1);
//! assert_eq!(executor.boundaries()[0].velocity_jump, 0.0);
//! ```

use serde::{Deserialize, Serialize};
use wide::f64x4;

use crate::config::{Basis, DmpConfig, Formulation};
use crate::error::{check_finite, check_len, DmpError, Result};
use crate::params::DmpBatch;
use crate::rollout::fill_features;

mod blending;
use blending::Blending;

/// Where smooth joining switches when nothing else says: after 70 % of a segment's roll-out.
/// Measured on the pick-and-place-random run of `dsdnet reproduce` (100 % of the blocks, 27 %
/// shorter than stop joining; docs/dmp.md). Motions whose segments do their work in their
/// last steps (the cutting strokes) need 1.0: see `tasks::WorldConfig::smooth_switch_at`.
pub const DEFAULT_SWITCH_AT: f64 = 0.7;

/// Default phase-stopping gain `k` (per squared unit of position): the DMP runs at half speed
/// when the robot is 0.1 units behind. Set it for the units of your task.
pub const DEFAULT_PHASE_STOP_GAIN: f64 = 100.0;

/// A segment waiting to converge ([`Joining::Stop`] with [`Convergence`]) hands over after at
/// most this many times its roll-out's duration.
pub const MAX_CONVERGENCE_OVERRUN: f64 = 4.0;

/// The most rows [`execute`] records (times the DoF count, it bounds its memory).
pub const MAX_EXECUTION_VALUES: usize = 50_000_000;

/// Segments of more steps × basis functions than this get no precomputed forcing table (the
/// executor then evaluates the basis at every step, which agrees with the roll-out to a few ulp
/// instead of bit for bit).
const MAX_TABLE_ENTRIES: usize = 1 << 22;

/// Tolerances under which a segment counts as converged to its goal.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Convergence {
    /// Largest |y - g| over the DoFs; with a measured state, the robot's position is the one
    /// compared (the next segment waits until the robot has arrived).
    pub position: f64,
    /// Largest |dy| over the DoFs (units per second).
    pub velocity: f64,
}

/// How the next segment of a motion takes over from the current one.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Joining {
    /// From the current position at rest, when the current segment has run its roll-out's
    /// steps, or (with `converged`) once it is within the tolerances of its goal.
    Stop {
        /// Hand over early once the segment is within these tolerances of its goal.
        #[serde(default)]
        converged: Option<Convergence>,
        /// Blend zones: boundaries in free space where the next segment starts before the
        /// current one ends and the two are blended ([`Blend`]).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        blend: Option<Blend>,
    },
    /// From the current position and velocity, at the switch point.
    Smooth {
        /// When the current segment hands over.
        switch_at: SwitchAt,
    },
}

names::value_enum! {
    /// A joining rule by name, as the command line's `--joining` and Python's `joining` give it:
    /// [`ExecutorConfig::named`] makes the configuration.
    ///
    /// ```
    /// assert_eq!("smooth".parse(), Ok(dmp::JoiningKind::Smooth));
    /// assert_eq!(
    ///     "jump".parse::<dmp::JoiningKind>().unwrap_err().to_string(),
    ///     "unknown joining 'jump' (expected stop or smooth)"
    /// );
    /// ```
    pub enum JoiningKind : "joining" {
        /// [`Joining::Stop`].
        Stop,
        /// [`Joining::Smooth`].
        Smooth,
    }
}

impl std::fmt::Display for JoiningKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.into())
    }
}

/// When a segment of smooth joining hands over to the next.
///
/// In files a phase is a number and arrival an object: `"switch_at": 0.7`,
/// `"switch_at": {"arrive_within": 0.01}`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum SwitchAt {
    /// After the share (in (0, 1]) of the segment's roll-out.
    Phase(f64),
    /// When the position is within the distance `within` (Euclidean, over the DoFs, in the
    /// task's units) of the segment's goal, or at the end of its roll-out, whichever comes
    /// first. With a measured state the robot's position is the one compared: the next
    /// segment starts when the robot has arrived.
    Arrive {
        /// The arrival distance (> 0).
        #[serde(rename = "arrive_within")]
        within: f64,
        /// Segments that are no stroke into the work pass their goal as a via point, within
        /// a distance of their own (default: every segment arrives within `within`).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        via: Option<ViaPoints>,
    },
}

/// Which segments of an arrival-joined motion pass their goal as **via points**: a segment
/// whose goal lies below its start along the DoF `down` is a stroke into the work (a cut, a
/// press) and must arrive within the arrival distance; every other segment (a lift, a
/// traverse) hands over once within `within` of its goal, rounding the corner by at most
/// that much. Industrial controllers join waypoints the same way: fine points where the tool
/// acts, blend zones where it only passes.
///
/// ```
/// use dmp::{DmpBatch, DmpConfig, ExecutorConfig, SwitchAt, ViaPoints};
/// let c = DmpConfig::new(2, 5, 25.0, 0.01).unwrap();
/// // Down to (0, 0), up and over to (1, 1), down to (1, 0).
/// let segments = DmpBatch::new(c, vec![0.0, 1.0, 0.0, 0.0, 1.0, 1.0],
///     vec![0.0, 0.0, 1.0, 1.0, 1.0, 0.0], vec![0.0; 30], vec![1.0; 3]).unwrap();
/// let strict = SwitchAt::Arrive { within: 0.001, via: None };
/// let via = SwitchAt::Arrive { within: 0.001, via: Some(ViaPoints { down: 1, within: 0.1 }) };
/// let run = |s| dmp::execute(&segments, 3, &ExecutorConfig::smooth_at(s), 0.01).unwrap();
/// let (strict, via) = (run(strict), run(via));
/// assert!(via.duration() < strict.duration()); // the corner over the top is rounded
/// let bottom = |e: &dmp::Execution| e.y.chunks(2).map(|p| p[1]).fold(1.0f64, f64::min);
/// assert!(bottom(&via) < 0.002); // both strokes still reach the bottom
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ViaPoints {
    /// The DoF along which a stroke goes down (the cutting worlds' height, DoF 1).
    pub down: usize,
    /// The via points' hand-over distance (> 0).
    #[serde(rename = "via_within")]
    pub within: f64,
}

/// **Blend zones** of stop joining: at a boundary in free space the next segment starts,
/// from rest at the point where the current one will end, before the current one has ended,
/// and the command passes from one to the other with a smoothstep weight over the overlap
/// (position and velocity continuous). After the overlap the motion is the next segment's
/// own, as stop joining runs it, only earlier: the corner is rounded inside the overlap and
/// nowhere else. Boundaries outside the zone (where the tool acts: a grasp, a release, the
/// bottom of a cut) stay stops. Industrial controllers join waypoints the same way: fine
/// points where the tool works, blend zones where it only passes.
///
/// ```
/// use dmp::{Blend, BlendZone, DmpBatch, DmpConfig, ExecutorConfig, Joining};
/// let c = DmpConfig::new(2, 5, 25.0, 0.01).unwrap();
/// // Up to (0, 1), over to (1, 1), down to (1, 0): the two corners are at the top.
/// let segments = DmpBatch::new(c, vec![0.0, 0.0, 0.0, 1.0, 1.0, 1.0],
///     vec![0.0, 1.0, 1.0, 1.0, 1.0, 0.0], vec![0.0; 30], vec![1.0; 3]).unwrap();
/// let stop = ExecutorConfig::stop();
/// let zone = Some(BlendZone { dof: 1, above: 0.5 });
/// let blend = ExecutorConfig { joining: Joining::Stop { converged: None,
///     blend: Some(Blend { overlap: 0.4, zone }) }, ..stop };
/// let run = |o| dmp::execute(&segments, 3, &o, 0.01).unwrap();
/// let (stop, blend) = (run(stop), run(blend));
/// assert!(blend.duration() < 0.8 * stop.duration()); // two overlaps of 40 %
/// assert!(blend.boundaries.iter().all(|b| b.velocity_jump < 1e-3));
/// let end = |e: &dmp::Execution| e.y[e.y.len() - 2..].to_vec();
/// assert_eq!(end(&stop), end(&blend)); // the last segment runs as stop joining's
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Blend {
    /// The overlap, a share in (0, 1) of the shorter of the two segments' roll-outs.
    pub overlap: f64,
    /// The boundaries that blend (default: every one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zone: Option<BlendZone>,
}

/// Where a [`Blend`] applies: at the boundaries whose point (the ending segment's goal) lies
/// at or above `above` along DoF `dof` (pick-and-place: the height, above the blocks).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BlendZone {
    /// The DoF that says how high a boundary is.
    pub dof: usize,
    /// The lowest boundary that blends, in the DoF's units.
    pub above: f64,
}

impl Blend {
    /// Checks the overlap (in (0, 1)) and the zone's height (finite).
    pub fn validate(&self) -> Result<()> {
        if !(self.overlap > 0.0 && self.overlap < 1.0) {
            return Err(DmpError::InvalidOption {
                name: "blend overlap",
                value: self.overlap,
                expected: "a share in (0, 1)",
            });
        }
        match self.zone {
            Some(z) if !z.above.is_finite() => Err(DmpError::InvalidOption {
                name: "blend zone height",
                value: z.above,
                expected: "finite",
            }),
            _ => Ok(()),
        }
    }
}

impl SwitchAt {
    /// Checks the share (in (0, 1]) or the distance (finite, > 0).
    pub fn validate(&self) -> Result<()> {
        match *self {
            SwitchAt::Phase(value) if !(value > 0.0 && value <= 1.0) => {
                Err(DmpError::InvalidSwitchPoint { value })
            }
            SwitchAt::Arrive { within, .. } if !(within.is_finite() && within > 0.0) => {
                Err(DmpError::InvalidOption {
                    name: "arrival distance",
                    value: within,
                    expected: "finite and > 0",
                })
            }
            SwitchAt::Arrive { via: Some(v), .. } if !(v.within.is_finite() && v.within > 0.0) => {
                Err(DmpError::InvalidOption {
                    name: "via-point distance",
                    value: v.within,
                    expected: "finite and > 0",
                })
            }
            _ => Ok(()),
        }
    }
}

impl std::fmt::Display for SwitchAt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SwitchAt::Phase(p) => write!(f, "{p}"),
            SwitchAt::Arrive { within, via: None } => write!(f, "arrive (within {within})"),
            SwitchAt::Arrive {
                within,
                via: Some(v),
            } => write!(
                f,
                "arrive (strokes within {within}, via points within {})",
                v.within
            ),
        }
    }
}

impl Joining {
    /// The name used on the command line and in files (`stop` or `smooth`).
    pub fn name(&self) -> &'static str {
        match self {
            Joining::Stop { .. } => "stop",
            Joining::Smooth { .. } => "smooth",
        }
    }
}

/// Everything an [`Executor`] needs besides the motion itself.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExecutorConfig {
    /// How one segment hands over to the next.
    pub joining: Joining,
    /// Phase-stopping gain `k` (>= 0; 0 ignores measured states).
    pub phase_stop_gain: f64,
}

impl Default for ExecutorConfig {
    fn default() -> Self {
        ExecutorConfig::stop()
    }
}

impl ExecutorConfig {
    /// Stop joining at the end of each roll-out, default phase stopping.
    pub fn stop() -> Self {
        ExecutorConfig {
            joining: Joining::Stop {
                converged: None,
                blend: None,
            },
            phase_stop_gain: DEFAULT_PHASE_STOP_GAIN,
        }
    }

    /// Stop joining with blend zones ([`Blend`]), default phase stopping.
    pub fn blend(blend: Blend) -> Self {
        ExecutorConfig {
            joining: Joining::Stop {
                converged: None,
                blend: Some(blend),
            },
            phase_stop_gain: DEFAULT_PHASE_STOP_GAIN,
        }
    }

    /// Smooth joining after the share `switch_at` of each roll-out, default phase stopping
    /// (checked by [`Executor::new`]).
    pub fn smooth(switch_at: f64) -> Self {
        ExecutorConfig::smooth_at(SwitchAt::Phase(switch_at))
    }

    /// Smooth joining when each segment arrives within `within` of its goal (or at the end
    /// of its roll-out), default phase stopping.
    pub fn arrive(within: f64) -> Self {
        ExecutorConfig::smooth_at(SwitchAt::Arrive { within, via: None })
    }

    /// Smooth joining at `switch_at`, default phase stopping.
    pub fn smooth_at(switch_at: SwitchAt) -> Self {
        ExecutorConfig {
            joining: Joining::Smooth { switch_at },
            phase_stop_gain: DEFAULT_PHASE_STOP_GAIN,
        }
    }

    /// The configuration of a joining rule by name, with a switch point for smooth joining
    /// (default [`DEFAULT_SWITCH_AT`]) and default phase stopping.
    ///
    /// ```
    /// use dmp::{ExecutorConfig, Joining, JoiningKind, SwitchAt};
    /// let c = ExecutorConfig::named(JoiningKind::Smooth, Some(SwitchAt::Phase(0.8))).unwrap();
    /// assert_eq!(c.joining, Joining::Smooth { switch_at: SwitchAt::Phase(0.8) });
    /// let arrive = SwitchAt::Arrive { within: 0.01, via: None };
    /// let smooth = ExecutorConfig::named(JoiningKind::Smooth, Some(arrive)).unwrap();
    /// assert_eq!(smooth, ExecutorConfig::arrive(0.01));
    /// assert!(ExecutorConfig::named(JoiningKind::Stop, Some(SwitchAt::Phase(0.8))).is_err());
    /// ```
    pub fn named(joining: JoiningKind, switch_at: Option<SwitchAt>) -> Result<Self> {
        let config = match (joining, switch_at) {
            (JoiningKind::Stop, None) => ExecutorConfig::stop(),
            (JoiningKind::Stop, Some(_)) => return Err(DmpError::SwitchPointWithStop),
            (JoiningKind::Smooth, s) => {
                ExecutorConfig::smooth_at(s.unwrap_or(SwitchAt::Phase(DEFAULT_SWITCH_AT)))
            }
        };
        config.validate()?;
        Ok(config)
    }

    /// Checks the switch point, the gain and the tolerances.
    pub fn validate(&self) -> Result<()> {
        let nonnegative = |name: &'static str, value: f64| {
            if value.is_finite() && value >= 0.0 {
                Ok(())
            } else {
                Err(DmpError::InvalidOption {
                    name,
                    value,
                    expected: "finite and >= 0",
                })
            }
        };
        nonnegative("phase_stop_gain", self.phase_stop_gain)?;
        match self.joining {
            Joining::Smooth { switch_at } => switch_at.validate()?,
            Joining::Stop {
                converged: Some(_),
                blend: Some(_),
            } => return Err(DmpError::BlendWithConvergence),
            Joining::Stop {
                converged: Some(c), ..
            } => {
                nonnegative("convergence position tolerance", c.position)?;
                nonnegative("convergence velocity tolerance", c.velocity)?;
            }
            Joining::Stop { blend: Some(b), .. } => b.validate()?,
            Joining::Stop { .. } => {}
        }
        Ok(())
    }
}

/// One hand-over from a segment to the next.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Boundary {
    /// The segment that starts.
    pub segment: usize,
    /// The step (0-based row of the executed motion) that is the new segment's first.
    pub step: usize,
    /// Largest change of position over the DoFs between the old segment's last state and the
    /// new segment's initial state.
    pub position_jump: f64,
    /// The same for the velocity (units per second).
    pub velocity_jump: f64,
}

/// The commanded state after a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State<'a> {
    /// Position, one value per DoF.
    pub y: &'a [f64],
    /// Velocity in wall time (units per second).
    pub dy: &'a [f64],
    /// Acceleration in wall time (units per second², for a constant rate).
    pub ddy: &'a [f64],
    /// The segment that made this step.
    pub segment: usize,
}

/// One segment as the executor runs it.
#[derive(Clone, Debug)]
struct Segment {
    tau: f64,
    /// The roll-out's steps at the DMP's dt, and their duration.
    steps: usize,
    duration: f64,
    /// Predicted start (used by the first segment only) and goal.
    y0: Vec<f64>,
    goal: Vec<f64>,
    /// Weights in blocks of four DoFs: `[n_bfs][group]`.
    w: Vec<f64x4>,
    /// The forcing sums `Σ φ_i w_i` of the roll-out's phases at the DMP's dt, in its order of
    /// operations, `[steps][group]` (they depend on the phase only).
    table: Option<Vec<f64x4>>,
}

impl Segment {
    /// The distance within which this segment has arrived: `within` for a stroke (its goal
    /// below its start along `via.down`) or without via points, the via points' otherwise.
    fn arrival_distance(&self, within: f64, via: Option<ViaPoints>) -> f64 {
        match via {
            Some(v) if self.goal[v.down] >= self.y0[v.down] => v.within,
            _ => within,
        }
    }
}

/// The integration state of the current segment, DoFs in blocks of four.
#[derive(Clone, Debug)]
struct Lanes {
    y: Vec<f64x4>,
    /// pydmps' `dy` (the velocity in DMP time).
    dy: Vec<f64x4>,
    /// pydmps' `ddy` of the last step.
    ddy: Vec<f64x4>,
    goal: Vec<f64x4>,
    /// Forcing amplitude: `g - y0` (pydmps) or 1 (robust).
    scale: Vec<f64x4>,
    /// The y0 of the current segment's forcing amplitude `g - y0` (kept for goal changes).
    start: Vec<f64x4>,
}

/// A motion of `count` DMP segments, stepped in closed loop at any rate.
///
/// Stepping does not allocate: every buffer is sized when the executor is made.
///
/// ```
/// use dmp::{fit, DmpBatch, DmpConfig, Executor, ExecutorConfig};
/// let config = DmpConfig::new(2, 20, 7.0, 0.015).unwrap();
/// let up = fit(&config, &[0.2, 0.0, 0.2, 0.6]).unwrap();
/// let right = fit(&config, &[0.2, 0.6, 0.4, 0.6]).unwrap();
/// let segments = DmpBatch::from_dmps(&config, &[up, right]).unwrap();
/// let mut executor = Executor::new(&segments, 2, ExecutorConfig::stop()).unwrap();
/// // A robot that closes 5 % of its distance to the command per 2 ms controller step: the
/// // motion waits for it (phase stopping), so it takes longer than its 2 x 495 steps.
/// let mut robot = vec![0.2, 0.0];
/// let mut steps = 0;
/// while !executor.is_finished() {
///     let state = executor.step(0.002, Some(&robot)).unwrap();
///     for (r, y) in robot.iter_mut().zip(state.y) {
///         *r += 0.05 * (y - *r);
///     }
///     steps += 1;
/// }
/// assert!(steps > 990);
/// assert_eq!(executor.boundaries().len(), 1);
/// assert!((robot[0] - 0.4).abs() < 0.02 && (robot[1] - 0.6).abs() < 0.02);
/// ```
#[derive(Clone, Debug)]
pub struct Executor {
    config: DmpConfig,
    options: ExecutorConfig,
    basis: Basis,
    segments: Vec<Segment>,
    lanes: Lanes,
    current: usize,
    /// Canonical phase and elapsed DMP time of the current segment.
    x: f64,
    elapsed: f64,
    /// Steps of the current segment, and whether they all ran at the DMP's dt (so the
    /// precomputed table holds their activations).
    segment_steps: usize,
    on_table: bool,
    finished: bool,
    steps: usize,
    phi: Vec<f64>,
    /// The step's forcing sums `Σ φ_i w_i`, per block of four DoFs.
    acc: Vec<f64x4>,
    out: [Vec<f64>; 3],
    /// The last measured state, when the last step had one.
    measured: Vec<f64>,
    has_measured: bool,
    boundaries: Vec<Boundary>,
    /// With blend zones: the next segment's own run during an overlap.
    blending: Option<Box<Blending>>,
}

impl Executor {
    /// An executor for the first `count` DMPs of `segments` (all of one configuration).
    pub fn new(segments: &DmpBatch, count: usize, options: ExecutorConfig) -> Result<Self> {
        check_request(segments, count, &options)?;
        let config = segments.config.clone();
        let (d, n) = (config.n_dofs, config.n_bfs);
        let groups = d.div_ceil(4);
        let basis = config.basis();
        let built = build_segments(segments, count, &basis)?;
        let zeros = vec![f64x4::ZERO; groups];
        let mut executor = Executor {
            options,
            basis,
            segments: built,
            lanes: Lanes {
                y: zeros.clone(),
                dy: zeros.clone(),
                ddy: zeros.clone(),
                goal: zeros.clone(),
                scale: zeros.clone(),
                start: zeros,
            },
            current: 0,
            x: 1.0,
            elapsed: 0.0,
            segment_steps: 0,
            on_table: true,
            finished: false,
            steps: 0,
            phi: vec![0.0; n],
            acc: vec![f64x4::ZERO; groups],
            out: [vec![0.0; d], vec![0.0; d], vec![0.0; d]],
            measured: vec![0.0; d],
            has_measured: false,
            boundaries: Vec::with_capacity(count),
            blending: None,
            config,
        };
        executor.begin(0, Start::Predicted);
        if let Joining::Stop {
            blend: Some(blend), ..
        } = options.joining
        {
            executor.blending = Some(Box::new(Blending::new(&executor, blend)));
        }
        Ok(executor)
    }

    /// The DMP configuration of every segment.
    pub fn config(&self) -> &DmpConfig {
        &self.config
    }

    /// The executor's options.
    pub fn options(&self) -> &ExecutorConfig {
        &self.options
    }

    /// Number of segments of the motion.
    pub fn count(&self) -> usize {
        self.segments.len()
    }

    /// The segment the next step belongs to.
    pub fn segment(&self) -> usize {
        self.current
    }

    /// Steps taken so far.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Canonical phase of the current segment (1 at its start, decaying).
    pub fn phase(&self) -> f64 {
        self.x
    }

    /// Share of the current segment's roll-out duration that has elapsed (DMP time, which
    /// phase stopping slows).
    pub fn progress(&self) -> f64 {
        self.elapsed / self.segments[self.current].duration
    }

    /// Whether the last segment has run its course. Stepping on integrates the last DMP
    /// further, towards its goal.
    pub fn is_finished(&self) -> bool {
        self.finished
    }

    /// The hand-overs so far, in order.
    pub fn boundaries(&self) -> &[Boundary] {
        &self.boundaries
    }

    /// Starts the motion over from its first segment (goals keep any change), without
    /// allocating.
    pub fn restart(&mut self) {
        self.boundaries.clear();
        self.steps = 0;
        self.finished = false;
        self.has_measured = false;
        self.begin(0, Start::Predicted);
        if let Some(b) = &mut self.blending {
            b.active = false;
        }
    }

    /// The goal of `segment`.
    pub fn goal(&self, segment: usize) -> Option<&[f64]> {
        self.segments.get(segment).map(|s| &s.goal[..])
    }

    /// The roll-out duration of `segment` at the DMP's dt (seconds).
    pub fn duration(&self, segment: usize) -> Option<f64> {
        self.segments.get(segment).map(|s| s.duration)
    }

    /// Moves the goal of the current or a later segment. Under the pydmps formulation the
    /// forcing amplitude follows (`g - y0`, as pydmps' `step` does); robust weights are
    /// absolute and stay. On error nothing changes.
    pub fn set_goal(&mut self, segment: usize, goal: &[f64]) -> Result<()> {
        let count = self.count();
        if segment >= count {
            return Err(DmpError::SegmentIndex {
                index: segment,
                count,
            });
        }
        if segment < self.current {
            return Err(DmpError::SegmentPassed {
                index: segment,
                current: self.current,
            });
        }
        check_len("goal", goal, self.config.n_dofs)?;
        check_finite("goal", goal)?;
        if let Some(b) = &mut self.blending {
            b.set_goal(segment, goal);
        }
        self.segments[segment].goal.copy_from_slice(goal);
        if segment == self.current {
            let robust = self.config.formulation == Formulation::Robust;
            let l = &mut self.lanes;
            let groups = l.goal.len();
            for (g, v) in pack(goal, groups).enumerate() {
                l.goal[g] = v;
                l.scale[g] = if robust { f64x4::ONE } else { v - l.start[g] };
            }
        }
        Ok(())
    }

    /// Advances the motion by `dt` seconds of wall time and returns the commanded state.
    ///
    /// With `measured` (the robot's position, one value per DoF) the DMP advances by
    /// `dt / (1 + k |measured - y|²)` instead: it waits for a lagging robot. On error nothing
    /// changes.
    pub fn step(&mut self, dt: f64, measured: Option<&[f64]>) -> Result<State<'_>> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(DmpError::InvalidStep { dt });
        }
        let rate = match measured {
            None => 1.0,
            Some(m) => {
                let d = self.config.n_dofs;
                check_len("measured state", m, d)?;
                check_finite("measured state", m)?;
                // During a blend the command is the blend, which the robot follows.
                let blended = self.blending.as_ref().is_some_and(|b| b.active);
                let e2: f64 = m
                    .iter()
                    .enumerate()
                    .map(|(k, v)| {
                        let y = if blended {
                            self.out[0][k]
                        } else {
                            self.lanes.y[k / 4].as_array()[k % 4]
                        };
                        (v - y).powi(2)
                    })
                    .sum();
                1.0 / (1.0 + self.options.phase_stop_gain * e2)
            }
        };
        let dt_eff = dt * rate;
        self.has_measured = measured.is_some();
        if let Some(m) = measured {
            self.measured.copy_from_slice(m);
        }
        self.advance(dt_eff);
        let tau = self.segments[self.current].tau;
        let made_by = self.current;
        self.write_out(rate, tau);
        let over = self.segment_over(dt_eff);
        if let Some(b) = &mut self.blending {
            if b.active {
                b.step(dt_eff, rate, over, &mut self.out);
            }
        }
        if over {
            if self.current + 1 < self.count() {
                self.hand_over();
            } else {
                self.finished = true;
            }
        } else {
            self.start_blend(dt_eff);
        }
        Ok(State {
            y: &self.out[0],
            dy: &self.out[1],
            ddy: &self.out[2],
            segment: made_by,
        })
    }

    /// One semi-implicit Euler step of `dt_eff` DMP time, in pydmps' operation order.
    fn advance(&mut self, dt_eff: f64) {
        let c = &self.config;
        let seg = &self.segments[self.current];
        let tau = seg.tau;
        self.x += (-c.ax * self.x) * tau * dt_eff;
        if dt_eff.to_bits() != c.dt.to_bits() {
            self.on_table = false;
        }
        let groups = self.lanes.y.len();
        let sums: &[f64x4] = match &seg.table {
            Some(table) if self.on_table && self.segment_steps < seg.steps => {
                let k = self.segment_steps;
                &table[k * groups..(k + 1) * groups]
            }
            _ => {
                let phi = &mut self.phi;
                self.basis.activations_flushed(self.x, phi);
                let scale = self.x / vector_sum(phi);
                phi.iter_mut().for_each(|f| *f *= scale);
                // Off the table the order of additions is free: four chains per block.
                all_forcing_sums::<4>(phi, &seg.w, &mut self.acc);
                &self.acc
            }
        };
        let (ay, by) = (f64x4::splat(c.ay), f64x4::splat(c.by));
        let tau4 = f64x4::splat(tau);
        let inv_tau = f64x4::splat(1.0 / tau);
        let step_gain = f64x4::splat(tau * dt_eff);
        let dt4 = f64x4::splat(dt_eff);
        let l = &mut self.lanes;
        for (g, &sum) in sums.iter().enumerate() {
            let f = l.scale[g] * sum;
            let ddy = (ay * (by * (l.goal[g] - l.y[g]) - l.dy[g] * inv_tau) + f) * tau4;
            l.dy[g] += ddy * step_gain;
            l.y[g] += l.dy[g] * dt4;
            l.ddy[g] = ddy;
        }
        self.elapsed += dt_eff;
        self.segment_steps += 1;
        self.steps += 1;
    }

    /// Copies the state into the output slices, as wall-time derivatives.
    fn write_out(&mut self, rate: f64, tau: f64) {
        let d = self.config.n_dofs;
        let [y, dy, ddy] = &mut self.out;
        for k in 0..d {
            let (g, j) = (k / 4, k % 4);
            y[k] = self.lanes.y[g].as_array()[j];
            dy[k] = self.lanes.dy[g].as_array()[j] * rate;
            ddy[k] = self.lanes.ddy[g].as_array()[j] * tau * rate * rate;
        }
    }

    /// Whether the current segment hands over (or, the last one, finishes) after this step.
    fn segment_over(&self, dt_eff: f64) -> bool {
        let seg = &self.segments[self.current];
        // Half a step of slack: after k steps of the DMP's dt, `elapsed` is k·dt up to
        // rounding.
        let reached = |fraction: f64| self.elapsed + 0.5 * dt_eff >= fraction * seg.duration;
        let last = self.current + 1 == self.count();
        match self.options.joining {
            _ if self.finished => false,
            Joining::Smooth { .. } if last => reached(1.0),
            Joining::Smooth {
                switch_at: SwitchAt::Phase(share),
            } => reached(share),
            Joining::Smooth {
                switch_at: SwitchAt::Arrive { within, via },
            } => self.arrived(seg.arrival_distance(within, via)) || reached(1.0),
            Joining::Stop {
                converged: Some(tol),
                ..
            } => self.converged(&tol) || reached(MAX_CONVERGENCE_OVERRUN),
            Joining::Stop { .. } => reached(1.0),
        }
    }

    /// Whether the position (the measured one, if the last step had it) is within `within`
    /// of the current goal.
    fn arrived(&self, within: f64) -> bool {
        let l = &self.lanes;
        let d2: f64 = (0..self.config.n_dofs)
            .map(|k| {
                let (g, j) = (k / 4, k % 4);
                let y = if self.has_measured {
                    self.measured[k]
                } else {
                    l.y[g].as_array()[j]
                };
                (y - l.goal[g].as_array()[j]).powi(2)
            })
            .sum();
        d2 <= within * within
    }

    fn converged(&self, tol: &Convergence) -> bool {
        let d = self.config.n_dofs;
        let l = &self.lanes;
        (0..d).all(|k| {
            let (g, j) = (k / 4, k % 4);
            let y = if self.has_measured {
                self.measured[k]
            } else {
                l.y[g].as_array()[j]
            };
            let goal = l.goal[g].as_array()[j];
            (y - goal).abs() <= tol.position && l.dy[g].as_array()[j].abs() <= tol.velocity
        })
    }

    /// Starts the next segment from the current position (and velocity, when smooth); after a
    /// blend's overlap, goes on with the next segment's own run.
    fn hand_over(&mut self) {
        let next = self.current + 1;
        if let Some(mut b) = self.blending.take() {
            let adopted = b.active && b.adopt(self);
            self.blending = Some(b);
            if adopted {
                return;
            }
        }
        let keep_velocity = matches!(self.options.joining, Joining::Smooth { .. });
        let velocity_jump = if keep_velocity {
            0.0
        } else {
            self.out[1].iter().fold(0.0f64, |m, v| m.max(v.abs()))
        };
        self.boundaries.push(Boundary {
            segment: next,
            step: self.steps,
            position_jump: 0.0,
            velocity_jump,
        });
        self.begin(next, Start::Here { keep_velocity });
    }

    /// Resets the phase and the lanes for segment `index`.
    fn begin(&mut self, index: usize, start: Start) {
        let groups = self.lanes.y.len();
        let robust = self.config.formulation == Formulation::Robust;
        let seg = &self.segments[index];
        let l = &mut self.lanes;
        match start {
            Start::Predicted => {
                for (slot, v) in l.y.iter_mut().zip(pack(&seg.y0, groups)) {
                    *slot = v;
                }
                l.dy.fill(f64x4::ZERO);
            }
            Start::Here { keep_velocity } => {
                if !keep_velocity {
                    l.dy.fill(f64x4::ZERO);
                }
            }
        }
        l.ddy.fill(f64x4::ZERO);
        match start {
            // Smooth joining keeps the segment's forcing term as predicted (its amplitude
            // g - y0 from the predicted y0): only the initial state differs, and the
            // spring-damper carries it onto the predicted course.
            Start::Here {
                keep_velocity: true,
            } => {
                for (slot, v) in l.start.iter_mut().zip(pack(&seg.y0, groups)) {
                    *slot = v;
                }
            }
            // From rest, the amplitude follows the actual start (pydmps' spatial scaling, the
            // `PreviousEnd` roll-out).
            _ => l.start.copy_from_slice(&l.y),
        }
        for (g, goal) in pack(&seg.goal, groups).enumerate() {
            l.goal[g] = goal;
            // Padding lanes have no weights and rest at 0 whatever their amplitude.
            l.scale[g] = if robust {
                f64x4::ONE
            } else {
                goal - l.start[g]
            };
        }
        self.current = index;
        self.x = 1.0;
        self.elapsed = 0.0;
        self.segment_steps = 0;
        self.on_table = true;
    }
}

/// The first `count` DMPs of `segments` as the executor runs them: weights in blocks of four
/// DoFs and, where small enough, the forcing sums of every roll-out step.
fn build_segments(segments: &DmpBatch, count: usize, basis: &Basis) -> Result<Vec<Segment>> {
    let config = &segments.config;
    let (d, n) = (config.n_dofs, config.n_bfs);
    let groups = d.div_ceil(4);
    let (mut phases, mut features) = (Vec::new(), Vec::new());
    let mut built = Vec::with_capacity(count);
    for b in 0..count {
        let tau = segments.tau[b];
        let steps = config.steps_for_tau(tau)?;
        let w: Vec<f64x4> = (0..n)
            .flat_map(|i| {
                (0..groups).map(move |g| {
                    let wi = |j: usize| {
                        let k = 4 * g + j;
                        if k < d {
                            segments.w[(b * d + k) * n + i]
                        } else {
                            0.0
                        }
                    };
                    f64x4::from([wi(0), wi(1), wi(2), wi(3)])
                })
            })
            .collect();
        let table = (steps.saturating_mul(n) <= MAX_TABLE_ENTRIES).then(|| {
            fill_features(config, basis, tau, steps, &mut phases, &mut features);
            let mut sums = vec![f64x4::ZERO; steps * groups];
            for (row, phi) in sums.chunks_exact_mut(groups).zip(features.chunks_exact(n)) {
                all_forcing_sums::<2>(phi, &w, row);
            }
            sums
        });
        built.push(Segment {
            tau,
            steps,
            duration: steps as f64 * config.dt,
            y0: segments.y0[b * d..(b + 1) * d].to_vec(),
            goal: segments.goal[b * d..(b + 1) * d].to_vec(),
            w,
            table,
        });
    }
    Ok(built)
}

/// Checks an executor's request: the options, the count (1 to the segments'), the DMP
/// configuration and the via points' down DoF (one of the DoFs).
fn check_request(segments: &DmpBatch, count: usize, options: &ExecutorConfig) -> Result<()> {
    options.validate()?;
    let m = segments.len();
    if count == 0 || count > m {
        return Err(DmpError::SegmentCount { n: count, m });
    }
    segments.config.validate()?;
    let d = segments.config.n_dofs;
    match options.joining {
        Joining::Smooth {
            switch_at: SwitchAt::Arrive { via: Some(v), .. },
        } if v.down >= d => Err(DmpError::InvalidOption {
            name: "via points' down DoF",
            value: v.down as f64,
            expected: "a DoF of the segments",
        }),
        Joining::Stop {
            blend: Some(Blend { zone: Some(z), .. }),
            ..
        } if z.dof >= d => Err(DmpError::InvalidOption {
            name: "blend zone's DoF",
            value: z.dof as f64,
            expected: "a DoF of the segments",
        }),
        _ => Ok(()),
    }
}

/// Where a segment starts.
#[derive(Clone, Copy, Debug)]
enum Start {
    /// At its own predicted y0, from rest (the first segment).
    Predicted,
    /// Where the previous segment is, at rest or with its velocity.
    Here { keep_velocity: bool },
}

/// `Σ φ_i w_i` for every block of four DoFs (weights `[n][blocks]`) into `out`, two blocks per
/// pass over the basis so their chains interleave in registers. With `A = 2` the additions run
/// in the roll-out's order (even and odd basis functions apart, added at the end), so the sums
/// are its bits.
fn all_forcing_sums<const A: usize>(phi: &[f64], w: &[f64x4], out: &mut [f64x4]) {
    let groups = out.len();
    let mut g0 = 0;
    while g0 < groups {
        if groups - g0 >= 2 {
            out[g0..g0 + 2].copy_from_slice(&forcing_sums::<2, A>(phi, w, groups, g0));
            g0 += 2;
        } else {
            out[g0] = forcing_sums::<1, A>(phi, w, groups, g0)[0];
            g0 += 1;
        }
    }
}

/// `Σ φ_i w_i` for the `G` blocks from `g0`; basis function `i` goes to accumulator `i % A`,
/// and the accumulators are added in order at the end.
#[inline(always)]
fn forcing_sums<const G: usize, const A: usize>(
    phi: &[f64],
    w: &[f64x4],
    stride: usize,
    g0: usize,
) -> [f64x4; G] {
    let mut acc = [[f64x4::ZERO; G]; A];
    let mut chunks = phi.chunks_exact(A);
    for (c, p) in (&mut chunks).enumerate() {
        for (a, &pa) in p.iter().enumerate() {
            let pa = f64x4::splat(pa);
            let row = &w[(c * A + a) * stride + g0..][..G];
            for g in 0..G {
                acc[a][g] = pa.mul_add(row[g], acc[a][g]);
            }
        }
    }
    let base = phi.len() - chunks.remainder().len();
    for (a, &pa) in chunks.remainder().iter().enumerate() {
        let pa = f64x4::splat(pa);
        let row = &w[(base + a) * stride + g0..][..G];
        for g in 0..G {
            acc[a][g] = pa.mul_add(row[g], acc[a][g]);
        }
    }
    std::array::from_fn(|g| {
        let mut sum = acc[0][g];
        for a in acc.iter().skip(1) {
            sum += a[g];
        }
        sum
    })
}

/// A sum in four lanes (not in order: for the online basis, where rounding order is free).
fn vector_sum(values: &[f64]) -> f64 {
    let mut chunks = values.chunks_exact(4);
    let mut acc = f64x4::ZERO;
    for c in &mut chunks {
        acc += f64x4::from([c[0], c[1], c[2], c[3]]);
    }
    acc.reduce_add() + chunks.remainder().iter().sum::<f64>()
}

/// Values in blocks of four, the last block padded with zeros.
fn pack(values: &[f64], groups: usize) -> impl Iterator<Item = f64x4> + '_ {
    (0..groups).map(move |g| {
        let v = |j: usize| values.get(4 * g + j).copied().unwrap_or(0.0);
        f64x4::from([v(0), v(1), v(2), v(3)])
    })
}

/// A whole motion as an [`Executor`] ran it at a fixed step.
#[derive(Clone, Debug, PartialEq)]
pub struct Execution {
    /// Degrees of freedom: values per row.
    pub n_dofs: usize,
    /// The controller step (seconds).
    pub dt: f64,
    /// Commanded positions, `[steps][n_dofs]` row-major.
    pub y: Vec<f64>,
    /// Commanded velocities (units per second), same layout.
    pub dy: Vec<f64>,
    /// Commanded accelerations (units per second²), same layout.
    pub ddy: Vec<f64>,
    /// The segment of each step.
    pub segment: Vec<usize>,
    /// Every hand-over, in order.
    pub boundaries: Vec<Boundary>,
}

impl Execution {
    /// Number of steps.
    pub fn steps(&self) -> usize {
        self.segment.len()
    }

    /// Duration in seconds.
    pub fn duration(&self) -> f64 {
        self.steps() as f64 * self.dt
    }

    /// Row at which each segment starts, plus the row count (the layout of
    /// [`crate::Motions::segment_offsets`]).
    pub fn segment_offsets(&self) -> Vec<usize> {
        let mut offsets = vec![0];
        offsets.extend(self.boundaries.iter().map(|b| b.step));
        offsets.push(self.steps());
        offsets
    }

    /// The commanded positions, `(T, D)`.
    pub fn positions(&self) -> motion::Positions<'_> {
        motion::Positions::new(&self.y, self.n_dofs).unwrap_or_default()
    }

    /// The commanded positions as a [`motion::Motion`] whose segments are the executed ones.
    pub fn motion(&self) -> motion::Motion {
        motion::Motion::segmented(self.y.clone(), self.n_dofs, self.segment_offsets())
            .unwrap_or_default()
    }
}

/// Runs the first `count` DMPs of `segments` to the end at a fixed controller step `dt`, with
/// no measured state, and records every step.
///
/// ```
/// use dmp::{execute, DmpBatch, DmpConfig, ExecutorConfig};
/// let c = DmpConfig::new(1, 3, 25.0, 0.01).unwrap();
/// let segments =
///     DmpBatch::new(c, vec![0.0, 1.0], vec![1.0, 0.0], vec![0.0; 6], vec![1.0, 1.0]).unwrap();
/// let stop = execute(&segments, 2, &ExecutorConfig::stop(), 0.01).unwrap();
/// let smooth = execute(&segments, 2, &ExecutorConfig::smooth(0.75), 0.01).unwrap();
/// assert_eq!(stop.steps(), 200);
/// assert!(smooth.duration() < stop.duration());
/// assert!(stop.boundaries[0].velocity_jump > 0.0);
/// assert_eq!(smooth.boundaries[0].velocity_jump, 0.0);
/// ```
pub fn execute(
    segments: &DmpBatch,
    count: usize,
    options: &ExecutorConfig,
    dt: f64,
) -> Result<Execution> {
    if !(dt.is_finite() && dt > 0.0) {
        return Err(DmpError::InvalidStep { dt });
    }
    let mut executor = Executor::new(segments, count, *options)?;
    let d = executor.config.n_dofs;
    let overrun = match options.joining {
        Joining::Stop {
            converged: Some(_), ..
        } => MAX_CONVERGENCE_OVERRUN,
        _ => 1.0,
    };
    let total: f64 = executor.segments.iter().map(|s| s.duration).sum::<f64>() * overrun;
    // One step more per segment than the durations need, for the half-step slack.
    let estimate = total / dt + count as f64 + 1.0;
    let limit = MAX_EXECUTION_VALUES / d;
    if estimate.is_nan() || estimate > limit as f64 {
        return Err(DmpError::TooManySteps {
            steps: estimate,
            limit,
        });
    }
    let rows = estimate as usize;
    let mut out = Execution {
        n_dofs: d,
        dt,
        y: Vec::with_capacity(rows * d),
        dy: Vec::with_capacity(rows * d),
        ddy: Vec::with_capacity(rows * d),
        segment: Vec::with_capacity(rows),
        boundaries: Vec::new(),
    };
    while !executor.is_finished() && out.segment.len() < rows {
        let s = executor.step(dt, None)?;
        out.y.extend_from_slice(s.y);
        out.dy.extend_from_slice(s.dy);
        out.ddy.extend_from_slice(s.ddy);
        out.segment.push(s.segment);
    }
    out.boundaries = executor.boundaries.clone();
    Ok(out)
}
