//! A small seeded mutation fuzzer: valid bytes changed the way files really break (flipped
//! and overwritten bytes, cuts, duplicated or deleted ranges, numbers replaced by extreme
//! values) plus purely random bytes. Every case must return, quickly, without a panic.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// xorshift64*: seeded, so a failing case is found again by its index.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1)
    }
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

const TOKENS: &[&str] = &[
    "0",
    "-1",
    "1e308",
    "-1e308",
    "1e-320",
    "NaN",
    "inf",
    "18446744073709551615",
    "4294967296",
    "1000000000",
    "-0",
    "\"\"",
    "null",
    "[]",
    "{}",
    "true",
    ",",
    "\n",
    "\"",
    "e",
    ".",
];

/// A position in `len` bytes, half the time near the start or the end (headers, zip
/// directories), where a change matters most.
fn position(rng: &mut Rng, len: usize, hot: usize) -> usize {
    match rng.below(4) {
        0 => rng.below(hot.min(len)),
        1 => len - 1 - rng.below(hot.min(len)),
        _ => rng.below(len),
    }
}

/// One mutated (or, one case in ten, random) input from `valid`.
pub fn mutate(valid: &[u8], rng: &mut Rng, hot: usize) -> Vec<u8> {
    if rng.below(10) == 0 {
        let n = rng.below(2 * valid.len().min(4096) + 1);
        return (0..n).map(|_| rng.next() as u8).collect();
    }
    let mut b = valid.to_vec();
    for _ in 0..1 + rng.below(4) {
        if b.is_empty() {
            b.push(rng.next() as u8);
            continue;
        }
        let len = b.len();
        let at = position(rng, len, hot);
        match rng.below(7) {
            0 => b[at] ^= 1 << rng.below(8),
            1 => b[at] = rng.next() as u8,
            2 => b.truncate(at),
            3 => {
                let end = (at + 1 + rng.below(64)).min(len);
                b.drain(at..end);
            }
            4 => {
                let end = (at + 1 + rng.below(64)).min(len);
                let copy = b[at..end].to_vec();
                let to = rng.below(b.len());
                b.splice(to..to, copy);
            }
            5 => {
                // Replace the number (or word) under `at` by a token.
                let is_word =
                    |c: u8| c.is_ascii_alphanumeric() || c == b'.' || c == b'-' || c == b'+';
                let (mut s, mut e) = (at, at);
                while s > 0 && is_word(b[s - 1]) {
                    s -= 1;
                }
                while e < len && is_word(b[e]) {
                    e += 1;
                }
                let t = TOKENS[rng.below(TOKENS.len())].as_bytes();
                b.splice(s..e, t.iter().copied());
            }
            _ => {
                let t = TOKENS[rng.below(TOKENS.len())].as_bytes();
                b.splice(at..at, t.iter().copied());
            }
        }
    }
    b
}

/// Feeds `cases` inputs derived from `valid` to `load` (which writes and reads them), on a
/// thread with a deadline: a panic fails with the case's index, a case slower than
/// `per_case` or a loop past `total` fails as a hang. Returns how many inputs were
/// refused (an `Err`), which must be most of them.
pub fn fuzz<E: std::fmt::Display>(
    name: &str,
    valid: Vec<u8>,
    cases: usize,
    hot: usize,
    load: impl Fn(&[u8]) -> Result<(), E> + Send + 'static,
) -> usize {
    let (tx, rx) = mpsc::channel();
    let name = name.to_owned();
    let worker = std::thread::spawn(move || {
        let mut rng = Rng::new(cases as u64 ^ valid.len() as u64);
        let mut refused = 0;
        for case in 0..cases {
            let input = mutate(&valid, &mut rng, hot);
            let start = Instant::now();
            let result = catch_unwind(AssertUnwindSafe(|| load(&input)));
            match result {
                Err(_) => panic!("{name}: case {case} panicked on {} bytes", input.len()),
                Ok(Err(e)) => {
                    refused += 1;
                    let text = e.to_string();
                    assert!(!text.is_empty(), "{name}: case {case}: an empty message");
                }
                Ok(Ok(())) => {}
            }
            let took = start.elapsed();
            assert!(
                took < Duration::from_secs(5),
                "{name}: case {case} took {took:?}"
            );
        }
        tx.send(refused).unwrap();
    });
    match rx.recv_timeout(Duration::from_secs(600)) {
        Ok(refused) => {
            worker.join().unwrap();
            refused
        }
        Err(_) => {
            if worker.is_finished() {
                // The worker panicked: re-raise its message.
                std::panic::resume_unwind(worker.join().unwrap_err());
            }
            panic!("fuzzing hung");
        }
    }
}
