//! One HTTP exchange with a model server, retried the way every policy here retries:
//! connection errors, 429 and 5xx again with doubling backoff (or as long as the
//! server's `Retry-After` asks) inside the decision's time budget; 4xx never; a 2xx
//! answer is never retried, and one over [`MAX_BODY`] or not UTF-8 is said as it is.

use std::time::{Duration, Instant};

use crate::error::{Error, Result};
use crate::http::HttpConfig;

/// Answer bodies longer than this are refused (a completion is a few kilobytes).
pub(crate) const MAX_BODY: u64 = 16 << 20;
/// How much of an error body goes into an error message.
pub(crate) const BODY_SNIPPET: usize = 300;

/// The methods the policies use.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Method {
    Post,
    Delete,
}

/// A request: where, what, and its body.
pub(crate) struct Request<'a> {
    pub(crate) method: Method,
    pub(crate) url: &'a str,
    pub(crate) content_type: &'a str,
    pub(crate) headers: &'a [(&'a str, String)],
    pub(crate) body: &'a [u8],
}

/// The connection settings shared by a policy's requests.
#[derive(Debug)]
pub(crate) struct Transport {
    agent: ureq::Agent,
    api_key: Option<String>,
    retries: u32,
    backoff: Duration,
    pub(crate) timeout: Duration,
}

impl Transport {
    /// A transport with `config`'s timeouts and retries; reads the API key from
    /// `config.api_key_env` now.
    pub(crate) fn new(config: &HttpConfig) -> Transport {
        let api_key = (config.api_key_env.as_deref())
            .and_then(|k| std::env::var(k).ok())
            .filter(|k| !k.is_empty());
        let agent = ureq::Agent::config_builder()
            .http_status_as_error(false)
            .timeout_connect(Some(config.connect_timeout))
            .max_redirects(0)
            .build()
            .new_agent();
        Transport {
            agent,
            api_key,
            retries: config.retries,
            backoff: config.backoff,
            timeout: config.timeout,
        }
    }

    /// Replaces the API key.
    pub(crate) fn set_api_key(&mut self, key: Option<String>) {
        self.api_key = key;
    }

    /// Sends `req` until a 2xx answer, a 4xx, the retries or `deadline`. Returns the
    /// 2xx answer's status, body and the attempts made.
    pub(crate) fn send(&self, req: &Request<'_>, deadline: Instant) -> Result<(u16, String, u32)> {
        let mut backoff = self.backoff;
        let mut attempts = 0;
        loop {
            let Some(remaining) = deadline
                .checked_duration_since(Instant::now())
                .filter(|d| !d.is_zero())
            else {
                return Err(self.timeout_error(req.url, attempts));
            };
            attempts += 1;
            let retry_left = attempts <= self.retries;
            let mut asked_wait = None;
            let failure = match self.once(req, remaining) {
                Ok(mut resp) => {
                    let status = resp.status().as_u16();
                    asked_wait = retry_after(&resp);
                    match resp.body_mut().with_config().limit(MAX_BODY).read_to_vec() {
                        // A well-formed answer is never retried: say what came back.
                        Ok(bytes) if (200..300).contains(&status) => {
                            return match String::from_utf8(bytes) {
                                Ok(text) => Ok((status, text, attempts)),
                                Err(e) => Err(Error::BadResponse {
                                    url: req.url.to_string(),
                                    message: format!(
                                        "HTTP {status} answer is not UTF-8 (invalid byte at offset {})",
                                        e.utf8_error().valid_up_to()
                                    ),
                                }),
                            };
                        }
                        Err(ureq::Error::BodyExceedsLimit(limit)) => {
                            return Err(Error::BadResponse {
                                url: req.url.to_string(),
                                message: format!(
                                    "HTTP {status} answer is longer than the limit of {limit} bytes"
                                ),
                            });
                        }
                        Ok(bytes) => {
                            let text = String::from_utf8_lossy(&bytes);
                            let err = Error::Status {
                                url: req.url.to_string(),
                                status,
                                body: snippet(&text),
                                attempts,
                            };
                            // 429 and 5xx are the server's state, worth another try.
                            if (status < 500 && status != 429) || !retry_left {
                                return Err(err);
                            }
                            err
                        }
                        Err(e) => self.transport_error(req.url, e, attempts)?,
                    }
                }
                Err(e) => self.transport_error(req.url, e, attempts)?,
            };
            if !retry_left {
                return Err(failure);
            }
            // A server that says when to come back (`Retry-After`) is waited for that
            // long, and not at all when that is past the decision's budget.
            let wait = asked_wait.map_or(backoff, |w: Duration| w.max(backoff));
            let left = deadline.saturating_duration_since(Instant::now());
            if wait >= left {
                return Err(failure);
            }
            std::thread::sleep(wait);
            backoff = backoff.saturating_mul(2);
        }
    }

    fn once(
        &self,
        req: &Request<'_>,
        remaining: Duration,
    ) -> std::result::Result<ureq::http::Response<ureq::Body>, ureq::Error> {
        let auth = self.api_key.as_ref().map(|k| format!("Bearer {k}"));
        match req.method {
            Method::Post => {
                let mut r = (self.agent.post(req.url).config())
                    .timeout_global(Some(remaining))
                    .build()
                    .header("Content-Type", req.content_type)
                    .header("Accept", "application/json");
                for (k, v) in req.headers {
                    r = r.header(*k, v.as_str());
                }
                if let Some(a) = &auth {
                    r = r.header("Authorization", a.as_str());
                }
                r.send(req.body)
            }
            Method::Delete => {
                let mut r = (self.agent.delete(req.url).config())
                    .timeout_global(Some(remaining))
                    .build();
                if let Some(a) = &auth {
                    r = r.header("Authorization", a.as_str());
                }
                r.call()
            }
        }
    }

    /// Classifies a transport error: a timeout of the whole budget ends the
    /// decision (`Err`), anything else is a connection error worth retrying (`Ok`).
    fn transport_error(&self, url: &str, e: ureq::Error, attempts: u32) -> Result<Error> {
        match e {
            ureq::Error::Timeout(ureq::Timeout::Connect) => Ok(Error::Connect {
                url: url.to_string(),
                attempts,
                message: "connection timed out".into(),
            }),
            ureq::Error::Timeout(_) => Err(self.timeout_error(url, attempts)),
            ureq::Error::BadUri(m) => Err(Error::Config(format!("bad URL {url}: {m}"))),
            ureq::Error::TlsRequired | ureq::Error::Tls(_) => Err(Error::Config(format!(
                "{url} needs TLS: build ego-policy with the `tls` feature"
            ))),
            other => Ok(Error::Connect {
                url: url.to_string(),
                attempts,
                message: other.to_string(),
            }),
        }
    }

    pub(crate) fn timeout_error(&self, url: &str, attempts: u32) -> Error {
        Error::Timeout {
            url: url.to_string(),
            after: self.timeout,
            attempts,
        }
    }
}

/// A `Retry-After` of whole seconds (the HTTP-date form is not read), at most an hour.
fn retry_after(resp: &ureq::http::Response<ureq::Body>) -> Option<Duration> {
    let v = resp.headers().get("retry-after")?.to_str().ok()?;
    let s: u64 = v.trim().parse().ok()?;
    Some(Duration::from_secs(s.min(3600)))
}

/// The start of an answer's text, cut on a character boundary.
pub(crate) fn snippet(text: &str) -> String {
    let t = text.trim();
    match t.char_indices().nth(BODY_SNIPPET) {
        Some((i, _)) => format!("{}…", &t[..i]),
        None => t.to_owned(),
    }
}

/// `base` checked to be an http(s) URL this build can reach, without a trailing slash.
pub(crate) fn base_url(base: &str) -> Result<String> {
    let base = base.trim().trim_end_matches('/');
    if !(base.starts_with("http://") || base.starts_with("https://")) {
        return Err(Error::Config(format!(
            "endpoint must start with http:// or https://: {base:?}"
        )));
    }
    if base.starts_with("https://") && !cfg!(feature = "tls") {
        return Err(Error::Config(format!(
            "{base} needs TLS: build ego-policy with the `tls` feature"
        )));
    }
    Ok(base.to_owned())
}
