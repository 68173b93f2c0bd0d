//! The importer's segmentation against the simulator's true pauses.

use demos::score::pause_boundaries;
use demos::{score_boundaries, segment, simulate, SegmentConfig, SimConfig};

/// On simulated demonstrations every true boundary is found within 50 ms and nothing extra,
/// on at least 99 % of them (the target; 300 demonstrations here).
#[test]
fn boundaries_within_50_ms_on_99_percent() {
    let config = SimConfig::default();
    let seg = SegmentConfig::default();
    let n = 300;
    let mut exact = 0;
    let mut worst = 0.0f64;
    let mut failures = Vec::new();
    for i in 0..n {
        let d = simulate(&config, 11, i, "d");
        let r = &d.recording;
        let s = segment(r, &seg);
        let truth = pause_boundaries(&d.true_pauses, r.start(), r.end());
        let score = score_boundaries(&truth, &s.boundaries(), 0.05);
        worst = worst.max(score.max_error);
        if score.exact {
            exact += 1;
        } else if failures.len() < 5 {
            failures.push((i, score, truth, s.boundaries(), s.threshold));
        }
    }
    println!("exact {exact}/{n}, worst matched error {worst:.4} s");
    assert!(exact * 100 >= 99 * n, "exact {exact}/{n}: {failures:#?}");
}

/// The threshold crossings alone lie inside the slow ends of the strokes: the minimum-jerk
/// refinement is what brings the boundaries within 50 ms.
#[test]
fn crossings_alone_miss_the_target() {
    let config = SimConfig::default();
    let seg = SegmentConfig {
        refine: false,
        ..SegmentConfig::default()
    };
    let n = 100;
    let exact = (0..n)
        .filter(|&i| {
            let d = simulate(&config, 11, i, "d");
            let r = &d.recording;
            let truth = pause_boundaries(&d.true_pauses, r.start(), r.end());
            score_boundaries(&truth, &segment(r, &seg).boundaries(), 0.05).exact
        })
        .count();
    println!("without refinement: exact {exact}/{n}");
    assert!(exact * 100 < 90 * n, "{exact}/{n}");
}

/// Segment counts on a second family of recordings the default simulator does not make:
/// 100 Hz, 0.5 mm noise, and strokes that meet at rest with no hold at the bottom of a cut
/// (the knife goes straight back up). A low-speed stretch there used to pass `min_pause`
/// before refinement and leave a spurious 70-100 ms pause after it (one recording in ten).
#[test]
fn segment_counts_on_recordings_without_a_hold_at_the_bottom() {
    let config = SimConfig::no_bottom_hold();
    let seg = SegmentConfig::default();
    let n = 300;
    let mut exact = 0;
    let mut failures = Vec::new();
    for i in 0..n {
        let d = simulate(&config, 17, i, "d");
        let r = &d.recording;
        let s = segment(r, &seg);
        let truth = pause_boundaries(&d.true_pauses, r.start(), r.end());
        if s.boundaries().len() == truth.len() {
            exact += 1;
        } else if failures.len() < 5 {
            failures.push((i, truth.len(), s.boundaries().len(), s.pauses.clone()));
        }
    }
    println!("second family: exact segment counts {exact}/{n}");
    assert!(exact * 100 >= 99 * n, "exact {exact}/{n}: {failures:#?}");
}
