//! The VLM proposer's transcript is written as the run goes (issue 26): a run killed with
//! SIGKILL while the model is being asked still leaves `transcript.md` with every exchange
//! of the batches it finished.

use std::io::Read;
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

mod common;

use common::temp_dir;
use serde_json::{Value, json};

const KEY: &str = "sk-transcript-test-key";

/// The text of the last user message of an OpenAI chat request.
fn last_user_text(body: &Value) -> String {
    let Some(msgs) = body["messages"].as_array() else { return String::new() };
    let Some(last) = msgs.iter().rev().find(|m| m["role"] == "user") else { return String::new() };
    match &last["content"] {
        Value::String(s) => s.clone(),
        Value::Array(parts) => parts.iter().filter_map(|p| p["text"].as_str()).collect::<Vec<_>>().join("\n"),
        _ => String::new(),
    }
}

/// A small proposing model: one spec, its program, a derived concept and its rule.
fn answer(user: &str) -> String {
    const PALM_OPEN: &str = "# PalmOpen(?r: robot) — the robot's fingers are open\n\
                             def holds(state, objects):\n    r, = objects\n    \
                             return state.get(r, \"fingers\") > 0.5\n";
    if user.contains("Write a program for each predicate") {
        format!("```python\n{PALM_OPEN}```")
    } else if user.contains("Rewrite each specification below as a derived predicate") {
        "```pddl\n(:derived (Busy ?r - robot) (not (PalmOpen ?r)))\n```".into()
    } else if user.contains("logical concepts") {
        "# Predicate Proposals\nBusy(?r: robot): not PalmOpen\n".into()
    } else if user.contains("List as many relational or visual properties") {
        "1. whether the hand is open".into()
    } else {
        "# Predicate Proposals\nPalmOpen(?r: robot): the fingers are open\n".into()
    }
}

/// An OpenAI-style server that answers until the second proposal batch begins (its first
/// prompt, S1's or S2's, opens with the same sentence), then never answers again.
fn server() -> (String, Arc<AtomicUsize>, Arc<Mutex<Vec<tiny_http::Request>>>) {
    let server = tiny_http::Server::http("127.0.0.1:0").unwrap();
    let base = format!("http://{}/v1", server.server_addr().to_ip().unwrap());
    let answered = Arc::new(AtomicUsize::new(0));
    let held = Arc::new(Mutex::new(Vec::new()));
    let (answered2, held2) = (answered.clone(), held.clone());
    std::thread::spawn(move || {
        let mut batches = 0;
        for mut rq in server.incoming_requests() {
            let mut body = String::new();
            rq.as_reader().read_to_string(&mut body).unwrap();
            let user = last_user_text(&serde_json::from_str(&body).unwrap_or(Value::Null));
            if user.starts_with("You are an expert in robot planning. A robot learns") {
                batches += 1;
            }
            if batches >= 2 {
                // Kept open and unanswered: the run waits here until it is killed.
                held2.lock().unwrap().push(rq);
                continue;
            }
            let reply = json!({"choices": [{"message": {"role": "assistant", "content": answer(&user)}}],
                               "usage": {"prompt_tokens": 100, "completion_tokens": 10}});
            let _ = rq.respond(tiny_http::Response::from_string(reply.to_string()));
            answered2.fetch_add(1, Ordering::Relaxed);
        }
    });
    (base, answered, held)
}

fn transcript_entries(out: &Path) -> usize {
    std::fs::read_to_string(out.join("transcript.md")).map_or(0, |t| t.matches("template `").count())
}

#[test]
fn a_run_killed_while_proposing_keeps_the_transcript_of_finished_batches() {
    let (base, answered, held) = server();
    let cache = temp_dir("transcript-cache");
    let out = temp_dir("transcript-run");
    // Cover Heavy proposes in two batches per iteration.
    let mut child = Command::new(env!("CARGO_BIN_EXE_vispred"))
        .args(["learn", "--env", "cover-heavy", "--proposer", "vlm", "--vlm", "openai:test-model"])
        .args(["--vlm-base-url", &base, "--num-tasks", "2", "--set", "vlm.timeout=600"])
        .args(["--out", out.to_str().unwrap()])
        .env("VISPRED_CACHE_DIR", &cache)
        .env("OPENAI_API_KEY", KEY)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait (generously: CI machines are loaded) until the run is held in the second batch.
    let start = Instant::now();
    while held.lock().unwrap().is_empty() && start.elapsed() < Duration::from_secs(300) {
        if let Some(status) = child.try_wait().unwrap() {
            let mut err = String::new();
            child.stderr.take().unwrap().read_to_string(&mut err).unwrap();
            panic!("the run ended before the second batch ({status}): {err}");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(!held.lock().unwrap().is_empty(), "the run never reached the second batch");
    child.kill().unwrap();
    child.wait().unwrap();
    let n = answered.load(Ordering::Relaxed);
    assert!(n >= 2, "the first batch asked for specs and code: {n} replies");
    assert_eq!(transcript_entries(&out), n, "every exchange of the finished batch is in transcript.md");
    assert!(!out.join("results.json").exists());
    common::assert_no_key(&out, KEY);
}
