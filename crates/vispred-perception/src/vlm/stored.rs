//! The SQLite cache as the VLM clients' reply cache. What is stored: provider, model, a
//! description of the request (texts and image hashes, never keys or headers) and the reply:
//! a JSON object with `text`, `input_tokens`, `output_tokens` and, where the reply had token
//! log-probabilities, `logprobs` (byte ranges on `text`, log-probabilities and short
//! alternatives, so a rerun from the cache gives the same confidences bit for bit). Entries
//! written before `logprobs` existed read as replies without them.

use serde_json::{Value, json};

use super::logprobs;
use super::{CachedReply, Part, ReplyCache, ReplyCacheError, Request, Role, Usage};
use crate::cache::{Cache, CachedResponse, ResponseKey};

/// Keeps the request description next to the reply, for people reading the cache.
pub struct StoredReplies {
    pub cache: std::sync::Arc<Cache>,
    pub provider: String,
    pub model: String,
}

impl ReplyCache for StoredReplies {
    fn get(&self, key: &[u8; 32]) -> Result<Option<CachedReply>, ReplyCacheError> {
        let Some(hit) = self.cache.get_response(&ResponseKey(*key))? else {
            return Ok(None);
        };
        let v: Value = serde_json::from_str(&hit.response).map_err(|source| ReplyCacheError::Json {
            provider: hit.provider.clone(),
            model: hit.model.clone(),
            source,
        })?;
        let text = v.get("text").and_then(Value::as_str).ok_or(ReplyCacheError::NoText)?;
        // Damaged log-probabilities cost the confidences, never the reply.
        let logprobs = v.get("logprobs").and_then(|l| logprobs::from_json(l, text));
        Ok(Some(CachedReply {
            text: text.to_string(),
            usage: Usage {
                input_tokens: v.get("input_tokens").and_then(Value::as_u64).unwrap_or(0),
                output_tokens: v.get("output_tokens").and_then(Value::as_u64).unwrap_or(0),
            },
            logprobs,
        }))
    }

    fn put(&self, key: &[u8; 32], request: &Request, reply: &CachedReply) -> Result<(), ReplyCacheError> {
        let mut response = json!({
            "text": reply.text,
            "input_tokens": reply.usage.input_tokens,
            "output_tokens": reply.usage.output_tokens,
        });
        if let Some(tokens) = &reply.logprobs {
            response["logprobs"] = logprobs::to_json(tokens);
        }
        self.cache.put_response(
            &ResponseKey(*key),
            &CachedResponse {
                provider: self.provider.clone(),
                model: self.model.clone(),
                request: describe(request),
                response: response.to_string(),
            },
        )?;
        Ok(())
    }
}

/// The request as JSON with images replaced by their content hashes.
fn describe(request: &Request) -> String {
    let messages: Vec<Value> = request
        .messages
        .iter()
        .map(|m| {
            let role = match m.role {
                Role::System => "system",
                Role::User => "user",
                Role::Assistant => "assistant",
            };
            let parts: Vec<Value> = m
                .parts
                .iter()
                .map(|p| match p {
                    Part::Text(t) => json!({ "text": t }),
                    Part::Png(png) => {
                        json!({ "png_blake3": blake3::hash(png).to_hex().to_string(), "bytes": png.len() })
                    }
                })
                .collect();
            json!({ "role": role, "parts": parts })
        })
        .collect();
    json!({
        "messages": messages,
        "temperature": request.temperature,
        "max_tokens": request.max_tokens,
        "seed": request.seed,
    })
    .to_string()
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::vlm::{Message, TokenLogprob};

    fn stored() -> StoredReplies {
        let cache = Arc::new(Cache::in_memory().unwrap());
        StoredReplies { cache, provider: "openai".into(), model: "m".into() }
    }

    #[test]
    fn a_reply_comes_back_as_stored_and_a_damaged_entry_is_an_error_naming_its_model() {
        let s = stored();
        let request = Request { messages: vec![Message::system("hi")], temperature: 0.0, max_tokens: 8, seed: None };
        let reply =
            CachedReply { text: "1. yes".into(), usage: Usage { input_tokens: 3, output_tokens: 2 }, logprobs: None };
        assert!(s.get(&[1; 32]).unwrap().is_none());
        s.put(&[1; 32], &request, &reply).unwrap();
        assert_eq!(s.get(&[1; 32]).unwrap(), Some(reply));

        let damaged = |response: &str| CachedResponse {
            provider: "openai".into(),
            model: "m".into(),
            request: String::new(),
            response: response.into(),
        };
        s.cache.put_response(&ResponseKey([2; 32]), &damaged("{not json")).unwrap();
        let e = s.get(&[2; 32]).unwrap_err();
        assert!(matches!(e, ReplyCacheError::Json { .. }) && e.to_string().contains("openai:m"), "{e}");
        assert!(std::error::Error::source(&e).is_some());
        s.cache.put_response(&ResponseKey([3; 32]), &damaged("{\"usage\": 1}")).unwrap();
        assert!(matches!(s.get(&[3; 32]), Err(ReplyCacheError::NoText)));
    }

    #[test]
    fn log_probabilities_are_kept_bit_for_bit_and_old_or_damaged_entries_read_without() {
        let s = stored();
        let request = Request { messages: vec![Message::system("hi")], temperature: 0.0, max_tokens: 8, seed: None };
        let lp = -0.287_682_072_451_780_9_f64;
        let tokens = vec![
            TokenLogprob { start: 0, end: 3, logprob: -1e-9, top: vec![] },
            TokenLogprob { start: 3, end: 6, logprob: lp, top: vec![(" no".into(), -1.386_294_361_119_890_6)] },
        ];
        let reply = CachedReply { text: "1. yes".into(), usage: Usage::default(), logprobs: Some(tokens.clone()) };
        s.put(&[1; 32], &request, &reply).unwrap();
        let back = s.get(&[1; 32]).unwrap().unwrap();
        assert_eq!(back, reply);
        let bits = |t: &[TokenLogprob]| t.iter().map(|t| t.logprob.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(back.logprobs.as_deref().unwrap()), bits(&tokens));

        let entry = |response: &str| CachedResponse {
            provider: "openai".into(),
            model: "m".into(),
            request: String::new(),
            response: response.into(),
        };
        // Written before log-probabilities were kept.
        s.cache.put_response(&ResponseKey([2; 32]), &entry(r#"{"text": "1. yes", "input_tokens": 1}"#)).unwrap();
        // Log-probabilities damaged, or not about this text.
        s.cache
            .put_response(&ResponseKey([3; 32]), &entry(r#"{"text": "1. yes", "logprobs": [[0, 600, -0.1, []]]}"#))
            .unwrap();
        s.cache.put_response(&ResponseKey([4; 32]), &entry(r#"{"text": "1. yes", "logprobs": "lots"}"#)).unwrap();
        for key in [2, 3, 4] {
            let hit = s.get(&[key; 32]).unwrap().unwrap();
            assert_eq!((hit.text.as_str(), hit.logprobs), ("1. yes", None), "entry {key}");
        }
    }
}
