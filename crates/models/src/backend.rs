//! The device training and prediction run on, and how a device's failure (a panic inside
//! burn's GPU or libtorch backends) becomes a typed error.

use burn::prelude::*;

use crate::error::{ModelError, Result};

names::value_enum! {
    /// The device training runs on.
    #[derive(Default)]
    pub enum Backend : "device" {
        /// burn's `flex` CPU backend.
        #[default]
        Cpu,
        /// burn's wgpu backend (a binary built with `--features wgpu`).
        Wgpu,
        /// burn's libtorch backend on the CPU (a binary built with `--features tch`).
        Tch,
    }
}

impl Backend {
    /// The device, or why this build has none.
    pub fn device(self) -> Result<Device> {
        match self {
            Backend::Cpu => Ok(Device::flex()),
            #[cfg(feature = "wgpu")]
            Backend::Wgpu => Ok(Device::wgpu(Default::default())),
            #[cfg(not(feature = "wgpu"))]
            Backend::Wgpu => Err(ModelError::Config(
                "this build has no wgpu backend: rebuild with `cargo build --release --features wgpu`".into(),
            )),
            // burn 0.22 deprecates burn-tch; it still builds and runs.
            #[cfg(feature = "tch")]
            #[allow(deprecated)]
            Backend::Tch => Ok(Device::libtorch()),
            #[cfg(not(feature = "tch"))]
            Backend::Tch => Err(ModelError::Config(
                "this build has no tch backend: rebuild with `cargo build --release --features tch`".into(),
            )),
        }
    }
}

impl Backend {
    /// Runs `work` on this backend. burn's GPU and libtorch backends report a failed kernel or
    /// allocation by panicking inside the operation (sometimes on a thread of their own, which
    /// then tears the work down); for those backends the panic is caught and returned as
    /// [`ModelError::Device`] with the gist of what the device said (the CPU backend runs
    /// `work` as it is).
    pub fn run<T>(self, work: impl FnOnce() -> Result<T>) -> Result<T> {
        if self == Backend::Cpu {
            return work();
        }
        record_panics();
        let _ = take_recorded_panics();
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(work)).unwrap_or_else(|payload| {
            let caught = Some(payload_text(payload.as_ref()))
                .filter(|t| !t.is_empty())
                .unwrap_or_else(|| "a panic without a message".into());
            let mut texts = take_recorded_panics();
            texts.push(caught);
            Err(ModelError::Device {
                backend: self.into(),
                message: device_message(&texts),
            })
        })
    }
}

/// Panic messages seen since the last [`take_recorded_panics`] (at most a few).
static PANICS: std::sync::Mutex<Vec<String>> = std::sync::Mutex::new(Vec::new());

/// Installs, once, a panic hook that keeps each panic's message for [`Backend::run`] and then
/// reports the panic as before.
fn record_panics() {
    static HOOK: std::sync::Once = std::sync::Once::new();
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if let Ok(mut seen) = PANICS.lock() {
                if seen.len() < 8 {
                    seen.push(payload_text(info.payload()));
                }
            }
            previous(info);
        }));
    });
}

/// A panic payload's message (`panic!` makes a `&str` or a `String`).
fn payload_text(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_default()
}

fn take_recorded_panics() -> Vec<String> {
    PANICS
        .lock()
        .map(|mut seen| std::mem::take(&mut *seen))
        .unwrap_or_default()
}

/// A message's lines, trimmed.
fn lines(text: &str) -> Vec<&str> {
    text.lines().map(str::trim).collect()
}

/// The gist of a device's panic messages (the caught one last): a line that names a limit or
/// an allocation where one does, else the caught message's last cause, else its first line
/// (cubecl's messages run to pages of skipped kernels and backtraces).
fn device_message(texts: &[String]) -> String {
    let named = texts.iter().flat_map(|t| lines(t)).find(|l| {
        l.contains("exceeds") || l.contains("can't allocate") || l.contains("out of memory")
    });
    let caught = texts.last().map(|t| lines(t)).unwrap_or_default();
    let first = caught.iter().find(|l| !l.is_empty()).copied().unwrap_or("");
    let cause = caught
        .iter()
        .rposition(|l| l.starts_with("Caused by"))
        .and_then(|i| caught.get(i + 1))
        .copied()
        .filter(|c| !c.is_empty());
    let gist = named.or(cause).unwrap_or(first);
    if named.is_some() {
        format!(
            "{gist} (a weight or activation larger than the device's largest buffer: try the \
             compact preset or a smaller --batch-size)"
        )
    } else {
        gist.to_string()
    }
}
