//! One thread owns the predictor and runs the batches: every image waiting when a batch
//! starts joins it (up to the batch size), and a batch waits up to the configured time for
//! requests already being read, never for requests that may or may not come.

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::Arc;
use std::time::{Duration, Instant};

use models::{Prediction, Predictor};
use tokio::sync::oneshot;

use crate::error::RequestError;

/// A prediction and how it was made.
pub struct Batched {
    /// The predicted segments and their offline roll-out.
    pub prediction: Prediction,
    /// Images in the batch it ran in.
    pub batch: usize,
    /// Time from entering the queue to the start of its batch.
    pub queued: Duration,
    /// The batch's forward pass and roll-outs.
    pub predict: Duration,
}

/// A request's image on its way to a batch.
struct Job {
    image: tasks::Image,
    enqueued: Instant,
    reply: oneshot::Sender<Result<Batched, String>>,
}

/// What the batches did, for `GET /info` and the summary at shutdown.
#[derive(Default, Debug)]
pub struct BatchStats {
    /// Batches run.
    pub batches: AtomicU64,
    /// Images predicted.
    pub images: AtomicU64,
    /// The largest batch.
    pub largest: AtomicUsize,
}

impl BatchStats {
    /// Batches and images so far.
    pub fn snapshot(&self) -> (u64, u64) {
        (
            self.batches.load(Ordering::Relaxed),
            self.images.load(Ordering::Relaxed),
        )
    }
}

/// The handle requests submit images through; dropping every handle ends the thread.
#[derive(Clone)]
pub struct Batcher {
    queue: SyncSender<Job>,
    /// Requests reading or decoding their image: a batch waits for them (up to the wait).
    arriving: Arc<AtomicUsize>,
    max_queue: usize,
}

/// Counts a request as arriving until it is queued or fails.
pub struct Arriving(Arc<AtomicUsize>);

impl Drop for Arriving {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::SeqCst);
    }
}

impl Batcher {
    /// Starts the batch thread, which owns `predictor`; returns the handle and the thread.
    pub fn start(
        predictor: Predictor,
        max_batch: usize,
        max_wait: Duration,
        max_queue: usize,
        stats: Arc<BatchStats>,
    ) -> std::io::Result<(Batcher, std::thread::JoinHandle<()>)> {
        let (queue, jobs) = sync_channel(max_queue);
        let arriving = Arc::new(AtomicUsize::new(0));
        let worker = Worker {
            predictor,
            jobs,
            arriving: Arc::clone(&arriving),
            max_batch,
            max_wait,
            stats,
        };
        let thread = std::thread::Builder::new()
            .name("dsdnet-batches".into())
            .spawn(move || worker.run())?;
        let batcher = Batcher {
            queue,
            arriving,
            max_queue,
        };
        Ok((batcher, thread))
    }

    /// Marks a request as arriving (its image is being read): a batch starting now waits for
    /// it, up to the wait.
    pub fn arriving(&self) -> Arriving {
        self.arriving.fetch_add(1, Ordering::SeqCst);
        Arriving(Arc::clone(&self.arriving))
    }

    /// Queues `image` for the next batch and waits for its prediction. A full queue is a 503
    /// at once: the caller retries later instead of the server holding ever more images.
    pub async fn predict(
        &self,
        image: tasks::Image,
        arriving: Arriving,
    ) -> Result<Batched, RequestError> {
        let (reply, answer) = oneshot::channel();
        let job = Job {
            image,
            enqueued: Instant::now(),
            reply,
        };
        let sent = self.queue.try_send(job);
        drop(arriving);
        sent.map_err(|e| match e {
            TrySendError::Full(_) => RequestError::unavailable(format!(
                "the server is busy: {} images wait for a batch (retry later)",
                self.max_queue
            )),
            TrySendError::Disconnected(_) => RequestError::unavailable("the server is stopping"),
        })?;
        answer
            .await
            .map_err(|_| RequestError::unavailable("the server is stopping"))?
            .map_err(|e| {
                RequestError::new(
                    axum::http::StatusCode::INTERNAL_SERVER_ERROR,
                    format!("prediction failed: {e}"),
                )
            })
    }
}

/// The batch thread's state.
struct Worker {
    predictor: Predictor,
    jobs: Receiver<Job>,
    arriving: Arc<AtomicUsize>,
    max_batch: usize,
    max_wait: Duration,
    stats: Arc<BatchStats>,
}

impl Worker {
    /// Runs batches until every handle is dropped and the queue is empty.
    fn run(self) {
        // Batch after batch allocates the same large buffers: keep them instead of handing
        // them back to the system each time (models::Predictor::predict_batch).
        limits::keep_freed_memory();
        while let Ok(first) = self.jobs.recv() {
            let jobs = self.gather(first);
            self.run_batch(jobs);
        }
    }

    /// The batch that starts with `first`: what is queued now, then what arrives while
    /// requests are still being read, until the batch is full or the wait is over.
    fn gather(&self, first: Job) -> Vec<Job> {
        let mut jobs = vec![first];
        let deadline = Instant::now() + self.max_wait;
        loop {
            while jobs.len() < self.max_batch {
                match self.jobs.try_recv() {
                    Ok(job) => jobs.push(job),
                    Err(_) => break,
                }
            }
            let now = Instant::now();
            let waiting = self.arriving.load(Ordering::SeqCst) > 0;
            if jobs.len() >= self.max_batch || !waiting || now >= deadline {
                return jobs;
            }
            let slice = (deadline - now).min(Duration::from_micros(200));
            match self.jobs.recv_timeout(slice) {
                Ok(job) => jobs.push(job),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => return jobs,
            }
        }
    }

    fn run_batch(&self, jobs: Vec<Job>) {
        let start = Instant::now();
        let (images, replies): (Vec<_>, Vec<_>) = jobs
            .into_iter()
            .map(|j| (j.image, (j.reply, start.duration_since(j.enqueued))))
            .unzip();
        let result = predict_split(&self.predictor, &images);
        let predict = start.elapsed();
        let batch = images.len();
        self.stats.batches.fetch_add(1, Ordering::Relaxed);
        self.stats.images.fetch_add(batch as u64, Ordering::Relaxed);
        self.stats.largest.fetch_max(batch, Ordering::Relaxed);
        match result {
            Ok(predictions) => {
                for ((reply, queued), prediction) in replies.into_iter().zip(predictions) {
                    // A client that hung up no longer waits for its answer.
                    let _ = reply.send(Ok(Batched {
                        prediction,
                        batch,
                        queued,
                        predict,
                    }));
                }
            }
            Err(e) => {
                for (reply, _) in replies {
                    let _ = reply.send(Err(e.to_string()));
                }
            }
        }
    }
}

/// The smallest batch split in two: below it one forward pass is quicker than two halves.
const SPLIT_FROM: usize = 8;

/// Predicts `images` in two halves side by side (rayon) once the batch is large enough for
/// both to pay; the batched predictor would otherwise run a batch of up to 16 as one forward
/// pass on one thread (`models::PREDICT_PASS`), and under 32 clients the batches are about 16
/// images (docs/serve.md, "Batches"). The split depends only on the batch's size, never on
/// the thread count.
fn predict_split(
    predictor: &Predictor,
    images: &[tasks::Image],
) -> models::Result<Vec<Prediction>> {
    if images.len() < SPLIT_FROM || images.len() > models::PREDICT_PASS {
        return predictor.predict_batch(images);
    }
    let (a, b) = images.split_at(images.len().div_ceil(2));
    let (a, b) = rayon::join(|| predictor.predict_batch(a), || predictor.predict_batch(b));
    let mut all = a?;
    all.extend(b?);
    Ok(all)
}
