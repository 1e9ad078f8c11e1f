//! The paper's example NSPs, written as VLM code writes them, on hand-built states.

mod common;

use std::sync::Arc;

use common::*;
use vispred_core::{GroundAtom, PredicateTable, State};
use vispred_nsp::{Evaluation, Limits, LocalEngine, NspSet, Session, SessionConfig};

const PAPER: [&str; 9] = [
    "GripperOpen",
    "Holding",
    "Gripping",
    "EmptyGripper",
    "IsBlack",
    "JugTilted",
    "RobotHolding",
    "JugInMachine",
    "Near",
];

fn paper_set() -> (NspSet, PredicateTable) {
    NspSet::from_programs(types(), PAPER.iter().map(|n| program_file(n))).unwrap()
}

fn evaluate(state: &State, set: &NspSet, table: &[(&str, bool)]) -> Evaluation {
    let mut engine = LocalEngine::new(Limits::default()).unwrap();
    Session::new(state, set, SessionConfig::default()).unwrap().evaluate(&mut engine, table_answers(table))
}

fn holds(eval: &Evaluation, preds: &PredicateTable, s: &State, pred: &str, args: &[&str]) -> Option<bool> {
    let ids: Vec<_> = args.iter().map(|a| id(s, a)).collect();
    eval.truth(&GroundAtom::new(preds.get(pred).unwrap(), &ids))
}

#[test]
fn all_paper_programs_load_after_normalisation() {
    for name in PAPER {
        let p = program_file(name);
        assert_eq!(p.name, name);
        assert!(p.entry == "holds" || p.entry == format!("_{name}_NSP_holds"), "{}", p.entry);
    }
    let jim = program_file("JugInMachine");
    assert_eq!(jim.references, vec!["RobotHolding".to_string()]);
    assert_eq!(program_file("Gripping").signature(), "Gripping(?robot: robot, ?block: block)");
    let near = program_file("Near");
    assert!(near.source.contains("pow(dx, 2) + pow(dy, 2)"), "{}", near.source);
    assert!(near.source.contains("(0.0 <= dist and dist < 0.1)"), "{}", near.source);
    assert!(!near.rewritten_lines.is_empty());
}

#[test]
fn gripper_closed_holding_block0() {
    let s = state(2, &[("robby", "fingers", 0.0), ("jug0", "rot", 0.05), ("block0", "x", 0.5), ("block1", "x", 0.55)]);
    let (set, preds) = paper_set();
    let table = [
        ("robby is holding block0", true),
        ("robby is holding block1", false),
        ("robby is gripping block0.", true),
        ("robby is gripping block1.", false),
        ("block0 is black.", true),
        ("block1 is black.", false),
        ("robby is holding jug0", false),
        ("jug0 is placed inside machine.", true),
    ];
    let e = evaluate(&s, &set, &table);
    assert!(e.errors.is_empty(), "{:?}", e.errors);
    let h = |p, a: &[&str]| holds(&e, &preds, &s, p, a);
    assert_eq!(h("GripperOpen", &["robby"]), Some(false));
    assert_eq!(h("EmptyGripper", &["robby"]), Some(false));
    assert_eq!(h("Holding", &["robby", "block0"]), Some(true));
    assert_eq!(h("Holding", &["robby", "block1"]), Some(false));
    assert_eq!(h("Gripping", &["robby", "block0"]), Some(true));
    assert_eq!(h("IsBlack", &["block0"]), Some(true));
    assert_eq!(h("IsBlack", &["block1"]), Some(false));
    assert_eq!(h("JugTilted", &["jug0"]), Some(false));
    assert_eq!(h("JugInMachine", &["jug0", "machine"]), Some(true));
    assert_eq!(h("Near", &["block0", "block1"]), Some(true));
    assert_eq!(h("Near", &["block0", "block0"]), Some(false));
    // JugInMachine needs RobotHolding's assertion answered before it reaches its own.
    assert_eq!(e.rounds, 3);
    let jim = e.queries.iter().find(|q| q.query.text.starts_with("jug0 is placed")).unwrap();
    assert_eq!(jim.query.objects, vec![id(&s, "jug0"), id(&s, "machine")]);
}

#[test]
fn gripper_open_needs_no_assertions_for_holding() {
    let s = state(1, &[("robby", "fingers", 1.0), ("jug0", "rot", -0.8)]);
    let (set, preds) = paper_set();
    let e = evaluate(&s, &set, &[("block0 is black.", false), ("jug0 is placed inside machine.", false)]);
    assert!(e.errors.is_empty(), "{:?}", e.errors);
    let h = |p, a: &[&str]| holds(&e, &preds, &s, p, a);
    assert_eq!(h("GripperOpen", &["robby"]), Some(true));
    assert_eq!(h("EmptyGripper", &["robby"]), Some(true));
    assert_eq!(h("Holding", &["robby", "block0"]), Some(false));
    assert_eq!(h("JugTilted", &["jug0"]), Some(true));
    assert_eq!(h("JugInMachine", &["jug0", "machine"]), Some(false));
    let texts: Vec<&str> = e.queries.iter().map(|q| q.query.text.as_str()).collect();
    assert_eq!(texts, vec!["block0 is black.", "jug0 is placed inside machine."]);
}

#[test]
fn crops_are_mask_box_unions_with_margins_clipped_to_the_image() {
    let s = state(2, &[("robby", "fingers", 0.0)]);
    let p = program(
        "Crop",
        "# Crop(?r: robot, ?b: block) — test\ndef holds(state, objects):\n    r, b = objects\n    \
         return state.evaluate_simple_assertion('a', state.crop_to_objects([r, b], margin=2, top_margin=0))\n",
    );
    let (set, _) = NspSet::from_programs(types(), [p]).unwrap();
    let e = evaluate(&s, &set, &[("a", true)]);
    // robby is object 0 at x 0..7, y 4..11; block0 is object 1 at x 8..15, y 6..13.
    let crops: Vec<[u32; 4]> = e
        .queries
        .iter()
        .map(|q| [q.query.crop.left, q.query.crop.lower, q.query.crop.right, q.query.crop.upper])
        .collect();
    assert_eq!(crops, vec![[0, 2, 17, 13], [0, 2, 25, 15]]);
}

#[test]
fn hidden_features_are_refused_and_unknown_features_listed() {
    let s = state(1, &[]);
    let hidden = program(
        "Hidden",
        "# Hidden(?b: block) — x\ndef holds(state, objects):\n    return state.get(objects[0], 'colour') > 0\n",
    );
    let unknown = program(
        "Unknown",
        "# Unknown(?b: block) — x\ndef holds(state, objects):\n    return state.get(objects[0], 'mass') > 0\n",
    );
    let (set, _) = NspSet::from_programs(types(), [hidden, unknown]).unwrap();
    let e = evaluate(&s, &set, &[]);
    assert_eq!(e.errors.len(), 2);
    assert!(e.errors[0].to_string().contains("not visible to the learner"), "{}", e.errors[0]);
    assert!(e.errors[1].to_string().contains("its features are: x, y, z, colour"), "{}", e.errors[1]);
    assert!(e.errors[0].to_string().starts_with("Hidden(block0): "), "{}", e.errors[0]);
}

#[test]
fn state_api_helpers_behave_like_python() {
    let s = state(3, &[("block0", "x", 0.25), ("block1", "x", 0.5), ("block2", "x", 2.5)]);
    let src = r#"# Api(?r: robot) — api
def holds(state: State, objects: List[Object]) -> bool:
    blocks = state.get_objects(_block_type)
    xs = [state.get(b, 'x') for b in blocks]
    ok = len(state.get_objects('block')) == 3 and blocks[0].type == _block_type and blocks[0].type.name == 'block'
    ok = ok and sum(xs) == 3.25 and sum([1, 2], 10) == 13 and round(2.5) == 2 and round(3.5) == 4
    ok = ok and round(0.123456, 3) == 0.123 and pow(2, 10) == 1024 and pow(2, -1) == 0.5
    ok = ok and math.isclose(2 ** 0.5, math.sqrt(2)) and pow(3, 4, 5) == 1 and math.floor(-1.5) == -2
    ok = ok and math.isclose(math.hypot(3, 4), 5.0) and math.pi > 3.14
    ok = ok and objects[0].name == 'robby' and objects[0].id_name == 'robby' and objects[0].id == 1
    ok = ok and f'{blocks[2]}' == 'block2' and blocks[0] in blocks and blocks[0] != blocks[1]
    ok = ok and len({b: 1 for b in blocks}) == 3 and max(blocks, key=lambda b: state.get(b, 'x')) == blocks[2]
    ok = ok and annotated(set(blocks), {'x': 1.0}, state.crop_to_objects(blocks), _block_type, blocks[0], state)
    return ok and abs(-2) == 2 and type(pow(10, 40)) == 'float'

def annotated(a: Set[Object], b: Dict[str, float], img: Image, t: Type, o: Object, s: RawState) -> bool:
    return len(a) == 3 and img.width > 0 and t.name == 'block' and o.name == 'block0'
"#;
    let (set, preds) = NspSet::from_programs(types(), [program("Api", src)]).unwrap();
    let e = evaluate(&s, &set, &[]);
    assert!(e.errors.is_empty(), "{:?}", e.errors);
    assert_eq!(e.truth(&GroundAtom::new(preds.get("Api").unwrap(), &[id(&s, "robby")])), Some(true));
}

#[test]
fn negations_are_decided_after_their_bodies() {
    let s = state(2, &[("robby", "fingers", 0.0)]);
    let types = types();
    let holding = program_file("Holding");
    let mut preds = PredicateTable::new();
    let h = preds.add(holding.predicate()).unwrap();
    let not_h = preds.add(NspSet::negation_predicate("NOT-Holding", preds.pred(h))).unwrap();
    let mut set = NspSet::new(types);
    set.add_negation(not_h, "NOT-Holding", h).unwrap_err();
    set.add_program(h, Arc::clone(&holding)).unwrap();
    set.add_negation(not_h, "NOT-Holding", h).unwrap();
    let e = evaluate(&s, &set, &[("robby is holding block0", true)]);
    eprintln!("{:?}", e.errors);
    let robby = id(&s, "robby");
    assert_eq!(e.truth(&GroundAtom::new(not_h, &[robby, id(&s, "block0")])), Some(false));
    // The body's assertion has no answer: the negation fails too, it is not silently true.
    assert_eq!(e.truth(&GroundAtom::new(not_h, &[robby, id(&s, "block1")])), None);
    let errs: Vec<String> = e.errors.iter().map(|e| e.to_string()).collect();
    assert_eq!(errs.len(), 2, "{errs:?}");
    assert!(
        errs[0].starts_with("Holding(robby, block1): assertion `robby is holding block1` could not be answered"),
        "{errs:?}"
    );
    assert!(errs[1].starts_with("NOT-Holding(robby, block1): the negated predicate Holding failed"), "{errs:?}");
}
