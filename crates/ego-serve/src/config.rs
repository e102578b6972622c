//! What the server admits: request sizes, the engine's prompt limits, connections,
//! the queue and the timeouts. Every bound a client can push against is here.

use std::net::SocketAddr;
use std::time::Duration;

use ego_qwen3vl::PromptLimits;

/// The server's limits. [`ServeConfig::default`] gives the defaults `egoactor serve` uses.
#[derive(Debug, Clone)]
pub struct ServeConfig {
    /// Where to listen (port 0 picks a free one).
    pub addr: SocketAddr,
    /// Largest request body, bytes (413 past it).
    pub max_request_bytes: usize,
    /// Request bodies the server holds at once, bytes (503 with `Retry-After` past it):
    /// each request's share is taken before its body is read (its `Content-Length`, or
    /// `max_request_bytes` when it has none) and held until it is answered. Never less
    /// than `max_request_bytes`.
    pub max_buffered_bytes: usize,
    /// Largest `max_tokens` a request may ask for (400 past it).
    pub max_tokens: usize,
    /// Images, pixels per image after the processor's resize, and prompt tokens
    /// (400 past any, naming the limit).
    pub prompt: PromptLimits,
    /// Connections served at once; further clients wait in the kernel's accept queue.
    pub max_connections: usize,
    /// Generation requests waiting behind the one running (503 with `Retry-After` past it).
    pub max_queue: usize,
    /// Time a client has to send a request's headers, and to start the next request on a
    /// kept-alive connection; the connection is closed past it.
    pub header_timeout: Duration,
    /// Time a client has to send a request's whole body (408 past it).
    pub body_timeout: Duration,
    /// A connection is asked to close (HTTP/2 GOAWAY, HTTP/1 `Connection: close`) once
    /// it is this old; requests in flight finish first.
    pub connection_lifetime: Duration,
    /// EgoActing sessions open at once (503 past it).
    pub max_sessions: usize,
    /// A session idle this long expires (410 after).
    pub session_ttl: Duration,
    /// Frames one session may hold (413 past it). Old frames keep only their history
    /// JPEG (about 10 kilobytes at 240p), so this bounds a session's memory.
    pub max_session_frames: usize,
}

/// `--max-image-pixels`' default: 1280×1280 after the processor's resize (6,400 patches
/// of 16×16 for Qwen3-VL, 1,600 image tokens). A 480p EgoActing frame is 864×480.
pub const DEFAULT_MAX_IMAGE_PIXELS: u64 = 1280 * 1280;
/// `--max-images`' default: an EgoActing request carries 13.
pub const DEFAULT_MAX_IMAGES: usize = 32;
/// `--max-prompt-tokens`' default (the model's positions when they are fewer). An
/// EgoActing request is about 2,500 tokens.
pub const DEFAULT_MAX_PROMPT_TOKENS: usize = 16_384;
/// Largest header block (request line included), bytes: 431 past it.
pub const MAX_HEADER_BYTES: usize = 64 << 10;

impl Default for ServeConfig {
    fn default() -> Self {
        ServeConfig {
            addr: SocketAddr::from(([127, 0, 0, 1], 8000)),
            max_request_bytes: 64 << 20,
            max_buffered_bytes: 1 << 30,
            max_tokens: 4096,
            prompt: PromptLimits {
                max_images: DEFAULT_MAX_IMAGES,
                max_image_pixels: DEFAULT_MAX_IMAGE_PIXELS,
                max_prompt_tokens: DEFAULT_MAX_PROMPT_TOKENS,
            },
            max_connections: 256,
            max_queue: 8,
            header_timeout: Duration::from_secs(10),
            body_timeout: Duration::from_secs(30),
            connection_lifetime: Duration::from_mins(10),
            max_sessions: 8,
            session_ttl: Duration::from_mins(5),
            max_session_frames: 3600,
        }
    }
}
