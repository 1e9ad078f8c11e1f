//! Acceptance: the paper's example NSPs, as a VLM writes them, give the expected truth values
//! on hand-built states with the simulated backend and a test judge.

mod common;

use std::sync::Arc;

use common::*;
use vispred_core::{Colour, GroundAtom, PredicateTable, State};
use vispred_nsp::{Limits, LocalEngine, NspSet};
use vispred_perception::{Abstraction, AnswerSource, Cache, Perceiver, PerceiverConfig, SimBackend, SimConfig};

const PAPER: [&str; 8] =
    ["GripperOpen", "Holding", "Gripping", "EmptyGripper", "IsBlack", "JugTilted", "RobotHolding", "JugInMachine"];

fn perceiver(cache: Option<Arc<Cache>>) -> (Perceiver, PredicateTable) {
    let (set, preds) = NspSet::from_programs(types(), PAPER.iter().map(|n| paper_program(n))).unwrap();
    let backend = SimBackend::new("test", Arc::new(TestJudge), SimConfig::default()).unwrap();
    let engine = Box::new(LocalEngine::new(Limits::default()).unwrap());
    (Perceiver::new(set, engine, Arc::new(backend), cache, PerceiverConfig::default()).unwrap(), preds)
}

fn truth(a: &Abstraction, preds: &PredicateTable, s: &State, pred: &str, args: &[&str]) -> Option<bool> {
    let ids: Vec<_> = args.iter().map(|n| id(s, n)).collect();
    a.evaluation.truth(&GroundAtom::new(preds.get(pred).unwrap(), &ids))
}

#[test]
fn robot_holding_a_black_block_jug_tilted_in_machine() {
    let black = colour_code(Colour::Black);
    let s = state(
        2,
        &[
            ("robby", "fingers", 0.0),
            ("block0", "held", 1.0),
            ("block0", "colour", black),
            ("block1", "colour", colour_code(Colour::Red)),
            ("jug0", "rot", 0.3),
            ("jug0", "in_machine", 1.0),
        ],
    );
    let (p, preds) = perceiver(None);
    let a = p.abstract_state(&s).unwrap();
    assert!(a.errors().is_empty(), "{:?}", a.errors());
    let t = |pred, args: &[&str]| truth(&a, &preds, &s, pred, args);
    assert_eq!(t("GripperOpen", &["robby"]), Some(false));
    assert_eq!(t("EmptyGripper", &["robby"]), Some(false));
    assert_eq!(t("Holding", &["robby", "block0"]), Some(true));
    assert_eq!(t("Holding", &["robby", "block1"]), Some(false));
    assert_eq!(t("Gripping", &["robby", "block0"]), Some(true));
    assert_eq!(t("Gripping", &["robby", "block1"]), Some(false));
    assert_eq!(t("IsBlack", &["block0"]), Some(true));
    assert_eq!(t("IsBlack", &["block1"]), Some(false));
    assert_eq!(t("JugTilted", &["jug0"]), Some(true));
    assert_eq!(t("RobotHolding", &["robby", "jug0"]), Some(false));
    assert_eq!(t("JugInMachine", &["jug0", "machine"]), Some(true));
    // Two rounds of new assertions (JugInMachine asks after RobotHolding's is answered), each
    // in one request: 7 assertions in round one (≤ 10), 1 in round two.
    assert_eq!(a.requests, 2);
    assert_eq!(a.assertions.len(), 8);
    assert!(a.assertions.iter().all(|q| q.source == AnswerSource::Backend));
}

#[test]
fn open_gripper_and_upright_jug_held_by_the_robot() {
    let s = state(1, &[("robby", "fingers", 1.0), ("jug0", "rot", 0.0), ("jug0", "held", 1.0)]);
    let (p, preds) = perceiver(None);
    let a = p.abstract_state(&s).unwrap();
    assert!(a.errors().is_empty(), "{:?}", a.errors());
    let t = |pred, args: &[&str]| truth(&a, &preds, &s, pred, args);
    assert_eq!(t("GripperOpen", &["robby"]), Some(true));
    assert_eq!(t("EmptyGripper", &["robby"]), Some(true));
    assert_eq!(t("Holding", &["robby", "block0"]), Some(false));
    assert_eq!(t("JugTilted", &["jug0"]), Some(false));
    // The open gripper short-circuits RobotHolding, so JugInMachine asks the machine.
    assert_eq!(t("RobotHolding", &["robby", "jug0"]), Some(false));
    assert_eq!(t("JugInMachine", &["jug0", "machine"]), Some(false));
    let texts: Vec<&str> = a.assertions.iter().map(|q| q.query.text.as_str()).collect();
    assert_eq!(texts, ["block0 is black.", "jug0 is placed inside machine."]);
}

#[test]
fn a_jug_held_by_a_closed_gripper_is_not_in_the_machine() {
    let s = state(1, &[("robby", "fingers", 0.0), ("jug0", "held", 1.0), ("jug0", "in_machine", 1.0)]);
    let (p, preds) = perceiver(None);
    let a = p.abstract_state(&s).unwrap();
    assert_eq!(truth(&a, &preds, &s, "RobotHolding", &["robby", "jug0"]), Some(true));
    assert_eq!(truth(&a, &preds, &s, "JugInMachine", &["jug0", "machine"]), Some(false));
}

#[test]
fn a_second_abstraction_is_answered_from_the_cache() {
    let s = state(2, &[("robby", "fingers", 0.0), ("block1", "held", 1.0)]);
    let cache = Arc::new(Cache::in_memory().unwrap());
    let (p, _) = perceiver(Some(cache.clone()));
    let first = p.abstract_state(&s).unwrap();
    let second = p.abstract_state(&s).unwrap();
    assert_eq!(first.evaluation, second.evaluation);
    assert_eq!((first.requests, second.requests), (2, 0));
    assert!(second.assertions.iter().all(|q| q.source == AnswerSource::Cache));
    assert_eq!(cache.assertion_rows().unwrap().len(), first.assertions.len());
}
