//! Grounding without repeated objects (the reference's repeated-objects filter), and the plan
//! stream's random tie-breaking.

use vispred_plan::pddl::{parse_domain, parse_problem};
use vispred_plan::{
    GroundConfig, HeuristicKind, Limits, PlanStream, Space, StreamItem, ground, ground_with, heuristic,
};

const DOMAIN: &str = "(define (domain swap)
  (:requirements :strips :typing)
  (:types thing)
  (:predicates (at ?a - thing ?b - thing) (done))
  (:action touch :parameters (?a - thing ?b - thing)
    :precondition (and)
    :effect (and (at ?a ?b) (done))))";

const PROBLEM: &str = "(define (problem p) (:domain swap)
  (:objects x y z - thing)
  (:init)
  (:goal (done)))";

#[test]
fn distinct_objects_drops_instances_that_repeat_an_object() {
    let d = parse_domain(DOMAIN, "d.pddl").unwrap();
    let p = parse_problem(PROBLEM, "p.pddl", &d).unwrap();
    assert_eq!(ground(&d, &p).unwrap().actions.len(), 9);
    let distinct =
        ground_with(&d, &p, &GroundConfig { distinct_objects: true, goal_relevance: false, sort_by_name: false })
            .unwrap();
    assert_eq!(distinct.actions.len(), 6);
    assert!(distinct.actions.iter().all(|a| a.args[0] != a.args[1]));
    // A goal only a repeating instance reaches is unreachable under the filter.
    let p2 = parse_problem(PROBLEM.replace("(done)))", "(at x x)))").as_str(), "p2.pddl", &d).unwrap();
    assert!(!ground(&d, &p2).unwrap().goal_unreachable);
    assert!(
        ground_with(&d, &p2, &GroundConfig { distinct_objects: true, goal_relevance: false, sort_by_name: false })
            .unwrap()
            .goal_unreachable
    );
}

fn plans(seed: Option<u64>) -> Vec<Vec<u32>> {
    let d = parse_domain(DOMAIN, "d.pddl").unwrap();
    let p = parse_problem(PROBLEM, "p.pddl", &d).unwrap();
    let space = Space::new(
        ground_with(&d, &p, &GroundConfig { distinct_objects: true, goal_relevance: false, sort_by_name: false })
            .unwrap(),
    );
    let h = heuristic::make(HeuristicKind::GoalCount, &space).unwrap();
    let mut stream = PlanStream::new(&space, h, 6, Limits::default());
    if let Some(s) = seed {
        stream = stream.with_random_ties(s);
    }
    let mut out = Vec::new();
    while let StreamItem::Plan(plan) = stream.next_plan() {
        out.push(plan.actions);
    }
    out
}

#[test]
fn random_ties_reorder_equal_plans_deterministically() {
    let fifo = plans(None);
    assert_eq!(fifo.len(), 6, "every one-step plan ties");
    assert_eq!(plans(Some(7)), plans(Some(7)));
    let mut orders: Vec<Vec<Vec<u32>>> = (0..8).map(|s| plans(Some(s))).collect();
    let mut f = fifo.clone();
    f.sort();
    for o in &orders {
        let mut sorted = o.clone();
        sorted.sort();
        assert_eq!(sorted, f, "the same plans, in another order");
    }
    orders.sort();
    orders.dedup();
    assert!(orders.len() > 1, "seeds give different orders");
}
