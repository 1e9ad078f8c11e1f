//! The plan stream: up to K distinct plans, cheapest first. It is A* over the tree of action
//! sequences in which every state may be expanded at most K times (the classic K-shortest-walks
//! scheme): the i-th goal node popped is the i-th cheapest plan, exact when the heuristic is
//! consistent (blind, hmax). Plans may revisit states — a plan that adds a skill whose model
//! effects are empty is a different skill sequence, and exploration must be able to try it.
//! Goal nodes yield a plan and are not expanded further.

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::time::Instant;

use crate::axioms::AxiomScratch;
use crate::heuristic::Heuristic;
use crate::state::{StateId, StateRegistry};

use super::{DEAD_END, Limits, Plan, Space, Stats, UNKNOWN_H, Watch};

#[derive(Clone, Debug, PartialEq, Eq)]
pub enum StreamItem {
    Plan(Plan),
    /// No further plan exists within the per-state expansion bound (or the plan budget is used).
    Exhausted,
    Timeout,
    LimitReached,
    /// The memory budget of [`PlanStream::with_memory_limit`] ran out (`limit` and `used`
    /// resident bytes).
    OutOfMemory {
        limit: u64,
        used: u64,
    },
}

struct TreeNode {
    state: StateId,
    g: u32,
    parent: u32,
    action: u32,
}

const ROOT: u32 = u32::MAX;

pub struct PlanStream<'a> {
    space: &'a Space,
    h: Box<dyn Heuristic>,
    max_plans: usize,
    limits: Limits,
    watch: Watch,
    reg: StateRegistry,
    h_cache: Vec<u32>,
    pops: Vec<u32>,
    tree: Vec<TreeNode>,
    open: BinaryHeap<Reverse<(u32, u32, u64, u32)>>,
    seq: u64,
    /// `Some(state)`: ties on f are broken by a seeded random number (the reference's A*)
    /// instead of by lower h, then first in.
    random_ties: Option<u64>,
    yielded: usize,
    started: bool,
    stats: Stats,
    scratch: AxiomScratch,
    applicable: Vec<u32>,
    succ: Vec<u64>,
    preferred: Vec<u32>,
}

impl<'a> PlanStream<'a> {
    /// A stream of at most `max_plans` plans of `space`, searched with `h`.
    pub fn new(space: &'a Space, h: Box<dyn Heuristic>, max_plans: usize, limits: Limits) -> Self {
        PlanStream {
            space,
            h,
            max_plans,
            limits,
            watch: Watch::new(&limits, None),
            reg: StateRegistry::new(space.layout),
            h_cache: Vec::new(),
            pops: Vec::new(),
            tree: Vec::new(),
            open: BinaryHeap::new(),
            seq: 0,
            random_ties: None,
            yielded: 0,
            started: false,
            stats: Stats::default(),
            scratch: AxiomScratch::default(),
            applicable: Vec::new(),
            succ: Vec::new(),
            preferred: Vec::new(),
        }
    }

    /// Breaks ties between nodes of equal f uniformly at random, deterministically in `seed`
    /// (the paper's planner), instead of preferring lower h.
    pub fn with_random_ties(mut self, seed: u64) -> Self {
        self.random_ties = Some(seed);
        self
    }

    /// Stops with [`StreamItem::OutOfMemory`] once the process holds more than `bytes`
    /// (checked with the clock, every 64 expansions).
    pub fn with_memory_limit(mut self, bytes: u64) -> Self {
        self.watch = Watch::new(&self.limits, Some(bytes));
        self
    }

    pub fn stats(&self) -> &Stats {
        &self.stats
    }

    /// Plans yielded so far.
    pub fn yielded(&self) -> usize {
        self.yielded
    }

    fn h_of(&mut self, s: StateId, bits: &[u64]) -> u32 {
        if self.h_cache.len() <= s as usize {
            self.h_cache.resize(s as usize + 1, UNKNOWN_H);
            self.pops.resize(s as usize + 1, 0);
        }
        if self.h_cache[s as usize] == UNKNOWN_H {
            self.stats.evaluated += 1;
            self.h_cache[s as usize] = match self.h.evaluate(self.space, bits, &mut self.preferred) {
                Some(v) => v,
                None => {
                    self.stats.dead_ends += 1;
                    DEAD_END
                }
            };
        }
        self.h_cache[s as usize]
    }

    fn push(&mut self, state: StateId, g: u32, parent: u32, action: u32, h: u32) {
        let id = self.tree.len() as u32;
        self.tree.push(TreeNode { state, g, parent, action });
        self.seq += 1;
        let key = match &mut self.random_ties {
            None => (g.saturating_add(h), h, self.seq),
            Some(state) => (g.saturating_add(h), 0, splitmix64(state)),
        };
        self.open.push(Reverse((key.0, key.1, key.2, id)));
    }

    fn plan_of(&self, mut n: u32) -> Plan {
        let mut actions = Vec::new();
        let cost = self.tree[n as usize].g;
        while self.tree[n as usize].parent != ROOT {
            actions.push(self.tree[n as usize].action);
            n = self.tree[n as usize].parent;
        }
        actions.reverse();
        Plan { actions, cost }
    }

    /// The next cheapest plan.
    pub fn next_plan(&mut self) -> StreamItem {
        let start = Instant::now();
        let item = self.advance();
        self.stats.search_time += start.elapsed();
        self.stats.states = self.reg.len() as u64;
        item
    }

    fn advance(&mut self) -> StreamItem {
        if self.yielded >= self.max_plans || self.space.task.goal_unreachable {
            return StreamItem::Exhausted;
        }
        if !self.started {
            self.started = true;
            let init = self.space.initial_state(&mut self.scratch);
            let (root, _) = self.reg.insert(&init);
            let h = self.h_of(root, &init);
            if h == DEAD_END {
                return StreamItem::Exhausted;
            }
            self.push(root, 0, ROOT, u32::MAX, h);
        }
        let k = self.max_plans as u32;
        while let Some(Reverse((_, _, _, n))) = self.open.pop() {
            let s = self.tree[n as usize].state;
            if self.pops[s as usize] >= k {
                continue;
            }
            self.pops[s as usize] += 1;
            let bits = self.reg.get(s).to_vec();
            if self.space.is_goal(&bits) {
                self.yielded += 1;
                return StreamItem::Plan(self.plan_of(n));
            }
            if let Some(o) = self.watch.exceeded(self.stats.expanded) {
                return match (o, self.watch.out_of_memory()) {
                    (_, Some(crate::PlanError::OutOfMemory { limit, used, .. })) => {
                        StreamItem::OutOfMemory { limit, used }
                    }
                    (super::Outcome::Timeout, _) => StreamItem::Timeout,
                    _ => StreamItem::LimitReached,
                };
            }
            self.stats.expanded += 1;
            let g = self.tree[n as usize].g;
            let mut applicable = std::mem::take(&mut self.applicable);
            self.space.applicable(&bits, &mut applicable);
            for &a in &applicable {
                let mut succ = std::mem::take(&mut self.succ);
                self.space.apply(&bits, a, &mut succ, &mut self.scratch);
                self.stats.generated += 1;
                let (t, _) = self.reg.insert(&succ);
                let ht = self.h_of(t, &succ);
                self.succ = succ;
                if ht == DEAD_END || self.pops[t as usize] >= k {
                    continue;
                }
                let cost = self.space.task.actions[a as usize].cost;
                self.push(t, g + cost, n, a, ht);
            }
            self.applicable = applicable;
        }
        StreamItem::Exhausted
    }
}

/// SplitMix64: the next number of the sequence seeded by `state`.
fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
