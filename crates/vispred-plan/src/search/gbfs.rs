//! Greedy best-first search, eager and lazy, with preferred operators in a second, boosted
//! open list (Fast Downward's `eager_greedy` / `lazy_greedy` with `preferred=[h]`).

use crate::axioms::AxiomScratch;
use crate::heuristic::Heuristic;
use crate::state::{StateId, StateRegistry};

use super::open::Alternation;
use super::{DEAD_END, Limits, NO_STATE, Nodes, Outcome, Space, Stats, Watch};

/// Eager GBFS: successors are evaluated when generated.
pub fn eager_gbfs(space: &Space, h: &mut dyn Heuristic, limits: &Limits) -> (Outcome, Stats) {
    eager(space, h, &Watch::new(limits, None))
}

pub(super) fn eager(space: &Space, h: &mut dyn Heuristic, limits: &Watch) -> (Outcome, Stats) {
    let mut stats = Stats::default();
    let mut scratch = AxiomScratch::default();
    let mut reg = StateRegistry::new(space.layout);
    let mut nodes = Nodes::default();
    let mut preferred = Vec::new();
    let mut applicable = Vec::new();
    let mut succ = Vec::new();

    let init = space.initial_state(&mut scratch);
    let (root, _) = reg.insert(&init);
    nodes.ensure(root);
    nodes.g[root as usize] = 0;
    stats.evaluated += 1;
    let Some(h0) = h.evaluate(space, &init, &mut preferred) else {
        stats.dead_ends += 1;
        stats.states = 1;
        return (Outcome::Unsolvable, stats);
    };
    nodes.h[root as usize] = h0;
    let mut open: Alternation<StateId> = Alternation::new(true);
    open.regular.push(h0, root);
    let mut best_h = h0;
    while let Some(s) = open.pop() {
        if nodes.closed[s as usize] {
            continue;
        }
        nodes.closed[s as usize] = true;
        let bits = reg.get(s).to_vec();
        if space.is_goal(&bits) {
            stats.states = reg.len() as u64;
            return (Outcome::Solved(nodes.plan_to(s, space)), stats);
        }
        if let Some(o) = limits.exceeded(stats.expanded) {
            stats.states = reg.len() as u64;
            return (o, stats);
        }
        stats.expanded += 1;
        // Preferred operators of the expanded state (FD recomputes them at expansion too).
        h.evaluate(space, &bits, &mut preferred);
        space.applicable(&bits, &mut applicable);
        for &a in &applicable {
            space.apply(&bits, a, &mut succ, &mut scratch);
            stats.generated += 1;
            let (t, new) = reg.insert(&succ);
            if !new {
                continue;
            }
            nodes.ensure(t);
            stats.evaluated += 1;
            let Some(ht) = h.evaluate(space, &succ, &mut Vec::new()) else {
                stats.dead_ends += 1;
                nodes.h[t as usize] = DEAD_END;
                nodes.closed[t as usize] = true;
                continue;
            };
            nodes.h[t as usize] = ht;
            nodes.g[t as usize] = nodes.g[s as usize] + space.task.actions[a as usize].cost;
            nodes.parent[t as usize] = s;
            nodes.action[t as usize] = a;
            open.regular.push(ht, t);
            if preferred.binary_search(&a).is_ok() {
                open.preferred.push(ht, t);
            }
            if ht < best_h {
                best_h = ht;
                open.boost();
            }
        }
    }
    stats.states = reg.len() as u64;
    (Outcome::Unsolvable, stats)
}

/// Lazy GBFS: successors are queued with their parent's value and evaluated when popped.
pub fn lazy_gbfs(space: &Space, h: &mut dyn Heuristic, limits: &Limits) -> (Outcome, Stats) {
    lazy(space, h, &Watch::new(limits, None))
}

pub(super) fn lazy(space: &Space, h: &mut dyn Heuristic, limits: &Watch) -> (Outcome, Stats) {
    let mut stats = Stats::default();
    let mut scratch = AxiomScratch::default();
    let mut reg = StateRegistry::new(space.layout);
    let mut nodes = Nodes::default();
    let mut preferred = Vec::new();
    let mut applicable = Vec::new();
    let mut recomputed = ApplicableCache::default();
    let mut bits = space.initial_state(&mut scratch);
    let mut next = Vec::new();

    let mut open: Alternation<Run> = Alternation::new(true);
    // (parent, action); the root has no parent.
    let mut current: (StateId, u32) = (NO_STATE, u32::MAX);
    let mut best_h = u32::MAX;
    loop {
        let (parent, action) = current;
        if parent != NO_STATE {
            space.apply(reg.get(parent), action, &mut next, &mut scratch);
            std::mem::swap(&mut bits, &mut next);
            stats.generated += 1;
        }
        let (s, new) = reg.insert(&bits);
        nodes.ensure(s);
        if new {
            nodes.parent[s as usize] = parent;
            nodes.action[s as usize] = action;
            nodes.g[s as usize] = if parent == NO_STATE {
                0
            } else {
                nodes.g[parent as usize] + space.task.actions[action as usize].cost
            };
            stats.evaluated += 1;
            match h.evaluate(space, &bits, &mut preferred) {
                None => {
                    stats.dead_ends += 1;
                    nodes.h[s as usize] = DEAD_END;
                    nodes.closed[s as usize] = true;
                }
                Some(hs) => {
                    nodes.h[s as usize] = hs;
                    if space.is_goal(&bits) {
                        stats.states = reg.len() as u64;
                        return (Outcome::Solved(nodes.plan_to(s, space)), stats);
                    }
                    if let Some(o) = limits.exceeded(stats.expanded) {
                        stats.states = reg.len() as u64;
                        return (o, stats);
                    }
                    if hs < best_h {
                        if best_h != u32::MAX {
                            open.boost();
                        }
                        best_h = hs;
                    }
                    nodes.closed[s as usize] = true;
                    stats.expanded += 1;
                    space.applicable(&bits, &mut applicable);
                    if !applicable.is_empty() {
                        open.regular.push(hs, Run::Applicable { parent: s, next: 0, len: applicable.len() as u32 });
                    }
                    let listed: Box<[u32]> =
                        applicable.iter().copied().filter(|a| preferred.binary_search(a).is_ok()).collect();
                    if !listed.is_empty() {
                        open.preferred.push(hs, Run::Listed { parent: s, actions: listed, next: 0 });
                    }
                }
            }
        }
        let popped = open.pop_from_front(|run, _| run.take(space, &reg, &mut recomputed));
        match popped {
            Some(c) => current = c,
            None => {
                stats.states = reg.len() as u64;
                return (Outcome::Unsolvable, stats);
            }
        }
    }
}

/// The successors of one expanded state not yet generated, all with its value, in the order
/// of its applicable actions: one open-list entry per expanded state instead of one per
/// successor. The successors of a large task's states are mostly never reached, and an entry
/// per successor was most of lazy search's memory (childsnack: ~9 KB per expansion).
enum Run {
    /// Every applicable action of `parent`, from the `next`-th of `len`. The actions are
    /// recomputed from the parent's state when the run is popped, rather than kept.
    Applicable { parent: StateId, next: u32, len: u32 },
    /// The preferred operators among them (few, so kept).
    Listed { parent: StateId, actions: Box<[u32]>, next: u32 },
}

impl Run {
    /// The next (parent, action) of the run, and whether the run is used up.
    fn take(&mut self, space: &Space, reg: &StateRegistry, recomputed: &mut ApplicableCache) -> ((StateId, u32), bool) {
        match self {
            Run::Applicable { parent, next, len } => {
                let a = recomputed.get(space, reg, *parent)[*next as usize];
                *next += 1;
                ((*parent, a), *next == *len)
            }
            Run::Listed { parent, actions, next } => {
                let a = actions[*next as usize];
                *next += 1;
                ((*parent, a), *next as usize == actions.len())
            }
        }
    }
}

/// The applicable actions of the last few states whose runs were popped. A run is mostly
/// popped several times in a row, and a run interrupted by a better one is resumed soon.
#[derive(Default)]
struct ApplicableCache {
    slots: Vec<(StateId, Vec<u32>)>,
    victim: usize,
}

impl ApplicableCache {
    const SLOTS: usize = 4;

    fn get(&mut self, space: &Space, reg: &StateRegistry, s: StateId) -> &[u32] {
        let i = match self.slots.iter().position(|(t, _)| *t == s) {
            Some(i) => i,
            None => {
                let i = if self.slots.len() < Self::SLOTS {
                    self.slots.push((s, Vec::new()));
                    self.slots.len() - 1
                } else {
                    self.victim = (self.victim + 1) % Self::SLOTS;
                    self.victim
                };
                self.slots[i].0 = s;
                space.applicable(reg.get(s), &mut self.slots[i].1);
                i
            }
        };
        &self.slots[i].1
    }
}
