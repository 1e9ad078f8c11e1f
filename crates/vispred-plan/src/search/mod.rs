//! Search over the ground task's state space: greedy best-first search (eager and lazy, with
//! preferred operators and boosted alternation, as in Fast Downward), A*, and the plan stream
//! that yields distinct plans in order of cost.

mod astar;
mod gbfs;
mod open;
mod space;
mod stream;

use std::cell::Cell;
use std::fmt;
use std::str::FromStr;
use std::time::{Duration, Instant};

pub use astar::astar;
pub use gbfs::{eager_gbfs, lazy_gbfs};
pub use space::Space;
pub use stream::{PlanStream, StreamItem};

use crate::error::{Phase, PlanError, UnknownName};
use crate::heuristic::Heuristic;
use crate::limits::{Budget, Meter, deadline_in};
use crate::state::StateId;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SearchKind {
    /// Lazy greedy best-first search (successors inherit their parent's value).
    LazyGbfs,
    /// Eager greedy best-first search.
    Gbfs,
    /// A*; optimal with an admissible heuristic.
    Astar,
}

impl SearchKind {
    pub const NAMES: &'static str = "lazy-gbfs, gbfs, astar";

    pub fn name(self) -> &'static str {
        match self {
            SearchKind::LazyGbfs => "lazy-gbfs",
            SearchKind::Gbfs => "gbfs",
            SearchKind::Astar => "astar",
        }
    }
}

impl fmt::Display for SearchKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for SearchKind {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        Ok(match s.to_ascii_lowercase().as_str() {
            "lazy-gbfs" | "lazy_gbfs" | "lazy-greedy" | "lazy_greedy" | "lazy" => SearchKind::LazyGbfs,
            "gbfs" | "eager-gbfs" | "eager_gbfs" | "eager-greedy" | "eager_greedy" | "greedy" => SearchKind::Gbfs,
            "astar" | "a*" | "a-star" => SearchKind::Astar,
            _ => return Err(UnknownName { kind: "search", name: s.to_string(), expected: Self::NAMES }),
        })
    }
}

/// When to give up.
#[derive(Clone, Copy, Debug, Default)]
pub struct Limits {
    pub deadline: Option<Instant>,
    pub max_expansions: Option<u64>,
}

impl Limits {
    /// A deadline `secs` from now (none when that is too far to represent).
    pub fn timeout(secs: f64) -> Self {
        Limits { deadline: deadline_in(secs), max_expansions: None }
    }
}

/// What a running search checks: its [`Limits`] and, optionally, a memory budget.
pub(crate) struct Watch {
    max_expansions: Option<u64>,
    meter: Meter,
    /// The limit and the resident size, once the memory budget stopped the search.
    out_of_memory: Cell<Option<(u64, u64)>>,
}

impl Watch {
    pub fn new(limits: &Limits, memory: Option<u64>) -> Self {
        Watch {
            max_expansions: limits.max_expansions,
            meter: Meter::new(&Budget { deadline: limits.deadline, memory }, Phase::Search),
            out_of_memory: Cell::new(None),
        }
    }

    /// Called once per expansion. A memory budget stops the search as `LimitReached`, with
    /// [`Watch::out_of_memory`] saying so.
    pub fn exceeded(&self, expanded: u64) -> Option<Outcome> {
        if self.max_expansions.is_some_and(|m| expanded >= m) {
            return Some(Outcome::LimitReached);
        }
        // Checking the clock every 64 expansions keeps its cost out of the profile.
        if !expanded.is_multiple_of(64) {
            return None;
        }
        match self.meter.check() {
            Ok(()) => None,
            Err(PlanError::OutOfMemory { limit, used, .. }) => {
                self.out_of_memory.set(Some((limit, used)));
                Some(Outcome::LimitReached)
            }
            Err(_) => Some(Outcome::Timeout),
        }
    }

    pub fn out_of_memory(&self) -> Option<PlanError> {
        self.out_of_memory.get().map(|(limit, used)| PlanError::OutOfMemory { phase: Phase::Search, limit, used })
    }
}

#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    /// States whose successors were generated.
    pub expanded: u64,
    /// Successor states generated (duplicates included).
    pub generated: u64,
    /// Heuristic evaluations.
    pub evaluated: u64,
    /// Closed states opened again with a cheaper path (A*).
    pub reopened: u64,
    /// Evaluated states found to be dead ends.
    pub dead_ends: u64,
    /// Distinct states seen.
    pub states: u64,
    pub search_time: Duration,
}

impl fmt::Display for Stats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "expanded {}, generated {}, evaluated {}, dead ends {}, states {}, search time {:.4} s",
            self.expanded,
            self.generated,
            self.evaluated,
            self.dead_ends,
            self.states,
            self.search_time.as_secs_f64()
        )?;
        if self.reopened > 0 {
            write!(f, ", reopened {}", self.reopened)?;
        }
        Ok(())
    }
}

/// A sequence of ground actions (ids into the task's actions).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Plan {
    pub actions: Vec<u32>,
    pub cost: u32,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Outcome {
    Solved(Plan),
    /// The whole reachable space was searched (or the relaxation proved it): no plan exists.
    Unsolvable,
    Timeout,
    LimitReached,
}

/// Runs `kind` with heuristic `h`.
pub fn search(space: &Space, kind: SearchKind, h: &mut dyn Heuristic, limits: &Limits) -> (Outcome, Stats) {
    search_watched(space, kind, h, &Watch::new(limits, None))
}

/// [`search`] within a memory budget too: [`PlanError::OutOfMemory`] once the process holds
/// more than `memory` bytes (checked with the clock, every 64 expansions).
pub fn search_within(
    space: &Space,
    kind: SearchKind,
    h: &mut dyn Heuristic,
    limits: &Limits,
    memory: Option<u64>,
) -> Result<(Outcome, Stats), PlanError> {
    let watch = Watch::new(limits, memory);
    let result = search_watched(space, kind, h, &watch);
    match watch.out_of_memory() {
        Some(e) => Err(e),
        None => Ok(result),
    }
}

fn search_watched(space: &Space, kind: SearchKind, h: &mut dyn Heuristic, watch: &Watch) -> (Outcome, Stats) {
    let start = Instant::now();
    let (outcome, mut stats) = if space.task.goal_unreachable {
        (Outcome::Unsolvable, Stats::default())
    } else {
        match kind {
            SearchKind::LazyGbfs => gbfs::lazy(space, h, watch),
            SearchKind::Gbfs => gbfs::eager(space, h, watch),
            SearchKind::Astar => astar::astar_watched(space, h, watch),
        }
    };
    stats.search_time = start.elapsed();
    (outcome, stats)
}

/// Per-state search bookkeeping, indexed by `StateId`.
#[derive(Default)]
pub(crate) struct Nodes {
    pub g: Vec<u32>,
    pub parent: Vec<StateId>,
    pub action: Vec<u32>,
    pub closed: Vec<bool>,
    /// Cached heuristic value: `UNKNOWN_H` before evaluation, `DEAD_END` for dead ends.
    pub h: Vec<u32>,
}

pub(crate) const NO_STATE: StateId = StateId::MAX;
pub(crate) const UNKNOWN_H: u32 = u32::MAX - 1;
pub(crate) const DEAD_END: u32 = u32::MAX;

impl Nodes {
    /// Makes room for state `id` (states are numbered densely from 0).
    pub fn ensure(&mut self, id: StateId) {
        let n = id as usize + 1;
        if self.g.len() < n {
            self.g.resize(n, u32::MAX);
            self.parent.resize(n, NO_STATE);
            self.action.resize(n, u32::MAX);
            self.closed.resize(n, false);
            self.h.resize(n, UNKNOWN_H);
        }
    }

    pub fn plan_to(&self, mut s: StateId, space: &Space) -> Plan {
        let mut actions = Vec::new();
        while self.parent[s as usize] != NO_STATE {
            actions.push(self.action[s as usize]);
            s = self.parent[s as usize];
        }
        actions.reverse();
        let cost = actions.iter().map(|&a| space.task.actions[a as usize].cost).sum();
        Plan { actions, cost }
    }
}

#[cfg(test)]
mod tests;
