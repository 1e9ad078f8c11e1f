//! Truth values of candidates on the dataset's states, computed once per (candidate, state)
//! and kept. Given predicates come from the environment's ground truth; grammar primitives
//! are evaluated natively (a feature test, or the assertion their program would ask, put to
//! the same perception backend); other programs run in the NSP runtime; derived candidates
//! are completed from the others' atoms by their rules. A candidate that fails on a state is
//! invalid from then on, on its own: the other candidates and the state are unaffected.

use std::sync::Arc;

use vispred_core::{
    AbstractState, DerivedRule, DerivedSet, Environment, GroundAtom, PredicateId, PredicateTable, State,
};
use vispred_nsp::{NspProgram, NspSet};
use vispred_perception::{Backend, Cache, Perceiver};

use crate::candidate::{CandId, Pool, Template};
use crate::data::{Dataset, StateIx};

/// Who answers the assertions of grammar primitives, and where answers are kept.
#[derive(Clone)]
pub struct Perception {
    pub backend: Arc<dyn Backend>,
    /// Answers are looked up and stored here when set (worth it for a VLM, not for the
    /// simulated backend, which recomputes an answer faster than a cache lookup).
    pub cache: Option<Arc<Cache>>,
    pub max_per_request: usize,
    /// An answer less confident than this is *unsure*: the learner counts the atom as
    /// unknown ([`Truths::unsure`]), not as what the answer said. 0: every answer is sure.
    pub unsure_below: f64,
}

/// Runs candidates written as programs (a perceiver over the same backend).
pub type ProgramRunner = Perceiver;

/// Why a candidate could not be evaluated on some state: it is invalid from then on.
#[derive(Clone, Debug, thiserror::Error)]
pub enum Invalid {
    /// The environment's ground truth of the given predicates failed.
    #[error("{0}")]
    Given(#[source] Arc<vispred_core::EnvError>),
    #[error("the state has no image, so crop_to_objects cannot be used")]
    NoImage,
    /// The objects' image box could not be cut.
    #[error("{0}")]
    Crop(String),
    /// A feature the candidate reads is missing or hidden.
    #[error("{0}")]
    Feature(#[source] vispred_core::StateError),
    /// Perception could not answer one of its assertions.
    #[error("`{text}`: {reason}")]
    Assertion { text: String, reason: String },
    /// Its program failed on some objects.
    #[error("{0}")]
    Program(#[source] Arc<vispred_nsp::CallError>),
    /// The perceiver could not run the programs at all.
    #[error("{0}")]
    Perceiver(#[source] Arc<vispred_perception::PerceptionError>),
    #[error("no program runner to evaluate it")]
    NoRunner,
    /// Its rule does not parse or check.
    #[error("{0}")]
    Rule(String),
    /// Its rule uses an invalid candidate.
    #[error("it uses `{0}`, which is invalid")]
    Dependency(String),
    /// The rules together do not stratify.
    #[error("{0}")]
    Rules(#[source] Arc<vispred_core::CoreError>),
}

/// One candidate's truth values: its true atoms on the states evaluated so far (always a
/// prefix of the dataset's states), or why it is invalid.
#[derive(Default)]
struct Row {
    invalid: Option<Invalid>,
    atoms: Vec<Box<[GroundAtom]>>,
    /// Per state with any: the atoms whose answers were unsure (true or not), sorted.
    unsure: vispred_core::FxHashMap<StateIx, Box<[GroundAtom]>>,
    /// Per state with unsure atoms: `atoms` with them (where a skill ran, an unknown atom may
    /// have held).
    views: vispred_core::FxHashMap<StateIx, Box<[GroundAtom]>>,
}

impl Row {
    fn is_live(&self) -> bool {
        self.invalid.is_none()
    }

    /// How many states (`0..evaluated()`) have been evaluated.
    fn evaluated(&self) -> usize {
        self.atoms.len()
    }

    /// Whether the row is valid and state `s` still to be evaluated.
    fn lacks(&self, s: usize) -> bool {
        self.is_live() && self.evaluated() <= s
    }
}

/// What evaluating truth values reads: the pool, the dataset, and who answers (the
/// environment's ground truth for given predicates, perception, the program runner).
#[derive(Clone, Copy)]
pub struct TruthContext<'a> {
    pub pool: &'a Pool,
    pub data: &'a Dataset,
    pub env: &'a dyn Environment,
    pub perception: &'a Perception,
    pub programs: Option<&'a ProgramRunner>,
}

/// The truth table of a pool on a dataset.
#[derive(Default)]
pub struct Truths {
    rows: Vec<Row>,
    rules: Vec<Option<DerivedRule>>,
    /// Requests made to the perception backend.
    requests: usize,
}

/// What one update evaluates: per candidate whether it is wanted, the given predicates as
/// their own table, and the program candidates as one NSP set.
struct Plan {
    wanted: Vec<bool>,
    given: Vec<CandId>,
    given_table: PredicateTable,
    programs: Option<(NspSet, Vec<CandId>)>,
}

impl Truths {
    pub fn new() -> Self {
        Self::default()
    }

    /// Requests made to the perception backend so far.
    pub fn requests(&self) -> usize {
        self.requests
    }

    pub fn is_valid(&self, c: CandId) -> bool {
        self.rows.get(c as usize).is_some_and(Row::is_live)
    }

    /// Why the candidate is invalid, if it is.
    pub fn invalid_reason(&self, c: CandId) -> Option<&Invalid> {
        self.rows.get(c as usize).and_then(|r| r.invalid.as_ref())
    }

    /// The candidate's true atoms in state `s` (empty for an invalid candidate).
    #[inline]
    pub fn atoms(&self, c: CandId, s: StateIx) -> &[GroundAtom] {
        match self.rows.get(c as usize) {
            Some(r) if r.is_live() => r.atoms.get(s as usize).map_or(&[][..], |a| a),
            _ => &[],
        }
    }

    /// The candidate's atoms in state `s` whose answers were less sure than
    /// [`Perception::unsure_below`] (whether they are among [`Truths::atoms`] or not): unknown
    /// to the learner. Sorted; empty for an invalid candidate.
    pub fn unsure(&self, c: CandId, s: StateIx) -> &[GroundAtom] {
        match self.rows.get(c as usize) {
            Some(r) if r.is_live() => r.unsure.get(&s).map_or(&[][..], |a| a),
            _ => &[],
        }
    }

    /// Whether some answer was unsure.
    pub fn any_unsure(&self) -> bool {
        self.rows.iter().any(|r| r.is_live() && !r.unsure.is_empty())
    }

    /// The candidate's atoms in state `s` with its unsure ones, any of which may have held:
    /// what intersection reads where a skill ran, so that no unsure answer rules out a
    /// precondition.
    #[inline]
    pub fn positive(&self, c: CandId, s: StateIx) -> &[GroundAtom] {
        match self.rows.get(c as usize) {
            Some(r) if r.is_live() && !r.views.is_empty() => {
                r.views.get(&s).map_or_else(|| self.atoms(c, s), |v| &v[..])
            }
            _ => self.atoms(c, s),
        }
    }

    /// The atoms of every candidate of `set` (sorted ids) in state `s`, with the unsure ones
    /// (`with_unsure`) or without them.
    fn state_bound(&self, set: &[CandId], s: StateIx, with_unsure: bool) -> Vec<GroundAtom> {
        let mut out = Vec::new();
        for &c in set {
            let (atoms, unsure) = (self.atoms(c, s), self.unsure(c, s));
            if with_unsure {
                let from = out.len();
                out.extend_from_slice(atoms);
                out.extend_from_slice(unsure);
                out[from..].sort_unstable();
                out.dedup();
            } else {
                out.extend(atoms.iter().filter(|a| unsure.binary_search(a).is_err()));
            }
        }
        out
    }

    /// The unsure atoms of every candidate of `set` (sorted ids) in state `s`, sorted.
    pub fn state_unsure(&self, set: &[CandId], s: StateIx) -> Vec<GroundAtom> {
        let mut out = Vec::new();
        for &c in set {
            out.extend_from_slice(self.unsure(c, s));
        }
        out
    }

    /// The atoms of every candidate of `set` (sorted ids) in state `s`, sorted.
    pub fn state_atoms(&self, set: &[CandId], s: StateIx) -> Vec<GroundAtom> {
        let mut out = Vec::with_capacity(set.iter().map(|&c| self.atoms(c, s).len()).sum());
        for &c in set {
            out.extend_from_slice(self.atoms(c, s));
        }
        out
    }

    /// [`Truths::state_atoms`] as a shared list, allocated once (scoring builds these for
    /// every state of every set it evaluates): collecting an iterator of known length into
    /// an `Arc` writes it in place, where a `Vec` would be copied.
    pub fn shared_state_atoms(&self, set: &[CandId], s: StateIx) -> std::sync::Arc<[GroundAtom]> {
        let n: usize = set.iter().map(|&c| self.atoms(c, s).len()).sum();
        let mut atoms = set.iter().flat_map(|&c| self.atoms(c, s).iter().copied());
        (0..n).map(|_| atoms.next().expect("as many atoms as counted")).collect()
    }

    /// Brings every candidate of the pool up to date on every state of the dataset.
    /// `only` restricts the work to some candidates and their dependencies.
    pub fn update(&mut self, ctx: &TruthContext<'_>, only: Option<&[CandId]>) {
        let pool = ctx.pool;
        while self.rows.len() < pool.len() {
            self.rows.push(Row::default());
            self.rules.push(None);
        }
        let plan = self.plan(ctx, only);
        let n = ctx.data.num_states();
        // The first state some wanted primitive still lacks.
        let lo = pool
            .iter()
            .filter(|(c, cand)| plan.wanted[*c as usize] && !cand.template.is_derived())
            .filter(|(c, _)| self.rows[*c as usize].is_live())
            .map(|(c, _)| self.rows[c as usize].evaluated())
            .min()
            .unwrap_or(n);
        for s in lo..n {
            let needed = pool.iter().any(|(c, cand)| {
                !cand.template.is_derived() && plan.wanted[c as usize] && self.rows[c as usize].lacks(s)
            });
            if needed {
                self.update_state(ctx, &plan, s);
            }
        }
        self.update_derived(pool, ctx.data, &plan.wanted);
        self.update_views();
    }

    /// Brings every row's positive and negative views up to date with its unsure atoms.
    fn update_views(&mut self) {
        for row in self.rows.iter_mut().filter(|r| r.is_live() && !(r.unsure.is_empty() && r.views.is_empty())) {
            row.views.clear();
            for (&s, unsure) in &row.unsure {
                let atoms = row.atoms.get(s as usize).map_or(&[][..], |a| a);
                let mut with: Vec<GroundAtom> = atoms.iter().chain(unsure.iter()).copied().collect();
                with.sort_unstable();
                with.dedup();
                row.views.insert(s, with.into_boxed_slice());
            }
        }
    }

    fn plan(&self, ctx: &TruthContext<'_>, only: Option<&[CandId]>) -> Plan {
        let pool = ctx.pool;
        let wanted: Vec<bool> = match only {
            None => vec![true; pool.len()],
            Some(list) => {
                let mut w = vec![false; pool.len()];
                for &c in &pool.closure(list) {
                    w[c as usize] = true;
                }
                w
            }
        };
        let given: Vec<CandId> = pool.iter().filter(|(_, c)| c.template == Template::Given).map(|(i, _)| i).collect();
        let given_table = sub_table(pool.table(), &given);
        let programs = ctx.programs.map(|_| program_set(pool, &self.rows));
        Plan { wanted, given, given_table, programs }
    }

    /// Evaluates state `s` for every wanted candidate that lacks it, but derived ones: given
    /// predicates, grammar primitives (natively, assertions asked together), programs.
    fn update_state(&mut self, ctx: &TruthContext<'_>, plan: &Plan, s: usize) {
        let state = ctx.data.state(s as StateIx);
        if plan.given.iter().any(|&c| self.rows[c as usize].lacks(s)) {
            self.update_given(ctx.env, plan, state, s);
        }
        self.update_native(ctx, plan, state, s);
        match (ctx.programs, &plan.programs) {
            (Some(runner), Some((set, ids))) => {
                self.run_programs(runner, set, ids, state, s, ctx.perception.unsure_below)
            }
            _ => {
                for (c, cand) in ctx.pool.iter() {
                    if plan.wanted[c as usize] && matches!(cand.template, Template::Program { .. }) {
                        self.invalidate(c, Invalid::NoRunner);
                    }
                }
            }
        }
    }

    /// Given predicates: the environment's ground truth.
    fn update_given(&mut self, env: &dyn Environment, plan: &Plan, state: &State, s: usize) {
        match env.classify_given(state, &plan.given_table) {
            Ok(atoms) => {
                for (k, &c) in plan.given.iter().enumerate() {
                    let mine: Vec<GroundAtom> = atoms
                        .iter()
                        .filter(|a| a.pred.0 == k as u32)
                        .map(|a| GroundAtom { pred: PredicateId(c), args: a.args })
                        .collect();
                    self.set(c, s, mine);
                }
            }
            Err(e) => {
                let e = Arc::new(e);
                plan.given.iter().for_each(|&c| self.invalidate(c, Invalid::Given(e.clone())))
            }
        }
    }

    /// Adds `atoms` to candidate `c`'s unsure atoms in state `s`.
    fn mark_unsure(&mut self, c: CandId, s: usize, atoms: &[GroundAtom]) {
        let Some(row) = self.rows.get_mut(c as usize).filter(|r| r.is_live()) else { return };
        if atoms.is_empty() {
            return;
        }
        let slot = row.unsure.entry(s as StateIx).or_default();
        let mut v = slot.to_vec();
        v.extend_from_slice(atoms);
        v.sort_unstable();
        v.dedup();
        *slot = v.into_boxed_slice();
    }

    fn set(&mut self, c: CandId, s: usize, mut atoms: Vec<GroundAtom>) {
        let row = &mut self.rows[c as usize];
        if !row.is_live() {
            return;
        }
        atoms.sort_unstable();
        if row.evaluated() == s {
            row.atoms.push(atoms.into_boxed_slice());
        }
    }

    fn invalidate(&mut self, c: CandId, why: Invalid) {
        let row = &mut self.rows[c as usize];
        if row.invalid.is_none() {
            row.invalid = Some(why);
            row.atoms = Vec::new();
            row.unsure = Default::default();
            row.views = Default::default();
        }
    }

    fn run_programs(
        &mut self,
        runner: &ProgramRunner,
        set: &NspSet,
        ids: &[CandId],
        state: &State,
        s: usize,
        unsure_below: f64,
    ) {
        if ids.iter().all(|&c| !self.rows[c as usize].lacks(s)) {
            return;
        }
        match runner.abstract_state_with(set, state) {
            Ok(a) => {
                for e in a.errors() {
                    if let Some(k) = set.programs().iter().position(|p| p.name == e.predicate) {
                        self.invalidate(ids[k], Invalid::Program(Arc::new(e.clone())));
                    }
                }
                let confidences = a.confidences();
                for (k, &c) in ids.iter().enumerate() {
                    // Only a row whose next state is this one takes its atoms (`set`); the
                    // others keep what they have.
                    let row = &self.rows[c as usize];
                    if !(row.is_live() && row.evaluated() == s) {
                        continue;
                    }
                    let atoms: Vec<GroundAtom> = a
                        .atoms()
                        .iter()
                        .filter(|x| x.pred.0 == k as u32)
                        .map(|x| GroundAtom { pred: PredicateId(c), args: x.args })
                        .collect();
                    self.set(c, s, atoms);
                    let unsure: Vec<GroundAtom> = confidences
                        .iter()
                        .filter(|(x, conf)| x.pred.0 == k as u32 && native::sane(**conf) < unsure_below)
                        .map(|(x, _)| GroundAtom { pred: PredicateId(c), args: x.args })
                        .collect();
                    self.mark_unsure(c, s, &unsure);
                }
            }
            Err(e) => {
                let e = Arc::new(e);
                ids.iter().for_each(|&c| self.invalidate(c, Invalid::Perceiver(e.clone())))
            }
        }
    }

    /// Completes derived candidates on every state from the atoms of the others.
    fn update_derived(&mut self, pool: &Pool, data: &Dataset, wanted: &[bool]) {
        let derived: Vec<CandId> =
            pool.iter().filter(|(i, c)| c.template.is_derived() && wanted[*i as usize]).map(|(i, _)| i).collect();
        for &c in &derived {
            if self.rules[c as usize].is_none() && self.rows[c as usize].is_live() {
                match parse_rule(pool, c) {
                    Ok(r) => self.rules[c as usize] = Some(r),
                    Err(e) => self.invalidate(c, e),
                }
            }
            // A rule over an invalid candidate is invalid too.
            if let Template::Derived { deps, .. } = &pool.get(c).template
                && let Some(bad) = deps.iter().find(|&&d| !self.is_valid(d))
            {
                self.invalidate(c, Invalid::Dependency(pool.get(*bad).name.clone()));
            }
        }
        let live: Vec<CandId> = derived.iter().copied().filter(|&c| self.is_valid(c)).collect();
        if live.is_empty() {
            return;
        }
        let rules: Vec<DerivedRule> = live.iter().filter_map(|&c| self.rules[c as usize].clone()).collect();
        let set = match DerivedSet::new(rules, pool.table()) {
            Ok(s) => s,
            Err(e) => {
                let e = Arc::new(e);
                live.iter().for_each(|&c| self.invalidate(c, Invalid::Rules(e.clone())));
                return;
            }
        };
        let base: Vec<CandId> =
            pool.iter().filter(|(i, c)| !c.template.is_derived() && self.is_valid(*i)).map(|(i, _)| i).collect();
        for s in 0..data.num_states() {
            if live.iter().all(|&c| self.rows[c as usize].evaluated() > s) {
                continue;
            }
            let state = data.state(s as StateIx);
            let ix = s as StateIx;
            let prim = AbstractState::from_atoms(self.state_atoms(&base, ix));
            let full = set.evaluate(&prim, &state.objects, &state.types, pool.table());
            // A derived atom is unsure where its value with every unsure atom it may read
            // held, with none of them holding, and with them as answered do not all agree
            // (a rule with negation or a count may differ from both bounds alone).
            let bounds = (!self.state_unsure(&base, ix).is_empty()).then(|| {
                let evaluate = |positive: bool| {
                    let prim = AbstractState::from_atoms(self.state_bound(&base, ix, positive));
                    set.evaluate(&prim, &state.objects, &state.types, pool.table())
                };
                (evaluate(true), evaluate(false))
            });
            for &c in &live {
                let row = &mut self.rows[c as usize];
                let atoms: Vec<GroundAtom> = full.of_predicate(PredicateId(c)).to_vec();
                if row.evaluated() == s {
                    row.atoms.push(atoms.into_boxed_slice());
                } else if row.evaluated() > s {
                    row.atoms[s] = atoms.into_boxed_slice();
                }
                let unsure: Vec<GroundAtom> = bounds.as_ref().map_or_else(Vec::new, |(with, without)| {
                    let p = PredicateId(c);
                    let views = [full.of_predicate(p), with.of_predicate(p), without.of_predicate(p)];
                    let mut v: Vec<GroundAtom> = views
                        .iter()
                        .flat_map(|view| view.iter())
                        .filter(|x| !views.iter().all(|other| other.binary_search(x).is_ok()))
                        .copied()
                        .collect();
                    v.sort_unstable();
                    v.dedup();
                    v
                });
                if unsure.is_empty() {
                    row.unsure.remove(&ix);
                } else {
                    row.unsure.insert(ix, unsure.into_boxed_slice());
                }
            }
        }
    }
}

/// The pool's given predicates as their own table (ids 0.. in `ids` order).
fn sub_table(table: &PredicateTable, ids: &[CandId]) -> PredicateTable {
    let mut t = PredicateTable::new();
    for &c in ids {
        // Names are distinct in the pool's table.
        let _ = t.add(table.pred(PredicateId(c)).clone());
    }
    t
}

/// The program candidates of the pool as an NSP set, with their candidate ids.
fn program_set(pool: &Pool, rows: &[Row]) -> (NspSet, Vec<CandId>) {
    let mut programs: Vec<Arc<NspProgram>> = Vec::new();
    let mut ids = Vec::new();
    for (c, cand) in pool.iter() {
        if let Template::Program { source } = &cand.template
            && rows[c as usize].is_live()
            && let Ok(p) = NspProgram::parse(&cand.name, source, pool.types(), &vispred_nsp::Limits::default())
        {
            programs.push(Arc::new(p));
            ids.push(c);
        }
    }
    let (set, _) = NspSet::from_programs(pool.types().clone(), programs)
        .unwrap_or_else(|_| (NspSet::new(pool.types().clone()), vispred_core::PredicateTable::new()));
    let n = set.programs().len();
    ids.truncate(n);
    (set, ids)
}

fn parse_rule(pool: &Pool, c: CandId) -> Result<DerivedRule, Invalid> {
    let bad = |e: &dyn std::fmt::Display| Invalid::Rule(e.to_string());
    let Template::Derived { rule, .. } = &pool.get(c).template else { return Err(bad(&"not a derived candidate")) };
    let (forms, _) = vispred_core::sexpr::parse_all(rule, &pool.get(c).name).map_err(|e| bad(&e))?;
    let form = forms.first().ok_or_else(|| bad(&"an empty rule"))?;
    vispred_core::derived::parse_derived_form(form, &pool.get(c).name, pool.types(), pool.table(), &Default::default())
        .map_err(|e| bad(&e))
}

#[path = "truth_native.rs"]
mod native;

#[cfg(test)]
#[path = "truth_tests.rs"]
mod tests;
