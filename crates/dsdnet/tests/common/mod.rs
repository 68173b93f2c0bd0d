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

/// The stdout of a run that must succeed.
#[allow(dead_code)]
pub fn ok(o: &Output) -> String {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A run that must fail with `text` on stderr.
#[allow(dead_code)]
pub fn fails_with(o: &Output, text: &str) {
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains(text), "stderr lacks '{text}': {err}");
}

/// Makes a small dataset of `task` with `count` samples and `previews` preview images.
#[allow(dead_code)]
pub fn generate(task: &str, count: usize, out: &Path, previews: usize) {
    ok(&dsdnet(&[
        "generate",
        "--task",
        task,
        "--count",
        &count.to_string(),
        "--out",
        s(out),
        "--previews",
        &previews.to_string(),
    ]));
}

/// Trains a run of `epochs` epochs on the dataset `data` into `run` (it must succeed).
#[allow(dead_code)]
pub fn train(data: &Path, run: &Path, epochs: usize) {
    ok(&dsdnet(&[
        "train",
        "--data",
        s(data),
        "--out",
        s(run),
        "--epochs",
        &epochs.to_string(),
    ]));
}

/// Starts `dsdnet serve --run RUN --addr 127.0.0.1:0 EXTRA...` and reads its first line: the
/// process, the address it listens on, and the rest of its stdout.
#[allow(dead_code)]
pub fn serve(
    run: &Path,
    extra: &[&str],
) -> (
    std::process::Child,
    std::net::SocketAddr,
    std::io::BufReader<std::process::ChildStdout>,
) {
    use std::io::BufRead;
    let mut child = Command::new(env!("CARGO_BIN_EXE_dsdnet"))
        .args(["serve", "--run", s(run), "--addr", "127.0.0.1:0"])
        .args(extra)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("start dsdnet serve");
    let mut out = std::io::BufReader::new(child.stdout.take().expect("stdout"));
    let mut line = String::new();
    out.read_line(&mut line).expect("the first line");
    assert!(line.starts_with("listening on http://"), "{line}");
    let addr = line
        .split("http://")
        .nth(1)
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|a| a.parse().ok())
        .expect("an address");
    (child, addr, out)
}
