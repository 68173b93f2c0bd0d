//! The guard of burn's process-wide random generator: a seeded run draws its initial weights
//! and its dropout alone, whatever else the process trains or loads at the same time.

/// Held while burn's process-wide random generator is in use (weight initialisation, and
/// training with dropout).
static TRAINING: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Holds burn's process-wide random generator until the guard is dropped. `training::train`,
/// [`crate::Predictor::load`] and `training::bench::time_model` hold it while they draw; hold
/// it too while building a [`crate::Net`] yourself (its parameters draw their initial values)
/// in a process that may train at the same time, or the two interleave their draws and a
/// seeded run stops being reproducible.
///
/// ```
/// let _rng = models::rng_guard();
/// // Net::new(...) and its first forward pass here draw from burn's generator alone.
/// ```
pub fn rng_guard() -> std::sync::MutexGuard<'static, ()> {
    TRAINING.lock().unwrap_or_else(|p| p.into_inner())
}
