//! A* with reopening, ties broken by lower h then first in (FD's `astar(h)`): optimal with an
//! admissible heuristic.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use crate::axioms::AxiomScratch;
use crate::heuristic::Heuristic;
use crate::state::StateRegistry;

use super::{DEAD_END, Limits, Nodes, Outcome, Space, Stats, UNKNOWN_H, Watch};

/// (f, h, insertion order, state, g): lowest f, then lowest h, then first in.
type Entry = (u32, u32, u64, u32, u32);

pub fn astar(space: &Space, h: &mut dyn Heuristic, limits: &Limits) -> (Outcome, Stats) {
    astar_watched(space, h, &Watch::new(limits, None))
}

pub(super) fn astar_watched(space: &Space, h: &mut dyn Heuristic, limits: &Watch) -> (Outcome, Stats) {
    let mut stats = Stats::default();
    let mut scratch = AxiomScratch::default();
    let mut reg = StateRegistry::new(space.layout);
    let mut nodes = Nodes::default();
    let mut preferred = Vec::new();
    let mut applicable = Vec::new();
    let mut succ = Vec::new();
    let mut open: BinaryHeap<Reverse<Entry>> = BinaryHeap::new();
    let mut seq = 0u64;

    let init = space.initial_state(&mut scratch);
    let (root, _) = reg.insert(&init);
    nodes.ensure(root);
    stats.evaluated += 1;
    let Some(h0) = h.evaluate(space, &init, &mut preferred) else {
        stats.dead_ends += 1;
        stats.states = 1;
        return (Outcome::Unsolvable, stats);
    };
    nodes.h[root as usize] = h0;
    nodes.g[root as usize] = 0;
    open.push(Reverse((h0, h0, seq, root, 0)));
    while let Some(Reverse((_, _, _, s, g))) = open.pop() {
        if g > nodes.g[s as usize] || nodes.closed[s as usize] {
            continue; // stale entry
        }
        let bits = reg.get(s).to_vec();
        if space.is_goal(&bits) {
            stats.states = reg.len() as u64;
            return (Outcome::Solved(nodes.plan_to(s, space)), stats);
        }
        if let Some(o) = limits.exceeded(stats.expanded) {
            stats.states = reg.len() as u64;
            return (o, stats);
        }
        nodes.closed[s as usize] = true;
        stats.expanded += 1;
        space.applicable(&bits, &mut applicable);
        for &a in &applicable {
            space.apply(&bits, a, &mut succ, &mut scratch);
            stats.generated += 1;
            let (t, _) = reg.insert(&succ);
            nodes.ensure(t);
            let new_g = g + space.task.actions[a as usize].cost;
            if new_g >= nodes.g[t as usize] {
                continue;
            }
            if nodes.h[t as usize] == UNKNOWN_H {
                stats.evaluated += 1;
                nodes.h[t as usize] = match h.evaluate(space, &succ, &mut preferred) {
                    Some(v) => v,
                    None => {
                        stats.dead_ends += 1;
                        DEAD_END
                    }
                };
            }
            let ht = nodes.h[t as usize];
            if ht == DEAD_END {
                continue;
            }
            if nodes.closed[t as usize] {
                nodes.closed[t as usize] = false;
                stats.reopened += 1;
            }
            nodes.g[t as usize] = new_g;
            nodes.parent[t as usize] = s;
            nodes.action[t as usize] = a;
            seq += 1;
            open.push(Reverse((new_g + ht, ht, seq, t, new_g)));
        }
    }
    stats.states = reg.len() as u64;
    (Outcome::Unsolvable, stats)
}
