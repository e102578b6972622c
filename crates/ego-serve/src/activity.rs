//! What one connection is doing, for its idle timeout: how many requests are in
//! flight, counted from their headers to the last byte of their response's body (a
//! streamed answer is in flight while it streams), and since when it has had none.

use std::pin::Pin;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::task::{Context, Poll};
use std::time::{Duration, Instant};

use axum::body::{Body, Bytes};
use axum::response::Response;
use http_body::{Frame, SizeHint};

/// One connection's requests in flight.
#[derive(Debug)]
pub(crate) struct Activity {
    born: Instant,
    in_flight: AtomicUsize,
    /// When the connection last had none in flight, milliseconds after `born`.
    quiet_since_ms: AtomicU64,
}

impl Default for Activity {
    fn default() -> Self {
        Activity {
            born: Instant::now(),
            in_flight: AtomicUsize::new(0),
            quiet_since_ms: AtomicU64::new(0),
        }
    }
}

impl Activity {
    fn now_ms(&self) -> u64 {
        u64::try_from(self.born.elapsed().as_millis()).unwrap_or(u64::MAX)
    }

    /// A request begins; it ends when the returned guard is dropped.
    pub(crate) fn begin(self: &Arc<Self>) -> InFlight {
        self.in_flight.fetch_add(1, Ordering::SeqCst);
        InFlight(Arc::clone(self))
    }

    /// How long the connection has had no request in flight (zero while one is).
    pub(crate) fn idle(&self) -> Duration {
        if self.in_flight.load(Ordering::SeqCst) > 0 {
            return Duration::ZERO;
        }
        let quiet = self.quiet_since_ms.load(Ordering::SeqCst);
        Duration::from_millis(self.now_ms().saturating_sub(quiet))
    }
}

/// A request in flight (see [`Activity::begin`]).
#[derive(Debug)]
pub(crate) struct InFlight(Arc<Activity>);

impl InFlight {
    /// `response` with this request kept in flight until its body is sent or dropped.
    pub(crate) fn hold_until_sent(self, response: Response) -> Response {
        response.map(|body| {
            Body::new(HeldBody {
                body,
                _in_flight: self,
            })
        })
    }
}

impl Drop for InFlight {
    fn drop(&mut self) {
        let a = &self.0;
        // Stamped before the count falls: a reader that sees none in flight sees when.
        a.quiet_since_ms.store(a.now_ms(), Ordering::SeqCst);
        a.in_flight.fetch_sub(1, Ordering::SeqCst);
    }
}

/// A response body that holds its request in flight.
struct HeldBody {
    body: Body,
    _in_flight: InFlight,
}

impl http_body::Body for HeldBody {
    type Data = Bytes;
    type Error = axum::Error;

    fn poll_frame(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<Frame<Bytes>, axum::Error>>> {
        Pin::new(&mut self.body).poll_frame(cx)
    }

    fn is_end_stream(&self) -> bool {
        self.body.is_end_stream()
    }

    fn size_hint(&self) -> SizeHint {
        self.body.size_hint()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use http_body_util::BodyExt;

    #[test]
    fn a_request_is_in_flight_until_its_body_is_gone() {
        let a = Arc::new(Activity::default());
        std::thread::sleep(Duration::from_millis(30));
        assert!(
            a.idle() >= Duration::from_millis(30),
            "idle since it opened"
        );
        let response = a
            .begin()
            .hold_until_sent(Response::new(Body::from("answer")));
        assert_eq!(a.idle(), Duration::ZERO, "the body is not sent yet");
        let body = response.into_body();
        let bytes = tokio::runtime::Builder::new_current_thread()
            .build()
            .unwrap()
            .block_on(body.collect())
            .unwrap()
            .to_bytes();
        assert_eq!(&bytes[..], b"answer");
        assert!(
            a.idle() < Duration::from_millis(30),
            "quiet only since it was sent"
        );
        let two = (a.begin(), a.begin());
        drop(two.0);
        assert_eq!(a.idle(), Duration::ZERO, "one is still in flight");
        drop(two.1);
        std::thread::sleep(Duration::from_millis(20));
        assert!(a.idle() >= Duration::from_millis(20));
    }
}
