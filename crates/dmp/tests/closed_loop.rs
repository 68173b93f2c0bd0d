//! Closed loop: a simulated robot with a first-order lag follows the executor through a
//! cutting motion, and is held still for 0.3 s in the middle of a cut.

use dmp::{fit, Convergence, DmpBatch, DmpConfig, Executor, ExecutorConfig, Joining, SwitchAt};

/// The cuts' x, the traverse height and the object's top (world units of the cutting task).
const CUTS: [f64; 3] = [0.4, 0.6, 0.8];
const TRAVERSE: f64 = 0.6;
const TOP: f64 = 0.45;
/// How close to y = 0 a cut must reach, and how close to its x (the cutting judge's defaults).
const DEPTH: f64 = 0.01;
const POSITION: f64 = 0.1;

/// The cutting task's DSDNet DMPs (2 DoF, 20 basis functions, ay 7, dt 0.015) fitted to an
/// up-over stroke and a down stroke per cut, as the dataset labels are.
fn cutting_motion() -> DmpBatch {
    let c = DmpConfig::new(2, 20, 7.0, 0.015).unwrap();
    let mut x = 0.2;
    let mut dmps = Vec::new();
    for &next in &CUTS {
        let up = [x, 0.0, x, TRAVERSE, next, TRAVERSE];
        let down = [next, TRAVERSE, next, 0.0];
        dmps.push(fit(&c, &up).unwrap());
        dmps.push(fit(&c, &down).unwrap());
        x = next;
    }
    DmpBatch::from_dmps(&c, &dmps).unwrap()
}

/// Which cuts a path achieves: the cutting judge's rule (lifted above the object, then
/// entering the bottom line near the cut).
fn cuts_done(path: &[[f64; 2]]) -> Vec<bool> {
    let mut done = vec![false; CUTS.len()];
    let (mut lifted, mut at_depth) = (false, false);
    for &[x, y] in path {
        if y <= DEPTH {
            if !at_depth && lifted {
                for (j, &cx) in CUTS.iter().enumerate() {
                    if (x - cx).abs() <= POSITION {
                        done[j] = true;
                    }
                }
                lifted = false;
            }
            at_depth = true;
        } else {
            at_depth = false;
            if y > TOP {
                lifted = true;
            }
        }
    }
    done
}

struct Outcome {
    path: Vec<[f64; 2]>,
    /// The executor's progress in the held segment when the hold starts, 0.1 s before it ends
    /// and when it ends.
    hold_progress: [f64; 3],
    /// Wall time of the whole motion.
    duration: f64,
    finished: bool,
}

/// Runs the loop at 1 kHz; the robot is held for 0.3 s once the second down stroke is 40 %
/// through.
fn run(options: ExecutorConfig) -> Outcome {
    let segments = cutting_motion();
    let mut executor = Executor::new(&segments, segments.len(), options).unwrap();
    let (dt, lag) = (0.001, 0.05);
    let mut robot = [segments.y0[0], segments.y0[1]];
    let mut path = Vec::new();
    let mut hold_end: Option<f64> = None;
    let mut hold_progress = [0.0; 3];
    let mut t = 0.0;
    while !executor.is_finished() && t < 60.0 {
        let state = executor.step(dt, Some(&robot)).unwrap();
        let command = [state.y[0], state.y[1]];
        t += dt;
        let held = match hold_end {
            None if executor.segment() == 3 && executor.progress() >= 0.4 => {
                hold_end = Some(t + 0.3);
                hold_progress[0] = executor.progress();
                true
            }
            Some(end) if t < end => {
                if t < end - 0.1 {
                    hold_progress[1] = executor.progress();
                }
                true
            }
            Some(end) if t - dt < end => {
                hold_progress[2] = executor.progress();
                false
            }
            _ => false,
        };
        if !held {
            for k in 0..2 {
                robot[k] += (command[k] - robot[k]) * dt / lag;
            }
        }
        path.push(robot);
    }
    Outcome {
        path,
        hold_progress,
        duration: t,
        finished: executor.is_finished(),
    }
}

#[test]
fn the_phase_stops_while_the_robot_is_held_and_every_cut_succeeds() {
    let segments = cutting_motion();
    let nominal_rate =
        1.0 / segments.config.steps_for_tau(1.0).unwrap() as f64 / segments.config.dt;
    // The next stroke starts once the robot is within 4 mm of the stroke's goal: a robot that
    // lags 50 ms would otherwise turn back before the bottom of the cut.
    let arrived = Joining::Stop {
        converged: Some(Convergence {
            position: 0.004,
            velocity: 0.05,
        }),
        blend: None,
    };
    for (joining, cuts) in [
        (arrived, true),
        (
            Joining::Stop {
                converged: None,
                blend: None,
            },
            false,
        ),
        (
            Joining::Smooth {
                switch_at: SwitchAt::Phase(0.9),
            },
            false,
        ),
    ] {
        let stopping = run(ExecutorConfig {
            joining,
            phase_stop_gain: 2000.0,
        });
        let [start, late, end] = stopping.hold_progress;
        assert!(stopping.finished, "{joining:?}");
        // Over the last 0.1 s of the hold the phase runs at under 15 % of its free rate, and
        // the whole 0.3 s hold advances it by under a tenth of the segment.
        assert!(
            (end - late) / 0.1 < 0.15 * nominal_rate,
            "{joining:?}: {late} -> {end}"
        );
        assert!(end - start < 0.1, "{joining:?}: {start} -> {end}");
        if cuts {
            assert_eq!(cuts_done(&stopping.path), vec![true; 3], "{joining:?}");
        }

        // Without phase stopping the command runs on while the robot is held.
        let open = run(ExecutorConfig {
            joining,
            phase_stop_gain: 0.0,
        });
        let [start, _, end] = open.hold_progress;
        assert!(end - start > 0.25, "{joining:?}: {start} -> {end}");
        assert!(open.duration < stopping.duration);
    }
}
