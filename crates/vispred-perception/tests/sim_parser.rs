//! The simulated perception's parser: synonyms and light rephrasing parse to the same query,
//! objects are named by label or name, and anything else is an error, never a silent false.

mod common;

use common::*;
use vispred_core::{Colour, Property, Relation, VisualQuery};
use vispred_perception::{AssertionParser, ParseError};

fn rel(rel: Relation, a: u32, b: u32, negated: bool) -> VisualQuery {
    VisualQuery::Relation { rel, a: vispred_core::ObjectId(a), b: vispred_core::ObjectId(b), negated }
}

fn prop(prop: Property, a: u32, negated: bool) -> VisualQuery {
    VisualQuery::Property { prop, a: vispred_core::ObjectId(a), negated }
}

#[test]
fn rephrasings_parse_to_the_same_query() {
    let s = state(2, &[]);
    let p = AssertionParser::new();
    // robby = 0 (robot1), block0 = 1 (block3), block1 = 2 (block4), jug0 = 3 (jug7), machine = 4.
    let cases: &[(&str, VisualQuery)] = &[
        ("robot1 is holding block3", rel(Relation::Holding, 0, 1, false)),
        ("robot1 is holding block3.", rel(Relation::Holding, 0, 1, false)),
        ("Robot1 is gripping block3.", rel(Relation::Holding, 0, 1, false)),
        ("block3 is held by robot1", rel(Relation::Holding, 0, 1, false)),
        ("block3 is being held by the robot robot1", rel(Relation::Holding, 0, 1, false)),
        ("The gripper of robot1 is holding block3", rel(Relation::Holding, 0, 1, false)),
        ("robot1's gripper holds block3", rel(Relation::Holding, 0, 1, false)),
        ("block3 is in robot1's gripper", rel(Relation::Holding, 0, 1, false)),
        ("robby is holding block0", rel(Relation::Holding, 0, 1, false)),
        ("robot1 isn't holding block3", rel(Relation::Holding, 0, 1, true)),
        ("robot1 does not hold block3", rel(Relation::Holding, 0, 1, true)),
        ("block3 is no longer held by robot1", rel(Relation::Holding, 0, 1, true)),
        ("block3 is on top of block4", rel(Relation::OnTop, 1, 2, false)),
        ("block3 is stacked on block4", rel(Relation::OnTop, 1, 2, false)),
        ("block3 is directly on top of block4", rel(Relation::DirectlyOnTop, 1, 2, false)),
        ("block3 is resting directly on block4's surface", rel(Relation::DirectlyOnTop, 1, 2, false)),
        ("block3 is on top of and covering block4", rel(Relation::Covers, 1, 2, false)),
        ("block4 is covered by block3", rel(Relation::Covers, 1, 2, false)),
        ("jug7 is placed inside coffee_machine8.", rel(Relation::Inside, 3, 4, false)),
        ("jug7 is in the coffee_machine coffee_machine8", rel(Relation::Inside, 3, 4, false)),
        ("coffee_machine8 contains jug7", rel(Relation::Inside, 3, 4, false)),
        ("block3 is to the left of block4", rel(Relation::LeftOf, 1, 2, false)),
        ("block3 is on the right side of block4", rel(Relation::RightOf, 1, 2, false)),
        ("block3 is next to block4", rel(Relation::NextTo, 1, 2, false)),
        ("block3 and block4 are touching", rel(Relation::Touching, 1, 2, false)),
        ("block3 is underneath block4", rel(Relation::Below, 1, 2, false)),
        ("block3 is above block4", rel(Relation::Above, 1, 2, false)),
        ("the gripper of robot1 is open", prop(Property::Open, 0, false)),
        ("robot1's fingers are open", prop(Property::Open, 0, false)),
        ("robot1 has an open gripper", prop(Property::Open, 0, false)),
        ("robot1's gripper is closed", prop(Property::Closed, 0, false)),
        ("robot1 is not holding anything", prop(Property::Empty, 0, false)),
        ("the gripper of robot1 is empty", prop(Property::Empty, 0, false)),
        ("robot1's gripper is not empty", prop(Property::Empty, 0, true)),
        ("block3 is not on the table", prop(Property::OnTable, 1, true)),
        ("block3 is resting on the table", prop(Property::OnTable, 1, false)),
        ("nothing is on top of block3", prop(Property::Clear, 1, false)),
        ("block3 is clear", prop(Property::Clear, 1, false)),
        ("block3 is black.", prop(Property::Colour(Colour::Black), 1, false)),
        ("block3 is a gray block", prop(Property::Colour(Colour::Grey), 1, false)),
        ("the colour of block3 is red", prop(Property::Colour(Colour::Red), 1, false)),
        ("block3 is coloured green in the image", prop(Property::Colour(Colour::Green), 1, false)),
        ("jug7 is tilted", prop(Property::Tilted, 3, false)),
        ("jug7 is rotated by a non-zero angle", prop(Property::Tilted, 3, false)),
        ("jug7 is upright", prop(Property::Upright, 3, false)),
        ("jug7 is filled with coffee", prop(Property::Filled, 3, false)),
        ("jug7 has liquid in it", prop(Property::Filled, 3, false)),
        ("coffee_machine8 is turned on", prop(Property::TurnedOn, 4, false)),
        ("coffee_machine8 is on", prop(Property::TurnedOn, 4, false)),
        ("coffee_machine8 is switched off", prop(Property::TurnedOff, 4, false)),
    ];
    for (text, want) in cases {
        assert_eq!(p.parse(text, &s).as_ref(), Ok(want), "{text}");
    }
}

#[test]
fn outside_the_vocabulary_is_an_error_naming_the_problem() {
    let s = state(2, &[]);
    let p = AssertionParser::new();
    let unknown = p.parse("block3 is made of wood", &s).unwrap_err();
    assert!(matches!(&unknown, ParseError::Unknown(t) if t == "block3 is made of wood"));
    assert!(unknown.to_string().contains("outside the simulated perception vocabulary"));
    assert!(matches!(p.parse("the red block is on the table", &s), Err(ParseError::NoObject(_))));
    assert!(matches!(p.parse("block3 is between block4 and jug7", &s), Err(ParseError::TooManyObjects(_, 3))));
    // A relation's phrasing with one object, or a property's with two, is not a query either.
    assert!(matches!(p.parse("robot1 is holding", &s), Err(ParseError::Unknown(_))));
    assert!(matches!(p.parse("block3 block4 is red", &s), Err(ParseError::Unknown(_))));
}
