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
