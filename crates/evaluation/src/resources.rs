//! What a piece of work cost the process: wall time and peak resident memory.

use std::time::Instant;

use serde::{Deserialize, Serialize};

/// Wall time and peak memory of one experiment.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Resources {
    /// Wall-clock seconds of this run of the experiment (steps reused from an earlier run
    /// cost almost nothing).
    pub wall_seconds: f64,
    /// The process's peak resident memory during the experiment, in bytes (`VmHWM`; Linux
    /// only, where it is reset at the experiment's start).
    pub peak_rss_bytes: Option<u64>,
}

/// Measures from its creation to [`Meter::finish`].
pub struct Meter {
    start: Instant,
}

impl Meter {
    /// Starts the clock and, where the system allows it, resets the peak memory mark, so
    /// that the peak is this experiment's and not an earlier one's in the same process.
    pub fn start() -> Self {
        // Linux: writing 5 to clear_refs resets VmHWM to the current RSS (since 4.0). Best
        // effort: without it the peak is the process's so far, which is an upper bound.
        let _ = std::fs::write("/proc/self/clear_refs", "5");
        Meter {
            start: Instant::now(),
        }
    }

    /// Wall time since the start and the peak memory so far.
    pub fn finish(&self) -> Resources {
        Resources {
            wall_seconds: self.start.elapsed().as_secs_f64(),
            peak_rss_bytes: peak_rss_bytes(),
        }
    }
}

/// The process's peak resident set size in bytes, from `/proc/self/status` (`None` where
/// there is no such file).
pub fn peak_rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_peak_covers_memory_touched_after_the_start() {
        let meter = Meter::start();
        let Some(before) = peak_rss_bytes() else {
            return; // not Linux
        };
        let block = vec![1u8; 64 << 20];
        let r = meter.finish();
        assert!(std::hint::black_box(&block).iter().all(|&b| b == 1));
        let peak = r.peak_rss_bytes.expect("read before");
        assert!(peak >= before + (60 << 20), "{peak} vs {before}");
        assert!(r.wall_seconds >= 0.0);
    }
}
