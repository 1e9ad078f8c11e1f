//! The simulated perception's parser: synonyms and light rephrasing parse to the same query,
//! objects are named by their names (the labels drawn), and anything else is an error, never a silent false.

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
    // robby = 0, block0 = 1, block1 = 2, jug0 = 3, machine = 4.
    let cases: &[(&str, VisualQuery)] = &[
        ("robby is holding block0", rel(Relation::Holding, 0, 1, false)),
        ("robby is holding block0.", rel(Relation::Holding, 0, 1, false)),
        ("Robby is gripping block0.", rel(Relation::Holding, 0, 1, false)),
        ("block0 is held by robby", rel(Relation::Holding, 0, 1, false)),
        ("block0 is being held by the robot robby", rel(Relation::Holding, 0, 1, false)),
        ("The gripper of robby is holding block0", rel(Relation::Holding, 0, 1, false)),
        ("robby's gripper holds block0", rel(Relation::Holding, 0, 1, false)),
        ("block0 is in robby's gripper", rel(Relation::Holding, 0, 1, false)),
        ("robby is holding block0", rel(Relation::Holding, 0, 1, false)),
        ("robby isn't holding block0", rel(Relation::Holding, 0, 1, true)),
        ("robby does not hold block0", rel(Relation::Holding, 0, 1, true)),
        ("block0 is no longer held by robby", rel(Relation::Holding, 0, 1, true)),
        ("block0 is on top of block1", rel(Relation::OnTop, 1, 2, false)),
        ("block0 is stacked on block1", rel(Relation::OnTop, 1, 2, false)),
        ("block0 is directly on top of block1", rel(Relation::DirectlyOnTop, 1, 2, false)),
        ("block0 is resting directly on block1's surface", rel(Relation::DirectlyOnTop, 1, 2, false)),
        ("block0 is on top of and covering block1", rel(Relation::Covers, 1, 2, false)),
        ("block1 is covered by block0", rel(Relation::Covers, 1, 2, false)),
        ("jug0 is placed inside machine.", rel(Relation::Inside, 3, 4, false)),
        ("jug0 is in the coffee_machine machine", rel(Relation::Inside, 3, 4, false)),
        ("machine contains jug0", rel(Relation::Inside, 3, 4, false)),
        ("block0 is to the left of block1", rel(Relation::LeftOf, 1, 2, false)),
        ("block0 is on the right side of block1", rel(Relation::RightOf, 1, 2, false)),
        ("block0 is next to block1", rel(Relation::NextTo, 1, 2, false)),
        ("block0 and block1 are touching", rel(Relation::Touching, 1, 2, false)),
        ("block0 is underneath block1", rel(Relation::Below, 1, 2, false)),
        ("block0 is above block1", rel(Relation::Above, 1, 2, false)),
        ("the gripper of robby is open", prop(Property::Open, 0, false)),
        ("robby's fingers are open", prop(Property::Open, 0, false)),
        ("robby has an open gripper", prop(Property::Open, 0, false)),
        ("robby's gripper is closed", prop(Property::Closed, 0, false)),
        ("robby is not holding anything", prop(Property::Empty, 0, false)),
        ("the gripper of robby is empty", prop(Property::Empty, 0, false)),
        ("robby's gripper is not empty", prop(Property::Empty, 0, true)),
        ("block0 is not on the table", prop(Property::OnTable, 1, true)),
        ("block0 is resting on the table", prop(Property::OnTable, 1, false)),
        ("nothing is on top of block0", prop(Property::Clear, 1, false)),
        ("block0 is clear", prop(Property::Clear, 1, false)),
        ("block0 is black.", prop(Property::Colour(Colour::Black), 1, false)),
        ("block0 is a gray block", prop(Property::Colour(Colour::Grey), 1, false)),
        ("the colour of block0 is red", prop(Property::Colour(Colour::Red), 1, false)),
        ("block0 is coloured green in the image", prop(Property::Colour(Colour::Green), 1, false)),
        ("jug0 is tilted", prop(Property::Tilted, 3, false)),
        ("jug0 is rotated by a non-zero angle", prop(Property::Tilted, 3, false)),
        ("jug0 is upright", prop(Property::Upright, 3, false)),
        ("jug0 is filled with coffee", prop(Property::Filled, 3, false)),
        ("jug0 has liquid in it", prop(Property::Filled, 3, false)),
        ("machine is turned on", prop(Property::TurnedOn, 4, false)),
        ("machine is on", prop(Property::TurnedOn, 4, false)),
        ("machine is switched off", prop(Property::TurnedOff, 4, false)),
    ];
    for (text, want) in cases {
        assert_eq!(p.parse(text, &s).as_ref(), Ok(want), "{text}");
    }
}

#[test]
fn outside_the_vocabulary_is_an_error_naming_the_problem() {
    let s = state(2, &[]);
    let p = AssertionParser::new();
    let unknown = p.parse("block0 is made of wood", &s).unwrap_err();
    assert!(matches!(&unknown, ParseError::Unknown(t) if t == "block0 is made of wood"));
    assert!(unknown.to_string().contains("outside the simulated perception vocabulary"));
    assert!(matches!(p.parse("the red block is on the table", &s), Err(ParseError::NoObject(_))));
    assert!(matches!(p.parse("block0 is between block1 and jug0", &s), Err(ParseError::TooManyObjects(_, 3))));
    // A relation's phrasing with one object, or a property's with two, is not a query either.
    assert!(matches!(p.parse("robby is holding", &s), Err(ParseError::Unknown(_))));
    assert!(matches!(p.parse("block0 block1 is red", &s), Err(ParseError::Unknown(_))));
}

#[test]
fn a_question_names_the_object_of_that_pddl_name() {
    // block3 is object 4 of a four-block state. Its label used to be `block6`, and `block3`
    // was the label of block0, so this question came back as an atom about other blocks.
    let s = state(4, &[]);
    let p = AssertionParser::new();
    assert_eq!(p.parse("block3 is directly on top of block2", &s), Ok(rel(Relation::DirectlyOnTop, 4, 3, false)));
    assert!(matches!(p.parse("block6 is clear", &s), Err(ParseError::NoObject(_))), "old labels name nothing");
}
