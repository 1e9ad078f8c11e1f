//! End-to-end check of the dynamics: the oracle models solve the test tasks by planning on the
//! ground-truth abstraction and executing the plans' skills in the environment (the goal is
//! checked on the true state), for seeds 1–5 and for twice the paper's test object counts.

mod common;

use common::{env, env_with, solve_rate, tasks};
use vispred_core::Split;

/// The planning budget n_abstract of the paper: 8 plans, Coffee 100.
fn budget(name: &str) -> usize {
    if name == "coffee" { 100 } else { 8 }
}

fn check(name: &str, settings: &[&str], unreachable_counts: bool) {
    let e = env_with(name, settings);
    for seed in 1..=5 {
        let ts = tasks(e.as_ref(), Split::Test, 50, seed);
        let r = solve_rate(e.as_ref(), &ts, budget(name), unreachable_counts);
        println!(
            "{name} {settings:?} seed {seed}: solved {:.0}% of {} (first plan {:.0}%, proved unreachable {:.0}%)",
            r.solved * 100.0,
            ts.len(),
            r.first_plan * 100.0,
            r.proved_unreachable * 100.0
        );
        assert!(r.solved >= 0.99, "{name} {settings:?} seed {seed}: only {:.0}% solved", r.solved * 100.0);
    }
}

#[test]
fn cover_oracle_solves_test_tasks() {
    check("cover", &[], false);
    check("cover", &["env.test_objects=[6]"], false);
}

#[test]
fn cover_heavy_oracle_solves_or_proves_impossible() {
    check("cover-heavy", &[], true);
    check("cover-heavy", &["env.test_objects=[6]"], true);
}

#[test]
fn blocks_oracle_solves_test_tasks() {
    check("blocks", &[], false);
    check("blocks", &["env.test_objects=[10,12]"], false);
}

#[test]
fn coffee_oracle_solves_test_tasks() {
    check("coffee", &[], false);
    check("coffee", &["env.test_objects=[4,6]"], false);
}

#[test]
fn balance_oracle_solves_test_tasks() {
    check("balance", &[], false);
    check("balance", &["env.test_objects=[8,12]"], false);
}

#[test]
fn cover_heavy_proves_exactly_the_tasks_naming_a_heavy_block_impossible() {
    let e = env("cover-heavy");
    let domain = common::oracle(e.as_ref());
    let mut impossible = 0;
    for t in tasks(e.as_ref(), Split::Test, 50, 1) {
        let heavy_goal = t.goal.iter().any(|a| t.init.get(a.args.get(0), "is_heavy").unwrap() == 1.0);
        let verdict = common::solve(e.as_ref(), &domain, &t, 8);
        if heavy_goal {
            impossible += 1;
            assert_eq!(verdict, common::Verdict::ProvedUnreachable);
        } else {
            assert!(matches!(verdict, common::Verdict::Solved { .. }), "{verdict:?}");
        }
    }
    // With heavy probability 0.5 and the goal cycle, about 58% of tasks name a heavy block.
    assert!((15..=45).contains(&impossible), "{impossible} of 50 impossible");
}
