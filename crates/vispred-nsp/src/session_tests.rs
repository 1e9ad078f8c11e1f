//! Sessions restricted to wanted atoms evaluate only the calls behind them.

use std::sync::Arc;

use vispred_core::{BBox, Feature, GroundAtom, Objects, Observation, PredicateTable, State, TypeTable};

use super::*;
use crate::{Limits, LocalEngine, NspProgram};

fn scene() -> State {
    let mut t = TypeTable::new();
    let block = t.add_with_features("block", None, vec![Feature::visible("x")]).unwrap();
    let mut o = Objects::new();
    for i in 0..3 {
        o.add(&format!("block{i}"), block, i + 1).unwrap();
    }
    let (types, objects) = (Arc::new(t), Arc::new(o));
    let mut s = State::zeros(types, objects.clone());
    s.set(objects.get("block1").unwrap(), "x", 1.0).unwrap();
    let bboxes = (0..3).map(|i| Some(BBox { left: 10 * i, lower: 0, right: 10 * i + 5, upper: 5 })).collect();
    s.observation = Some(Arc::new(Observation {
        width: 40,
        height: 10,
        rgb: vec![],
        labelled: vec![],
        mask: vec![],
        bboxes,
        coverage: vec![],
    }));
    s
}

/// `Right(?b)`: x above a half; `Left(?a, ?b)`: a's x below b's; `NOT-Right`.
fn set(s: &State) -> (NspSet, PredicateTable) {
    let p = |name: &str, text: &str| Arc::new(NspProgram::parse(name, text, &s.types, &Limits::default()).unwrap());
    let right = p(
        "Right",
        "# Right(?b: block) — b is on the right\ndef holds(state, objects):\n    b, = objects\n    \
         return state.get(b, \"x\") > 0.5\n",
    );
    let left = p(
        "Left",
        "# Left(?a: block, ?b: block) — a is left of b\ndef holds(state, objects):\n    a, b = objects\n    \
         return state.get(a, \"x\") < state.get(b, \"x\")\n",
    );
    let (mut set, mut table) = NspSet::from_programs(Arc::clone(&s.types), [right, left]).unwrap();
    let r = table.get("Right").unwrap();
    let not_r = table.add(NspSet::negation_predicate("NOT-Right", table.pred(r))).unwrap();
    set.add_negation(not_r, "NOT-Right", r).unwrap();
    (set, table)
}

fn run(session: Session<'_>) -> Evaluation {
    let mut engine = LocalEngine::new(Limits::default()).unwrap();
    session.evaluate(&mut engine, |_, q| q.iter().map(|_| Ok(true)).collect())
}

#[test]
fn only_the_wanted_calls_and_their_negations_are_decided() {
    let s = scene();
    let (set, table) = set(&s);
    let b = |i: usize| s.objects.get(&format!("block{i}")).unwrap();
    let (right, left, not_right) =
        (table.get("Right").unwrap(), table.get("Left").unwrap(), table.get("NOT-Right").unwrap());
    let full = run(Session::new(&s, &set, SessionConfig::default()).unwrap());
    assert_eq!(full.values.len(), 3 + 9 + 3);

    let wanted = [GroundAtom::new(left, &[b(0), b(1)]), GroundAtom::new(not_right, &[b(2)])];
    let part = run(Session::for_atoms(&s, &set, SessionConfig::default(), &wanted).unwrap());
    let mut decided: Vec<GroundAtom> = part.values.keys().copied().collect();
    decided.sort_unstable();
    let mut expected = vec![wanted[0], GroundAtom::new(right, &[b(2)]), wanted[1]];
    expected.sort_unstable();
    assert_eq!(decided, expected);
    for a in &decided {
        assert_eq!(part.truth(a), full.truth(a), "{a:?}");
    }
    assert_eq!(
        part.atoms,
        vec![wanted[0], wanted[1]].into_iter().filter(|a| full.truth(a) == Some(true)).collect::<Vec<_>>()
    );

    // Atoms of other predicates or ill-typed tuples ask for nothing.
    let stray = [GroundAtom::new(vispred_core::PredicateId(99), &[b(0)]), GroundAtom::new(right, &[b(0), b(1)])];
    assert!(run(Session::for_atoms(&s, &set, SessionConfig::default(), &stray).unwrap()).values.is_empty());
}

#[test]
fn reads_of_answers_another_call_asked_for_are_traced() {
    let s = scene();
    let p = |name: &str, text: &str| Arc::new(NspProgram::parse(name, text, &s.types, &Limits::default()).unwrap());
    let ask = "state.evaluate_simple_assertion(f\"{b.name} is red\", state.crop_to_objects([b]))";
    let red =
        p("Red", &format!("# Red(?b: block) — red\ndef holds(state, objects):\n    b, = objects\n    return {ask}\n"));
    let both = p(
        "Both",
        &format!(
            "# Both(?a: block, ?b: block) — both red\ndef holds(state, objects):\n    a, b = objects\n    \
             if not {}:\n        return False\n    return {ask}\n",
            ask.replace("[b]", "[a]").replace("{b.name}", "{a.name}")
        ),
    );
    let (set, table) = NspSet::from_programs(Arc::clone(&s.types), [red, both]).unwrap();
    let b = |i: usize| s.objects.get(&format!("block{i}")).unwrap();
    let both = GroundAtom::new(table.get("Both").unwrap(), &[b(1), b(0)]);
    let mut engine = LocalEngine::new(Limits::default()).unwrap();
    let wanted = [GroundAtom::new(table.get("Red").unwrap(), &[b(0)]), both];
    let mut origins = |trace: bool| {
        let mut session = Session::for_atoms(&s, &set, SessionConfig::default(), &wanted).unwrap();
        loop {
            let asked = session.run_round(&mut engine);
            if asked.is_empty() {
                break;
            }
            asked.into_iter().for_each(|q| session.answer(q, Ok(true)));
        }
        if trace {
            session.trace_reads(&mut engine);
        }
        let e = session.finish();
        assert_eq!(e.truth(&both), Some(true));
        e.queries.iter().map(|q| (q.query.text.clone(), q.origins.contains(&both))).collect::<Vec<_>>()
    };
    // Both(block1, block0) asked about block1, then read block0's answer that Red(block0) asked for.
    let untraced = origins(false);
    assert_eq!(untraced, [("block0 is red".to_string(), false), ("block1 is red".to_string(), true)]);
    assert_eq!(origins(true), [("block0 is red".to_string(), true), ("block1 is red".to_string(), true)]);
}
