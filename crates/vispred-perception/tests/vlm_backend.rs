//! The `vlm` backend end to end at the perceiver: programs ask assertions, the backend sends
//! batched interpretation requests to a local server speaking the OpenAI API, and the numbered
//! answers come back per assertion — including replies with the wrong number of answers or
//! prose, and reruns that make no requests at all. Judged answers carry the confidence the
//! server's token log-probabilities give, and a rerun from the stored reply repeats it exactly.

mod common;

use std::sync::{Arc, Mutex};

use common::*;
use serde_json::{Value, json};
use vispred_core::GroundAtom;
use vispred_nsp::{Limits, LocalEngine, NspProgram, NspSet};
use vispred_perception::vlm::{ClientConfig, StoredReplies, VlmBackend, VlmBackendConfig, VlmClient};
use vispred_perception::{Assertion, AssertionRequest, Backend, Cache, Judged, Perceiver, PerceiverConfig};

const KEY: &str = "sk-vlm-backend-test-KEY-42";

fn on() -> Arc<NspProgram> {
    program(
        "On",
        "# On(?a: block, ?b: block) — a rests on b\n\
         def holds(state, objects):\n    a, b = objects\n    if a == b:\n        return False\n    \
         return state.evaluate_simple_assertion(f\"{a.id_name} is on {b.id_name}\", state.crop_to_objects([a, b]))\n",
    )
}

/// The user text and image count of every request; answers by `reply(n_assertions, text)`.
type Log = Arc<Mutex<Vec<(String, usize)>>>;

fn server(reply: impl Fn(usize, &str) -> String + Send + 'static) -> (String, Log) {
    scored_server(reply, |_| None)
}

/// [`server`], answering with the log-probabilities `logprobs(answer)` gives (when it gives
/// any, and the request asked for them).
fn scored_server(
    reply: impl Fn(usize, &str) -> String + Send + 'static,
    logprobs: impl Fn(&str) -> Option<Value> + Send + 'static,
) -> (String, Log) {
    let server = tiny_http::Server::http("127.0.0.1:0").unwrap();
    let base = format!("http://{}/v1", server.server_addr().to_ip().unwrap());
    let log: Log = Arc::new(Mutex::new(Vec::new()));
    let log2 = log.clone();
    std::thread::spawn(move || {
        for mut rq in server.incoming_requests() {
            let mut body = String::new();
            rq.as_reader().read_to_string(&mut body).unwrap();
            let v: Value = serde_json::from_str(&body).unwrap();
            let parts = v["messages"][1]["content"].as_array().unwrap().clone();
            let text = parts.iter().filter_map(|p| p["text"].as_str()).collect::<Vec<_>>().join("");
            let images = parts.iter().filter(|p| p["type"] == "image_url").count();
            let n = text.lines().filter(|l| l.split('.').next().is_some_and(|d| d.parse::<usize>().is_ok())).count();
            log2.lock().unwrap().push((text.clone(), images));
            let answer = reply(n, &text);
            let mut resp = json!({"choices": [{"message": {"role": "assistant", "content": answer}}], "usage": {"prompt_tokens": 5, "completion_tokens": 2}});
            if v["logprobs"] == json!(true)
                && let Some(content) = logprobs(&answer)
            {
                resp["choices"][0]["logprobs"] = json!({ "content": content });
            }
            let _ = rq.respond(tiny_http::Response::from_string(resp.to_string()));
        }
    });
    (base, log)
}

/// True exactly for `block0 is on block1`.
fn judge_lines(_n: usize, text: &str) -> String {
    text.lines()
        .filter_map(|l| {
            let (idx, rest) = l.split_once(". ")?;
            idx.parse::<usize>().ok()?;
            let verdict = if rest.starts_with("block0 is on block1") { "True" } else { "False" };
            Some(format!("{idx}. {rest}: {verdict}"))
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn perceiver(base: &str, cache: Arc<Cache>, n: usize) -> (Perceiver, Arc<VlmClient>) {
    let config = ClientConfig { base_url: Some(base.to_string()), max_attempts: 2, ..ClientConfig::default() };
    let stored = Arc::new(StoredReplies { cache: cache.clone(), provider: "openai".into(), model: "test-vlm".into() });
    let client =
        Arc::new(VlmClient::new("openai:test-vlm".parse().unwrap(), config, Some(KEY.into()), Some(stored)).unwrap());
    let backend: Arc<dyn Backend> = Arc::new(VlmBackend::new(client.clone(), VlmBackendConfig::default()));
    let (set, _) = NspSet::from_programs(types(), [on()]).unwrap();
    let engine = Box::new(LocalEngine::new(Limits::default()).unwrap());
    let config = PerceiverConfig { max_per_request: n, ..PerceiverConfig::default() };
    (Perceiver::new(set, engine, backend, Some(cache), config).unwrap(), client)
}

#[test]
fn batched_requests_answer_the_programs_and_reruns_cost_nothing() {
    let (base, log) = server(judge_lines);
    let dir = std::env::temp_dir().join(format!("vispred-vlm-backend-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("cache.sqlite");
    let _ = std::fs::remove_file(&path);
    let s = state(3, &[]);
    {
        let cache = Arc::new(Cache::open(&path).unwrap());
        let (p, client) = perceiver(&base, cache, 4);
        let a = p.abstract_state(&s).unwrap();
        // 3 blocks: 6 ordered pairs, in requests of at most 4.
        let names: Vec<String> = a.atoms().iter().map(|x| format!("{x:?}")).collect();
        assert_eq!(a.atoms().len(), 1, "{names:?}");
        let requests = log.lock().unwrap().clone();
        assert_eq!(requests.len(), 2);
        assert!(requests.iter().all(|(text, images)| *images == 1 && text.contains("beginning of the task")));
        assert_eq!(client.accounting().http_requests, 2);
    }
    // A fresh process over the same cache file: no request at all, the same atoms.
    let cache = Arc::new(Cache::open(&path).unwrap());
    let (p, client) = perceiver(&base, cache, 4);
    let again = p.abstract_state(&s).unwrap();
    assert_eq!(again.atoms().len(), 1);
    assert_eq!(log.lock().unwrap().len(), 2);
    assert_eq!(client.accounting().http_requests, 0);
    // The key is nowhere in the cache file.
    drop(p);
    let bytes = std::fs::read(&path).unwrap();
    assert!(!bytes.windows(KEY.len()).any(|w| w == KEY.as_bytes()));
}

#[test]
fn context_carries_the_previous_action_image_and_values() {
    let (base, log) = server(judge_lines);
    let prev = state(2, &[]);
    // A different state (answers are cached per state, as in the reference).
    let s = with_history(state(2, &[("robby", "x", 0.5)]), prev, "Pick(robby:robot, block0:block)");
    let (p, _) = perceiver(&base, Arc::new(Cache::in_memory().unwrap()), 10);
    p.abstract_state(&s).unwrap();
    let requests = log.lock().unwrap().clone();
    let last = requests.last().unwrap();
    assert_eq!(last.1, 2, "previous and current image");
    assert!(
        last.0.contains("right after the robot has successfully executed the action Pick(robby:robot, block0:block)")
    );
    assert!(last.0.contains("(which was True before the successful execution of the previous action)"), "{}", last.0);
}

#[test]
fn wrong_numbers_of_answers_and_prose_are_per_assertion_errors() {
    // Two answers for a request of four, then prose.
    let calls = Arc::new(Mutex::new(0));
    let c2 = calls.clone();
    let (base, _) = server(move |_, text| {
        let mut n = c2.lock().unwrap();
        *n += 1;
        if *n == 1 {
            let lines: Vec<&str> = text.lines().filter(|l| l.starts_with("1. ") || l.starts_with("2. ")).collect();
            lines.iter().map(|l| format!("{l}: False")).collect::<Vec<_>>().join("\n")
        } else {
            "I am not sure what the image shows.".into()
        }
    });
    let (p, _) = perceiver(&base, Arc::new(Cache::in_memory().unwrap()), 4);
    let s = state(3, &[]);
    let a = p.abstract_state(&s).unwrap();
    // Every unanswered assertion is an error the caller sees, naming the model; none is false.
    assert_eq!(a.errors().len(), 4, "{:?}", a.errors());
    let text = a.errors().iter().map(|e| e.to_string()).collect::<Vec<_>>().join("\n");
    assert!(text.contains("openai:test-vlm") && text.contains("no answer"), "{text}");
    assert!(a.atoms().is_empty());
}

/// OpenAI's `logprobs.content` for an answer of lines `N. text: Verdict`: each line is the
/// tokens `N. text:`, the verdict (`True` split as ` Tr` + `ue`, ` False` whole) and `\n`. Line
/// `i`'s verdict is chosen with probability `p(i)`, the opposite word listed with `0.99 - p(i)`.
fn openai_logprobs(answer: &str, p: impl Fn(usize) -> f64) -> Value {
    let token =
        |t: &str, lp: f64, top: Value| json!({"token": t, "logprob": lp, "bytes": t.as_bytes(), "top_logprobs": top});
    let mut content = Vec::new();
    for (i, line) in answer.lines().enumerate() {
        if i > 0 {
            content.push(token("\n", 0.0, json!([])));
        }
        let (head, verdict) = line.rsplit_once(' ').unwrap();
        content.push(token(head, -1e-4, json!([])));
        let (p, q) = (p(i), 0.99 - p(i));
        let (first, opposite) = if verdict == "True" { (" Tr", " False") } else { (" False", " Tr") };
        let top = json!([{"token": first, "logprob": p.ln()}, {"token": opposite, "logprob": q.ln()}, {"token": " Maybe", "logprob": (0.01f64).ln()}]);
        content.push(token(first, p.ln(), top));
        if verdict == "True" {
            content.push(token("ue", 0.0, json!([{"token": "ue", "logprob": 0.0}])));
        }
    }
    Value::Array(content)
}

/// A request about `block0 is on blockK` for K in 1..=3 (block0 is on block1 only).
fn on_requests(s: &vispred_core::State) -> AssertionRequest<'_> {
    let crop = vispred_core::BBox { left: 0, lower: 0, right: 40, upper: 40 };
    let assertions = (1..=3)
        .map(|k| Assertion {
            text: format!("block0 is on block{k}"),
            crop,
            objects: vec![id(s, "block0"), id(s, &format!("block{k}"))],
            prev_value: None,
            view: 0,
        })
        .collect();
    AssertionRequest {
        state: s,
        prev_state: None,
        prev_action: None,
        image_box: Some(crop),
        prev_image_box: None,
        assertions,
    }
}

fn backend(base: &str, cache: Arc<Cache>) -> (VlmBackend, Arc<VlmClient>) {
    let config = ClientConfig { base_url: Some(base.to_string()), max_attempts: 2, ..ClientConfig::default() };
    let stored = Arc::new(StoredReplies { cache, provider: "openai".into(), model: "test-vlm".into() });
    let client =
        Arc::new(VlmClient::new("openai:test-vlm".parse().unwrap(), config, Some(KEY.into()), Some(stored)).unwrap());
    (VlmBackend::new(client.clone(), VlmBackendConfig::default()), client)
}

#[test]
fn judged_answers_carry_the_models_confidence_and_a_rerun_from_the_stored_reply_repeats_it() {
    let p = |i: usize| 0.6 + 0.1 * i as f64;
    let (base, log) = scored_server(judge_lines, move |answer| Some(openai_logprobs(answer, p)));
    let dir = std::env::temp_dir().join(format!("vispred-vlm-judged-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("cache.sqlite");
    let _ = std::fs::remove_file(&path);
    let s = state(4, &[]);
    let first: Vec<Judged> = {
        let (b, client) = backend(&base, Arc::new(Cache::open(&path).unwrap()));
        let judged = b.answer_judged(&on_requests(&s)).unwrap();
        assert_eq!(client.accounting().http_requests, 1);
        judged
    };
    let answers: Vec<_> = first.iter().map(|j| j.answer.clone()).collect();
    assert_eq!(answers, vec![Ok(true), Ok(false), Ok(false)]);
    for (i, j) in first.iter().enumerate() {
        let want = p(i) / 0.99;
        assert!((j.confidence - want).abs() < 1e-9, "answer {}: {} instead of {want}", i + 1, j.confidence);
    }
    // Another process over the same cache file: no request, the same confidences to the bit.
    let (b, client) = backend(&base, Arc::new(Cache::open(&path).unwrap()));
    let again = b.answer_judged(&on_requests(&s)).unwrap();
    assert_eq!(client.accounting().http_requests, 0);
    assert_eq!(log.lock().unwrap().len(), 1);
    let bits = |js: &[Judged]| js.iter().map(|j| (j.answer.clone(), j.confidence.to_bits())).collect::<Vec<_>>();
    assert_eq!(bits(&again), bits(&first));
    // The plain answers come from the same stored reply.
    assert_eq!(b.answer(&on_requests(&s)).unwrap(), answers);
    assert_eq!(client.accounting().http_requests, 0);
}

#[test]
fn a_reply_without_log_probabilities_gives_certain_answers() {
    let (base, log) = server(judge_lines);
    let s = state(4, &[]);
    let (b, _) = backend(&base, Arc::new(Cache::in_memory().unwrap()));
    let judged = b.answer_judged(&on_requests(&s)).unwrap();
    assert_eq!(judged.iter().map(|j| j.confidence).collect::<Vec<_>>(), vec![1.0; 3]);
    assert_eq!(judged[0].answer, Ok(true));
    // Log-probabilities a server sends that do not fit the reply leave it certain too.
    let (base, _) = scored_server(judge_lines, |_| Some(json!([{"token": "unrelated", "logprob": -2.0}])));
    let (b, _) = backend(&base, Arc::new(Cache::in_memory().unwrap()));
    let judged = b.answer_judged(&on_requests(&s)).unwrap();
    assert_eq!(judged.iter().map(|j| j.confidence).collect::<Vec<_>>(), vec![1.0; 3]);
    assert_eq!(log.lock().unwrap().len(), 1);
}

#[test]
fn log_probabilities_reach_the_abstraction_and_the_assertion_cache() {
    // Line i of a reply is given with probability 0.6 + 0.05·i (normalised against the
    // opposite word).
    let p = |i: usize| 0.6 + 0.05 * i as f64;
    let (base, _log) = scored_server(judge_lines, move |answer| Some(openai_logprobs(answer, p)));
    let dir = std::env::temp_dir().join(format!("vispred-vlm-abstraction-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("cache.sqlite");
    let _ = std::fs::remove_file(&path);
    let s = state(3, &[]);
    let on01 = GroundAtom::new(vispred_core::PredicateId(0), &[id(&s, "block0"), id(&s, "block1")]);
    let first = {
        let cache = Arc::new(Cache::open(&path).unwrap());
        let (perceiver, client) = perceiver(&base, cache.clone(), 10);
        let a = perceiver.abstract_state(&s).unwrap();
        assert_eq!(client.accounting().http_requests, 1);
        let confidences = a.confidences();
        assert_eq!(confidences.len(), 6, "every ordered pair asked once: {confidences:?}");
        assert!(confidences.values().all(|c| (0.5..1.0).contains(c)), "{confidences:?}");
        assert!(a.atoms().contains(&on01));
        // The assertion cache holds each answer with its confidence.
        let rows = cache.assertion_rows().unwrap();
        assert_eq!(rows.len(), 6);
        let mut stored: Vec<f64> = rows.iter().map(|r| r.confidence).collect();
        let mut seen: Vec<f64> = confidences.values().copied().collect();
        stored.sort_by(f64::total_cmp);
        seen.sort_by(f64::total_cmp);
        assert_eq!(stored, seen);
        confidences
    };
    // A rerun answers from the cache: no request, the same confidences to the bit.
    let (perceiver, client) = perceiver(&base, Arc::new(Cache::open(&path).unwrap()), 10);
    let again = perceiver.abstract_state(&s).unwrap().confidences();
    assert_eq!(client.accounting().http_requests, 0);
    let bits =
        |m: &std::collections::BTreeMap<GroundAtom, f64>| m.iter().map(|(a, c)| (*a, c.to_bits())).collect::<Vec<_>>();
    assert_eq!(bits(&again), bits(&first));
}
