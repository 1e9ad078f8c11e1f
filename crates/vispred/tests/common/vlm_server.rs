//! A local server speaking the three VLM APIs for the CLI tests, with scripted faults, and
//! how the tests run vispred against it.

use std::path::Path;
use std::process::{Command, Output};
use std::sync::{Arc, Mutex};

use serde_json::{Value, json};

use super::Api;

pub const KEY: &str = "sk-cli-test-DO-NOT-LEAK-7c1f";

pub fn vispred(args: &[&str], cache: &Path, key_var: &str) -> Output {
    vispred_with_key(args, cache, key_var, KEY)
}

pub fn vispred_with_key(args: &[&str], cache: &Path, key_var: &str, key: &str) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vispred"))
        .args(args)
        .env("VISPRED_CACHE_DIR", cache)
        .env_remove("OPENAI_API_KEY")
        .env_remove("ANTHROPIC_API_KEY")
        .env_remove("GEMINI_API_KEY")
        .env_remove("VISPRED_VLM_BASE_URL")
        .env(key_var, key)
        .output()
        .unwrap()
}

pub fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// The user text of a request, in any of the three formats.
pub fn user_text(api: Api, body: &Value) -> String {
    let parts = match api {
        Api::OpenAi => body["messages"].as_array().and_then(|m| m.last()).map(|m| m["content"].clone()),
        Api::Anthropic => body["messages"].as_array().and_then(|m| m.last()).map(|m| m["content"].clone()),
        Api::Gemini => body["contents"].as_array().and_then(|m| m.last()).map(|m| m["parts"].clone()),
    };
    parts
        .and_then(|p| p.as_array().cloned())
        .unwrap_or_default()
        .iter()
        .filter_map(|p| p["text"].as_str().map(str::to_string))
        .collect()
}

/// What a server does to a request instead of answering it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Fault {
    /// Answers this HTTP status (with `Retry-After: 0` on 429).
    Status(u16),
    /// Reads the request and never answers (the connection is held open).
    Hang,
    /// Answers 200 with the first half of the JSON body.
    Truncate,
    /// Answers 200 with a reply that holds no text.
    Empty,
    /// Answers (OpenAI) with no `usage`, as if the request had cost nothing.
    NoUsage,
}

/// A server for `api` that checks auth and answers with `answer(user_text)`. Returns the base
/// URL to pass and the request log.
pub fn server(api: Api, answer: impl Fn(&str) -> String + Send + 'static) -> (String, Arc<Mutex<Vec<String>>>) {
    faulty_server(api, answer, |_| None)
}

/// [`server`], where request `k` (from 0, every HTTP request counted) gets `fault(k)` when it
/// says so.
pub fn faulty_server(
    api: Api,
    answer: impl Fn(&str) -> String + Send + 'static,
    fault: impl Fn(usize) -> Option<Fault> + Send + 'static,
) -> (String, Arc<Mutex<Vec<String>>>) {
    let server = tiny_http::Server::http("127.0.0.1:0").unwrap();
    let addr = format!("http://{}", server.server_addr().to_ip().unwrap());
    let log = Arc::new(Mutex::new(Vec::new()));
    let log2 = log.clone();
    std::thread::spawn(move || {
        for (k, mut rq) in server.incoming_requests().enumerate() {
            let header = |name: &'static str| {
                rq.headers()
                    .iter()
                    .find(|h| h.field.as_str().as_str().eq_ignore_ascii_case(name))
                    .map(|h| h.value.to_string())
            };
            let authorised = match api {
                Api::OpenAi => header("Authorization") == Some(format!("Bearer {KEY}")),
                Api::Anthropic => header("x-api-key").as_deref() == Some(KEY) && header("anthropic-version").is_some(),
                Api::Gemini => header("x-goog-api-key").as_deref() == Some(KEY),
            };
            let path_ok = match api {
                Api::OpenAi => rq.url().ends_with("/chat/completions"),
                Api::Anthropic => rq.url() == "/v1/messages",
                Api::Gemini => rq.url().ends_with(":generateContent"),
            };
            let mut body = String::new();
            rq.as_reader().read_to_string(&mut body).unwrap();
            let v: Value = serde_json::from_str(&body).unwrap_or(Value::Null);
            let user = user_text(api, &v);
            let fault = fault(k);
            if fault.is_none() {
                log2.lock().unwrap().push(user.clone());
            }
            let resp = match fault {
                Some(Fault::Hang) => {
                    std::thread::spawn(move || {
                        std::thread::sleep(std::time::Duration::from_secs(60));
                        drop(rq);
                    });
                    continue;
                }
                Some(Fault::Status(status)) => {
                    let mut resp =
                        tiny_http::Response::from_string(json!({"error": {"message": "overloaded"}}).to_string())
                            .with_status_code(status);
                    if status == 429 {
                        resp = resp.with_header(tiny_http::Header::from_bytes("Retry-After", "0").unwrap());
                    }
                    resp
                }
                Some(Fault::Truncate) => {
                    let full = api.reply(&answer(&user));
                    tiny_http::Response::from_string(&full[..full.len() / 2])
                }
                Some(Fault::NoUsage) => {
                    assert_eq!(api, Api::OpenAi, "a reply without usage is scripted for OpenAI");
                    let r = json!({"choices": [{"message": {"role": "assistant", "content": answer(&user)}}]});
                    tiny_http::Response::from_string(r.to_string())
                }
                Some(Fault::Empty) => {
                    assert_eq!(api, Api::OpenAi, "an empty reply is scripted for OpenAI");
                    let empty = json!({"choices": [{"message": {"role": "assistant", "content": null}, "finish_reason": "content_filter"}]});
                    tiny_http::Response::from_string(empty.to_string())
                }
                None if !authorised || !path_ok => {
                    tiny_http::Response::from_string(json!({"error": {"message": "bad request"}}).to_string())
                        .with_status_code(401)
                }
                None => tiny_http::Response::from_string(api.reply(&answer(&user))),
            };
            let _ = rq.respond(resp);
        }
    });
    let base = match api {
        Api::OpenAi => format!("{addr}/v1"),
        _ => addr,
    };
    (base, log)
}
