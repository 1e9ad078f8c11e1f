//! Relaxed reachability: the least fixed point of facts, actions and rules reachable from the
//! initial state when negative conditions and counts are ignored (they can only prune). Its
//! instances are exactly the ground actions and rules worth keeping.
//!
//! The fixed point is semi-naive: a schema (action, rule or conditional effect, seen as a
//! join) is looked at only when a predicate of its body gained facts (or its action an
//! instance), and joined then only over the bindings that use at least one new fact. Before,
//! each round looked at every schema and joined the changed ones in full, so a chain of n rules
//! `(p_i) <- (p_i+1)`, one new fact per round, cost n rounds of n schemas. The schemas are still
//! visited in the naive fixed point's rounds, and each join's new bindings listed in the order
//! a full join lists them, so facts, actions and rules come out in the same order as before
//! (which the learner's search ties depend on).

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use vispred_core::{FxHashMap, FxHashSet, GroundAtom, ObjectId, Objects, Slot, Term, TypeId, TypeTable};

use super::join::{Found, Ranges};
use super::normalize::{NAtom, NLit, Normalized, lit_slots};
use crate::error::PlanError;
use crate::limits::Meter;

pub(crate) use super::join::ground_atom;

pub(crate) const UNBOUND: u32 = u32::MAX;

/// Facts found so far, with an index by (predicate, argument position, object). Lists only
/// grow, so a fact's position in its predicate's list says when it was found.
#[derive(Default)]
pub(crate) struct FactDb {
    pub set: FxHashSet<GroundAtom>,
    pub by_pred: Vec<Vec<GroundAtom>>,
    pub(super) index: FxHashMap<(u32, u32, u32), Vec<u32>>,
}

impl FactDb {
    fn new(n_preds: usize) -> Self {
        FactDb { by_pred: vec![Vec::new(); n_preds], ..Default::default() }
    }

    pub fn insert(&mut self, a: GroundAtom) -> bool {
        if !self.set.insert(a) {
            return false;
        }
        let list = &mut self.by_pred[a.pred.index()];
        let idx = list.len() as u32;
        for (pos, o) in a.args.iter().enumerate() {
            self.index.entry((a.pred.0, pos as u32, o.0)).or_default().push(idx);
        }
        list.push(a);
        true
    }
}

/// A rule or action viewed as a join: positive atoms in join order, then filters.
pub(super) struct Schema<'a> {
    pub var_types: &'a [TypeId],
    /// Slots that must be bound for an instance.
    pub slots: Vec<Slot>,
    pub pos: Vec<&'a NAtom>,
    pub filters: Vec<&'a NLit>,
    /// For a conditional effect: its action, whose reachable instances bind the parameters
    /// before the condition's atoms are joined.
    pub seed: Option<(usize, usize)>,
}

/// The schemas of a model: actions first, then rules (schema i < n_actions is action i), then
/// conditional effects (schema n_actions + n_rules + k is `effect_of[k]`, an (action, effect)
/// pair). `readers[p]`: the schemas joining predicate p; `seeded[a]`: the effect schemas of
/// action a.
struct Schemas<'a> {
    schemas: Vec<Schema<'a>>,
    effect_of: Vec<(usize, usize)>,
    readers: Vec<Vec<usize>>,
    seeded: Vec<Vec<usize>>,
}

pub(crate) struct Reach {
    pub facts: FactDb,
    /// Reachable (action, parameter binding) pairs, in discovery order.
    pub actions: Vec<(usize, Vec<u32>)>,
    /// Reachable (rule, slot binding) pairs; unused slots are `UNBOUND`.
    pub rules: Vec<(usize, Vec<u32>)>,
    /// Reachable (action, conditional effect, slot binding) triples, in discovery order.
    pub effects: Vec<(usize, usize, Vec<u32>)>,
    /// Schemas looked at for new facts to join, each time counted (linear in the schemas for a
    /// rule chain; the naive rounds looked at every schema in each of n rounds). Read by the
    /// tests, which count work instead of timing it.
    #[cfg_attr(not(test), allow(dead_code))]
    pub visits: usize,
}

pub(crate) struct Grounder<'a> {
    pub norm: &'a Normalized,
    /// `static_pred[p]`: no action changes predicate p.
    pub static_pred: Vec<bool>,
    pub init: FxHashSet<GroundAtom>,
    pub(super) by_type: Vec<Vec<ObjectId>>,
    pub(super) of_type: Vec<Vec<bool>>,
    /// Drop action instances that bind one object to two parameters.
    distinct_objects: bool,
}

/// Schemas to join, visited as the naive fixed point's rounds visit them: a round goes through
/// the schemas in index order, and a schema whose body gained facts is visited later in the same
/// round when its index is higher than the one being joined, in the next round otherwise.
struct Agenda {
    now: BinaryHeap<Reverse<usize>>,
    in_now: Vec<bool>,
    next: Vec<usize>,
    in_next: Vec<bool>,
}

impl Agenda {
    fn all(n: usize) -> Self {
        Agenda { now: (0..n).map(Reverse).collect(), in_now: vec![true; n], next: Vec::new(), in_next: vec![false; n] }
    }

    fn pop(&mut self) -> Option<usize> {
        if self.now.is_empty() {
            for si in self.next.drain(..) {
                self.in_next[si] = false;
                self.in_now[si] = true;
                self.now.push(Reverse(si));
            }
        }
        let Reverse(si) = self.now.pop()?;
        self.in_now[si] = false;
        Some(si)
    }

    /// Schemas `woken` have new facts to join, found while joining schema `current`.
    fn wake(&mut self, woken: &[usize], current: usize) {
        for &si in woken {
            if si > current {
                if !self.in_now[si] {
                    self.in_now[si] = true;
                    self.now.push(Reverse(si));
                }
            } else if !self.in_next[si] {
                self.in_next[si] = true;
                self.next.push(si);
            }
        }
    }
}

impl<'a> Grounder<'a> {
    pub fn new(
        norm: &'a Normalized,
        objects: &'a Objects,
        types: &'a TypeTable,
        init: FxHashSet<GroundAtom>,
        distinct_objects: bool,
    ) -> Self {
        let mut static_pred = vec![true; norm.preds.len()];
        for (p, np) in norm.preds.iter().enumerate() {
            if np.derived {
                static_pred[p] = false;
            }
        }
        for a in &norm.actions {
            let conditional = a.effects.iter().flat_map(|e| e.add.iter().chain(&e.del));
            for e in a.add.iter().chain(&a.del).chain(conditional) {
                static_pred[e.pred as usize] = false;
            }
        }
        let by_type = objects.by_type(types);
        let of_type = by_type
            .iter()
            .map(|objs| {
                let mut v = vec![false; objects.len()];
                objs.iter().for_each(|o| v[o.index()] = true);
                v
            })
            .collect();
        Grounder { norm, static_pred, init, by_type, of_type, distinct_objects }
    }

    pub fn objects_of(&self, ty: TypeId) -> &[ObjectId] {
        &self.by_type[ty.index()]
    }

    fn schema(
        &self,
        var_types: &'a [TypeId],
        mut slots: Vec<Slot>,
        body: &'a [NLit],
        seed: Option<(usize, usize)>,
    ) -> Schema<'a> {
        let mut pos: Vec<&NAtom> = Vec::new();
        let mut filters = Vec::new();
        for l in body {
            match l {
                NLit::Atom { atom, positive: true } => pos.push(atom),
                NLit::Atom { atom, positive: false } if self.static_pred[atom.pred as usize] => filters.push(l),
                NLit::Eq { .. } => filters.push(l),
                _ => {}
            }
            slots.extend(lit_slots(l));
        }
        slots.sort_unstable();
        slots.dedup();
        // Join order: greedily the atom sharing most variables with what is bound already.
        let mut ordered = Vec::with_capacity(pos.len());
        let mut bound: Vec<Slot> = seed.map_or(Vec::new(), |(_, n)| (0..n as Slot).collect());
        while !pos.is_empty() {
            let score = |a: &NAtom| {
                let shared = a
                    .args
                    .iter()
                    .filter(|t| matches!(t, Term::Const(_)) || matches!(t, Term::Var(s) if bound.contains(s)))
                    .count();
                (shared, usize::MAX - a.args.len())
            };
            let best = (0..pos.len()).max_by_key(|&i| score(pos[i])).unwrap();
            let a = pos.remove(best);
            bound.extend(a.args.iter().filter_map(|t| if let Term::Var(s) = t { Some(*s) } else { None }));
            ordered.push(a);
        }
        Schema { var_types, slots, pos: ordered, filters, seed }
    }

    /// Every schema the fixpoint joins, and whom to wake when a predicate gains a fact or an
    /// action an instance.
    fn schemas(&self) -> Schemas<'a> {
        let norm = self.norm;
        // Actions first, then rules: schema i < n_actions is action i.
        let mut schemas: Vec<Schema<'a>> = Vec::new();
        for a in &norm.actions {
            schemas.push(self.schema(&a.var_types, (0..a.num_params as Slot).collect(), &a.pre, None));
        }
        for r in &norm.rules {
            let head_slots =
                r.head.args.iter().filter_map(|t| if let Term::Var(s) = t { Some(*s) } else { None }).collect();
            schemas.push(self.schema(&r.var_types, head_slots, &r.body, None));
        }
        // Then conditional effects: schema n_actions + n_rules + k is effects[k].
        let mut effect_of = Vec::new();
        for (ai, a) in norm.actions.iter().enumerate() {
            for (ei, e) in a.effects.iter().enumerate() {
                schemas.push(self.schema(&a.var_types, e.slots.clone(), &e.cond, Some((ai, a.num_params))));
                effect_of.push((ai, ei));
            }
        }
        // Who joins again when a predicate gains a fact, or an action an instance.
        let mut readers: Vec<Vec<usize>> = vec![Vec::new(); norm.preds.len()];
        let mut seeded: Vec<Vec<usize>> = vec![Vec::new(); norm.actions.len()];
        for (si, schema) in schemas.iter().enumerate() {
            for a in &schema.pos {
                let r = &mut readers[a.pred as usize];
                if r.last() != Some(&si) {
                    r.push(si);
                }
            }
            if let Some((ai, _)) = schema.seed {
                seeded[ai].push(si);
            }
        }
        Schemas { schemas, effect_of, readers, seeded }
    }

    /// The reachable facts and instances, or the budget's error once `meter` runs out.
    pub fn run(&self, meter: &mut Meter) -> Result<Reach, PlanError> {
        let norm = self.norm;
        let mut facts = FactDb::new(norm.preds.len());
        let mut sorted_init: Vec<GroundAtom> = self.init.iter().copied().collect();
        sorted_init.sort_unstable();
        for a in sorted_init {
            facts.insert(a);
        }
        let Schemas { schemas, effect_of, readers, seeded } = self.schemas();
        let n_actions = norm.actions.len();
        let n_rules = norm.rules.len();
        let mut seen_effects: FxHashSet<(usize, usize, Vec<u32>)> = FxHashSet::default();
        // Reachable parameter bindings of the actions that have conditional effects.
        let mut instances_of: Vec<Vec<Vec<u32>>> = vec![Vec::new(); n_actions];
        let mut reach_effects = Vec::new();
        let mut last_seen: Vec<Option<Vec<usize>>> = vec![None; schemas.len()];
        let mut seen_actions: FxHashSet<(usize, Vec<u32>)> = FxHashSet::default();
        let mut seen_rules: FxHashSet<(usize, Vec<u32>)> = FxHashSet::default();
        let mut reach_actions = Vec::new();
        let mut reach_rules = Vec::new();
        let mut agenda = Agenda::all(schemas.len());
        let mut visits = 0;
        let insert = |a: GroundAtom, facts: &mut FactDb, agenda: &mut Agenda, si: usize| {
            if facts.insert(a) {
                agenda.wake(&readers[a.pred.index()], si);
            }
        };
        while let Some(si) = agenda.pop() {
            let schema = &schemas[si];
            let mut counts: Vec<usize> = schema.pos.iter().map(|a| facts.by_pred[a.pred as usize].len()).collect();
            counts.extend(schema.seed.map(|(ai, _)| instances_of[ai].len()));
            let before = last_seen[si].replace(counts.clone());
            let ranges = Ranges::new(before.as_deref(), &counts, schema.pos.len());
            visits += 1;
            let found = self.join_new(schema, &facts, &instances_of, &ranges, meter)?;
            for b in found.iter() {
                meter.tick()?;
                if si < n_actions {
                    let key: Vec<u32> = b[..norm.actions[si].num_params].to_vec();
                    if self.distinct_objects && (1..key.len()).any(|i| key[..i].contains(&key[i])) {
                        continue;
                    }
                    if seen_actions.insert((si, key.clone())) {
                        let a = &norm.actions[si];
                        for e in &a.add {
                            insert(ground_atom(e, &key), &mut facts, &mut agenda, si);
                        }
                        if !a.effects.is_empty() {
                            instances_of[si].push(key.clone());
                            agenda.wake(&seeded[si], si);
                        }
                        meter.grow(std::mem::size_of::<(usize, Vec<u32>)>() * 2 + key.len() * 8);
                        reach_actions.push((si, key));
                    }
                } else if si >= n_actions + n_rules {
                    let (ai, ei) = effect_of[si - n_actions - n_rules];
                    if seen_effects.insert((ai, ei, b.to_vec())) {
                        for e in &norm.actions[ai].effects[ei].add {
                            insert(ground_atom(e, b), &mut facts, &mut agenda, si);
                        }
                        meter.grow(std::mem::size_of::<(usize, usize, Vec<u32>)>() * 2 + b.len() * 8);
                        reach_effects.push((ai, ei, b.to_vec()));
                    }
                } else {
                    let ri = si - n_actions;
                    let head = ground_atom(&norm.rules[ri].head, b);
                    if seen_rules.insert((ri, b.to_vec())) {
                        insert(head, &mut facts, &mut agenda, si);
                        meter.grow(std::mem::size_of::<(usize, Vec<u32>)>() * 2 + b.len() * 8);
                        reach_rules.push((ri, b.to_vec()));
                    }
                }
            }
        }
        Ok(Reach { facts, actions: reach_actions, rules: reach_rules, effects: reach_effects, visits })
    }

    /// The bindings of `schema` that `ranges` allows (all of them on its first join, those
    /// that use a fact or instance new since its last join afterwards), in the order a full
    /// join lists them.
    fn join_new(
        &self,
        schema: &Schema<'_>,
        facts: &FactDb,
        instances_of: &[Vec<Vec<u32>>],
        ranges: &Ranges,
        meter: &mut Meter,
    ) -> Result<Found, PlanError> {
        let mut found = Found::new(schema);
        for delta in ranges.deltas() {
            let mut binding = vec![UNBOUND; schema.var_types.len().max(1)];
            match schema.seed {
                None => self.join(schema, facts, delta, 0, &mut binding, &mut found, meter)?,
                Some((ai, n)) => {
                    let (lo, hi) = delta.seed();
                    for (i, params) in instances_of[ai][lo..hi].iter().enumerate() {
                        meter.tick()?;
                        binding[..n].copy_from_slice(params);
                        found.set_seed((lo + i) as u32);
                        if self.filters_hold(schema, &binding) {
                            self.join(schema, facts, delta, 0, &mut binding, &mut found, meter)?;
                        }
                    }
                }
            }
        }
        found.sort();
        Ok(found)
    }
}

#[cfg(test)]
#[path = "reach_tests.rs"]
mod tests;
