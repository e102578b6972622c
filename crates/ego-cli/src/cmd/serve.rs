//! `egoactor serve`: the native engine behind an OpenAI-compatible HTTP API (ego-serve).

use std::io::Write;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use ego_qwen3vl::PromptLimits;
use ego_serve::{
    DEFAULT_MAX_IMAGE_PIXELS, DEFAULT_MAX_IMAGES, DEFAULT_MAX_PROMPT_TOKENS, ServeConfig,
};

use super::bounds::in_range;

/// Serves `POST /v1/chat/completions` (`"stream": true` answers with server-sent events)
/// and `GET /v1/models` with the native Qwen3-VL engine, one generation at a time behind
/// a bounded queue. Bad requests get a 4xx with an OpenAI-style `{"error": {...}}` body
/// that names the limit; a full queue gets 503 with `Retry-After`. Prints
/// `listening on http://ADDR/v1` on stdout once the socket is bound.
#[derive(clap::Args)]
pub struct Args {
    /// The checkpoint folder.
    #[arg(long, value_name = "DIR")]
    pub model_dir: PathBuf,
    /// A PEFT low-rank adapter folder, merged into the weights at load time.
    #[arg(long, value_name = "DIR")]
    pub lora: Option<PathBuf>,
    /// Address to listen on (port 0 picks a free one).
    #[arg(long, default_value = "127.0.0.1:8000")]
    pub addr: SocketAddr,
    /// The model name reported to clients (the folder name by default); a request naming
    /// another model gets 404.
    #[arg(long)]
    pub name: Option<String>,
    /// Largest request body accepted, bytes (413 past it).
    #[arg(long, default_value_t = 64 << 20, value_parser = clap::value_parser!(u64).range(1024..=(1 << 32)))]
    pub max_request_bytes: u64,
    /// Request bodies held at once, bytes (503 past it; never less than
    /// --max-request-bytes): each request's share is taken before its body is read.
    #[arg(long, default_value_t = 1 << 30, value_parser = clap::value_parser!(u64).range(1024..=(1 << 40)))]
    pub max_buffered_bytes: u64,
    /// Largest `max_tokens` a request may ask for.
    #[arg(long, default_value_t = 4096, value_parser = clap::value_parser!(u64).range(1..=1 << 20))]
    pub max_tokens_limit: u64,
    /// Most images in one request.
    #[arg(long, default_value_t = DEFAULT_MAX_IMAGES as u64, value_parser = clap::value_parser!(u64).range(0..=4096))]
    pub max_images: u64,
    /// Most pixels of one image after the processor's resize (what the vision tower
    /// sees; the default is 1280×1280).
    #[arg(long, default_value_t = DEFAULT_MAX_IMAGE_PIXELS, value_parser = clap::value_parser!(u64).range(1024..=(1 << 28)))]
    pub max_image_pixels: u64,
    /// Most prompt tokens, image tokens included (never more than the model's positions).
    #[arg(long, default_value_t = DEFAULT_MAX_PROMPT_TOKENS as u64, value_parser = clap::value_parser!(u64).range(16..=(1 << 20)))]
    pub max_prompt_tokens: u64,
    /// Connections served at once; more wait in the kernel's accept queue.
    #[arg(long, default_value_t = 256, value_parser = clap::value_parser!(u64).range(1..=65_536))]
    pub max_connections: u64,
    /// Generation requests waiting behind the running one (503 past it).
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u64).range(0..=4096))]
    pub max_queue: u64,
    /// Seconds a client has to send its request headers.
    #[arg(long, default_value_t = 10.0, value_parser = in_range(0.1, 3600.0))]
    pub header_timeout: f64,
    /// Seconds a client has to send its request body.
    #[arg(long, default_value_t = 30.0, value_parser = in_range(0.1, 3600.0))]
    pub body_timeout: f64,
    /// EgoActing sessions open at once.
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub max_sessions: u64,
    /// Seconds a session may stay idle before it expires.
    #[arg(long, default_value_t = 300.0, value_parser = in_range(1.0, 86_400.0))]
    pub session_ttl: f64,
    /// Frames one session may hold (old frames keep only a small JPEG).
    #[arg(long, default_value_t = 3600, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub max_session_frames: u64,
    /// Most bytes of vision features kept for frames seen again (0 turns the cache off).
    /// One 1280x1280 image's are about 65 MB for the 4B model in f32.
    #[arg(long, default_value_t = ego_qwen3vl::DEFAULT_VISION_CACHE_BYTES,
          value_parser = clap::value_parser!(u64).range(0..=(1 << 40)))]
    pub vision_cache_bytes: u64,
    /// Run on the CPU even when built with CUDA.
    #[arg(long)]
    pub cpu: bool,
    /// Compute dtype of the weights and activations.
    #[arg(long, value_enum, default_value_t = super::generate::ModelDtype::Auto)]
    pub dtype: super::generate::ModelDtype,
}

impl Args {
    /// The server's limits from the options.
    fn config(&self) -> ServeConfig {
        ServeConfig {
            addr: self.addr,
            max_request_bytes: self.max_request_bytes as usize,
            max_buffered_bytes: usize::try_from(self.max_buffered_bytes).unwrap_or(usize::MAX),
            max_tokens: self.max_tokens_limit as usize,
            prompt: PromptLimits {
                max_images: self.max_images as usize,
                max_image_pixels: self.max_image_pixels,
                max_prompt_tokens: self.max_prompt_tokens as usize,
            },
            max_connections: self.max_connections as usize,
            max_queue: self.max_queue as usize,
            header_timeout: Duration::from_secs_f64(self.header_timeout),
            body_timeout: Duration::from_secs_f64(self.body_timeout),
            max_sessions: self.max_sessions as usize,
            session_ttl: Duration::from_secs_f64(self.session_ttl),
            max_session_frames: self.max_session_frames as usize,
            ..ServeConfig::default()
        }
    }

    /// Runs the server until the process is stopped.
    pub fn run(self) -> anyhow::Result<()> {
        // Room for every open session's selected frames (13, and the history picks that
        // come next) besides the stateless requests'.
        let vision_cache = 64 + 16 * self.max_sessions as usize;
        let choice = super::generate::EngineChoice {
            model_dir: &self.model_dir,
            lora: self.lora.as_deref(),
            cpu: self.cpu,
            dtype: self.dtype,
        };
        let mut engine =
            super::generate::load_with(&choice, vision_cache, self.vision_cache_bytes)?;
        if let Some(n) = &self.name {
            engine = engine.with_name(n.clone());
        }
        ego_serve::serve(engine, self.config(), |addr| {
            let mut out = std::io::stdout().lock();
            writeln!(out, "listening on http://{addr}/v1")?;
            out.flush()?;
            Ok(())
        })
    }
}
