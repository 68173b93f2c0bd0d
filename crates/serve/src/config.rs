//! How a server listens, batches and bounds what it holds.

use std::net::SocketAddr;
use std::time::Duration;

use crate::error::ServeError;

/// hyper's read buffer per connection, which bounds a request's head (its minimum is 8 KiB).
pub const CONNECTION_BUFFER: usize = 16 << 10;

/// The most images one batch may hold (the batched predictor's chunk is 64; a batch of more
/// runs as several chunks back to back).
pub const MAX_BATCH_LIMIT: usize = 256;

/// A server's settings. [`ServeConfig::default`] gives the command line's defaults.
///
/// ```
/// let config = serve::ServeConfig::default();
/// assert_eq!(config.addr.to_string(), "127.0.0.1:8080");
/// config.validate().unwrap();
/// let bad = serve::ServeConfig { max_batch: 0, ..config };
/// assert!(bad.validate().unwrap_err().to_string().contains("--max-batch"));
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct ServeConfig {
    /// Where to listen (port 0: any free port; [`crate::Server::local_addr`] tells which).
    pub addr: SocketAddr,
    /// The most images predicted in one forward batch.
    pub max_batch: usize,
    /// The longest a batch waits for requests already being read to join it. A batch never
    /// waits when no other request is in the door: one client alone gets no added latency.
    pub max_wait: Duration,
    /// The largest request body (bytes); a larger one is refused with 413 before it is read
    /// further.
    pub max_body: usize,
    /// The longest a client may take to send its request's head, and then its body; a slower
    /// one gets 408 (or, for the head, its connection closed).
    pub read_timeout: Duration,
    /// Connections held open at once; more wait in the kernel's backlog.
    pub max_connections: usize,
    /// Request bodies read and decoded at once; the others wait before their body is read.
    /// With [`ServeConfig::max_body`] this bounds the memory requests can take.
    pub max_in_flight: usize,
    /// Images waiting for a batch; a request beyond it is refused with 503 (retry later).
    pub max_queue: usize,
    /// The camera's calibration (`camera.json`, docs/sim.md): each request's image is then a
    /// photograph of the calibration's size, rectified onto the task's frame (and for cutting
    /// segmented) before the network reads it, as `dsdnet predict --camera` does.
    pub camera: Option<camera::Calibration>,
}

impl Default for ServeConfig {
    fn default() -> Self {
        ServeConfig {
            addr: SocketAddr::from(([127, 0, 0, 1], 8080)),
            max_batch: 32,
            max_wait: Duration::from_millis(2),
            max_body: 4 << 20,
            read_timeout: Duration::from_secs(10),
            max_connections: 512,
            max_in_flight: 64,
            max_queue: 1024,
            camera: None,
        }
    }
}

impl ServeConfig {
    /// Checks every setting, naming the command line's flag of the first one out of range.
    pub fn validate(&self) -> Result<(), ServeError> {
        let bad =
            |flag: &str, problem: String| Err(ServeError::Config(format!("{flag} {problem}")));
        if !(1..=MAX_BATCH_LIMIT).contains(&self.max_batch) {
            return bad(
                "--max-batch",
                format!("must be 1 to {MAX_BATCH_LIMIT}, got {}", self.max_batch),
            );
        }
        if self.max_wait > Duration::from_secs(1) {
            return bad(
                "--max-wait-ms",
                format!("must be at most 1000, got {}", self.max_wait.as_millis()),
            );
        }
        if !(1024..=(256 << 20)).contains(&self.max_body) {
            return bad(
                "--max-body",
                format!("must be 1 KiB to 256 MiB, got {} bytes", self.max_body),
            );
        }
        if self.read_timeout < Duration::from_millis(10) || self.read_timeout.as_secs() > 3600 {
            return bad(
                "--read-timeout-ms",
                format!(
                    "must be 10 ms to 1 hour, got {} ms",
                    self.read_timeout.as_millis()
                ),
            );
        }
        for (flag, value) in [
            ("--max-connections", self.max_connections),
            ("--max-in-flight", self.max_in_flight),
            ("--max-queue", self.max_queue),
        ] {
            if !(1..=65_536).contains(&value) {
                return bad(flag, format!("must be 1 to 65536, got {value}"));
            }
        }
        self.check_memory()
    }

    /// The most memory requests can hold at once, in bytes: the bodies being read, plus a
    /// buffer per open connection. Decoded images are bounded by the queue and the model's
    /// input, which [`crate::Server::bind`] adds.
    pub fn request_memory(&self) -> u64 {
        self.max_in_flight as u64 * self.max_body as u64
            + self.max_connections as u64 * CONNECTION_BUFFER as u64
    }

    fn check_memory(&self) -> Result<(), ServeError> {
        limits::check(self.request_memory(), || {
            format!(
                "serving {} bodies of up to {} bytes at once over {} connections",
                self.max_in_flight, self.max_body, self.max_connections
            )
        })
        .map_err(|e| ServeError::Config(e.to_string()))
    }
}
