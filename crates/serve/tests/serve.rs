//! A server on a free loopback port with a tiny trained run: predictions equal the library's,
//! concurrent requests share batches and get the same answers, bad requests get one 4xx each
//! and never stop the server, slow clients time out, and a stop lets a request in flight
//! finish.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use models::{CountHead, ModelConfig, ModelKind, Predictor, Preset, RunMode, TrainConfig};
use tasks::TaskKind;

/// A 1-epoch run on 24 cutting scenes, and the scenes' images as PNG.
struct Fixture {
    _dir: tempfile::TempDir,
    run: std::path::PathBuf,
    images: Vec<tasks::Image>,
    pngs: Vec<Vec<u8>>,
}

fn fixture() -> &'static Fixture {
    static FIXTURE: OnceLock<Fixture> = OnceLock::new();
    FIXTURE.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let data_dir = dir.path().join("data");
        let spec = datasets::DatasetSpec::paper(TaskKind::Cutting, 24, 4);
        let data = datasets::generate(&spec, &|| {}).unwrap();
        data.save(&data_dir, &[], true).unwrap();
        let model = ModelConfig::for_dataset(
            data.manifest(),
            ModelKind::Dsdnet,
            Preset::Compact,
            CountHead::Classify,
        )
        .unwrap();
        let config = TrainConfig {
            epochs: 1,
            batch_size: 8,
            ..TrainConfig::for_preset(Preset::Compact)
        };
        let run = dir.path().join("run");
        training::train(
            &data,
            &data_dir,
            &model,
            &config,
            &run,
            RunMode::New,
            &training::Quiet,
        )
        .unwrap();
        let images: Vec<tasks::Image> = (0..8).map(|i| data.image_of(i)).collect();
        let pngs = images
            .iter()
            .map(|i| tasks::raster::image_png(i).unwrap())
            .collect();
        Fixture {
            _dir: dir,
            run,
            images,
            pngs,
        }
    })
}

/// A running server and the way to stop it.
struct Running {
    addr: SocketAddr,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<Result<serve::Summary, serve::ServeError>>>,
}

impl Running {
    fn start(config: serve::ServeConfig) -> Running {
        let config = serve::ServeConfig {
            addr: "127.0.0.1:0".parse().unwrap(),
            ..config
        };
        let predictor = Predictor::load(&fixture().run).unwrap();
        let server = serve::Server::bind(predictor, Some(fixture().run.clone()), config).unwrap();
        let addr = server.local_addr();
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let thread = std::thread::spawn(move || {
            server.run_until(async {
                let _ = stopped.await;
            })
        });
        Running {
            addr,
            stop: Some(stop),
            thread: Some(thread),
        }
    }

    fn stop(&mut self) -> serve::Summary {
        let _ = self.stop.take().unwrap().send(());
        self.thread.take().unwrap().join().unwrap().unwrap()
    }
}

/// Sends raw bytes and reads the whole answer (`Connection: close`): status and JSON body.
fn exchange(addr: SocketAddr, request: &[u8]) -> (u16, serde_json::Value) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    s.write_all(request).unwrap();
    read_answer(&mut s)
}

fn read_answer(s: &mut TcpStream) -> (u16, serde_json::Value) {
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).unwrap();
    let text = String::from_utf8_lossy(&raw);
    let status = text
        .split(' ')
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    let body = text.split("\r\n\r\n").nth(1).unwrap_or("");
    (
        status,
        serde_json::from_str(body).unwrap_or(serde_json::Value::Null),
    )
}

fn post(addr: SocketAddr, path: &str, content_type: &str, body: &[u8]) -> (u16, serde_json::Value) {
    let mut request = format!(
        "POST {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\nContent-Type: {content_type}\r\nContent-Length: {}\r\n\r\n",
        body.len()
    )
    .into_bytes();
    request.extend_from_slice(body);
    exchange(addr, &request)
}

fn get(addr: SocketAddr, path: &str) -> (u16, serde_json::Value) {
    exchange(
        addr,
        format!("GET {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n").as_bytes(),
    )
}

fn goals(answer: &serde_json::Value) -> Vec<f64> {
    answer["segments"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|s| {
            s["goal"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
        })
        .collect()
}

#[test]
fn predictions_are_the_librarys_and_concurrent_ones_share_batches() {
    let f = fixture();
    let mut server = Running::start(serve::ServeConfig::default());
    let addr = server.addr;
    assert_eq!(
        get(addr, "/health"),
        (200, serde_json::json!({"status": "ok"}))
    );
    let (status, info) = get(addr, "/info");
    assert_eq!(status, 200);
    assert_eq!(info["run"]["task"], "cutting");
    assert_eq!(info["run"]["image_shape"], serde_json::json!([1, 100, 100]));

    let predictor = Predictor::load(&f.run).unwrap();
    let local = predictor.predict(&f.images[0]).unwrap();
    let (status, answer) = post(addr, "/predict", "image/png", &f.pngs[0]);
    assert_eq!(status, 200, "{answer}");
    assert_eq!(answer["count"], local.count);
    assert_eq!(answer["motion"]["steps"], local.motion.steps());
    let first_row: Vec<f64> = answer["motion"]["position"][0]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(first_row, local.motion.positions().row(0));

    // Stop joining through a JSON body: the executor's motion.
    use base64::Engine;
    let body = serde_json::json!({
        "image": base64::engine::general_purpose::STANDARD.encode(&f.pngs[0]),
        "joining": "stop",
    });
    let (status, stop) = post(
        addr,
        "/predict",
        "application/json",
        body.to_string().as_bytes(),
    );
    assert_eq!(status, 200, "{stop}");
    let run = dmp::execute(
        &local.segments,
        local.count,
        &dmp::ExecutorConfig::stop(),
        predictor.run.model.dmp.dt,
    )
    .unwrap();
    assert_eq!(stop["motion"]["joining"], "stop");
    assert_eq!(stop["motion"]["steps"], run.steps());

    // 24 clients at once: every answer is the one the image gets alone, up to the order of
    // the float sums, which depends on the batch's size (docs/serve.md, "Batches").
    let alone: Vec<Vec<f64>> = (0..f.pngs.len())
        .map(|i| goals(&post(addr, "/predict?motion=false", "image/png", &f.pngs[i]).1))
        .collect();
    let threads: Vec<_> = (0..24)
        .map(|k| {
            let png = f.pngs[k % f.pngs.len()].clone();
            std::thread::spawn(move || post(addr, "/predict?motion=false", "image/png", &png))
        })
        .collect();
    for (k, t) in threads.into_iter().enumerate() {
        let (status, answer) = t.join().unwrap();
        assert_eq!(status, 200, "{answer}");
        let (got, want) = (goals(&answer), &alone[k % f.pngs.len()]);
        assert_eq!(got.len(), want.len(), "client {k}");
        for (a, b) in got.iter().zip(want) {
            assert!((a - b).abs() < 1e-6, "client {k}: {a} against {b} alone");
        }
    }
    let (_, info) = get(addr, "/info");
    assert!(
        info["stats"]["largest_batch"].as_u64().unwrap() > 1,
        "{}",
        info["stats"]
    );
    let summary = server.stop();
    assert_eq!(summary.errors, 0);
    assert!(summary.images >= 24 + 8 + 2);
}

#[test]
fn bad_requests_get_one_message_each_and_the_server_goes_on() {
    let f = fixture();
    let config = serve::ServeConfig {
        max_body: 64 << 10,
        read_timeout: Duration::from_millis(300),
        ..Default::default()
    };
    let mut server = Running::start(config);
    let addr = server.addr;
    let small = tasks::Image {
        channels: 1,
        height: 10,
        width: 12,
        data: vec![0; 120],
    };
    let small = tasks::raster::image_png(&small).unwrap();
    let cases: Vec<(&str, &str, Vec<u8>, u16, &str)> = vec![
        (
            "/predict",
            "image/png",
            vec![7; 70 << 10],
            413,
            "over the server's limit",
        ),
        (
            "/predict",
            "image/png",
            small,
            422,
            "the image is 12x10 pixels, the run reads 100x100",
        ),
        (
            "/predict",
            "image/png",
            b"GIF89a..".to_vec(),
            415,
            "the image is GIF",
        ),
        (
            "/predict",
            "application/octet-stream",
            b"hello".to_vec(),
            415,
            "not a PNG or JPEG",
        ),
        (
            "/predict",
            "application/json",
            b"{\"image\": 3".to_vec(),
            400,
            "JSON body",
        ),
        (
            "/predict",
            "application/json",
            b"{\"image\": \"AA==\", \"fast\": 1}".to_vec(),
            400,
            "unknown option `fast`",
        ),
        (
            "/predict?joining=jump",
            "image/png",
            f.pngs[0].clone(),
            422,
            "unknown joining 'jump'",
        ),
        (
            "/predict?speed=2",
            "image/png",
            f.pngs[0].clone(),
            400,
            "unknown option `speed`",
        ),
        (
            "/predict?joining=stop&rate=0",
            "image/png",
            f.pngs[0].clone(),
            422,
            "rate must be 1 to 100000",
        ),
        (
            "/predict",
            "text/plain",
            b"x".to_vec(),
            415,
            "Content-Type text/plain",
        ),
        ("/nowhere", "image/png", b"x".to_vec(), 404, "no such path"),
    ];
    for (path, kind, body, code, text) in cases {
        let (status, answer) = post(addr, path, kind, &body);
        assert_eq!(status, code, "{path} {kind}: {answer}");
        let message = answer["error"].as_str().unwrap_or_default();
        assert!(message.contains(text), "{path} {kind}: {message}");
        assert_eq!(answer["status"], code);
    }

    // A body that stops arriving: 408 after the read timeout.
    let mut slow = TcpStream::connect(addr).unwrap();
    slow.set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    slow.write_all(b"POST /predict HTTP/1.1\r\nHost: x\r\nContent-Length: 1000\r\n\r\nabc")
        .unwrap();
    let start = Instant::now();
    let (status, answer) = read_answer(&mut slow);
    assert_eq!(status, 408, "{answer}");
    assert!(start.elapsed() < Duration::from_secs(5));
    // A head that never ends: the connection is closed after the timeout.
    let mut stalled = TcpStream::connect(addr).unwrap();
    stalled
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    stalled
        .write_all(b"POST /predict HTTP/1.1\r\nHost: x\r\n")
        .unwrap();
    let start = Instant::now();
    let mut rest = Vec::new();
    let _ = stalled.read_to_end(&mut rest);
    assert!(start.elapsed() < Duration::from_secs(5));
    // A declared length over the limit is refused before the body is sent.
    let (status, _) = exchange(
        addr,
        b"POST /predict HTTP/1.1\r\nHost: x\r\nConnection: close\r\nContent-Length: 999999999\r\n\r\n",
    );
    assert_eq!(status, 413);

    let (status, _) = post(addr, "/predict", "image/png", &f.pngs[1]);
    assert_eq!(status, 200);
    let summary = server.stop();
    // Every case but the 404 was a POST /predict; all failed but the last.
    assert_eq!((summary.requests, summary.errors), (13, 12), "{summary:?}");
}

#[test]
fn a_stop_lets_the_request_in_flight_finish() {
    let f = fixture();
    let mut server = Running::start(serve::ServeConfig::default());
    let png = &f.pngs[2];
    let mut s = TcpStream::connect(server.addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    let head = format!(
        "POST /predict HTTP/1.1\r\nHost: x\r\nConnection: close\r\nContent-Type: image/png\r\nContent-Length: {}\r\n\r\n",
        png.len()
    );
    s.write_all(head.as_bytes()).unwrap();
    s.write_all(&png[..png.len() / 2]).unwrap();
    std::thread::sleep(Duration::from_millis(100));
    let stopping = {
        let stop = server.stop.take().unwrap();
        let thread = server.thread.take().unwrap();
        std::thread::spawn(move || {
            let _ = stop.send(());
            thread.join().unwrap().unwrap()
        })
    };
    std::thread::sleep(Duration::from_millis(200));
    s.write_all(&png[png.len() / 2..]).unwrap();
    let (status, answer) = read_answer(&mut s);
    assert_eq!(status, 200, "{answer}");
    let summary = stopping.join().unwrap();
    assert_eq!(summary.requests, 1);
    assert!(TcpStream::connect_timeout(&server.addr, Duration::from_secs(1)).is_err());
}
