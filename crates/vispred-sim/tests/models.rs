//! The model files: both domains of every environment parse, bind to the environment's skills
//! with matching types, use only predicates the ground truth decides, and the oracle's derived
//! predicates agree with their state-level twins on states reached by random skills.

mod common;

use common::{env, random_walk, tasks};
use vispred_core::{AbstractState, Domain, GroundAtom, ObjectId, PredicateKind, Split, State, abstract_state};
use vispred_plan::pddl::parse_domain;
use vispred_sim::rng::Rng;
use vispred_sim::{ENV_NAMES, SimEnvironment, TruthClassifier};

fn domains(e: &dyn SimEnvironment) -> [(&'static str, Domain); 2] {
    let m = e.models();
    [
        ("oracle", parse_domain(m.oracle, &format!("models/{}/oracle/domain.pddl", e.name())).unwrap()),
        ("initial", parse_domain(m.initial, &format!("models/{}/initial/domain.pddl", e.name())).unwrap()),
    ]
}

#[test]
fn both_models_parse_and_bind_to_the_skills() {
    for name in ENV_NAMES {
        let e = env(name);
        let types = e.types();
        for (which, d) in domains(e.as_ref()) {
            for t in d.types.ids().skip(1) {
                assert!(types.get(d.types.name(t)).is_some(), "{name} {which}: type {} unknown", d.types.name(t));
            }
            assert!(!d.hlas.is_empty());
            for h in &d.hlas {
                let spec = e
                    .skills()
                    .iter()
                    .find(|s| s.name == h.skill.name)
                    .unwrap_or_else(|| panic!("{name} {which}: {} runs unknown skill {}", h.name, h.skill.name));
                assert_eq!(spec.params.len(), h.skill.args.len(), "{name} {which}: {} arity", h.name);
                for (&slot, &want) in h.skill.args.iter().zip(&spec.params) {
                    let got = d.types.name(h.vars[slot as usize].ty);
                    assert_eq!(got, types.name(want), "{name} {which}: {} passes a {got}", h.name);
                }
            }
            // Every primitive predicate has ground truth, with the same signature.
            TruthClassifier::new(name, e.ground_truth(), &d.predicates, &d.types)
                .unwrap_or_else(|err| panic!("{name} {which}: {err}"));
            for (_, g) in e.goal_predicates().iter() {
                assert!(d.predicates.get(&g.name).is_some(), "{name} {which}: goal predicate {} missing", g.name);
            }
        }
    }
}

#[test]
fn initial_models_are_the_papers() {
    let names = |name: &str| -> (Vec<String>, Vec<String>) {
        let e = env(name);
        let [_, (_, d)] = domains(e.as_ref());
        let mut preds: Vec<String> = d.predicates.iter().map(|(_, p)| p.name.clone()).collect();
        preds.sort();
        let mut hlas: Vec<String> = d.hlas.iter().map(|h| h.name.clone()).collect();
        hlas.sort();
        (preds, hlas)
    };
    assert_eq!(names("cover"), (vec!["Covers".into()], vec!["Pick".into(), "Place".into()]));
    assert_eq!(names("cover-heavy"), names("cover"));
    assert_eq!(
        names("blocks"),
        (
            vec!["On".into(), "OnTable".into()],
            ["PickFromTable", "PutOnTable", "Stack", "Unstack"].map(String::from).to_vec()
        )
    );
    assert_eq!(
        names("coffee"),
        (
            vec!["CupFilled".into(), "JugFilled".into()],
            ["PickJugFromTable", "PlaceJugInMachine", "PourFromNowhere", "TurnMachineOn", "Twist"]
                .map(String::from)
                .to_vec()
        )
    );
    let (preds, _) = names("balance");
    assert_eq!(preds, ["Clear", "ClearPlate", "DirectlyOn", "DirectlyOnPlate", "GripperOpen", "Holding", "MachineOn"]);
}

/// States reached by random ground skills from test tasks (successful steps only).
fn random_walk_states(e: &dyn SimEnvironment, n_tasks: usize, steps: usize) -> Vec<State> {
    let mut rng = Rng::new(99);
    let mut out = Vec::new();
    for t in tasks(e, Split::Test, n_tasks, 1) {
        out.push(t.init.clone());
        out.extend(random_walk(e, &t.init, steps, &mut rng));
    }
    out
}

/// Checks the oracle's derived atoms (the core's evaluator applied to the ground truth's
/// primitive atoms) against the ground truth's own state-level decision.
fn derived_agree(name: &str, derived: &[&str]) {
    let e = env(name);
    let [(_, oracle), _] = domains(e.as_ref());
    let states = random_walk_states(e.as_ref(), 10, 500);
    assert!(states.len() > 150, "{name}: only {} states reached", states.len());
    let classifier = TruthClassifier::new(name, e.ground_truth(), &oracle.predicates, &oracle.types).unwrap();
    for s in &states {
        let abs: AbstractState = abstract_state(s, &classifier, &oracle.derived, &oracle.predicates).unwrap();
        for d in derived {
            let pid = oracle.predicates.get(d).unwrap();
            assert_eq!(oracle.predicates.pred(pid).kind, PredicateKind::Derived, "{name}: {d} is derived");
            let params = &oracle.predicates.pred(pid).params;
            let domains: Vec<Vec<ObjectId>> =
                params.iter().map(|&t| vispred_sim::truth::objects_of_type(s, oracle.types.name(t))).collect();
            for_each(&domains, &mut Vec::new(), &mut |args| {
                let from_model = abs.contains(&GroundAtom::new(pid, args));
                let truth = vispred_sim::truth::atom_holds(e.ground_truth(), s, d, args);
                if *d == "Clear" {
                    // The oracle's derived Clear ignores holding: a held block counts as clear.
                    let held = vispred_sim::truth::atom_holds(e.ground_truth(), s, "Holding", args);
                    assert_eq!(from_model, truth || held, "{name}: {d}{args:?}");
                } else {
                    assert_eq!(from_model, truth, "{name}: {d}{args:?}");
                }
            });
        }
    }
}

fn for_each(domains: &[Vec<ObjectId>], buf: &mut Vec<ObjectId>, f: &mut dyn FnMut(&[ObjectId])) {
    if buf.len() == domains.len() {
        f(buf);
        return;
    }
    for &o in &domains[buf.len()] {
        buf.push(o);
        for_each(domains, buf, f);
        buf.pop();
    }
}

#[test]
fn blocks_derived_clear_matches_the_state() {
    derived_agree("blocks", &["Clear"]);
}

#[test]
fn balance_derived_on_plate_and_balanced_match_the_state() {
    derived_agree("balance", &["OnPlate", "Balanced"]);
}

#[test]
fn model_types_have_the_environments_type_ids() {
    // A problem can then reuse a state's objects as they are (the learner's execution loop does).
    for name in ENV_NAMES {
        let e = env(name);
        let types = e.types();
        for (which, d) in domains(e.as_ref()) {
            for t in d.types.ids() {
                assert_eq!(types.get(d.types.name(t)), Some(t), "{name} {which}: type {}", d.types.name(t));
            }
        }
    }
}
