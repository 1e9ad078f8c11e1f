//! Truth values on hand-made gate states: every row filled on every state, updates limited
//! to a subset and its dependencies, and candidates that cannot be evaluated made invalid
//! with their reason, alone.

use super::*;
use crate::testkit::{COLOUR, Gates, IS_OPEN, Kit, LOCKED, UNLOCKED, gate, gate_records};
use vispred_core::ObjectId;

/// The gates for which `feature` is set in state `s`.
fn gates_with(kit: &Kit, s: StateIx, feature: &str, set: bool) -> Vec<ObjectId> {
    let st = kit.data.state(s);
    (0..2).map(gate).filter(|&g| (st.get(g, feature).unwrap() > 0.5) == set).collect()
}

fn args(truths: &Truths, c: CandId, s: StateIx) -> Vec<ObjectId> {
    truths.atoms(c, s).iter().map(|a| a.args.get(0)).collect()
}

fn evaluated(truths: &Truths, c: CandId) -> usize {
    truths.rows[c as usize].evaluated()
}

/// The derived negation of `Locked`.
fn not_locked(kit: &mut Kit) -> CandId {
    let rule = "(:derived (NotLocked ?g - gate) (not (Locked ?g)))".to_string();
    let gate_ty = kit.env.gate_type();
    kit.add("NotLocked", vec![gate_ty], Template::Derived { rule, deps: vec![LOCKED] })
}

#[test]
fn update_fills_every_row_on_every_state() {
    let kit = gate_records();
    // A and A' (g0 opened), B and B', C, C after Unlock g1, and after Open g1.
    assert_eq!(kit.data.num_states(), 7);
    for s in 0..7 {
        assert_eq!(args(&kit.truths, IS_OPEN, s), gates_with(&kit, s, "open", true), "IsOpen in {s}");
        assert_eq!(args(&kit.truths, LOCKED, s), gates_with(&kit, s, "locked", true), "Locked in {s}");
        assert_eq!(args(&kit.truths, UNLOCKED, s), gates_with(&kit, s, "locked", false), "Unlocked in {s}");
        assert_eq!(args(&kit.truths, COLOUR, s), gates_with(&kit, s, "colour", true), "Colour in {s}");
    }
    assert!((0..4).all(|c| kit.truths.is_valid(c) && evaluated(&kit.truths, c) == 7));
    // State A: g1 locked, g0 of colour 0.8; its atoms over a set, sorted by candidate.
    let atoms = kit.truths.state_atoms(&[LOCKED, COLOUR], 0);
    assert_eq!(
        atoms,
        [GroundAtom::new(PredicateId(LOCKED), &[gate(1)]), GroundAtom::new(PredicateId(COLOUR), &[gate(0)])]
    );
    assert_eq!(&kit.truths.shared_state_atoms(&[LOCKED, COLOUR], 0)[..], &atoms[..]);
    assert_eq!(kit.truths.requests(), 0, "thresholds ask no perception");
}

/// `only` evaluates the candidates named and what their rules read, and the given
/// predicates (each state's ground truth is asked for all of them at once), nothing else; a
/// later full update brings every row to every state, new ones included.
#[test]
fn an_update_of_a_subset_evaluates_it_and_its_dependencies_only() {
    let mut kit = gate_records();
    kit.truths = Truths::new();
    let neg = not_locked(&mut kit);
    kit.update_only(Some(&[neg]));
    assert_eq!([IS_OPEN, LOCKED, COLOUR, UNLOCKED, neg].map(|c| evaluated(&kit.truths, c)), [7, 7, 0, 0, 7]);
    for s in 0..7 {
        assert_eq!(args(&kit.truths, neg, s), gates_with(&kit, s, "locked", false), "NotLocked in {s}");
    }
    // A new state: B with g0 open.
    let b = kit.env.state(&[false, false], &[0.2, 0.9]);
    let mut b_open_g0 = b.clone();
    b_open_g0.set(gate(0), "open", 1.0).unwrap();
    let s = kit.data.add_state(&b_open_g0);
    assert_eq!(s, 7);
    kit.update();
    assert!([IS_OPEN, LOCKED, COLOUR, UNLOCKED, neg].iter().all(|&c| evaluated(&kit.truths, c) == 8));
    assert_eq!(args(&kit.truths, IS_OPEN, 7), [gate(0)]);
    assert_eq!(args(&kit.truths, neg, 7), [gate(0), gate(1)]);
}

/// Hand-made states without images: each candidate that cannot be evaluated gets its own
/// reason, its rule's dependants become invalid through it, and the rest are unaffected.
#[test]
fn a_candidate_that_cannot_be_evaluated_is_invalid_with_its_reason_alone() {
    let mut env = Gates::new(2);
    let init = env.state(&[true, false], &[0.1, 0.9]);
    env.task(init.clone(), 1);
    let mut kit = Kit::new(env);
    kit.data.add_state(&init);
    let gate_ty = kit.env.gate_type();
    let robot = kit.pool.types().get("robot").unwrap();
    let locked = kit.threshold("Locked", "locked", true, 0.5);
    let weight = kit.threshold("Heavy", "weight", true, 0.5);
    let holding = kit.add("Holding", vec![robot, gate_ty], Template::Relation(vispred_core::Relation::Holding));
    let program =
        kit.add("Prog", vec![gate_ty], Template::Program { source: "def holds(s, o):\n    return True\n".into() });
    let on_heavy = "(:derived (Light ?g - gate) (not (Heavy ?g)))".to_string();
    let light = kit.add("Light", vec![gate_ty], Template::Derived { rule: on_heavy, deps: vec![weight] });
    let broken = kit.add("Broken", vec![gate_ty], Template::Derived { rule: "(:derived (Broken".into(), deps: vec![] });
    kit.update();
    let reason = |c: CandId| kit.truths.invalid_reason(c);
    assert!(matches!(reason(weight), Some(Invalid::Feature(_))), "{:?}", reason(weight));
    assert!(matches!(reason(holding), Some(Invalid::NoImage)), "{:?}", reason(holding));
    assert!(matches!(reason(program), Some(Invalid::NoRunner)), "{:?}", reason(program));
    assert!(matches!(reason(light), Some(Invalid::Dependency(d)) if d == "Heavy"), "{:?}", reason(light));
    assert!(matches!(reason(broken), Some(Invalid::Rule(_))), "{:?}", reason(broken));
    assert_eq!(reason(light).unwrap().to_string(), "it uses `Heavy`, which is invalid");
    for c in [weight, holding, program, light, broken] {
        assert!(!kit.truths.is_valid(c) && kit.truths.atoms(c, 0).is_empty(), "{}", kit.pool.get(c).name);
    }
    assert!(kit.truths.is_valid(IS_OPEN) && kit.truths.is_valid(locked));
    assert_eq!(args(&kit.truths, locked, 0), [gate(0)]);
    assert_eq!(kit.truths.invalid_reason(locked).map(|e| e.to_string()), None);
}

/// The environment's ground truth failing makes the given predicates invalid, with its error
/// as the source; the thresholds are evaluated all the same.
#[test]
fn a_failing_ground_truth_invalidates_the_given_predicates_only() {
    let mut env = Gates::new(1);
    let init = env.state(&[true], &[0.1]);
    env.task(init.clone(), 0);
    env.given_fails = true;
    let mut kit = Kit::new(env);
    kit.data.add_state(&init);
    let locked = kit.threshold("Locked", "locked", true, 0.5);
    kit.update();
    let why = kit.truths.invalid_reason(IS_OPEN).expect("IsOpen is invalid");
    assert!(matches!(why, Invalid::Given(_)));
    assert_eq!(std::error::Error::source(why).map(|e| e.to_string()), Some(why.to_string()));
    assert_eq!(args(&kit.truths, locked, 0), [gate(0)]);
}

/// Answers "robby is holding gN" yes for g0 and no for g1, sure of g1 (0.95) and not of g0
/// (0.6).
struct Judging;

impl vispred_perception::Backend for Judging {
    fn namespace(&self) -> String {
        "judging".into()
    }
    fn describe(&self) -> String {
        "a judge".into()
    }
    fn answer(
        &self,
        r: &vispred_perception::AssertionRequest<'_>,
    ) -> Result<Vec<vispred_nsp::Answer>, vispred_perception::BackendError> {
        Ok(self.answer_judged(r)?.into_iter().map(|j| j.answer).collect())
    }
    fn answer_judged(
        &self,
        r: &vispred_perception::AssertionRequest<'_>,
    ) -> Result<Vec<vispred_perception::Judged>, vispred_perception::BackendError> {
        Ok(r.assertions
            .iter()
            .map(|a| {
                let g0 = a.text.ends_with("g0");
                vispred_perception::Judged { answer: Ok(g0), confidence: if g0 { 0.6 } else { 0.95 } }
            })
            .collect())
    }
}

/// A kit with one rendered state, `Holding` asked of the judge and its derived negation.
fn judged_kit(unsure_below: f64) -> (Kit, CandId, CandId) {
    let mut env = Gates::new(2);
    let init = env.state(&[false, false], &[0.1, 0.9]);
    env.task(init.clone(), 1);
    let mut kit = Kit::new(env);
    let mut seen = init.clone();
    let b = vispred_core::BBox { left: 2, lower: 2, right: 6, upper: 6 };
    seen.observation = Some(Arc::new(vispred_core::Observation {
        width: 10,
        height: 10,
        rgb: vec![0; 300],
        labelled: vec![0; 300],
        mask: vec![0; 100],
        bboxes: vec![Some(b); seen.objects.len()],
        coverage: vec![],
    }));
    kit.data.add_state(&seen);
    kit.perception = Perception { backend: Arc::new(Judging), cache: None, max_per_request: 10, unsure_below };
    let (gate_ty, robot) = (kit.env.gate_type(), kit.pool.types().get("robot").unwrap());
    let holding = kit.add("Holding", vec![robot, gate_ty], Template::Relation(vispred_core::Relation::Holding));
    let rule = "(:derived (Free ?r - robot ?g - gate) (not (Holding ?r ?g)))".to_string();
    let free = kit.add("Free", vec![robot, gate_ty], Template::Derived { rule, deps: vec![holding] });
    // Not monotone: with both answers unsure, its value as answered differs from both bounds.
    let rule =
        "(:derived (Other ?r - robot ?g - gate) (and (not (Holding ?r ?g)) (exists (?h - gate) (Holding ?r ?h))))";
    kit.add("Other", vec![robot, gate_ty], Template::Derived { rule: rule.into(), deps: vec![holding] });
    kit.update();
    (kit, holding, free)
}

#[test]
fn an_unsure_answer_is_unknown_to_the_learner_and_so_is_what_a_rule_makes_of_it() {
    let (kit, holding, free) = judged_kit(0.8);
    assert!(kit.truths.is_valid(holding) && kit.truths.is_valid(free), "{:?}", kit.truths.invalid_reason(holding));
    let robot = kit.data.state(0).objects.iter().find(|(_, o)| o.name == "robby").unwrap().0;
    let atom = |c: CandId, g: u32| GroundAtom::new(PredicateId(c), &[robot, gate(g)]);
    // The answers stand as given; the unsure one (g0) is also unknown, and so is its negation.
    assert_eq!(kit.truths.atoms(holding, 0), [atom(holding, 0)]);
    assert_eq!(kit.truths.atoms(free, 0), [atom(free, 1)]);
    assert_eq!(kit.truths.unsure(holding, 0), [atom(holding, 0)]);
    assert_eq!(kit.truths.unsure(free, 0), [atom(free, 0)]);
    assert!(kit.truths.any_unsure());
    // Where a skill ran, either may have held.
    assert_eq!(kit.truths.positive(free, 0), [atom(free, 0), atom(free, 1)]);
    // Both answers unsure: Other(g1) holds as answered, and with both or neither held it
    // does not; unknown all the same.
    let (both, holding, _) = judged_kit(0.99);
    let other = holding + 2;
    assert_eq!(both.truths.atoms(other, 0), [atom(other, 1)]);
    assert_eq!(both.truths.unsure(other, 0), [atom(other, 1)]);
    // With no threshold every answer is sure, and the same.
    let (sure, holding, free) = judged_kit(0.0);
    assert!(!sure.truths.any_unsure());
    assert_eq!(sure.truths.atoms(holding, 0), [atom(holding, 0)]);
    assert_eq!(sure.truths.positive(free, 0), [atom(free, 1)]);
}
