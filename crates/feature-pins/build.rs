//! Empty: cargo builds a crate's `[build-dependencies]` only for a build script, and the host
//! pins (syn's features for every proc macro) are build dependencies.
fn main() {}
