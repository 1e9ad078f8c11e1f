//! Relaxed reachability: the least fixed point of facts, actions and rules reachable from the
//! initial state when negative conditions and counts are ignored (they can only prune). Its
//! instances are exactly the ground actions and rules worth keeping.

use vispred_core::{FxHashMap, FxHashSet, GroundAtom, ObjectId, Objects, Slot, Term, TypeId, TypeTable};

use super::normalize::{NAtom, NLit, Normalized, lit_slots};

pub(crate) const UNBOUND: u32 = u32::MAX;

/// Facts found so far, with an index by (predicate, argument position, object).
#[derive(Default)]
pub(crate) struct FactDb {
    pub set: FxHashSet<GroundAtom>,
    pub by_pred: Vec<Vec<GroundAtom>>,
    index: FxHashMap<(u32, u32, u32), Vec<u32>>,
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
struct Schema<'a> {
    var_types: &'a [TypeId],
    /// Slots that must be bound for an instance.
    slots: Vec<Slot>,
    pos: Vec<&'a NAtom>,
    filters: Vec<&'a NLit>,
    /// For a conditional effect: its action, whose reachable instances bind the parameters
    /// before the condition's atoms are joined.
    seed: Option<(usize, usize)>,
}

pub(crate) struct Reach {
    pub facts: FactDb,
    /// Reachable (action, parameter binding) pairs, in discovery order.
    pub actions: Vec<(usize, Vec<u32>)>,
    /// Reachable (rule, slot binding) pairs; unused slots are `UNBOUND`.
    pub rules: Vec<(usize, Vec<u32>)>,
    /// Reachable (action, conditional effect, slot binding) triples, in discovery order.
    pub effects: Vec<(usize, usize, Vec<u32>)>,
}

pub(crate) struct Grounder<'a> {
    pub norm: &'a Normalized,
    /// `static_pred[p]`: no action changes predicate p.
    pub static_pred: Vec<bool>,
    pub init: FxHashSet<GroundAtom>,
    by_type: Vec<Vec<ObjectId>>,
    of_type: Vec<Vec<bool>>,
    /// Drop action instances that bind one object to two parameters.
    distinct_objects: bool,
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

    pub fn run(&self) -> Reach {
        let norm = self.norm;
        let mut facts = FactDb::new(norm.preds.len());
        let mut sorted_init: Vec<GroundAtom> = self.init.iter().copied().collect();
        sorted_init.sort_unstable();
        for a in sorted_init {
            facts.insert(a);
        }
        // Actions first, then rules: schema i < n_actions is action i.
        let mut schemas: Vec<Schema<'_>> = Vec::new();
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
        loop {
            let mut new_facts = false;
            for (si, schema) in schemas.iter().enumerate() {
                let mut counts: Vec<usize> = schema.pos.iter().map(|a| facts.by_pred[a.pred as usize].len()).collect();
                counts.extend(schema.seed.map(|(ai, _)| instances_of[ai].len()));
                if last_seen[si].as_ref() == Some(&counts) {
                    continue;
                }
                last_seen[si] = Some(counts);
                let mut found: Vec<Vec<u32>> = Vec::new();
                let mut binding = vec![UNBOUND; schema.var_types.len().max(1)];
                match schema.seed {
                    None => self.join(schema, &facts, 0, &mut binding, &mut |b| found.push(b.to_vec())),
                    Some((ai, n)) => {
                        for params in &instances_of[ai] {
                            binding[..n].copy_from_slice(params);
                            if self.filters_hold(schema, &binding) {
                                self.join(schema, &facts, 0, &mut binding, &mut |b| found.push(b.to_vec()));
                            }
                        }
                    }
                }
                for b in found {
                    if si < n_actions {
                        let key: Vec<u32> = b[..norm.actions[si].num_params].to_vec();
                        if self.distinct_objects && (1..key.len()).any(|i| key[..i].contains(&key[i])) {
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
                            reach_actions.push((si, key));
                        }
                    } else if si >= n_actions + n_rules {
                        let (ai, ei) = effect_of[si - n_actions - n_rules];
                        if seen_effects.insert((ai, ei, b.clone())) {
                            for e in &norm.actions[ai].effects[ei].add {
                                new_facts |= facts.insert(ground_atom(e, &b));
                            }
                            reach_effects.push((ai, ei, b));
                        }
                    } else {
                        let ri = si - n_actions;
                        let head = ground_atom(&norm.rules[ri].head, &b);
                        if seen_rules.insert((ri, b.clone())) {
                            new_facts |= facts.insert(head);
                            reach_rules.push((ri, b));
                        }
                    }
                }
            }
            if !new_facts {
                break;
            }
        }
        Reach { facts, actions: reach_actions, rules: reach_rules, effects: reach_effects }
    }

    /// Enumerates bindings of `schema.slots` consistent with the facts (positive atoms), types
    /// and filters, calling `out` with each complete binding.
    fn join(&self, schema: &Schema<'_>, facts: &FactDb, k: usize, binding: &mut [u32], out: &mut dyn FnMut(&[u32])) {
        if k == schema.pos.len() {
            self.bind_free(schema, 0, binding, out);
            return;
        }
        let atom = schema.pos[k];
        let list = &facts.by_pred[atom.pred as usize];
        // Use the index on the first argument that is already known.
        let known = atom.args.iter().enumerate().find_map(|(i, t)| match *t {
            Term::Const(o) => Some((i, o.0)),
            Term::Var(s) if binding[s as usize] != UNBOUND => Some((i, binding[s as usize])),
            _ => None,
        });
        let mut visit = |fact: &GroundAtom, binding: &mut [u32]| {
            let mut newly = [0 as Slot; vispred_core::MAX_ARITY];
            let mut n_new = 0;
            let mut ok = true;
            for (i, t) in atom.args.iter().enumerate() {
                let o = fact.args.get(i).0;
                match *t {
                    Term::Const(c) => ok = c.0 == o,
                    Term::Var(s) => {
                        let cur = binding[s as usize];
                        if cur == UNBOUND {
                            if self.of_type[schema.var_types[s as usize].index()][o as usize] {
                                binding[s as usize] = o;
                                newly[n_new] = s;
                                n_new += 1;
                            } else {
                                ok = false;
                            }
                        } else {
                            ok = cur == o;
                        }
                    }
                }
                if !ok {
                    break;
                }
            }
            if ok && self.filters_hold(schema, binding) {
                self.join(schema, facts, k + 1, binding, out);
            }
            for &s in &newly[..n_new] {
                binding[s as usize] = UNBOUND;
            }
        };
        match known {
            Some((pos, obj)) => {
                if let Some(idx) = facts.index.get(&(atom.pred, pos as u32, obj)) {
                    for &i in idx {
                        visit(&list[i as usize], binding);
                    }
                }
            }
            None => {
                for fact in list {
                    visit(fact, binding);
                }
            }
        }
    }

    fn bind_free(&self, schema: &Schema<'_>, i: usize, binding: &mut [u32], out: &mut dyn FnMut(&[u32])) {
        let Some(&slot) = schema.slots.get(i) else {
            if self.filters_hold(schema, binding) {
                out(binding);
            }
            return;
        };
        if binding[slot as usize] != UNBOUND {
            return self.bind_free(schema, i + 1, binding, out);
        }
        for o in self.objects_of(schema.var_types[slot as usize]) {
            binding[slot as usize] = o.0;
            if self.filters_hold(schema, binding) {
                self.bind_free(schema, i + 1, binding, out);
            }
        }
        binding[slot as usize] = UNBOUND;
    }

    /// Filters whose terms are all bound must hold; others are checked later.
    fn filters_hold(&self, schema: &Schema<'_>, binding: &[u32]) -> bool {
        let get = |t: &Term| match *t {
            Term::Const(o) => Some(o.0),
            Term::Var(s) => Some(binding[s as usize]).filter(|&v| v != UNBOUND),
        };
        schema.filters.iter().all(|l| match l {
            NLit::Eq { a, b, positive } => match (get(a), get(b)) {
                (Some(x), Some(y)) => (x == y) == *positive,
                _ => true,
            },
            NLit::Atom { atom, .. } => {
                let vals: Option<Vec<u32>> = atom.args.iter().map(get).collect();
                match vals {
                    Some(v) => {
                        let ids: Vec<ObjectId> = v.into_iter().map(ObjectId).collect();
                        !self.init.contains(&GroundAtom::new(vispred_core::PredicateId(atom.pred), &ids))
                    }
                    None => true,
                }
            }
            NLit::Count { .. } => true,
        })
    }
}

pub(crate) fn ground_atom(a: &NAtom, binding: &[u32]) -> GroundAtom {
    let mut ids = [ObjectId(0); vispred_core::MAX_ARITY];
    for (slot, t) in ids.iter_mut().zip(&a.args) {
        *slot = match *t {
            Term::Const(o) => o,
            Term::Var(s) => ObjectId(binding[s as usize]),
        };
    }
    GroundAtom::new(vispred_core::PredicateId(a.pred), &ids[..a.args.len()])
}
