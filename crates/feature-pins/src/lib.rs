//! Feature pins: no code. Every member of the workspace depends on this crate, whose
//! dependencies name the features that `cargo test --release --workspace` turns on, so that a
//! build of one member alone (`cargo run --release -p dsdnet`, `pip install ./python`, a
//! member's tests) resolves the same features and reuses the compiled dependency tree instead
//! of compiling burn and everything below it again. `scripts/feature_pins.py --write` writes
//! the list; `--check` (run by CI) fails when a build would compile a dependency twice.
