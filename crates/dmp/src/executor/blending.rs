//! Blend zones of stop joining ([`super::Blend`]): during an overlap the next segment runs
//! beside the current one, from rest at the current one's end, and the command passes from
//! one to the other with a smoothstep weight.

use super::{Blend, Boundary, Executor, ExecutorConfig, Joining, Lanes, Start};

/// The overlap's state: a stop-joining executor of the same segments that runs the next
/// segment, and when it started.
#[derive(Clone, Debug)]
pub(super) struct Blending {
    blend: Blend,
    shadow: Executor,
    /// Whether an overlap is running.
    pub(super) active: bool,
    /// The next segment's first row, and the overlap's length in DMP time.
    from_step: usize,
    window: f64,
}

impl Lanes {
    /// Copies `other`'s state without allocating (the lanes have the same sizes).
    fn copy_from(&mut self, other: &Lanes) {
        self.y.copy_from_slice(&other.y);
        self.dy.copy_from_slice(&other.dy);
        self.ddy.copy_from_slice(&other.ddy);
        self.goal.copy_from_slice(&other.goal);
        self.scale.copy_from_slice(&other.scale);
        self.start.copy_from_slice(&other.start);
    }
}

impl Blending {
    /// The blend state of `executor` (made before its own blend state is set).
    pub(super) fn new(executor: &Executor, blend: Blend) -> Self {
        let mut shadow = executor.clone();
        shadow.options = ExecutorConfig {
            joining: Joining::Stop {
                converged: None,
                blend: None,
            },
            ..executor.options
        };
        Blending {
            blend,
            shadow,
            active: false,
            from_step: 0,
            window: 0.0,
        }
    }

    /// Keeps the shadow's goals with the executor's (the caller has checked `goal`).
    pub(super) fn set_goal(&mut self, segment: usize, goal: &[f64]) {
        if segment >= self.shadow.current {
            // Cannot fail: the executor checked the segment and the values.
            let _ = self.shadow.set_goal(segment, goal);
        } else {
            self.shadow.segments[segment].goal.copy_from_slice(goal);
        }
    }

    /// Starts an overlap if `ex`'s boundary is in the zone and its segment's remaining
    /// roll-out is within the overlap: the shadow runs the segment on to its end (at the
    /// DMP's dt, without a robot), then starts the next one there, at rest.
    fn try_start(&mut self, ex: &Executor, dt_eff: f64) {
        let next = ex.current + 1;
        if next >= ex.count() {
            return;
        }
        let (a, b) = (&ex.segments[ex.current], &ex.segments[next]);
        if let Some(z) = self.blend.zone {
            if a.goal[z.dof] < z.above {
                return;
            }
        }
        let remaining = a.duration - ex.elapsed;
        if remaining - 0.5 * dt_eff > self.blend.overlap * a.duration.min(b.duration) {
            return;
        }
        let s = &mut self.shadow;
        s.take_track(ex);
        s.finished = false;
        s.has_measured = false;
        let dt = ex.config.dt;
        for _ in 0..a.steps + 2 {
            s.advance(dt);
            if s.segment_over(dt) {
                break;
            }
        }
        s.begin(
            next,
            Start::Here {
                keep_velocity: false,
            },
        );
        self.window = remaining;
        self.from_step = ex.steps;
        self.active = true;
    }

    /// Advances the next segment with the current one and blends the command in `out` (the
    /// current segment's state, in wall time) towards it: weight `w = 3u² - 2u³` of the
    /// overlap's elapsed share `u`, the velocity and acceleration its derivatives. On the
    /// current segment's `last` step the command is the next segment's state (`u = 1`: its
    /// end may come half a step before the overlap's when phase stopping makes steps uneven).
    pub(super) fn step(&mut self, dt_eff: f64, rate: f64, last: bool, out: &mut [Vec<f64>; 3]) {
        let s = &mut self.shadow;
        s.advance(dt_eff);
        let tau = s.segments[s.current].tau;
        s.write_out(rate, tau);
        let u = if last {
            1.0
        } else {
            (s.elapsed / self.window).clamp(0.0, 1.0)
        };
        let w = u * u * (3.0 - 2.0 * u);
        let speed = rate / self.window;
        let (w1, w2) = if u < 1.0 {
            (
                6.0 * u * (1.0 - u) * speed,
                (6.0 - 12.0 * u) * speed * speed,
            )
        } else {
            (0.0, 0.0)
        };
        let [y, dy, ddy] = out;
        let [yb, dyb, ddyb] = &s.out;
        for k in 0..y.len() {
            let (gap, vgap) = (yb[k] - y[k], dyb[k] - dy[k]);
            ddy[k] += w * (ddyb[k] - ddy[k]) + 2.0 * w1 * vgap + w2 * gap;
            dy[k] += w * vgap + w1 * gap;
            y[k] += w * gap;
        }
    }

    /// At the end of the current segment's roll-out, `ex` goes on with the next segment's own
    /// run; records the boundary (its jumps: what the last blended command missed of the
    /// next segment's state). False when no overlap of the next segment is running.
    pub(super) fn adopt(&mut self, ex: &mut Executor) -> bool {
        let s = &self.shadow;
        let next = ex.current + 1;
        if s.current != next {
            return false;
        }
        let jump = |a: &[f64], b: &[f64]| {
            a.iter()
                .zip(b)
                .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        };
        ex.boundaries.push(Boundary {
            segment: next,
            step: self.from_step,
            position_jump: jump(&ex.out[0], &s.out[0]),
            velocity_jump: jump(&ex.out[1], &s.out[1]),
        });
        ex.take_track(s);
        self.active = false;
        true
    }
}

impl Executor {
    /// Takes `other`'s segment and its integration state (lanes, phase, time, steps).
    fn take_track(&mut self, other: &Executor) {
        self.lanes.copy_from(&other.lanes);
        self.x = other.x;
        self.elapsed = other.elapsed;
        self.segment_steps = other.segment_steps;
        self.on_table = other.on_table;
        self.current = other.current;
    }

    /// Starts a blend's overlap when it is due (blend zones only).
    pub(super) fn start_blend(&mut self, dt_eff: f64) {
        if let Some(mut b) = self.blending.take() {
            if !b.active {
                b.try_start(self, dt_eff);
            }
            self.blending = Some(b);
        }
    }
}
