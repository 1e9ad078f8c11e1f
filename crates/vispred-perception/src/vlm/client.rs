//! The blocking client: one `ureq` agent per model, a counting semaphore for the concurrency
//! cap, bounded retries with exponential backoff and jitter (honouring `Retry-After`), and a
//! reply cache consulted before any request is made. Everything a server sends passes
//! through [`super::guard`] before it is cached, returned or put in an error.

use std::fmt;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use super::guard::{self, MAX_REPLY_BYTES, Redactor, Rejected};
use super::logprobs::TokenLogprob;
use super::wire;
use super::{Part, Provider, Reply, Request, Role, Usage, VlmError, VlmSpec};
use crate::cache::CacheError;

#[derive(Clone, Debug)]
pub struct ClientConfig {
    /// Overrides the provider's URL (e.g. `http://localhost:8000/v1` for vLLM).
    pub base_url: Option<String>,
    pub connect_timeout: Duration,
    /// How long to wait for the response (headers and body) once the request is sent.
    pub read_timeout: Duration,
    /// Attempts per request, the first included.
    pub max_attempts: u32,
    pub initial_backoff: Duration,
    pub max_backoff: Duration,
    /// Requests in flight at once, across all threads using this client.
    pub max_concurrent: usize,
    /// Ask for token log-probabilities in [`VlmClient::complete_scored`] (OpenAI-compatible
    /// and Gemini; Anthropic has none). A server that rejects the request for them (HTTP 400
    /// or 422 naming logprobs) is asked again without, and never again by this client.
    pub logprobs: bool,
}

impl Default for ClientConfig {
    fn default() -> Self {
        ClientConfig {
            base_url: None,
            connect_timeout: Duration::from_secs(10),
            read_timeout: Duration::from_secs(180),
            max_attempts: 8,
            initial_backoff: Duration::from_secs(1),
            max_backoff: Duration::from_secs(60),
            max_concurrent: 4,
            logprobs: true,
        }
    }
}

/// A cached reply: what a request returned the first time it was made.
#[derive(Clone, Debug, PartialEq)]
pub struct CachedReply {
    pub text: String,
    pub usage: Usage,
    /// The tokens' log-probabilities as [`ScoredReply::logprobs`] gave them; `None` where the
    /// reply had none (or was made by [`VlmClient::complete`], or cached before they were kept).
    pub logprobs: Option<Vec<TokenLogprob>>,
}

/// A reply with the log-probabilities of its tokens.
#[derive(Clone, Debug, PartialEq)]
pub struct ScoredReply {
    pub reply: Reply,
    /// Placed on `reply.text` by byte ranges; `None` where the API gives none, the server sent
    /// none it could be read from, or they were not asked for ([`ClientConfig::logprobs`]).
    pub logprobs: Option<Vec<TokenLogprob>>,
}

/// Where replies are kept between runs (the SQLite cache implements it).
pub trait ReplyCache: Send + Sync {
    fn get(&self, key: &[u8; 32]) -> Result<Option<CachedReply>, ReplyCacheError>;
    /// Stores `reply` for `request` (whose key is `key`).
    fn put(&self, key: &[u8; 32], request: &Request, reply: &CachedReply) -> Result<(), ReplyCacheError>;
}

/// Why a reply cache could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum ReplyCacheError {
    #[error(transparent)]
    Store(#[from] CacheError),
    /// A stored reply that is not the JSON object [`super::StoredReplies`] writes.
    #[error("cache entry for {provider}:{model} is not valid JSON ({source})")]
    Json {
        provider: String,
        model: String,
        #[source]
        source: serde_json::Error,
    },
    #[error("cache entry has no `text`")]
    NoText,
    /// A cache defined outside this crate, failing its own way.
    #[error(transparent)]
    Other(Box<dyn std::error::Error + Send + Sync>),
}

/// Counts for reports and `results.json`. Tokens are as accounted
/// ([`guard::accounted_usage`]), not as the server reported them.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Accounting {
    /// HTTP requests sent (retries included).
    pub http_requests: u64,
    /// Logical requests answered from the network.
    pub answered: u64,
    pub cache_hits: u64,
    pub retries: u64,
    pub failures: u64,
    pub input_tokens: u64,
    pub output_tokens: u64,
    pub latency: Duration,
    /// Time slept between attempts (backoff, or what `Retry-After` asked for), as decided,
    /// not as measured: it shows how much of a run's wall time retries cost, and lets tests
    /// check the delay chosen without timing anything.
    pub backoff: Duration,
}

/// The API key: never printed.
struct Secret(String);

impl fmt::Debug for Secret {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("<redacted>")
    }
}

pub struct VlmClient {
    spec: VlmSpec,
    base_url: String,
    key: Secret,
    redactor: Redactor,
    agent: ureq::Agent,
    config: ClientConfig,
    in_flight: Mutex<usize>,
    slot_free: Condvar,
    accounting: Mutex<Accounting>,
    cache: Option<Arc<dyn ReplyCache>>,
    /// The server rejected a request for log-probabilities: none are asked for again.
    logprobs_refused: AtomicBool,
}

impl fmt::Debug for VlmClient {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("VlmClient").field("spec", &self.spec).field("base_url", &self.base_url).finish_non_exhaustive()
    }
}

/// Ring as the TLS crypto provider: half the build time of the default aws-lc-rs.
#[allow(deprecated)] // rustls deprecates ring's provider only for lacking post-quantum key exchange
fn crypto_provider() -> Arc<rustls::crypto::CryptoProvider> {
    Arc::new(rustls::crypto::ring::default_provider())
}

impl VlmClient {
    /// A client for `spec`. `key` of `None` reads the provider's environment variable; a key
    /// is optional only with a custom base URL (local OpenAI-compatible servers need none).
    pub fn new(
        spec: VlmSpec,
        config: ClientConfig,
        key: Option<String>,
        cache: Option<Arc<dyn ReplyCache>>,
    ) -> Result<Self, VlmError> {
        let provider = spec.provider;
        let key = key.or_else(|| std::env::var(provider.key_var()).ok()).filter(|k| !k.trim().is_empty());
        let key = match (key, &config.base_url) {
            (Some(k), _) => k,
            (None, Some(_)) if provider == Provider::OpenAi => String::new(),
            (None, _) => return Err(VlmError::NoKey { provider, var: provider.key_var() }),
        };
        let base_url = config.base_url.clone().unwrap_or_else(|| provider.default_base_url().to_string());
        let tls = ureq::tls::TlsConfig::builder()
            .provider(ureq::tls::TlsProvider::Rustls)
            .unversioned_rustls_crypto_provider(crypto_provider())
            .build();
        let agent: ureq::Agent = ureq::Agent::config_builder()
            .http_status_as_error(false)
            .timeout_connect(Some(config.connect_timeout))
            .timeout_recv_response(Some(config.read_timeout))
            .timeout_recv_body(Some(config.read_timeout))
            .tls_config(tls)
            .user_agent(concat!("vispred/", env!("CARGO_PKG_VERSION")))
            .build()
            .into();
        Ok(VlmClient {
            spec,
            base_url,
            redactor: Redactor::new(&key),
            key: Secret(key),
            agent,
            config,
            in_flight: Mutex::new(0),
            slot_free: Condvar::new(),
            accounting: Mutex::new(Accounting::default()),
            cache,
            logprobs_refused: AtomicBool::new(false),
        })
    }

    pub fn spec(&self) -> &VlmSpec {
        &self.spec
    }

    pub fn accounting(&self) -> Accounting {
        self.accounting.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    /// The cache key: provider, model, every message (image bytes by content hash) and the
    /// sampling parameters. The base URL is not part of it, so a rerun anywhere hits.
    pub fn cache_key(&self, req: &Request) -> [u8; 32] {
        let mut h = blake3::Hasher::new();
        h.update(b"vispred-vlm-request-v1\0");
        h.update(self.spec.provider.name().as_bytes());
        h.update(b"\0");
        h.update(self.spec.model.as_bytes());
        h.update(b"\0");
        h.update(&req.temperature.to_bits().to_le_bytes());
        h.update(&req.max_tokens.to_le_bytes());
        h.update(&req.seed.map_or([0xff; 9], |s| {
            let mut b = [0u8; 9];
            b[1..].copy_from_slice(&s.to_le_bytes());
            b
        }));
        for m in &req.messages {
            h.update(&[match m.role {
                Role::System => b's',
                Role::User => b'u',
                Role::Assistant => b'a',
            }]);
            for p in &m.parts {
                match p {
                    Part::Text(t) => {
                        h.update(b"t");
                        h.update(&(t.len() as u64).to_le_bytes());
                        h.update(t.as_bytes());
                    }
                    Part::Png(png) => {
                        h.update(b"i");
                        h.update(blake3::hash(png).as_bytes());
                    }
                }
            }
            h.update(b"\x1e");
        }
        *h.finalize().as_bytes()
    }

    /// Answers `req` from the cache, or asks the model (and caches what it says). The reply's
    /// text holds no control characters but line breaks and tabs, never the API key, and at
    /// most [`MAX_REPLY_BYTES`]; its usage is [`guard::accounted_usage`]. A cached reply is
    /// checked the same way, so entries written before these checks come back clean.
    pub fn complete(&self, req: &Request) -> Result<Reply, VlmError> {
        self.complete_with(req, false).map(|scored| scored.reply)
    }

    /// [`Self::complete`], asking for the tokens' log-probabilities too (where the API has
    /// them and [`ClientConfig::logprobs`] is on). The cache key is the same as for
    /// `complete`: a reply cached without log-probabilities comes back without them, so a
    /// rerun from an older cache stays free (and its answers certain, as they were).
    pub fn complete_scored(&self, req: &Request) -> Result<ScoredReply, VlmError> {
        self.complete_with(req, true)
    }

    /// Whether requests for log-probabilities are sent: asked, on, possible, not refused.
    fn wants_logprobs(&self, scored: bool) -> bool {
        scored
            && self.config.logprobs
            && self.spec.provider != Provider::Anthropic
            && !self.logprobs_refused.load(Ordering::Relaxed)
    }

    fn complete_with(&self, req: &Request, scored: bool) -> Result<ScoredReply, VlmError> {
        let key = self.cache_key(req);
        if let Some(cache) = &self.cache
            && let Some(hit) = cache.get(&key).map_err(VlmError::Cache)?
        {
            let text = guard::finish(&self.redactor, &hit.text).ok_or_else(|| self.too_large())?;
            let usage = guard::accounted_usage(req, &text, hit.usage);
            // Ranges on a text that cleaning changed would point elsewhere.
            let logprobs = hit.logprobs.filter(|_| scored && text == hit.text);
            self.account(|a| a.cache_hits += 1);
            let reply = Reply { text, usage, latency: Duration::ZERO, cached: true, attempts: 0 };
            return Ok(ScoredReply { reply, logprobs });
        }
        let reply = {
            let _slot = self.acquire();
            self.send_with_retries(req, self.wants_logprobs(scored))
        };
        match &reply {
            Ok(ScoredReply { reply: r, logprobs }) => {
                self.account(|a| {
                    a.answered += 1;
                    a.input_tokens = a.input_tokens.saturating_add(r.usage.input_tokens);
                    a.output_tokens = a.output_tokens.saturating_add(r.usage.output_tokens);
                    a.latency += r.latency;
                });
                if let Some(cache) = &self.cache {
                    let described = guard::redact_request(&self.redactor, req);
                    let stored = CachedReply { text: r.text.clone(), usage: r.usage, logprobs: logprobs.clone() };
                    cache.put(&key, &described, &stored).map_err(VlmError::Cache)?;
                }
            }
            Err(_) => self.account(|a| a.failures += 1),
        }
        reply
    }

    fn account(&self, f: impl FnOnce(&mut Accounting)) {
        f(&mut self.accounting.lock().unwrap_or_else(|e| e.into_inner()));
    }

    fn acquire(&self) -> SlotGuard<'_> {
        let mut n = self.in_flight.lock().unwrap_or_else(|e| e.into_inner());
        while *n >= self.config.max_concurrent.max(1) {
            n = self.slot_free.wait(n).unwrap_or_else(|e| e.into_inner());
        }
        *n += 1;
        SlotGuard { client: self }
    }

    /// Text from the server (or about the exchange) as an error message carries it.
    fn detail(&self, s: &str) -> String {
        guard::detail(&self.redactor, s)
    }

    fn too_large(&self) -> VlmError {
        let url = wire::url(self.spec.provider, &self.base_url, &self.spec.model);
        VlmError::TooLarge { provider: self.spec.provider, url: self.detail(&url), cap: MAX_REPLY_BYTES }
    }

    /// The request sent until it is answered or the attempts run out; `logprobs` asks for
    /// log-probabilities, and a server rejecting that is asked once more without.
    fn send_with_retries(&self, req: &Request, logprobs: bool) -> Result<ScoredReply, VlmError> {
        let result = self.send_attempts(req, logprobs);
        match &result {
            Err(VlmError::Http { status: 400 | 422, detail, url, .. })
                if logprobs && detail.to_ascii_lowercase().contains("logprob") =>
            {
                self.logprobs_refused.store(true, Ordering::Relaxed);
                tracing::warn!(
                    "{}: {url} rejects requests for token log-probabilities ({detail}); asking without, and \
                     answers are taken as certain (vlm.logprobs = false skips the rejected request)",
                    self.spec.provider
                );
                self.account(|a| a.retries += 1);
                self.send_attempts(req, false).map(|mut scored| {
                    scored.reply.attempts += 1;
                    scored
                })
            }
            _ => result,
        }
    }

    fn send_attempts(&self, req: &Request, logprobs: bool) -> Result<ScoredReply, VlmError> {
        let provider = self.spec.provider;
        let wire = wire::build(provider, &self.base_url, &self.spec.model, &self.key.0, req, logprobs);
        // The URL holds the user's base URL and model name: shown escaped, and without a key
        // someone put in a query string.
        let url = self.detail(&wire.url);
        let max_attempts = self.config.max_attempts.max(1);
        let mut last_transport = String::new();
        for attempt in 1..=max_attempts {
            if attempt > 1 {
                self.account(|a| a.retries += 1);
            }
            self.account(|a| a.http_requests += 1);
            let this = Try { number: attempt, last: attempt == max_attempts };
            let (what, retry_after) = match self.attempt(&wire, req, &url, this) {
                // Log-probabilities nobody asked for (a server that always sends them) are
                // not kept: switched off means off.
                Attempt::Done(result) => {
                    return result
                        .map(|scored| if logprobs { scored } else { ScoredReply { logprobs: None, ..scored } });
                }
                Attempt::Retry { what, retry_after } => (what, retry_after),
            };
            last_transport = what;
            let wait = self.backoff(attempt, retry_after);
            if attempt < max_attempts {
                // A long run must not look hung while it waits for a server.
                tracing::warn!(
                    "{provider}: {last_transport} from {url}; attempt {attempt} of {max_attempts}, retrying in {:.1} s",
                    wait.as_secs_f64()
                );
                self.account(|a| a.backoff += wait);
                std::thread::sleep(wait);
            }
        }
        Err(VlmError::Transport { provider, what: last_transport, url, attempts: max_attempts })
    }

    /// One HTTP exchange.
    fn attempt(&self, wire: &wire::WireRequest, req: &Request, url: &str, this: Try) -> Attempt {
        let t0 = Instant::now();
        let mut builder = self.agent.post(&wire.url);
        for (k, v) in &wire.headers {
            if !(k.eq_ignore_ascii_case("authorization") && self.key.0.is_empty()) {
                builder = builder.header(*k, v.as_str());
            }
        }
        match builder.send(wire.body.as_str()) {
            Ok(mut resp) => {
                let status = resp.status().as_u16();
                let retry_after =
                    resp.headers().get("retry-after").and_then(|v| v.to_str().ok()).and_then(parse_retry_after);
                // The cap applies to the decoded body, so a compressed bomb stops at it too.
                let body = resp.body_mut().with_config().limit(MAX_REPLY_BYTES).read_to_string();
                self.response(req, url, (status, retry_after, body), t0, this)
            }
            Err(e) => {
                let retryable = is_retryable(&e);
                let what = self.detail(&transport_what(&e));
                if !retryable {
                    let provider = self.spec.provider;
                    return Attempt::Done(Err(VlmError::Transport {
                        provider,
                        what,
                        url: url.to_string(),
                        attempts: this.number,
                    }));
                }
                Attempt::Retry { what, retry_after: None }
            }
        }
    }

    /// What a response to the request sent at `t0` comes to.
    fn response(&self, req: &Request, url: &str, response: Response, t0: Instant, this: Try) -> Attempt {
        let (status, retry_after, body) = response;
        let Try { number: attempt, last } = this;
        let provider = self.spec.provider;
        let url = url.to_string();
        let done = Attempt::Done;
        match (status, body) {
            (200..=299, Ok(body)) => match guard::accept_scored(provider, &self.redactor, req, &body) {
                Ok((text, usage, logprobs)) => {
                    let reply = Reply { text, usage, latency: t0.elapsed(), cached: false, attempts: attempt };
                    done(Ok(ScoredReply { reply, logprobs }))
                }
                Err(Rejected::Empty(detail)) => done(Err(VlmError::Empty { provider, url, detail })),
                Err(Rejected::TooLarge) => done(Err(self.too_large())),
                // A cut-off body is usually the connection's fault: try again.
                Err(Rejected::Malformed(detail)) if last => done(Err(VlmError::Malformed { provider, url, detail })),
                Err(Rejected::Malformed(detail)) => {
                    Attempt::Retry { what: format!("malformed reply ({detail})"), retry_after: None }
                }
            },
            // Asking again would only fetch the same flood.
            (_, Err(ureq::Error::BodyExceedsLimit(_))) if (200..=299).contains(&status) => done(Err(self.too_large())),
            (200..=299, Err(e)) => Attempt::Retry {
                what: format!("reading the reply failed ({})", self.detail(&e.to_string())),
                retry_after: None,
            },
            (429 | 500 | 502 | 503 | 504 | 529, body) if last => {
                done(Err(VlmError::Http { provider, status, url, detail: self.error_body(body) }))
            }
            (429 | 500 | 502 | 503 | 504 | 529, _) => Attempt::Retry { what: format!("HTTP {status}"), retry_after },
            (_, body) => done(Err(VlmError::Http { provider, status, url, detail: self.error_body(body) })),
        }
    }

    /// What an error response says, for its message.
    fn error_body(&self, body: Result<String, ureq::Error>) -> String {
        match body {
            Ok(b) => self.detail(&wire::error_detail(&b)),
            Err(ureq::Error::BodyExceedsLimit(cap)) => {
                format!("an error body larger than {}", vispred_core::input::human(cap))
            }
            Err(e) => self.detail(&e.to_string()),
        }
    }

    /// Exponential backoff with jitter in [50 %, 100 %], or the server's `Retry-After`.
    fn backoff(&self, attempt: u32, retry_after: Option<Duration>) -> Duration {
        if let Some(d) = retry_after {
            return d.min(self.config.max_backoff);
        }
        let exp = self.config.initial_backoff.saturating_mul(1u32 << (attempt - 1).min(16));
        let capped = exp.min(self.config.max_backoff);
        // Jitter only spreads retries in time; it never affects a result.
        let clock = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.subsec_nanos());
        let noise = clock as u64 ^ (std::process::id() as u64).rotate_left(17) ^ (attempt as u64 * 0x9E37_79B9);
        let frac = 0.5 + (noise % 1000) as f64 / 2000.0;
        capped.mul_f64(frac)
    }
}

/// Which attempt an exchange is, and whether it is the last one allowed.
#[derive(Clone, Copy)]
struct Try {
    number: u32,
    last: bool,
}

/// A response as [`VlmClient::response`] reads it: status, `Retry-After`, body.
type Response = (u16, Option<Duration>, Result<String, ureq::Error>);

/// What one HTTP attempt came to: the request's outcome, or a reason to try again.
enum Attempt {
    Done(Result<ScoredReply, VlmError>),
    /// `what` went wrong (for the error if no attempt succeeds); the server may say how long
    /// to wait.
    Retry {
        what: String,
        retry_after: Option<Duration>,
    },
}

struct SlotGuard<'a> {
    client: &'a VlmClient,
}

impl Drop for SlotGuard<'_> {
    fn drop(&mut self) {
        let mut n = self.client.in_flight.lock().unwrap_or_else(|e| e.into_inner());
        *n -= 1;
        self.client.slot_free.notify_one();
    }
}

/// `Retry-After`: seconds (possibly fractional) or an HTTP date we do not parse (then none).
/// A delay too long for a `Duration` (`1e300`) is the longest one; the caller caps it.
pub(crate) fn parse_retry_after(v: &str) -> Option<Duration> {
    let secs: f64 = v.trim().parse().ok()?;
    if secs.is_nan() || secs < 0.0 {
        return None;
    }
    Some(Duration::try_from_secs_f64(secs).unwrap_or(Duration::MAX))
}

/// Whether a transport error may pass if the request is sent again. A refused connection does
/// not: nothing listens on that port, and waiting minutes to say so helps no one.
fn is_retryable(e: &ureq::Error) -> bool {
    match e {
        ureq::Error::Io(io) => io.kind() != std::io::ErrorKind::ConnectionRefused,
        _ => matches!(e, ureq::Error::Timeout(_) | ureq::Error::ConnectionFailed | ureq::Error::Protocol(_)),
    }
}

fn transport_what(e: &ureq::Error) -> String {
    match e {
        ureq::Error::Timeout(t) => format!("timed out ({t})"),
        ureq::Error::Io(io) => match io.kind() {
            std::io::ErrorKind::ConnectionReset => "connection reset by the server".into(),
            std::io::ErrorKind::ConnectionRefused => "connection refused".into(),
            std::io::ErrorKind::UnexpectedEof => "the server closed the connection".into(),
            _ => format!("I/O error ({io})"),
        },
        ureq::Error::ConnectionFailed => "connection failed".into(),
        ureq::Error::HostNotFound => "host not found".into(),
        other => other.to_string(),
    }
}
