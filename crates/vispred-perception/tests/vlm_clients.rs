//! The VLM clients against local HTTP servers that check each request against its API's
//! documented format and answer with scripted replies, including injected faults.

use std::collections::HashMap;
use std::io::{Read, Write};
use std::net::TcpListener;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use base64::Engine;
use serde_json::{Value, json};
use vispred_perception::vlm::*;

const KEY: &str = "sk-test-SECRET-0123456789";
const PNG: &[u8] = b"\x89PNG\r\n\x1a\nnot-really-a-png-but-bytes";

/// What a test server saw.
#[derive(Clone, Debug)]
struct Seen {
    path: String,
    headers: HashMap<String, String>,
    body: Value,
}

/// A tiny_http server answering each request with `script(n, seen)`; returns its base URL.
fn serve(
    script: impl Fn(usize, &Seen) -> (u16, Vec<(String, String)>, String) + Send + 'static,
) -> (String, Arc<Mutex<Vec<Seen>>>) {
    let server = tiny_http::Server::http("127.0.0.1:0").unwrap();
    let base = format!("http://{}", server.server_addr().to_ip().unwrap());
    let log = Arc::new(Mutex::new(Vec::new()));
    let log2 = log.clone();
    std::thread::spawn(move || {
        for (n, mut rq) in server.incoming_requests().enumerate() {
            let mut body = String::new();
            rq.as_reader().read_to_string(&mut body).unwrap();
            let seen = Seen {
                path: rq.url().to_string(),
                headers: rq
                    .headers()
                    .iter()
                    .map(|h| (h.field.as_str().as_str().to_ascii_lowercase(), h.value.as_str().to_string()))
                    .collect(),
                body: serde_json::from_str(&body).unwrap_or(Value::Null),
            };
            log2.lock().unwrap().push(seen.clone());
            let (status, headers, text) = script(n, &seen);
            let mut resp = tiny_http::Response::from_string(text).with_status_code(status);
            for (k, v) in headers {
                resp.add_header(tiny_http::Header::from_bytes(k.as_bytes(), v.as_bytes()).unwrap());
            }
            let _ = rq.respond(resp);
        }
    });
    (base, log)
}

fn request() -> Request {
    Request {
        messages: vec![
            Message::system("Answer each assertion with True or False."),
            Message::user(vec![Part::Text("1. block3 is on block4".into()), Part::Png(Arc::new(PNG.to_vec()))]),
        ],
        temperature: 0.0,
        max_tokens: 256,
        seed: Some(7),
    }
}

fn fast_config(base: &str) -> ClientConfig {
    ClientConfig {
        base_url: Some(base.to_string()),
        connect_timeout: Duration::from_secs(2),
        read_timeout: Duration::from_millis(500),
        max_attempts: 3,
        initial_backoff: Duration::from_millis(10),
        max_backoff: Duration::from_millis(200),
        max_concurrent: 4,
        logprobs: true,
    }
}

fn b64(bytes: &[u8]) -> String {
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

fn openai_ok(text: &str) -> String {
    json!({"id": "chatcmpl-1", "object": "chat.completion", "choices": [{"index": 0, "message": {"role": "assistant", "content": text}, "finish_reason": "stop"}], "usage": {"prompt_tokens": 11, "completion_tokens": 3, "total_tokens": 14}}).to_string()
}

#[test]
fn openai_requests_follow_the_chat_completions_format() {
    let (base, log) = serve(|_, _| (200, vec![], openai_ok("1. block3 is on block4: True")));
    let c =
        VlmClient::new("openai:gpt-4o".parse().unwrap(), fast_config(&format!("{base}/v1")), Some(KEY.into()), None)
            .unwrap();
    let r = c.complete(&request()).unwrap();
    assert_eq!(r.text, "1. block3 is on block4: True");
    assert_eq!(r.usage, Usage { input_tokens: 11, output_tokens: 3 });
    let seen = &log.lock().unwrap()[0];
    assert_eq!(seen.path, "/v1/chat/completions");
    assert_eq!(seen.headers["authorization"], format!("Bearer {KEY}"));
    assert_eq!(seen.headers["content-type"], "application/json");
    let b = &seen.body;
    assert_eq!(b["model"], "gpt-4o");
    assert_eq!(b["temperature"].as_f64(), Some(0.0));
    assert_eq!(b["max_tokens"].as_u64(), Some(256));
    assert_eq!(b["seed"].as_u64(), Some(7));
    assert_eq!(b["messages"][0], json!({"role": "system", "content": "Answer each assertion with True or False."}));
    assert_eq!(b["messages"][1]["role"], "user");
    assert_eq!(b["messages"][1]["content"][0], json!({"type": "text", "text": "1. block3 is on block4"}));
    assert_eq!(b["messages"][1]["content"][1]["type"], "image_url");
    assert_eq!(b["messages"][1]["content"][1]["image_url"]["url"], format!("data:image/png;base64,{}", b64(PNG)));
}

#[test]
fn anthropic_requests_follow_the_messages_format() {
    let (base, log) = serve(|_, _| {
        (200, vec![], json!({"id": "msg_1", "type": "message", "role": "assistant", "model": "claude", "content": [{"type": "text", "text": "1. yes: True"}], "stop_reason": "end_turn", "usage": {"input_tokens": 20, "output_tokens": 4}}).to_string())
    });
    let c = VlmClient::new("anthropic:claude-sonnet-4-5".parse().unwrap(), fast_config(&base), Some(KEY.into()), None)
        .unwrap();
    let r = c.complete(&request()).unwrap();
    assert_eq!(r.text, "1. yes: True");
    assert_eq!(r.usage, Usage { input_tokens: 20, output_tokens: 4 });
    let seen = &log.lock().unwrap()[0];
    assert_eq!(seen.path, "/v1/messages");
    assert_eq!(seen.headers["x-api-key"], KEY);
    assert_eq!(seen.headers["anthropic-version"], "2023-06-01");
    assert!(!seen.headers.contains_key("authorization"));
    let b = &seen.body;
    assert_eq!(b["model"], "claude-sonnet-4-5");
    assert_eq!(b["max_tokens"].as_u64(), Some(256));
    assert_eq!(b["system"], "Answer each assertion with True or False.");
    assert_eq!(b["messages"].as_array().unwrap().len(), 1, "system is not a message role here");
    assert_eq!(b["messages"][0]["role"], "user");
    assert_eq!(
        b["messages"][0]["content"][1],
        json!({"type": "image", "source": {"type": "base64", "media_type": "image/png", "data": b64(PNG)}})
    );
}

#[test]
fn gemini_requests_follow_the_generate_content_format() {
    let (base, log) = serve(|_, _| {
        (200, vec![], json!({"candidates": [{"content": {"role": "model", "parts": [{"text": "1. x: "}, {"text": "False"}]}, "finishReason": "STOP"}], "usageMetadata": {"promptTokenCount": 30, "candidatesTokenCount": 5, "totalTokenCount": 35}}).to_string())
    });
    let c =
        VlmClient::new("gemini:gemini-1.5-pro".parse().unwrap(), fast_config(&base), Some(KEY.into()), None).unwrap();
    let r = c.complete(&request()).unwrap();
    assert_eq!(r.text, "1. x: False");
    assert_eq!(r.usage, Usage { input_tokens: 30, output_tokens: 5 });
    let seen = &log.lock().unwrap()[0];
    assert_eq!(seen.path, "/v1beta/models/gemini-1.5-pro:generateContent");
    assert_eq!(seen.headers["x-goog-api-key"], KEY);
    let b = &seen.body;
    assert_eq!(b["systemInstruction"], json!({"parts": [{"text": "Answer each assertion with True or False."}]}));
    assert_eq!(b["contents"][0]["role"], "user");
    assert_eq!(b["contents"][0]["parts"][1], json!({"inlineData": {"mimeType": "image/png", "data": b64(PNG)}}));
    assert_eq!(b["generationConfig"]["maxOutputTokens"].as_u64(), Some(256));
    assert_eq!(b["generationConfig"]["temperature"].as_f64(), Some(0.0));
}

/// An in-memory reply cache.
#[derive(Default)]
struct MemCache(Mutex<HashMap<[u8; 32], CachedReply>>);

impl ReplyCache for MemCache {
    fn get(&self, key: &[u8; 32]) -> Result<Option<CachedReply>, ReplyCacheError> {
        Ok(self.0.lock().unwrap().get(key).cloned())
    }
    fn put(&self, key: &[u8; 32], _request: &Request, reply: &CachedReply) -> Result<(), ReplyCacheError> {
        self.0.lock().unwrap().insert(*key, reply.clone());
        Ok(())
    }
}

#[test]
fn a_rerun_makes_no_requests_and_gives_the_same_reply() {
    let (base, log) = serve(|n, _| (200, vec![], openai_ok(&format!("reply {n}"))));
    let cache = Arc::new(MemCache::default());
    let c =
        VlmClient::new("openai:m".parse().unwrap(), fast_config(&base), Some(KEY.into()), Some(cache.clone())).unwrap();
    let first = c.complete(&request()).unwrap();
    let again =
        VlmClient::new("openai:m".parse().unwrap(), fast_config(&base), Some(KEY.into()), Some(cache.clone())).unwrap();
    let second = again.complete(&request()).unwrap();
    assert_eq!(log.lock().unwrap().len(), 1);
    assert_eq!(first.text, second.text);
    assert!(second.cached && second.attempts == 0);
    assert_eq!(again.accounting().cache_hits, 1);
    assert_eq!(again.accounting().http_requests, 0);
    // Any change to the request is a different key.
    let mut other = request();
    other.temperature = 0.5;
    assert_ne!(c.cache_key(&request()), c.cache_key(&other));
    let mut img = request();
    img.messages[1].parts[1] = Part::Png(Arc::new(b"other".to_vec()));
    assert_ne!(c.cache_key(&request()), c.cache_key(&img));
    // No key material in the cache.
    for v in cache.0.lock().unwrap().values() {
        assert!(!v.text.contains(KEY));
    }
}

#[test]
fn rate_limits_are_retried_after_the_servers_delay() {
    // `fast_config` backs off from 10 ms, capped at 200 ms: the server's delay replaces the
    // backoff, and is itself capped.
    let cases = [("0.125", Duration::from_millis(125)), ("0.3", Duration::from_millis(200))];
    for (retry_after, wait) in cases {
        let (base, log) = serve(move |n, _| match n {
            0 => (
                429,
                vec![("Retry-After".into(), retry_after.into())],
                json!({"error": {"message": "slow down"}}).to_string(),
            ),
            _ => (200, vec![], openai_ok("ok")),
        });
        let c = VlmClient::new("openai:m".parse().unwrap(), fast_config(&base), Some(KEY.into()), None).unwrap();
        let r = c.complete(&request()).unwrap();
        assert_eq!(r.text, "ok");
        assert_eq!(r.attempts, 2);
        assert_eq!(log.lock().unwrap().len(), 2);
        let a = c.accounting();
        assert_eq!((a.retries, a.http_requests, a.answered, a.failures), (1, 2, 1, 0));
        assert_eq!(a.backoff, wait, "Retry-After: {retry_after}");
    }
}

#[test]
fn server_errors_are_retried_then_reported_with_provider_and_cause() {
    let (base, _) =
        serve(|n, _| if n < 2 { (503, vec![], "overloaded".into()) } else { (200, vec![], openai_ok("fine")) });
    let c = VlmClient::new("openai:m".parse().unwrap(), fast_config(&base), Some(KEY.into()), None).unwrap();
    assert_eq!(c.complete(&request()).unwrap().attempts, 3);
    assert_backed_off_twice_exponentially(&c);
    let (base, log) = serve(|_, _| (500, vec![], json!({"error": {"message": "internal"}}).to_string()));
    let c = VlmClient::new("openai:m".parse().unwrap(), fast_config(&base), Some(KEY.into()), None).unwrap();
    let e = c.complete(&request()).unwrap_err().to_string();
    assert!(e.starts_with("openai: HTTP 500") && e.contains("internal"), "{e}");
    assert_eq!(log.lock().unwrap().len(), 3, "bounded attempts");
    // A client error is not retried, and never shows the key even if the server echoes it.
    let (base, log) =
        serve(|_, _| (401, vec![], json!({"error": {"message": format!("invalid key {KEY}")}}).to_string()));
    let c = VlmClient::new("anthropic:m".parse().unwrap(), fast_config(&base), Some(KEY.into()), None).unwrap();
    let e = c.complete(&request()).unwrap_err().to_string();
    assert!(e.contains("HTTP 401") && !e.contains(KEY), "{e}");
    assert_eq!(log.lock().unwrap().len(), 1);
    assert!(!format!("{c:?}").contains(KEY));
}

/// Two waits without `Retry-After`: 10 ms then 20 ms (`fast_config`), each jittered to 50–100 %.
fn assert_backed_off_twice_exponentially(c: &VlmClient) {
    let (least, most) = (Duration::from_millis(5 + 10), Duration::from_millis(10 + 20));
    let waited = c.accounting().backoff;
    assert!(least <= waited && waited <= most, "waited {waited:?} between attempts");
}

/// A raw TCP server: `handle(n, stream)` does anything, e.g. hang or close.
fn raw(handle: impl Fn(usize, std::net::TcpStream) + Send + Sync + 'static) -> (String, Arc<AtomicUsize>) {
    let l = TcpListener::bind("127.0.0.1:0").unwrap();
    let base = format!("http://{}", l.local_addr().unwrap());
    let count = Arc::new(AtomicUsize::new(0));
    let c2 = count.clone();
    let handle = Arc::new(handle);
    std::thread::spawn(move || {
        for s in l.incoming() {
            let Ok(mut s) = s else { continue };
            let n = c2.fetch_add(1, Ordering::SeqCst);
            let h = handle.clone();
            std::thread::spawn(move || {
                let mut buf = [0u8; 65536];
                let _ = s.set_read_timeout(Some(Duration::from_millis(200)));
                let _ = s.read(&mut buf);
                h(n, s);
            });
        }
    });
    (base, count)
}

#[test]
fn hung_connections_time_out_and_are_retried() {
    // The server answers nothing and closes after 3 s; a client that waited for that would
    // report the closed connection instead of its own read timeout (500 ms).
    let (base, count) = raw(|_, s| {
        std::thread::sleep(Duration::from_secs(3));
        drop(s);
    });
    let c = VlmClient::new("gemini:m".parse().unwrap(), fast_config(&base), Some(KEY.into()), None).unwrap();
    let e = c.complete(&request()).unwrap_err();
    assert!(
        matches!(&e, VlmError::Transport { provider: Provider::Gemini, what, attempts: 3, .. }
            if what == "timed out (receive response)"),
        "{e:?}"
    );
    assert!(e.to_string().starts_with("gemini: timed out (receive response) after 3 attempt(s) to http://"), "{e}");
    assert_eq!(count.load(Ordering::SeqCst), 3, "one connection per attempt, each abandoned");
    let a = c.accounting();
    assert_eq!((a.http_requests, a.retries, a.answered, a.failures), (3, 2, 0, 1));
    assert_backed_off_twice_exponentially(&c);
}

#[test]
fn resets_and_truncated_replies_are_retried() {
    let (base, count) = raw(|n, mut s| {
        if n == 0 {
            drop(s); // closed without a reply
        } else if n == 1 {
            let body = &openai_ok("ok")[..30];
            let _ = write!(
                s,
                "HTTP/1.1 200 OK\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
                body.len()
            );
        } else {
            let body = openai_ok("third time");
            let _ = write!(
                s,
                "HTTP/1.1 200 OK\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
                body.len()
            );
        }
    });
    let c = VlmClient::new("openai:m".parse().unwrap(), fast_config(&base), Some(KEY.into()), None).unwrap();
    let r = c.complete(&request()).unwrap();
    assert_eq!(r.text, "third time");
    assert_eq!(count.load(Ordering::SeqCst), 3);
    // Always truncated: a clear error, not a panic.
    let (base, _) = serve(|_, _| (200, vec![], "{\"choices\": [{\"message\": {\"content\": \"tru".into()));
    let c = VlmClient::new("openai:m".parse().unwrap(), fast_config(&base), Some(KEY.into()), None).unwrap();
    let e = c.complete(&request()).unwrap_err().to_string();
    assert!(e.starts_with("openai: malformed reply") && e.contains("not JSON"), "{e}");
}

#[test]
fn empty_choice_lists_are_reported() {
    let (base, _) = serve(|_, _| (200, vec![], json!({"choices": [], "usage": {}}).to_string()));
    let c = VlmClient::new("openai:m".parse().unwrap(), fast_config(&base), Some(KEY.into()), None).unwrap();
    let e = c.complete(&request()).unwrap_err().to_string();
    assert!(e.contains("has no text") && e.contains("empty `choices` list"), "{e}");
    let (base, _) = serve(|_, _| (200, vec![], json!({"promptFeedback": {"blockReason": "SAFETY"}}).to_string()));
    let c = VlmClient::new("gemini:m".parse().unwrap(), fast_config(&base), Some(KEY.into()), None).unwrap();
    assert!(c.complete(&request()).unwrap_err().to_string().contains("prompt blocked: SAFETY"));
}

#[test]
fn a_missing_key_is_a_clear_error_except_for_local_servers() {
    let spec: VlmSpec = "anthropic:m".parse().unwrap();
    // SAFETY-free: only reads the environment; the variable is absent in test runs.
    if std::env::var("ANTHROPIC_API_KEY").is_err() {
        let e = VlmClient::new(spec, ClientConfig::default(), None, None).unwrap_err();
        assert_eq!(e.to_string(), "anthropic: no API key: set ANTHROPIC_API_KEY");
    }
    let (base, log) = serve(|_, _| (200, vec![], openai_ok("local")));
    if std::env::var("OPENAI_API_KEY").is_err() {
        let c = VlmClient::new("openai:llama".parse().unwrap(), fast_config(&base), None, None).unwrap();
        assert_eq!(c.complete(&request()).unwrap().text, "local");
        assert!(!log.lock().unwrap()[0].headers.contains_key("authorization"));
    }
    assert!("gpt-4o".parse::<VlmSpec>().unwrap_err().to_string().contains("PROVIDER:MODEL"));
    assert!("azure:x".parse::<VlmSpec>().unwrap_err().to_string().contains("unknown VLM provider"));
}

#[test]
fn the_concurrency_cap_holds_and_more_slots_run_more_at_once() {
    for cap in [2usize, 6] {
        let now = Arc::new(AtomicUsize::new(0));
        let peak = Arc::new(AtomicUsize::new(0));
        let (n2, p2) = (now.clone(), peak.clone());
        let (base, _) = raw(move |_, mut s| {
            let cur = n2.fetch_add(1, Ordering::SeqCst) + 1;
            p2.fetch_max(cur, Ordering::SeqCst);
            std::thread::sleep(Duration::from_millis(150));
            n2.fetch_sub(1, Ordering::SeqCst);
            let body = openai_ok("x");
            let _ = write!(s, "HTTP/1.1 200 OK\r\nContent-Length: {}\r\n\r\n{body}", body.len());
        });
        let mut cfg = fast_config(&base);
        cfg.max_concurrent = cap;
        let c = Arc::new(VlmClient::new("openai:m".parse().unwrap(), cfg, Some(KEY.into()), None).unwrap());
        let threads: Vec<_> = (0..6)
            .map(|i| {
                let c = c.clone();
                std::thread::spawn(move || {
                    let mut r = request();
                    r.seed = Some(i);
                    c.complete(&r).unwrap()
                })
            })
            .collect();
        threads.into_iter().for_each(|t| {
            t.join().unwrap();
        });
        let p = peak.load(Ordering::SeqCst);
        assert!(p <= cap, "cap {cap}, saw {p} at once");
        if cap == 6 {
            assert!(p > 2, "with 6 slots requests overlap (saw {p})");
        }
    }
}

/// A token's text, log-probability and alternatives.
type Piece<'a> = (&'a str, f64, &'a [(&'a str, f64)]);

/// An OpenAI reply whose tokens are `tokens`.
fn openai_scored(tokens: &[Piece<'_>]) -> String {
    let text: String = tokens.iter().map(|t| t.0).collect();
    let content: Vec<Value> = tokens
        .iter()
        .map(|(t, lp, top)| {
            let top: Vec<Value> = top.iter().map(|(a, l)| json!({"token": a, "logprob": l, "bytes": null})).collect();
            json!({"token": t, "logprob": lp, "bytes": t.as_bytes(), "top_logprobs": top})
        })
        .collect();
    let mut v: Value = serde_json::from_str(&openai_ok(&text)).unwrap();
    v["choices"][0]["logprobs"] = json!({"content": content, "refusal": null});
    v.to_string()
}

#[test]
fn log_probabilities_are_asked_for_where_the_api_has_them_and_read_back() {
    let (p, q) = (0.8f64, 0.15f64);
    let reply = openai_scored(&[
        ("1", 0.0, &[]),
        (". x:", 0.0, &[]),
        (" True", p.ln(), &[(" True", p.ln()), (" False", q.ln())]),
    ]);
    let (base, log) = serve(move |_, _| (200, vec![], reply.clone()));
    let c = VlmClient::new("openai:m".parse().unwrap(), fast_config(&base), Some(KEY.into()), None).unwrap();
    let scored = c.complete_scored(&request()).unwrap();
    assert_eq!(scored.reply.text, "1. x: True");
    let tokens = scored.logprobs.unwrap();
    assert_eq!(tokens.len(), 3);
    let c1 = answer_confidences(&scored.reply.text, &tokens, 1)[0];
    assert!((c1 - p / (p + q)).abs() < 1e-12, "{c1}");
    // `complete` does not ask for them; `complete_scored` does, with five alternatives.
    let mut other = request();
    other.seed = Some(8);
    c.complete(&other).unwrap();
    let seen = log.lock().unwrap().clone();
    assert_eq!((seen[0].body["logprobs"].as_bool(), seen[0].body["top_logprobs"].as_u64()), (Some(true), Some(5)));
    assert!(seen[1].body.get("logprobs").is_none() && seen[1].body.get("top_logprobs").is_none());
    // Switched off, they are not asked for.
    let off = ClientConfig { logprobs: false, ..fast_config(&base) };
    let c = VlmClient::new("openai:m".parse().unwrap(), off, Some(KEY.into()), None).unwrap();
    assert_eq!(c.complete_scored(&request()).unwrap().logprobs, None);
    assert!(log.lock().unwrap()[2].body.get("logprobs").is_none());

    // Gemini: `responseLogprobs` and `logprobs` in the generation config; the reply's
    // `logprobsResult`, with a zero log-probability left out as protobuf JSON does.
    let (base, log) = serve(|_, _| {
        let chosen = json!([{"token": "1. x:", "tokenId": 1}, {"token": " Fal", "tokenId": 2, "logProbability": (0.9f64).ln()}, {"token": "se", "tokenId": 3}]);
        let top = json!([{"candidates": [{"token": "1. x:"}]}, {"candidates": [{"token": " Fal", "logProbability": (0.9f64).ln()}, {"token": " True", "logProbability": (0.05f64).ln()}]}, {"candidates": []}]);
        (200, vec![], json!({"candidates": [{"content": {"role": "model", "parts": [{"text": "1. x: "}, {"text": "False"}]}, "finishReason": "STOP", "avgLogprobs": -0.03, "logprobsResult": {"topCandidates": top, "chosenCandidates": chosen}}], "usageMetadata": {"promptTokenCount": 30, "candidatesTokenCount": 3}}).to_string())
    });
    let c =
        VlmClient::new("gemini:gemini-2.0-flash".parse().unwrap(), fast_config(&base), Some(KEY.into()), None).unwrap();
    let scored = c.complete_scored(&request()).unwrap();
    let config = &log.lock().unwrap()[0].body["generationConfig"];
    assert_eq!((config["responseLogprobs"].as_bool(), config["logprobs"].as_u64()), (Some(true), Some(5)));
    let c1 = answer_confidences(&scored.reply.text, scored.logprobs.as_deref().unwrap(), 1)[0];
    assert!((c1 - 0.9 / 0.95).abs() < 1e-12, "{c1}");

    // Anthropic has none: nothing is asked for, the answer stays certain.
    let (base, log) = serve(|_, _| {
        (200, vec![], json!({"type": "message", "content": [{"type": "text", "text": "1. x: True"}], "usage": {"input_tokens": 20, "output_tokens": 4}}).to_string())
    });
    let c = VlmClient::new("anthropic:m".parse().unwrap(), fast_config(&base), Some(KEY.into()), None).unwrap();
    let scored = c.complete_scored(&request()).unwrap();
    assert_eq!(scored.logprobs, None);
    assert_eq!(answer_confidences(&scored.reply.text, &[], 1), vec![1.0]);
    assert!(!log.lock().unwrap()[0].body.to_string().contains("logprob"));
}

#[test]
fn a_server_rejecting_log_probabilities_is_asked_again_without_and_not_asked_again() {
    let (base, log) = serve(|_, seen| {
        if seen.body.get("logprobs").is_some() {
            let e = json!({"error": {"message": "logprobs is not supported with this model", "type": "invalid_request_error", "param": "logprobs"}});
            return (400, vec![], e.to_string());
        }
        (200, vec![], openai_ok("1. x: True"))
    });
    let c = VlmClient::new("openai:m".parse().unwrap(), fast_config(&base), Some(KEY.into()), None).unwrap();
    let scored = c.complete_scored(&request()).unwrap();
    assert_eq!((scored.reply.text.as_str(), scored.logprobs, scored.reply.attempts), ("1. x: True", None, 2));
    let mut other = request();
    other.seed = Some(9);
    c.complete_scored(&other).unwrap();
    let asked: Vec<bool> = log.lock().unwrap().iter().map(|s| s.body.get("logprobs").is_some()).collect();
    assert_eq!(asked, vec![true, false, false], "once rejected, never asked again");
    let a = c.accounting();
    assert_eq!((a.http_requests, a.retries, a.answered, a.failures), (3, 1, 2, 0));
    // A 400 about something else is the error it was, sent once.
    let (base, log) = serve(|_, _| (400, vec![], json!({"error": {"message": "max_tokens is too large"}}).to_string()));
    let c = VlmClient::new("openai:m".parse().unwrap(), fast_config(&base), Some(KEY.into()), None).unwrap();
    let e = c.complete_scored(&request()).unwrap_err().to_string();
    assert!(e.contains("HTTP 400") && e.contains("max_tokens"), "{e}");
    assert_eq!(log.lock().unwrap().len(), 1);
}
