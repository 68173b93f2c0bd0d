//! The online executor: agreement with the offline roll-out, joining, phase stopping, goal
//! changes and bad input.

use dmp::{
    execute, rollout_motions, Blend, BlendZone, Convergence, DmpBatch, DmpConfig, DmpError,
    Executor, ExecutorConfig, Formulation, Integrator, Joining, SegmentStart, SwitchAt, ViaPoints,
};

/// Deterministic values in [0, 1).
fn value(i: usize) -> f64 {
    ((i * 7919 + 17) % 1000) as f64 / 1000.0
}

/// `m` segments of `d` DoF and `n` basis functions with varied τ, starts, goals and weights.
fn batch(d: usize, n: usize, m: usize, formulation: Formulation) -> DmpBatch {
    let c = DmpConfig::new(d, n, 7.0, 0.015)
        .unwrap()
        .with_formulation(formulation);
    let y0 = (0..m * d).map(|i| value(i) - 0.5).collect();
    let goal = (0..m * d).map(|i| 2.0 * value(i + 101) - 1.0).collect();
    let w = (0..m * d * n).map(|i| 60.0 * value(i + 7) - 30.0).collect();
    let tau = (0..m).map(|i| 0.8 + 0.5 * value(i + 3)).collect();
    DmpBatch::new(c, y0, goal, w, tau).unwrap()
}

#[test]
fn stop_joining_at_the_dmp_dt_is_the_previous_end_rollout_bit_for_bit() {
    for (d, n, m, count, formulation) in [
        (2, 20, 15, 6, Formulation::Pydmps),
        (4, 2, 24, 24, Formulation::Pydmps),
        (3, 50, 5, 5, Formulation::Pydmps),
        (7, 7, 4, 3, Formulation::Robust),
        (1, 1, 3, 2, Formulation::Pydmps),
    ] {
        let b = batch(d, n, m, formulation);
        let mut integrator = Integrator::new(&b.config).unwrap();
        let offline =
            rollout_motions(&mut integrator, &b, m, &[count], SegmentStart::PreviousEnd).unwrap();
        let online = execute(&b, count, &ExecutorConfig::stop(), b.config.dt).unwrap();
        assert_eq!(online.y, offline.positions.y, "{d} DoF, {n} bfs");
        assert_eq!(online.segment_offsets(), offline.segment_offsets[0]);
        assert!(online.boundaries.iter().all(|b| b.position_jump == 0.0));
    }
}

#[test]
fn a_measured_state_on_the_command_changes_nothing() {
    let b = batch(3, 10, 4, Formulation::Pydmps);
    let free = execute(&b, 4, &ExecutorConfig::stop(), b.config.dt).unwrap();
    let mut ex = Executor::new(&b, 4, ExecutorConfig::stop()).unwrap();
    let mut measured = b.y0[..3].to_vec();
    let mut y = Vec::new();
    while !ex.is_finished() {
        let s = ex.step(b.config.dt, Some(&measured)).unwrap();
        measured.copy_from_slice(s.y);
        y.extend_from_slice(s.y);
    }
    assert_eq!(y, free.y);
}

#[test]
fn smooth_joining_keeps_position_and_velocity_and_shortens_the_motion() {
    let b = batch(2, 20, 15, Formulation::Pydmps);
    let dt = b.config.dt;
    let stop = execute(&b, 8, &ExecutorConfig::stop(), dt).unwrap();
    let smooth = execute(&b, 8, &ExecutorConfig::smooth(0.75), dt).unwrap();
    assert_eq!(smooth.boundaries.len(), 7);
    for bd in &smooth.boundaries {
        assert_eq!((bd.position_jump, bd.velocity_jump), (0.0, 0.0));
    }
    assert!(stop.boundaries.iter().any(|b| b.velocity_jump > 0.1));
    // Seven of eight segments lose a quarter of their steps.
    let ratio = smooth.duration() / stop.duration();
    assert!((0.76..0.84).contains(&ratio), "{ratio}");
    // Across a boundary the finite-difference velocity changes by no more than one step's
    // worth of acceleration.
    let d = 2;
    for bd in &smooth.boundaries {
        let k = bd.step;
        for j in 0..d {
            let v_before = (smooth.y[(k - 1) * d + j] - smooth.y[(k - 2) * d + j]) / dt;
            let v_after = (smooth.y[k * d + j] - smooth.y[(k - 1) * d + j]) / dt;
            let a = smooth.ddy[k * d + j].abs() + smooth.ddy[(k - 1) * d + j].abs();
            assert!((v_after - v_before).abs() <= a * dt * 1.01 + 1e-12);
        }
    }
    // switch_at = 1 is stop joining that keeps the velocity: the same length.
    let one = execute(&b, 8, &ExecutorConfig::smooth(1.0), dt).unwrap();
    assert_eq!(one.steps(), stop.steps());
}

#[test]
fn any_controller_rate_follows_the_same_motion() {
    let b = batch(2, 20, 15, Formulation::Pydmps);
    let nominal = execute(&b, 4, &ExecutorConfig::stop(), b.config.dt).unwrap();
    let fine = execute(&b, 4, &ExecutorConfig::stop(), b.config.dt / 15.0).unwrap();
    assert!((fine.duration() - nominal.duration()).abs() < 2.0 * b.config.dt);
    // Semi-implicit Euler at dt = 0.015 against 0.001: the same motion to a few percent.
    let span = nominal.y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let end = |e: &dmp::Execution| e.y[e.y.len() - 2..].to_vec();
    for (a, f) in end(&nominal).iter().zip(end(&fine)) {
        assert!((a - f).abs() < 0.05 * span, "{a} {f}");
    }
    assert_eq!(fine.boundaries.len(), 3);
}

#[test]
fn a_lagging_robot_stops_the_phase() {
    let b = batch(2, 20, 3, Formulation::Pydmps);
    let options = ExecutorConfig {
        phase_stop_gain: 1e4,
        ..ExecutorConfig::stop()
    };
    let mut free = Executor::new(&b, 3, options).unwrap();
    let mut held = free.clone();
    for _ in 0..20 {
        free.step(0.01, None).unwrap();
        // The robot never leaves the start.
        held.step(0.01, Some(&b.y0[..2])).unwrap();
    }
    assert!(free.progress() > 0.2);
    assert!(
        held.progress() < 0.5 * free.progress(),
        "{}",
        held.progress()
    );
}

#[test]
fn goals_change_while_running() {
    let b = batch(2, 20, 3, Formulation::Pydmps);
    let dt = b.config.dt;
    let mut ex = Executor::new(&b, 3, ExecutorConfig::stop()).unwrap();
    for _ in 0..10 {
        ex.step(dt, None).unwrap();
    }
    assert_eq!(
        ex.set_goal(3, &[0.0, 0.0]),
        Err(DmpError::SegmentIndex { index: 3, count: 3 })
    );
    assert!(ex.set_goal(0, &[0.0]).is_err());
    assert!(ex.set_goal(0, &[f64::NAN, 0.0]).is_err());
    ex.set_goal(0, &[5.0, -5.0]).unwrap();
    ex.set_goal(2, &[3.0, 3.0]).unwrap();
    assert_eq!(ex.goal(2), Some(&[3.0, 3.0][..]));
    while ex.segment() == 0 {
        ex.step(dt, None).unwrap();
    }
    assert_eq!(
        ex.set_goal(0, &[0.0, 0.0]),
        Err(DmpError::SegmentPassed {
            index: 0,
            current: 1
        })
    );
    // Run the last segment out until it converges: it ends on the new goal.
    let mut last = [0.0; 2];
    for _ in 0..2000 {
        last.copy_from_slice(ex.step(dt, None).unwrap().y);
    }
    assert!(
        (last[0] - 3.0).abs() < 1e-3 && (last[1] - 3.0).abs() < 1e-3,
        "{last:?}"
    );
}

#[test]
fn stop_on_convergence_waits_for_the_goal() {
    let mut b = batch(2, 20, 3, Formulation::Pydmps);
    b.w.iter_mut().for_each(|w| *w *= 0.1);
    let tol = Convergence {
        position: 2e-2,
        velocity: 5e-2,
    };
    let options = ExecutorConfig {
        joining: Joining::Stop {
            converged: Some(tol),
            blend: None,
        },
        ..ExecutorConfig::stop()
    };
    let steps = execute(&b, 3, &ExecutorConfig::stop(), b.config.dt).unwrap();
    let conv = execute(&b, 3, &options, b.config.dt).unwrap();
    assert!(conv.steps() > steps.steps());
    for bd in &conv.boundaries {
        assert!(bd.velocity_jump <= tol.velocity, "{bd:?}");
        let k = bd.step - 1;
        let prev = bd.segment - 1;
        for j in 0..2 {
            let g = b.goal[prev * 2 + j];
            assert!(
                (conv.y[k * 2 + j] - g).abs() <= tol.position,
                "{bd:?} {} {g}",
                conv.y[k * 2 + j]
            );
        }
    }
    // A tolerance never met hands over after MAX_CONVERGENCE_OVERRUN roll-outs.
    let never = ExecutorConfig {
        joining: Joining::Stop {
            converged: Some(Convergence {
                position: 0.0,
                velocity: 0.0,
            }),
            blend: None,
        },
        ..ExecutorConfig::stop()
    };
    let capped = execute(&b, 3, &never, b.config.dt).unwrap();
    let first = b.config.steps_for_tau(b.tau[0]).unwrap() as f64;
    let expect = (first * dmp::MAX_CONVERGENCE_OVERRUN).round() as usize;
    assert!(
        capped.boundaries[0].step.abs_diff(expect) <= 1,
        "{:?}",
        capped.boundaries
    );
}

#[test]
fn bad_input_is_a_typed_error_and_changes_nothing() {
    let b = batch(2, 5, 3, Formulation::Pydmps);
    assert_eq!(
        Executor::new(&b, 0, ExecutorConfig::stop()).err(),
        Some(DmpError::SegmentCount { n: 0, m: 3 })
    );
    assert_eq!(
        Executor::new(&b, 4, ExecutorConfig::stop()).err(),
        Some(DmpError::SegmentCount { n: 4, m: 3 })
    );
    for s in [0.0, -0.5, 1.5, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            Executor::new(&b, 3, ExecutorConfig::smooth(s)).err(),
            Some(DmpError::InvalidSwitchPoint { .. })
        ));
    }
    for k in [-1.0, f64::NAN] {
        let options = ExecutorConfig {
            phase_stop_gain: k,
            ..ExecutorConfig::stop()
        };
        assert!(matches!(
            Executor::new(&b, 3, options).err(),
            Some(DmpError::InvalidOption { .. })
        ));
    }
    assert!(execute(&b, 3, &ExecutorConfig::stop(), 1e-12).is_err());
    let mut ex = Executor::new(&b, 3, ExecutorConfig::smooth(0.5)).unwrap();
    ex.step(0.01, None).unwrap();
    let before = ex.clone();
    for dt in [0.0, -0.01, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            ex.step(dt, None).err(),
            Some(DmpError::InvalidStep { .. })
        ));
    }
    assert!(matches!(
        ex.step(0.01, Some(&[0.0])).err(),
        Some(DmpError::ShapeMismatch { .. })
    ));
    assert!(matches!(
        ex.step(0.01, Some(&[0.0, f64::INFINITY])).err(),
        Some(DmpError::NonFinite { .. })
    ));
    assert!(ex.set_goal(1, &[1.0, f64::NAN]).is_err());
    // Nothing changed: the next steps are those of the untouched copy.
    let mut untouched = before;
    for _ in 0..100 {
        let a = ex.step(0.01, None).unwrap().y.to_vec();
        let b = untouched.step(0.01, None).unwrap().y.to_vec();
        assert_eq!(a, b);
    }
}

/// Two segments of 1 DoF with no forcing: 0 -> 1, then 1 -> 0. A bare spring-damper
/// approaches its goal exponentially, so it comes within 0.05 long before its roll-out ends.
fn out_and_back() -> DmpBatch {
    let c = DmpConfig::new(1, 3, 25.0, 0.01).unwrap();
    DmpBatch::new(
        c,
        vec![0.0, 1.0],
        vec![1.0, 0.0],
        vec![0.0; 6],
        vec![1.0, 1.0],
    )
    .unwrap()
}

#[test]
fn a_segment_that_arrives_early_hands_over_there_with_its_velocity() {
    let b = out_and_back();
    let within = 0.05;
    let run = execute(&b, 2, &ExecutorConfig::arrive(within), b.config.dt).unwrap();
    let stop = execute(&b, 2, &ExecutorConfig::stop(), b.config.dt).unwrap();
    assert_eq!(run.boundaries.len(), 1);
    let k = run.boundaries[0].step;
    // The hand-over is the first step within the distance, well before the roll-out's 100.
    assert!(k < 60, "handed over at step {k}");
    assert!((run.y[k - 1] - 1.0).abs() <= within);
    assert!((run.y[k - 2] - 1.0).abs() > within);
    // Continuous in position and velocity; the motion is shorter than stop joining's.
    assert_eq!(run.boundaries[0].velocity_jump, 0.0);
    assert!((run.y[k] - run.y[k - 1]).abs() < 0.05);
    assert!(
        run.dy[k - 1] > 0.0,
        "still moving towards the goal at the hand-over"
    );
    assert!(run.steps() < stop.steps());
}

#[test]
fn a_segment_that_never_arrives_ends_at_the_end_of_its_rollout() {
    let b = out_and_back();
    // 1e-9 is never reached in 100 steps of a spring-damper from 1 away.
    let run = execute(&b, 2, &ExecutorConfig::arrive(1e-9), b.config.dt).unwrap();
    let phase = execute(&b, 2, &ExecutorConfig::smooth(1.0), b.config.dt).unwrap();
    assert_eq!(run.boundaries[0].step, 100);
    assert_eq!(run.y, phase.y);
}

#[test]
fn arrival_compares_the_measured_position_when_there_is_one() {
    let b = out_and_back();
    let mut ex = Executor::new(&b, 2, ExecutorConfig::arrive(0.05)).unwrap();
    // A robot stuck at the start never arrives: the hand-over waits for the roll-out's end
    // (phase stopping is off so the DMP time runs on).
    let mut options = ExecutorConfig::arrive(0.05);
    options.phase_stop_gain = 0.0;
    let mut stuck = Executor::new(&b, 2, options).unwrap();
    let mut steps = 0;
    while stuck.segment() == 0 {
        stuck.step(b.config.dt, Some(&[0.0])).unwrap();
        steps += 1;
    }
    assert_eq!(steps, 100);
    // A robot already at the goal arrives at once.
    ex.step(b.config.dt, Some(&[1.0])).unwrap();
    assert_eq!(ex.segment(), 1);
}

#[test]
fn arrival_distances_are_checked() {
    let b = out_and_back();
    for within in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let err = Executor::new(&b, 2, ExecutorConfig::arrive(within)).unwrap_err();
        assert!(
            matches!(err, DmpError::InvalidOption { .. }),
            "{within}: {err}"
        );
    }
    let json = serde_json::to_string(&ExecutorConfig::arrive(0.01).joining).unwrap();
    assert_eq!(
        json,
        r#"{"kind":"smooth","switch_at":{"arrive_within":0.01}}"#
    );
    let old: Joining = serde_json::from_str(r#"{"kind":"smooth","switch_at":0.7}"#).unwrap();
    assert_eq!(
        old,
        Joining::Smooth {
            switch_at: SwitchAt::Phase(0.7)
        }
    );
}

/// Down (1, 1) -> (1, 0), up and over -> (2, 1), down -> (2, 0): two strokes and the
/// corner between them, 2 DoF (x, height), no forcing.
fn two_strokes() -> DmpBatch {
    let c = DmpConfig::new(2, 3, 25.0, 0.01).unwrap();
    DmpBatch::new(
        c,
        vec![1.0, 1.0, 1.0, 0.0, 2.0, 1.0],
        vec![1.0, 0.0, 2.0, 1.0, 2.0, 0.0],
        vec![0.0; 18],
        vec![1.0; 3],
    )
    .unwrap()
}

fn via(within: f64) -> ExecutorConfig {
    ExecutorConfig::smooth_at(SwitchAt::Arrive {
        within: 1e-9,
        via: Some(ViaPoints { down: 1, within }),
    })
}

#[test]
fn via_points_round_the_corner_and_strokes_still_arrive() {
    let b = two_strokes();
    let strict = execute(&b, 3, &ExecutorConfig::arrive(1e-9), b.config.dt).unwrap();
    let run = execute(&b, 3, &via(0.1), b.config.dt).unwrap();
    // The strokes never arrive within 1e-9: they hand over at the end of their roll-outs,
    // step 100, as without via points; the up-and-over one once within 0.1 of (2, 1).
    let (first, corner) = (run.boundaries[0].step, run.boundaries[1].step);
    assert_eq!(first, 100);
    assert_eq!(strict.boundaries[1].step, 200);
    assert!(corner < 170, "the corner handed over at step {corner}");
    let at = |e: &dmp::Execution, k: usize| [e.y[2 * k], e.y[2 * k + 1]];
    let [x, y] = at(&run, corner - 1);
    assert!(((x - 2.0).powi(2) + (y - 1.0).powi(2)).sqrt() <= 0.1);
    // Both strokes reach their bottom as closely as without via points; velocity is kept.
    let bottom = |e: &dmp::Execution, k: usize| at(e, k)[1];
    assert!((bottom(&run, first - 1) - bottom(&strict, first - 1)).abs() < 1e-12);
    let last = run.steps() - 1;
    assert!(bottom(&run, last) < 1e-3, "{}", bottom(&run, last));
    assert!(run.boundaries.iter().all(|b| b.velocity_jump == 0.0));
    assert!(run.steps() < strict.steps());
}

#[test]
fn via_points_are_checked_and_read_from_files() {
    let b = two_strokes();
    for within in [0.0, -1.0, f64::NAN] {
        let err = Executor::new(&b, 3, via(within)).unwrap_err();
        assert!(matches!(err, DmpError::InvalidOption { .. }), "{err}");
    }
    let mut off = via(0.1);
    off.joining = Joining::Smooth {
        switch_at: SwitchAt::Arrive {
            within: 0.01,
            via: Some(ViaPoints {
                down: 2,
                within: 0.1,
            }),
        },
    };
    let err = Executor::new(&b, 3, off).unwrap_err();
    assert!(err.to_string().contains("down DoF"), "{err}");
    let json = serde_json::to_string(&via(0.1).joining).unwrap();
    assert_eq!(
        json,
        r#"{"kind":"smooth","switch_at":{"arrive_within":1e-9,"via":{"down":1,"via_within":0.1}}}"#
    );
    let back: Joining = serde_json::from_str(&json).unwrap();
    assert_eq!(back, via(0.1).joining);
}

/// Stop joining with blend zones above the height 0.5 (DoF 1) of `overlap`.
fn blend(overlap: f64) -> ExecutorConfig {
    ExecutorConfig::blend(Blend {
        overlap,
        zone: Some(BlendZone { dof: 1, above: 0.5 }),
    })
}

#[test]
fn blend_zones_round_the_corners_above_and_keep_the_stops_below() {
    // Down to (1, 0), up and over to (2, 1), down to (2, 0): the boundary at the top blends,
    // the one at the bottom of the first stroke stays a stop.
    let b = two_strokes();
    let dt = b.config.dt;
    let stop = execute(&b, 3, &ExecutorConfig::stop(), dt).unwrap();
    let run = execute(&b, 3, &blend(0.3), dt).unwrap();
    assert_eq!(run.boundaries.len(), 2);
    let (bottom, top) = (run.boundaries[0], run.boundaries[1]);
    // The stop: where and with the jump stop joining has.
    assert_eq!(bottom.step, stop.boundaries[0].step);
    assert_eq!(bottom.velocity_jump, stop.boundaries[0].velocity_jump);
    // The blend: the last stroke starts 30 steps early, position and velocity continuous.
    assert_eq!(top.step, stop.boundaries[1].step - 30, "{top:?}");
    assert!(
        top.position_jump < 1e-9 && top.velocity_jump < 1e-6,
        "{top:?}"
    );
    assert_eq!(run.steps(), stop.steps() - 30);
    // No step of the blend changes the velocity more than stop joining's segments do within
    // themselves (the stop at the bottom aside).
    let largest_change = |e: &dmp::Execution, skip: &[usize]| {
        (1..e.steps())
            .filter(|k| !skip.contains(k))
            .flat_map(|k| (0..2).map(move |j| (e.dy[2 * k + j] - e.dy[2 * (k - 1) + j]).abs()))
            .fold(0.0f64, f64::max)
    };
    let within = largest_change(&stop, &[stop.boundaries[0].step, stop.boundaries[1].step]);
    let blended = largest_change(&run, &[bottom.step]);
    assert!(blended <= 1.05 * within, "{blended} against {within}");
    // After the overlap the last stroke is stop joining's, row for row, bit for bit.
    let tail = 2 * (stop.steps() - stop.boundaries[1].step - 30);
    assert_eq!(run.y[run.y.len() - tail..], stop.y[stop.y.len() - tail..]);
    // Below the zone nothing blends: blend zones above 2 are stop joining.
    let mut high = blend(0.3);
    if let Joining::Stop {
        blend: Some(ref mut bl),
        ..
    } = high.joining
    {
        bl.zone = Some(BlendZone { dof: 1, above: 2.0 });
    }
    assert_eq!(execute(&b, 3, &high, dt).unwrap().y, stop.y);
}

#[test]
fn blending_under_a_lagging_robot_and_a_moved_goal() {
    let b = two_strokes();
    let mut ex = Executor::new(&b, 3, blend(0.5)).unwrap();
    let mut robot = vec![1.0, 1.0];
    let mut moved = false;
    let mut steps = 0;
    while !ex.is_finished() && steps < 10_000 {
        if !moved && ex.segment() == 1 && ex.progress() > 0.8 {
            // The overlap has started: the last stroke's goal moves, and the shadow follows.
            ex.set_goal(2, &[2.5, 0.0]).unwrap();
            moved = true;
        }
        let s = ex.step(0.005, Some(&robot)).unwrap();
        assert!(s.y.iter().chain(s.dy).all(|v| v.is_finite()));
        for (r, y) in robot.iter_mut().zip(s.y) {
            *r += 0.3 * (y - *r);
        }
        steps += 1;
    }
    assert!(moved && ex.is_finished());
    assert!(
        ex.boundaries()[1].position_jump < 1e-3,
        "{:?}",
        ex.boundaries()
    );
    assert!(
        (robot[0] - 2.5).abs() < 0.05 && robot[1].abs() < 0.05,
        "{robot:?}"
    );
    // restart: the same motion again.
    ex.restart();
    assert_eq!(ex.segment(), 0);
}

#[test]
fn blend_zones_are_checked_and_read_from_files() {
    let b = two_strokes();
    for overlap in [0.0, 1.0, -0.5, f64::NAN] {
        let err = Executor::new(&b, 3, blend(overlap)).unwrap_err();
        assert!(err.to_string().contains("blend overlap"), "{err}");
    }
    let mut bad = blend(0.5);
    bad.joining = Joining::Stop {
        converged: None,
        blend: Some(Blend {
            overlap: 0.5,
            zone: Some(BlendZone { dof: 2, above: 0.5 }),
        }),
    };
    let err = Executor::new(&b, 3, bad).unwrap_err();
    assert!(err.to_string().contains("blend zone's DoF"), "{err}");
    bad.joining = Joining::Stop {
        converged: Some(Convergence {
            position: 0.01,
            velocity: 0.1,
        }),
        blend: Some(Blend {
            overlap: 0.5,
            zone: None,
        }),
    };
    assert!(matches!(
        Executor::new(&b, 3, bad).unwrap_err(),
        DmpError::BlendWithConvergence
    ));
    let json = serde_json::to_string(&blend(0.5).joining).unwrap();
    assert_eq!(
        json,
        r#"{"kind":"stop","converged":null,"blend":{"overlap":0.5,"zone":{"dof":1,"above":0.5}}}"#
    );
    let back: Joining = serde_json::from_str(&json).unwrap();
    assert_eq!(back, blend(0.5).joining);
    // Files written before blend zones read as stop joining without them.
    let old: Joining = serde_json::from_str(r#"{"kind":"stop"}"#).unwrap();
    assert_eq!(old, ExecutorConfig::stop().joining);
}
