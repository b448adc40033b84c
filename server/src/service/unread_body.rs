//! What happens to a request body a handler did not read to its end: a body
//! on a route that takes none, or one refused half-way for being over the
//! route's limit.
//!
//! hyper closes such a connection once the response is written, but it does
//! not say so in the response (no `Connection: close`), so a client that
//! pools connections sends its next request on a socket that is closing and
//! sees it dropped with no answer; a client still sending a large body may
//! see a reset instead of the error. So the rest of an unread body is read
//! and thrown away (up to [`MAX_DRAIN_BYTES`]) before the response goes out,
//! and the connection stays usable; past that much, the response says
//! `Connection: close` and the client knows not to reuse it.

use std::pin::Pin;
use std::task::{Context, Poll};

use axum::body::{Body, BodyDataStream, HttpBody};
use axum::extract::Request;
use axum::http::header::CONNECTION;
use axum::http::HeaderValue;
use axum::middleware::Next;
use axum::response::Response;
use futures_util::{Stream, StreamExt};
use tokio::sync::oneshot;

/// Most bytes of an unread body read and discarded after the handler is
/// done, so the client can finish sending and read the answer. Beyond it the
/// connection is closed.
pub const MAX_DRAIN_BYTES: usize = 16 << 20;

/// The request body as the handler sees it. If it is dropped before its
/// end, what is left goes back to [`drain_unread_body`].
struct TrackedBody {
    inner: Option<BodyDataStream>,
    unread: Option<oneshot::Sender<BodyDataStream>>,
}

impl Stream for TrackedBody {
    type Item = Result<axum::body::Bytes, axum::Error>;

    fn poll_next(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Option<Self::Item>> {
        let Some(inner) = self.inner.as_mut() else {
            return Poll::Ready(None);
        };
        let next = inner.poll_next_unpin(cx);
        if let Poll::Ready(None) = next {
            // Read to the end: nothing to hand back.
            self.inner = None;
        }
        next
    }
}

impl Drop for TrackedBody {
    fn drop(&mut self) {
        if let (Some(inner), Some(unread)) = (self.inner.take(), self.unread.take()) {
            let _ = unread.send(inner);
        }
    }
}

/// Middleware of every route: after the handler, reads away what it left of
/// the request body (see the module's header).
pub async fn drain_unread_body(request: Request, next: Next) -> Response {
    let (parts, body) = request.into_parts();
    if body.is_end_stream() {
        // No body (a GET, a WebSocket upgrade): nothing to track.
        return next.run(Request::from_parts(parts, body)).await;
    }
    let (unread, mut handed_back) = oneshot::channel();
    let tracked = TrackedBody {
        inner: Some(body.into_data_stream()),
        unread: Some(unread),
    };
    let mut response = next
        .run(Request::from_parts(parts, Body::from_stream(tracked)))
        .await;
    // The handler has answered, so it has dropped the body, or read it to
    // its end (then nothing comes back). Never waited on: a body kept alive
    // past the answer is left alone.
    if let Ok(rest) = handed_back.try_recv() {
        if !drain(rest, MAX_DRAIN_BYTES).await {
            response
                .headers_mut()
                .insert(CONNECTION, HeaderValue::from_static("close"));
        }
    }
    response
}

/// Reads `rest` to its end, or until more than `limit` bytes were read or
/// it fails; whether it ended.
async fn drain(mut rest: BodyDataStream, limit: usize) -> bool {
    let mut read = 0usize;
    while let Some(chunk) = rest.next().await {
        match chunk {
            Ok(bytes) => {
                read += bytes.len();
                if read > limit {
                    return false;
                }
            }
            Err(_) => return false,
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A body of `chunks` chunks of 1000 bytes each.
    fn body_of_chunks(chunks: usize) -> BodyDataStream {
        let parts = (0..chunks).map(|_| Ok::<_, std::io::Error>(vec![7u8; 1000]));
        Body::from_stream(futures_util::stream::iter(parts)).into_data_stream()
    }

    #[tokio::test]
    async fn a_body_read_to_its_end_is_not_handed_back() {
        let (unread, mut handed_back) = oneshot::channel();
        let mut tracked = TrackedBody {
            inner: Some(body_of_chunks(3)),
            unread: Some(unread),
        };
        let mut read = 0;
        while let Some(chunk) = tracked.next().await {
            read += chunk.expect("a chunk").len();
        }
        drop(tracked);
        assert_eq!(read, 3000);
        assert!(handed_back.try_recv().is_err());
    }

    #[tokio::test]
    async fn a_body_dropped_half_read_hands_back_the_rest_which_drains_within_its_limit() {
        let (unread, mut handed_back) = oneshot::channel();
        let mut tracked = TrackedBody {
            inner: Some(body_of_chunks(5)),
            unread: Some(unread),
        };
        tracked.next().await.expect("a chunk").expect("data");
        tracked.next().await.expect("a chunk").expect("data");
        drop(tracked);
        let rest = handed_back.try_recv().expect("the rest comes back");
        // Three chunks of 1000 bytes are left: within 3000, not within 2999.
        assert!(drain(rest, 3000).await);
        let (unread, mut handed_back) = oneshot::channel();
        drop(TrackedBody {
            inner: Some(body_of_chunks(3)),
            unread: Some(unread),
        });
        let rest = handed_back.try_recv().expect("the rest comes back");
        assert!(!drain(rest, 2999).await);
    }
}
