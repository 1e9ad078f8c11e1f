//! Helpers shared by the crate's tests.

use crate::search::Space;
use crate::{ground, pddl};

/// Parses and grounds a domain and problem given as text.
pub fn space(domain: &str, problem: &str) -> Space {
    let d = pddl::parse_domain(domain, "domain.pddl").unwrap_or_else(|e| panic!("{e}"));
    let p = pddl::parse_problem(problem, "problem.pddl", &d).unwrap_or_else(|e| panic!("{e}"));
    Space::new(ground(&d, &p).unwrap())
}

/// STRIPS Blocksworld (4 operators), untyped.
pub const BLOCKS: &str = r#"
(define (domain blocks)
  (:requirements :strips)
  (:predicates (on ?x ?y) (ontable ?x) (clear ?x) (handempty) (holding ?x))
  (:action pick-up :parameters (?x)
    :precondition (and (clear ?x) (ontable ?x) (handempty))
    :effect (and (not (ontable ?x)) (not (clear ?x)) (not (handempty)) (holding ?x)))
  (:action put-down :parameters (?x)
    :precondition (holding ?x)
    :effect (and (not (holding ?x)) (clear ?x) (handempty) (ontable ?x)))
  (:action stack :parameters (?x ?y)
    :precondition (and (holding ?x) (clear ?y))
    :effect (and (not (holding ?x)) (not (clear ?y)) (clear ?x) (handempty) (on ?x ?y)))
  (:action unstack :parameters (?x ?y)
    :precondition (and (on ?x ?y) (clear ?x) (handempty))
    :effect (and (holding ?x) (clear ?y) (not (clear ?x)) (not (handempty)) (not (on ?x ?y)))))
"#;

/// The same world with Clear derived (and Holding-aware), as the paper's oracle Blocks model.
pub const BLOCKS_DERIVED: &str = r#"
(define (domain blocks-derived)
  (:requirements :strips :negative-preconditions :equality :derived-predicates)
  (:predicates (on ?x ?y) (ontable ?x) (handempty) (holding ?x) (clear ?x))
  (:derived (clear ?x) (and (not (holding ?x)) (not (exists (?y) (on ?y ?x)))))
  (:action pick-up :parameters (?x)
    :precondition (and (clear ?x) (ontable ?x) (handempty))
    :effect (and (not (ontable ?x)) (not (handempty)) (holding ?x)))
  (:action put-down :parameters (?x)
    :precondition (holding ?x)
    :effect (and (not (holding ?x)) (handempty) (ontable ?x)))
  (:action stack :parameters (?x ?y)
    :precondition (and (holding ?x) (clear ?y) (not (= ?x ?y)))
    :effect (and (not (holding ?x)) (handempty) (on ?x ?y)))
  (:action unstack :parameters (?x ?y)
    :precondition (and (on ?x ?y) (clear ?x) (handempty))
    :effect (and (holding ?x) (not (handempty)) (not (on ?x ?y)))))
"#;

/// Three blocks: c on a, a and b on the table; goal a tower a-b-c.
pub const BLOCKS3: &str = r#"
(define (problem b3) (:domain blocks)
  (:objects a b c)
  (:init (clear c) (on c a) (ontable a) (clear b) (ontable b) (handempty))
  (:goal (and (on a b) (on b c))))
"#;

/// As BLOCKS3 without `clear` facts, for the derived domain.
pub const BLOCKS3_DERIVED: &str = r#"
(define (problem b3) (:domain blocks-derived)
  (:objects a b c)
  (:init (on c a) (ontable a) (ontable b) (handempty))
  (:goal (and (on a b) (on b c))))
"#;
