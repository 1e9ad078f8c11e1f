//! Fuzzing of the model-folder reader (`vispred eval --model DIR`), proptest-driven so it
//! runs on a stable toolchain and inside `cargo test`, a bounded number of cases: mutated
//! `model.json`, `domain.pddl` and program files never panic the reader, and a folder it
//! accepts can be written elsewhere without a file appearing outside the destination.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use proptest::prelude::*;
use serde_json::{Value, json};

const DOMAIN: &str = "(define (domain cover-learned)
  (:requirements :strips :typing :negative-preconditions :existential-preconditions :derived-predicates)
  (:types robot - object table - object block - object target - object)
  (:predicates
    (Covers ?x0 - block ?x1 - target)
    (bbox_upper_gt_582_block ?x0 - block)
    (none0_bbox_upper_gt_582_block))
  (:derived (none0_bbox_upper_gt_582_block)
      (not (exists (?z - block) (bbox_upper_gt_582_block ?z))))
  ;; vispred: skill Pick ?b0
  (:action Pick0
    :parameters (?b0 - block)
    :precondition (and (none0_bbox_upper_gt_582_block))
    :effect (and (bbox_upper_gt_582_block ?b0)))
  ;; vispred: skill Place ?b0 ?t1
  (:action Place0
    :parameters (?b0 - block ?t1 - target)
    :precondition (and (bbox_upper_gt_582_block ?b0))
    :effect (and (Covers ?b0 ?t1) (not (bbox_upper_gt_582_block ?b0))))
)
";

const PROGRAM: &str = "# bbox_upper_gt_582_block(?a: block) — the bbox_upper of ?a is above 582.0
def holds(state, objects):
    a, = objects
    return state.get(a, \"bbox_upper\") > 582.0
";

fn model_json() -> Value {
    json!({
        "domain": "domain.pddl",
        "env": "cover",
        "hlas": ["Pick0", "Place0"],
        "predicates": [
            {"cost": 3.0, "iteration": 0, "kind": "given", "name": "Covers", "origin": "given",
             "params": ["block", "target"], "selected": true},
            {"cost": 6.0, "iteration": 1, "kind": "primitive", "name": "bbox_upper_gt_582_block",
             "origin": "grammar:threshold", "params": ["block"], "program": "bbox_upper_gt_582_block.star",
             "selected": false, "strategy": "S2"},
            {"cost": 4.0, "iteration": 1, "kind": "derived", "name": "none0_bbox_upper_gt_582_block",
             "origin": "grammar:derived:none", "params": [], "selected": true, "strategy": "S3",
             "rule": "(:derived (none0_bbox_upper_gt_582_block) (not (exists (?z - block) (bbox_upper_gt_582_block ?z))))"}
        ],
        "seed": 1
    })
}

fn scratch() -> PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let d = std::env::temp_dir().join(format!(
        "vispred-fuzz-model-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `root/model` holding the three files, and a file beside it a hostile path could reach.
fn folder(domain: &str, json: &str, program: &[u8]) -> PathBuf {
    let root = scratch();
    let dir = root.join("model");
    std::fs::create_dir_all(dir.join("predicates")).unwrap();
    std::fs::write(dir.join("domain.pddl"), domain).unwrap();
    std::fs::write(dir.join("model.json"), json).unwrap();
    std::fs::write(dir.join("predicates/bbox_upper_gt_582_block.star"), program).unwrap();
    std::fs::write(root.join("victim.star"), PROGRAM).unwrap();
    dir
}

/// Every file below `dir`, relative.
fn files(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            if e.path().is_dir() {
                stack.push(e.path());
            } else {
                out.push(e.path().strip_prefix(dir).unwrap().display().to_string());
            }
        }
    }
    out.sort();
    out
}

/// Reads the folder; if it is accepted, writes it to a fresh place and checks that only the
/// model's own files appeared there.
fn read_and_rewrite(dir: &Path) {
    let Ok(model) = vispred_learn::model::load_model(dir) else { return };
    let dest_root = scratch();
    let dest = dest_root.join("out");
    model.write(&dest, json!({})).expect("an accepted model can be written again");
    for f in files(&dest_root) {
        assert!(f.starts_with("out/") && !f.contains(".."), "wrote {f}");
    }
    vispred_learn::model::load_model(&dest).expect("a written model reads back");
}

/// A value a hostile `model.json` might hold.
fn hostile_value() -> impl Strategy<Value = Value> {
    prop_oneof![
        Just(json!("../victim.star")),
        Just(json!("../../victim.star")),
        Just(json!("/etc/passwd")),
        Just(json!("/dev/zero")),
        Just(json!("and")),
        Just(json!("x".repeat(300))),
        Just(json!("a\u{1b}[31m")),
        Just(json!(null)),
        Just(json!(1e308)),
        Just(json!(-1)),
        Just(json!([])),
        Just(json!({})),
        Just(json!(["block", "block", "block"])),
        Just(json!("derived")),
        Just(json!("primitive")),
        Just(json!("given")),
        "[a-zA-Z_./-]{0,12}".prop_map(Value::String),
    ]
}

/// `json` with the field `field` of predicate `i` (or a top-level field) replaced.
fn poke(mut json: Value, i: usize, field: &str, v: Value) -> Value {
    // An earlier edit may have made `predicates`, or one entry of it, something else.
    match json["predicates"].as_array_mut().and_then(|p| p.get_mut(i)).and_then(Value::as_object_mut) {
        Some(entry) => {
            entry.insert(field.to_string(), v);
        }
        None => json[field] = v,
    }
    json
}

fn mutate(text: &str, edits: &[(usize, u8, bool)]) -> Vec<u8> {
    let mut bytes = text.as_bytes().to_vec();
    for &(at, b, insert) in edits {
        let at = at % (bytes.len() + 1);
        if insert || at == bytes.len() {
            bytes.insert(at, b);
        } else {
            bytes[at] = b;
        }
    }
    bytes
}

#[test]
fn the_seed_folder_is_accepted() {
    let dir = folder(DOMAIN, &model_json().to_string(), PROGRAM.as_bytes());
    vispred_learn::model::load_model(&dir).unwrap();
    read_and_rewrite(&dir);
}

proptest! {
    // A fixed seed keeps CI reproducible; a failure prints the case to keep as a corpus test.
    #![proptest_config(ProptestConfig {
        cases: 256,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x6d0d_e1d1),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn hostile_model_json_fields_never_panic_or_escape(
        edits in prop::collection::vec((0usize..4, prop::sample::select(vec!["name", "program", "params", "kind", "env", "predicates", "rule"]), hostile_value()), 1..4)
    ) {
        let mut json = model_json();
        for (i, field, v) in edits {
            json = poke(json, i, field, v);
        }
        let dir = folder(DOMAIN, &json.to_string(), PROGRAM.as_bytes());
        read_and_rewrite(&dir);
    }

    #[test]
    fn mutated_files_never_panic(
        which in 0usize..3,
        edits in prop::collection::vec((any::<usize>(), any::<u8>(), any::<bool>()), 1..16)
    ) {
        let json = serde_json::to_string_pretty(&model_json()).unwrap();
        let dir = match which {
            0 => folder(&String::from_utf8_lossy(&mutate(DOMAIN, &edits)), &json, PROGRAM.as_bytes()),
            1 => folder(DOMAIN, &String::from_utf8_lossy(&mutate(&json, &edits)), PROGRAM.as_bytes()),
            _ => folder(DOMAIN, &json, &mutate(PROGRAM, &edits)),
        };
        read_and_rewrite(&dir);
    }
}
