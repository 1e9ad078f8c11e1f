//! The semi-naive reachability against the naive fixed point it replaced (kept here as the
//! oracle): the same facts, actions, rules and effects, in the same order.

use proptest::prelude::*;

use super::*;
use crate::error::Phase;
use crate::ground::normalize::normalize;
use crate::limits::Budget;
use crate::pddl::{parse_domain, parse_problem};

/// The fixed point as computed before: every schema whose facts changed, joined in full, round
/// after round until a round adds nothing.
fn naive_run(g: &Grounder<'_>) -> Reach {
    let norm = g.norm;
    let mut facts = FactDb::new(norm.preds.len());
    let mut sorted_init: Vec<GroundAtom> = g.init.iter().copied().collect();
    sorted_init.sort_unstable();
    for a in sorted_init {
        facts.insert(a);
    }
    let mut schemas: Vec<Schema<'_>> = Vec::new();
    for a in &norm.actions {
        schemas.push(g.schema(&a.var_types, (0..a.num_params as Slot).collect(), &a.pre, None));
    }
    for r in &norm.rules {
        let head_slots =
            r.head.args.iter().filter_map(|t| if let Term::Var(s) = t { Some(*s) } else { None }).collect();
        schemas.push(g.schema(&r.var_types, head_slots, &r.body, None));
    }
    let mut effect_of = Vec::new();
    for (ai, a) in norm.actions.iter().enumerate() {
        for (ei, e) in a.effects.iter().enumerate() {
            schemas.push(g.schema(&a.var_types, e.slots.clone(), &e.cond, Some((ai, a.num_params))));
            effect_of.push((ai, ei));
        }
    }
    let (n_actions, n_rules) = (norm.actions.len(), norm.rules.len());
    let mut seen_effects: FxHashSet<(usize, usize, Vec<u32>)> = FxHashSet::default();
    let mut instances_of: Vec<Vec<Vec<u32>>> = vec![Vec::new(); n_actions];
    let mut last_seen: Vec<Option<Vec<usize>>> = vec![None; schemas.len()];
    let mut seen_actions: FxHashSet<(usize, Vec<u32>)> = FxHashSet::default();
    let mut seen_rules: FxHashSet<(usize, Vec<u32>)> = FxHashSet::default();
    let mut reach = Reach { facts: FactDb::default(), actions: vec![], rules: vec![], effects: vec![], visits: 0 };
    loop {
        let mut new_facts = false;
        for (si, schema) in schemas.iter().enumerate() {
            reach.visits += 1;
            let mut counts: Vec<usize> = schema.pos.iter().map(|a| facts.by_pred[a.pred as usize].len()).collect();
            counts.extend(schema.seed.map(|(ai, _)| instances_of[ai].len()));
            if last_seen[si].as_ref() == Some(&counts) {
                continue;
            }
            last_seen[si] = Some(counts);
            let mut found: Vec<Vec<u32>> = Vec::new();
            let mut binding = vec![UNBOUND; schema.var_types.len().max(1)];
            match schema.seed {
                None => naive_join(g, schema, &facts, 0, &mut binding, &mut |b| found.push(b.to_vec())),
                Some((ai, n)) => {
                    for params in &instances_of[ai] {
                        binding[..n].copy_from_slice(params);
                        if g.filters_hold(schema, &binding) {
                            naive_join(g, schema, &facts, 0, &mut binding, &mut |b| found.push(b.to_vec()));
                        }
                    }
                }
            }
            for b in found {
                if si < n_actions {
                    let key: Vec<u32> = b[..norm.actions[si].num_params].to_vec();
                    if g.distinct_objects && (1..key.len()).any(|i| key[..i].contains(&key[i])) {
                        continue;
                    }
                    if seen_actions.insert((si, key.clone())) {
                        let a = &norm.actions[si];
                        for e in &a.add {
                            new_facts |= facts.insert(ground_atom(e, &key));
                        }
                        if !a.effects.is_empty() {
                            instances_of[si].push(key.clone());
                            new_facts = true;
                        }
                        reach.actions.push((si, key));
                    }
                } else if si >= n_actions + n_rules {
                    let (ai, ei) = effect_of[si - n_actions - n_rules];
                    if seen_effects.insert((ai, ei, b.clone())) {
                        for e in &norm.actions[ai].effects[ei].add {
                            new_facts |= facts.insert(ground_atom(e, &b));
                        }
                        reach.effects.push((ai, ei, b));
                    }
                } else {
                    let ri = si - n_actions;
                    let head = ground_atom(&norm.rules[ri].head, &b);
                    if seen_rules.insert((ri, b.clone())) {
                        new_facts |= facts.insert(head);
                        reach.rules.push((ri, b));
                    }
                }
            }
        }
        if !new_facts {
            break;
        }
    }
    reach.facts = facts;
    reach
}

fn naive_join(
    g: &Grounder<'_>,
    schema: &Schema<'_>,
    facts: &FactDb,
    k: usize,
    binding: &mut [u32],
    out: &mut dyn FnMut(&[u32]),
) {
    if k == schema.pos.len() {
        naive_bind_free(g, schema, 0, binding, out);
        return;
    }
    let atom = schema.pos[k];
    let list = &facts.by_pred[atom.pred as usize];
    let known = atom.args.iter().enumerate().find_map(|(i, t)| match *t {
        Term::Const(o) => Some((i, o.0)),
        Term::Var(s) if binding[s as usize] != UNBOUND => Some((i, binding[s as usize])),
        _ => None,
    });
    let mut visit = |fact: &GroundAtom, binding: &mut [u32]| {
        let mut newly = Vec::new();
        let mut ok = true;
        for (i, t) in atom.args.iter().enumerate() {
            let o = fact.args.get(i).0;
            match *t {
                Term::Const(c) => ok = c.0 == o,
                Term::Var(s) if binding[s as usize] == UNBOUND => {
                    ok = g.of_type[schema.var_types[s as usize].index()][o as usize];
                    if ok {
                        binding[s as usize] = o;
                        newly.push(s);
                    }
                }
                Term::Var(s) => ok = binding[s as usize] == o,
            }
            if !ok {
                break;
            }
        }
        if ok && g.filters_hold(schema, binding) {
            naive_join(g, schema, facts, k + 1, binding, out);
        }
        for s in newly {
            binding[s as usize] = UNBOUND;
        }
    };
    match known {
        Some((pos, obj)) => {
            for &i in facts.index.get(&(atom.pred, pos as u32, obj)).map_or(&[][..], Vec::as_slice) {
                visit(&list[i as usize], binding);
            }
        }
        None => list.iter().for_each(|f| visit(f, binding)),
    }
}

fn naive_bind_free(g: &Grounder<'_>, schema: &Schema<'_>, i: usize, binding: &mut [u32], out: &mut dyn FnMut(&[u32])) {
    let Some(&slot) = schema.slots.get(i) else {
        if g.filters_hold(schema, binding) {
            out(binding);
        }
        return;
    };
    if binding[slot as usize] != UNBOUND {
        return naive_bind_free(g, schema, i + 1, binding, out);
    }
    for o in g.objects_of(schema.var_types[slot as usize]) {
        binding[slot as usize] = o.0;
        if g.filters_hold(schema, binding) {
            naive_bind_free(g, schema, i + 1, binding, out);
        }
    }
    binding[slot as usize] = UNBOUND;
}

/// Both reachabilities of a task given as text.
fn both(dtext: &str, ptext: &str, distinct_objects: bool) -> (Reach, Reach) {
    let d = parse_domain(dtext, "d").unwrap_or_else(|e| panic!("{e}\n{dtext}"));
    let p = parse_problem(ptext, "p", &d).unwrap_or_else(|e| panic!("{e}\n{ptext}"));
    let norm = normalize(&d, &p.goal, &crate::ground::inhabited_types(&d, &p));
    let init: FxHashSet<GroundAtom> = p.init.iter().filter(|a| !norm.preds[a.pred.index()].derived).copied().collect();
    let g = Grounder::new(&norm, &p.objects, &d.types, init, distinct_objects);
    let fast = g.run(&mut Meter::new(&Budget::unlimited(), Phase::Grounding)).unwrap();
    (fast, naive_run(&g))
}

fn assert_same(fast: &Reach, naive: &Reach) -> Result<(), TestCaseError> {
    prop_assert_eq!(&fast.facts.by_pred, &naive.facts.by_pred);
    prop_assert_eq!(&fast.actions, &naive.actions);
    prop_assert_eq!(&fast.rules, &naive.rules);
    prop_assert_eq!(&fast.effects, &naive.effects);
    Ok(())
}

/// A random typed task: recursive derived predicates (a transitive closure, a rule through
/// another derived predicate), statics, actions of up to three parameters with quantified,
/// negated and equality preconditions, and conditional and universal effects.
fn random_task(seed: u64) -> (String, String) {
    let mut r = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut next = move |n: u64| {
        r ^= r << 13;
        r ^= r >> 7;
        r ^= r << 17;
        r % n
    };
    let vars = ["?x", "?y", "?z"];
    let term = |next: &mut dyn FnMut(u64) -> u64, n_params: usize| {
        if n_params == 0 || next(5) == 0 { "c0".to_string() } else { vars[next(n_params as u64) as usize].to_string() }
    };
    let atom = |next: &mut dyn FnMut(u64) -> u64, n_params: usize, fluent_only: bool| {
        let names = ["b0", "b1", "b2", "r0", "r1", "s0", "s1", "f0"];
        let name = names[next(if fluent_only { 3 } else { names.len() as u64 }) as usize];
        let arity = match name {
            "b0" | "r1" | "s1" => 1,
            "f0" => 0,
            _ => 2,
        };
        let args: Vec<String> = (0..arity).map(|_| term(next, n_params)).collect();
        if args.is_empty() { format!("({name})") } else { format!("({name} {})", args.join(" ")) }
    };
    let mut dom = String::from(
        "(define (domain r) (:requirements :adl :derived-predicates) (:types obj) (:constants c0 - obj)
 (:predicates (b0 ?x - obj) (b1 ?x ?y - obj) (b2 ?x ?y - obj) (s0 ?x ?y - obj) (s1 ?x - obj) (f0)
   (r0 ?x ?y - obj) (r1 ?x - obj))
 (:derived (r0 ?x ?y - obj) (or (b1 ?x ?y) (exists (?z - obj) (and (r0 ?x ?z) (s0 ?z ?y)))))\n",
    );
    let r1 = match next(3) {
        0 => "(and (b0 ?x) (not (s1 ?x)))".to_string(),
        1 => "(exists (?y - obj) (and (r0 ?x ?y) (b2 ?y ?x)))".to_string(),
        _ => format!("(or {} (r1 c0))", atom(&mut next, 1, true)),
    };
    dom.push_str(&format!(" (:derived (r1 ?x - obj) {r1})\n"));
    for a in 0..2 + next(4) {
        let n = next(4) as usize;
        let params: String = vars[..n].iter().map(|v| format!(" {v} - obj")).collect();
        let mut pre: Vec<String> = Vec::new();
        for _ in 0..next(4) {
            let lit = atom(&mut next, n, false);
            pre.push(if next(4) == 0 { format!("(not {lit})") } else { lit });
        }
        if n >= 2 && next(3) == 0 {
            pre.push("(not (= ?x ?y))".into());
        }
        if next(4) == 0 {
            pre.push(format!("(exists (?w - obj) (and (b1 ?w {}) (not (b0 ?w))))", term(&mut next, n)));
        }
        let mut eff: Vec<String> = (0..1 + next(2)).map(|_| atom(&mut next, n, true)).collect();
        if next(2) == 0 {
            eff.push(format!("(not {})", atom(&mut next, n, true)));
        }
        match next(4) {
            0 => eff.push(format!("(when {} {})", atom(&mut next, n, false), atom(&mut next, n, true))),
            1 => eff.push("(forall (?w - obj) (when (s0 ?w c0) (b1 ?w c0)))".into()),
            _ => {}
        }
        dom.push_str(&format!(
            " (:action a{a} :parameters ({params}) :precondition (and {}) :effect (and {}))\n",
            pre.join(" "),
            eff.join(" ")
        ));
    }
    dom.push(')');
    let objects = ["o1", "o2", "o3"];
    let all = ["c0", "o1", "o2", "o3"];
    let mut init = Vec::new();
    for p in ["b0", "s1"] {
        for o in all {
            if next(3) == 0 {
                init.push(format!("({p} {o})"));
            }
        }
    }
    for p in ["b1", "b2", "s0"] {
        for x in all {
            for y in all {
                if next(5) == 0 {
                    init.push(format!("({p} {x} {y})"));
                }
            }
        }
    }
    let prob = format!(
        "(define (problem r) (:domain r) (:objects {} - obj) (:init {}) (:goal (r1 o{})))",
        objects.join(" "),
        init.join(" "),
        1 + next(3)
    );
    (dom, prob)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn semi_naive_reachability_is_the_naive_fixed_point_in_the_same_order(seed in any::<u64>(), distinct in any::<bool>()) {
        let (d, p) = random_task(seed);
        let (fast, naive) = both(&d, &p, distinct);
        assert_same(&fast, &naive)?;
        prop_assert!(fast.visits <= naive.visits, "{} > {}", fast.visits, naive.visits);
    }
}

/// `(:derived (p0) (p1))` ... `(:derived (pn) (base))`, each rule listed before the one it
/// waits for: the naive fixed point found one fact per round, n rounds of n schemas.
pub(crate) fn chain_task(n: usize) -> (String, String) {
    let preds: String = (0..=n).map(|i| format!(" (p{i})")).collect();
    let rules: String = (0..n).map(|i| format!(" (:derived (p{i}) (p{}))\n", i + 1)).collect();
    let d = format!(
        "(define (domain chain) (:requirements :derived-predicates) (:predicates (base) (done){preds})\n{rules} (:derived (p{n}) (base))\n (:action finish :parameters () :precondition (p0) :effect (done)))"
    );
    (d, "(define (problem c) (:domain chain) (:init (base)) (:goal (done)))".to_string())
}

#[test]
fn a_rule_chain_is_visited_a_linear_number_of_times() {
    let (d, p) = chain_task(200);
    let (fast, naive) = both(&d, &p, false);
    assert_same(&fast, &naive).unwrap();
    assert!(naive.visits > 200 * 200, "{}", naive.visits); // what the chain cost before
    let n = 10_000;
    let (d, p) = chain_task(n);
    let domain = parse_domain(&d, "d").unwrap();
    let problem = parse_problem(&p, "p", &domain).unwrap();
    let norm = normalize(&domain, &problem.goal, &crate::ground::inhabited_types(&domain, &problem));
    let init: FxHashSet<GroundAtom> = problem.init.iter().copied().collect();
    let g = Grounder::new(&norm, &problem.objects, &domain.types, init, false);
    let reach = g.run(&mut Meter::new(&Budget::unlimited(), Phase::Grounding)).unwrap();
    assert_eq!(reach.rules.len(), n + 1);
    assert_eq!(reach.actions.len(), 1);
    // Each rule (and the action) once in the first round, then once again after the fact
    // it reads appeared: 2 (n + 2) - 1, where each of the naive fixed point's n + 2 rounds
    // looked at all n + 2 schemas.
    assert_eq!(reach.visits, 2 * (n + 2) - 1);
}
