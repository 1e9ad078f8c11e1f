//! The three wire formats: building each API's request and reading its reply. Replies are read
//! through `serde_json::Value` (the workspace's `arbitrary_precision` feature breaks typed
//! numeric deserialisation in some shapes), and every field is checked, not assumed.

use base64::Engine;
use serde_json::{Value, json};

use super::logprobs::{self, RawToken, TOP_ASKED};
use super::{Message, Part, Provider, Request, Role, Usage};

pub(crate) struct WireRequest {
    pub url: String,
    pub headers: Vec<(&'static str, String)>,
    pub body: String,
}

fn b64(bytes: &[u8]) -> String {
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

fn system_text(messages: &[Message]) -> Option<String> {
    let texts: Vec<&str> = messages
        .iter()
        .filter(|m| m.role == Role::System)
        .flat_map(|m| m.parts.iter())
        .filter_map(|p| if let Part::Text(t) = p { Some(t.as_str()) } else { None })
        .collect();
    (!texts.is_empty()).then(|| texts.join("\n\n"))
}

/// Where requests for `model` go.
pub(crate) fn url(provider: Provider, base_url: &str, model: &str) -> String {
    let base = base_url.trim_end_matches('/');
    match provider {
        Provider::OpenAi => format!("{base}/chat/completions"),
        Provider::Anthropic => format!("{base}/v1/messages"),
        Provider::Gemini => format!("{base}/v1beta/models/{model}:generateContent"),
    }
}

/// The HTTP request for `req`; `logprobs` asks for token log-probabilities (and the
/// [`TOP_ASKED`] most likely tokens at each position) where the API has them.
pub(crate) fn build(
    provider: Provider,
    base_url: &str,
    model: &str,
    key: &str,
    req: &Request,
    logprobs: bool,
) -> WireRequest {
    let url = url(provider, base_url, model);
    match provider {
        Provider::OpenAi => {
            let messages: Vec<Value> = req.messages.iter().map(openai_message).collect();
            let mut body = json!({
                "model": model,
                "messages": messages,
                "temperature": req.temperature,
                "max_tokens": req.max_tokens,
            });
            if let Some(seed) = req.seed {
                body["seed"] = json!(seed);
            }
            if logprobs {
                body["logprobs"] = json!(true);
                body["top_logprobs"] = json!(TOP_ASKED);
            }
            WireRequest {
                url,
                headers: vec![("Authorization", format!("Bearer {key}")), ("Content-Type", "application/json".into())],
                body: body.to_string(),
            }
        }
        Provider::Anthropic => {
            let messages: Vec<Value> =
                req.messages.iter().filter(|m| m.role != Role::System).map(anthropic_message).collect();
            let mut body = json!({
                "model": model,
                "max_tokens": req.max_tokens,
                "temperature": req.temperature,
                "messages": messages,
            });
            if let Some(sys) = system_text(&req.messages) {
                body["system"] = json!(sys);
            }
            WireRequest {
                url,
                headers: vec![
                    ("x-api-key", key.to_string()),
                    ("anthropic-version", "2023-06-01".into()),
                    ("content-type", "application/json".into()),
                ],
                body: body.to_string(),
            }
        }
        Provider::Gemini => {
            let contents: Vec<Value> =
                req.messages.iter().filter(|m| m.role != Role::System).map(gemini_content).collect();
            let mut config = json!({ "temperature": req.temperature, "maxOutputTokens": req.max_tokens });
            if let Some(seed) = req.seed {
                // The API takes a 32-bit seed.
                config["seed"] = json!(seed as u32 as i64);
            }
            if logprobs {
                config["responseLogprobs"] = json!(true);
                config["logprobs"] = json!(TOP_ASKED);
            }
            let mut body = json!({ "contents": contents, "generationConfig": config });
            if let Some(sys) = system_text(&req.messages) {
                body["systemInstruction"] = json!({ "parts": [{ "text": sys }] });
            }
            WireRequest {
                url,
                headers: vec![("x-goog-api-key", key.to_string()), ("Content-Type", "application/json".into())],
                body: body.to_string(),
            }
        }
    }
}

fn openai_message(m: &Message) -> Value {
    let role = match m.role {
        Role::System => "system",
        Role::User => "user",
        Role::Assistant => "assistant",
    };
    if m.role != Role::User {
        let text: Vec<&str> =
            m.parts.iter().filter_map(|p| if let Part::Text(t) = p { Some(t.as_str()) } else { None }).collect();
        return json!({ "role": role, "content": text.join("\n\n") });
    }
    let parts: Vec<Value> = m
        .parts
        .iter()
        .map(|p| match p {
            Part::Text(t) => json!({ "type": "text", "text": t }),
            Part::Png(png) => json!({
                "type": "image_url",
                "image_url": { "url": format!("data:image/png;base64,{}", b64(png)) }
            }),
        })
        .collect();
    json!({ "role": role, "content": parts })
}

fn anthropic_message(m: &Message) -> Value {
    let role = if m.role == Role::Assistant { "assistant" } else { "user" };
    let parts: Vec<Value> = m
        .parts
        .iter()
        .map(|p| match p {
            Part::Text(t) => json!({ "type": "text", "text": t }),
            Part::Png(png) => json!({
                "type": "image",
                "source": { "type": "base64", "media_type": "image/png", "data": b64(png) }
            }),
        })
        .collect();
    json!({ "role": role, "content": parts })
}

fn gemini_content(m: &Message) -> Value {
    let role = if m.role == Role::Assistant { "model" } else { "user" };
    let parts: Vec<Value> = m
        .parts
        .iter()
        .map(|p| match p {
            Part::Text(t) => json!({ "text": t }),
            Part::Png(png) => json!({ "inlineData": { "mimeType": "image/png", "data": b64(png) } }),
        })
        .collect();
    json!({ "role": role, "parts": parts })
}

/// Why a 200 reply could not be used.
#[derive(Debug, PartialEq, Eq)]
pub(crate) enum ParseError {
    Malformed(String),
    Empty(String),
}

fn count(v: &Value) -> u64 {
    v.as_u64().unwrap_or(0)
}

/// What a successful response body says.
#[derive(Debug, PartialEq)]
pub(crate) struct Parsed {
    pub text: String,
    pub usage: Usage,
    /// The tokens' log-probabilities, where the reply has any that can be read (never an
    /// error: a reply is as good without them).
    pub logprobs: Option<Vec<RawToken>>,
}

/// The reply text, token usage and log-probabilities of a successful response body.
pub(crate) fn parse(provider: Provider, body: &str) -> Result<Parsed, ParseError> {
    let v: Value = serde_json::from_str(body).map_err(|e| ParseError::Malformed(format!("not JSON ({e})")))?;
    if !v.is_object() {
        return Err(ParseError::Malformed("the reply is not a JSON object".into()));
    }
    match provider {
        Provider::OpenAi => {
            let choices = v
                .get("choices")
                .and_then(Value::as_array)
                .ok_or_else(|| ParseError::Malformed("no `choices` array".into()))?;
            let first = choices.first().ok_or_else(|| ParseError::Empty("empty `choices` list".into()))?;
            let content = first.get("message").and_then(|m| m.get("content")).unwrap_or(&Value::Null);
            let text = match content {
                Value::String(s) => s.clone(),
                Value::Array(parts) => {
                    parts.iter().filter_map(|p| p.get("text").and_then(Value::as_str)).collect::<Vec<_>>().join("")
                }
                Value::Null => {
                    let reason = first.get("finish_reason").and_then(Value::as_str).unwrap_or("none");
                    return Err(ParseError::Empty(format!("null content, finish_reason {reason}")));
                }
                _ => return Err(ParseError::Malformed("`message.content` is neither text nor parts".into())),
            };
            let u = v.get("usage").cloned().unwrap_or(Value::Null);
            Ok(Parsed {
                text,
                usage: Usage {
                    input_tokens: count(&u["prompt_tokens"]),
                    output_tokens: count(&u["completion_tokens"]),
                },
                logprobs: logprobs::read_openai(first),
            })
        }
        Provider::Anthropic => {
            if v.get("type").and_then(Value::as_str) == Some("error") {
                return Err(ParseError::Malformed(error_message(&v).unwrap_or_else(|| "error object".into())));
            }
            let content = v
                .get("content")
                .and_then(Value::as_array)
                .ok_or_else(|| ParseError::Malformed("no `content` array".into()))?;
            let text: Vec<&str> = content
                .iter()
                .filter(|b| b.get("type").and_then(Value::as_str) == Some("text"))
                .filter_map(|b| b.get("text").and_then(Value::as_str))
                .collect();
            if text.is_empty() {
                let reason = v.get("stop_reason").and_then(Value::as_str).unwrap_or("none");
                return Err(ParseError::Empty(format!("no text block, stop_reason {reason}")));
            }
            let u = v.get("usage").cloned().unwrap_or(Value::Null);
            Ok(Parsed {
                text: text.join(""),
                usage: Usage { input_tokens: count(&u["input_tokens"]), output_tokens: count(&u["output_tokens"]) },
                // The Messages API reports no log-probabilities.
                logprobs: None,
            })
        }
        Provider::Gemini => {
            let candidates = v.get("candidates").and_then(Value::as_array);
            let Some(first) = candidates.and_then(|c| c.first()) else {
                let why = v
                    .get("promptFeedback")
                    .and_then(|p| p.get("blockReason"))
                    .and_then(Value::as_str)
                    .map_or("no candidates".to_string(), |r| format!("prompt blocked: {r}"));
                return Err(ParseError::Empty(why));
            };
            let parts = first.get("content").and_then(|c| c.get("parts")).and_then(Value::as_array);
            let text: Vec<&str> =
                parts.into_iter().flatten().filter_map(|p| p.get("text").and_then(Value::as_str)).collect();
            if text.is_empty() {
                let reason = first.get("finishReason").and_then(Value::as_str).unwrap_or("none");
                return Err(ParseError::Empty(format!("no text part, finishReason {reason}")));
            }
            let u = v.get("usageMetadata").cloned().unwrap_or(Value::Null);
            Ok(Parsed {
                text: text.join(""),
                usage: Usage {
                    input_tokens: count(&u["promptTokenCount"]),
                    output_tokens: count(&u["candidatesTokenCount"]),
                },
                logprobs: logprobs::read_gemini(first),
            })
        }
    }
}

fn error_message(v: &Value) -> Option<String> {
    let e = v.get("error")?;
    e.get("message").and_then(Value::as_str).map(str::to_string).or_else(|| e.as_str().map(str::to_string))
}

/// A short description of an error response body (the API's `error.message` when present).
pub(crate) fn error_detail(body: &str) -> String {
    if let Ok(v) = serde_json::from_str::<Value>(body)
        && let Some(m) = error_message(&v)
    {
        return m;
    }
    let t = body.trim();
    if t.is_empty() {
        return "empty body".into();
    }
    let mut s: String = t.chars().take(200).collect();
    if t.chars().count() > 200 {
        s.push('…');
    }
    s
}
