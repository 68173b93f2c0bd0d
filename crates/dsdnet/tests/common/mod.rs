//! Helpers shared by the command-line tests.

use std::path::Path;
use std::process::{Command, Output};

/// Runs the built `dsdnet` binary with `args`.
pub fn dsdnet(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dsdnet"))
        .args(args)
        .output()
        .expect("run dsdnet")
}

/// A path as a command-line argument.
pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}
