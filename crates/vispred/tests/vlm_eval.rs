//! `vispred eval --approach oracle --perception vlm` end to end: the oracle's image-based
//! predicates are answered by local servers speaking each provider's API. The servers really
//! look at what they are sent: they decode the "curr. state" crop and judge colours from its
//! pixels, so a wrong crop or a broken image would show up as wrong answers.

use std::path::Path;
use std::process::{Command, Output};
use std::sync::{Arc, Mutex};

use base64::Engine;
mod common;

use common::{Api, assert_no_key, temp_dir, text};
use serde_json::{Value, json};

const KEY: &str = "sk-eval-test-NEVER-WRITTEN-913";

/// The texts and decoded images of a request.
fn contents(api: Api, body: &Value) -> (String, Vec<image::RgbImage>) {
    let parts = match api {
        Api::Gemini => body["contents"][0]["parts"].as_array().cloned(),
        _ => body["messages"].as_array().and_then(|m| m.last()).and_then(|m| m["content"].as_array().cloned()),
    }
    .unwrap_or_default();
    let mut text = String::new();
    let mut images = Vec::new();
    for p in parts {
        if let Some(t) = p["text"].as_str() {
            text.push_str(t);
        }
        let data = match api {
            Api::OpenAi => p["image_url"]["url"]
                .as_str()
                .and_then(|u| u.strip_prefix("data:image/png;base64,"))
                .map(str::to_string),
            Api::Anthropic => p["source"]["data"].as_str().map(str::to_string),
            Api::Gemini => p["inlineData"]["data"].as_str().map(str::to_string),
        };
        if let Some(d) = data {
            let bytes = base64::engine::general_purpose::STANDARD.decode(d).expect("images are base64");
            images.push(image::load_from_memory(&bytes).expect("images are PNG").to_rgb8());
        }
    }
    (text, images)
}

/// A vision stand-in: "X is green" is true when the middle of the crop (the object, inside
/// the 30-pixel margins) has more green than red pixels; "robot1 is holding X" is true
/// (programs only ask it when the hand is closed on X).
fn judge(text: &str, image: &image::RgbImage) -> Vec<String> {
    let (w, h) = image.dimensions();
    let middle =
        image.enumerate_pixels().filter(|(x, y, _)| (w / 3..2 * w / 3).contains(x) && (h / 3..2 * h / 3).contains(y));
    let (mut green, mut red) = (0, 0);
    for (_, _, p) in middle {
        green += usize::from(p[1] > 150 && p[0] < 100 && p[2] < 100);
        red += usize::from(p[0] > 150 && p[1] < 100 && p[2] < 100);
    }
    text.lines()
        .filter_map(|l| {
            let (idx, rest) = l.split_once(". ")?;
            idx.parse::<usize>().ok()?;
            let assertion = rest.split(" (which was").next().unwrap_or(rest);
            let verdict = if assertion.ends_with("is green") { green > red } else { assertion.contains("is holding") };
            Some(format!("{idx}. {assertion}: {}", if verdict { "True" } else { "False" }))
        })
        .collect()
}

/// (assertions asked, images sent) per request.
type Log = Arc<Mutex<Vec<(usize, usize)>>>;

/// `mode`: "ok" judges the image; "500" always fails; "prose" answers without numbers;
/// "unsure-first" (OpenAI) judges the image and sends token log-probabilities that make the
/// first answer to each assertion text unsure (0.6) and every later one sure (0.95).
fn server(api: Api, mode: &'static str) -> (String, Log) {
    let server = tiny_http::Server::http("127.0.0.1:0").unwrap();
    let addr = format!("http://{}", server.server_addr().to_ip().unwrap());
    let log: Log = Arc::new(Mutex::new(Vec::new()));
    let log2 = log.clone();
    std::thread::spawn(move || {
        let mut asked_before: std::collections::HashMap<String, usize> = std::collections::HashMap::new();
        for mut rq in server.incoming_requests() {
            let mut body = String::new();
            rq.as_reader().read_to_string(&mut body).unwrap();
            let v: Value = serde_json::from_str(&body).unwrap();
            let (text, images) = contents(api, &v);
            let asked =
                text.lines().filter(|l| l.split_once(". ").is_some_and(|(i, _)| i.parse::<usize>().is_ok())).count();
            log2.lock().unwrap().push((asked, images.len()));
            let resp = match mode {
                "500" => tiny_http::Response::from_string(json!({"error": {"message": "model crashed"}}).to_string())
                    .with_status_code(500),
                "prose" => tiny_http::Response::from_string(api.reply("The picture shows some blocks on a table.")),
                "unsure-first" => {
                    assert_eq!(api, Api::OpenAi);
                    assert_eq!(v["logprobs"].as_bool(), Some(true), "vispred asks for log-probabilities");
                    let answers = judge(&text, images.last().expect("a current-state image"));
                    let p: Vec<f64> = answers
                        .iter()
                        .map(|a| {
                            let seen = asked_before.entry(a.rsplit_once(':').unwrap().0.to_string()).or_default();
                            *seen += 1;
                            if *seen == 1 { 0.6 } else { 0.95 }
                        })
                        .collect();
                    let answer = answers.join("\n");
                    let mut reply: Value = serde_json::from_str(&api.reply(&answer)).unwrap();
                    reply["choices"][0]["logprobs"] = json!({ "content": openai_logprobs(&answer, &p) });
                    tiny_http::Response::from_string(reply.to_string())
                }
                _ => {
                    // The current state is the last image (the previous one, if any, comes first).
                    let answers = judge(&text, images.last().expect("a current-state image"));
                    tiny_http::Response::from_string(api.reply(&answers.join("\n")))
                }
            };
            let _ = rq.respond(resp);
        }
    });
    (if api == Api::OpenAi { format!("{addr}/v1") } else { addr }, log)
}

/// OpenAI's `logprobs.content` for an answer of lines `N. text: Verdict`: each line is the
/// tokens `N. text:`, the verdict (` True` or ` False`) and `\n`. Line `i`'s verdict is chosen
/// with probability `p[i]`, the opposite word listed with `0.99 - p[i]`.
fn openai_logprobs(answer: &str, p: &[f64]) -> Value {
    let token =
        |t: &str, lp: f64, top: Value| json!({"token": t, "logprob": lp, "bytes": t.as_bytes(), "top_logprobs": top});
    let mut content = Vec::new();
    for (i, line) in answer.lines().enumerate() {
        if i > 0 {
            content.push(token("\n", 0.0, json!([])));
        }
        let (head, verdict) = line.rsplit_once(' ').unwrap();
        content.push(token(head, -1e-4, json!([])));
        let (first, opposite) = if verdict == "True" { (" True", " False") } else { (" False", " True") };
        let top = json!([{"token": first, "logprob": p[i].ln()}, {"token": opposite, "logprob": (0.99 - p[i]).ln()}]);
        content.push(token(first, p[i].ln(), top));
    }
    Value::Array(content)
}

/// An oracle evaluation with resets: the requests counted here are those of each task's
/// initial state (closed loop looks again after every step).
fn eval(api: Api, base: &str, env: &str, extra: &[&str], cache: &Path, out: &Path) -> (Output, Value) {
    let mut args = vec![
        "eval",
        "--set",
        "exec.mode=reset",
        "--env",
        env,
        "--approach",
        "oracle",
        "--perception",
        "vlm",
        "--vlm",
        api.spec(),
        "--vlm-base-url",
        base,
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = Command::new(env!("CARGO_BIN_EXE_vispred"))
        .args(&args)
        .env("VISPRED_CACHE_DIR", cache)
        .env(api.key_var(), KEY)
        .output()
        .unwrap();
    let results = std::fs::read_to_string(out.join("results.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(Value::Null);
    (o, results)
}

#[test]
fn cover_oracle_with_a_vlm_answering_holding_assertions() {
    for api in Api::ALL {
        // Half the tasks start with a block in the hand, so Holding is asked about.
        let (base, log) = server(api, "ok");
        let (cache, out) = (temp_dir("cache"), temp_dir("run"));
        let extra = ["--num-tasks", "12", "--set", "env.initial_holding_prob=0.5"];
        let (o, r) = eval(api, &base, "cover", &extra, &cache, &out);
        assert_eq!(o.status.code(), Some(0), "{api:?}: {}", text(&o));
        assert_eq!(r["success_rate"].as_f64(), Some(1.0), "{api:?}: {}", text(&o));
        let requests = log.lock().unwrap().clone();
        assert!(!requests.is_empty(), "some initial states hold a block");
        assert!(requests.iter().all(|&(asked, images)| (1..=10).contains(&asked) && images == 1), "{requests:?}");
        assert_eq!(r["vlm"]["requests"].as_u64(), Some(requests.len() as u64));
        assert!(r["vlm"]["input_tokens"].as_u64().unwrap() > 0);
        // A rerun makes zero requests and gives the same results.
        let out2 = temp_dir("rerun");
        let (o, r2) = eval(api, &base, "cover", &extra, &cache, &out2);
        assert_eq!(o.status.code(), Some(0));
        assert_eq!(log.lock().unwrap().len(), requests.len());
        assert_eq!(r2["vlm"]["requests"].as_u64(), Some(0));
        let solved =
            |r: &Value| r["tasks"].as_array().map(|t| t.iter().map(|x| x["solved"].clone()).collect::<Vec<_>>());
        assert_eq!(solved(&r), solved(&r2));
        assert_no_key(&out, KEY);
        assert_no_key(&cache, KEY);
        assert!(!text(&o).contains(KEY));
    }
}

#[test]
fn cover_heavy_colours_are_read_from_the_crops_by_each_provider() {
    for api in Api::ALL {
        let (base, log) = server(api, "ok");
        let (cache, out) = (temp_dir("cache"), temp_dir("run"));
        // One assertion per request, so each image shows one block (this stand-in cannot read
        // the labels a real model uses to tell blocks apart in a shared crop).
        let extra = ["--num-tasks", "8", "--max-per-request", "1"];
        let (o, r) = eval(api, &base, "cover-heavy", &extra, &cache, &out);
        assert_eq!(o.status.code(), Some(0), "{api:?}: {}", text(&o));
        // Solved, or (a heavy block in the goal) proved impossible: all of them, as with the
        // simulated perception.
        assert_eq!(r["success_rate"].as_f64(), Some(1.0), "{api:?}: {}", text(&o));
        let requests = log.lock().unwrap().clone();
        assert_eq!(requests.len(), 24, "{api:?}: three blocks, one request each: {requests:?}");
        assert!(requests.iter().all(|&(asked, _)| asked == 1));
        assert_no_key(&out, KEY);
        assert_no_key(&cache, KEY);
    }
}

#[test]
fn server_failures_and_prose_finish_the_run_with_clear_errors() {
    let quick =
        ["--num-tasks", "2", "--max-per-request", "1", "--set", "vlm.max_attempts=2", "--set", "vlm.backoff=0.01"];
    for mode in ["500", "prose"] {
        let (base, log) = server(Api::OpenAi, mode);
        let (cache, out) = (temp_dir("cache"), temp_dir("run"));
        let (o, r) = eval(Api::OpenAi, &base, "cover-heavy", &quick, &cache, &out);
        assert_eq!(o.status.code(), Some(0), "{mode}: the run finishes: {}", text(&o));
        assert!(!text(&o).contains("panicked"));
        let err = r["tasks"][0]["error"].as_str().unwrap_or_default().to_string();
        if mode == "500" {
            assert!(err.contains("openai: HTTP 500") && err.contains("model crashed"), "{err}");
        } else {
            assert!(err.contains("openai:test-model") && err.contains("no answer"), "{err}");
        }
        let made = log.lock().unwrap().len();
        // The cache is consistent afterwards: reopened by a second run over it.
        let (good, good_log) = server(Api::OpenAi, "ok");
        let out2 = temp_dir("rerun");
        let (o, r2) = eval(Api::OpenAi, &good, "cover-heavy", &quick, &cache, &out2);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
        if mode == "500" {
            // Failed requests were not cached: the healthy server answers them now.
            assert_eq!(r2["success_rate"].as_f64(), Some(1.0), "{}", text(&o));
            assert!(!good_log.lock().unwrap().is_empty());
        } else {
            // A reply the model did give is cached like any other: the rerun repeats it
            // without a request, and the same assertions are unanswered.
            assert!(made > 0 && good_log.lock().unwrap().is_empty());
            assert_eq!(r2["tasks"][0]["error"], r["tasks"][0]["error"]);
        }
    }
}

#[test]
fn unsure_answers_are_asked_again_from_another_view_and_their_confidences_reach_the_cache() {
    // Closed loop: the first answer about each block's colour comes back unsure, so the
    // robot asks it again from a wider view before acting on it.
    let (base, log) = server(Api::OpenAi, "unsure-first");
    let (cache, out) = (temp_dir("cache"), temp_dir("run"));
    let extra = ["--num-tasks", "4", "--max-per-request", "1", "--set", "exec.mode=closed-loop"];
    let (o, r) = eval(Api::OpenAi, &base, "cover-heavy", &extra, &cache, &out);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert_eq!(r["exec_mode"].as_str(), Some("closed-loop"), "{r}");
    assert_eq!(r["success_rate"].as_f64(), Some(1.0), "{}", text(&o));
    let reasks: u64 = r["tasks"].as_array().unwrap().iter().map(|t| t["reasks"].as_u64().unwrap()).sum();
    assert!(reasks >= 3, "each of the three blocks' colours is asked again at least once: {reasks}");
    let made = log.lock().unwrap().len();
    // The cache holds every answer with the confidence its log-probabilities gave.
    let db = rusqlite::Connection::open(cache.join("perception.sqlite")).unwrap();
    let mut stmt = db.prepare("SELECT view, confidence FROM assertion").unwrap();
    let rows: Vec<(i64, f64)> =
        stmt.query_map([], |r| Ok((r.get(0)?, r.get(1)?))).unwrap().map(Result::unwrap).collect();
    // (A request whose image and text were sent before is answered from its stored reply,
    // so there can be more answers than requests.)
    assert!(rows.len() >= made, "one answer per request at least: {} < {made}", rows.len());
    let (unsure, sure) = (0.6 / 0.99, 0.95 / 0.99);
    assert!(rows.iter().all(|&(_, c)| (c - unsure).abs() < 1e-9 || (c - sure).abs() < 1e-9), "{rows:?}");
    assert!(rows.iter().any(|&(view, c)| view == 0 && (c - unsure).abs() < 1e-9), "{rows:?}");
    assert!(rows.iter().any(|&(view, c)| view > 0 && (c - sure).abs() < 1e-9), "a wider view answered: {rows:?}");
    drop(stmt);
    drop(db);
    // A rerun from the cache asks nothing and repeats every task's record.
    let out2 = temp_dir("rerun");
    let (o, r2) = eval(Api::OpenAi, &base, "cover-heavy", &extra, &cache, &out2);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert_eq!(log.lock().unwrap().len(), made);
    assert_eq!(r2["vlm"]["requests"].as_u64(), Some(0));
    let record = |r: &Value| {
        r["tasks"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| (t["solved"].clone(), t["reasks"].clone(), t["questions"].clone(), t["skills_executed"].clone()))
            .collect::<Vec<_>>()
    };
    assert_eq!(record(&r2), record(&r));
}
