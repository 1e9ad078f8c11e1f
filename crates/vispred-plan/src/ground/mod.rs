//! Grounding: normalise the lifted model, compute relaxed reachability, and instantiate the
//! reachable actions and axioms over dense fact ids (static facts folded away).

mod join;
mod normalize;
mod reach;
mod relevance;

use vispred_core::derived::stratify_graph;
use vispred_core::{CostTerm, Domain, FxHashMap, FxHashSet, GroundAtom, ObjectId, Problem, Slot, Term, TypeId};

use crate::error::{Phase, PlanError};
use crate::limits::{Budget, Meter};
use crate::task::{CountCond, CountSide, Fact, FactId, GroundAction, GroundEffect, GroundRule, GroundTask};
use normalize::{NCount, NLit, Normalized, normalize};
use reach::{Grounder, Reach, ground_atom};

/// How lifted actions are instantiated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GroundConfig {
    /// Skip action instances that bind one object to two parameters (the reference's
    /// `sesame_filter_nsrts_with_repeated_objects`): a robot's skill never takes one object
    /// twice, so models run in environments want this; arbitrary PDDL does not.
    pub distinct_objects: bool,
    /// Also drop the actions, effects and basic facts the goal does not depend on (Fast
    /// Downward's translator does): fewer states, the same optimal costs. Off, every action
    /// stays, including ones that change nothing, which is what exploring with a model being
    /// learned needs; derived facts nothing reads are dropped either way.
    pub goal_relevance: bool,
    /// Order the ground actions by name, as Fast Downward's translator orders its operators.
    /// Ties in the relaxed heuristics and in the search fall by action order, so they then
    /// fall more nearly as Fast Downward's do (facts keep grounding order, so ties between
    /// facts still follow the problem file). Off, actions stay in grounding order (schema by
    /// schema, bindings in declaration order). `vispred plan` turns it on; the learner keeps
    /// grounding order, with which its results were measured.
    pub sort_by_name: bool,
}

/// What the instance of HLA `hla` with `binding` costs: with `:metric minimize
/// (total-cost)`, its `total-cost` increase (0 without one); without a metric, 1 (Fast
/// Downward's rule).
pub(crate) fn action_cost(domain: &Domain, problem: &Problem, hla: usize, binding: &[u32]) -> Result<u32, PlanError> {
    if !problem.metric {
        return Ok(1);
    }
    match &domain.hlas[hla].cost {
        None => Ok(0),
        Some(CostTerm::Const(c)) => Ok(*c),
        Some(CostTerm::Function { function, args }) => {
            let objs: Vec<ObjectId> = args
                .iter()
                .map(|t| match t {
                    Term::Var(v) => ObjectId(binding[*v as usize]),
                    Term::Const(o) => *o,
                })
                .collect();
            problem.function_values.get(&(*function, objs.clone())).copied().ok_or_else(|| {
                let names: String = objs.iter().map(|o| format!(" {}", problem.objects.name(*o))).collect();
                PlanError::Invalid(format!(
                    "the problem gives no value for ({}{names}), which action `{}` costs",
                    domain.functions[*function].name, domain.hlas[hla].name
                ))
            })
        }
    }
}

/// Grounds `problem` of `domain`. Atoms of derived predicates in the problem's initial state
/// are ignored: derived atoms are always computed.
pub fn ground(domain: &Domain, problem: &Problem) -> Result<GroundTask, PlanError> {
    ground_with(domain, problem, &GroundConfig::default())
}

/// [`ground`] with instantiation settings.
pub fn ground_with(domain: &Domain, problem: &Problem, config: &GroundConfig) -> Result<GroundTask, PlanError> {
    ground_with_limits(domain, problem, config, &Budget::unlimited())
}

/// [`ground_with`] within `budget`: [`PlanError::Timeout`] once its deadline passes and
/// [`PlanError::OutOfMemory`] once the process holds more than its memory, checked every
/// thousand or so facts, bindings or instances, so grounding stops soon after either.
pub fn ground_with_limits(
    domain: &Domain,
    problem: &Problem,
    config: &GroundConfig,
    budget: &Budget,
) -> Result<GroundTask, PlanError> {
    let mut meter = Meter::new(budget, Phase::Grounding);
    meter.check()?;
    let mut task = ground_reachable(domain, problem, config, &mut meter)?;
    meter.check()?;
    relevance::prune_irrelevant(&mut task, config.goal_relevance);
    if config.sort_by_name {
        task.actions.sort_by(|a, b| a.name.cmp(&b.name));
    }
    Ok(task)
}

/// Every reachable action, axiom and fact, relevant or not.
pub(crate) fn ground_reachable(
    domain: &Domain,
    problem: &Problem,
    config: &GroundConfig,
    meter: &mut Meter,
) -> Result<GroundTask, PlanError> {
    let inhabited = inhabited_types(domain, problem);
    let norm = normalize(domain, &problem.goal, &inhabited);
    let init: FxHashSet<GroundAtom> =
        problem.init.iter().filter(|a| !norm.preds[a.pred.index()].derived).copied().collect();
    let grounder = Grounder::new(&norm, &problem.objects, &domain.types, init, config.distinct_objects);
    let reach = grounder.run(meter)?;
    let strata = pred_strata(&norm)?;
    let (facts, fact_of) = number_facts(&norm, problem, &reach, &grounder.static_pred, meter)?;
    let n_basic = facts.iter().take_while(|f| !norm.preds[f.atom.pred.index()].derived).count();
    let actions = ground_actions(domain, problem, &norm, &reach, &grounder, &fact_of, meter)?;
    let axiom_strata = ground_rules(&norm, &reach, &grounder, &strata, &facts, &fact_of, meter)?;
    let mut task = GroundTask {
        init: problem.init.iter().filter_map(|a| fact_of.get(a).copied()).filter(|&f| (f as usize) < n_basic).collect(),
        facts,
        n_basic,
        actions,
        axiom_strata,
        goal_pos: Vec::new(),
        goal_neg: Vec::new(),
        goal_unreachable: false,
        pred_names: norm.preds.iter().map(|p| p.name.clone()).collect(),
        metric: problem.metric,
        fact_of,
    };
    task.init.sort_unstable();
    task.init.dedup();
    set_goal(&mut task, &norm, &grounder);
    Ok(task)
}

/// Fact ids for the reachable facts: basic (changeable primitive) facts first, then derived
/// ones; static facts get none.
fn number_facts(
    norm: &Normalized,
    problem: &Problem,
    reach: &Reach,
    static_pred: &[bool],
    meter: &mut Meter,
) -> Result<(Vec<Fact>, FxHashMap<GroundAtom, FactId>), PlanError> {
    let mut facts = Vec::new();
    let mut fact_of: FxHashMap<GroundAtom, FactId> = FxHashMap::default();
    let name_of = |a: &GroundAtom| {
        let mut s = format!("({}", norm.preds[a.pred.index()].name);
        for o in a.args.iter() {
            s.push(' ');
            s.push_str(problem.objects.name(o));
        }
        s.push(')');
        s
    };
    for derived in [false, true] {
        for (p, atoms) in reach.facts.by_pred.iter().enumerate() {
            if norm.preds[p].derived != derived || (!derived && static_pred[p]) {
                continue;
            }
            for a in atoms {
                meter.tick()?;
                fact_of.insert(*a, facts.len() as FactId);
                facts.push(Fact { atom: *a, name: name_of(a) });
            }
        }
    }
    Ok((facts, fact_of))
}

/// The reachable action instances over fact ids, with their conditional effects attached and
/// simplified, and every fact list sorted.
fn ground_actions(
    domain: &Domain,
    problem: &Problem,
    norm: &Normalized,
    reach: &Reach,
    grounder: &Grounder<'_>,
    fact_of: &FxHashMap<GroundAtom, FactId>,
    meter: &mut Meter,
) -> Result<Vec<GroundAction>, PlanError> {
    let is_static = |a: &GroundAtom| grounder.static_pred[a.pred.index()];
    let mut actions = Vec::with_capacity(reach.actions.len());
    for (ai, binding) in &reach.actions {
        meter.tick()?;
        let na = &norm.actions[*ai];
        let hla = &domain.hlas[na.hla];
        let mut act = GroundAction {
            name: String::new(),
            hla: na.hla,
            args: binding.iter().map(|&o| ObjectId(o)).collect(),
            pre_pos: Vec::new(),
            pre_neg: Vec::new(),
            add: Vec::new(),
            del: Vec::new(),
            effects: Vec::new(),
            cost: action_cost(domain, problem, na.hla, binding)?,
        };
        act.name = format!(
            "({}{})",
            hla.name,
            act.args.iter().map(|o| format!(" {}", problem.objects.name(*o))).collect::<String>()
        );
        let (pre_pos, pre_neg) = ground_condition(&na.pre, binding, fact_of, &is_static)
            .expect("a reachable action's positive precondition is reachable");
        act.pre_pos = pre_pos;
        act.pre_neg = pre_neg;
        act.add = na.add.iter().map(|e| fact_of[&ground_atom(e, binding)]).collect();
        act.del = na.del.iter().filter_map(|e| fact_of.get(&ground_atom(e, binding)).copied()).collect();
        meter.grow(action_bytes(&act));
        actions.push(act);
    }
    add_conditional_effects(norm, &reach.effects, &reach.actions, fact_of, &is_static, &mut actions, meter)?;
    for act in &mut actions {
        meter.tick()?;
        simplify_effects(act);
        for v in [&mut act.pre_pos, &mut act.pre_neg, &mut act.add, &mut act.del] {
            v.sort_unstable();
            v.dedup();
        }
        let add = act.add.clone();
        act.del.retain(|f| !add.contains(f)); // delete-then-add: the add wins
    }
    Ok(actions)
}

/// The reachable axiom instances over fact ids, without duplicates, by stratum (empty strata
/// dropped).
fn ground_rules(
    norm: &Normalized,
    reach: &Reach,
    grounder: &Grounder<'_>,
    strata: &[usize],
    facts: &[Fact],
    fact_of: &FxHashMap<GroundAtom, FactId>,
    meter: &mut Meter,
) -> Result<Vec<Vec<GroundRule>>, PlanError> {
    let n_strata = strata.iter().copied().max().map_or(0, |m| m + 1);
    let mut axiom_strata: Vec<Vec<GroundRule>> = vec![Vec::new(); n_strata];
    let mut seen_rules: FxHashSet<GroundRule> = FxHashSet::default();
    for (ri, binding) in &reach.rules {
        meter.tick()?;
        let nr = &norm.rules[*ri];
        let head = fact_of[&ground_atom(&nr.head, binding)];
        let mut rule = GroundRule { head, pos: Vec::new(), neg: Vec::new(), counts: Vec::new() };
        let mut possible = true;
        for l in &nr.body {
            match l {
                NLit::Atom { atom, positive } => {
                    let g = ground_atom(atom, binding);
                    if grounder.static_pred[g.pred.index()] {
                        continue;
                    }
                    match (fact_of.get(&g), positive) {
                        (Some(&f), true) => rule.pos.push(f),
                        (Some(&f), false) => rule.neg.push(f),
                        (None, true) => possible = false,
                        (None, false) => {}
                    }
                }
                NLit::Eq { .. } => {} // checked while joining
                NLit::Count { op, negated, lhs, rhs } => {
                    let mut side = |c: &NCount| -> Result<CountSide, PlanError> {
                        Ok(match c {
                            NCount::Int(i) => CountSide::Int(*i),
                            NCount::Atoms { atom, slots } => CountSide::Facts(count_facts(
                                grounder,
                                atom,
                                slots,
                                binding,
                                &nr.var_types,
                                fact_of,
                                meter,
                            )?),
                        })
                    };
                    let (lhs, rhs) = (side(lhs)?, side(rhs)?);
                    rule.counts.push(CountCond { op: *op, negated: *negated, lhs, rhs });
                }
            }
        }
        rule.pos.sort_unstable();
        rule.pos.dedup();
        rule.neg.sort_unstable();
        rule.neg.dedup();
        meter.grow(rule_bytes(&rule));
        if possible && seen_rules.insert(rule.clone()) {
            axiom_strata[strata[facts[head as usize].atom.pred.index()]].push(rule);
        }
    }
    axiom_strata.retain(|s| !s.is_empty());
    Ok(axiom_strata)
}

/// Per type, whether the problem has an object of it.
pub(crate) fn inhabited_types(domain: &Domain, problem: &Problem) -> Vec<bool> {
    problem.objects.by_type(&domain.types).iter().map(|objs| !objs.is_empty()).collect()
}

/// The fluent facts a conjunction of literals needs true and false under `binding`; `None`
/// when a positive literal is unreachable. Static literals are left out: positive ones hold by
/// reachability, negative ones were checked while joining.
fn ground_condition(
    lits: &[NLit],
    binding: &[u32],
    fact_of: &FxHashMap<GroundAtom, FactId>,
    is_static: &dyn Fn(&GroundAtom) -> bool,
) -> Option<(Vec<FactId>, Vec<FactId>)> {
    let (mut pos, mut neg) = (Vec::new(), Vec::new());
    for l in lits {
        if let NLit::Atom { atom, positive } = l {
            let g = ground_atom(atom, binding);
            if is_static(&g) {
                continue;
            }
            match (fact_of.get(&g), positive) {
                (Some(&f), true) => pos.push(f),
                (Some(&f), false) => neg.push(f),
                (None, true) => return None,
                (None, false) => {}
            }
        }
    }
    Some((pos, neg))
}

/// Attaches the reachable conditional effect instances to their actions; those whose
/// condition is static (true here) join the action's plain effects.
fn add_conditional_effects(
    norm: &Normalized,
    instances: &[(usize, usize, Vec<u32>)],
    reached_actions: &[(usize, Vec<u32>)],
    fact_of: &FxHashMap<GroundAtom, FactId>,
    is_static: &dyn Fn(&GroundAtom) -> bool,
    actions: &mut [GroundAction],
    meter: &mut Meter,
) -> Result<(), PlanError> {
    if instances.is_empty() {
        return Ok(());
    }
    let index: FxHashMap<(usize, &[u32]), usize> =
        reached_actions.iter().enumerate().map(|(i, (ai, b))| ((*ai, b.as_slice()), i)).collect();
    for (ai, ei, binding) in instances {
        meter.tick()?;
        let na = &norm.actions[*ai];
        let Some(&act_i) = index.get(&(*ai, &binding[..na.num_params])) else {
            continue; // an instance the grounder dropped (repeated objects)
        };
        let e = &na.effects[*ei];
        let Some((mut cond_pos, mut cond_neg)) = ground_condition(&e.cond, binding, fact_of, is_static) else {
            continue;
        };
        let add: Vec<FactId> = e.add.iter().map(|a| fact_of[&ground_atom(a, binding)]).collect();
        let del: Vec<FactId> = e.del.iter().filter_map(|a| fact_of.get(&ground_atom(a, binding)).copied()).collect();
        if add.is_empty() && del.is_empty() {
            continue;
        }
        let act = &mut actions[act_i];
        // A condition the action's precondition already implies is no condition.
        cond_pos.retain(|f| !act.pre_pos.contains(f));
        cond_neg.retain(|f| !act.pre_neg.contains(f));
        if cond_pos.is_empty() && cond_neg.is_empty() {
            act.add.extend(add);
            act.del.extend(del);
        } else {
            for v in [&mut cond_pos, &mut cond_neg] {
                v.sort_unstable();
                v.dedup();
            }
            let (mut add, mut del) = (add, del);
            add.sort_unstable();
            add.dedup();
            del.sort_unstable();
            del.dedup();
            let effect = GroundEffect { cond_pos, cond_neg, add, del };
            meter.grow(effect_bytes(&effect));
            act.effects.push(effect);
        }
    }
    Ok(())
}

/// What a ground action holds on the heap, roughly (the budget's stand-in without /proc).
fn action_bytes(a: &GroundAction) -> usize {
    let facts = a.pre_pos.len() + a.pre_neg.len() + a.add.len() + a.del.len();
    std::mem::size_of::<GroundAction>() + a.name.len() + a.args.len() * 4 + facts * 4
}

fn effect_bytes(e: &GroundEffect) -> usize {
    std::mem::size_of::<GroundEffect>() + (e.cond_pos.len() + e.cond_neg.len() + e.add.len() + e.del.len()) * 4
}

fn rule_bytes(r: &GroundRule) -> usize {
    let counted: usize = r
        .counts
        .iter()
        .flat_map(|c| [&c.lhs, &c.rhs])
        .map(|s| if let CountSide::Facts(f) = s { f.len() * 4 } else { 0 })
        .sum();
    2 * std::mem::size_of::<GroundRule>() + (r.pos.len() + r.neg.len()) * 8 + counted * 2
}

/// Drops conditions that cannot matter, as Fast Downward's translator does: deleting a false
/// fact changes nothing, so a delete need not be conditioned on its fact being true; adding a
/// true fact changes nothing either, unless the action may also delete it (the add then wins
/// and is not idle). An effect whose condition empties joins the plain effects.
fn simplify_effects(act: &mut GroundAction) {
    if act.effects.is_empty() {
        return;
    }
    let deleted: FxHashSet<FactId> = act.del.iter().chain(act.effects.iter().flat_map(|e| &e.del)).copied().collect();
    let mut kept: Vec<GroundEffect> = Vec::with_capacity(act.effects.len());
    for e in std::mem::take(&mut act.effects) {
        let idle_add = |a: &FactId| e.cond_neg.contains(a) && !deleted.contains(a);
        let idle_del = |d: &FactId| e.cond_pos.contains(d);
        if !e.add.iter().any(idle_add) && !e.del.iter().any(idle_del) {
            kept.push(e);
            continue;
        }
        // Each literal with its own condition, grouped again by condition.
        let mut parts: Vec<GroundEffect> = Vec::new();
        let mut file = |pos: Vec<FactId>, neg: Vec<FactId>, f: FactId, add: bool| {
            let i = match parts.iter().position(|p| p.cond_pos == pos && p.cond_neg == neg) {
                Some(i) => i,
                None => {
                    parts.push(GroundEffect { cond_pos: pos, cond_neg: neg, add: Vec::new(), del: Vec::new() });
                    parts.len() - 1
                }
            };
            if add { parts[i].add.push(f) } else { parts[i].del.push(f) }
        };
        for &a in &e.add {
            let neg = if idle_add(&a) {
                e.cond_neg.iter().copied().filter(|&f| f != a).collect()
            } else {
                e.cond_neg.clone()
            };
            file(e.cond_pos.clone(), neg, a, true);
        }
        for &d in &e.del {
            file(e.cond_pos.iter().copied().filter(|&f| f != d).collect(), e.cond_neg.clone(), d, false);
        }
        for p in parts {
            if p.cond_pos.is_empty() && p.cond_neg.is_empty() {
                act.add.extend(&p.add);
                act.del.extend(&p.del);
            } else {
                kept.push(p);
            }
        }
    }
    act.effects = kept;
}

fn set_goal(task: &mut GroundTask, norm: &Normalized, grounder: &Grounder<'_>) {
    let Some(goal) = &norm.goal else {
        task.goal_unreachable = true;
        return;
    };
    for l in goal {
        match l {
            NLit::Atom { atom, positive } => {
                let g = ground_atom(atom, &[]);
                if grounder.static_pred[g.pred.index()] {
                    // Static facts never change: the goal literal is decided by the init.
                    if grounder.init.contains(&g) != *positive {
                        task.goal_unreachable = true;
                    }
                    continue;
                }
                match (task.fact_of.get(&g).copied(), *positive) {
                    (Some(f), true) => task.goal_pos.push(f),
                    (Some(f), false) => task.goal_neg.push(f),
                    (None, true) => task.goal_unreachable = true,
                    (None, false) => {}
                }
            }
            NLit::Eq { a, b, positive } => {
                if (a == b) != *positive {
                    task.goal_unreachable = true;
                }
            }
            NLit::Count { .. } => unreachable!("counts in goals are compiled into axioms"),
        }
    }
    task.goal_pos.sort_unstable();
    task.goal_pos.dedup();
    task.goal_neg.sort_unstable();
    task.goal_neg.dedup();
}

/// The reachable facts a count ranges over, for the outer binding `binding`.
fn count_facts(
    grounder: &Grounder<'_>,
    atom: &normalize::NAtom,
    slots: &[Slot],
    binding: &[u32],
    var_types: &[TypeId],
    fact_of: &FxHashMap<GroundAtom, FactId>,
    meter: &mut Meter,
) -> Result<Vec<FactId>, PlanError> {
    let mut b = binding.to_vec();
    let mut out = Vec::new();
    // Odometer over the counted slots' type domains.
    let domains: Vec<&[ObjectId]> = slots.iter().map(|&s| grounder.objects_of(var_types[s as usize])).collect();
    if domains.iter().all(|d| !d.is_empty()) {
        let mut idx = vec![0usize; slots.len()];
        'outer: loop {
            meter.tick()?;
            for (k, &s) in slots.iter().enumerate() {
                b[s as usize] = domains[k][idx[k]].0;
            }
            if let Some(&f) = fact_of.get(&ground_atom(atom, &b)) {
                out.push(f);
            }
            let mut k = slots.len();
            loop {
                if k == 0 {
                    break 'outer;
                }
                k -= 1;
                idx[k] += 1;
                if idx[k] < domains[k].len() {
                    break;
                }
                idx[k] = 0;
            }
        }
    }
    out.sort_unstable();
    out.dedup();
    Ok(out)
}

/// Stratum of every (normalised) predicate; derived predicates only matter.
fn pred_strata(norm: &Normalized) -> Result<Vec<usize>, PlanError> {
    let mut edges: Vec<Vec<(usize, bool)>> = vec![Vec::new(); norm.preds.len()];
    for r in &norm.rules {
        let h = r.head.pred as usize;
        for l in &r.body {
            match l {
                NLit::Atom { atom, positive } if norm.preds[atom.pred as usize].derived => {
                    edges[h].push((atom.pred as usize, !positive))
                }
                NLit::Count { lhs, rhs, .. } => {
                    for c in [lhs, rhs] {
                        if let NCount::Atoms { atom, .. } = c {
                            edges[h].push((atom.pred as usize, true));
                        }
                    }
                }
                _ => {}
            }
        }
    }
    stratify_graph(&edges).map_err(|cycle| {
        let names: Vec<&str> = cycle.iter().map(|&p| norm.preds[p].name.as_str()).collect();
        PlanError::Invalid(format!("derived predicates are not stratifiable: {}", names.join(" -> ")))
    })
}

/// Maps a fact back to the core atom when its predicate is one of the domain's.
pub fn domain_atom(task: &GroundTask, f: FactId, n_domain_preds: usize) -> Option<GroundAtom> {
    let a = task.facts[f as usize].atom;
    (a.pred.index() < n_domain_preds).then_some(a)
}
