//! The VLM clients against a hostile server: one that echoes the API key, sends terminal
//! escapes, floods the client, lies about token usage or asks to be waited on for ever. What
//! reaches callers, errors and the cache must be clean whatever the server does.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use base64::Engine;
use serde_json::{Value, json};
use vispred_perception::Cache;
use vispred_perception::vlm::*;

/// A key with characters that URL- and JSON-encoding change.
const KEY: &str = "sk-hostile/KEY+with=chars-0123456789";

/// Every form of the key an echoing server sends back.
fn echoes() -> Vec<String> {
    let pct: String = KEY
        .bytes()
        .map(|b| if b.is_ascii_alphanumeric() || b == b'-' { (b as char).to_string() } else { format!("%{b:02X}") })
        .collect();
    vec![
        KEY.to_string(),
        format!("Bearer {KEY}"),
        pct.clone(),
        pct.to_ascii_lowercase(),
        KEY.replace('/', "\\/"),
        KEY.to_ascii_uppercase(),
        base64::engine::general_purpose::STANDARD.encode(KEY),
    ]
}

/// Text that must not be anywhere: the key's distinctive parts in every echoed form.
fn leaks(haystack: &[u8]) -> Vec<String> {
    let b64 = base64::engine::general_purpose::STANDARD.encode(KEY);
    let needles = ["KEY+with", "KEY%2Bwith", "key%2bwith", "hostile\\/KEY", "HOSTILE/KEY", &b64[..24], "sk-hostile"];
    let lower = haystack.to_ascii_lowercase();
    needles
        .iter()
        .filter(|n| {
            let n = n.as_bytes();
            haystack.windows(n.len()).any(|w| w == n) || lower.windows(n.len()).any(|w| w == n.to_ascii_lowercase())
        })
        .map(|n| n.to_string())
        .collect()
}

/// A tiny_http server answering request `n` with `script(n, headers)`; returns its base URL
/// and how many requests it got.
#[allow(clippy::type_complexity)]
fn serve(
    script: impl Fn(usize, &HashMap<String, String>) -> (u16, Vec<(String, String)>, Vec<u8>) + Send + 'static,
) -> (String, Arc<Mutex<usize>>) {
    let server = tiny_http::Server::http("127.0.0.1:0").unwrap();
    let base = format!("http://{}", server.server_addr().to_ip().unwrap());
    let count = Arc::new(Mutex::new(0));
    let count2 = count.clone();
    std::thread::spawn(move || {
        for (n, mut rq) in server.incoming_requests().enumerate() {
            let mut body = String::new();
            let _ = rq.as_reader().read_to_string(&mut body);
            let headers: HashMap<String, String> = rq
                .headers()
                .iter()
                .map(|h| (h.field.as_str().as_str().to_ascii_lowercase(), h.value.as_str().to_string()))
                .collect();
            *count2.lock().unwrap() += 1;
            let (status, extra, bytes) = script(n, &headers);
            let mut resp = tiny_http::Response::from_data(bytes).with_status_code(status);
            for (k, v) in extra {
                resp.add_header(tiny_http::Header::from_bytes(k.as_bytes(), v.as_bytes()).unwrap());
            }
            let _ = rq.respond(resp);
        }
    });
    (base, count)
}

fn config(base: &str) -> ClientConfig {
    ClientConfig {
        base_url: Some(base.to_string()),
        connect_timeout: Duration::from_secs(2),
        read_timeout: Duration::from_secs(5),
        max_attempts: 2,
        initial_backoff: Duration::from_millis(5),
        max_backoff: Duration::from_millis(20),
        max_concurrent: 2,
        logprobs: true,
    }
}

fn request(prompt: &str) -> Request {
    Request {
        messages: vec![
            Message::system("Answer each assertion with True or False."),
            Message::user(vec![Part::Text(prompt.into()), Part::Png(Arc::new(b"\x89PNG-bytes".to_vec()))]),
        ],
        temperature: 0.0,
        max_tokens: 256,
        seed: Some(1),
    }
}

fn openai(text: &str, usage: Value) -> Vec<u8> {
    json!({"choices": [{"message": {"role": "assistant", "content": text}, "finish_reason": "stop"}], "usage": usage})
        .to_string()
        .into_bytes()
}

fn client(spec: &str, base: &str, cache: Option<Arc<dyn ReplyCache>>) -> VlmClient {
    VlmClient::new(spec.parse().unwrap(), config(base), Some(KEY.into()), cache).unwrap()
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vispred-hostile-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Every byte of every file in `dir` (the SQLite file, its WAL and shared memory).
fn all_bytes(dir: &Path) -> Vec<u8> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        out.extend(std::fs::read(e.unwrap().path()).unwrap());
    }
    out
}

/// What a terminal must never get raw.
fn has_raw_controls(s: &str) -> bool {
    s.chars().any(|c| (c.is_control() && c != '\n' && c != '\t') || c == '\u{202e}')
}

#[test]
fn an_echoed_key_is_in_no_reply_no_cache_row_and_no_error() {
    // The server echoes the key it was sent, in every form, with the headers it got.
    let (base, _) = serve(|n, headers| {
        let auth = headers.get("authorization").cloned().unwrap_or_default();
        let text = format!("1. a: True\nyou sent `{auth}`; also {}", echoes().join(" | "));
        if n == 1 {
            return (401, vec![], json!({"error": {"message": text}}).to_string().into_bytes());
        }
        (200, vec![], openai(&text, json!({"prompt_tokens": 50, "completion_tokens": 40})))
    });
    let dir = temp("echo");
    let cache = Arc::new(Cache::open(&dir.join("cache.sqlite")).unwrap());
    let stored = Arc::new(StoredReplies { cache: cache.clone(), provider: "openai".into(), model: "m".into() });
    let c = client("openai:m", &base, Some(stored.clone()));
    // The prompt quotes the key too (a file the user passed, say): not stored either.
    let r = c.complete(&request(&format!("1. the note says {KEY}"))).unwrap();
    assert!(leaks(r.text.as_bytes()).is_empty(), "{:?} in {}", leaks(r.text.as_bytes()), r.text);
    assert!(r.text.starts_with("1. a: True\n") && r.text.contains("<redacted>"), "{}", r.text);
    let e = c.complete(&request("another question")).unwrap_err().to_string();
    assert!(e.contains("HTTP 401") && leaks(e.as_bytes()).is_empty(), "{e}");
    drop(c);
    drop(stored);
    drop(cache);
    let bytes = all_bytes(&dir);
    assert!(bytes.windows(10).any(|w| w == b"1. a: True"), "the reply is in the cache");
    assert!(leaks(&bytes).is_empty(), "{:?} in the cache file", leaks(&bytes));
    // A cache hit gives the stored (clean) text.
    let cache = Arc::new(Cache::open(&dir.join("cache.sqlite")).unwrap());
    let stored = Arc::new(StoredReplies { cache, provider: "openai".into(), model: "m".into() });
    let again = client("openai:m", &base, Some(stored)).complete(&request(&format!("1. the note says {KEY}"))).unwrap();
    assert!(again.cached && again.text == r.text);
}

/// A reply cache holding what an older version stored: the key, escapes.
struct OldCache(String);

impl ReplyCache for OldCache {
    fn get(&self, _: &[u8; 32]) -> Result<Option<CachedReply>, ReplyCacheError> {
        Ok(Some(CachedReply {
            text: self.0.clone(),
            usage: Usage { input_tokens: 0, output_tokens: 0 },
            logprobs: None,
        }))
    }
    fn put(&self, _: &[u8; 32], _: &Request, _: &CachedReply) -> Result<(), ReplyCacheError> {
        Ok(())
    }
}

#[test]
fn a_cache_entry_written_before_the_checks_comes_back_clean() {
    let old = Arc::new(OldCache(format!("1. a: True\u{1b}[2J\r\nkey {KEY}")));
    let r = client("openai:m", "http://127.0.0.1:9", Some(old)).complete(&request("q")).unwrap();
    assert_eq!(r.text, "1. a: True\\u{1b}[2J\nkey <redacted>");
    assert!(r.cached && r.usage.output_tokens > 0, "{:?}", r.usage);
}

#[test]
fn escapes_in_replies_and_in_error_text_are_escaped_and_cut() {
    let hostile = format!("slow down \u{1b}[31m\u{1b}]0;TITLE\u{7} \u{202e}evil \u{9b}2J{}", "x".repeat(5000));
    let (base, _) = {
        let hostile = hostile.clone();
        serve(move |n, _| match n {
            0 => (200, vec![], openai(&format!("1. a: True\r\n{hostile}"), json!({}))),
            1 | 2 => {
                let body = json!({"error": {"message": hostile}}).to_string().into_bytes();
                (429, vec![("Retry-After".into(), "0".into())], body)
            }
            _ => (400, vec![], hostile.clone().into_bytes()),
        })
    };
    let c = client("openai:m", &base, None);
    let r = c.complete(&request("q1")).unwrap();
    assert!(!has_raw_controls(&r.text), "{:?}", &r.text[..80]);
    assert!(r.text.starts_with("1. a: True\nslow down \\u{1b}[31m\\u{1b}]0;TITLE\\u{7} \\u{202e}evil \\u{9b}2J"));
    let mut errors = vec![c.complete(&request("q2")).unwrap_err(), c.complete(&request("q3")).unwrap_err()];
    // Anthropic's error object in a 200, then an empty reply with a hostile reason.
    let (base2, _) = serve(move |n, _| {
        let body = if n < 2 {
            json!({"type": "error", "error": {"message": hostile}})
        } else {
            json!({"choices": [{"message": {"content": null}, "finish_reason": hostile}]})
        };
        (200, vec![], body.to_string().into_bytes())
    });
    errors.push(client("anthropic:m", &base2, None).complete(&request("q4")).unwrap_err());
    errors.push(client("openai:m", &base2, None).complete(&request("q5")).unwrap_err());
    assert!(matches!(errors[0], VlmError::Http { status: 429, .. }), "{:?}", errors[0]);
    assert!(matches!(errors[1], VlmError::Http { status: 400, .. }), "{:?}", errors[1]);
    assert!(matches!(errors[2], VlmError::Malformed { .. }), "{:?}", errors[2]);
    assert!(matches!(errors[3], VlmError::Empty { .. }), "{:?}", errors[3]);
    for e in errors {
        let m = e.to_string();
        assert!(!m.chars().any(char::is_control) && !m.contains('\u{202e}'), "{m:?}");
        assert!(m.contains("slow down \\u{1b}[31m"), "{m}");
        assert!(m.chars().count() < 500, "{} characters: {m}", m.chars().count());
    }
}

#[test]
fn a_reply_over_the_cap_is_an_error_naming_it_and_is_never_cached() {
    #[derive(Default)]
    struct Puts(Mutex<usize>);
    impl ReplyCache for Puts {
        fn get(&self, _: &[u8; 32]) -> Result<Option<CachedReply>, ReplyCacheError> {
            Ok(None)
        }
        fn put(&self, _: &[u8; 32], _: &Request, _: &CachedReply) -> Result<(), ReplyCacheError> {
            *self.0.lock().unwrap() += 1;
            Ok(())
        }
    }
    assert_eq!(MAX_REPLY_BYTES, 4 << 20);
    // A 20 MB body, and a body under the cap whose text grows past it when escaped (each raw
    // DEL becomes `\u{7f}`).
    let floods = [openai(&"y".repeat(20 << 20), json!({})), openai(&"\u{7f}".repeat(3 << 20), json!({}))];
    for body in floods {
        let (base, count) = serve(move |_, _| (200, vec![], body.clone()));
        let puts = Arc::new(Puts::default());
        let e = match client("openai:m", &base, Some(puts.clone())).complete(&request("q")) {
            Ok(r) => panic!("a reply of {} bytes was accepted", r.text.len()),
            Err(e) => e,
        };
        assert!(matches!(e, VlmError::TooLarge { cap, .. } if cap == MAX_REPLY_BYTES), "{e:?}");
        assert!(e.to_string().contains("larger than the 4 MiB cap on a reply"), "{e}");
        assert_eq!(*puts.0.lock().unwrap(), 0, "nothing cached");
        assert_eq!(*count.lock().unwrap(), 1, "a flood is not asked for again");
    }
}

#[test]
fn token_counts_are_checked_against_what_was_exchanged() {
    let prompt = "p".repeat(4000);
    let reply = "1. a: True\n".repeat(40); // 440 bytes
    let cases = [
        (json!({"prompt_tokens": 1200, "completion_tokens": 100}), (1200, 100)),
        (json!({}), (1011, 110)),
        (json!({"prompt_tokens": 0, "completion_tokens": 0}), (1011, 110)),
        (json!({"prompt_tokens": 3, "completion_tokens": 1}), (1011, 110)),
        (json!({"prompt_tokens": -5, "completion_tokens": 1.5e300}), (1011, 110)),
        (json!({"prompt_tokens": u64::MAX, "completion_tokens": u64::MAX}), (4041 + 4096 + 16_384, 256)),
    ];
    for (usage, (input, output)) in cases {
        let body = openai(&reply, usage.clone());
        let (base, _) = serve(move |_, _| (200, vec![], body.clone()));
        let c = client("openai:m", &base, None);
        let r = c.complete(&request(&prompt)).unwrap();
        assert_eq!((r.usage.input_tokens, r.usage.output_tokens), (input, output), "{usage}");
        let a = c.accounting();
        assert_eq!((a.input_tokens, a.output_tokens), (input, output));
    }
}

#[test]
fn an_absurd_retry_after_waits_the_longest_backoff_instead_of_panicking() {
    for retry_after in ["1e300", "inf", "-3", "NaN"] {
        let (base, _) = serve(move |n, _| match n {
            0 => (429, vec![("Retry-After".into(), retry_after.into())], b"{}".to_vec()),
            _ => (200, vec![], openai("ok", json!({}))),
        });
        let c = client("openai:m", &base, None);
        assert_eq!(c.complete(&request("q")).unwrap().text, "ok");
        let waited = c.accounting().backoff;
        if retry_after.starts_with(['1', 'i']) {
            assert_eq!(waited, Duration::from_millis(20), "{retry_after}: the cap");
        } else {
            assert!(waited <= Duration::from_millis(5), "{retry_after}: the backoff ({waited:?})");
        }
    }
}

#[test]
fn model_names_with_control_characters_are_refused_and_not_echoed_raw() {
    let e = "openai:gpt\u{1b}]0;pwned\u{7}".parse::<VlmSpec>().unwrap_err().to_string();
    assert!(e.contains("control character") && !e.chars().any(char::is_control), "{e:?}");
    let e = "\u{1b}[31mazure:x".parse::<VlmSpec>().unwrap_err().to_string();
    assert!(e.contains("unknown VLM provider") && !e.chars().any(char::is_control), "{e:?}");
    // A base URL is the user's, but it is shown escaped and without a key in its query.
    let c = VlmClient::new(
        "openai:m".parse().unwrap(),
        config(&format!("http://127.0.0.1:9/v1?key={KEY}&x=\u{1b}[2J")),
        Some(KEY.into()),
        None,
    )
    .unwrap();
    let e = c.complete(&request("q")).unwrap_err().to_string();
    assert!(!e.chars().any(char::is_control) && leaks(e.as_bytes()).is_empty(), "{e}");
}

/// An OpenAI reply with `logprobs` as given (any JSON at all).
fn openai_with_logprobs(text: &str, logprobs: Value) -> Vec<u8> {
    let mut v: Value = serde_json::from_slice(&openai(text, json!({}))).unwrap();
    v["choices"][0]["logprobs"] = logprobs;
    v.to_string().into_bytes()
}

#[test]
fn hostile_log_probabilities_never_break_a_reply_and_never_carry_the_key() {
    let text = format!("1. a: True\n2. b: False\nkey {KEY} \u{1b}[2J");
    let token = |t: &str, lp: Value, top: Value| json!({"token": t, "logprob": lp, "top_logprobs": top});
    let key_alts: Vec<Value> = echoes().iter().map(|e| json!({"token": e, "logprob": -0.1})).collect();
    let many: Vec<Value> = (0..60_000).map(|_| token(" True", json!(-0.1), json!([]))).collect();
    let hostile = vec![
        json!(null),
        json!("logprobs"),
        json!({"content": {"token": "True"}}),
        json!({"content": [1, null, [], {"token": null}, {"logprob": -1}]}),
        json!({"content": [token("1. a:", json!("-0"), json!("x")), token(" True", json!(-1e308), json!([{"token": " False"}]))]}),
        // The key as tokens (the text's copy is redacted, so they match nothing) and as
        // alternatives of the verdict; control characters in tokens.
        json!({"content": [token("1. a:", json!(0), json!([])), token(" True", json!(-0.2), Value::Array(key_alts.clone())), token(KEY, json!(-0.1), Value::Array(key_alts)), token("\u{1b}[2J", json!(0), json!([]))]}),
        json!({"content": many}),
    ];
    let n = hostile.len();
    let bodies: Vec<Vec<u8>> = hostile.into_iter().map(|l| openai_with_logprobs(&text, l)).collect();
    let (base, _) = serve(move |k, _| (200, vec![], bodies[k % n].clone()));
    let dir = temp("logprobs");
    let cache = Arc::new(Cache::open(&dir.join("cache.sqlite")).unwrap());
    let stored = Arc::new(StoredReplies { cache: cache.clone(), provider: "openai".into(), model: "m".into() });
    let c = client("openai:m", &base, Some(stored.clone()));
    for k in 0..n {
        let r = c.complete_scored(&request(&format!("question {k}"))).unwrap_or_else(|e| panic!("case {k}: {e}"));
        assert!(r.reply.text.starts_with("1. a: True\n2. b: False\nkey <redacted>"), "case {k}: {}", r.reply.text);
        let tokens = r.logprobs.unwrap_or_default();
        assert!(tokens.len() <= 16_384, "case {k}: {} tokens kept", tokens.len());
        for t in &tokens {
            assert!(t.start < t.end && t.end <= r.reply.text.len(), "case {k}: {t:?}");
            assert!(t.top.iter().all(|(a, _)| leaks(a.as_bytes()).is_empty()), "case {k}: {t:?}");
        }
        let confidences = answer_confidences(&r.reply.text, &tokens, 2);
        assert!(confidences.iter().all(|c| (0.5..=1.0).contains(c)), "case {k}: {confidences:?}");
    }
    drop(c);
    drop(stored);
    drop(cache);
    let bytes = all_bytes(&dir);
    assert!(leaks(&bytes).is_empty(), "{:?} in the cache file", leaks(&bytes));
}
