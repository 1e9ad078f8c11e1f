//! The join of one schema's positive atoms over the facts found so far, restricted to ranges of
//! each predicate's fact list (semi-naive evaluation), with the budget checked as it goes.

use vispred_core::{GroundAtom, ObjectId, Term};

use super::normalize::{NAtom, NLit};
use super::reach::{FactDb, Grounder, Schema, UNBOUND};
use crate::error::PlanError;
use crate::limits::Meter;

/// Which facts (positions in their predicate's list) and seed instances one join may use.
pub(super) struct Delta {
    atoms: Vec<(usize, usize)>,
    seed: (usize, usize),
}

impl Delta {
    pub fn seed(&self) -> (usize, usize) {
        self.seed
    }
}

/// A schema's fact counts at its last join and now: the joins that cover exactly the
/// bindings not joined before (each uses a new fact or instance, the first such one at
/// the delta's position; positions before it use old ones only, positions after it any).
pub(super) struct Ranges {
    deltas: Vec<Delta>,
}

impl Ranges {
    /// `counts` holds one count per positive atom, then the seed's instances if seeded;
    /// `before` the same at the schema's last join (`None` before its first).
    pub fn new(before: Option<&[usize]>, counts: &[usize], n_atoms: usize) -> Self {
        let seed_of = |c: &[usize]| c.get(n_atoms).copied().unwrap_or(0);
        let Some(old) = before else {
            let atoms = counts[..n_atoms].iter().map(|&c| (0, c)).collect();
            return Ranges { deltas: vec![Delta { atoms, seed: (0, seed_of(counts)) }] };
        };
        let mut deltas = Vec::new();
        if seed_of(old) < seed_of(counts) {
            let atoms = counts[..n_atoms].iter().map(|&c| (0, c)).collect();
            deltas.push(Delta { atoms, seed: (seed_of(old), seed_of(counts)) });
        }
        for d in 0..n_atoms {
            if old[d] >= counts[d] {
                continue;
            }
            let atoms = (0..n_atoms)
                .map(|k| match k.cmp(&d) {
                    std::cmp::Ordering::Less => (0, old[k]),
                    std::cmp::Ordering::Equal => (old[k], counts[k]),
                    std::cmp::Ordering::Greater => (0, counts[k]),
                })
                .collect();
            deltas.push(Delta { atoms, seed: (0, seed_of(old)) });
        }
        Ranges { deltas }
    }

    pub fn deltas(&self) -> &[Delta] {
        &self.deltas
    }
}

/// The bindings one schema's joins found, each with its key: the seed instance, the fact of
/// each atom in join order, and the object of each free slot, as positions. A full join
/// enumerates bindings in the order of their keys, so sorting by key lists a semi-naive join's
/// bindings as the full join would.
pub(super) struct Found {
    key_len: usize,
    binding_len: usize,
    seeded: usize,
    n_atoms: usize,
    key: Vec<u32>,
    keys: Vec<u32>,
    bindings: Vec<u32>,
    order: Vec<u32>,
}

impl Found {
    pub fn new(schema: &Schema<'_>) -> Self {
        let seeded = usize::from(schema.seed.is_some());
        let key_len = seeded + schema.pos.len() + schema.slots.len();
        Found {
            key_len,
            binding_len: schema.var_types.len().max(1),
            seeded,
            n_atoms: schema.pos.len(),
            key: vec![0; key_len],
            keys: Vec::new(),
            bindings: Vec::new(),
            order: Vec::new(),
        }
    }

    pub fn set_seed(&mut self, i: u32) {
        self.key[0] = i;
    }

    fn set_fact(&mut self, k: usize, i: u32) {
        self.key[self.seeded + k] = i;
    }

    fn set_free(&mut self, i: usize, pos: u32) {
        self.key[self.seeded + self.n_atoms + i] = pos;
    }

    fn push(&mut self, binding: &[u32]) {
        self.keys.extend_from_slice(&self.key);
        self.bindings.extend_from_slice(binding);
    }

    fn bytes_per_binding(&self) -> usize {
        (self.key_len + self.binding_len) * std::mem::size_of::<u32>()
    }

    pub fn sort(&mut self) {
        let n = self.bindings.len() / self.binding_len;
        self.order = (0..n as u32).collect();
        if self.key_len > 0 {
            let (keys, w) = (&self.keys, self.key_len);
            self.order.sort_unstable_by(|&a, &b| {
                keys[a as usize * w..(a as usize + 1) * w].cmp(&keys[b as usize * w..(b as usize + 1) * w])
            });
        }
    }

    /// The bindings in key order (after [`Found::sort`]).
    pub fn iter(&self) -> impl Iterator<Item = &[u32]> {
        let w = self.binding_len;
        self.order.iter().map(move |&i| &self.bindings[i as usize * w..(i as usize + 1) * w])
    }
}

impl Grounder<'_> {
    /// Enumerates bindings of `schema.slots` consistent with the facts `delta` allows
    /// (positive atoms), types and filters, adding each complete binding to `found`.
    #[allow(clippy::too_many_arguments)] // one recursion's state, passed down as it is
    pub(super) fn join(
        &self,
        schema: &Schema<'_>,
        facts: &FactDb,
        delta: &Delta,
        k: usize,
        binding: &mut [u32],
        found: &mut Found,
        meter: &mut Meter,
    ) -> Result<(), PlanError> {
        if k == schema.pos.len() {
            return self.bind_free(schema, 0, binding, found, meter);
        }
        let atom = schema.pos[k];
        let (lo, hi) = delta.atoms[k];
        if lo >= hi {
            return Ok(());
        }
        // Use the index on the first argument that is already known.
        let known = atom.args.iter().enumerate().find_map(|(i, t)| match *t {
            Term::Const(o) => Some((i, o.0)),
            Term::Var(s) if binding[s as usize] != UNBOUND => Some((i, binding[s as usize])),
            _ => None,
        });
        match known {
            Some((pos, obj)) => {
                if let Some(idx) = facts.index.get(&(atom.pred, pos as u32, obj)) {
                    let from = idx.partition_point(|&i| (i as usize) < lo);
                    for &i in idx[from..].iter().take_while(|&&i| (i as usize) < hi) {
                        self.visit(schema, facts, delta, k, i, binding, found, meter)?;
                    }
                }
            }
            None => {
                for i in lo..hi {
                    self.visit(schema, facts, delta, k, i as u32, binding, found, meter)?;
                }
            }
        }
        Ok(())
    }

    /// Binds atom `k` of `schema` to fact `i` of its predicate if it matches, and joins on.
    #[allow(clippy::too_many_arguments)]
    fn visit(
        &self,
        schema: &Schema<'_>,
        facts: &FactDb,
        delta: &Delta,
        k: usize,
        i: u32,
        binding: &mut [u32],
        found: &mut Found,
        meter: &mut Meter,
    ) -> Result<(), PlanError> {
        meter.tick()?;
        let atom: &NAtom = schema.pos[k];
        let fact = &facts.by_pred[atom.pred as usize][i as usize];
        let mut newly = [0 as vispred_core::Slot; vispred_core::MAX_ARITY];
        let mut n_new = 0;
        let mut ok = true;
        for (pos, t) in atom.args.iter().enumerate() {
            let o = fact.args.get(pos).0;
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
        let mut result = Ok(());
        if ok && self.filters_hold(schema, binding) {
            found.set_fact(k, i);
            result = self.join(schema, facts, delta, k + 1, binding, found, meter);
        }
        for &s in &newly[..n_new] {
            binding[s as usize] = UNBOUND;
        }
        result
    }

    fn bind_free(
        &self,
        schema: &Schema<'_>,
        i: usize,
        binding: &mut [u32],
        found: &mut Found,
        meter: &mut Meter,
    ) -> Result<(), PlanError> {
        let Some(&slot) = schema.slots.get(i) else {
            if self.filters_hold(schema, binding) {
                found.push(binding);
                meter.grow(found.bytes_per_binding());
            }
            return Ok(());
        };
        if binding[slot as usize] != UNBOUND {
            found.set_free(i, 0);
            return self.bind_free(schema, i + 1, binding, found, meter);
        }
        let mut result = Ok(());
        for (pos, o) in self.objects_of(schema.var_types[slot as usize]).iter().enumerate() {
            if let Err(e) = meter.tick() {
                result = Err(e);
                break;
            }
            binding[slot as usize] = o.0;
            if self.filters_hold(schema, binding) {
                found.set_free(i, pos as u32);
                if let Err(e) = self.bind_free(schema, i + 1, binding, found, meter) {
                    result = Err(e);
                    break;
                }
            }
        }
        binding[slot as usize] = UNBOUND;
        result
    }

    /// Filters whose terms are all bound must hold; others are checked later.
    pub(super) fn filters_hold(&self, schema: &Schema<'_>, binding: &[u32]) -> bool {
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
