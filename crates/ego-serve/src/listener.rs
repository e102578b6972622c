//! The accept loop: at most `max_connections` connections at once (the loop stops
//! accepting while they are all taken, so further clients wait in the kernel's queue
//! rather than costing the server memory), each served by hyper with a header read
//! timeout, a header size limit, an idle timeout and a lifetime.
//!
//! hyper's header read timeout covers HTTP/1 only: an HTTP/2 connection that answers
//! the server's pings but sends no request, or one whose stream never takes its
//! response (a flow-control window of 0), would keep its slot for ever. So every
//! connection counts its requests in flight, a response's body included
//! (`crate::activity`). One with none for `header_timeout` is asked to close and dropped
//! `header_timeout` later if it has not; one past its lifetime is asked to close and
//! dropped `connection_lifetime` later.

use std::sync::Arc;
use std::time::{Duration, Instant};

use axum::Router;
use hyper::body::Incoming;
use hyper_util::rt::{TokioExecutor, TokioIo, TokioTimer};
use hyper_util::server::conn::auto;
use tokio::net::TcpListener;
use tokio::sync::Semaphore;
use tower::ServiceExt;

use crate::activity::Activity;
use crate::config::{MAX_HEADER_BYTES, ServeConfig};

fn builder(config: &ServeConfig) -> auto::Builder<TokioExecutor> {
    let mut b = auto::Builder::new(TokioExecutor::new());
    b.http1()
        .timer(TokioTimer::new())
        .header_read_timeout(config.header_timeout)
        .max_buf_size(MAX_HEADER_BYTES)
        .keep_alive(true);
    b.http2()
        .timer(TokioTimer::new())
        .max_concurrent_streams(8)
        .max_header_list_size(MAX_HEADER_BYTES as u32)
        .keep_alive_interval(Some(Duration::from_secs(20)))
        .keep_alive_timeout(Duration::from_secs(20));
    b
}

/// When a connection is asked to close: once it is `lifetime` old, or has had no
/// request in flight for `idle`. Polls a few times per `idle`. The answer is how long
/// it may take to close after that: an idle one has nothing in flight to finish (HTTP/2's
/// graceful close waits for the client's answer to a ping, which it may never send), an
/// old one may finish its requests.
async fn time_to_close(activity: &Activity, idle: Duration, lifetime: Duration) -> Duration {
    let born = Instant::now();
    let every = (idle / 4).clamp(Duration::from_millis(10), Duration::from_secs(1));
    loop {
        if activity.idle() >= idle {
            return idle;
        }
        if born.elapsed() >= lifetime {
            return lifetime;
        }
        tokio::time::sleep(every).await;
    }
}

/// Serves `router` on `listener` until the process ends.
pub(crate) async fn accept_loop(listener: TcpListener, router: Router, config: ServeConfig) {
    let builder = Arc::new(builder(&config));
    let slots = Arc::new(Semaphore::new(config.max_connections.max(1)));
    let (idle, lifetime) = (config.header_timeout, config.connection_lifetime);
    loop {
        let Ok(permit) = slots.clone().acquire_owned().await else {
            return;
        };
        let (tcp, peer) = match listener.accept().await {
            Ok(c) => c,
            Err(e) => {
                // Out of file descriptors and the like: wait rather than spin.
                tracing::warn!("cannot accept a connection: {e}");
                tokio::time::sleep(Duration::from_millis(100)).await;
                continue;
            }
        };
        let _ = tcp.set_nodelay(true);
        let builder = builder.clone();
        let activity = Arc::new(Activity::default());
        let service = {
            let (router, activity) = (router.clone(), Arc::clone(&activity));
            hyper::service::service_fn(move |req: hyper::Request<Incoming>| {
                let in_flight = activity.begin();
                let call = router.clone().oneshot(req);
                async move {
                    let response = call.await?;
                    Ok::<_, std::convert::Infallible>(in_flight.hold_until_sent(response))
                }
            })
        };
        tokio::spawn(async move {
            let conn = builder.serve_connection(TokioIo::new(tcp), service);
            tokio::pin!(conn);
            let result = tokio::select! {
                r = conn.as_mut() => r,
                grace = time_to_close(&activity, idle, lifetime) => {
                    conn.as_mut().graceful_shutdown();
                    // Requests in flight may finish; a stream that never drains may not
                    // keep the slot past this.
                    tokio::time::timeout(grace, conn.as_mut()).await.unwrap_or_else(|_| {
                        tracing::debug!(%peer, "connection dropped: still open {grace:?} after it was asked to close");
                        Ok(())
                    })
                }
            };
            if let Err(e) = result {
                tracing::debug!(%peer, "connection ended: {e}");
            }
            drop(permit);
        });
    }
}
