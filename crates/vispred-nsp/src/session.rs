//! Deferred, batched assertions on one state. Every (predicate, object tuple) of the set is
//! evaluated; a program that reaches an assertion whose answer is unknown stops there and its
//! query is recorded. The caller answers the round's queries (in batches, from a cache or a
//! perception backend) and the stopped programs are re-run with the answers in hand, until no
//! new query appears or the round bound is reached. Negations are decided last, from their
//! bodies' final values.

use std::collections::{HashMap, HashSet};

use vispred_core::{Args, GroundAtom, ObjectId, State};

use crate::base::{CallOutcome, Job};
use crate::engine::Engine;
use crate::error::{CallError, Fault};
use crate::query::{Answer, Answers, AssertionQuery, QueryKey};
use crate::set::{EntryKind, NspSet};

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SessionConfig {
    /// How many times the programs may be run on one state (each run after the first has new
    /// answers). A program asking its assertions one after another needs one round per
    /// assertion, plus one.
    pub max_rounds: usize,
}

impl Default for SessionConfig {
    fn default() -> Self {
        SessionConfig { max_rounds: 8 }
    }
}

#[derive(Debug, thiserror::Error, Clone, PartialEq, Eq)]
pub enum SessionError {
    #[error("the state's types differ from the predicate set's")]
    TypesDiffer,
    #[error("max_rounds must be at least 1")]
    NoRounds,
}

/// A distinct assertion asked on the state, the atoms whose programs asked it, and its answer.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct QueryRecord {
    pub query: AssertionQuery,
    pub origins: Vec<GroundAtom>,
    pub answer: Option<Answer>,
}

#[derive(Clone, Debug)]
enum Status {
    Todo,
    Waiting(usize),
    Done(bool),
    Failed(Fault),
}

struct Call {
    entry: usize,
    args: Args,
    status: Status,
    /// Whether it ran with answers in hand: it may then have read some without stopping.
    saw_answers: bool,
}

/// The result of evaluating a set on a state.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Evaluation {
    /// The atoms that hold, sorted.
    pub atoms: Vec<GroundAtom>,
    /// Every atom whose truth was decided.
    pub values: HashMap<GroundAtom, bool>,
    /// The calls that failed, in set and tuple order.
    pub errors: Vec<CallError>,
    /// Every assertion asked, in the order first asked.
    pub queries: Vec<QueryRecord>,
    pub rounds: usize,
}

impl Evaluation {
    pub fn truth(&self, atom: &GroundAtom) -> Option<bool> {
        self.values.get(atom).copied()
    }
}

pub struct Session<'a> {
    state: &'a State,
    set: &'a NspSet,
    calls: Vec<Call>,
    queries: Vec<QueryRecord>,
    index: HashMap<QueryKey, usize>,
    answers: Answers,
    rounds: usize,
    config: SessionConfig,
}

impl<'a> Session<'a> {
    pub fn new(state: &'a State, set: &'a NspSet, config: SessionConfig) -> Result<Self, SessionError> {
        Self::build(state, set, config, |_| true)
    }

    /// A session that evaluates only the calls behind `wanted`: the program calls of wanted
    /// atoms, and for a wanted negation `NOT-P(o…)` the call of its body `P(o…)` (a program
    /// calling `_<Name>_NSP_holds` runs the called program inside its own call, so nothing
    /// more is needed for it). Atoms of predicates outside the set, or with objects of the
    /// wrong types, are ignored. The evaluation decides exactly the evaluated calls and the
    /// negations of them, in the order a full session would.
    pub fn for_atoms(
        state: &'a State,
        set: &'a NspSet,
        config: SessionConfig,
        wanted: &[GroundAtom],
    ) -> Result<Self, SessionError> {
        let wanted: HashSet<GroundAtom> = wanted.iter().copied().collect();
        let entries = set.entries();
        Self::build(state, set, config, |atom| {
            wanted.contains(&atom)
                || entries.iter().any(|e| {
                    matches!(e.kind, EntryKind::Negation(b) if entries[b].pred == atom.pred)
                        && wanted.contains(&GroundAtom { pred: e.pred, args: atom.args })
                })
        })
    }

    fn build(
        state: &'a State,
        set: &'a NspSet,
        config: SessionConfig,
        keep: impl Fn(GroundAtom) -> bool,
    ) -> Result<Self, SessionError> {
        if config.max_rounds == 0 {
            return Err(SessionError::NoRounds);
        }
        if !std::sync::Arc::ptr_eq(&state.types, set.types()) && *state.types != **set.types() {
            return Err(SessionError::TypesDiffer);
        }
        let mut calls = Vec::new();
        for (entry, e) in set.entries().iter().enumerate() {
            if let EntryKind::Program(_) = e.kind {
                for args in tuples(state, &e.params) {
                    let args = Args::new(&args);
                    if keep(GroundAtom { pred: e.pred, args }) {
                        calls.push(Call { entry, args, status: Status::Todo, saw_answers: false });
                    }
                }
            }
        }
        Ok(Session {
            state,
            set,
            calls,
            queries: Vec::new(),
            index: HashMap::new(),
            answers: Answers::new(),
            rounds: 0,
            config,
        })
    }

    pub fn rounds(&self) -> usize {
        self.rounds
    }

    pub fn queries(&self) -> &[QueryRecord] {
        &self.queries
    }

    /// Runs every call that can make progress. Returns the indexes (into [`queries`](Self::queries))
    /// of the queries that now need answers; empty when the evaluation is complete.
    pub fn run_round(&mut self, engine: &mut dyn Engine) -> Vec<usize> {
        if self.rounds >= self.config.max_rounds {
            return Vec::new();
        }
        let runnable: Vec<usize> = (0..self.calls.len()).filter(|&c| self.runnable(c)).collect();
        if runnable.is_empty() {
            return Vec::new();
        }
        let jobs: Vec<Job> = runnable
            .iter()
            .map(|&c| {
                let call = &self.calls[c];
                let EntryKind::Program(program) = self.set.entries()[call.entry].kind else {
                    unreachable!("only program entries have calls")
                };
                Job { program, args: call.args }
            })
            .collect();
        let outcomes = engine.run(self.state, self.set.programs(), &jobs, &self.answers);
        self.rounds += 1;
        let saw_answers = !self.answers.is_empty();
        for (k, &c) in runnable.iter().enumerate() {
            self.calls[c].saw_answers |= saw_answers;
            let outcome = outcomes.get(k).cloned().unwrap_or_else(|| {
                CallOutcome::Failed(Fault::Runtime { message: "the engine returned no outcome for this call".into() })
            });
            self.calls[c].status = match outcome {
                CallOutcome::Value(b) => Status::Done(b),
                CallOutcome::Failed(f) => Status::Failed(f),
                CallOutcome::Pending(q) => Status::Waiting(self.record(q, c)),
            };
        }
        self.unanswered()
    }

    fn runnable(&self, c: usize) -> bool {
        match self.calls[c].status {
            Status::Todo => true,
            Status::Waiting(q) => self.queries[q].answer.is_some(),
            Status::Done(_) | Status::Failed(_) => false,
        }
    }

    fn atom(&self, c: usize) -> GroundAtom {
        let call = &self.calls[c];
        GroundAtom { pred: self.set.entries()[call.entry].pred, args: call.args }
    }

    fn record(&mut self, query: AssertionQuery, c: usize) -> usize {
        let atom = self.atom(c);
        let i = *self.index.entry(query.key()).or_insert_with(|| {
            self.queries.push(QueryRecord { query, origins: Vec::new(), answer: None });
            self.queries.len() - 1
        });
        if !self.queries[i].origins.contains(&atom) {
            self.queries[i].origins.push(atom);
        }
        i
    }

    fn unanswered(&self) -> Vec<usize> {
        let mut v: Vec<usize> = self
            .calls
            .iter()
            .filter_map(|c| match c.status {
                Status::Waiting(q) if self.queries[q].answer.is_none() => Some(q),
                _ => None,
            })
            .collect();
        v.sort_unstable();
        v.dedup();
        v
    }

    pub fn answer(&mut self, query: usize, answer: Answer) {
        let rec = &mut self.queries[query];
        self.answers.insert(rec.query.key(), answer.clone());
        rec.answer = Some(answer);
    }

    /// Completes each query's `origins` with the atoms whose programs read its answer without
    /// stopping at it (a program reaching an assertion already answered, by another call's
    /// asking, reads the answer and runs on, so only the asking call is recorded as it runs).
    /// Each decided call that ran with answers in hand is re-run with only the answers it is
    /// known to read; an answered query it stops at joins them, until it completes. Exact,
    /// at the cost of engine runs (one job each), so callers use it only when the origins
    /// matter (answers of differing confidence). Values and faults are not changed.
    pub fn trace_reads(&mut self, engine: &mut dyn Engine) {
        for c in 0..self.calls.len() {
            if !(self.calls[c].saw_answers && matches!(self.calls[c].status, Status::Done(_))) {
                continue;
            }
            let atom = self.atom(c);
            let call = &self.calls[c];
            let EntryKind::Program(program) = self.set.entries()[call.entry].kind else { continue };
            let job = Job { program, args: call.args };
            // Each re-run either completes or adds a query to what it reads: bounded.
            for _ in 0..=self.queries.len() {
                let own: Answers = self
                    .queries
                    .iter()
                    .filter(|q| q.origins.contains(&atom))
                    .filter_map(|q| q.answer.clone().map(|a| (q.query.key(), a)))
                    .collect();
                let outcome = engine.run(self.state, self.set.programs(), &[job], &own).into_iter().next();
                match outcome {
                    Some(CallOutcome::Pending(q)) if self.answers.get(&q.key()).is_some() => {
                        self.record(q, c);
                    }
                    _ => break,
                }
            }
        }
    }

    /// Runs rounds until complete, asking `answer` for each round's queries (one answer per
    /// query, in order; a missing answer counts as an error for that query).
    pub fn evaluate(
        mut self,
        engine: &mut dyn Engine,
        mut answer: impl FnMut(&State, &[&QueryRecord]) -> Vec<Answer>,
    ) -> Evaluation {
        loop {
            let asked = self.run_round(engine);
            if asked.is_empty() {
                break;
            }
            let records: Vec<&QueryRecord> = asked.iter().map(|&i| &self.queries[i]).collect();
            let mut answers = answer(self.state, &records).into_iter();
            for i in asked {
                let a = answers.next().unwrap_or_else(|| Err("perception gave no answer for it".to_string()));
                self.answer(i, a);
            }
        }
        self.finish()
    }

    /// The result: calls still waiting become faults, negations are decided.
    pub fn finish(self) -> Evaluation {
        let exhausted = self.rounds >= self.config.max_rounds;
        let mut final_status: Vec<Result<bool, Fault>> = Vec::with_capacity(self.calls.len());
        for c in &self.calls {
            final_status.push(match &c.status {
                Status::Done(b) => Ok(*b),
                Status::Failed(f) => Err(f.clone()),
                Status::Waiting(q) if !exhausted => {
                    Err(Fault::Unanswered { text: self.queries[*q].query.text.clone() })
                }
                Status::Todo | Status::Waiting(_) => Err(Fault::TooManyRounds { limit: self.config.max_rounds as u64 }),
            });
        }
        let mut out = Evaluation { rounds: self.rounds, ..Evaluation::default() };
        for (c, result) in final_status.iter().enumerate() {
            let call = &self.calls[c];
            self.decide(&mut out, call.entry, call.args, result.clone());
        }
        for (entry, e) in self.set.entries().iter().enumerate() {
            let EntryKind::Negation(body) = e.kind else { continue };
            for (c, result) in final_status.iter().enumerate().filter(|(c, _)| self.calls[*c].entry == body) {
                let negated = match result {
                    Ok(b) => Ok(!b),
                    Err(_) => Err(Fault::BodyFailed { body: self.set.entries()[body].name.clone() }),
                };
                self.decide(&mut out, entry, self.calls[c].args, negated);
            }
        }
        out.atoms.sort_unstable();
        out.queries = self.queries;
        out
    }

    /// Records the outcome for the atom of set entry `entry` on `args`.
    fn decide(&self, out: &mut Evaluation, entry: usize, args: Args, result: Result<bool, Fault>) {
        let e = &self.set.entries()[entry];
        let atom = GroundAtom { pred: e.pred, args };
        match result {
            Ok(b) => {
                out.values.insert(atom, b);
                if b {
                    out.atoms.push(atom);
                }
            }
            Err(fault) => out.errors.push(CallError {
                predicate: e.name.clone(),
                objects: args.iter().map(|o| self.state.objects.name(o).to_string()).collect(),
                fault,
            }),
        }
    }
}

/// Every type-consistent tuple of objects for `params`, in lexicographic object order
/// (duplicates allowed).
pub fn tuples(state: &State, params: &[vispred_core::TypeId]) -> Vec<Vec<ObjectId>> {
    let choices: Vec<Vec<ObjectId>> = params.iter().map(|t| state.objects.of_type(&state.types, *t)).collect();
    let mut out = vec![Vec::new()];
    for options in &choices {
        out = out
            .into_iter()
            .flat_map(|prefix| {
                options.iter().map(move |o| {
                    let mut t = prefix.clone();
                    t.push(*o);
                    t
                })
            })
            .collect();
    }
    out
}

#[cfg(test)]
#[path = "session_tests.rs"]
mod tests;
