//! Progress bars for long work (hidden when stderr is not a terminal).

use indicatif::{ProgressBar, ProgressStyle};
use models::EpochRow;
use training::Observer;

/// A bar of `len` steps with a label, rate and ETA.
pub fn bar(len: u64, label: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template("{prefix} [{bar:32}] {pos}/{len} {per_sec} eta {eta} {msg}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    pb.set_prefix(label.to_owned());
    pb
}

/// A line on stderr above the bar; unlike `ProgressBar::println` it is also written when the
/// bar is hidden (a log file), so the log keeps every stage and epoch.
pub fn line(bar: &ProgressBar, text: &str) {
    bar.suspend(|| eprintln!("{text}"));
}

/// Training progress: a bar per epoch and one line per finished epoch.
pub struct EpochBar {
    /// The bar of the epoch in progress.
    pub bar: ProgressBar,
}

impl Observer for EpochBar {
    fn batch(&self, epoch: usize, done: usize, total: usize, loss: f64) {
        if done == 1 {
            self.bar.set_length(total as u64);
            self.bar.set_position(0);
            self.bar.set_prefix(format!("epoch {epoch}"));
        }
        self.bar.set_position(done as u64);
        self.bar.set_message(format!("loss {loss:.4}"));
    }

    fn epoch(&self, row: &EpochRow) {
        line(&self.bar, &row.line());
    }

    fn interrupt(&self) -> bool {
        crate::interrupt::interrupted()
    }
}
