//! The HTTP interface: `POST /predict`, `GET /health`, `GET /info`, and a JSON 404/405 for
//! anything else.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use axum::body::Body;
use axum::extract::{Request, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use http_body_util::BodyExt;
use tokio::sync::Semaphore;

use crate::batcher::{BatchStats, Batcher};
use crate::config::ServeConfig;
use crate::error::RequestError;
use crate::response::{self, Answer};
use crate::{decode_image, request};

/// What every request shares.
pub struct App {
    /// The run's settings (task world, DoF names, DMP step, model).
    pub run: models::RunConfig,
    /// The run folder, if the server loaded it from one.
    pub run_path: Option<std::path::PathBuf>,
    /// The server's settings.
    pub config: ServeConfig,
    /// Where images go to be predicted.
    pub batcher: Batcher,
    /// Bodies being read and decoded at once (`max_in_flight`).
    pub in_flight: Semaphore,
    /// What the batches did.
    pub stats: Arc<BatchStats>,
    /// `POST /predict` requests answered.
    pub requests: AtomicU64,
    /// Of which refused or failed.
    pub errors: AtomicU64,
}

/// The router over `app`.
pub fn router(app: Arc<App>) -> Router {
    Router::new()
        .route("/predict", post(predict).fallback(not_allowed))
        .route("/health", get(health).fallback(not_allowed))
        .route("/info", get(info).fallback(not_allowed))
        .fallback(not_found)
        .with_state(app)
}

async fn not_found(request: Request) -> RequestError {
    RequestError::new(
        StatusCode::NOT_FOUND,
        format!(
            "no such path: {} (this server answers POST /predict, GET /health and GET /info)",
            request.uri().path()
        ),
    )
}

async fn not_allowed(request: Request) -> RequestError {
    RequestError::new(
        StatusCode::METHOD_NOT_ALLOWED,
        format!(
            "{} {}: not allowed (POST /predict, GET /health, GET /info)",
            request.method(),
            request.uri().path()
        ),
    )
}

async fn health() -> Json<serde_json::Value> {
    Json(serde_json::json!({"status": "ok"}))
}

async fn info(State(app): State<Arc<App>>) -> Json<serde_json::Value> {
    Json(info_json(&app))
}

/// `GET /info`: the run, the server's settings and what it has done so far.
pub fn info_json(app: &App) -> serde_json::Value {
    let run = &app.run;
    let m = &run.model;
    let c = &app.config;
    let stats = &app.stats;
    let (batches, images) = (
        stats.batches.load(Ordering::Relaxed),
        stats.images.load(Ordering::Relaxed),
    );
    serde_json::json!({
        "format": "dsdnet-serve",
        "version": env!("CARGO_PKG_VERSION"),
        "run": {
            "path": app.run_path,
            "task": run.data.task.name(),
            "model": m.kind.name(),
            "preset": <&str>::from(m.preset),
            "image_shape": m.image_shape,
            "segments": m.segments,
            "dofs": run.data.dof_names,
            "dt": m.dmp.dt,
            "dmp": m.dmp,
            "generator": run.generator,
        },
        "server": {
            "max_batch": c.max_batch,
            "max_wait_ms": response::ms(c.max_wait),
            "max_body": c.max_body,
            "read_timeout_ms": response::ms(c.read_timeout),
            "max_queue": c.max_queue,
        },
        "stats": {
            "requests": app.requests.load(Ordering::Relaxed),
            "errors": app.errors.load(Ordering::Relaxed),
            "batches": batches,
            "images": images,
            "largest_batch": stats.largest.load(Ordering::Relaxed),
            "mean_batch": if batches == 0 { 0.0 } else { images as f64 / batches as f64 },
        },
    })
}

async fn predict(State(app): State<Arc<App>>, request: Request) -> Response {
    app.requests.fetch_add(1, Ordering::Relaxed);
    match answer(&app, request).await {
        Ok(a) => json_response(&a),
        Err(e) => {
            app.errors.fetch_add(1, Ordering::Relaxed);
            e.into_response()
        }
    }
}

/// The answer as JSON, written into a buffer sized for it at once (a motion is thousands of
/// numbers: growing the buffer as they are written copied it again and again).
fn json_response(answer: &Answer) -> Response {
    let rows = [
        &answer.motion.position,
        &answer.motion.velocity,
        &answer.motion.acceleration,
    ];
    let numbers: usize = rows
        .iter()
        .filter_map(|r| r.as_ref())
        .map(|r| r.values.len())
        .sum();
    let weights: usize = answer
        .segments
        .iter()
        .map(|s| s.w.len() * s.w.first().map_or(0, Vec::len))
        .sum();
    let mut body = Vec::with_capacity(1024 + 24 * (numbers + weights));
    match serde_json::to_writer(&mut body, answer) {
        Ok(()) => ([(header::CONTENT_TYPE, "application/json")], body).into_response(),
        Err(e) => RequestError::new(
            StatusCode::INTERNAL_SERVER_ERROR,
            format!("the answer could not be written: {e}"),
        )
        .into_response(),
    }
}

/// One `POST /predict`: the body within its limits, the image and options checked, the
/// prediction from the next batch, the motion made as the options say.
async fn answer(app: &App, request: Request) -> Result<Answer, RequestError> {
    let (parts, body) = request.into_parts();
    let limit = app.config.max_body;
    let declared = declared_length(&parts.headers, limit)?;
    let _slot = app
        .in_flight
        .acquire()
        .await
        .map_err(|_| RequestError::unavailable("the server is stopping"))?;
    let arriving = app.batcher.arriving();
    let bytes = read_body(body, limit, declared, app.config.read_timeout).await?;
    let read = Instant::now();
    let incoming = request::read(&parts.headers, parts.uri.query(), bytes)?;
    let with_rows = incoming.options.motion;
    let plan = incoming
        .options
        .plan(&app.run.data.world, app.run.model.dmp.dt)?;
    let image = match &app.config.camera {
        None => decode_image(&incoming.image, app.run.model.image_shape)?,
        Some(calib) => photo_input(app, calib, &incoming.image)?,
    };
    drop(incoming);
    drop(_slot);
    let batched = app.batcher.predict(image, arriving).await?;
    let executing = Instant::now();
    let pred = &batched.prediction;
    let dofs = &app.run.data.dof_names;
    let motion = match plan {
        None => response::offline(pred, dofs, app.run.model.dmp.dt, with_rows),
        Some((options, dt)) => {
            let run = dmp::execute(&pred.segments, pred.count, &options, dt)
                .map_err(|e| RequestError::unprocessable(format!("executing the motion: {e}")))?;
            response::executed(&run, options.joining.name(), dofs, with_rows)
        }
    };
    Ok(Answer {
        count: pred.count,
        segments: response::segments(pred),
        timing: response::timing(&batched, executing.elapsed(), read.elapsed()),
        motion,
    })
}

/// The network input of a photograph taken by the camera calibrated in `calib`.
fn photo_input(
    app: &App,
    calib: &camera::Calibration,
    bytes: &[u8],
) -> Result<tasks::Image, RequestError> {
    let photo = crate::image_input::decode_photo(bytes, calib.image_size)?;
    let input = camera::network_input_for(&photo, calib, app.run.data.task, &app.run.data.world)
        .map_err(|e| RequestError::unprocessable(format!("the photograph: {e}")))?;
    let shape = [input.channels, input.height, input.width];
    if shape != app.run.model.image_shape {
        return Err(RequestError::unprocessable(format!(
            "the photograph's frame gives {shape:?} images, the run reads {:?}",
            app.run.model.image_shape
        )));
    }
    Ok(input)
}

/// The body's declared length, refused at once when it is over the limit.
fn declared_length(headers: &HeaderMap, limit: usize) -> Result<Option<usize>, RequestError> {
    let Some(value) = headers.get(header::CONTENT_LENGTH) else {
        return Ok(None);
    };
    let length: u64 = value
        .to_str()
        .ok()
        .and_then(|v| v.trim().parse().ok())
        .ok_or_else(|| RequestError::bad_request("Content-Length is not a number"))?;
    if length > limit as u64 {
        return Err(too_large(length, limit));
    }
    Ok(Some(length as usize))
}

fn too_large(length: u64, limit: usize) -> RequestError {
    RequestError::new(
        StatusCode::PAYLOAD_TOO_LARGE,
        format!(
            "the body is {length} bytes or more, over the server's limit of {limit} (--max-body)"
        ),
    )
}

/// Reads the body, at most `limit` bytes, within `timeout`.
async fn read_body(
    body: Body,
    limit: usize,
    declared: Option<usize>,
    timeout: Duration,
) -> Result<Vec<u8>, RequestError> {
    let collect = async move {
        let mut body = body;
        let mut bytes = Vec::with_capacity(declared.unwrap_or(0));
        while let Some(frame) = body.frame().await {
            let frame = frame.map_err(|e| {
                RequestError::bad_request(format!("the body could not be read: {e}"))
            })?;
            if let Ok(data) = frame.into_data() {
                if bytes.len() + data.len() > limit {
                    return Err(too_large((bytes.len() + data.len()) as u64, limit));
                }
                bytes.extend_from_slice(&data);
            }
        }
        Ok(bytes)
    };
    tokio::time::timeout(timeout, collect).await.map_err(|_| {
        RequestError::new(
            StatusCode::REQUEST_TIMEOUT,
            format!(
                "the body took longer than {} ms to arrive (--read-timeout-ms)",
                timeout.as_millis()
            ),
        )
    })?
}
