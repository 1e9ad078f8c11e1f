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
            "(define (domain d) (:requirements :strips :action-costs))",
            "d.pddl:1:43: unsupported: requirement `:action-costs`",
        ),
        ("(define (domain d) (:functions (f)))", "d.pddl:1:20: unsupported: `:functions`"),
        (
            "(define (domain d) (:predicates (p) (q))\n (:action a :parameters () :precondition (p)\n  :effect (when (p) (q))))",
            "d.pddl:3:11: unsupported: conditional effects (`when`)",
        ),
        (
            "(define (domain d) (:types a b) (:predicates (p ?x - (either a b))))",
            "d.pddl:1:54: unsupported: `either` types",
        ),
        (
            "(define (domain d) (:predicates (p ?x))\n (:action a :parameters (?x) :precondition (p ?x) :effect (forall (?y) (p ?y))))",
            "d.pddl:2:59: unsupported: universal effects (`forall`)",
        ),
        ("(define (domain d) (:durative-action a))", "d.pddl:1:20: unsupported: `:durative-action`"),
    ];
    for (text, want) in cases {
        let e = parse_domain(text, "d.pddl").unwrap_err().to_string();
        assert_eq!(&e, want);
    }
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
        ("(define (problem p) (:domain typed) (:init (= (f) 1)) (:goal (handempty)))", "unsupported: numeric fluents"),
        (
            "(define (problem p) (:domain typed) (:init) (:goal (handempty)) (:metric minimize (total-cost)))",
            "unsupported: `:metric`",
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
    fn the_reader_never_panics_on_mangled_pddl(cuts in proptest::collection::vec((0usize..2000, 0usize..12), 1..6),
                                                inserts in proptest::collection::vec((0usize..2000, "[()?a-z :=-]{1,4}"), 0..4)) {
        let mut text: Vec<char> = TYPED.chars().collect();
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
            if let Ok(p) = parse_problem(TYPED_PROBLEM, "p.pddl", &d)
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
