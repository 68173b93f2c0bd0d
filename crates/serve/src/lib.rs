//! `dsdnet serve`: a trained run behind HTTP, for a robot controller in another process.
//!
//! - `POST /predict`: a PNG or JPEG body (options in the query string: `joining`,
//!   `switch_at`, `arrive_within`, `rate`, `motion`), or a JSON body
//!   `{"image": BASE64, "joining": "stop", ...}`. The answer ([`Answer`]) holds the used
//!   segments' DMP parameters, the motion (rolled out offline, or executed online with stop or
//!   smooth joining) and the timing.
//! - `GET /health`, `GET /info` (the run's task, model, preset, image shape, the version, the
//!   server's settings and counts).
//!
//! Concurrent requests are batched ([`Batcher`]): one thread owns the predictor, and each
//! batch takes every image waiting when it starts (up to `max_batch`), waiting up to
//! `max_wait` only for requests already being read. Under load, throughput approaches the
//! batched predictor's; one client alone waits for nothing.
//!
//! Bad input is refused at the door with one message ([`RequestError`], JSON
//! `{"error": ..., "status": ...}`): a body over `max_body` (413), a slow client (408, or its
//! connection closed while it sends its head), malformed JSON or an unknown option (400), an
//! image of another size (422, from its header: a decompression bomb costs nothing), another
//! format (415), a full queue (503). Memory is bounded by the settings
//! ([`ServeConfig::request_memory`]), checked against dsdnet's memory limit at start.
//!
//! ```
//! let config = serve::ServeConfig { max_batch: 8, ..Default::default() };
//! config.validate().unwrap();
//! // 64 bodies of up to 4 MiB and a 16 KiB buffer per connection.
//! assert_eq!(config.request_memory(), 64 * (4 << 20) + 512 * (16 << 10));
//! ```

mod batcher;
mod config;
mod error;
mod image_input;
pub mod load;
mod request;
mod response;
mod routes;
mod server;

pub use batcher::{BatchStats, Batched, Batcher};
pub use config::{ServeConfig, CONNECTION_BUFFER, MAX_BATCH_LIMIT};
pub use error::{RequestError, ServeError};
pub use image_input::decode_image;
pub use load::{bench_server, run_load, LoadReport, LoadRequest, ServeBench};
pub use request::{Incoming, PredictOptions};
pub use response::{Answer, MotionRows, Rows, Segment, Timing};
pub use server::{Server, Summary, GRACE};
