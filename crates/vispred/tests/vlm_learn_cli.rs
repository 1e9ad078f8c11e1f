//! End-to-end tests of `vispred learn` with a VLM proposer against local servers speaking
//! each API: repairs, transcripts, budgets, faults; reruns make no requests; keys never leak.

use std::path::Path;
use std::process::Output;
use std::sync::{Arc, Mutex};

mod common;

use common::vlm_server::{Fault, KEY, faulty_server, server, text, vispred};
use common::{Api, assert_no_key, temp_dir};
use serde_json::Value;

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
    // Resets: this model, learned in two iterations, places blocks it cannot pick up again, so
    // a closed-loop episode that places the wrong one first cannot recover; the reset protocol
    // tries its next plan from the start.
    let extra = ["--num-tasks", "10", "--set", "learn.iterations=2", "--set", "exec.mode=reset", "--perception", "vlm"];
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
            // Each failure replaces the checkpoint the one before left.
            &["--num-tasks", "5", "--set", "vlm.max_attempts=2", "--set", "vlm.backoff=0.01", "--force"],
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
