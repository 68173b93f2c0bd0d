//! Ctrl-C: the first one asks the work in progress to stop cleanly, a second one ends the
//! process at once.

use std::sync::atomic::{AtomicBool, Ordering};

/// Set by the first Ctrl-C: training ends after the epoch in progress is saved, resumable.
static STOP: AtomicBool = AtomicBool::new(false);

/// Whether a Ctrl-C stopped this process's work (it then exits with status 130).
pub fn interrupted() -> bool {
    STOP.load(Ordering::SeqCst)
}

/// The first Ctrl-C asks training to stop at the end of the epoch; a second one ends the
/// process at once (every file is written by rename, so nothing is left half-written).
pub fn catch_ctrl_c() {
    catch_ctrl_c_saying("Ctrl-C: stopping after this epoch (press again to quit now)");
}

/// The first Ctrl-C sets [`interrupted`] and says `message`; a second one ends the process
/// at once.
pub fn catch_ctrl_c_saying(message: &'static str) {
    let _ = ctrlc::set_handler(move || {
        if STOP.swap(true, Ordering::SeqCst) {
            eprintln!("\ninterrupted");
            std::process::exit(130);
        }
        eprintln!("\n{message}");
    });
}
