//! The judges of the generic visual vocabulary: each environment answers from its true state
//! what its world shows, and refuses what it cannot judge.

mod common;

use common::{env, ok, set, tasks};
use vispred_core::{Colour, Property, Relation, Split, State, VisualQuery};
use vispred_sim::SimEnvironment;

fn rel(s: &State, rel: Relation, a: &str, b: &str) -> VisualQuery {
    VisualQuery::Relation { rel, a: s.objects.get(a).unwrap(), b: s.objects.get(b).unwrap(), negated: false }
}

fn prop(s: &State, prop: Property, a: &str) -> VisualQuery {
    VisualQuery::Property { prop, a: s.objects.get(a).unwrap(), negated: false }
}

fn ask(e: &dyn SimEnvironment, s: &State, q: VisualQuery) -> bool {
    e.judge().unwrap().judge(s, &q).unwrap_or_else(|err| panic!("{q:?}: {err}"))
}

fn refused(e: &dyn SimEnvironment, s: &State, q: VisualQuery) -> bool {
    e.judge().unwrap().judge(s, &q).is_err()
}

#[test]
fn cover_judge() {
    let e = env("cover");
    let s = tasks(e.as_ref(), Split::Test, 1, 1).remove(0).init;
    assert!(!ask(e.as_ref(), &s, rel(&s, Relation::Holding, "robby", "block0")));
    assert!(ask(e.as_ref(), &s, prop(&s, Property::Open, "robby")));
    let held = ok(e.as_ref(), &s, "Pick", &["block0"]);
    assert!(ask(e.as_ref(), &held, rel(&held, Relation::Holding, "robby", "block0")));
    assert!(ask(e.as_ref(), &held, prop(&held, Property::Closed, "robby")));
    let placed = ok(e.as_ref(), &held, "Place", &["block0", "target0"]);
    assert!(ask(e.as_ref(), &placed, rel(&placed, Relation::Covers, "block0", "target0")));
    assert!(ask(e.as_ref(), &placed, rel(&placed, Relation::OnTop, "block0", "target0")));
    assert!(!ask(e.as_ref(), &placed, prop(&placed, Property::Clear, "target0")));
    assert!(ask(e.as_ref(), &s, prop(&s, Property::Colour(Colour::Red), "block0")));
    assert!(ask(e.as_ref(), &s, prop(&s, Property::Colour(Colour::Green), "target1")));
    assert!(ask(e.as_ref(), &s, prop(&s, Property::Colour(Colour::White), "table")));
    // Left and right follow world y, which is image right.
    let (y0, y1) = (common::get(&s, "block0", "pose_y_norm"), common::get(&s, "block1", "pose_y_norm"));
    assert_eq!(ask(e.as_ref(), &s, rel(&s, Relation::LeftOf, "block0", "block1")), y0 < y1);
    assert_eq!(ask(e.as_ref(), &s, rel(&s, Relation::RightOf, "block0", "block1")), y0 > y1);
    assert!(ask(e.as_ref(), &held, rel(&held, Relation::Above, "block0", "table")));
    assert!(ask(e.as_ref(), &placed, rel(&placed, Relation::Touching, "block0", "target0")));
    assert!(refused(e.as_ref(), &s, rel(&s, Relation::Inside, "block0", "target0")));
    assert!(refused(e.as_ref(), &s, prop(&s, Property::Filled, "block0")));
}

#[test]
fn cover_heavy_judge_sees_heaviness_only_as_colour() {
    let e = env("cover-heavy");
    let mut s = tasks(e.as_ref(), Split::Test, 1, 1).remove(0).init;
    set(&mut s, "block0", "is_heavy", 1.0);
    set(&mut s, "block1", "is_heavy", 0.0);
    assert!(ask(e.as_ref(), &s, prop(&s, Property::Colour(Colour::Red), "block0")));
    assert!(ask(e.as_ref(), &s, prop(&s, Property::Colour(Colour::Green), "block1")));
    assert!(ask(e.as_ref(), &s, prop(&s, Property::Colour(Colour::Blue), "target0")));
}

#[test]
fn blocks_judge() {
    let e = env("blocks");
    let s = tasks(e.as_ref(), Split::Test, 20, 1)
        .into_iter()
        .map(|t| t.init)
        .find(|s| {
            common::holds(e.as_ref(), s, "On", &["block1", "block0"])
                && common::holds(e.as_ref(), s, "On", &["block2", "block1"])
        })
        .unwrap();
    assert!(ask(e.as_ref(), &s, rel(&s, Relation::DirectlyOnTop, "block1", "block0")));
    assert!(!ask(e.as_ref(), &s, rel(&s, Relation::DirectlyOnTop, "block2", "block0")));
    assert!(ask(e.as_ref(), &s, rel(&s, Relation::OnTop, "block2", "block0")));
    assert!(ask(e.as_ref(), &s, rel(&s, Relation::Above, "block2", "block0")));
    assert!(ask(e.as_ref(), &s, rel(&s, Relation::Touching, "block1", "block0")));
    assert!(ask(e.as_ref(), &s, prop(&s, Property::OnTable, "block0")));
    assert!(!ask(e.as_ref(), &s, prop(&s, Property::Clear, "block0")));
    let c = [
        common::get(&s, "block0", "color_r"),
        common::get(&s, "block0", "color_g"),
        common::get(&s, "block0", "color_b"),
    ];
    assert!(ask(e.as_ref(), &s, prop(&s, Property::Colour(Colour::nearest(c)), "block0")));
    assert!(refused(e.as_ref(), &s, prop(&s, Property::TurnedOn, "block0")));
    assert!(refused(e.as_ref(), &s, rel(&s, Relation::Covers, "block1", "block0")));
}

#[test]
fn coffee_judge() {
    let e = env("coffee");
    let mut s = tasks(e.as_ref(), Split::Test, 1, 1).remove(0).init;
    set(&mut s, "jug", "rot", 2.0 * std::f64::consts::PI / 3.0);
    assert!(ask(e.as_ref(), &s, prop(&s, Property::Tilted, "jug")));
    let s = ok(e.as_ref(), &s, "Twist", &["robby", "jug"]);
    assert!(ask(e.as_ref(), &s, prop(&s, Property::Upright, "jug")));
    assert!(ask(e.as_ref(), &s, prop(&s, Property::Empty, "jug")));
    assert!(ask(e.as_ref(), &s, prop(&s, Property::TurnedOff, "coffee_machine")));
    let held = ok(e.as_ref(), &s, "PickJug", &["robby", "jug"]);
    assert!(ask(e.as_ref(), &held, rel(&held, Relation::Holding, "robby", "jug")));
    let placed = ok(e.as_ref(), &held, "PlaceJugInMachine", &["robby", "jug", "coffee_machine"]);
    assert!(ask(e.as_ref(), &placed, rel(&placed, Relation::Inside, "jug", "coffee_machine")));
    let on = ok(e.as_ref(), &placed, "TurnMachineOn", &["robby", "coffee_machine"]);
    assert!(ask(e.as_ref(), &on, prop(&on, Property::TurnedOn, "coffee_machine")));
    assert!(ask(e.as_ref(), &on, prop(&on, Property::Filled, "jug")));
    let poured = ok(e.as_ref(), &ok(e.as_ref(), &on, "PickJug", &["robby", "jug"]), "Pour", &["robby", "jug", "cup0"]);
    assert!(ask(e.as_ref(), &poured, prop(&poured, Property::Filled, "cup0")));
    assert!(!ask(e.as_ref(), &on, prop(&on, Property::Filled, "cup0")));
    assert!(ask(e.as_ref(), &poured, prop(&poured, Property::Tilted, "jug")), "the jug tips to pour");
    assert!(ask(e.as_ref(), &s, prop(&s, Property::Colour(Colour::Black), "coffee_machine")));
    assert!(refused(e.as_ref(), &s, rel(&s, Relation::Covers, "jug", "cup0")));
    assert!(refused(e.as_ref(), &s, prop(&s, Property::Open, "jug")));
}

#[test]
fn balance_judge() {
    let e = env("balance");
    let s = tasks(e.as_ref(), Split::Test, 30, 1)
        .into_iter()
        .map(|t| t.init)
        .find(|s| {
            common::holds(e.as_ref(), s, "DirectlyOnPlate", &["block0", "plate1"])
                && common::holds(e.as_ref(), s, "OnPlate", &["block1", "plate1"])
                && common::holds(e.as_ref(), s, "DirectlyOn", &["block1", "block0"])
        })
        .unwrap();
    assert!(ask(e.as_ref(), &s, rel(&s, Relation::Inside, "block1", "plate1")));
    assert!(ask(e.as_ref(), &s, rel(&s, Relation::OnTop, "block1", "plate1")));
    assert!(!ask(e.as_ref(), &s, rel(&s, Relation::DirectlyOnTop, "block1", "plate1")));
    assert!(ask(e.as_ref(), &s, rel(&s, Relation::DirectlyOnTop, "block0", "plate1")));
    assert!(ask(e.as_ref(), &s, rel(&s, Relation::LeftOf, "block0", "mac")));
    assert!(ask(e.as_ref(), &s, prop(&s, Property::TurnedOff, "mac")));
    assert!(ask(e.as_ref(), &s, prop(&s, Property::Colour(Colour::Red), "mac")));
    assert!(refused(e.as_ref(), &s, prop(&s, Property::OnTable, "block0")), "Balance has no table");
}

#[test]
fn judges_ignore_the_negation_flag() {
    let e = env("cover");
    let s = tasks(e.as_ref(), Split::Test, 1, 1).remove(0).init;
    let q = prop(&s, Property::Open, "robby");
    let VisualQuery::Property { prop: p, a, .. } = q else { unreachable!() };
    let negated = VisualQuery::Property { prop: p, a, negated: true };
    assert_eq!(ask(e.as_ref(), &s, q), ask(e.as_ref(), &s, negated));
}
