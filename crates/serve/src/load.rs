//! Load on a server, from this process: `clients` connections, each sending `POST /predict`
//! one after another for a fixed time (HTTP/1.1 keep-alive through hyper's client), with the
//! requests per second, latency percentiles and errors (`dsdnet bench serve`).

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use http_body_util::{BodyExt, Full};
use hyper::body::Bytes;
use hyper_util::rt::TokioIo;
use serde::Serialize;

/// What to send, from how many clients, for how long.
#[derive(Clone, Debug)]
pub struct LoadRequest {
    /// The server.
    pub addr: SocketAddr,
    /// PNG or JPEG bodies, sent in turn (client `k` starts at image `k`).
    pub images: Vec<Vec<u8>>,
    /// Concurrent clients, each on its own connection.
    pub clients: usize,
    /// How long the clients send.
    pub duration: Duration,
    /// The query string of every request (`joining=stop`), without `?`.
    pub query: String,
}

/// What a load phase measured.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct LoadReport {
    /// Concurrent clients.
    pub clients: usize,
    /// Wall time of the phase (seconds).
    pub seconds: f64,
    /// Requests answered with 200.
    pub requests: usize,
    /// Of those, per second.
    pub requests_per_s: f64,
    /// Median latency (ms).
    pub p50_ms: f64,
    /// 99th-percentile latency (ms).
    pub p99_ms: f64,
    /// Slowest request (ms).
    pub max_ms: f64,
    /// Requests that failed (a status other than 200, or a broken connection).
    pub errors: usize,
    /// The first failure, in words.
    pub first_error: Option<String>,
}

/// The most clients one phase may run.
pub const MAX_CLIENTS: usize = 1024;

/// Runs the load and measures it, on a runtime of its own with one thread (so the clients
/// take as little of the machine as they can).
pub fn run_load(request: &LoadRequest) -> std::io::Result<LoadReport> {
    if request.images.is_empty() || !(1..=MAX_CLIENTS).contains(&request.clients) {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("a load needs images and 1 to {MAX_CLIENTS} clients"),
        ));
    }
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    runtime.block_on(load(request))
}

/// One client's results.
#[derive(Default)]
struct ClientResult {
    latencies: Vec<Duration>,
    errors: usize,
    first_error: Option<String>,
}

async fn load(request: &LoadRequest) -> std::io::Result<LoadReport> {
    let start = Instant::now();
    let until = start + request.duration;
    let bodies: Vec<Bytes> = request.images.iter().cloned().map(Bytes::from).collect();
    let mut tasks = tokio::task::JoinSet::new();
    for k in 0..request.clients {
        let (bodies, addr) = (bodies.clone(), request.addr);
        let path = match request.query.is_empty() {
            true => "/predict".to_owned(),
            false => format!("/predict?{}", request.query),
        };
        tasks.spawn(client(addr, path, bodies, k, until));
    }
    let mut all = ClientResult::default();
    while let Some(done) = tasks.join_next().await {
        let one = done.map_err(std::io::Error::other)?;
        all.latencies.extend(one.latencies);
        all.errors += one.errors;
        all.first_error = all.first_error.or(one.first_error);
    }
    Ok(report(request.clients, start.elapsed(), all))
}

fn report(clients: usize, took: Duration, mut all: ClientResult) -> LoadReport {
    all.latencies.sort();
    let ms = |q: f64| {
        let n = all.latencies.len();
        match n {
            0 => 0.0,
            _ => all.latencies[((q * n as f64) as usize).min(n - 1)].as_secs_f64() * 1e3,
        }
    };
    let seconds = took.as_secs_f64();
    LoadReport {
        clients,
        seconds,
        requests: all.latencies.len(),
        requests_per_s: all.latencies.len() as f64 / seconds.max(1e-9),
        p50_ms: ms(0.5),
        p99_ms: ms(0.99),
        max_ms: ms(1.0),
        errors: all.errors,
        first_error: all.first_error,
    }
}

type Sender = hyper::client::conn::http1::SendRequest<Full<Bytes>>;

async fn connect(addr: SocketAddr) -> Result<Sender, String> {
    let stream = tokio::net::TcpStream::connect(addr)
        .await
        .map_err(|e| format!("connect: {e}"))?;
    let _ = stream.set_nodelay(true);
    let (sender, connection) = hyper::client::conn::http1::handshake(TokioIo::new(stream))
        .await
        .map_err(|e| format!("handshake: {e}"))?;
    tokio::spawn(connection);
    Ok(sender)
}

/// One request; its latency, or what went wrong.
async fn send(sender: &mut Sender, path: &str, body: Bytes) -> Result<Duration, String> {
    let request = hyper::Request::post(path)
        .header("content-type", "image/png")
        .header("host", "localhost")
        .body(Full::new(body))
        .map_err(|e| e.to_string())?;
    let start = Instant::now();
    sender.ready().await.map_err(|e| e.to_string())?;
    let response = sender
        .send_request(request)
        .await
        .map_err(|e| e.to_string())?;
    let status = response.status();
    let body = response
        .into_body()
        .collect()
        .await
        .map_err(|e| e.to_string())?
        .to_bytes();
    if status != hyper::StatusCode::OK {
        return Err(format!("{status}: {}", String::from_utf8_lossy(&body)));
    }
    Ok(start.elapsed())
}

async fn client(
    addr: SocketAddr,
    path: String,
    bodies: Vec<Bytes>,
    first: usize,
    until: Instant,
) -> ClientResult {
    let mut out = ClientResult::default();
    let mut sender = None;
    let mut k = first;
    while Instant::now() < until {
        let s = match sender.as_mut() {
            Some(s) => s,
            None => match connect(addr).await {
                Ok(s) => sender.insert(s),
                Err(e) => {
                    out.errors += 1;
                    out.first_error.get_or_insert(e);
                    tokio::time::sleep(Duration::from_millis(10)).await;
                    continue;
                }
            },
        };
        let body = bodies[k % bodies.len()].clone();
        k += 1;
        match send(s, &path, body).await {
            Ok(latency) => out.latencies.push(latency),
            Err(e) => {
                out.errors += 1;
                out.first_error.get_or_insert(e);
                sender = None;
            }
        }
    }
    out
}

/// A server measured under load: one client sending one request at a time, then many.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ServeBench {
    /// One client, one request at a time.
    pub one_client: LoadReport,
    /// The concurrent clients.
    pub concurrent: LoadReport,
    /// The concurrent phase's requests/s over the single client's.
    pub ratio: f64,
    /// Images per batch in the concurrent phase.
    pub mean_batch: f64,
    /// What the server counted over both phases.
    pub server: crate::Summary,
}

/// Starts a server on a free loopback port with `predictor` and `config` (its address is
/// replaced), measures it with one client and then with `clients`, each phase for
/// `duration`, and stops it.
pub fn bench_server(
    predictor: models::Predictor,
    config: crate::ServeConfig,
    images: Vec<Vec<u8>>,
    clients: usize,
    duration: Duration,
    query: &str,
) -> Result<ServeBench, crate::ServeError> {
    let config = crate::ServeConfig {
        addr: SocketAddr::from(([127, 0, 0, 1], 0)),
        ..config
    };
    let server = crate::Server::bind(predictor, None, config)?;
    let addr = server.local_addr();
    let stats = server.stats();
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let serving = std::thread::spawn(move || {
        server.run_until(async {
            let _ = stopped.await;
        })
    });
    let mut request = LoadRequest {
        addr,
        images,
        clients: 1,
        duration,
        query: query.to_owned(),
    };
    let phases = (|| -> std::io::Result<_> {
        let one = run_load(&request)?;
        let before = stats.snapshot();
        request.clients = clients;
        let many = run_load(&request)?;
        let after = stats.snapshot();
        Ok((one, many, before, after))
    })();
    let _ = stop.send(());
    let summary = serving
        .join()
        .map_err(|_| crate::ServeError::Config("the server thread panicked".into()))??;
    let (one, many, before, after) = phases?;
    let batches = after.0.saturating_sub(before.0);
    Ok(ServeBench {
        ratio: many.requests_per_s / one.requests_per_s.max(1e-9),
        mean_batch: match batches {
            0 => 0.0,
            b => after.1.saturating_sub(before.1) as f64 / b as f64,
        },
        one_client: one,
        concurrent: many,
        server: summary,
    })
}
