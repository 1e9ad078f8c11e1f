//! Balance: every skill rule and quirk of docs/environments.md §6, and the task generator.

mod common;

use common::{env, fails, get, holds, ok, set, tasks};
use vispred_core::{Split, State};
use vispred_sim::SimEnvironment;

const Z0: f64 = 0.2225;

fn balance() -> Box<dyn SimEnvironment> {
    env("balance")
}

/// A test state with `n` blocks in `piles` (block indices bottom first, at y).
fn state(e: &dyn SimEnvironment, n: usize, piles: &[(&[usize], f64)]) -> State {
    let mut all = tasks(e, Split::Train, 40, 1);
    all.extend(tasks(e, Split::Test, 40, 1));
    let t = all.into_iter().find(|t| t.init.objects.len() == n + 4).unwrap();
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

#[test]
fn pick_and_stack_follow_blocks() {
    let e = balance();
    let s = state(e.as_ref(), 4, &[(&[0, 1, 2], 0.5), (&[3], 1.0)]);
    assert!(fails(e.as_ref(), &s, "Pick", &["robby", "block1"]).contains("on top"));
    let held = ok(e.as_ref(), &s, "Pick", &["robby", "block2"]);
    assert_eq!(get(&held, "block2", "pose_z"), 0.7);
    assert!(fails(e.as_ref(), &held, "Pick", &["robby", "block3"]).contains("closed"));
    assert!(fails(e.as_ref(), &held, "Stack", &["robby", "block2"]).contains("itself"));
    assert!(fails(e.as_ref(), &held, "Stack", &["robby", "block0"]).contains("not clear"));
    let n = ok(e.as_ref(), &held, "Stack", &["robby", "block3"]);
    assert!(holds(e.as_ref(), &n, "DirectlyOn", &["block2", "block3"]));
    assert!(fails(e.as_ref(), &n, "Stack", &["robby", "block2"]).contains("open"));
}

#[test]
fn put_on_plate_drops_at_the_fixed_spot_of_each_plate() {
    let e = balance();
    for (plate, y) in [("plate1", 0.442), ("plate3", 0.988)] {
        // The pile stands on the other plate, so the spot is clear.
        let other = if plate == "plate1" { 1.0 } else { 0.5 };
        let s = state(e.as_ref(), 2, &[(&[0, 1], other)]);
        let held = ok(e.as_ref(), &s, "Pick", &["robby", "block1"]);
        let n = ok(e.as_ref(), &held, "PutOnPlate", &["robby", plate]);
        assert!((get(&n, "block1", "pose_x") - 1.3295).abs() < 1e-12);
        assert!((get(&n, "block1", "pose_y") - y).abs() < 1e-12);
        assert_eq!(get(&n, "block1", "pose_z"), Z0);
        assert!(holds(e.as_ref(), &n, "DirectlyOnPlate", &["block1", plate]));
        assert!(holds(e.as_ref(), &n, "GripperOpen", &["robby"]));
    }
}

#[test]
fn put_on_plate_fails_near_another_block_and_without_a_held_block() {
    let e = balance();
    let s = state(e.as_ref(), 2, &[(&[0], 0.5), (&[1], 1.0)]);
    assert!(fails(e.as_ref(), &s, "PutOnPlate", &["robby", "plate1"]).contains("open"));
    let held = ok(e.as_ref(), &s, "Pick", &["robby", "block1"]);
    // block0 at 0.5 is within 0.09 of plate1's spot 0.442.
    assert!(fails(e.as_ref(), &held, "PutOnPlate", &["robby", "plate1"]).contains("too close"));
}

#[test]
fn put_on_plate_ignores_the_held_block_and_the_plate_itself() {
    let e = balance();
    // The held block came from plate1's drop spot: unlike Blocks, its own spot does not count.
    let s = state(e.as_ref(), 2, &[(&[0], 0.442), (&[1], 1.0)]);
    let held = ok(e.as_ref(), &s, "Pick", &["robby", "block0"]);
    ok(e.as_ref(), &held, "PutOnPlate", &["robby", "plate1"]);
    // plate1 is not clear (a pile stands at y 0.55), yet the drop spot is far enough from it.
    let s = state(e.as_ref(), 2, &[(&[0], 0.55), (&[1], 1.0)]);
    assert!(!holds(e.as_ref(), &s, "ClearPlate", &["plate1"]));
    let held = ok(e.as_ref(), &s, "Pick", &["robby", "block1"]);
    let n = ok(e.as_ref(), &held, "PutOnPlate", &["robby", "plate1"]);
    assert!(holds(e.as_ref(), &n, "DirectlyOnPlate", &["block1", "plate1"]));
}

#[test]
fn turn_machine_on_needs_an_open_gripper_and_balanced_plates() {
    let e = balance();
    let unbalanced = state(e.as_ref(), 4, &[(&[0, 1, 2], 0.5), (&[3], 1.0)]);
    let why = fails(e.as_ref(), &unbalanced, "TurnMachineOn", &["robby", "plate1", "plate3"]);
    assert!(why.contains("not balanced"), "{why}");
    let balanced = state(e.as_ref(), 4, &[(&[0, 1], 0.5), (&[2, 3], 1.0)]);
    let why = fails(e.as_ref(), &balanced, "TurnMachineOn", &["robby", "plate1", "plate1"]);
    assert!(why.contains("not balanced"), "a plate is never balanced with itself: {why}");
    let held = ok(e.as_ref(), &balanced, "Pick", &["robby", "block3"]);
    assert!(fails(e.as_ref(), &held, "TurnMachineOn", &["robby", "plate1", "plate3"]).contains("closed"));
    let on = ok(e.as_ref(), &balanced, "TurnMachineOn", &["robby", "plate3", "plate1"]);
    assert!(holds(e.as_ref(), &on, "MachineOn", &["mac"]));
    assert_eq!(
        [get(&on, "robby", "pose_x"), get(&on, "robby", "pose_y"), get(&on, "robby", "pose_z")],
        [1.35, 0.75, 0.2]
    );
    assert!(fails(e.as_ref(), &on, "TurnMachineOn", &["robby", "plate1", "plate3"]).contains("already on"));
}

#[test]
fn balance_counts_blocks_not_heights() {
    let e = balance();
    // A tower of two on plate1, two single blocks on plate3: equal counts, unequal heights.
    let s = state(e.as_ref(), 4, &[(&[0, 1], 0.45), (&[2], 0.96), (&[3], 1.08)]);
    assert!(holds(e.as_ref(), &s, "Balanced", &["plate1", "plate3"]));
    assert!(holds(e.as_ref(), &s, "OnPlate", &["block1", "plate1"]));
    ok(e.as_ref(), &s, "TurnMachineOn", &["robby", "plate1", "plate3"]);
    // Held blocks count for neither side.
    let held = ok(e.as_ref(), &s, "Pick", &["robby", "block1"]);
    assert!(!holds(e.as_ref(), &held, "Balanced", &["plate1", "plate3"]));
    assert!(!holds(e.as_ref(), &held, "OnPlate", &["block1", "plate1"]));
}

#[test]
fn plates_are_the_two_halves_of_y() {
    let e = balance();
    // At y 0.7 a block is off plate1's slab (which ends at 0.65) but still counts as on plate1.
    let s = state(e.as_ref(), 2, &[(&[0], 0.7), (&[1], 0.8)]);
    assert!(holds(e.as_ref(), &s, "DirectlyOnPlate", &["block0", "plate1"]));
    assert!(holds(e.as_ref(), &s, "DirectlyOnPlate", &["block1", "plate3"]));
    assert!(!holds(e.as_ref(), &s, "ClearPlate", &["plate1"]));
    assert!(holds(e.as_ref(), &s, "Clear", &["block0"]));
}

#[test]
fn task_distributions() {
    let e = balance();
    for (split, counts) in [(Split::Train, [2usize, 4]), (Split::Test, [4, 6])] {
        let ts = tasks(e.as_ref(), split, 500, 9);
        let small = ts.iter().filter(|t| t.init.objects.len() == counts[0] + 4).count();
        let large = ts.iter().filter(|t| t.init.objects.len() == counts[1] + 4).count();
        assert_eq!(small + large, 500);
        let frac = small as f64 / 500.0;
        assert!((frac - 0.3).abs() < 0.05, "{split:?}: {frac} with {} blocks", counts[0]);
        for t in &ts {
            let s = &t.init;
            let n = s.objects.len() - 4;
            let bottoms: Vec<usize> = (0..n).filter(|i| get(s, &format!("block{i}"), "pose_z") == Z0).collect();
            assert!((1..=2).contains(&bottoms.len()), "at most two piles");
            for &b in &bottoms {
                let y = get(s, &format!("block{b}"), "pose_y");
                assert!((0.4..=0.55).contains(&y) || (0.95..=1.1).contains(&y), "pile at {y}");
            }
            assert_eq!(get(s, "mac", "is_on"), 0.0);
            assert_eq!(t.goal.len(), 1);
            assert_eq!(t.goal[0].display(e.goal_predicates(), &s.objects).to_string(), "(MachineOn mac)");
        }
    }
}

#[test]
fn ids_and_visible_features() {
    let e = balance();
    let t = tasks(e.as_ref(), Split::Test, 1, 1).remove(0);
    let names: Vec<String> = t.init.objects.iter().map(|(_, o)| o.name.clone()).collect();
    // One name per object: the label drawn and the name questions use is the PDDL name; the
    // reference's body ids stay as `id`.
    assert_eq!(names[..5], ["robby", "plate1", "plate3", "mac", "block0"]);
    let ids: Vec<u32> = t.init.objects.iter().map(|(_, o)| o.id).take(5).collect();
    assert_eq!(ids, [1, 4, 3, 6, 7]);
    assert_eq!(t.init.objects.name(t.init.objects.get("plate1").unwrap()), "plate1");
    let types = e.types();
    for ty in ["block", "robot", "plate", "machine"] {
        assert!(types.ty(types.get(ty).unwrap()).features.iter().all(|f| f.visible), "nothing is hidden in Balance");
    }
}
