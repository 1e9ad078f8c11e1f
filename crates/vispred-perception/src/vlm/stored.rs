//! The SQLite cache as the VLM clients' reply cache. What is stored: provider, model, a
//! description of the request (texts and image hashes, never keys or headers) and the reply.

use serde_json::{Value, json};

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
        Ok(Some(CachedReply {
            text: text.to_string(),
            usage: Usage {
                input_tokens: v.get("input_tokens").and_then(Value::as_u64).unwrap_or(0),
                output_tokens: v.get("output_tokens").and_then(Value::as_u64).unwrap_or(0),
            },
        }))
    }

    fn put(&self, key: &[u8; 32], request: &Request, reply: &CachedReply) -> Result<(), ReplyCacheError> {
        let response = json!({
            "text": reply.text,
            "input_tokens": reply.usage.input_tokens,
            "output_tokens": reply.usage.output_tokens,
        });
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
    use crate::vlm::Message;

    fn stored() -> StoredReplies {
        let cache = Arc::new(Cache::in_memory().unwrap());
        StoredReplies { cache, provider: "openai".into(), model: "m".into() }
    }

    #[test]
    fn a_reply_comes_back_as_stored_and_a_damaged_entry_is_an_error_naming_its_model() {
        let s = stored();
        let request = Request { messages: vec![Message::system("hi")], temperature: 0.0, max_tokens: 8, seed: None };
        let reply = CachedReply { text: "1. yes".into(), usage: Usage { input_tokens: 3, output_tokens: 2 } };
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
}
