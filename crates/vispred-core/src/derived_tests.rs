//! The paper's derived predicates, evaluated on hand-built abstract states whose fixed points
//! were worked out by hand.

use super::*;
use crate::types::TypeId;

struct World {
    types: TypeTable,
    preds: PredicateTable,
    objects: Objects,
}

fn prim(preds: &mut PredicateTable, name: &str, params: Vec<TypeId>) {
    preds.add(Predicate { name: name.into(), params, param_names: vec![], kind: PredicateKind::Primitive }).unwrap();
}

/// Blocks a..e, plates p1 p2, robot r.
fn world() -> World {
    let mut types = TypeTable::new();
    let block = types.add("block", None).unwrap();
    let plate = types.add("plate", None).unwrap();
    let robot = types.add("robot", None).unwrap();
    let mut preds = PredicateTable::new();
    prim(&mut preds, "On", vec![block, block]);
    prim(&mut preds, "DirectlyOn", vec![block, block]);
    prim(&mut preds, "DirectlyOnPlate", vec![block, plate]);
    prim(&mut preds, "Holding", vec![robot, block]);
    let mut objects = Objects::new();
    for (i, n) in ["a", "b", "c", "d", "e"].iter().enumerate() {
        objects.add(n, block, i as u32).unwrap();
    }
    objects.add("p1", plate, 10).unwrap();
    objects.add("p2", plate, 11).unwrap();
    objects.add("r", robot, 1).unwrap();
    World { types, preds, objects }
}

const RULES: &str = r#"
; Clear: nothing is on the block (a quantified negation).
(:derived (Clear ?x - block) (not (exists (?y - block) (On ?y ?x))))
; OnPlate: recursive, on a plate directly or on a block that is on the plate.
(:derived (OnPlate ?b - block ?p - plate)
  (or (DirectlyOnPlate ?b ?p)
      (exists (?c - block) (and (DirectlyOn ?b ?c) (OnPlate ?c ?p)))))
; The paper's Balance concept: equal numbers of blocks on two different plates.
(:derived (BlocksDistributedEvenly ?p1 - plate ?p2 - plate)
  (and (not (= ?p1 ?p2))
       (= (count (?b - block) (OnPlate ?b ?p1)) (count (?b - block) (OnPlate ?b ?p2)))))
; EmptyGripper-style negation of a primitive relation.
(:derived (EmptyGripper ?r - robot) (not (exists (?b - block) (Holding ?r ?b))))
(:derived (AllOnPlates) (forall (?b - block) (exists (?p - plate) (OnPlate ?b ?p))))
(:derived (MoreOnP1) (> (count (?b - block) (OnPlate ?b p1)) (count (?b - block) (OnPlate ?b p2))))
"#;

fn atom(w: &World, pred: &str, args: &[&str]) -> GroundAtom {
    let ids: Vec<ObjectId> = args.iter().map(|a| w.objects.get(a).unwrap()).collect();
    GroundAtom::new(w.preds.get(pred).unwrap(), &ids)
}

fn setup() -> (World, DerivedSet) {
    let mut w = world();
    // `p1` and `p2` are written in MoreOnP1: they must resolve as constants.
    let rules = parse_derived_rules(RULES, "rules.pddl", &w.types, &mut w.preds, &w.objects).unwrap();
    let set = DerivedSet::new(rules, &w.preds).unwrap();
    (w, set)
}

fn names(w: &World, s: &AbstractState, pred: &str) -> Vec<String> {
    let p = w.preds.get(pred).unwrap();
    s.of_predicate(p).iter().map(|a| a.display(&w.preds, &w.objects).to_string()).collect()
}

#[test]
fn clear_and_empty_gripper() {
    let (w, set) = setup();
    // a on b, b on c; r holds d.
    let init = AbstractState::from_atoms(vec![
        atom(&w, "On", &["a", "b"]),
        atom(&w, "On", &["b", "c"]),
        atom(&w, "Holding", &["r", "d"]),
    ]);
    let full = set.evaluate(&init, &w.objects, &w.types, &w.preds);
    assert_eq!(names(&w, &full, "Clear"), ["(Clear a)", "(Clear d)", "(Clear e)"]);
    assert!(names(&w, &full, "EmptyGripper").is_empty());
    let free = set.evaluate(&AbstractState::new(), &w.objects, &w.types, &w.preds);
    assert_eq!(names(&w, &free, "EmptyGripper"), ["(EmptyGripper r)"]);
    assert_eq!(names(&w, &free, "Clear").len(), 5);
}

#[test]
fn on_plate_is_the_transitive_closure() {
    let (w, set) = setup();
    // p1: a, then b on a, c on b (tower of 3). p2: d, e on d. Counts 3 vs 2.
    let init = AbstractState::from_atoms(vec![
        atom(&w, "DirectlyOnPlate", &["a", "p1"]),
        atom(&w, "DirectlyOn", &["b", "a"]),
        atom(&w, "DirectlyOn", &["c", "b"]),
        atom(&w, "DirectlyOnPlate", &["d", "p2"]),
        atom(&w, "DirectlyOn", &["e", "d"]),
    ]);
    let full = set.evaluate(&init, &w.objects, &w.types, &w.preds);
    assert_eq!(
        names(&w, &full, "OnPlate"),
        ["(OnPlate a p1)", "(OnPlate b p1)", "(OnPlate c p1)", "(OnPlate d p2)", "(OnPlate e p2)"]
    );
    assert!(names(&w, &full, "BlocksDistributedEvenly").is_empty(), "3 vs 2 is not even");
    assert_eq!(names(&w, &full, "AllOnPlates"), ["(AllOnPlates)"]);
    assert_eq!(names(&w, &full, "MoreOnP1"), ["(MoreOnP1)"]);
}

#[test]
fn blocks_distributed_evenly_compares_counts_not_heights() {
    let (w, set) = setup();
    // p1: a with b on it (2). p2: c and d side by side (2). e is not on any plate.
    let init = AbstractState::from_atoms(vec![
        atom(&w, "DirectlyOnPlate", &["a", "p1"]),
        atom(&w, "DirectlyOn", &["b", "a"]),
        atom(&w, "DirectlyOnPlate", &["c", "p2"]),
        atom(&w, "DirectlyOnPlate", &["d", "p2"]),
    ]);
    let full = set.evaluate(&init, &w.objects, &w.types, &w.preds);
    assert_eq!(
        names(&w, &full, "BlocksDistributedEvenly"),
        ["(BlocksDistributedEvenly p1 p2)", "(BlocksDistributedEvenly p2 p1)"]
    );
    assert!(names(&w, &full, "AllOnPlates").is_empty(), "e is on no plate");
    assert!(names(&w, &full, "MoreOnP1").is_empty());
}

#[test]
fn stale_derived_atoms_are_recomputed() {
    let (w, set) = setup();
    let bogus = AbstractState::from_atoms(vec![atom(&w, "On", &["a", "b"]), atom(&w, "Clear", &["b"])]);
    let full = set.evaluate(&bogus, &w.objects, &w.types, &w.preds);
    assert!(!full.contains(&atom(&w, "Clear", &["b"])));
}

#[test]
fn strata_put_negated_dependencies_lower() {
    let (w, set) = setup();
    let s = |p: &str| set.stratum_of(w.preds.get(p).unwrap()).unwrap();
    assert!(s("BlocksDistributedEvenly") > s("OnPlate"));
    assert!(s("AllOnPlates") > s("OnPlate"));
    assert_eq!(s("Clear"), 0);
}

#[test]
fn a_negative_cycle_is_an_error_naming_it() {
    let mut w = world();
    let text =
        "(:derived (P ?x - block) (not (Q ?x)))\n(:derived (Q ?x - block) (R ?x))\n(:derived (R ?x - block) (P ?x))";
    let rules = parse_derived_rules(text, "cyc.pddl", &w.types, &mut w.preds, &w.objects).unwrap();
    let err = DerivedSet::new(rules, &w.preds).unwrap_err().to_string();
    assert!(err.contains("not stratifiable"), "{err}");
    assert!(err.contains("P -(negated)-> Q -> R -> P"), "{err}");
    // A count over its own stratum is just as circular.
    let text = "(:derived (Even) (= (count (?b - block) (Marked ?b)) 2))\n(:derived (Marked ?b - block) (Even))";
    let rules = parse_derived_rules(text, "cyc2.pddl", &w.types, &mut w.preds, &w.objects).unwrap();
    assert!(DerivedSet::new(rules, &w.preds).is_err());
}

#[test]
fn positive_recursion_is_fine() {
    let mut w = world();
    let text =
        "(:derived (Above ?x - block ?y - block) (or (On ?x ?y) (exists (?z - block) (and (On ?x ?z) (Above ?z ?y)))))";
    let rules = parse_derived_rules(text, "t", &w.types, &mut w.preds, &w.objects).unwrap();
    let set = DerivedSet::new(rules, &w.preds).unwrap();
    let init = AbstractState::from_atoms(vec![
        atom(&w, "On", &["a", "b"]),
        atom(&w, "On", &["b", "c"]),
        atom(&w, "On", &["c", "d"]),
    ]);
    let full = set.evaluate(&init, &w.objects, &w.types, &w.preds);
    assert_eq!(names(&w, &full, "Above").len(), 6);
}

#[test]
fn parse_errors_carry_positions() {
    let mut w = world();
    let bad = [
        ("(:derived (P ?x - block)\n  (and (On ?x)))", "t:2:8", "takes 2 argument"),
        ("(:derived (P ?x - block) (On ?x ?z))", "t:1:33", "unbound variable ?z"),
        ("(:derived (P ?x - blok) (On ?x ?x))", "t:1:19", "unknown type `blok`"),
        ("(:derived (P ?x - block) (Nope ?x))", "t:1:27", "unknown predicate `Nope`"),
        ("(:derived (P ?x - block) (count (?y - block) (On ?x ?y)))", "t:1:26", "must be compared"),
        ("(:derived (P ?x - block) (= (count (?y - block) (On ?x ?y)) two))", "t:1:61", "expected an integer"),
        ("(:derived (P ?x - block) (On ?x p1))", "t:1:33", "must be of type `block`"),
    ];
    for (text, at, msg) in bad {
        let e = parse_derived_rules(text, "t", &w.types, &mut w.preds, &w.objects).unwrap_err().to_string();
        assert!(e.starts_with(at) && e.contains(msg), "{text}: got {e}");
    }
}

#[test]
fn printing_then_parsing_gives_the_same_rules() {
    let (w, set) = setup();
    let text: String = set.rules().iter().map(|r| r.to_pddl(&w.preds, &w.types, &w.objects) + "\n").collect();
    let mut preds2 = w.preds.clone();
    let again = parse_derived_rules(&text, "printed", &w.types, &mut preds2, &w.objects).unwrap();
    assert_eq!(again, set.rules());
}

/// The fixed point as it was computed before rules ran only when a predicate they read had
/// grown: every rule of the stratum, over and over, until none derives anything.
fn evaluate_naive(set: &DerivedSet, state: &AbstractState, w: &World) -> AbstractState {
    let by_type = w.objects.by_type(&w.types);
    let mut db: FxHashSet<GroundAtom> =
        state.iter().filter(|a| w.preds.pred(a.pred).kind != PredicateKind::Derived).copied().collect();
    for stratum in set.strata() {
        loop {
            let mut changed = false;
            for &ri in stratum {
                changed |= set.apply_rule(&set.rules()[ri], &w.preds, &by_type, &mut db);
            }
            if !changed {
                break;
            }
        }
    }
    db.into_iter().collect()
}

/// `(:derived (P0) (P1))` ... `(:derived (Pn) (Base))`, listed so that each rule can fire only
/// after the one below it: the order that made the naive fixed point take n passes.
fn chain(n: usize) -> (World, DerivedSet) {
    let mut w = world();
    prim(&mut w.preds, "Base", vec![]);
    let mut text: String = (0..n).map(|i| format!("(:derived (P{i}) (P{}))\n", i + 1)).collect();
    text.push_str(&format!("(:derived (P{n}) (Base))\n"));
    let rules = parse_derived_rules(&text, "chain", &w.types, &mut w.preds, &w.objects).unwrap();
    let set = DerivedSet::new(rules, &w.preds).unwrap();
    (w, set)
}

#[test]
fn a_rule_chain_takes_passes_linear_in_its_length() {
    let n = 10_000;
    let (w, set) = chain(n);
    let base = AbstractState::from_atoms(vec![GroundAtom::new(w.preds.get("Base").unwrap(), &[])]);
    let (full, passes) = set.evaluate_counting(&base, &w.objects, &w.types, &w.preds);
    assert_eq!(full.len(), n + 2, "Base and every P_i");
    // Each rule once, then each again after the rule below it fired: 2n + 1, where the naive
    // fixed point ran n + 1 rules in each of n + 2 passes.
    assert_eq!(passes, 2 * n + 1);
    let (none, passes) = set.evaluate_counting(&AbstractState::new(), &w.objects, &w.types, &w.preds);
    assert!(none.is_empty());
    assert_eq!(passes, n + 1);
    let (w, small) = chain(200);
    let base = AbstractState::from_atoms(vec![GroundAtom::new(w.preds.get("Base").unwrap(), &[])]);
    assert_eq!(small.evaluate(&base, &w.objects, &w.types, &w.preds), evaluate_naive(&small, &base, &w));
}

/// A random rule set over the test world: derived predicates D0..D4 whose bodies mix
/// primitives, each other (recursively, possibly not stratifiable), `and`, `or`, `not`,
/// `imply`, `exists`, `forall`, `=` and counts; and a random state of primitive atoms.
fn random_rules(seed: u64) -> (String, Vec<(&'static str, Vec<&'static str>)>) {
    let mut r = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut next = move |n: u64| {
        r ^= r << 13;
        r ^= r >> 7;
        r ^= r << 17;
        r % n
    };
    const PREDS: [(&str, &[&str]); 9] = [
        ("On", &["block", "block"]),
        ("DirectlyOn", &["block", "block"]),
        ("DirectlyOnPlate", &["block", "plate"]),
        ("Holding", &["robot", "block"]),
        ("D0", &["block"]),
        ("D1", &["block", "block"]),
        ("D2", &[]),
        ("D3", &["plate"]),
        ("D4", &["block"]),
    ];
    fn constant(ty: &str, k: u64) -> &'static str {
        match ty {
            "block" => ["a", "b", "c", "d", "e"][k as usize % 5],
            "plate" => ["p1", "p2"][k as usize % 2],
            _ => "r",
        }
    }
    fn formula(next: &mut dyn FnMut(u64) -> u64, vars: &mut Vec<(String, &'static str)>, depth: u32) -> String {
        let term = |next: &mut dyn FnMut(u64) -> u64, vars: &[(String, &'static str)], ty: &'static str| {
            let of: Vec<&String> = vars.iter().filter(|(_, t)| *t == ty).map(|(v, _)| v).collect();
            if of.is_empty() || next(4) == 0 {
                constant(ty, next(5)).to_string()
            } else {
                of[next(of.len() as u64) as usize].clone()
            }
        };
        let quantified = |next: &mut dyn FnMut(u64) -> u64, vars: &mut Vec<(String, &'static str)>, q: &str| {
            let ty = ["block", "plate"][next(2) as usize];
            let v = format!("?v{}", vars.len());
            vars.push((v.clone(), ty));
            let body = formula(next, vars, depth - 1);
            vars.pop();
            format!("({q} ({v} - {ty}) {body})")
        };
        match if depth == 0 { 0 } else { next(9) } {
            0..=2 => {
                let (name, params) = PREDS[next(PREDS.len() as u64) as usize];
                let args: Vec<String> = params.iter().map(|&t| term(next, vars, t)).collect();
                if args.is_empty() { format!("({name})") } else { format!("({name} {})", args.join(" ")) }
            }
            3 => format!("(and {} {})", formula(next, vars, depth - 1), formula(next, vars, depth - 1)),
            4 => format!("(or {} {})", formula(next, vars, depth - 1), formula(next, vars, depth - 1)),
            5 => format!("(not {})", formula(next, vars, depth - 1)),
            6 => {
                let q = if next(2) == 0 { "exists" } else { "forall" };
                quantified(next, vars, q)
            }
            7 => {
                if next(2) == 0 {
                    format!("(= {} {})", term(next, vars, "block"), term(next, vars, "block"))
                } else {
                    format!("(imply {} {})", formula(next, vars, depth - 1), formula(next, vars, depth - 1))
                }
            }
            _ => {
                let v = format!("?v{}", vars.len());
                vars.push((v.clone(), "block"));
                let body = formula(next, vars, depth - 1);
                vars.pop();
                let op = [">=", "<=", "=", ">", "<"][next(5) as usize];
                format!("({op} (count ({v} - block) {body}) {})", next(4))
            }
        }
    }
    let mut text = String::new();
    for _ in 0..2 + next(6) {
        let (name, params) = PREDS[4 + next(5) as usize];
        let mut vars: Vec<(String, &'static str)> =
            params.iter().enumerate().map(|(i, &t)| (format!("?h{i}"), t)).collect();
        let head: String = vars.iter().map(|(v, t)| format!(" {v} - {t}")).collect();
        let depth = 1 + next(3) as u32;
        let body = formula(&mut next, &mut vars, depth);
        text.push_str(&format!("(:derived ({name}{head}) {body})\n"));
    }
    let mut state = Vec::new();
    for (name, params) in &PREDS[..4] {
        for _ in 0..next(5) {
            let args: Vec<&'static str> = params.iter().map(|t| constant(t, next(5))).collect();
            state.push((*name, args));
        }
    }
    (text, state)
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(256))]

    #[test]
    fn rules_run_on_growth_reach_the_naive_fixed_point(seed in proptest::prelude::any::<u64>()) {
        let (text, atoms) = random_rules(seed);
        let mut w = world();
        for name in ["D0", "D1", "D2", "D3", "D4"] {
            let params = match name {
                "D0" | "D4" => vec![w.types.get("block").unwrap()],
                "D1" => vec![w.types.get("block").unwrap(); 2],
                "D3" => vec![w.types.get("plate").unwrap()],
                _ => vec![],
            };
            w.preds.add(Predicate { name: name.into(), params, param_names: vec![], kind: PredicateKind::Derived }).unwrap();
        }
        let rules = parse_derived_rules(&text, "random", &w.types, &mut w.preds, &w.objects)
            .unwrap_or_else(|e| panic!("{e}\n{text}"));
        let Ok(set) = DerivedSet::new(rules, &w.preds) else { return Ok(()) }; // not stratifiable
        let state = AbstractState::from_atoms(atoms.iter().map(|(p, args)| atom(&w, p, args)).collect());
        let fast = set.evaluate(&state, &w.objects, &w.types, &w.preds);
        proptest::prop_assert_eq!(fast, evaluate_naive(&set, &state, &w), "{}", text);
    }
}
