//! End-to-end tests of the VLM paths of the CLI against local servers speaking each API:
//! `vlm check`, ViLa, `eval --perception vlm`; reruns make no requests; keys never leak.

use std::process::Command;

mod common;

use common::vlm_server::{KEY, server, text, vispred, vispred_with_key};
use common::{Api, assert_no_key, temp_dir};
use serde_json::{Value, json};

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
        let rerun: Vec<&str> = args.iter().copied().chain(["--force"]).collect();
        let o = vispred(&rerun, &cache, api.key_var());
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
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
