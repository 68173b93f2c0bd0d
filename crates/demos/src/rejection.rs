//! Why an import leaves a recording out: the reasons it rejects one that reads fine, and the
//! list of those `--skip-invalid` skipped.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

/// A recording `skip_invalid` left out.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Skipped {
    /// The recording's file stem.
    pub name: String,
    /// The error that would have stopped the import.
    pub reason: String,
}

/// `name: reason; name: reason` of the recordings left out.
pub(crate) fn skipped_list(skipped: &[Skipped]) -> String {
    skipped
        .iter()
        .map(|s| format!("{}: {}", s.name, s.reason))
        .collect::<Vec<_>>()
        .join("; ")
}

/// Why the import rejects a recording that reads fine ([`crate::DemoError::Rejected`]).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Rejection {
    /// Not the DoF count of the other recordings.
    #[error(
        "{} position columns ({}), but {} has {expected} ({})",
        names.len(),
        names.join(", "),
        reference.as_ref().map(|r| r.display().to_string()).unwrap_or_default(),
        reference_names.join(", ")
    )]
    DofCount {
        /// This recording's position columns.
        names: Vec<String>,
        /// The DoF count of the others.
        expected: usize,
        /// A recording that has it.
        reference: Option<PathBuf>,
        /// That recording's position columns.
        reference_names: Vec<String>,
    },
    /// The segmentation found no motion piece.
    #[error(
        "no motion: the smoothed speed never stays above {threshold:.4} per second for {min_segment} s while moving more than {min_travel:.4} (ten times the noise)"
    )]
    NoMotion {
        /// The pause threshold, position units per second.
        threshold: f64,
        /// The shortest motion piece, seconds.
        min_segment: f64,
        /// The least travel of a motion piece, position units.
        min_travel: f64,
    },
    /// `drop_first` / `drop_last` would drop every motion piece.
    #[error(
        "{pieces} motion piece{} found; --drop-first / --drop-last would leave none",
        if *pieces == 1 { "" } else { "s" }
    )]
    NothingLeft {
        /// The motion pieces found.
        pieces: usize,
    },
    /// More segments than [`crate::ImportConfig::max_segments`]; the message names the weakest
    /// pause between them, the one most likely spurious.
    #[error(
        "{} segments ({}), more than --max-segments {max}{}",
        segments.len(),
        times(segments),
        weakest_clause(*weakest_pause)
    )]
    TooManySegments {
        /// The segments, `[start, end]` seconds.
        segments: Vec<[f64; 2]>,
        /// The most allowed.
        max: usize,
        /// The shortest pause between two of the segments, `[start, end]` seconds: a
        /// pause must be a hold of at least `--min-pause`, so the shortest is the likeliest
        /// to be a spurious one (an instant of rest between two strokes).
        weakest_pause: Option<[f64; 2]>,
    },
    /// A sidecar's cut site with a recording that is not 3-DoF.
    #[error("a cut site needs 3-DoF recordings (x, y, z), this one has {dofs}")]
    SiteNeedsThreeDofs {
        /// The recording's DoF count.
        dofs: usize,
    },
}

/// The clause of [`Rejection::TooManySegments`] that names the weakest pause.
fn weakest_clause(pause: Option<[f64; 2]>) -> String {
    pause.map_or_else(String::new, |p| {
        format!(
            "; the weakest pause (the shortest between them) is {} ({:.2} s), perhaps no \
             pause but an instant of rest between two strokes",
            times(&[p]),
            p[1] - p[0]
        )
    })
}

/// `0.52-1.30 s, 1.81-2.40 s, ...`
pub fn times(intervals: &[[f64; 2]]) -> String {
    intervals
        .iter()
        .map(|[a, b]| format!("{a:.2}-{b:.2} s"))
        .collect::<Vec<_>>()
        .join(", ")
}
