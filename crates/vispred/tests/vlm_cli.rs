//! End-to-end tests of the VLM paths of the CLI against local servers speaking each API:
//! `vlm check`, ViLa, `eval --perception vlm`; reruns make no requests; keys never leak.

use std::path::Path;
use std::process::{Command, Output};
use std::sync::{Arc, Mutex};

mod common;

use common::{Api, assert_no_key, temp_dir};
use serde_json::{Value, json};

const KEY: &str = "sk-cli-test-DO-NOT-LEAK-7c1f";

fn vispred(args: &[&str], cache: &Path, key_var: &str) -> Output {
    vispred_with_key(args, cache, key_var, KEY)
}

fn vispred_with_key(args: &[&str], cache: &Path, key_var: &str, key: &str) -> Output {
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

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// The user text of a request, in any of the three formats.
fn user_text(api: Api, body: &Value) -> String {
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
enum Fault {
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
fn server(api: Api, answer: impl Fn(&str) -> String + Send + 'static) -> (String, Arc<Mutex<Vec<String>>>) {
    faulty_server(api, answer, |_| None)
}

/// [`server`], where request `k` (from 0, every HTTP request counted) gets `fault(k)` when it
/// says so.
fn faulty_server(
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

#[test]
fn vlm_check_prints_reply_latency_and_tokens() {
    for api in Api::ALL {
        let (base, log) = server(api, |_| "Red".into());
        let cache = temp_dir("check");
        let o = vispred(&["vlm", "check", "--vlm", api.spec(), "--vlm-base-url", &base], &cache, api.key_var());
        let t = text(&o);
        assert_eq!(o.status.code(), Some(0), "{t}");
        assert!(t.contains("reply:    Red") && t.contains("tokens:   100 in, 10 out") && t.contains("latency:"), "{t}");
        assert_eq!(log.lock().unwrap().len(), 1);
        assert!(!t.contains(KEY));
    }
}

/// A key that URL- and JSON-encoding change.
const ODD_KEY: &str = "sk-cli/ODD+key=9d2e-0123456789";

/// Every form of [`ODD_KEY`] an echoing server may send back.
fn odd_key_forms() -> Vec<String> {
    let pct: String = ODD_KEY
        .bytes()
        .map(|b| if b.is_ascii_alphanumeric() || b == b'-' { (b as char).to_string() } else { format!("%{b:02X}") })
        .collect();
    let b64 = base64::Engine::encode(&base64::engine::general_purpose::STANDARD, ODD_KEY);
    vec![ODD_KEY.into(), pct.clone(), pct.to_ascii_lowercase(), ODD_KEY.to_ascii_uppercase(), b64]
}

/// A server for `api` that answers "Red", then echoes every header it got and every form of
/// the key, with terminal escapes: a title change, a colour, a bell, a bidirectional override.
fn echoing_server(api: Api) -> String {
    let server = tiny_http::Server::http("127.0.0.1:0").unwrap();
    let addr = format!("http://{}", server.server_addr().to_ip().unwrap());
    std::thread::spawn(move || {
        for mut rq in server.incoming_requests() {
            let mut body = String::new();
            let _ = rq.as_reader().read_to_string(&mut body);
            let headers: Vec<String> = rq.headers().iter().map(|h| format!("{}: {}", h.field, h.value)).collect();
            let text = format!(
                "Red \u{1b}]0;pwned\u{7}\u{1b}[31m\u{202e} you sent {} and {}",
                odd_key_forms().join(" "),
                headers.join(" | ")
            );
            let _ = rq.respond(tiny_http::Response::from_string(api.reply(&text)));
        }
    });
    if api == Api::OpenAi { format!("{addr}/v1") } else { addr }
}

/// No raw escape, bell, carriage return or bidirectional override in `t`.
fn assert_no_raw_controls(t: &str) {
    let bad: Vec<char> = t.chars().filter(|&c| (c.is_control() && c != '\n') || c == '\u{202e}').collect();
    assert!(bad.is_empty(), "{bad:?} in {t:?}");
}

#[test]
fn vlm_check_prints_no_echoed_key_and_no_raw_escapes() {
    for api in Api::ALL {
        let base = echoing_server(api);
        let cache = temp_dir("check-echo");
        let args = ["vlm", "check", "--vlm", api.spec(), "--vlm-base-url", &base];
        let o = vispred_with_key(&args, &cache, api.key_var(), ODD_KEY);
        let t = text(&o);
        assert_eq!(o.status.code(), Some(0), "{t}");
        assert!(t.contains("reply:    Red \\u{1b}]0;pwned\\u{7}") && t.contains("<redacted>"), "{t}");
        for form in odd_key_forms() {
            assert!(!t.to_ascii_lowercase().contains(&form.to_ascii_lowercase()), "{form} in {t}");
        }
        assert_no_raw_controls(&t);
        assert_no_key(&cache, ODD_KEY);
    }
    // A server's error text is escaped too, and cut.
    let server = tiny_http::Server::http("127.0.0.1:0").unwrap();
    let base = format!("http://{}/v1", server.server_addr().to_ip().unwrap());
    std::thread::spawn(move || {
        for rq in server.incoming_requests() {
            let m = format!("slow down \u{1b}[31m\u{1b}]0;TITLE\u{7} {ODD_KEY} {}", "z".repeat(10_000));
            let body = json!({"error": {"message": m}}).to_string();
            let _ = rq.respond(tiny_http::Response::from_string(body).with_status_code(400));
        }
    });
    let cache = temp_dir("check-escape");
    let o = vispred_with_key(
        &["vlm", "check", "--vlm", "openai:m", "--vlm-base-url", &base],
        &cache,
        "OPENAI_API_KEY",
        ODD_KEY,
    );
    let t = text(&o);
    assert_eq!(o.status.code(), Some(1), "{t}");
    assert!(t.contains("HTTP 400") && t.contains("slow down \\u{1b}[31m\\u{1b}]0;TITLE\\u{7} <redacted>"), "{t}");
    assert!(t.len() < 1000, "the error is cut: {} bytes", t.len());
    assert_no_raw_controls(&t);
}

/// A ViLa "model" for Cover: covers each goal target with its block.
fn vila_cover(user: &str) -> String {
    let mut plan = String::from("The blocks are on the table.\nPlan:\n");
    for line in user.lines().filter(|l| l.starts_with("Covers(")) {
        let inner = &line["Covers(".len()..line.len() - 1];
        let (block, target) = inner.split_once(", ").unwrap();
        plan.push_str(&format!("Pick({block}:block)\nPlace({block}:block, {target}:target)\n"));
    }
    plan
}

#[test]
fn vila_plans_run_end_to_end_and_reruns_make_no_requests() {
    for api in Api::ALL {
        let (base, log) = server(api, vila_cover);
        let cache = temp_dir("vila-cache");
        let out = temp_dir("vila-run");
        let args = [
            "eval",
            "--env",
            "cover",
            "--approach",
            "vila",
            "--num-tasks",
            "6",
            "--vlm",
            api.spec(),
            "--vlm-base-url",
            &base,
            "--out",
            out.to_str().unwrap(),
        ];
        let o = vispred(&args, &cache, api.key_var());
        let t = text(&o);
        assert_eq!(o.status.code(), Some(0), "{t}");
        let results: Value = serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
        assert_eq!(results["success_rate"].as_f64(), Some(1.0), "{t}");
        assert_eq!(results["vlm"]["requests"].as_u64(), Some(6));
        assert_eq!(log.lock().unwrap().len(), 6);
        // The prompt names the goal with id_names and lists the skills.
        assert!(log.lock().unwrap()[0].contains("Place(block, target)"));
        let o = vispred(&args, &cache, api.key_var());
        assert_eq!(o.status.code(), Some(0));
        assert_eq!(log.lock().unwrap().len(), 6, "a rerun makes zero requests");
        let results: Value = serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
        assert_eq!(results["vlm"]["requests"].as_u64(), Some(0));
        assert_eq!(results["vlm"]["cache_hits"].as_u64(), Some(6));
        assert_no_key(&out, KEY);
        assert_no_key(&cache, KEY);
        assert!(!text(&o).contains(KEY));
    }
}

#[test]
fn an_unreadable_vila_plan_is_a_failed_plan_not_a_crash() {
    let (base, _) = server(Api::OpenAi, |_| "Plan:\nTeleport(block3:block)\n".into());
    let cache = temp_dir("bad-vila");
    let out = temp_dir("bad-vila-run");
    let o = vispred(
        &[
            "eval",
            "--env",
            "cover",
            "--approach",
            "vila",
            "--num-tasks",
            "2",
            "--vlm",
            "openai:m",
            "--vlm-base-url",
            &base,
            "--out",
            out.to_str().unwrap(),
        ],
        &cache,
        "OPENAI_API_KEY",
    );
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let results: Value = serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    assert_eq!(results["success_rate"].as_f64(), Some(0.0));
    assert_eq!(results["tasks"][0]["plans_tried"].as_u64(), Some(1));
}

#[test]
fn vlm_modes_need_a_model_and_a_key() {
    let cache = temp_dir("nokey");
    let o = vispred(&["eval", "--env", "cover", "--approach", "vila"], &cache, "UNRELATED_VAR");
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("needs --vlm PROVIDER:MODEL"), "{}", text(&o));
    // The VLM proposer without a model stops before learning starts.
    let o = vispred(
        &["learn", "--env", "cover", "--proposer", "vlm", "--out", cache.join("run").to_str().unwrap()],
        &cache,
        "UNRELATED_VAR",
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).starts_with("error: --proposer vlm needs --vlm PROVIDER:MODEL"), "{}", text(&o));
    let o = Command::new(env!("CARGO_BIN_EXE_vispred"))
        .args(["eval", "--env", "cover", "--approach", "vila", "--vlm", "anthropic:m", "--out"])
        .arg(cache.join("vila-run"))
        .env("VISPRED_CACHE_DIR", &cache)
        .env_remove("ANTHROPIC_API_KEY")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("no API key: set ANTHROPIC_API_KEY"), "{}", text(&o));
}

/// A proposing "model" for Cover: S2 and S1 ask for specs (whether the hand is empty, which
/// block it holds), code synthesis gets a broken program first and its repair next (as prose
/// without a code block), S3 and the rule step a derived concept. Perception stays simulated,
/// so every request is a proposal.
fn proposer_cover(user: &str) -> String {
    const PALM_OPEN: &str = "# PalmOpen(?r: robot) — the robot's fingers are open\n\
                              def holds(state, objects):\n    r, = objects\n    \
                              return state.get(r, \"fingers\") > 0.5\n";
    const GRASPED: &str = "# Grasped(?b: block) — the closed hand is over the block\n\
                           def holds(state, objects):\n    b, = objects\n    \
                           robot = state.get_objects(\"robot\")[0]\n    \
                           if state.get(robot, \"fingers\") > 0.5:\n        return False\n    \
                           return abs(state.get(robot, \"pose_y_norm\") - state.get(b, \"pose_y_norm\")) < 0.03\n";
    if user.contains("could not be used") {
        // Prose with the program but no code block.
        format!("Here it is again, with the comparison completed:\n\n{GRASPED}\nThis should work now.")
    } else if user.contains("Write a program for each predicate") {
        // Grasped has a syntax error; Gripping raises wherever the hand is closed.
        let gripping = "# Gripping(?r: robot) — the hand grips\ndef holds(state, objects):\n    r, = objects\n    \
                        if state.get(r, \"fingers\") < 0.5:\n        return state.get(r, \"grip\") > 0\n    return False\n";
        format!("```python\n{PALM_OPEN}```\n```python\n{}```\n```python\n{gripping}```", GRASPED.replace("< 0.03", "<"))
    } else if user.contains("Rewrite each specification below as a derived predicate") {
        "```pddl\n(:derived (Busy ?r - robot) (not (PalmOpen ?r)))\n```".into()
    } else if user.contains("logical concepts") {
        "# Predicate Proposals\nBusy(?r: robot): not PalmOpen\n".into()
    } else if user.contains("List as many relational or visual properties") {
        "1. whether the hand is empty\n2. which block the hand holds".into()
    } else {
        "# Predicate Proposals\nHandEmpty(?r: robot): the fingers are open\nHolding(?b: block): the hand holds the block\n"
            .into()
    }
}

/// `vispred learn --env cover --proposer vlm` against the server at `base`, writing to `out`.
fn learn_cover_with_vlm(api: Api, base: &str, cache: &Path, out: &Path, extra: &[&str]) -> Output {
    learn_cover_with(api, "vlm", base, cache, out, extra)
}

/// `vispred learn --env cover --proposer PROPOSER` with the model at `base`.
fn learn_cover_with(api: Api, proposer: &str, base: &str, cache: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["learn", "--env", "cover", "--proposer", proposer, "--vlm", api.spec(), "--vlm-base-url", base];
    args.extend_from_slice(extra);
    args.extend(["--out", out.to_str().unwrap()]);
    vispred(&args, cache, api.key_var())
}

#[test]
fn learn_with_a_vlm_proposer_repairs_keeps_a_transcript_and_replays_from_the_cache() {
    for api in Api::ALL {
        learn_with_vlm_proposer(api);
    }
}

fn learn_with_vlm_proposer(api: Api) {
    let (base, log) = server(api, proposer_cover);
    let cache = temp_dir("learn-vlm-cache");
    // Perception by the VLM too: the given predicate is ground truth and the proposed
    // programs read features, so it is never asked.
    let extra = ["--num-tasks", "10", "--set", "learn.iterations=2", "--perception", "vlm"];
    let run = |out: &Path| learn_cover_with_vlm(api, &base, &cache, out, &extra);
    let out = temp_dir("learn-vlm-1");
    let o = run(&out);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(0), "{t}");
    let asked = log.lock().unwrap().len();
    assert!(asked >= 5, "specs, code, repair, concepts, rules: {asked} requests");
    let results: Value = serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    assert_eq!(results["learning"]["vlm_requests"].as_u64(), Some(asked as u64));
    // The oracle's test success in Cover: the proposed hand predicates are what it lacked.
    assert_eq!(results["success_rate"].as_f64(), Some(1.0), "{t}");
    assert!(results["learning"]["vlm_input_tokens"].as_u64().unwrap() > 0);
    let transcript = std::fs::read_to_string(out.join("transcript.md")).unwrap();
    for part in
        ["template `s2_specs`", "template `code`", "template `repair`", "template `s3_specs`", "template `rules`"]
    {
        assert!(transcript.contains(part), "{part} in the transcript");
    }
    assert!(transcript.contains("`Grasped`: proposal:7:"), "the repair names the error's place");
    // The images the prompts carried are kept beside the transcript, as it names them.
    let named = transcript.lines().find(|l| l.starts_with("Images: ")).expect("a prompt with images");
    for file in named["Images: ".len()..].split(", ") {
        let png = std::fs::read(out.join(file)).unwrap();
        assert_eq!(&png[1..4], b"PNG", "{file}");
    }
    // The repaired predicate is in the pool with its provenance; where it is part of the
    // model, model.json names its prompt and reply.
    let model: Value = serde_json::from_str(&std::fs::read_to_string(out.join("model/model.json")).unwrap()).unwrap();
    for p in model["predicates"].as_array().unwrap().iter().filter(|p| p["origin"] == "vlm") {
        assert!(p["prompt"].is_string() && p["reply"].is_string(), "{p}");
    }
    // A rerun with the same cache asks nothing and learns the same model.
    let again = temp_dir("learn-vlm-2");
    let o = run(&again);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert_eq!(log.lock().unwrap().len(), asked, "the rerun made no requests");
    let results: Value = serde_json::from_str(&std::fs::read_to_string(again.join("results.json")).unwrap()).unwrap();
    assert_eq!(results["learning"]["vlm_requests"].as_u64(), Some(0));
    assert!(results["learning"]["vlm_cache_hits"].as_u64().unwrap() >= asked as u64);
    for f in ["model/domain.pddl", "model/model.json"] {
        assert_eq!(std::fs::read(out.join(f)).unwrap(), std::fs::read(again.join(f)).unwrap(), "{f} differs");
    }
    assert_no_key(&out, KEY);
    assert_no_key(&again, KEY);
    assert_no_key(&cache, KEY);
}

#[test]
fn a_spent_vlm_budget_stops_proposing_and_keeps_the_model() {
    let api = Api::OpenAi;
    let (base, log) = server(api, proposer_cover);
    let cache = temp_dir("learn-vlm-budget-cache");
    let out = temp_dir("learn-vlm-budget");
    let learn_to = |out: &Path, budget: &str| {
        learn_cover_with_vlm(api, &base, &cache, out, &["--num-tasks", "5", "--set", budget])
    };
    let learn = |budget: &str| learn_to(&out, budget);
    let o = learn("vlm.max_requests=2");
    let t = text(&o);
    assert_eq!(o.status.code(), Some(0), "{t}");
    assert!(t.contains("proposing stopped: the VLM request budget is spent (2 replies of vlm.max_requests=2)"), "{t}");
    assert_eq!(log.lock().unwrap().len(), 2);
    let results: Value = serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    assert_eq!(results["learning"]["vlm_requests"].as_u64(), Some(2));
    assert!(results["learning"]["vlm_budget_spent"].as_str().unwrap().contains("vlm.max_requests=2"));
    assert!(out.join("model/domain.pddl").exists() && out.join("transcript.md").exists());
    // Cached replies count against the budget too: a rerun stops at the same question, asks
    // nothing new and learns the same model.
    let again = temp_dir("learn-vlm-budget-2");
    let o = learn_to(&again, "vlm.max_requests=2");
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(text(&o).contains("budget is spent (2 replies"), "{}", text(&o));
    assert_eq!(log.lock().unwrap().len(), 2, "the rerun made no requests");
    for f in ["model/domain.pddl", "model/model.json"] {
        assert_eq!(std::fs::read(out.join(f)).unwrap(), std::fs::read(again.join(f)).unwrap(), "{f} differs");
    }
    for bad in ["vlm.max_tokens=0", "vlm.repair_rounds=-1"] {
        let o = learn(bad);
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
        assert!(text(&o).contains(bad.split('=').next().unwrap()), "{}", text(&o));
    }
}

#[test]
fn a_key_the_model_echoes_reaches_no_transcript_cache_or_output() {
    let (base, log) = server(Api::OpenAi, |user| format!("{}\n\nAuthorization: Bearer {KEY}", proposer_cover(user)));
    let cache = temp_dir("learn-vlm-echo-cache");
    let out = temp_dir("learn-vlm-echo");
    let o =
        learn_cover_with_vlm(Api::OpenAi, &base, &cache, &out, &["--num-tasks", "5", "--set", "learn.iterations=1"]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(0), "{t}");
    assert!(!log.lock().unwrap().is_empty());
    let transcript = std::fs::read_to_string(out.join("transcript.md")).unwrap();
    assert!(transcript.contains("Authorization: Bearer <redacted>"), "the echo is in the transcript, redacted");
    assert!(!t.contains(KEY), "{t}");
    assert_no_key(&out, KEY);
    assert_no_key(&cache, KEY);
}

#[test]
fn a_server_that_reports_no_tokens_still_spends_the_token_budget() {
    let api = Api::OpenAi;
    let count = Arc::new(Mutex::new(0));
    let count2 = count.clone();
    let (base, _) = faulty_server(api, proposer_cover, move |_| {
        *count2.lock().unwrap() += 1;
        Some(Fault::NoUsage)
    });
    let cache = temp_dir("learn-vlm-nousage-cache");
    let out = temp_dir("learn-vlm-nousage");
    let o = learn_cover_with_vlm(api, &base, &cache, &out, &["--num-tasks", "5", "--set", "vlm.max_tokens=200"]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(0), "{t}");
    // The first prompt alone is well over 800 bytes: its estimate spends the budget.
    assert!(t.contains("proposing stopped: the VLM token budget is spent ("), "{t}");
    assert_eq!(*count.lock().unwrap(), 1, "one reply, then the budget is spent");
    let results: Value = serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    assert!(results["learning"]["vlm_input_tokens"].as_u64().unwrap() > 200, "{}", results["learning"]);
    assert!(results["learning"]["vlm_output_tokens"].as_u64().unwrap() > 0, "{}", results["learning"]);
}

#[test]
fn a_failing_vlm_stops_learning_with_a_clear_error_and_the_run_resumes() {
    let api = Api::OpenAi;
    let cache = temp_dir("learn-vlm-fail-cache");
    let out = temp_dir("learn-vlm-fail");
    for status in [500, 429] {
        let count = Arc::new(Mutex::new(0));
        let count2 = count.clone();
        let (bad, _) = faulty_server(api, proposer_cover, move |_| {
            *count2.lock().unwrap() += 1;
            Some(Fault::Status(status))
        });
        let o = learn_cover_with_vlm(
            api,
            &bad,
            &cache,
            &out,
            &["--num-tasks", "5", "--set", "vlm.max_attempts=2", "--set", "vlm.backoff=0.01"],
        );
        let t = text(&o);
        assert_ne!(o.status.code(), Some(0), "{t}");
        assert!(t.contains("proposing predicates") && t.contains(&format!("HTTP {status}")), "{t}");
        assert_eq!(*count.lock().unwrap(), 2, "two attempts, then the error");
        assert!(!out.join("results.json").exists());
        assert!(out.join("checkpoint.json").exists(), "the exploration before proposing is kept");
    }
    // With the model back, --resume finishes the run.
    let (base, _) = server(api, proposer_cover);
    let o = learn_cover_with_vlm(api, &base, &cache, &out, &["--num-tasks", "5", "--resume"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(out.join("results.json").exists());
    assert_no_key(&out, KEY);
    assert_no_key(&cache, KEY);
}

#[test]
fn grammar_and_vlm_adds_the_grammars_rules_over_the_vlms_predicates() {
    let api = Api::OpenAi;
    let (base, _) = server(api, proposer_cover);
    let cache = temp_dir("learn-gv-cache");
    let (vlm_only, both) = (temp_dir("learn-gv-vlm"), temp_dir("learn-gv-both"));
    let extra = ["--num-tasks", "5", "--set", "learn.iterations=1"];
    let o = learn_cover_with_vlm(api, &base, &cache, &vlm_only, &extra);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let o = learn_cover_with(api, "grammar+vlm", &base, &cache, &both, &extra);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let candidates = |dir: &Path| {
        let r: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("results.json")).unwrap()).unwrap();
        r["learning"]["candidates"].as_u64().unwrap()
    };
    // The same VLM replies (from the cache), plus rules (negations, quantifiers) over them.
    assert!(candidates(&both) > candidates(&vlm_only) + 3, "{} vs {}", candidates(&both), candidates(&vlm_only));
}

/// The model file of a run.
fn model_bytes(out: &Path) -> Vec<u8> {
    std::fs::read(out.join("model/model.json")).unwrap()
}

#[test]
fn faults_during_proposal_stop_or_finish_the_run_and_the_cache_stays_consistent() {
    let api = Api::OpenAi;
    let extra = ["--num-tasks", "5", "--set", "learn.iterations=2"];
    let fast = ["--set", "vlm.max_attempts=2", "--set", "vlm.backoff=0.01", "--set", "vlm.timeout=0.5"];
    // The run the faults must not change.
    let (base, reference_log) = server(api, proposer_cover);
    let reference = temp_dir("learn-fault-ref");
    let o = learn_cover_with_vlm(api, &base, &temp_dir("learn-fault-ref-cache"), &reference, &extra);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));

    // A server that never answers: each attempt times out, and the run stops with the error and
    // its checkpoint.
    let cache = temp_dir("learn-fault-cache");
    let out = temp_dir("learn-fault");
    let (hung, _) = faulty_server(api, proposer_cover, |_| Some(Fault::Hang));
    let args: Vec<&str> = extra.iter().chain(&fast).copied().collect();
    let o = learn_cover_with_vlm(api, &hung, &cache, &out, &args);
    let t = text(&o);
    assert_ne!(o.status.code(), Some(0), "{t}");
    assert!(t.contains("proposing predicates") && t.contains("timed out") && t.contains("2 attempt"), "{t}");
    assert!(out.join("checkpoint.json").exists() && !out.join("results.json").exists());

    // Resumed against a server whose first reply is cut off and whose third holds no text: the
    // cut-off reply is retried, the empty one ends its batch, and the run finishes.
    let (flaky, log) = faulty_server(api, proposer_cover, |k| match k {
        0 => Some(Fault::Truncate),
        3 => Some(Fault::Empty),
        _ => None,
    });
    let resumed: Vec<&str> = args.iter().copied().chain(["--resume"]).collect();
    let o = learn_cover_with_vlm(api, &flaky, &cache, &out, &resumed);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(0), "{t}");
    let transcript = std::fs::read_to_string(out.join("transcript.md")).unwrap();
    assert!(transcript.contains("the model gave no text"), "the empty reply is reported");
    let answered = log.lock().unwrap().len();
    let results: Value = serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    assert_eq!(results["learning"]["vlm_requests"].as_u64(), Some(answered as u64 + 2), "two faulty attempts");

    // The cache holds exactly the answered replies: a fresh rerun takes what it can from the
    // cache, asks only what the faulty run never got answered (the question that got no text,
    // and what its batch would have asked next), and learns what the fault-free run learned.
    let (replay, log) = server(api, proposer_cover);
    let again = temp_dir("learn-fault-again");
    let o = learn_cover_with_vlm(api, &replay, &cache, &again, &extra);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let asked_again = log.lock().unwrap().len();
    assert!(asked_again >= 1, "the question that got no text is asked again");
    let results: Value = serde_json::from_str(&std::fs::read_to_string(again.join("results.json")).unwrap()).unwrap();
    let hits = results["learning"]["vlm_cache_hits"].as_u64().unwrap() as usize;
    assert_eq!(hits + asked_again, reference_log.lock().unwrap().len(), "the same questions as the reference");
    assert_eq!(model_bytes(&again), model_bytes(&reference));
    assert_no_key(&out, KEY);
    assert_no_key(&cache, KEY);
}
