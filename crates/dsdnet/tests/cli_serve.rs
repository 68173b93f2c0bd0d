//! `dsdnet serve` as a process: it listens on a free loopback port, predicts, keeps its memory
//! within its limits under a flood of bad requests, and stops cleanly on SIGTERM.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::process::Command;
use std::time::Duration;

mod common;
use common::{dsdnet, generate, ok, s};

fn post(addr: SocketAddr, path: &str, body: &[u8]) -> u16 {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    let head = format!(
        "POST {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\nContent-Type: image/png\r\nContent-Length: {}\r\n\r\n",
        body.len()
    );
    // A server that refuses early may close before the whole body is sent.
    let _ = s.write_all(head.as_bytes()).and_then(|_| s.write_all(body));
    let mut raw = Vec::new();
    let _ = s.read_to_end(&mut raw);
    String::from_utf8_lossy(&raw)
        .split(' ')
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0)
}

/// `VmRSS` or `VmHWM` of a process, in KiB.
fn memory_kib(pid: u32, field: &str) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    status
        .lines()
        .find(|l| l.starts_with(field))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())
        .unwrap()
}

#[test]
fn serve_predicts_survives_a_flood_and_stops_on_sigterm() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    let run = tmp.path().join("run");
    generate("cutting", 24, &data, 0);
    common::train(&data, &run, 1);
    let png = tmp.path().join("input.png");
    ok(&dsdnet(&[
        "show",
        "--data",
        s(&data),
        "--index",
        "0",
        "--input",
        "--out",
        s(&png),
    ]));
    let png = std::fs::read(&png).unwrap();

    let (mut child, addr, mut out) =
        common::serve(&run, &["--max-body", "65536", "--max-in-flight", "16"]);
    assert_eq!(post(addr, "/predict", &png), 200);
    let before = memory_kib(child.id(), "VmRSS");
    // 32 clients, 20 requests each: bodies just under and over the limit, garbage and
    // a header claiming a 60000 x 60000 image.
    let mut bomb = png[..16].to_vec();
    bomb.extend_from_slice(&60_000u32.to_be_bytes());
    bomb.extend_from_slice(&60_000u32.to_be_bytes());
    bomb.extend_from_slice(&png[24..]);
    let bodies = [vec![0xAB; 65_000], vec![1; 200_000], bomb, png.clone()];
    let threads: Vec<_> = (0..32)
        .map(|k| {
            let bodies = bodies.clone();
            std::thread::spawn(move || {
                (0..20)
                    .map(|i| post(addr, "/predict", &bodies[(k + i) % bodies.len()]))
                    .collect::<Vec<u16>>()
            })
        })
        .collect();
    let mut codes: Vec<u16> = threads
        .into_iter()
        .flat_map(|t| t.join().unwrap())
        .collect();
    codes.sort();
    codes.dedup();
    assert!(
        codes.iter().all(|c| [200, 400, 413, 415, 422].contains(c)),
        "{codes:?}"
    );
    let peak = memory_kib(child.id(), "VmHWM");
    assert!(
        peak < before + 96 * 1024,
        "the flood took the server from {before} KiB to a peak of {peak} KiB"
    );
    assert_eq!(post(addr, "/predict", &png), 200);

    let killed = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let status = child.wait().unwrap();
    assert!(status.success(), "{status:?}");
    let mut rest = String::new();
    out.read_to_string(&mut rest).unwrap();
    assert!(rest.contains("stopped: 642 request(s)"), "{rest}");
}

#[test]
fn serve_refuses_bad_settings_and_a_missing_run() {
    let tmp = tempfile::tempdir().unwrap();
    let o = dsdnet(&["serve", "--run", s(tmp.path()), "--max-batch", "0"]);
    common::fails_with(&o, "--max-batch must be 1 to 256, got 0");
    let o = dsdnet(&[
        "serve",
        "--run",
        s(&tmp.path().join("none")),
        "--addr",
        "127.0.0.1:0",
    ]);
    common::fails_with(&o, "none: no such run folder");
}
