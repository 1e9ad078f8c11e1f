//! Reader/writer tests: round trips, refusals of unsupported PDDL, and error positions.

use proptest::prelude::*;

use super::*;

pub(crate) const TYPED: &str = r#"
(define (domain Typed)
  (:requirements :strips :typing :negative-preconditions :equality :derived-predicates
                 :existential-preconditions :universal-preconditions :disjunctive-preconditions)
  (:types block table - object small - block)
  (:constants tbl - table)
  (:predicates (on ?x - block ?y - block) (ontable ?x - block ?t - table) (holding ?x - block)
               (handempty) (clear ?x - block) (tall) (marked ?x - small))
  (:derived (clear ?x - block) (and (not (holding ?x)) (not (exists (?y - block) (on ?y ?x)))))
  (:derived (tall) (exists (?a - block ?b - block ?c - block) (and (on ?a ?b) (on ?b ?c))))
  (:derived (allmarked) (forall (?s - small) (imply (clear ?s) (marked ?s))))
  (:derived (few) (<= (count (?b - block) (ontable ?b tbl)) 2))
  ;; vispred: skill Grab ?x
  (:action pick
    :parameters (?x - block)
    :precondition (and (clear ?x) (ontable ?x tbl) (handempty))
    :effect (and (holding ?x) (not (ontable ?x tbl)) (not (handempty))))
  (:action stack
    :parameters (?x - block ?y - block)
    :precondition (and (holding ?x) (clear ?y) (not (= ?x ?y)))
    :effect (and (on ?x ?y) (handempty) (not (holding ?x))))
  (:action unstack
    :parameters (?x - block ?y - block)
    :precondition (and (on ?x ?y) (clear ?x) (handempty))
    :effect (and (holding ?x) (not (on ?x ?y)) (not (handempty))))
  (:action drop
    :parameters (?x - block)
    :precondition (or (holding ?x) (and (tall) (not (few))))
    :effect (and (ontable ?x tbl) (handempty) (not (holding ?x)))))
"#;

pub(crate) const TYPED_PROBLEM: &str = r#"
(define (problem three) (:domain typed)
  (:objects a b - block c - small)
  (:init (ontable a tbl) (ontable b tbl) (ontable c tbl) (handempty))
  (:goal (and (on a b) (on b c) (not (holding c)))))
"#;

#[test]
fn write_then_read_gives_the_same_domain_and_problem() {
    let d = parse_domain(TYPED, "typed.pddl").unwrap();
    let p = parse_problem(TYPED_PROBLEM, "p.pddl", &d).unwrap();
    let d_text = write_domain(&d);
    let d2 = parse_domain(&d_text, "written.pddl").unwrap_or_else(|e| panic!("{e}\n{d_text}"));
    assert_eq!(d, d2, "domain round trip\n{d_text}");
    let p_text = write_problem(&p, &d);
    let p2 = parse_problem(&p_text, "written-p.pddl", &d2).unwrap();
    assert_eq!(p, p2, "problem round trip\n{p_text}");
    // Writing again is a fixed point.
    assert_eq!(write_domain(&d2), d_text);
}

#[test]
fn reads_the_skill_pragma_and_defaults_to_the_action_itself() {
    let d = parse_domain(TYPED, "typed.pddl").unwrap();
    assert_eq!(d.hlas[0].skill.name, "Grab");
    assert_eq!(d.hlas[0].skill.args, vec![0]);
    assert_eq!(d.hlas[1].skill.name, "stack");
    assert_eq!(d.hlas[1].skill.args, vec![0, 1]);
    assert!(d.constants.get("TBL").is_some(), "names are case-insensitive");
    assert!(d.types.is_subtype(d.types.get("small").unwrap(), d.types.get("block").unwrap()));
}

#[test]
fn refuses_what_it_does_not_support_with_positions() {
    let cases: &[(&str, &str)] = &[
        (
            "(define (domain d) (:requirements :strips :numeric-fluents))",
            "d.pddl:1:43: unsupported: requirement `:numeric-fluents`",
        ),
        ("(define (domain d) (:functions (f) - object))", "d.pddl:1:38: unsupported: functions of type `object`"),
        (
            "(define (domain d) (:functions (fuel)) (:predicates (p))\n (:action a :parameters () :effect (increase (fuel) 1)))",
            "d.pddl:2:36: unsupported: numeric effects",
        ),
        (
            "(define (domain d) (:functions (total-cost)) (:predicates (p))\n (:action a :parameters () :effect (increase (total-cost) -2)))",
            "d.pddl:2:59: action costs are non-negative integers, found `-2`",
        ),
        (
            "(define (domain d) (:functions (total-cost)) (:predicates (p))\n (:action a :parameters () :effect (increase (total-cost) (len))))",
            "d.pddl:2:59: unknown function `len` (declare it in `:functions`)",
        ),
        (
            "(define (domain d) (:functions (total-cost)) (:predicates (p) (q))\n (:action a :parameters () :precondition (p)\n  :effect (when (p) (increase (total-cost) 1))))",
            "d.pddl:3:21: unsupported: `total-cost` increases under `when` or `forall`",
        ),
        (
            "(define (domain d) (:predicates (p) (q))\n (:action a :parameters () :precondition (p)\n  :effect (when (p))))",
            "d.pddl:3:11: expected `(when CONDITION EFFECT)`",
        ),
        (
            "(define (domain d) (:types a b) (:predicates (p ?x - (either a b)))\n (:action a :parameters (?x - (either a b)) :effect (p ?x)))",
            "d.pddl:2:31: unsupported: `either` types here (they are read in predicate declarations only)",
        ),
        (
            "(define (domain d) (:types a b) (:predicates (p ?x - (either))))",
            "d.pddl:1:54: expected `(either TYPE TYPE ...)`",
        ),
        (
            "(define (domain d) (:predicates (p ?x))\n (:action a :parameters (?x) :precondition (p ?x) :effect (forall () (p ?x))))",
            "d.pddl:2:67: `forall` needs at least one variable",
        ),
        (
            "(define (domain d) (:predicates (p ?x))\n (:action a :parameters (?x) :precondition (p ?x) :effect (forall (?y) (p ?z))))",
            "d.pddl:2:75: unbound variable ?z",
        ),
        ("(define (domain d) (:durative-action a))", "d.pddl:1:20: unsupported: `:durative-action`"),
    ];
    for (text, want) in cases {
        let e = parse_domain(text, "d.pddl").unwrap_err().to_string();
        assert_eq!(&e, want);
    }
}

const COSTS: &str = r#"
(define (domain roads)
  (:requirements :typing :action-costs)
  (:types place)
  (:predicates (at ?p - place) (road ?a ?b - place) (visited ?p - place))
  (:functions (total-cost) - number (len ?a ?b - place) - number)
  (:action drive
    :parameters (?a ?b - place)
    :precondition (and (at ?a) (road ?a ?b))
    :effect (and (at ?b) (visited ?b) (not (at ?a)) (increase (total-cost) (len ?a ?b))))
  (:action teleport
    :parameters (?a ?b - place)
    :precondition (at ?a)
    :effect (and (at ?b) (visited ?b) (not (at ?a)) (increase (total-cost) 10)))
  (:action wait :parameters () :precondition (and) :effect (and)))
"#;

const COSTS_PROBLEM: &str = r#"
(define (problem trip) (:domain roads)
  (:objects a b c - place)
  (:init (at a) (road a b) (road b c) (road a c)
         (= (len a b) 2) (= (len b c) 3) (= (len a c) 7) (= (total-cost) 0))
  (:goal (visited c))
  (:metric minimize (total-cost)))
"#;

#[test]
fn action_costs_are_read_grounded_and_written_back() {
    let d = parse_domain(COSTS, "roads.pddl").unwrap();
    let p = parse_problem(COSTS_PROBLEM, "trip.pddl", &d).unwrap();
    assert!(p.metric);
    assert_eq!(p.function_values.len(), 3);
    let task = crate::ground(&d, &p).unwrap();
    let cost = |name: &str| task.actions.iter().find(|a| a.name == name).map(|a| a.cost);
    assert_eq!(cost("(drive a b)"), Some(2));
    assert_eq!(cost("(drive a c)"), Some(7));
    assert_eq!(cost("(teleport b a)"), Some(10));
    assert_eq!(cost("(wait)"), Some(0), "no increase: free under the metric");
    // Round trip, domain and problem.
    let d_text = write_domain(&d);
    let d2 = parse_domain(&d_text, "w.pddl").unwrap_or_else(|e| panic!("{e}\n{d_text}"));
    assert_eq!(d, d2, "{d_text}");
    let p_text = write_problem(&p, &d);
    assert_eq!(parse_problem(&p_text, "wp.pddl", &d2).unwrap(), p, "{p_text}");
    // Without the metric every action costs 1, as in Fast Downward.
    let unit = parse_problem(&COSTS_PROBLEM.replace("(:metric minimize (total-cost))", ""), "u.pddl", &d).unwrap();
    assert!(crate::ground(&d, &unit).unwrap().actions.iter().all(|a| a.cost == 1));
    // A function value the problem lacks is named when an action needs it.
    let missing = parse_problem(&COSTS_PROBLEM.replace("(= (len b c) 3)", ""), "m.pddl", &d).unwrap();
    let e = crate::ground(&d, &missing).unwrap_err().to_string();
    assert!(e.contains("no value for (len b c)") && e.contains("drive"), "{e}");
    // Metrics other than minimising total-cost are refused.
    let max = COSTS_PROBLEM.replace("minimize", "maximize");
    let e = parse_problem(&max, "x.pddl", &d).unwrap_err().to_string();
    assert!(e.contains("unsupported: metrics other than `minimize (total-cost)`"), "{e}");
}

/// Lights in rooms (miconic/briefcase style): `go` moves the carried items with the robot
/// (`forall` + `when`), `switch` toggles by condition, and storage's `either` predicate type.
const COND: &str = r#"
(define (domain lights)
  (:requirements :typing :conditional-effects :action-costs)
  (:types room item - object lamp - item)
  (:predicates (at ?r - room) (item-at ?i - item ?r - room) (carried ?i - item) (on ?l - lamp)
               (in ?x - (either lamp room) ?r - room))
  (:functions (total-cost) - number)
  (:action go
    :parameters (?from ?to - room)
    :precondition (and (at ?from) (not (= ?from ?to)))
    :effect (and (at ?to) (not (at ?from)) (increase (total-cost) 2)
                 (forall (?i - item) (when (carried ?i) (and (item-at ?i ?to) (not (item-at ?i ?from)))))))
  (:action take
    :parameters (?i - item ?r - room)
    :precondition (and (at ?r) (item-at ?i ?r))
    :effect (and (carried ?i) (increase (total-cost) 1)))
  (:action switch
    :parameters (?l - lamp ?r - room)
    :precondition (and (at ?r) (item-at ?l ?r))
    :effect (and (when (on ?l) (not (on ?l))) (when (not (on ?l)) (on ?l)) (increase (total-cost) 1))))
"#;

const COND_PROBLEM: &str = r#"
(define (problem move-lamp) (:domain lights)
  (:objects r1 r2 - room l1 l2 - lamp)
  (:init (at r1) (item-at l1 r1) (item-at l2 r1) (on l2) (in l1 r1))
  (:goal (and (item-at l1 r2) (on l1) (not (on l2))))
  (:metric minimize (total-cost)))
"#;

#[test]
fn conditional_effects_are_read_grounded_planned_and_written_back() {
    let d = parse_domain(COND, "lights.pddl").unwrap();
    let p = parse_problem(COND_PROBLEM, "move.pddl", &d).unwrap();
    let go = &d.hlas[0];
    assert_eq!((go.effects.len(), go.effects[0].vars.len(), go.vars.len()), (1, 1, 3));
    assert_eq!(d.hlas[2].effects.len(), 2);
    // `(either lamp room)` reads as their common ancestor.
    let in_pred = d.predicates.pred(d.predicates.get("in").unwrap());
    assert_eq!(in_pred.params[0], vispred_core::TypeId::OBJECT);
    let task = crate::ground(&d, &p).unwrap();
    let go_r1_r2 = task.actions.iter().find(|a| a.name == "(go r1 r2)").unwrap();
    assert_eq!(go_r1_r2.effects.len(), 2, "one effect per item that can be carried: {go_r1_r2:?}");
    let space = crate::Space::new(task);
    let mut h = crate::heuristic::make(crate::HeuristicKind::Max, &space).unwrap();
    let (outcome, _) = crate::search::search(&space, crate::SearchKind::Astar, h.as_mut(), &crate::Limits::default());
    let crate::Outcome::Solved(plan) = outcome else { panic!("{outcome:?}") };
    // take l1, switch l1 on, switch l2 off, go: 1 + 1 + 1 + 2.
    assert_eq!(plan.cost, 5);
    let e = crate::heuristic::make(crate::HeuristicKind::LmCut, &space).err().unwrap().to_string();
    assert!(e.contains("does not support conditional effects"), "{e}");
    let d_text = write_domain(&d);
    let d2 = parse_domain(&d_text, "w.pddl").unwrap_or_else(|e| panic!("{e}\n{d_text}"));
    assert_eq!(d.hlas, d2.hlas, "{d_text}");
    assert!(
        d_text.contains(":conditional-effects") && d_text.contains("(forall (?i - item) (when (carried ?i)"),
        "{d_text}"
    );
}

#[test]
fn reports_mistakes_with_positions() {
    let cases: &[(&str, &str)] = &[
        ("(define (domain d) (:predicates (p ?x))", "d.pddl:1:1: unclosed `(`"),
        ("(define (problem d))", "d.pddl:1:9: expected `(domain NAME)` (this is a problem file)"),
        (
            "(define (domain d) (:predicates (p ?x)) (:action a :parameters (?x) :precondition (q ?x)))",
            "d.pddl:1:84: unknown predicate `q`",
        ),
        (
            "(define (domain d) (:predicates (p ?x)) (:action a :parameters (?x) :precondition (p ?x ?x)))",
            "d.pddl:1:83: `p` takes 1 argument(s), found 2",
        ),
        (
            "(define (domain d) (:predicates (p ?x)) (:action a :parameters (?x) :precondition (p ?y)))",
            "d.pddl:1:86: unbound variable ?y",
        ),
        (
            "(define (domain d) (:types a b) (:predicates (p ?x - a)) (:derived (p ?x - b) (p ?x)))",
            "d.pddl:1:68: derived predicate `p` does not match its declaration",
        ),
        (
            "(define (domain d) (:predicates (p) (q)) (:derived (p) (not (q))) (:derived (q) (p)))",
            "derived predicates are not stratifiable: p -(negated)-> q -> p",
        ),
        (
            "(define (domain d) (:predicates (p) (q)) (:derived (q) (p)) (:action a :parameters () :effect (q)))",
            "d.pddl:1:95: derived predicate `q` cannot appear in an effect",
        ),
    ];
    for (text, want) in cases {
        let e = parse_domain(text, "d.pddl").unwrap_err().to_string();
        assert!(e.contains(want), "{text}\n got: {e}\nwant: {want}");
    }
}

#[test]
fn problem_errors_name_the_problem_file() {
    let d = parse_domain(TYPED, "typed.pddl").unwrap();
    let cases: &[(&str, &str)] = &[
        (
            "(define (problem p) (:domain typed) (:objects a - block) (:init (on a z)) (:goal (handempty)))",
            "p.pddl:1:71: unknown object or constant `z`",
        ),
        (
            "(define (problem p) (:domain typed) (:objects a - block) (:init (clear a)) (:goal (handempty)))",
            "p.pddl:1:65: derived predicate `clear` cannot appear in `:init`",
        ),
        (
            "(define (problem p) (:domain typed) (:objects a - block) (:init (marked a)) (:goal (handempty)))",
            "p.pddl:1:73: object `a` has type `block`, but argument 1 of `marked` needs `small`",
        ),
        (
            "(define (problem p) (:domain typed) (:objects a - blok) (:init) (:goal (handempty)))",
            "p.pddl:1:51: unknown type `blok`",
        ),
        (
            "(define (problem p) (:domain typed) (:init (= (f) 1)) (:goal (handempty)))",
            "p.pddl:1:47: unknown function `f`",
        ),
        (
            "(define (problem p) (:domain typed) (:init) (:goal (handempty)) (:metric minimize (total-cost)))",
            "p.pddl:1:65: `:metric minimize (total-cost)`, but the domain has no action costs",
        ),
        ("(define (problem p) (:domain typed) (:init))", "the problem has no `:goal`"),
    ];
    for (text, want) in cases {
        let e = parse_problem(text, "p.pddl", &d).unwrap_err().to_string();
        assert!(e.contains(want), "{text}\n got: {e}\nwant: {want}");
    }
}

#[test]
fn untyped_domains_with_duplicate_declaration_names_read() {
    // IPC logistics declares `(in ?obj ?obj)`; names in declarations are documentation.
    let d = parse_domain("(define (domain l) (:predicates (in ?obj ?obj)))", "l.pddl").unwrap();
    assert_eq!(d.predicates.pred(d.predicates.get("in").unwrap()).arity(), 2);
    assert!(d.types.is_untyped());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn the_reader_never_panics_on_arbitrary_text(s in "\\PC{0,200}") {
        let _ = parse_domain(&s, "fuzz.pddl");
        if let Ok(d) = parse_domain(TYPED, "typed.pddl") {
            let _ = parse_problem(&s, "fuzz.pddl", &d);
        }
    }

    #[test]
    fn the_reader_never_panics_on_mangled_pddl(base in 0usize..3,
                                                cuts in proptest::collection::vec((0usize..2000, 0usize..12), 1..6),
                                                inserts in proptest::collection::vec((0usize..2000, "[()?a-z :=-]{1,4}"), 0..4)) {
        // Typed STRIPS with derived predicates, action costs, conditional effects.
        let (domain, problem) = [(TYPED, TYPED_PROBLEM), (COSTS, COSTS_PROBLEM), (COND, COND_PROBLEM)][base];
        let mut text: Vec<char> = domain.chars().collect();
        for (at, len) in cuts {
            let at = at % text.len();
            let end = (at + len).min(text.len());
            text.drain(at..end);
        }
        for (at, s) in inserts {
            let at = at % (text.len() + 1);
            for (i, c) in s.chars().enumerate() {
                text.insert(at + i, c);
            }
        }
        let text: String = text.into_iter().collect();
        if let Ok(d) = parse_domain(&text, "mangled.pddl") {
            // Whatever reads must also write and read back.
            let again = parse_domain(&write_domain(&d), "rewritten.pddl");
            prop_assert!(again.is_ok(), "{:?}", again.err());
            // And whatever reads can be grounded and searched without a panic.
            if let Ok(p) = parse_problem(problem, "p.pddl", &d)
                && let Ok(task) = crate::ground(&d, &p)
            {
                let space = crate::Space::new(task);
                for kind in [crate::HeuristicKind::Ff, crate::HeuristicKind::Max] {
                    let mut h = crate::heuristic::make(kind, &space).unwrap();
                    let limits = crate::Limits { deadline: None, max_expansions: Some(200) };
                    let _ = crate::search::search(&space, crate::SearchKind::LazyGbfs, h.as_mut(), &limits);
                }
            }
        }
    }
}
