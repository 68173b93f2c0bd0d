//! The listener and its connections: HTTP/1.1 through hyper with a timeout on every request
//! head, at most `max_connections` at once, and a graceful stop that lets the requests in
//! flight finish.

use std::future::Future;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::server::graceful::GracefulShutdown;
use hyper_util::service::TowerToHyperService;
use tokio::sync::Semaphore;

use crate::batcher::{BatchStats, Batcher};
use crate::config::{ServeConfig, CONNECTION_BUFFER};
use crate::error::ServeError;
use crate::routes::{router, App};

/// How long a stop waits for the requests in flight before it closes their connections.
pub const GRACE: Duration = Duration::from_secs(30);

/// What a server did, told when it stops.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct Summary {
    /// `POST /predict` requests.
    pub requests: u64,
    /// Of which refused or failed.
    pub errors: u64,
    /// Batches run.
    pub batches: u64,
    /// Images predicted.
    pub images: u64,
}

/// A trained run listening for `POST /predict` (docs/serve.md).
///
/// ```no_run
/// let config = serve::ServeConfig {
///     addr: "127.0.0.1:0".parse().unwrap(),
///     ..Default::default()
/// };
/// let server = serve::Server::load("runs/cutting".as_ref(), models::Backend::Cpu, config).unwrap();
/// println!("listening on http://{}", server.local_addr());
/// // Until SIGTERM or Ctrl-C; `run_until` takes any future instead.
/// let summary = server.run().unwrap();
/// println!("{} requests in {} batches", summary.requests, summary.batches);
/// ```
pub struct Server {
    runtime: tokio::runtime::Runtime,
    listener: tokio::net::TcpListener,
    addr: SocketAddr,
    app: Arc<App>,
    batch_thread: std::thread::JoinHandle<()>,
}

impl Server {
    /// Loads the run folder `run` on `backend` and listens on `config.addr`.
    pub fn load(
        run: &Path,
        backend: models::Backend,
        config: ServeConfig,
    ) -> Result<Server, ServeError> {
        config.validate()?;
        let predictor = models::Predictor::load_on(run, backend)?;
        Self::bind(predictor, Some(run.to_path_buf()), config)
    }

    /// Listens on `config.addr` with `predictor` (loaded from the folder `run_path`, if the
    /// caller knows it: `GET /info` tells it).
    pub fn bind(
        predictor: models::Predictor,
        run_path: Option<PathBuf>,
        config: ServeConfig,
    ) -> Result<Server, ServeError> {
        config.validate()?;
        check_camera(&config, &predictor.run)?;
        let [c, h, w] = predictor.image_shape();
        limits::check(
            config.request_memory() + limits::bytes_of::<u8>(&[config.max_queue, c, h, w]),
            || format!("a queue of {} {c}x{h}x{w} images", config.max_queue),
        )
        .map_err(|e| ServeError::Config(e.to_string()))?;
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(worker_threads())
            .thread_name("dsdnet-serve")
            .enable_all()
            .build()?;
        let std_listener =
            std::net::TcpListener::bind(config.addr).map_err(|source| ServeError::Bind {
                addr: config.addr,
                source,
            })?;
        std_listener.set_nonblocking(true)?;
        let addr = std_listener.local_addr()?;
        let listener = {
            let _entered = runtime.enter();
            tokio::net::TcpListener::from_std(std_listener)?
        };
        let stats = Arc::new(BatchStats::default());
        let run = predictor.run.clone();
        let (batcher, batch_thread) = Batcher::start(
            predictor,
            config.max_batch,
            config.max_wait,
            config.max_queue,
            Arc::clone(&stats),
        )?;
        let app = Arc::new(App {
            run,
            run_path,
            in_flight: Semaphore::new(config.max_in_flight),
            config,
            batcher,
            stats,
            requests: AtomicU64::new(0),
            errors: AtomicU64::new(0),
        });
        Ok(Server {
            runtime,
            listener,
            addr,
            app,
            batch_thread,
        })
    }

    /// The address it listens on (with the port the system chose for port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// The batch counts, shared with the running server.
    pub fn stats(&self) -> Arc<BatchStats> {
        Arc::clone(&self.app.stats)
    }

    /// The run's settings (task, model, image shape).
    pub fn run_config(&self) -> &models::RunConfig {
        &self.app.run
    }

    /// Serves until SIGTERM or Ctrl-C, then finishes the requests in flight.
    pub fn run(self) -> Result<Summary, ServeError> {
        self.run_until(stop_signal())
    }

    /// Serves until `stop` completes, then stops accepting, lets the requests in flight
    /// finish (up to [`GRACE`]) and ends the batch thread.
    pub fn run_until<F>(self, stop: F) -> Result<Summary, ServeError>
    where
        F: Future<Output = ()> + Send + 'static,
    {
        let Server {
            runtime,
            listener,
            app,
            batch_thread,
            ..
        } = self;
        runtime.block_on(accept_until(listener, Arc::clone(&app), stop));
        runtime.shutdown_timeout(Duration::from_secs(1));
        let summary = Summary {
            requests: app.requests.load(Ordering::Relaxed),
            errors: app.errors.load(Ordering::Relaxed),
            batches: app.stats.batches.load(Ordering::Relaxed),
            images: app.stats.images.load(Ordering::Relaxed),
        };
        // The last handle to the batch queue goes with the app: the thread ends.
        drop(app);
        let _ = batch_thread.join();
        Ok(summary)
    }
}

/// A camera's frame must give the run's input: its size and channels.
fn check_camera(config: &ServeConfig, run: &models::RunConfig) -> Result<(), ServeError> {
    let Some(_) = &config.camera else {
        return Ok(());
    };
    let task = run.data.task;
    let frame = camera::Frame::of(task).map_err(|e| ServeError::Config(e.to_string()))?;
    let shape = [frame.channels, frame.size[0], frame.size[1]];
    if shape != run.model.image_shape {
        return Err(ServeError::Config(format!(
            "--camera: the {} frame gives {shape:?} images, the run reads {:?}",
            task.name(),
            run.model.image_shape
        )));
    }
    Ok(())
}

/// Tokio's worker threads: the cores, at most 4 (the batch thread and rayon's pool do the
/// heavy work).
fn worker_threads() -> usize {
    std::thread::available_parallelism().map_or(2, |n| n.get().clamp(1, 4))
}

/// SIGTERM or Ctrl-C (SIGINT).
async fn stop_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {},
        _ = term => {},
    }
}

/// Accepts connections until `stop`, then waits for the open ones to finish their requests.
async fn accept_until<F: Future<Output = ()>>(
    listener: tokio::net::TcpListener,
    app: Arc<App>,
    stop: F,
) {
    let routes = router(Arc::clone(&app));
    let graceful = GracefulShutdown::new();
    let connections = Arc::new(Semaphore::new(app.config.max_connections));
    let read_timeout = app.config.read_timeout;
    let mut stop = std::pin::pin!(stop);
    loop {
        let permit = tokio::select! {
            p = Arc::clone(&connections).acquire_owned() => p,
            () = &mut stop => break,
        };
        let Ok(permit) = permit else { break };
        let accepted = tokio::select! {
            a = listener.accept() => a,
            () = &mut stop => break,
        };
        let stream = match accepted {
            Ok((stream, _)) => stream,
            // Out of file descriptors, or a connection reset before it was accepted: wait a
            // little rather than spin.
            Err(_) => {
                tokio::time::sleep(Duration::from_millis(10)).await;
                continue;
            }
        };
        let _ = stream.set_nodelay(true);
        let service = TowerToHyperService::new(routes.clone());
        let connection = hyper::server::conn::http1::Builder::new()
            .timer(TokioTimer::new())
            .header_read_timeout(read_timeout)
            .max_buf_size(CONNECTION_BUFFER)
            .serve_connection(TokioIo::new(stream), service);
        let connection = graceful.watch(connection);
        tokio::spawn(async move {
            let _ = connection.await;
            drop(permit);
        });
    }
    drop(listener);
    let _ = tokio::time::timeout(GRACE, graceful.shutdown()).await;
}
