//! The "done when" checks of the task worlds on 1000 scenes per task: the ground truth does
//! the task, and the segment labels roll out to the segments' end points.

use datasets::{generate, Dataset, DatasetSpec};
use dmp::{Integrator, SegmentStart};
use tasks::TaskKind;

fn dataset(task: TaskKind, count: usize, seed: u64) -> Dataset {
    generate(&DatasetSpec::paper(task, count, seed), &|| {}).unwrap()
}

/// The DMP's convergence error at the end of a segment: the spring-damper has not quite
/// settled after T steps. pydmps' own numbers (reference §1.5) leave 1.6 % of the travel at
/// the pick-and-place gains (50 -> 23 ends at 22.573) and 0.65 % at the cutting gains.
fn converged(end: f64, goal: f64, travel: f64) -> bool {
    (end - goal).abs() <= 0.02 * travel + 2e-4
}

fn check(task: TaskKind) {
    let data = dataset(task, 1000, 11);
    let judges = &data.manifest().spec.judges;
    let (mut ok, mut total) = (0, 0);
    for i in 0..data.len() {
        let j = data.scenes()[i].judge(data.motion_of(i), judges).unwrap();
        assert_eq!(
            j.successes(),
            j.total(),
            "{task} sample {i}: {:?}",
            j.passed
        );
        ok += j.successes();
        total += j.total();
    }
    assert!(total >= 1000, "{task}: only {total} cuts or blocks judged");
    assert_eq!(ok, total);

    let m = data.manifest().max_segments;
    let d = data.manifest().n_dofs;
    let config = &data.manifest().spec.dmps.segment;
    let mut integrator = Integrator::new(config).unwrap();
    for i in 0..data.len() {
        let n = data.segments().count[i] as usize;
        let batch = data.segment_batch(i).unwrap();
        let motions =
            dmp::rollout_motions(&mut integrator, &batch, m, &[n], SegmentStart::OwnStart).unwrap();
        let y = &motions.positions.y;
        let offsets = &motions.segment_offsets[0];
        let paths = data.scenes()[i].segment_paths();
        for (s, path) in paths.iter().take(n).enumerate() {
            let last = offsets[s + 1] - 1;
            let (start, goal) = (&path[..d], &path[path.len() - d..]);
            let travel = (0..d)
                .map(|k| (goal[k] - start[k]).abs())
                .fold(0.0, f64::max);
            for k in 0..d {
                let end = y[last * d + k];
                assert!(
                    converged(end, goal[k], travel),
                    "{task} sample {i} segment {s} DoF {k}: ends at {end}, goal {}",
                    goal[k]
                );
            }
        }
    }
}

#[test]
fn cutting_ground_truth_cuts_everything() {
    check(TaskKind::Cutting);
}

#[test]
fn pickplace_fixed_ground_truth_places_everything() {
    check(TaskKind::PickplaceFixed);
}

#[test]
fn pickplace_random_ground_truth_places_everything() {
    check(TaskKind::PickplaceRandom);
}

#[test]
fn padding_is_the_training_mean_and_the_mask_marks_real_segments() {
    let data = dataset(TaskKind::PickplaceRandom, 60, 3);
    let seg = data.segments();
    let m = data.manifest().max_segments;
    for s in 0..m {
        let have: Vec<usize> = data
            .manifest()
            .split
            .train
            .iter()
            .copied()
            .filter(|&i| seg.count[i] as usize > s)
            .collect();
        assert!(!have.is_empty());
        let mean = have.iter().map(|&i| seg.w[[i, s, 0, 1]]).sum::<f64>() / have.len() as f64;
        let mean_y0 = have.iter().map(|&i| seg.y0[[i, s, 2]]).sum::<f64>() / have.len() as f64;
        for i in 0..data.len() {
            let real = (seg.count[i] as usize) > s;
            assert_eq!(seg.mask[[i, s]], u8::from(real));
            if !real {
                assert!((seg.w[[i, s, 0, 1]] - mean).abs() <= 1e-12 * mean.abs().max(1.0));
                assert!((seg.y0[[i, s, 2]] - mean_y0).abs() <= 1e-12 * mean_y0.abs().max(1.0));
            }
        }
    }
}

#[test]
fn cimednet_labels_follow_the_whole_motion() {
    let data = dataset(TaskKind::Cutting, 20, 5);
    let spec = &data.manifest().spec.dmps;
    assert_eq!(data.cimednet_eq().w.shape(), &[20, 2, 300]);
    assert_eq!(data.cimednet_plus().w.shape(), &[20, 2, 1000]);
    assert_eq!(spec.cimednet_eq.n_bfs, 15 * spec.segment.n_bfs);
    for i in 0..data.len() {
        let full = data.scenes()[i].full_path();
        assert_eq!(full.segment_count(), data.segments().count[i] as usize);
        let full = full.values();
        // Start and end of the one-DMP labels are those of the whole reference motion.
        assert_eq!(data.cimednet_eq().y0[[i, 0]], full[0]);
        assert_eq!(data.cimednet_plus().y0[[i, 1]], full[1]);
        let end_y = full[full.len() - 1];
        assert!((data.cimednet_eq().goal[[i, 1]] - end_y).abs() <= 1e-4 + 1e-12);
    }
}

#[test]
fn judging_the_ground_truth_names_the_samples_that_fail() {
    let mut data = dataset(TaskKind::PickplaceFixed, 6, 2);
    let check = data.judge_ground_truth().unwrap();
    assert_eq!(check.successes, check.total);
    assert!(check.failed.is_empty());
    // Sample 3's motion moved far off the table: its blocks are no longer placed.
    let start = data.motion_offsets()[3] as usize;
    let end = data.motion_offsets()[4] as usize;
    for r in start..end {
        data.motion_mut()[[r, 0]] += 500.0;
    }
    let check = data.judge_ground_truth().unwrap();
    assert!(check.successes < check.total);
    assert_eq!(check.failed, vec![3]);
}
