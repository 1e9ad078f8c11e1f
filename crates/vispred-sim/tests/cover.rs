//! Cover and Cover Heavy: every skill rule and quirk of docs/environments.md §2–3, and the task generator.

mod common;

use common::{env, env_with, fails, get, holds, ok, set, tasks};
use vispred_core::{Episode, GroundSkill, SkillOutcome, Split, State};
use vispred_sim::SimEnvironment;

/// A test-split state with blocks at `blocks` and targets at `targets` (normalized poses).
fn state(e: &dyn SimEnvironment, blocks: &[f64], targets: &[f64]) -> State {
    let mut s = tasks(e, Split::Test, 1, 1).remove(0).init;
    for (i, &u) in blocks.iter().enumerate() {
        set(&mut s, &format!("block{i}"), "pose_y_norm", u);
    }
    for (i, &u) in targets.iter().enumerate() {
        set(&mut s, &format!("target{i}"), "pose_y_norm", u);
    }
    s
}

fn cover() -> Box<dyn SimEnvironment> {
    env("cover")
}

#[test]
fn pick_grasps_a_block_and_leaves_its_pose() {
    let e = cover();
    let s = state(e.as_ref(), &[0.1, 0.5, 0.9], &[0.3, 0.7, 0.2]);
    let n = ok(e.as_ref(), &s, "Pick", &["block1"]);
    assert_eq!(get(&n, "block1", "grasp"), 0.0);
    assert_eq!(get(&n, "block1", "pose_y_norm"), 0.5, "the abstract model keeps the grasped block's pose");
    assert_eq!(get(&n, "robby", "pose_y_norm"), 0.5);
    assert_eq!(get(&n, "robby", "fingers"), 0.0);
    assert!(holds(e.as_ref(), &n, "Holding", &["block1"]));
    assert!(!holds(e.as_ref(), &n, "HandEmpty", &[]));
}

#[test]
fn pick_fails_while_another_block_is_held() {
    let e = cover();
    let s = state(e.as_ref(), &[0.1, 0.5, 0.9], &[0.3, 0.7, 0.2]);
    let held = ok(e.as_ref(), &s, "Pick", &["block0"]);
    let why = fails(e.as_ref(), &held, "Pick", &["block1"]);
    assert!(why.contains("already held"), "{why}");
}

#[test]
fn pick_of_the_held_block_places_it_where_it_is() {
    let e = cover();
    // Picked off the table: its own position is no target, so the move changes nothing.
    let s = state(e.as_ref(), &[0.1, 0.5, 0.9], &[0.3, 0.7, 0.2]);
    let held = ok(e.as_ref(), &s, "Pick", &["block0"]);
    let why = fails(e.as_ref(), &held, "Pick", &["block0"]);
    assert!(why.contains("target"), "{why}");
    // Picked off a target: picking it again puts it back down there, and that succeeds.
    let on_target = ok(e.as_ref(), &held, "Place", &["block0", "target0"]);
    let again = ok(e.as_ref(), &on_target, "Pick", &["block0"]);
    let back = ok(e.as_ref(), &again, "Pick", &["block0"]);
    assert!(holds(e.as_ref(), &back, "Covers", &["block0", "target0"]));
    assert_eq!(get(&back, "robby", "fingers"), 1.0);
}

#[test]
fn place_is_not_initiable_with_an_empty_hand() {
    let e = cover();
    let s = state(e.as_ref(), &[0.1, 0.5, 0.9], &[0.3, 0.7, 0.2]);
    let why = fails(e.as_ref(), &s, "Place", &["block0", "target0"]);
    assert!(why.contains("not initiable"), "{why}");
}

#[test]
fn place_puts_down_the_held_block_whatever_block_it_names() {
    let e = cover();
    let s = state(e.as_ref(), &[0.1, 0.5, 0.9], &[0.3, 0.7, 0.2]);
    let held = ok(e.as_ref(), &s, "Pick", &["block0"]);
    let n = ok(e.as_ref(), &held, "Place", &["block1", "target1"]);
    assert!(holds(e.as_ref(), &n, "Covers", &["block0", "target1"]));
    assert!(!holds(e.as_ref(), &n, "Covers", &["block1", "target1"]));
    assert_eq!(get(&n, "block0", "pose_y_norm"), 0.7);
    assert_eq!(get(&n, "block0", "grasp"), -1.0);
    assert_eq!(get(&n, "robby", "pose_y_norm"), 0.7);
    assert_eq!(get(&n, "robby", "fingers"), 1.0);
    assert!(e.goal_holds(
        &n,
        &[vispred_core::GroundAtom::new(
            e.goal_predicates().get("Covers").unwrap(),
            &[n.objects.get("block0").unwrap(), n.objects.get("target1").unwrap()]
        )]
    ));
}

#[test]
fn place_fails_on_a_covered_target() {
    let e = cover();
    let s = state(e.as_ref(), &[0.1, 0.5, 0.9], &[0.3, 0.7, 0.2]);
    let s = ok(e.as_ref(), &s, "Pick", &["block0"]);
    let s = ok(e.as_ref(), &s, "Place", &["block0", "target0"]);
    let s = ok(e.as_ref(), &s, "Pick", &["block1"]);
    let why = fails(e.as_ref(), &s, "Place", &["block1", "target0"]);
    assert!(why.contains("already covered"), "{why}");
}

#[test]
fn place_fails_next_to_another_block() {
    let e = cover();
    // target1 at 0.75 is within (0.06 + 0.06) / 2 of block2 at 0.8 but not covered by it.
    let s = state(e.as_ref(), &[0.1, 0.5, 0.8], &[0.3, 0.75, 0.2]);
    let s = ok(e.as_ref(), &s, "Pick", &["block0"]);
    let why = fails(e.as_ref(), &s, "Place", &["block0", "target1"]);
    assert!(why.contains("collide"), "{why}");
}

#[test]
fn covers_needs_the_target_inside_the_block_and_the_block_down() {
    let e = cover();
    // Block width 0.06 and target width 0.02: covered iff the centres differ by at most 0.02.
    let s = state(e.as_ref(), &[0.319, 0.5, 0.9], &[0.3, 0.479, 0.2]);
    assert!(holds(e.as_ref(), &s, "Covers", &["block0", "target0"]));
    assert!(!holds(e.as_ref(), &s, "Covers", &["block1", "target1"]));
    let held = ok(e.as_ref(), &s, "Pick", &["block0"]);
    assert!(!holds(e.as_ref(), &held, "Covers", &["block0", "target0"]), "a held block covers nothing");
}

#[test]
fn a_failed_skill_leaves_the_episode_where_it_was() {
    let e = cover();
    let s = state(e.as_ref(), &[0.1, 0.5, 0.9], &[0.3, 0.7, 0.2]);
    let mut ep = Episode::new(e.as_ref(), &s, false).unwrap();
    let place = GroundSkill::new("Place", &[s.objects.get("block0").unwrap(), s.objects.get("target0").unwrap()]);
    assert!(matches!(ep.step(&place).unwrap(), SkillOutcome::Failure { .. }));
    assert!(ep.state().same_features(&s));
    assert_eq!(ep.calls(), 1);
}

#[test]
fn heavy_blocks_cannot_be_picked_light_ones_can() {
    let e = env("cover-heavy");
    let mut s = state(e.as_ref(), &[0.1, 0.5, 0.9], &[0.3, 0.7, 0.2]);
    set(&mut s, "block0", "is_heavy", 1.0);
    set(&mut s, "block1", "is_heavy", 0.0);
    let why = fails(e.as_ref(), &s, "Pick", &["block0"]);
    assert!(why.contains("not initiable"), "{why}");
    assert!(!holds(e.as_ref(), &s, "IsLight", &["block0"]));
    assert!(holds(e.as_ref(), &s, "IsLight", &["block1"]));
    ok(e.as_ref(), &s, "Pick", &["block1"]);
    // Plain Cover has no heaviness: every block is light.
    let c = cover();
    assert!(holds(c.as_ref(), &state(c.as_ref(), &[0.1, 0.5, 0.9], &[0.3, 0.7, 0.2]), "IsLight", &["block0"]));
}

#[test]
fn goals_cycle_through_the_first_two_pairs() {
    for split in [Split::Train, Split::Test] {
        let e = cover();
        let ts = tasks(e.as_ref(), split, 9, 3);
        for (i, t) in ts.iter().enumerate() {
            let names: Vec<String> =
                t.goal.iter().map(|a| a.display(e.goal_predicates(), &t.init.objects).to_string()).collect();
            let want: &[&str] = match i % 3 {
                0 => &["(Covers block0 target0)"],
                1 => &["(Covers block1 target1)"],
                _ => &["(Covers block0 target0)", "(Covers block1 target1)"],
            };
            assert_eq!(names, want, "task {i}");
        }
    }
}

#[test]
fn initial_states_follow_the_spacing_rules() {
    let e = cover();
    for (split, n) in [(Split::Train, 2), (Split::Test, 3)] {
        for t in tasks(e.as_ref(), split, 40, 7) {
            let s = &t.init;
            let pose = |o: &str| get(s, o, "pose_y_norm");
            let blocks: Vec<String> = (0..n).map(|i| format!("block{i}")).collect();
            let targets: Vec<String> = (0..n).map(|i| format!("target{i}")).collect();
            assert_eq!(s.objects.len(), 2 + 2 * n);
            for (i, b) in blocks.iter().enumerate() {
                assert_eq!(get(s, b, "width"), 0.06);
                assert_eq!(get(s, b, "grasp"), -1.0, "nothing starts held");
                for o in &blocks[..i] {
                    assert!((pose(b) - pose(o)).abs() > 0.06);
                }
            }
            for (i, t) in targets.iter().enumerate() {
                assert_eq!(get(s, t, "width"), 0.02);
                for b in &blocks {
                    assert!((pose(t) - pose(b)).abs() > 1.5 * 0.08, "targets start away from blocks");
                }
                for o in &targets[..i] {
                    assert!((pose(t) - pose(o)).abs() > 1.5 * 0.04);
                }
            }
            assert_eq!(
                [get(s, "robby", "pose_y_norm"), get(s, "robby", "pose_x"), get(s, "robby", "pose_z")],
                [0.5, 1.35, 0.65]
            );
            assert_eq!(get(s, "robby", "fingers"), 1.0);
        }
    }
}

#[test]
fn ids_follow_the_reference_bodies() {
    let e = cover();
    let ids = |split| {
        let t = tasks(e.as_ref(), split, 1, 1).remove(0);
        t.init.objects.iter().map(|(_, o)| o.name.clone()).collect::<Vec<_>>()
    };
    assert_eq!(ids(Split::Train), ["robby", "table", "block0", "block1", "target0", "target1"]);
    assert_eq!(ids(Split::Test), ["robby", "table", "block0", "block1", "block2", "target0", "target1", "target2"]);
    let t = tasks(e.as_ref(), Split::Test, 1, 1).remove(0);
    let bodies: Vec<u32> = t.init.objects.iter().map(|(_, o)| o.id).collect();
    assert_eq!(bodies, [1, 2, 3, 4, 5, 6, 7, 8], "the reference's body ids stay as `id`");
}

#[test]
fn initial_holding_probability_is_a_setting() {
    let e = env_with("cover", &["env.initial_holding_prob=1"]);
    for t in tasks(e.as_ref(), Split::Train, 10, 2) {
        let held: Vec<_> = (0..2).filter(|i| get(&t.init, &format!("block{i}"), "grasp") != -1.0).collect();
        assert_eq!(held.len(), 1);
        assert_eq!(get(&t.init, "robby", "fingers"), 0.0);
        let b = format!("block{}", held[0]);
        assert_eq!(get(&t.init, "robby", "pose_y_norm"), get(&t.init, &b, "pose_y_norm"));
    }
}

#[test]
fn heavy_probability_is_one_half() {
    let e = env("cover-heavy");
    let ts = tasks(e.as_ref(), Split::Test, 400, 11);
    let (mut heavy, mut total) = (0, 0);
    for t in &ts {
        for i in 0..3 {
            total += 1;
            heavy += (get(&t.init, &format!("block{i}"), "is_heavy") == 1.0) as usize;
        }
    }
    let frac = heavy as f64 / total as f64;
    assert!((frac - 0.5).abs() < 0.04, "heavy fraction {frac}");
}

#[test]
fn learner_sees_only_advertised_features() {
    for (name, hidden) in [
        ("cover", &["is_block", "is_target", "width", "grasp"][..]),
        ("cover-heavy", &["is_block", "is_target", "width", "grasp", "is_heavy"][..]),
    ] {
        let e = env(name);
        let types = e.types();
        let visible = |ty: &str| -> Vec<String> {
            let t = types.ty(types.get(ty).unwrap());
            t.features.iter().filter(|f| f.visible).map(|f| f.name.clone()).collect()
        };
        let bbox = ["bbox_left", "bbox_right", "bbox_upper", "bbox_lower"];
        assert_eq!(visible("block"), [&["pose_y_norm"][..], &bbox].concat());
        assert_eq!(visible("target"), [&["pose_y_norm"][..], &bbox].concat());
        assert_eq!(visible("robot"), [&["pose_y_norm", "pose_x", "pose_z", "fingers"][..], &bbox].concat());
        assert_eq!(visible("table"), bbox);
        let s = tasks(e.as_ref(), Split::Test, 1, 1).remove(0).init;
        let b = s.objects.get("block0").unwrap();
        for f in hidden {
            assert!(s.get(b, f).is_ok());
            assert!(s.get_visible(b, f).is_err(), "{name}: {f} must be hidden");
        }
    }
}
