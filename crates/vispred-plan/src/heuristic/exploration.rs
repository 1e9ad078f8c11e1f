//! hmax, hadd and hFF over the relaxed task: a generalised Dijkstra exploration from the
//! state's true facts, with best supporters for FF's relaxed-plan extraction and preferred
//! operators (relaxed-plan actions whose preconditions already hold).

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use super::relaxed::{NO_ACTION, RelaxedTask};

pub const INF: u32 = u32::MAX;
/// Costs below this go to buckets; larger hadd values go to a heap. Within a bucket facts pop
/// last in, first out, as in Fast Downward's bucket queue: the order decides which of several
/// equally cheap supporters is kept, and so which relaxed plan hFF extracts. (First in, first
/// out moved expansion counts away from FD's on most of `ipc-suite.txt`; see
/// docs/benchmarks.md.)
const BUCKETS: usize = 1024;

/// A bucket priority queue for an exploration, where costs pushed only grow (a push below
/// the current bucket is still popped first, so it stays correct if one does not).
struct CostQueue {
    buckets: Vec<Vec<u32>>,
    current: usize,
    /// One past the highest bucket used since the last clear.
    used: usize,
    len: usize,
    overflow: BinaryHeap<Reverse<(u32, u32)>>,
}

impl CostQueue {
    fn new() -> Self {
        CostQueue { buckets: vec![Vec::new(); BUCKETS], current: 0, used: 0, len: 0, overflow: BinaryHeap::new() }
    }

    fn clear(&mut self) {
        for b in &mut self.buckets[..self.used] {
            b.clear();
        }
        self.used = 0;
        self.current = 0;
        self.len = 0;
        self.overflow.clear();
    }

    fn push(&mut self, cost: u32, fact: u32) {
        if (cost as usize) < BUCKETS {
            self.buckets[cost as usize].push(fact);
            self.current = self.current.min(cost as usize);
            self.used = self.used.max(cost as usize + 1);
            self.len += 1;
        } else {
            self.overflow.push(Reverse((cost, fact)));
        }
    }

    fn pop(&mut self) -> Option<(u32, u32)> {
        if self.len > 0 {
            while self.buckets[self.current].is_empty() {
                self.current += 1;
            }
            self.len -= 1;
            let f = self.buckets[self.current].pop().expect("non-empty bucket");
            return Some((self.current as u32, f));
        }
        self.overflow.pop().map(|Reverse(x)| x)
    }
}
/// Costs saturate here (FD does the same) so hadd cannot overflow.
const MAX_COST: u32 = 100_000_000;

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Combine {
    Max,
    Add,
}

pub struct Exploration {
    pub cost: Vec<u32>,
    pub supporter: Vec<u32>,
    unsat: Vec<u32>,
    op_acc: Vec<u32>,
    heap: CostQueue,
    marked_op: Vec<bool>,
    /// Actions already counted in the relaxed plan (only used with conditional effects).
    marked_action: Vec<bool>,
    marked_fact: Vec<bool>,
    stack: Vec<u32>,
    touched_ops: Vec<u32>,
    is_goal: Vec<bool>,
    n_goals: usize,
}

impl Exploration {
    pub fn new(rt: &RelaxedTask) -> Self {
        Exploration {
            cost: vec![INF; rt.n],
            supporter: vec![u32::MAX; rt.n],
            unsat: vec![0; rt.ops.len()],
            op_acc: vec![0; rt.ops.len()],
            heap: CostQueue::new(),
            marked_op: vec![false; rt.ops.len()],
            marked_action: vec![false; if rt.multi_op_actions { rt.n_actions } else { 0 }],
            marked_fact: vec![false; rt.n],
            stack: Vec::new(),
            touched_ops: Vec::new(),
            is_goal: {
                let mut g = vec![false; rt.n];
                rt.goal.iter().for_each(|&f| g[f as usize] = true);
                g
            },
            n_goals: {
                let mut g = rt.goal.clone();
                g.sort_unstable();
                g.dedup();
                g.len()
            },
        }
    }

    /// Explores from `bits`; returns the goal's hmax/hadd value, `INF` if unreachable.
    pub fn run(&mut self, rt: &RelaxedTask, bits: &[u64], combine: Combine) -> u32 {
        self.cost.iter_mut().for_each(|c| *c = INF);
        for (o, op) in rt.ops.iter().enumerate() {
            self.unsat[o] = op.pre.1 - op.pre.0;
            self.op_acc[o] = 0;
        }
        self.heap.clear();
        let (cost, supporter, heap) = (&mut self.cost, &mut self.supporter, &mut self.heap);
        rt.true_facts(bits, |f| {
            cost[f as usize] = 0;
            supporter[f as usize] = u32::MAX;
            heap.push(0, f);
        });
        for &o in &rt.no_pre_ops {
            self.fire(rt, o as usize, 0);
        }
        // A fact's valid pop (cost equal to its final cost) happens exactly once, since a
        // fact is only pushed again with a strictly lower cost.
        let mut goals_left = self.n_goals;
        while let Some((c, f)) = self.heap.pop() {
            if c > self.cost[f as usize] {
                continue;
            }
            if self.is_goal[f as usize] {
                goals_left -= 1;
                if goals_left == 0 {
                    break;
                }
            }
            for &o in rt.ops_with_pre(f) {
                let o = o as usize;
                self.op_acc[o] = match combine {
                    Combine::Max => self.op_acc[o].max(c),
                    Combine::Add => self.op_acc[o].saturating_add(c).min(MAX_COST),
                };
                self.unsat[o] -= 1;
                if self.unsat[o] == 0 {
                    let acc = self.op_acc[o];
                    self.fire(rt, o, acc);
                }
            }
        }
        let mut h = 0u32;
        for &g in &rt.goal {
            let c = self.cost[g as usize];
            if c == INF {
                return INF;
            }
            h = match combine {
                Combine::Max => h.max(c),
                Combine::Add => h.saturating_add(c).min(MAX_COST),
            };
        }
        h
    }

    fn fire(&mut self, rt: &RelaxedTask, o: usize, acc: u32) {
        let c = acc.saturating_add(rt.ops[o].cost).min(MAX_COST);
        for &e in rt.eff(o) {
            if c < self.cost[e as usize] {
                self.cost[e as usize] = c;
                self.supporter[e as usize] = o as u32;
                self.heap.push(c, e);
            }
        }
    }

    /// After an `Add` run: the cost of FF's relaxed plan; `preferred` gets its actions whose
    /// preconditions all hold in the state.
    pub fn relaxed_plan(&mut self, rt: &RelaxedTask, preferred: &mut Vec<u32>) -> u32 {
        preferred.clear();
        self.stack.clear();
        for &o in &self.touched_ops {
            self.marked_op[o as usize] = false;
            let a = rt.ops[o as usize].action;
            if rt.multi_op_actions && a != NO_ACTION {
                self.marked_action[a as usize] = false;
            }
        }
        self.touched_ops.clear();
        self.marked_fact.iter_mut().for_each(|m| *m = false);
        let mut h = 0u32;
        self.stack.extend(rt.goal.iter().copied());
        while let Some(f) = self.stack.pop() {
            if self.marked_fact[f as usize] {
                continue;
            }
            self.marked_fact[f as usize] = true;
            // A fact true in the state has no supporter; one reached at cost 0 through
            // zero-cost actions has, and those actions belong to the plan (and may be preferred).
            let o = self.supporter[f as usize];
            if o == u32::MAX || self.marked_op[o as usize] {
                continue;
            }
            self.marked_op[o as usize] = true;
            self.touched_ops.push(o);
            let op = &rt.ops[o as usize];
            // An action's cost counts once, however many of its effects the plan uses.
            if !rt.multi_op_actions || op.action == NO_ACTION || !self.marked_action[op.action as usize] {
                h += op.cost;
                if rt.multi_op_actions && op.action != NO_ACTION {
                    self.marked_action[op.action as usize] = true;
                }
            }
            let pre = rt.pre(o as usize);
            if op.action != NO_ACTION && pre.iter().all(|&p| self.supporter[p as usize] == u32::MAX) {
                preferred.push(op.action);
            }
            self.stack.extend(pre.iter().copied());
        }
        preferred.sort_unstable();
        preferred.dedup();
        h
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cost_queue_pops_cheapest_first_and_equal_costs_last_in_first_out() {
        let mut q = CostQueue::new();
        for (cost, fact) in [(3, 30), (1, 10), (1, 11), (3, 31), (1, 12)] {
            q.push(cost, fact);
        }
        assert_eq!(q.pop(), Some((1, 12)));
        // A push below the current bucket is still popped first.
        q.push(0, 5);
        let rest: Vec<_> = std::iter::from_fn(|| q.pop()).collect();
        assert_eq!(rest, vec![(0, 5), (1, 11), (1, 10), (3, 31), (3, 30)]);
        q.push(2, 7);
        q.clear();
        assert_eq!(q.pop(), None);
    }
}
