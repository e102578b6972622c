//! The engine's thread and the bounded queue in front of it.
//!
//! The engine answers one request at a time on its own thread. Requests wait in a queue of
//! `max_queue`; [`Queue::submit`] refuses one past that at once (the handler answers 503
//! with `Retry-After`), so a crowd of clients costs memory for the queue and no more.
//! Each job reports through its own channel: refused (a limit, a bad image), started,
//! the answer's pieces, done. A job whose client went away before it started is dropped
//! unrun; one whose client goes away while it runs stops at the next piece.

use std::panic::AssertUnwindSafe;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{SyncSender, TrySendError, sync_channel};
use std::time::Instant;

use ego_qwen3vl::{Engine, Error, GenerateOptions, Generation, Message, PromptLimits};
use tokio::sync::mpsc::{UnboundedReceiver, UnboundedSender, unbounded_channel};

/// What a job tells its handler, in this order: `Refused`, or `Started`, pieces, `Done`.
#[derive(Debug)]
pub(crate) enum Event {
    /// The request is past a limit or cannot be prepared; nothing was generated.
    Refused(Error),
    /// The prompt is prepared and generation began.
    Started,
    /// The next piece of the answer's text.
    Piece(String),
    /// The end: the whole answer, or why generation failed.
    Done(Result<Generation, Error>),
}

struct Job {
    messages: Vec<Message>,
    options: GenerateOptions,
    events: UnboundedSender<Event>,
}

/// Why [`Queue::submit`] did not take a job.
#[derive(Debug)]
pub(crate) enum Rejected {
    /// The queue is full: retry after this many seconds (the queue's expected wait).
    Full {
        /// `Retry-After`, seconds.
        retry_after_s: u64,
        /// The queue's length.
        queued: usize,
    },
    /// The engine's thread is gone.
    Stopped,
}

/// The handle the HTTP handlers submit through.
#[derive(Clone)]
pub(crate) struct Queue {
    jobs: SyncSender<Job>,
    /// Jobs submitted and not yet finished (the running one included).
    pending: Arc<AtomicUsize>,
    /// A running mean of a job's seconds, as f64 bits.
    mean_job_s: Arc<AtomicU64>,
    name: Arc<str>,
}

impl Queue {
    /// Starts the engine's thread with a queue of `capacity` waiting jobs.
    pub(crate) fn start(
        mut engine: Engine,
        limits: PromptLimits,
        capacity: usize,
    ) -> std::io::Result<Queue> {
        let (jobs, rx) = sync_channel::<Job>(capacity);
        let pending = Arc::new(AtomicUsize::new(0));
        let mean_job_s = Arc::new(AtomicU64::new(1.0f64.to_bits()));
        let name: Arc<str> = engine.name().into();
        let (p, m) = (pending.clone(), mean_job_s.clone());
        std::thread::Builder::new()
            .name("engine".into())
            .spawn(move || {
                for job in rx {
                    let t0 = Instant::now();
                    if !job.events.is_closed() {
                        run(&mut engine, &limits, job);
                    }
                    let s = t0.elapsed().as_secs_f64();
                    let old = f64::from_bits(m.load(Ordering::Relaxed));
                    m.store((0.8 * old + 0.2 * s).to_bits(), Ordering::Relaxed);
                    p.fetch_sub(1, Ordering::AcqRel);
                }
            })?;
        Ok(Queue {
            jobs,
            pending,
            mean_job_s,
            name,
        })
    }

    /// The served model's name.
    pub(crate) fn model(&self) -> &str {
        &self.name
    }

    /// Queues a job; its events arrive on the returned receiver.
    pub(crate) fn submit(
        &self,
        messages: Vec<Message>,
        options: GenerateOptions,
    ) -> Result<UnboundedReceiver<Event>, Rejected> {
        let (events, rx) = unbounded_channel();
        let queued = self.pending.fetch_add(1, Ordering::AcqRel);
        let job = Job {
            messages,
            options,
            events,
        };
        match self.jobs.try_send(job) {
            Ok(()) => Ok(rx),
            Err(e) => {
                self.pending.fetch_sub(1, Ordering::AcqRel);
                match e {
                    TrySendError::Full(_) => {
                        let mean = f64::from_bits(self.mean_job_s.load(Ordering::Relaxed));
                        let wait = (mean * queued as f64).ceil();
                        Err(Rejected::Full {
                            retry_after_s: if wait.is_finite() {
                                (wait as u64).clamp(1, 3600)
                            } else {
                                1
                            },
                            queued,
                        })
                    }
                    TrySendError::Disconnected(_) => Err(Rejected::Stopped),
                }
            }
        }
    }
}

/// Runs one job, reporting through its channel. A panic in the engine is reported as the
/// job's failure and the thread goes on with the next job.
fn run(engine: &mut Engine, limits: &PromptLimits, job: Job) {
    let events = job.events;
    let outcome = std::panic::catch_unwind(AssertUnwindSafe(|| {
        let t0 = Instant::now();
        let prompt = match engine.prepare_within(&job.messages, limits).and_then(|p| {
            engine
                .check_positions(&p, job.options.max_new_tokens)
                .map(|()| p)
        }) {
            Ok(p) => p,
            Err(e) => return Some(Event::Refused(e)),
        };
        let prepare_ms = t0.elapsed().as_secs_f64() * 1e3;
        if events.send(Event::Started).is_err() {
            return None;
        }
        let result = engine
            .generate_prompt_streaming(&prompt, &job.options, &mut |piece| {
                events.send(Event::Piece(piece.to_string())).is_ok()
            })
            .map(|mut g| {
                g.timings.prepare_ms += prepare_ms;
                g
            });
        Some(Event::Done(result))
    }));
    let last = match outcome {
        Ok(Some(event)) => event,
        Ok(None) => return,
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(ToString::to_string)
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "a panic".into());
            tracing::error!(%what, "the engine panicked on a request");
            Event::Done(Err(Error::Request(format!("the engine failed: {what}"))))
        }
    };
    // The client may have gone; there is no one else to tell.
    let _ = events.send(last);
}
