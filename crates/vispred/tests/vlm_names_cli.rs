//! `vispred learn --proposer vlm` against a hostile model that names its predicates `and`,
//! `not` and `forall`, and 10 KB long, in its specs, its programs and its rules, and keeps
//! doing so when asked to repair them. The bad names go back in the repair round and are
//! dropped; the run finishes with its results, a model whose domain plans, and no bad name
//! anywhere in the model.

use std::path::Path;
use std::process::{Command, Output};
use std::sync::{Arc, Mutex};

mod common;

use common::{Api, temp_dir, text};
use serde_json::Value;

const KEY: &str = "sk-names-test-key";

fn vispred(args: &[&str], cache: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vispred"))
        .args(args)
        .env("VISPRED_CACHE_DIR", cache)
        .env_remove("VISPRED_VLM_BASE_URL")
        .env("OPENAI_API_KEY", KEY)
        .output()
        .unwrap()
}

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))).unwrap()
}

/// An OpenAI-style server answering `answer(last user text)`; returns its base URL and the
/// user texts it was sent.
fn server(answer: impl Fn(&str) -> String + Send + 'static) -> (String, Arc<Mutex<Vec<String>>>) {
    let server = tiny_http::Server::http("127.0.0.1:0").unwrap();
    let base = format!("http://{}/v1", server.server_addr().to_ip().unwrap());
    let log = Arc::new(Mutex::new(Vec::new()));
    let log2 = log.clone();
    std::thread::spawn(move || {
        for mut rq in server.incoming_requests() {
            let mut body = String::new();
            rq.as_reader().read_to_string(&mut body).unwrap();
            let v: Value = serde_json::from_str(&body).unwrap_or(Value::Null);
            let user: String = v["messages"]
                .as_array()
                .and_then(|m| m.last())
                .and_then(|m| m["content"].as_array().cloned())
                .unwrap_or_default()
                .iter()
                .filter_map(|p| p["text"].as_str().map(str::to_string))
                .collect();
            log2.lock().unwrap().push(user.clone());
            let _ = rq.respond(tiny_http::Response::from_string(Api::OpenAi.reply(&answer(&user))));
        }
    });
    (base, log)
}

fn program(name: &str) -> String {
    format!(
        "```python\n# {name}(?r: robot) — the robot's fingers are open\ndef holds(state, objects):\n    r, = objects\n    \
         return state.get(r, \"fingers\") > 0.5\n```\n"
    )
}

/// A model that proposes bad names at every step, repairs included, beside one good
/// predicate (`PalmOpen`) and one good rule (`Busy`).
fn hostile(user: &str) -> String {
    let long = "Q".repeat(10_000);
    if user.contains("Propose these again") {
        format!("# Predicate Proposals\nand(?r: robot): still open\n{long}(?r: robot): still open\n")
    } else if user.contains("Write each of these predicates again") {
        format!("{}{}```pddl\n(:derived (forall ?r - robot) (not (PalmOpen ?r)))\n```", program("and"), program(&long))
    } else if user.contains("Write a program for each predicate") {
        format!("{}{}{}", program("and"), program(&long), program("PalmOpen"))
    } else if user.contains("Rewrite each specification below as a derived predicate") {
        format!(
            "```pddl\n(:derived (forall ?r - robot) (not (PalmOpen ?r)))\n(:derived ({long} ?r - robot) (not (PalmOpen ?r)))\n\
             (:derived (Busy ?r - robot) (not (PalmOpen ?r)))\n```"
        )
    } else if user.contains("logical concepts") {
        format!(
            "# Predicate Proposals\nnot(?r: robot): not PalmOpen\n{long}(?r: robot): x\nBusy(?r: robot): not PalmOpen\n"
        )
    } else if user.contains("List as many relational or visual properties") {
        "1. whether the hand is empty".into()
    } else {
        format!(
            "# Predicate Proposals\nand(?r: robot): the fingers are open\nExists(?r: robot): open\n\
             {long}(?r: robot): the fingers are open\nPalmOpen(?r: robot): the fingers are open\n"
        )
    }
}

#[test]
fn a_model_that_proposes_keywords_and_huge_names_still_gives_a_model_that_plans() {
    let (base, log) = server(hostile);
    let cache = temp_dir("names-cache");
    let out = temp_dir("names-run");
    let o = vispred(
        &[
            "learn",
            "--env",
            "cover",
            "--proposer",
            "vlm",
            "--vlm",
            Api::OpenAi.spec(),
            "--vlm-base-url",
            &base,
            "--num-tasks",
            "5",
            "--set",
            "learn.iterations=1",
            "--out",
            out.to_str().unwrap(),
        ],
        &cache,
    );
    let t = text(&o);
    assert_eq!(o.status.code(), Some(0), "{:.3000}", t);
    assert!(t.lines().all(|l| l.len() < 1000), "no output line holds a name whole");
    // The pool holds the given predicate and the two good proposals, nothing else.
    assert_eq!(json(&out.join("results.json"))["learning"]["candidates"].as_u64(), Some(3));

    // Every bad name was sent back, and none whole.
    let asked = log.lock().unwrap().clone();
    let sent_back = asked.join("\n");
    for why in ["`and` is a reserved PDDL word", "`Exists` is a reserved PDDL word", "is 10000 characters long"] {
        assert!(sent_back.contains(why), "{why} was sent back");
    }
    assert!(!sent_back.contains(&"Q".repeat(200)), "what is quoted is cut");

    // The model holds only names that keep the rule, and its files are where they belong.
    let model = out.join("model");
    let m = json(&model.join("model.json"));
    for p in m["predicates"].as_array().unwrap() {
        let name = p["name"].as_str().unwrap();
        assert!(vispred_core::name::check_name(name).is_ok(), "{name:.40}");
    }
    let domain = std::fs::read_to_string(model.join("domain.pddl")).unwrap();
    for bad in ["(and ?", "(not ?", "(exists ?", "(forall ?", "QQQQ"] {
        assert!(!domain.contains(bad), "{bad} in the domain:\n{domain}");
    }
    for f in std::fs::read_dir(model.join("predicates")).into_iter().flatten().flatten() {
        let name = f.file_name().to_string_lossy().to_string();
        let stem = name.strip_suffix(".star").unwrap();
        assert!(vispred_core::name::check_name(stem).is_ok(), "{name:.40}");
    }

    // The saved model evaluates, and its domain plans with `vispred plan`.
    let ev = temp_dir("names-eval");
    let exported = temp_dir("names-problems");
    let o = vispred(
        &[
            "eval",
            "--env",
            "cover",
            "--model",
            model.to_str().unwrap(),
            "--num-tasks",
            "3",
            "--export-problems",
            exported.to_str().unwrap(),
            "--out",
            ev.to_str().unwrap(),
        ],
        &cache,
    );
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let o = vispred(
        &["plan", exported.join("domain.pddl").to_str().unwrap(), exported.join("task-000.pddl").to_str().unwrap()],
        &cache,
    );
    assert!(matches!(o.status.code(), Some(0) | Some(12)), "{}", text(&o));
}
