//! `dsdnet serve`: a trained run behind HTTP (`POST /predict`, `GET /health`, `GET /info`),
//! concurrent requests batched through one predictor (docs/serve.md).

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::Result;
use clap::Args;

/// The flags of `dsdnet serve`.
#[derive(Args)]
#[command(args_override_self = true)]
pub struct ServeArgs {
    /// Run folder (from `dsdnet train`).
    #[arg(long)]
    run: PathBuf,
    /// Address to listen on (port 0: any free port; the first line printed tells which).
    #[arg(long, default_value = "127.0.0.1:8080")]
    addr: SocketAddr,
    /// The most images predicted in one batch.
    #[arg(long, default_value_t = 32)]
    max_batch: usize,
    /// The longest a batch waits for requests already being read (ms); one client alone
    /// never waits.
    #[arg(long, default_value_t = 2)]
    max_wait_ms: u64,
    /// The largest request body in bytes (larger: 413).
    #[arg(long, default_value_t = 4 << 20)]
    max_body: usize,
    /// The longest a client may take to send its request's head, then its body (ms).
    #[arg(long, default_value_t = 10_000)]
    read_timeout_ms: u64,
    /// Connections open at once (more wait in the system's backlog).
    #[arg(long, default_value_t = 512)]
    max_connections: usize,
    /// Request bodies read and decoded at once.
    #[arg(long, default_value_t = 64)]
    max_in_flight: usize,
    /// Images waiting for a batch; beyond it a request gets 503.
    #[arg(long, default_value_t = 1024)]
    max_queue: usize,
    /// The camera's calibration (camera.json, docs/sim.md): each request's image is then a
    /// photograph of its size, rectified onto the task's frame (and for cutting segmented)
    /// before the network reads it, as `dsdnet predict --camera`.
    #[arg(long)]
    camera: Option<PathBuf>,
    /// Where the network runs: cpu (burn flex), wgpu or tch (a build with that feature).
    #[arg(long, value_parser = crate::values::names::<models::Backend>(), default_value = "cpu")]
    device: models::Backend,
}

impl ServeArgs {
    fn config(&self) -> Result<serve::ServeConfig> {
        let camera = self
            .camera
            .as_deref()
            .map(camera::Calibration::load)
            .transpose()?;
        Ok(serve::ServeConfig {
            addr: self.addr,
            max_batch: self.max_batch,
            max_wait: Duration::from_millis(self.max_wait_ms),
            max_body: self.max_body,
            read_timeout: Duration::from_millis(self.read_timeout_ms),
            max_connections: self.max_connections,
            max_in_flight: self.max_in_flight,
            max_queue: self.max_queue,
            camera,
        })
    }
}

/// `dsdnet serve`: listens until SIGTERM or Ctrl-C, then finishes the requests in flight.
pub fn run(args: ServeArgs) -> Result<()> {
    // Server::load checks the settings before it loads the run.
    let config = args.config()?;
    let server = serve::Server::load(&args.run, args.device, config)?;
    let run = server.run_config();
    say!(
        "listening on http://{} ({}: {} {} on {}, images {:?}; POST /predict, GET /health, GET /info)",
        server.local_addr(),
        args.run.display(),
        run.model.kind.name(),
        <&str>::from(run.model.preset),
        run.data.task.name(),
        run.model.image_shape,
    );
    let summary = server.run()?;
    say!(
        "stopped: {} request(s), {} refused or failed, {} image(s) in {} batch(es)",
        summary.requests,
        summary.errors,
        summary.images,
        summary.batches
    );
    Ok(())
}
