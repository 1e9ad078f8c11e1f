//! Coffee: every skill rule and quirk of docs/environments.md §5, and the task generator.

mod common;

use std::f64::consts::PI;

use common::{env, fails, get, holds, ok, set, tasks};
use vispred_core::{Split, State};
use vispred_sim::SimEnvironment;

fn coffee() -> Box<dyn SimEnvironment> {
    env("coffee")
}

/// A test task's initial state with `cups` cups and the jug at rotation `rot`.
fn state(e: &dyn SimEnvironment, cups: usize, rot: f64) -> State {
    let t = tasks(e, Split::Test, 20, 1).into_iter().find(|t| t.init.objects.len() == 4 + cups).unwrap();
    let mut s = t.init;
    set(&mut s, "jug", "rot", rot);
    s
}

/// Jug filled in the machine and held again: ready to pour.
fn ready_to_pour(e: &dyn SimEnvironment, s: &State) -> State {
    let s = ok(e, s, "PickJug", &["robby", "jug"]);
    let s = ok(e, &s, "PlaceJugInMachine", &["robby", "jug", "coffee_machine"]);
    let s = ok(e, &s, "TurnMachineOn", &["robby", "coffee_machine"]);
    ok(e, &s, "PickJug", &["robby", "jug"])
}

#[test]
fn twist_turns_a_rotated_jug_until_pickable() {
    let e = coffee();
    let s = state(e.as_ref(), 2, 2.0 * PI / 3.0);
    assert!(!holds(e.as_ref(), &s, "JugPickable", &["jug"]));
    let n = ok(e.as_ref(), &s, "Twist", &["robby", "jug"]);
    assert!(get(&n, "jug", "rot").abs() <= 0.1);
    assert!(holds(e.as_ref(), &n, "JugPickable", &["jug"]));
    assert_eq!([get(&n, "robby", "x"), get(&n, "robby", "y"), get(&n, "robby", "z")], [0.75, 1.35, 0.65]);
    assert_eq!(get(&n, "robby", "fingers"), 0.4);
}

#[test]
fn twisting_an_upright_jug_still_succeeds() {
    let e = coffee();
    let s = state(e.as_ref(), 2, 0.05);
    let n = ok(e.as_ref(), &s, "Twist", &["robby", "jug"]);
    assert_eq!(get(&n, "jug", "rot"), 0.05);
}

#[test]
fn twist_is_not_initiable_on_a_held_jug_or_in_the_machine() {
    let e = coffee();
    let s = state(e.as_ref(), 2, 0.0);
    let held = ok(e.as_ref(), &s, "PickJug", &["robby", "jug"]);
    assert!(fails(e.as_ref(), &held, "Twist", &["robby", "jug"]).contains("not initiable"));
    let placed = ok(e.as_ref(), &held, "PlaceJugInMachine", &["robby", "jug", "coffee_machine"]);
    assert!(fails(e.as_ref(), &placed, "Twist", &["robby", "jug"]).contains("in the machine"));
}

#[test]
fn pick_jug_needs_the_handle_towards_the_robot() {
    let e = coffee();
    let s = state(e.as_ref(), 2, 2.0 * PI / 3.0);
    assert!(fails(e.as_ref(), &s, "PickJug", &["robby", "jug"]).contains("not initiable"));
    let s = state(e.as_ref(), 2, 0.1);
    let n = ok(e.as_ref(), &s, "PickJug", &["robby", "jug"]);
    assert!(holds(e.as_ref(), &n, "Holding", &["robby", "jug"]));
    assert!(!holds(e.as_ref(), &n, "HandEmpty", &["robby"]));
    assert!(!holds(e.as_ref(), &n, "OnTable", &["jug"]));
    assert_eq!(get(&n, "robby", "fingers"), 0.1);
}

#[test]
fn pick_jug_fails_when_already_held() {
    let e = coffee();
    let s = state(e.as_ref(), 2, 0.0);
    let held = ok(e.as_ref(), &s, "PickJug", &["robby", "jug"]);
    assert!(fails(e.as_ref(), &held, "PickJug", &["robby", "jug"]).contains("already held"));
}

#[test]
fn place_jug_in_machine_needs_the_jug_in_hand() {
    let e = coffee();
    let s = state(e.as_ref(), 2, 0.0);
    assert!(fails(e.as_ref(), &s, "PlaceJugInMachine", &["robby", "jug", "coffee_machine"]).contains("not held"));
    let held = ok(e.as_ref(), &s, "PickJug", &["robby", "jug"]);
    let n = ok(e.as_ref(), &held, "PlaceJugInMachine", &["robby", "jug", "coffee_machine"]);
    assert!(holds(e.as_ref(), &n, "JugInMachine", &["jug", "coffee_machine"]));
    assert!(holds(e.as_ref(), &n, "HandEmpty", &["robby"]));
    assert!(!holds(e.as_ref(), &n, "OnTable", &["jug"]));
    assert_eq!((get(&n, "jug", "x"), get(&n, "jug", "y")), (0.98, 1.40));
}

#[test]
fn machine_turns_on_only_with_the_jug_inside_and_fills_it() {
    let e = coffee();
    let s = state(e.as_ref(), 2, 0.0);
    let why = fails(e.as_ref(), &s, "TurnMachineOn", &["robby", "coffee_machine"]);
    assert!(why.contains("stalls"), "{why}");
    let held = ok(e.as_ref(), &s, "PickJug", &["robby", "jug"]);
    assert!(fails(e.as_ref(), &held, "TurnMachineOn", &["robby", "coffee_machine"]).contains("not initiable"));
    let placed = ok(e.as_ref(), &held, "PlaceJugInMachine", &["robby", "jug", "coffee_machine"]);
    let on = ok(e.as_ref(), &placed, "TurnMachineOn", &["robby", "coffee_machine"]);
    assert!(holds(e.as_ref(), &on, "MachineOn", &["coffee_machine"]));
    assert!(holds(e.as_ref(), &on, "JugFilled", &["jug"]));
    assert!(holds(e.as_ref(), &on, "PressingButton", &["robby", "coffee_machine"]));
    // Already on: the skill ends at once, so the jug fills only once.
    let why = fails(e.as_ref(), &on, "TurnMachineOn", &["robby", "coffee_machine"]);
    assert!(why.contains("already on"), "{why}");
}

#[test]
fn picking_from_the_machine_works() {
    let e = coffee();
    let s = ready_to_pour(e.as_ref(), &state(e.as_ref(), 2, 0.0));
    assert!(holds(e.as_ref(), &s, "Holding", &["robby", "jug"]));
    assert!(!holds(e.as_ref(), &s, "JugInMachine", &["jug", "coffee_machine"]));
    assert!(!holds(e.as_ref(), &s, "PressingButton", &["robby", "coffee_machine"]));
}

#[test]
fn pour_fills_a_cup_and_the_jug_never_empties() {
    let e = coffee();
    let s = ready_to_pour(e.as_ref(), &state(e.as_ref(), 3, 0.0));
    let one = ok(e.as_ref(), &s, "Pour", &["robby", "jug", "cup0"]);
    let (cur, target) = (get(&one, "cup0", "current_liquid"), get(&one, "cup0", "target_liquid"));
    assert!(cur > target && cur <= target + 0.00825 + 1e-12, "{cur} vs {target}");
    let steps = cur / 0.00825;
    assert!((steps - steps.round()).abs() < 1e-9 && (4.0..=8.0).contains(&steps.round()), "{steps} pour steps");
    assert!(holds(e.as_ref(), &one, "CupFilled", &["cup0"]));
    assert!(holds(e.as_ref(), &one, "JugFilled", &["jug"]));
    assert!(holds(e.as_ref(), &one, "Holding", &["robby", "jug"]));
    assert!((get(&one, "robby", "tilt") - PI / 4.0).abs() < 1e-12);
    // The same fill serves the other cups.
    let two = ok(e.as_ref(), &one, "Pour", &["robby", "jug", "cup1"]);
    let three = ok(e.as_ref(), &two, "Pour", &["robby", "jug", "cup2"]);
    let goal = tasks(e.as_ref(), Split::Test, 20, 1).into_iter().find(|t| t.init.objects.len() == 7).unwrap().goal;
    assert!(e.goal_holds(&three, &goal));
    assert!(!e.goal_holds(&two, &goal));
}

#[test]
fn pour_stalls_with_an_empty_jug() {
    let e = coffee();
    let s = state(e.as_ref(), 2, 0.0);
    let held = ok(e.as_ref(), &s, "PickJug", &["robby", "jug"]);
    let why = fails(e.as_ref(), &held, "Pour", &["robby", "jug", "cup0"]);
    assert!(why.contains("empty"), "{why}");
}

#[test]
fn pour_into_a_filled_cup_fails() {
    let e = coffee();
    let s = ready_to_pour(e.as_ref(), &state(e.as_ref(), 2, 0.0));
    let one = ok(e.as_ref(), &s, "Pour", &["robby", "jug", "cup0"]);
    assert!(fails(e.as_ref(), &one, "Pour", &["robby", "jug", "cup0"]).contains("already filled"));
}

#[test]
fn pour_is_not_initiable_without_the_jug() {
    let e = coffee();
    let s = state(e.as_ref(), 2, 0.0);
    assert!(fails(e.as_ref(), &s, "Pour", &["robby", "jug", "cup0"]).contains("not initiable"));
}

#[test]
fn bookkeeping_predicates_keep_the_reference_quirks() {
    let e = coffee();
    let s = state(e.as_ref(), 3, 0.0);
    // Twisting compares the hand with an absolute height below the table: never true here.
    assert!(!holds(e.as_ref(), &s, "Twisting", &["robby", "jug"]));
    assert!(holds(e.as_ref(), &s, "NotAboveCup", &["robby", "jug"]));
    // Held, the jug counts as above every cup (the tolerance is 1 m²).
    let held = ok(e.as_ref(), &s, "PickJug", &["robby", "jug"]);
    for c in ["cup0", "cup1", "cup2"] {
        assert!(holds(e.as_ref(), &held, "JugAboveCup", &["jug", c]));
        assert!(holds(e.as_ref(), &held, "RobotAboveCup", &["robby", c]));
    }
    assert!(!holds(e.as_ref(), &held, "NotAboveCup", &["robby", "jug"]));
    assert!(holds(e.as_ref(), &s, "NotSameCup", &["cup0", "cup1"]));
    assert!(!holds(e.as_ref(), &s, "NotSameCup", &["cup1", "cup1"]));
}

#[test]
fn task_distributions() {
    let e = coffee();
    let train = tasks(e.as_ref(), Split::Train, 100, 3);
    assert!(train.iter().all(|t| t.init.objects.len() == 5), "one cup in training");
    let test = tasks(e.as_ref(), Split::Test, 400, 3);
    let two = test.iter().filter(|t| t.init.objects.len() == 6).count();
    let three = test.iter().filter(|t| t.init.objects.len() == 7).count();
    assert_eq!(two + three, 400);
    assert!((160..=240).contains(&two), "{two} of 400 with two cups");
    let mut rotated = 0;
    for t in &test {
        let s = &t.init;
        let rot = get(s, "jug", "rot");
        if rot == 2.0 * PI / 3.0 {
            rotated += 1;
        } else {
            assert!(rot.abs() < 0.1, "{rot}");
        }
        assert!((0.96..=1.0).contains(&get(s, "jug", "x")) && (1.2175..=1.2975).contains(&get(s, "jug", "y")));
        assert_eq!((get(s, "jug", "is_held"), get(s, "jug", "is_filled")), (0.0, 0.0));
        assert_eq!(get(s, "coffee_machine", "is_on"), 0.0);
        assert_eq!([get(s, "robby", "x"), get(s, "robby", "y"), get(s, "robby", "z")], [0.75, 1.35, 0.65]);
        let cups: Vec<String> = (0..s.objects.len() - 4).map(|i| format!("cup{i}")).collect();
        for (i, c) in cups.iter().enumerate() {
            let cap = get(s, c, "capacity_liquid");
            assert!((0.04125..=0.0825).contains(&cap));
            assert!((get(s, c, "target_liquid") - 0.75 * cap).abs() < 1e-12);
            assert_eq!(get(s, c, "current_liquid"), 0.0);
            assert!((0.4635..=0.8465).contains(&get(s, c, "x")) && (1.2675..=1.32).contains(&get(s, c, "y")));
            for o in &cups[..i] {
                let d = (get(s, c, "x") - get(s, o, "x")).hypot(get(s, c, "y") - get(s, o, "y"));
                assert!(d > 0.127, "cups {c} and {o} overlap");
            }
        }
        assert_eq!(t.goal.len(), cups.len(), "every cup must be filled");
        assert!(!e.goal_holds(s, &t.goal));
    }
    let frac = rotated as f64 / test.len() as f64;
    assert!((frac - 0.5).abs() < 0.07, "rotated fraction {frac}");
}

#[test]
fn ids_and_visible_features() {
    let e = coffee();
    let t = tasks(e.as_ref(), Split::Test, 1, 1).remove(0);
    let names: Vec<String> = t.init.objects.iter().map(|(_, o)| o.name.clone()).collect();
    assert_eq!(
        names[..5],
        ["robby", "table", "coffee_machine", "jug", "cup0"],
        "labels and questions use the PDDL names"
    );
    let types = e.types();
    let visible = |ty: &str| -> Vec<String> {
        types.ty(types.get(ty).unwrap()).features.iter().filter(|f| f.visible).map(|f| f.name.clone()).collect()
    };
    let bbox = ["bbox_left", "bbox_right", "bbox_upper", "bbox_lower"];
    assert_eq!(visible("robot"), [&["x", "y", "z", "tilt", "wrist", "fingers"][..], &bbox].concat());
    assert_eq!(visible("jug"), [&["x", "y"][..], &bbox].concat());
    assert_eq!(visible("cup"), [&["x", "y"][..], &bbox].concat());
    assert_eq!(visible("coffee_machine"), bbox);
    assert_eq!(visible("table"), bbox);
    let s = &t.init;
    for (o, f) in [
        ("jug", "rot"),
        ("jug", "z"),
        ("jug", "is_held"),
        ("jug", "is_filled"),
        ("cup0", "current_liquid"),
        ("cup0", "capacity_liquid"),
        ("coffee_machine", "is_on"),
    ] {
        assert!(s.get_visible(s.objects.get(o).unwrap(), f).is_err(), "{o}.{f} must be hidden");
    }
}
