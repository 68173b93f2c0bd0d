//! The memory limit of dsdnet: every request whose size comes from its input (a flag, a
//! file) estimates the memory it needs **before** it allocates, and what exceeds the limit
//! is refused with the estimate in the message, instead of aborting with "memory
//! allocation failed" or growing without bound.
//!
//! The limit is [`DEFAULT_MEMORY_LIMIT`] (8 GiB) unless the environment variable
//! [`LIMIT_ENV`] (`DSDNET_MEMORY_LIMIT`) says otherwise, in bytes or with a `K`, `M`, `G`
//! or `T` suffix (powers of 1024), or a program calls [`set_memory_limit`].
//!
//! ```
//! // 1000 x 1000 f64 values: 8 MB, within the limit.
//! limits::check(limits::bytes_of::<f64>(&[1000, 1000]), || "a 1000 x 1000 table".into()).unwrap();
//! // 10^12 values are not.
//! let huge = limits::bytes_of::<f64>(&[1_000_000, 1_000_000]);
//! let err = limits::check(huge, || "a huge table".into()).unwrap_err();
//! assert!(err.to_string().contains("DSDNET_MEMORY_LIMIT"));
//! ```

use std::sync::atomic::{AtomicU64, Ordering};

mod allocator;
pub use allocator::{
    keep_all_freed_memory, keep_freed_memory, HEAP_BLOCK_MAX, KEEP_ALL_FREED, KEEP_FREED,
};

use thiserror::Error;

/// The limit when nothing overrides it: 8 GiB.
pub const DEFAULT_MEMORY_LIMIT: u64 = 8 << 30;

/// The environment variable that overrides the limit (`DSDNET_MEMORY_LIMIT=32G`).
pub const LIMIT_ENV: &str = "DSDNET_MEMORY_LIMIT";

/// A request larger than the limit, or a limit that cannot be read.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
pub enum LimitError {
    /// The request's estimate exceeds the limit.
    #[error("{what} would need about {} (estimated before allocating), more than the memory limit of {} (set {LIMIT_ENV} to raise it, e.g. {LIMIT_ENV}=32G)", human(*bytes), human(*limit))]
    TooLarge {
        /// What the request is, in words.
        what: String,
        /// The estimate; `u64::MAX` when it overflows.
        bytes: u64,
        /// The limit in force, in bytes.
        limit: u64,
    },
    /// `DSDNET_MEMORY_LIMIT` holds no size.
    #[error("{LIMIT_ENV}='{0}' is not a size (bytes, or a number with K, M, G or T)")]
    BadSetting(String),
}

/// 0 until set: read the environment on first use.
static LIMIT: AtomicU64 = AtomicU64::new(0);

/// The limit in bytes: [`set_memory_limit`]'s, else `DSDNET_MEMORY_LIMIT`'s, else the default.
/// A setting that is not a size is an error, not a silent default.
pub fn memory_limit() -> Result<u64, LimitError> {
    match LIMIT.load(Ordering::Relaxed) {
        0 => {
            let limit = match std::env::var(LIMIT_ENV) {
                Ok(text) => parse_size(&text).ok_or(LimitError::BadSetting(text))?,
                Err(_) => DEFAULT_MEMORY_LIMIT,
            };
            LIMIT.store(limit, Ordering::Relaxed);
            Ok(limit)
        }
        limit => Ok(limit),
    }
}

/// Sets the limit for this process (0 restores the default rule).
pub fn set_memory_limit(bytes: u64) {
    LIMIT.store(bytes, Ordering::Relaxed);
}

/// Refuses `bytes` (an estimate of what the request `what` names will allocate) when it
/// exceeds the limit. `what` is only called on refusal, so a check allocates nothing.
pub fn check(bytes: u64, what: impl FnOnce() -> String) -> Result<(), LimitError> {
    let limit = memory_limit()?;
    if bytes > limit {
        return Err(LimitError::TooLarge {
            what: what(),
            bytes,
            limit,
        });
    }
    Ok(())
}

/// The bytes of an array of `T` with dimensions `dims`, saturating at `u64::MAX` (so an
/// absurd request is refused rather than overflowing).
pub fn bytes_of<T>(dims: &[usize]) -> u64 {
    dims.iter()
        .fold(std::mem::size_of::<T>() as u64, |acc, &d| {
            acc.saturating_mul(d as u64)
        })
}

/// The sum of estimates, saturating.
pub fn total(parts: &[u64]) -> u64 {
    parts.iter().fold(0u64, |a, &b| a.saturating_add(b))
}

/// `"512"`, `"64K"`, `"1.5G"`, `"2 TiB"`: bytes, powers of 1024.
pub fn parse_size(text: &str) -> Option<u64> {
    let t = text.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (number, unit) = t.split_at(split);
    let value: f64 = number.parse().ok()?;
    let unit = unit.trim().to_ascii_uppercase();
    let unit = unit.trim_end_matches("IB").trim_end_matches('B');
    let scale = match unit {
        "" => 1u64,
        "K" => 1 << 10,
        "M" => 1 << 20,
        "G" => 1 << 30,
        "T" => 1 << 40,
        _ => return None,
    };
    let bytes = value * scale as f64;
    (bytes.is_finite() && bytes >= 1.0 && bytes < u64::MAX as f64).then_some(bytes as u64)
}

/// A size for people: `"8.0 GiB"`.
pub fn human(bytes: u64) -> String {
    if bytes == u64::MAX {
        return "more than 16 EiB".into();
    }
    let units = ["B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut value = bytes as f64;
    let mut unit = 0;
    while value >= 1024.0 && unit + 1 < units.len() {
        value /= 1024.0;
        unit += 1;
    }
    if unit == 0 {
        format!("{bytes} B")
    } else {
        format!("{value:.1} {}", units[unit])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_with_binary_suffixes_and_refuse_nonsense() {
        assert_eq!(parse_size("512"), Some(512));
        assert_eq!(parse_size("64K"), Some(64 << 10));
        assert_eq!(parse_size("1.5G"), Some(3 << 29));
        assert_eq!(parse_size("2 TiB"), Some(2 << 40));
        assert_eq!(parse_size("8gb"), Some(8 << 30));
        for bad in ["", "G", "-1G", "0", "1X", "1e9", "nan", "99999999999T"] {
            assert_eq!(parse_size(bad), None, "{bad}");
        }
    }

    #[test]
    fn estimates_saturate_and_are_refused_with_the_estimate() {
        assert_eq!(bytes_of::<f32>(&[2, 3]), 24);
        assert_eq!(bytes_of::<f64>(&[usize::MAX, 4]), u64::MAX);
        assert_eq!(total(&[u64::MAX, 1]), u64::MAX);
        let err = check(u64::MAX, || "x".into()).unwrap_err();
        assert!(err.to_string().contains("more than 16 EiB"), "{err}");
        assert_eq!(human(3 << 30), "3.0 GiB");
        assert_eq!(human(100), "100 B");
    }
}
