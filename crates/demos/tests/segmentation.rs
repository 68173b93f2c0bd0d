//! The importer's segmentation against the simulator's true pauses. Each test asserts the
//! figure docs/demos.md gives for it.

use demos::score::pause_boundaries;
use demos::{score_boundaries, segment, simulate, BoundaryScore, SegmentConfig, SimConfig};

/// One simulated recording segmented with `seg` and scored against its true pauses
/// (50 ms tolerance), with its true and found pauses for a failure message.
type Scored = (BoundaryScore, Vec<[f64; 2]>, Vec<[f64; 2]>);

fn scored(config: &SimConfig, seg: &SegmentConfig, seed: u64, i: usize) -> Scored {
    let d = simulate(config, seed, i, "d");
    let r = &d.recording;
    let s = segment(r, seg);
    let truth = pause_boundaries(&d.true_pauses, r.start(), r.end());
    let score = score_boundaries(&truth, &s.boundaries(), 0.05);
    (score, d.true_pauses, s.pauses)
}

/// What a tally found: how many recordings were segmented right (every true boundary
/// within 50 ms and nothing extra), how many had the right number of boundaries, the worst
/// matched error (seconds), and the first few failures.
struct Tally {
    exact: usize,
    counts: usize,
    worst: f64,
    failures: Vec<(usize, Scored)>,
}

/// Segments recordings `0..n` of `config` and `seed` with `seg` and scores them.
fn tally(config: &SimConfig, seg: &SegmentConfig, seed: u64, n: usize) -> Tally {
    let mut t = Tally {
        exact: 0,
        counts: 0,
        worst: 0.0,
        failures: Vec::new(),
    };
    for i in 0..n {
        let s = scored(config, seg, seed, i);
        t.worst = t.worst.max(s.0.max_error);
        t.counts += usize::from(s.0.found == s.0.truth);
        if s.0.exact {
            t.exact += 1;
        } else if t.failures.len() < 5 {
            t.failures.push((i, s));
        }
    }
    t
}

/// On simulated demonstrations every true boundary is found within 50 ms and nothing extra,
/// on all 300 (the target was 99 %).
#[test]
fn boundaries_within_50_ms_on_every_demonstration() {
    let n = 300;
    let t = tally(&SimConfig::default(), &SegmentConfig::default(), 11, n);
    println!(
        "exact {}/{n}, worst matched error {:.4} s",
        t.exact, t.worst
    );
    assert_eq!(t.exact, n, "exact {}/{n}: {:#?}", t.exact, t.failures);
}

/// The threshold crossings alone lie inside the slow ends of the strokes: the minimum-jerk
/// refinement is what brings the boundaries within 50 ms. Without it, none of 100 is right.
#[test]
fn crossings_alone_miss_the_target() {
    let seg = SegmentConfig {
        refine: false,
        ..SegmentConfig::default()
    };
    let n = 100;
    let exact = tally(&SimConfig::default(), &seg, 11, n).exact;
    println!("without refinement: exact {exact}/{n}");
    assert_eq!(exact, 0, "{exact}/{n}");
}

/// A second family of recordings the default simulator does not make: 100 Hz, 0.5 mm noise,
/// and strokes that meet at rest with no hold at the bottom of a cut (the knife goes straight
/// back up). A low-speed stretch there used to pass `min_pause` before refinement and leave
/// a spurious 70-100 ms pause after it (one recording in ten), and the pieces of two strokes
/// used to keep their threshold crossings. Every boundary within 50 ms on all 300.
#[test]
fn boundaries_on_recordings_without_a_hold_at_the_bottom() {
    let n = 300;
    let t = tally(
        &SimConfig::no_bottom_hold(),
        &SegmentConfig::default(),
        17,
        n,
    );
    println!(
        "second family: exact {}/{n}, worst matched error {:.4} s",
        t.exact, t.worst
    );
    assert_eq!(t.exact, n, "exact {}/{n}: {:#?}", t.exact, t.failures);
}

/// A third family whose strokes meet at an instant of zero speed twice per cut
/// (`SimConfig::touching_strokes()`: the second family's tracker, no hold at the bottom of a
/// cut, and a stop with no hold between the straight rise out of it and the traverse to the
/// next), with real holds of 0.3-1.0 s only above the block before each cut. A touch is no
/// pause: every true boundary within 50 ms and nothing extra on all 300 (the target:
/// 99 %). Before a piece's ends were fitted to its first and last strokes, and a pause had to
/// outlast the fitted strokes around it, 0/300, and 78/300 with the right segment count.
#[test]
fn touches_of_zero_speed_are_no_pauses() {
    let n = 300;
    let t = tally(
        &SimConfig::touching_strokes(),
        &SegmentConfig::default(),
        23,
        n,
    );
    println!(
        "touching strokes: exact {}/{n}, segment counts right {}/{n}, worst matched error {:.4} s",
        t.exact, t.counts, t.worst
    );
    assert_eq!(t.exact, n, "exact {}/{n}: {:#?}", t.exact, t.failures);
}
