//! Heuristic values on hand-checked tasks, and admissibility / consistency / dead-end
//! soundness against exact distances over whole (small) state spaces.

use super::*;
use crate::axioms::AxiomScratch;
use crate::state::StateRegistry;
use crate::testutil::{BLOCKS, BLOCKS_DERIVED, BLOCKS3, BLOCKS3_DERIVED, space};

/// get-p: a -> p; get-q1: p -> q1; get-q2: p -> q2; shortcut: a -> q1, r. Goal q1, q2.
/// By hand: hmax 2, hadd 1 + 2 = 3, hFF 3 (shortcut, get-p, get-q2), LM-cut 3, h* 3.
const DIAMOND: &str = r#"
(define (domain diamond)
  (:predicates (a) (p) (q1) (q2) (r))
  (:action get-p :parameters () :precondition (a) :effect (p))
  (:action get-q1 :parameters () :precondition (p) :effect (q1))
  (:action get-q2 :parameters () :precondition (p) :effect (q2))
  (:action shortcut :parameters () :precondition (a) :effect (and (q1) (r))))
"#;
const DIAMOND_PROBLEM: &str = "(define (problem d) (:domain diamond) (:init (a)) (:goal (and (q1) (q2))))";

fn h0(space: &Space, kind: HeuristicKind) -> (Option<u32>, Vec<u32>) {
    let mut h = make(kind, space).unwrap();
    let mut scratch = AxiomScratch::default();
    let init = space.initial_state(&mut scratch);
    let mut pref = Vec::new();
    let v = h.evaluate(space, &init, &mut pref);
    (v, pref)
}

fn action_names(space: &Space, ids: &[u32]) -> Vec<String> {
    ids.iter().map(|&a| space.task.actions[a as usize].name.clone()).collect()
}

#[test]
fn hand_computed_values_on_the_diamond() {
    let s = space(DIAMOND, DIAMOND_PROBLEM);
    assert_eq!(h0(&s, HeuristicKind::Max).0, Some(2));
    assert_eq!(h0(&s, HeuristicKind::Add).0, Some(3));
    assert_eq!(h0(&s, HeuristicKind::LmCut).0, Some(3));
    assert_eq!(h0(&s, HeuristicKind::GoalCount).0, Some(2));
    assert_eq!(h0(&s, HeuristicKind::Blind).0, Some(1));
    let (ff, pref) = h0(&s, HeuristicKind::Ff);
    assert_eq!(ff, Some(3));
    // Preferred: the relaxed plan's actions applicable now (get-q2 needs p first).
    assert_eq!(action_names(&s, &pref), ["(get-p)", "(shortcut)"]);
}

#[test]
fn zero_cost_achievers_are_in_the_relaxed_plan_and_preferred() {
    // `fetch` is free but not yet applied: the relaxed plan needs it, so it is preferred, and
    // `use` (whose precondition only `fetch` gives) is not.
    let d = r#"(define (domain z) (:requirements :action-costs) (:predicates (home) (tool) (done))
      (:functions (total-cost) - number)
      (:action fetch :parameters () :precondition (home) :effect (tool))
      (:action use :parameters () :precondition (tool) :effect (and (done) (increase (total-cost) 1))))"#;
    let p = "(define (problem z) (:domain z) (:init (home)) (:goal (done)) (:metric minimize (total-cost)))";
    let s = space(d, p);
    let (ff, pref) = h0(&s, HeuristicKind::Ff);
    assert_eq!(ff, Some(1));
    assert_eq!(action_names(&s, &pref), ["(fetch)"]);
}

#[test]
fn negative_preconditions_need_their_deleters() {
    // `done` requires (not (locked)); only `unlock` deletes locked.
    let d = r#"(define (domain n) (:requirements :negative-preconditions) (:predicates (locked) (key) (done))
      (:action take-key :parameters () :precondition () :effect (key))
      (:action unlock :parameters () :precondition (key) :effect (not (locked)))
      (:action finish :parameters () :precondition (not (locked)) :effect (done)))"#;
    let p = "(define (problem n) (:domain n) (:init (locked)) (:goal (done)))";
    let s = space(d, p);
    assert_eq!(h0(&s, HeuristicKind::Max).0, Some(3));
    assert_eq!(h0(&s, HeuristicKind::Ff).0, Some(3));
    assert_eq!(h0(&s, HeuristicKind::LmCut).0, Some(3));
}

#[test]
fn relaxed_axioms_inform_hff_through_negated_derived_conditions() {
    // clear(x) is derived from the absence of on(_, x): the relaxation must see that
    // unstacking c is needed before a can be picked up.
    let s = space(BLOCKS_DERIVED, BLOCKS3_DERIVED);
    let strips = space(BLOCKS, BLOCKS3);
    let (h_derived, _) = h0(&s, HeuristicKind::Max);
    let (h_strips, _) = h0(&strips, HeuristicKind::Max);
    assert!(h_derived.unwrap() >= 3, "hmax {h_derived:?}");
    assert_eq!(h_derived, h_strips);
    // LM-cut runs on the same relaxation (axioms as free operators), so it sees it too.
    let (lm_derived, _) = h0(&s, HeuristicKind::LmCut);
    assert!(lm_derived >= h_derived, "lmcut {lm_derived:?} below hmax {h_derived:?}");
    assert_eq!(lm_derived, h0(&strips, HeuristicKind::LmCut).0);
}

#[test]
fn a_relaxed_unreachable_goal_is_a_dead_end() {
    let d = "(define (domain u) (:predicates (p) (q)) (:action a :parameters () :precondition (p) :effect (q)))";
    let p = "(define (problem u) (:domain u) (:init) (:goal (q)))";
    let s = space(d, p);
    for k in [HeuristicKind::Max, HeuristicKind::Add, HeuristicKind::Ff, HeuristicKind::LmCut] {
        assert_eq!(h0(&s, k).0, None, "{k}");
    }
}

/// Every state reachable from the initial one, the edges between them, and exact goal
/// distances (u32::MAX when the goal is unreachable).
fn explicit_space(space: &Space) -> (Vec<Vec<u64>>, Vec<Vec<u32>>, Vec<u32>) {
    let mut scratch = AxiomScratch::default();
    let mut reg = StateRegistry::new(space.layout);
    let init = space.initial_state(&mut scratch);
    reg.insert(&init);
    let mut edges: Vec<Vec<u32>> = Vec::new();
    let mut applicable = Vec::new();
    let mut succ = Vec::new();
    let mut i = 0;
    while i < reg.len() {
        let bits = reg.get(i as u32).to_vec();
        space.applicable(&bits, &mut applicable);
        let mut out = Vec::new();
        for &a in &applicable {
            space.apply(&bits, a, &mut succ, &mut scratch);
            out.push(reg.insert(&succ).0);
        }
        edges.push(out);
        i += 1;
    }
    let states: Vec<Vec<u64>> = (0..reg.len() as u32).map(|s| reg.get(s).to_vec()).collect();
    let mut dist = vec![u32::MAX; states.len()];
    let mut rev: Vec<Vec<u32>> = vec![Vec::new(); states.len()];
    for (s, out) in edges.iter().enumerate() {
        for &t in out {
            rev[t as usize].push(s as u32);
        }
    }
    let mut queue = std::collections::VecDeque::new();
    for (s, bits) in states.iter().enumerate() {
        if space.is_goal(bits) {
            dist[s] = 0;
            queue.push_back(s as u32);
        }
    }
    while let Some(t) = queue.pop_front() {
        for &s in &rev[t as usize] {
            if dist[s as usize] == u32::MAX {
                dist[s as usize] = dist[t as usize] + 1;
                queue.push_back(s);
            }
        }
    }
    (states, edges, dist)
}

fn check_against_exact(space: &Space, kinds: &[HeuristicKind]) {
    let (states, edges, dist) = explicit_space(space);
    assert!(states.len() > 10, "the test space should not be trivial: {} states", states.len());
    for &k in kinds {
        let mut h = make(k, space).unwrap();
        let mut pref = Vec::new();
        let values: Vec<Option<u32>> = states.iter().map(|s| h.evaluate(space, s, &mut pref)).collect();
        for (s, v) in values.iter().enumerate() {
            match v {
                None => assert_eq!(dist[s], u32::MAX, "{k} calls a solvable state a dead end"),
                Some(v) => {
                    if k.is_admissible() {
                        assert!(*v <= dist[s], "{k} overestimates: {v} > {}", dist[s]);
                    }
                    assert_eq!(*v == 0, dist[s] == 0, "{k}: h = 0 exactly at goal states");
                }
            }
        }
        if matches!(k, HeuristicKind::Max | HeuristicKind::Blind) {
            for (s, out) in edges.iter().enumerate() {
                for &t in out {
                    if let (Some(a), Some(b)) = (values[s], values[t as usize]) {
                        assert!(a <= b + 1, "{k} is inconsistent on an edge: {a} > {b} + 1");
                    }
                }
            }
        }
    }
}

/// The incremental LM-cut gives what LM-cut by the book gives (hmax recomputed from scratch
/// for every cut, the same precondition choice) in every state.
fn check_lmcut_against_reference(space: &Space) {
    let (states, _, _) = explicit_space(space);
    let rt = super::relaxed::RelaxedTask::new(&space.task);
    let mut lm = super::lmcut::LmCut::new(&rt);
    for bits in &states {
        assert_eq!(lm.evaluate(&rt, bits), super::lmcut::reference::lmcut(&rt, bits));
    }
}

#[test]
fn incremental_lmcut_equals_lmcut_by_the_book() {
    check_lmcut_against_reference(&space(BLOCKS, BLOCKS3));
    check_lmcut_against_reference(&space(BLOCKS_DERIVED, BLOCKS3_DERIVED));
    let d = include_str!("../../../../examples/balance/domain.pddl");
    let p = include_str!("../../../../examples/balance/problem.pddl");
    check_lmcut_against_reference(&space(d, p));
}

#[test]
fn admissible_and_sound_on_the_whole_strips_space() {
    use HeuristicKind::*;
    check_against_exact(&space(BLOCKS, BLOCKS3), &[Blind, GoalCount, Max, Add, Ff, LmCut]);
}

#[test]
fn admissible_and_sound_on_the_whole_derived_space() {
    use HeuristicKind::*;
    check_against_exact(&space(BLOCKS_DERIVED, BLOCKS3_DERIVED), &[Blind, GoalCount, Max, Add, Ff, LmCut]);
}

#[test]
fn admissible_and_sound_with_counts_and_recursion() {
    use HeuristicKind::*;
    let d = include_str!("../../../../examples/balance/domain.pddl");
    let p = include_str!("../../../../examples/balance/problem.pddl");
    check_against_exact(&space(d, p), &[Blind, GoalCount, Max, Add, Ff, LmCut]);
}
