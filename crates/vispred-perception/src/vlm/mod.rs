//! Clients for vision-language models over their real wire protocols: OpenAI-compatible chat
//! completions (OpenAI, Gemini's compatible endpoint, vLLM, Ollama, llama.cpp, LM Studio),
//! Anthropic Messages, and Gemini's native `generateContent`. Blocking I/O; retries with
//! backoff; a concurrency cap; request, token and latency accounting; every reply cached.

pub mod answers;
mod backend;
pub(crate) mod client;
pub mod confidence;
pub(crate) mod guard;
pub mod images;
pub(crate) mod logprobs;
mod stored;
pub mod template;
pub(crate) mod wire;

use std::fmt;
use std::str::FromStr;
use std::sync::Arc;
use std::time::Duration;

use vispred_core::input::human;
use vispred_core::text::for_message;

pub use backend::{VlmBackend, VlmBackendConfig};

/// The ViLa planning prompt (objects, types, skills, goal; the labelled image goes with it).
pub const VILA_PROMPT: &str = include_str!("../../prompts/vila.txt");
pub use client::{Accounting, CachedReply, ClientConfig, ReplyCache, ReplyCacheError, ScoredReply, VlmClient};
pub use confidence::answer_confidences;
pub use guard::{MAX_REPLY_BYTES, accounted_usage};
pub use logprobs::TokenLogprob;
pub use stored::StoredReplies;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Provider {
    /// Any server speaking OpenAI's chat-completions API.
    OpenAi,
    Anthropic,
    /// Google's native `generateContent` API.
    Gemini,
}

impl Provider {
    pub fn name(self) -> &'static str {
        match self {
            Provider::OpenAi => "openai",
            Provider::Anthropic => "anthropic",
            Provider::Gemini => "gemini",
        }
    }

    /// The environment variable holding the API key.
    pub fn key_var(self) -> &'static str {
        match self {
            Provider::OpenAi => "OPENAI_API_KEY",
            Provider::Anthropic => "ANTHROPIC_API_KEY",
            Provider::Gemini => "GEMINI_API_KEY",
        }
    }

    pub fn default_base_url(self) -> &'static str {
        match self {
            Provider::OpenAi => "https://api.openai.com/v1",
            Provider::Anthropic => "https://api.anthropic.com",
            Provider::Gemini => "https://generativelanguage.googleapis.com",
        }
    }
}

impl fmt::Display for Provider {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// `PROVIDER:MODEL`, e.g. `openai:gpt-4o`, `anthropic:claude-sonnet-4-5`, `gemini:gemini-1.5-pro`.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct VlmSpec {
    pub provider: Provider,
    pub model: String,
}

/// Why a text is not a [`VlmSpec`]. The text quoted is escaped and cut to a message's length.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum VlmSpecError {
    #[error(
        "`{spec}` is not PROVIDER:MODEL (for example openai:gpt-4o, anthropic:claude-sonnet-4-5, gemini:gemini-1.5-pro)"
    )]
    NoColon { spec: String },
    #[error("unknown VLM provider `{provider}` (expected openai, anthropic or gemini)")]
    UnknownProvider { provider: String },
    #[error("`{spec}` names no model after the colon")]
    NoModel { spec: String },
    #[error("`{spec}`: the model name contains a control character")]
    ControlCharacter { spec: String },
}

impl FromStr for VlmSpec {
    type Err = VlmSpecError;
    fn from_str(s: &str) -> Result<Self, VlmSpecError> {
        let spec = || for_message(s, 200);
        let (p, m) = s.split_once(':').ok_or_else(|| VlmSpecError::NoColon { spec: spec() })?;
        let provider = match p.to_ascii_lowercase().as_str() {
            "openai" => Provider::OpenAi,
            "anthropic" => Provider::Anthropic,
            "gemini" | "google" => Provider::Gemini,
            other => return Err(VlmSpecError::UnknownProvider { provider: for_message(other, 100) }),
        };
        if m.trim().is_empty() {
            return Err(VlmSpecError::NoModel { spec: spec() });
        }
        // The name goes into URLs, cache rows and every message that names the model.
        if m.chars().any(char::is_control) {
            return Err(VlmSpecError::ControlCharacter { spec: spec() });
        }
        Ok(VlmSpec { provider, model: m.trim().to_string() })
    }
}

impl fmt::Display for VlmSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.provider, self.model)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Role {
    System,
    User,
    Assistant,
}

/// A piece of a message: text, or a PNG image (encoded bytes).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Part {
    Text(String),
    Png(Arc<Vec<u8>>),
}

#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Message {
    pub role: Role,
    pub parts: Vec<Part>,
}

impl Message {
    pub fn system(text: impl Into<String>) -> Self {
        Message { role: Role::System, parts: vec![Part::Text(text.into())] }
    }

    pub fn user(parts: Vec<Part>) -> Self {
        Message { role: Role::User, parts }
    }
}

/// What to send. Sampling parameters are part of the cache key.
#[derive(Clone, Debug, PartialEq)]
pub struct Request {
    pub messages: Vec<Message>,
    pub temperature: f64,
    pub max_tokens: u32,
    /// Sent where the API accepts one (OpenAI-compatible, Gemini); always part of the cache key.
    pub seed: Option<u64>,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Usage {
    pub input_tokens: u64,
    pub output_tokens: u64,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Reply {
    /// What the model said, as [`VlmClient::complete`] makes it safe to keep and show: no
    /// control characters but line breaks and tabs, no API key, at most [`MAX_REPLY_BYTES`].
    pub text: String,
    /// The tokens the exchange is accounted with ([`accounted_usage`]), not the server's
    /// own report.
    pub usage: Usage,
    /// Wall time of the successful HTTP exchange (zero for a cache hit).
    pub latency: Duration,
    pub cached: bool,
    /// HTTP attempts made (0 for a cache hit).
    pub attempts: u32,
}

/// Why a request got no usable reply. Every field that holds text from a server (or a URL)
/// is escaped, cut to a line's length and free of the API key when the client makes it.
#[derive(Debug, thiserror::Error)]
pub enum VlmError {
    #[error("{provider}: no API key: set {var}")]
    NoKey { provider: Provider, var: &'static str },
    #[error("{provider}: HTTP {status} from {url}: {detail}")]
    Http { provider: Provider, status: u16, url: String, detail: String },
    #[error("{provider}: {what} after {attempts} attempt(s) to {url}")]
    Transport { provider: Provider, what: String, url: String, attempts: u32 },
    #[error("{provider}: malformed reply from {url}: {detail}")]
    Malformed { provider: Provider, url: String, detail: String },
    #[error("{provider}: the reply from {url} has no text ({detail})")]
    Empty { provider: Provider, url: String, detail: String },
    #[error("{provider}: the reply from {url} is larger than the {} cap on a reply", human(*cap))]
    TooLarge { provider: Provider, url: String, cap: u64 },
    #[error("reply cache: {0}")]
    Cache(#[from] ReplyCacheError),
}
