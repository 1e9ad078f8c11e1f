//! What `learn` prints at the end: the iteration table with its header and units, the learned
//! predicates with what each means, the HLAs and why the loop stopped; an oracle run says it
//! learned nothing instead of calling the hand-written model learned.

mod common;

use common::{temp_dir, text, vispred_fresh};

#[test]
fn learn_ends_with_its_predicates_hlas_and_stop_reason() {
    let out = temp_dir("learn-summary");
    let run = out.join("run");
    let o = vispred_fresh(&["learn", "--env", "cover", "--num-tasks", "2", "--out", run.to_str().unwrap()]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(0), "{t}");
    assert!(t.contains("iter  solve %") && t.contains("iter s  total s"), "a header with units: {t}");
    let tail = &t[t.find("predicates (").expect("the predicates are listed")..];
    assert!(tail.contains("Covers(block, target)  given by the environment"), "{tail}");
    assert!(tail.contains("[grammar:"), "invented predicates say where they came from: {tail}");
    assert!(tail.contains("HLAs (") && tail.contains("skill Pick"), "{tail}");
    assert!(tail.contains("stopped (no_failed_plans): "), "{tail}");
    assert!(tail.trim_end().ends_with("results.json"), "where the results are comes last: {tail}");
}

#[test]
fn an_oracle_run_is_not_called_a_learned_model() {
    let out = temp_dir("learn-oracle-summary");
    let run = out.join("run");
    let o = vispred_fresh(&[
        "learn",
        "--env",
        "cover",
        "--approach",
        "oracle",
        "--num-tasks",
        "2",
        "--out",
        run.to_str().unwrap(),
    ]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(0), "{t}");
    assert!(t.contains("oracle model (perception programs)"), "{t}");
    assert!(!t.contains("learned model"), "{t}");
    assert!(t.contains("nothing learned: the oracle is the hand-written model"), "{t}");
}
