//! Blocks: every skill rule and quirk of docs/environments.md §4, and the task generator.

mod common;

use common::{env, env_with, fails, get, holds, ok, set, tasks};
use vispred_core::{Split, State};
use vispred_sim::SimEnvironment;

const Z0: f64 = 0.2225;

/// A test state with `piles` (lists of block indices, bottom first) at the given y, all at x 1.35.
fn state(e: &dyn SimEnvironment, n: usize, piles: &[(&[usize], f64)]) -> State {
    let t = tasks(e, Split::Test, 30, 1).into_iter().find(|t| t.init.objects.len() == n + 2).unwrap();
    let mut s = t.init;
    for (pile, y) in piles {
        for (j, &b) in pile.iter().enumerate() {
            let b = format!("block{b}");
            set(&mut s, &b, "pose_x", 1.35);
            set(&mut s, &b, "pose_y", *y);
            set(&mut s, &b, "pose_z", Z0 + 0.045 * j as f64);
            set(&mut s, &b, "held", 0.0);
        }
    }
    s
}

fn blocks() -> Box<dyn SimEnvironment> {
    env("blocks")
}

#[test]
fn pick_lifts_a_clear_block_and_closes_the_hand() {
    let e = blocks();
    let s = state(e.as_ref(), 5, &[(&[0, 1], 0.45), (&[2], 0.6), (&[3, 4], 0.9)]);
    let n = ok(e.as_ref(), &s, "Pick", &["robby", "block1"]);
    assert_eq!((get(&n, "block1", "pose_y"), get(&n, "block1", "pose_z")), (0.45, 0.7));
    assert_eq!(get(&n, "block1", "held"), 1.0);
    assert_eq!(get(&n, "robby", "fingers"), 0.0);
    assert!(holds(e.as_ref(), &n, "Holding", &["block1"]));
    assert!(!holds(e.as_ref(), &n, "On", &["block1", "block0"]));
    // The hand ends at the block it holds (as the reference's PyBullet execution leaves it).
    assert_eq!((get(&n, "robby", "pose_y"), get(&n, "robby", "pose_z")), (0.45, 0.7));
    // The same skill serves PickFromTable.
    ok(e.as_ref(), &s, "Pick", &["robby", "block2"]);
}

#[test]
fn pick_fails_with_a_closed_gripper() {
    let e = blocks();
    let s = state(e.as_ref(), 5, &[(&[0, 1], 0.45), (&[2], 0.6), (&[3, 4], 0.9)]);
    let held = ok(e.as_ref(), &s, "Pick", &["robby", "block2"]);
    let why = fails(e.as_ref(), &held, "Pick", &["robby", "block1"]);
    assert!(why.contains("closed"), "{why}");
}

#[test]
fn pick_fails_under_another_block() {
    let e = blocks();
    let s = state(e.as_ref(), 5, &[(&[0, 1], 0.45), (&[2], 0.6), (&[3, 4], 0.9)]);
    let why = fails(e.as_ref(), &s, "Pick", &["robby", "block0"]);
    assert!(why.contains("on top"), "{why}");
}

#[test]
fn stack_snaps_the_held_block_onto_a_clear_block() {
    let e = blocks();
    let s = state(e.as_ref(), 5, &[(&[0, 1], 0.45), (&[2], 0.6), (&[3, 4], 0.9)]);
    let held = ok(e.as_ref(), &s, "Pick", &["robby", "block2"]);
    let n = ok(e.as_ref(), &held, "Stack", &["robby", "block4"]);
    assert_eq!((get(&n, "block2", "pose_x"), get(&n, "block2", "pose_y")), (1.35, 0.9));
    assert!((get(&n, "block2", "pose_z") - (Z0 + 0.09)).abs() < 1e-12);
    assert_eq!((get(&n, "block2", "held"), get(&n, "robby", "fingers")), (0.0, 1.0));
    assert!(holds(e.as_ref(), &n, "On", &["block2", "block4"]));
    assert!(!holds(e.as_ref(), &n, "Clear", &["block4"]));
}

#[test]
fn stack_fails_without_a_held_block() {
    let e = blocks();
    let s = state(e.as_ref(), 5, &[(&[0, 1], 0.45), (&[2], 0.6), (&[3, 4], 0.9)]);
    let why = fails(e.as_ref(), &s, "Stack", &["robby", "block2"]);
    assert!(why.contains("open"), "{why}");
}

#[test]
fn stack_fails_onto_a_covered_block() {
    let e = blocks();
    let s = state(e.as_ref(), 5, &[(&[0, 1], 0.45), (&[2], 0.6), (&[3, 4], 0.9)]);
    let held = ok(e.as_ref(), &s, "Pick", &["robby", "block2"]);
    let why = fails(e.as_ref(), &held, "Stack", &["robby", "block3"]);
    assert!(why.contains("not clear"), "{why}");
}

#[test]
fn stack_fails_onto_the_held_block_itself() {
    let e = blocks();
    let s = state(e.as_ref(), 5, &[(&[0, 1], 0.45), (&[2], 0.6), (&[3, 4], 0.9)]);
    let held = ok(e.as_ref(), &s, "Pick", &["robby", "block2"]);
    let why = fails(e.as_ref(), &held, "Stack", &["robby", "block2"]);
    assert!(why.contains("itself"), "{why}");
}

#[test]
fn put_on_table_lands_on_a_clear_spot_in_the_workspace() {
    let e = blocks();
    let s = state(e.as_ref(), 5, &[(&[0, 1], 0.45), (&[2], 0.6), (&[3, 4], 0.9)]);
    let held = ok(e.as_ref(), &s, "Pick", &["robby", "block4"]);
    let n = ok(e.as_ref(), &held, "PutOnTable", &["robby"]);
    let (x, y) = (get(&n, "block4", "pose_x"), get(&n, "block4", "pose_y"));
    assert!((1.325..=1.375).contains(&x) && (0.4..=1.1).contains(&y));
    assert_eq!(get(&n, "block4", "pose_z"), Z0);
    for other in [0.45, 0.6, 0.9] {
        assert!((y - other).abs() > 0.09, "{y} is too close to {other}");
    }
    assert!(holds(e.as_ref(), &n, "OnTable", &["block4"]));
    assert!(holds(e.as_ref(), &n, "GripperOpen", &["robby"]));
    // Deterministic: the sampler's seed is a function of the state.
    assert!(ok(e.as_ref(), &held, "PutOnTable", &["robby"]).same_features(&n));
}

#[test]
fn put_on_table_fails_without_a_held_block() {
    let e = blocks();
    let s = state(e.as_ref(), 5, &[(&[0, 1], 0.45), (&[2], 0.6), (&[3, 4], 0.9)]);
    let why = fails(e.as_ref(), &s, "PutOnTable", &["robby"]);
    assert!(why.contains("open"), "{why}");
}

#[test]
fn put_on_table_fails_on_a_full_table() {
    let e = blocks();
    // Piles 0.18 apart leave no y in the workspace more than 0.09 from all of them.
    let s = state(e.as_ref(), 6, &[(&[0, 1], 0.4), (&[2], 0.58), (&[3], 0.76), (&[4], 0.94), (&[5], 1.12)]);
    let held = ok(e.as_ref(), &s, "Pick", &["robby", "block1"]);
    let why = fails(e.as_ref(), &held, "PutOnTable", &["robby"]);
    assert!(why.contains("too close"), "{why}");
}

#[test]
fn put_on_table_counts_the_held_blocks_own_spot() {
    let e = blocks();
    // The only free spots are around y = 0.58, where block1 was picked from.
    let s = state(e.as_ref(), 5, &[(&[0], 0.4), (&[1], 0.58), (&[2], 0.76), (&[3], 0.94), (&[4], 1.12)]);
    let held = ok(e.as_ref(), &s, "Pick", &["robby", "block1"]);
    let why = fails(e.as_ref(), &held, "PutOnTable", &["robby"]);
    assert!(why.contains("too close"), "{why}");
    // With the spot free of its recorded pose the same put succeeds.
    let mut moved = held.clone();
    set(&mut moved, "block1", "pose_y", 2.0);
    let n = ok(e.as_ref(), &moved, "PutOnTable", &["robby"]);
    assert!((get(&n, "block1", "pose_y") - 0.58).abs() < 0.09);
}

#[test]
fn predicates_use_the_reference_tolerances() {
    let e = blocks();
    let mut s = state(e.as_ref(), 5, &[(&[0, 1], 0.45), (&[2], 0.6), (&[3, 4], 0.9)]);
    set(&mut s, "block1", "pose_y", 0.459);
    assert!(holds(e.as_ref(), &s, "On", &["block1", "block0"]), "within on_tol 0.01");
    set(&mut s, "block1", "pose_y", 0.461);
    assert!(!holds(e.as_ref(), &s, "On", &["block1", "block0"]));
    set(&mut s, "block2", "pose_z", Z0 + 0.009);
    assert!(holds(e.as_ref(), &s, "OnTable", &["block2"]));
    set(&mut s, "block2", "pose_z", Z0 + 0.011);
    assert!(!holds(e.as_ref(), &s, "OnTable", &["block2"]));
    // Symbolic Clear: a held block is not clear.
    let s = state(e.as_ref(), 5, &[(&[0, 1], 0.45), (&[2], 0.6), (&[3, 4], 0.9)]);
    let held = ok(e.as_ref(), &s, "Pick", &["robby", "block2"]);
    assert!(!holds(e.as_ref(), &held, "Clear", &["block2"]));
    assert!(holds(e.as_ref(), &held, "Clear", &["block1"]));
}

#[test]
fn task_counts_piles_and_goals() {
    let e = blocks();
    for (split, counts) in [(Split::Train, [3usize, 4]), (Split::Test, [5, 6])] {
        let ts = tasks(e.as_ref(), split, 200, 5);
        let mut per_count = [0usize; 2];
        let (mut new_piles, mut later_blocks) = (0usize, 0usize);
        for t in &ts {
            let s = &t.init;
            let n = s.objects.len() - 2;
            per_count[counts.iter().position(|&c| c == n).expect("count from the split")] += 1;
            let blocks: Vec<String> = (0..n).map(|i| format!("block{i}")).collect();
            for (i, b) in blocks.iter().enumerate() {
                assert_eq!(get(s, b, "held"), 0.0);
                let z = get(s, b, "pose_z");
                let level = ((z - Z0) / 0.045).round();
                assert!((z - (0.2 + 0.045 * (0.5 + level))).abs() < 1e-9);
                if i > 0 {
                    later_blocks += 1;
                    // A block starts a new pile exactly when it is not on the block before it.
                    new_piles += !holds(e.as_ref(), s, "On", &[b, &blocks[i - 1]]) as usize;
                    if level > 0.0 {
                        assert!(holds(e.as_ref(), s, "On", &[b, &blocks[i - 1]]), "piles run in index order");
                    }
                }
                for c in ["color_r", "color_g", "color_b"] {
                    assert!((0.0..1.0).contains(&get(s, b, c)));
                }
            }
            let bottoms: Vec<&String> = blocks.iter().filter(|b| get(s, b, "pose_z") == Z0).collect();
            for (i, a) in bottoms.iter().enumerate() {
                for b in &bottoms[..i] {
                    assert!((get(s, a, "pose_y") - get(s, b, "pose_y")).abs() > 0.09, "piles are clear in y");
                }
            }
            // Goal: every block once, OnTable for bottoms, On for pairs; not already true.
            let names: Vec<String> =
                t.goal.iter().map(|a| a.display(e.goal_predicates(), &s.objects).to_string()).collect();
            for b in &blocks {
                let n_mentions =
                    names.iter().filter(|g| g.ends_with(&format!(" {b})")) || g.contains(&format!(" {b} "))).count();
                assert!(n_mentions >= 1, "{b} missing from {names:?}");
            }
            assert_eq!(t.goal.len(), n, "one OnTable per pile plus one On per stacked block");
            assert!(!e.goal_holds(s, &t.goal));
            assert_eq!(get(s, "robby", "fingers"), 1.0);
        }
        assert!(per_count.iter().all(|&c| c > 70), "{split:?} counts {per_count:?}");
        let p = new_piles as f64 / later_blocks as f64;
        assert!((p - 0.2).abs() < 0.04, "new-pile probability {p}");
    }
}

#[test]
fn larger_tasks_use_the_whole_table() {
    let e = env_with("blocks", &["env.test_objects=[12]"]);
    let ts = tasks(e.as_ref(), Split::Test, 30, 2);
    assert!(ts.iter().all(|t| t.init.objects.len() == 14));
    let ys: Vec<f64> = ts.iter().flat_map(|t| (0..12).map(|i| get(&t.init, &format!("block{i}"), "pose_y"))).collect();
    assert!(ys.iter().all(|y| (0.25..=1.25).contains(y)));
    assert!(ys.iter().any(|&y| !(0.4..=1.1).contains(&y)), "some pile outside the paper's workspace");
}

#[test]
fn ids_and_visible_features() {
    let e = blocks();
    let t = tasks(e.as_ref(), Split::Test, 1, 1).remove(0);
    let names: Vec<String> = t.init.objects.iter().map(|(_, o)| o.name.clone()).collect();
    assert_eq!(names[..3], ["robby", "table", "block0"], "labels and questions use the PDDL names");
    let types = e.types();
    let visible = |ty: &str| -> Vec<String> {
        types.ty(types.get(ty).unwrap()).features.iter().filter(|f| f.visible).map(|f| f.name.clone()).collect()
    };
    let bbox = ["bbox_left", "bbox_right", "bbox_upper", "bbox_lower"];
    assert_eq!(visible("block"), [&["pose_x", "pose_y", "pose_z"][..], &bbox].concat());
    assert_eq!(visible("robot"), [&["pose_x", "pose_y", "pose_z", "fingers"][..], &bbox].concat());
    assert_eq!(visible("table"), bbox);
    let b = t.init.objects.get("block0").unwrap();
    for f in ["held", "color_r", "color_g", "color_b"] {
        assert!(t.init.get_visible(b, f).is_err(), "{f} must be hidden");
    }
}
