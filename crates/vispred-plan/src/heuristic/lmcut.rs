//! LM-cut (Helmert & Domshlak 2009): repeatedly find a cut of the justification graph between
//! the state and the goal zone, add its minimum cost, and discount it; hmax is repaired
//! incrementally after each cut, as in Fast Downward (each operator keeps the cost of its
//! precondition choice, since a repair lowers hmax before it revisits the operator). It runs
//! on the relaxed task, where axioms are free operators and negated conditions facts of their
//! own, both sound relaxations, so it is admissible with derived predicates too (Fast Downward
//! refuses them). Tasks with conditional effects are refused: one action would count once per
//! effect.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use super::exploration::INF;
use super::relaxed::RelaxedTask;

pub struct LmCut {
    /// Operators that add fact f (CSR over facts, plus the artificial goal fact).
    ach_start: Vec<u32>,
    ach: Vec<u32>,
    op_cost: Vec<u32>,
    hmax: Vec<u32>,
    pcf: Vec<u32>,
    /// The hmax of each operator's `pcf` when it was chosen. Kept apart from `hmax[pcf]`
    /// because an incremental repair lowers `hmax` before it revisits the operators.
    pcf_cost: Vec<u32>,
    unsat: Vec<u32>,
    in_zone: Vec<bool>,
    in_front: Vec<bool>,
    heap: BinaryHeap<Reverse<(u32, u32)>>,
    /// How often each fact occurs in the goal (the goal operator's preconditions).
    goal_mult: Vec<u32>,
    /// Operators without preconditions (the artificial goal one too when the goal is empty).
    no_pre_ops: Vec<u32>,
    // Buffers reused across evaluations: the state's relaxed facts, the goal zone and the
    // front (to unmark them), operators to fire, the cut.
    state_facts: Vec<u32>,
    zone: Vec<u32>,
    front: Vec<u32>,
    fired: Vec<u32>,
    cut: Vec<u32>,
}

impl LmCut {
    pub fn new(rt: &RelaxedTask) -> Self {
        let n_ops = rt.ops.len() + 1; // + the artificial goal operator
        let n_facts = rt.n + 2; // + artificial goal and init facts
        let mut counts = vec![0u32; n_facts + 1];
        for o in 0..rt.ops.len() {
            for &e in rt.eff(o) {
                counts[e as usize] += 1;
            }
        }
        counts[rt.n] += 1;
        let mut ach_start = vec![0u32; n_facts + 1];
        let mut acc = 0;
        for f in 0..n_facts {
            ach_start[f] = acc;
            acc += counts[f];
        }
        ach_start[n_facts] = acc;
        let mut fill = ach_start.clone();
        let mut ach = vec![0u32; acc as usize];
        for o in 0..rt.ops.len() {
            for &e in rt.eff(o) {
                ach[fill[e as usize] as usize] = o as u32;
                fill[e as usize] += 1;
            }
        }
        ach[fill[rt.n] as usize] = rt.ops.len() as u32;
        LmCut {
            ach_start,
            ach,
            op_cost: vec![0; n_ops],
            hmax: vec![INF; n_facts],
            pcf: vec![0; n_ops],
            pcf_cost: vec![0; n_ops],
            unsat: vec![0; n_ops],
            in_zone: vec![false; n_facts],
            in_front: vec![false; n_facts],
            heap: BinaryHeap::new(),
            goal_mult: {
                let mut m = vec![0u32; n_facts];
                rt.goal.iter().for_each(|&g| m[g as usize] += 1);
                m
            },
            no_pre_ops: {
                let mut v = rt.no_pre_ops.clone();
                if rt.goal.is_empty() {
                    v.push(rt.ops.len() as u32);
                }
                v
            },
            state_facts: Vec::new(),
            zone: Vec::new(),
            front: Vec::new(),
            fired: Vec::new(),
            cut: Vec::new(),
        }
    }

    fn pre<'a>(&self, rt: &'a RelaxedTask, o: usize) -> &'a [u32] {
        if o == rt.ops.len() { &rt.goal } else { rt.pre(o) }
    }

    fn eff<'a>(rt: &'a RelaxedTask, o: usize, goal_fact: &'a u32) -> &'a [u32] {
        if o == rt.ops.len() { std::slice::from_ref(goal_fact) } else { rt.eff(o) }
    }

    /// The precondition choice of reachable operator `o`: its first precondition (in fact
    /// order: basic facts by predicate, then derived ones, then negations) of maximal hmax.
    /// Any maximal one gives an admissible LM-cut, but the value depends on the choice (Fast
    /// Downward's is the last to pop from its queue). The first, independent of pop order,
    /// gave fewer A* expansions than the last to pop on the first 70 tasks of
    /// `ipc-suite.txt` (geometric mean 0.86×: fewer on 21, more on 13), not on every one.
    fn first_max_pre(&self, rt: &RelaxedTask, o: usize) -> u32 {
        let pre = self.pre(rt, o);
        let mut best = pre[0];
        for &p in pre {
            if self.hmax[p as usize] > self.hmax[best as usize] {
                best = p;
            }
        }
        best
    }

    /// Lowers the hmax of `o`'s effects to `c` where that is cheaper.
    fn relax_effects(&mut self, rt: &RelaxedTask, o: usize, c: u32) {
        let goal_fact = rt.n as u32;
        for &e in Self::eff(rt, o, &goal_fact) {
            if c < self.hmax[e as usize] {
                self.hmax[e as usize] = c;
                self.heap.push(Reverse((c, e)));
            }
        }
    }

    /// hmax under the current operator costs from the state's facts; sets `pcf` per reachable
    /// operator.
    fn first_exploration(&mut self, rt: &RelaxedTask) {
        let init_fact = rt.n as u32 + 1;
        self.hmax.iter_mut().for_each(|h| *h = INF);
        self.heap.clear();
        let n_ops = rt.ops.len() + 1;
        for o in 0..n_ops {
            self.unsat[o] = self.pre(rt, o).len() as u32;
            self.pcf[o] = init_fact;
            self.pcf_cost[o] = 0;
        }
        for i in 0..self.state_facts.len() {
            let f = self.state_facts[i];
            self.hmax[f as usize] = 0;
            self.heap.push(Reverse((0, f)));
        }
        self.hmax[init_fact as usize] = 0;
        for i in 0..self.no_pre_ops.len() {
            let o = self.no_pre_ops[i] as usize;
            self.relax_effects(rt, o, self.op_cost[o]);
        }
        let goal_fact = rt.n as u32;
        while let Some(Reverse((c, f))) = self.heap.pop() {
            if c > self.hmax[f as usize] || f >= goal_fact {
                continue;
            }
            let mut fired = std::mem::take(&mut self.fired);
            let unsat = &mut self.unsat;
            for_each_op_with_pre(rt, &self.goal_mult, f, |o| {
                unsat[o] -= 1;
                if unsat[o] == 0 {
                    fired.push(o as u32);
                }
            });
            for &o in &fired {
                let o = o as usize;
                // Facts pop in cost order, so `f`, the last to arrive, has the max cost `c`.
                self.pcf[o] = self.first_max_pre(rt, o);
                self.pcf_cost[o] = c;
                self.relax_effects(rt, o, c.saturating_add(self.op_cost[o]));
            }
            fired.clear();
            self.fired = fired;
        }
    }

    /// After the costs of `cut` dropped: hmax values only fall, so they are repaired from the
    /// cut's effects outwards (Fast Downward's incremental exploration) rather than recomputed.
    fn incremental_exploration(&mut self, rt: &RelaxedTask, cut: &[u32]) {
        let goal_fact = rt.n as u32;
        self.heap.clear();
        for &o in cut {
            let o = o as usize;
            // The stored cost, not `hmax[pcf]`: an earlier cut operator may already have lowered
            // that, while this operator's other preconditions still cost what they did.
            let c = self.pcf_cost[o].saturating_add(self.op_cost[o]);
            self.relax_effects(rt, o, c);
        }
        while let Some(Reverse((c, f))) = self.heap.pop() {
            if c != self.hmax[f as usize] || f >= goal_fact {
                continue;
            }
            let mut fired = std::mem::take(&mut self.fired);
            let (unsat, pcf, pcf_cost) = (&self.unsat, &self.pcf, &self.pcf_cost);
            for_each_op_with_pre(rt, &self.goal_mult, f, |o| {
                if unsat[o] == 0 && pcf[o] == f && pcf_cost[o] > c {
                    fired.push(o as u32);
                }
            });
            for &o in &fired {
                let o = o as usize;
                // f got cheaper; the operator's cost is its costliest precondition's.
                let best = self.first_max_pre(rt, o);
                let old = self.pcf_cost[o];
                self.pcf[o] = best;
                self.pcf_cost[o] = self.hmax[best as usize];
                if self.pcf_cost[o] != old {
                    self.relax_effects(rt, o, self.pcf_cost[o].saturating_add(self.op_cost[o]));
                }
            }
            fired.clear();
            self.fired = fired;
        }
    }

    /// Marks the goal zone: facts that reach the goal through zero-cost justification edges.
    fn mark_goal_zone(&mut self, goal_fact: usize) {
        self.in_zone[goal_fact] = true;
        self.zone.push(goal_fact as u32);
        let mut i = 0;
        while i < self.zone.len() {
            let e = self.zone[i] as usize;
            i += 1;
            for k in self.ach_start[e]..self.ach_start[e + 1] {
                let o = self.ach[k as usize] as usize;
                if self.op_cost[o] == 0 && self.unsat[o] == 0 {
                    let p = self.pcf[o] as usize;
                    if !self.in_zone[p] {
                        self.in_zone[p] = true;
                        self.zone.push(p as u32);
                    }
                }
            }
        }
    }

    /// The cut: every operator whose justification edge leads from the facts reachable from
    /// the state without entering the goal zone into the zone.
    fn find_cut(&mut self, rt: &RelaxedTask, cut: &mut Vec<u32>) {
        let goal_fact = rt.n as u32;
        let init_fact = rt.n as u32 + 1;
        cut.clear();
        self.front.clear();
        for i in 0..self.state_facts.len() {
            let f = self.state_facts[i];
            self.in_front[f as usize] = true;
            self.front.push(f);
        }
        self.in_front[init_fact as usize] = true;
        self.front.push(init_fact);
        let mut i = 0;
        let mut candidates = std::mem::take(&mut self.fired);
        while i < self.front.len() {
            let f = self.front[i];
            i += 1;
            candidates.clear();
            if f == init_fact {
                candidates.extend(self.no_pre_ops.iter().copied().filter(|&o| self.pcf[o as usize] == f));
            } else {
                for_each_op_with_pre(rt, &self.goal_mult, f, |o| candidates.push(o as u32));
            }
            for &o in &candidates {
                let o = o as usize;
                if self.unsat[o] != 0 || self.pcf[o] != f {
                    continue;
                }
                let effects = Self::eff(rt, o, &goal_fact);
                // An operator entering the goal zone is cut, and its other effects are not
                // reached through it (as Fast Downward): a smaller front gives a smaller cut,
                // still a landmark, since the first step of a relaxed plan that adds a zone
                // fact has its precondition choice in the front so built.
                if effects.iter().any(|&e| self.in_zone[e as usize]) {
                    cut.push(o as u32);
                    continue;
                }
                for &e in effects {
                    if !self.in_front[e as usize] {
                        self.in_front[e as usize] = true;
                        self.front.push(e);
                    }
                }
            }
        }
        candidates.clear();
        self.fired = candidates;
        cut.sort_unstable();
        cut.dedup();
    }

    /// The LM-cut value of `bits`, `None` for a dead end.
    pub fn evaluate(&mut self, rt: &RelaxedTask, bits: &[u64]) -> Option<u32> {
        for (o, op) in rt.ops.iter().enumerate() {
            self.op_cost[o] = op.cost;
        }
        self.op_cost[rt.ops.len()] = 0;
        self.state_facts.clear();
        let state_facts = &mut self.state_facts;
        rt.true_facts(bits, |f| state_facts.push(f));
        let goal_fact = rt.n;
        self.first_exploration(rt);
        let mut h = 0u32;
        let mut cut = std::mem::take(&mut self.cut);
        let result = loop {
            match self.hmax[goal_fact] {
                INF => break None,
                0 => break Some(h),
                _ => {}
            }
            self.mark_goal_zone(goal_fact);
            self.find_cut(rt, &mut cut);
            for &f in &self.zone {
                self.in_zone[f as usize] = false;
            }
            self.zone.clear();
            for &f in &self.front {
                self.in_front[f as usize] = false;
            }
            let m = cut.iter().map(|&o| self.op_cost[o as usize]).min().unwrap_or(0);
            if m == 0 {
                // Cannot happen for a correct cut; stop rather than loop.
                break Some(h);
            }
            h += m;
            for &o in &cut {
                self.op_cost[o as usize] -= m;
            }
            self.incremental_exploration(rt, &cut);
        };
        self.cut = cut;
        result
    }
}

/// The operators with `f` as a precondition, the artificial goal operator once per goal
/// occurrence of `f` included.
fn for_each_op_with_pre(rt: &RelaxedTask, goal_mult: &[u32], f: u32, mut visit: impl FnMut(usize)) {
    for &o in rt.ops_with_pre(f) {
        visit(o as usize);
    }
    for _ in 0..goal_mult[f as usize] {
        visit(rt.ops.len());
    }
}

/// LM-cut by the book, to test the incremental one against: hmax recomputed from scratch by
/// fixpoint iteration for every cut, with the same precondition choice and front rule.
#[cfg(test)]
pub(crate) mod reference {
    use super::*;

    pub(crate) fn lmcut(rt: &RelaxedTask, bits: &[u64]) -> Option<u32> {
        let n_ops = rt.ops.len() + 1;
        let goal_fact = rt.n;
        let mut cost: Vec<u32> = rt.ops.iter().map(|o| o.cost).chain([0]).collect();
        let pre = |o: usize| if o == rt.ops.len() { &rt.goal[..] } else { rt.pre(o) };
        let gf = goal_fact as u32;
        let eff = |o: usize| if o == rt.ops.len() { std::slice::from_ref(&gf) } else { rt.eff(o) };
        let mut state = Vec::new();
        rt.true_facts(bits, |f| state.push(f));
        let mut h = 0;
        loop {
            // hmax by fixpoint iteration.
            let mut hm = vec![INF; rt.n + 1];
            for &f in &state {
                hm[f as usize] = 0;
            }
            let mut pcf = vec![u32::MAX; n_ops];
            loop {
                let mut changed = false;
                for o in 0..n_ops {
                    let mut best = u32::MAX;
                    let mut c = 0;
                    let mut ok = true;
                    for &p in pre(o) {
                        if hm[p as usize] == INF {
                            ok = false;
                            break;
                        }
                        if best == u32::MAX || hm[p as usize] > c {
                            best = p;
                            c = hm[p as usize];
                        }
                    }
                    if !ok {
                        continue;
                    }
                    pcf[o] = best;
                    let v = c + cost[o];
                    for &e in eff(o) {
                        if v < hm[e as usize] {
                            hm[e as usize] = v;
                            changed = true;
                        }
                    }
                }
                if !changed {
                    break;
                }
            }
            match hm[goal_fact] {
                INF => return None,
                0 => return Some(h),
                _ => {}
            }
            let mut zone = vec![false; rt.n + 1];
            let mut stack = vec![goal_fact as u32];
            zone[goal_fact] = true;
            while let Some(f) = stack.pop() {
                for o in 0..n_ops {
                    if cost[o] == 0 && pcf[o] != u32::MAX && eff(o).contains(&f) {
                        let p = pcf[o];
                        if p != u32::MAX && !zone[p as usize] {
                            zone[p as usize] = true;
                            stack.push(p);
                        }
                    }
                }
            }
            let mut front = vec![false; rt.n + 1];
            let mut stack: Vec<u32> = state.clone();
            state.iter().for_each(|&f| front[f as usize] = true);
            let mut cut = Vec::new();
            let mut no_pre_done = false;
            loop {
                let next: Vec<usize> = if !no_pre_done {
                    no_pre_done = true;
                    (0..n_ops).filter(|&o| pre(o).is_empty()).collect()
                } else if let Some(f) = stack.pop() {
                    (0..n_ops).filter(|&o| pcf[o] == f).collect()
                } else {
                    break;
                };
                for o in next {
                    if eff(o).iter().any(|&e| zone[e as usize]) {
                        cut.push(o);
                    } else {
                        for &e in eff(o) {
                            if !front[e as usize] {
                                front[e as usize] = true;
                                stack.push(e);
                            }
                        }
                    }
                }
            }
            cut.sort_unstable();
            cut.dedup();
            let m = cut.iter().map(|&o| cost[o]).min().unwrap();
            assert!(m > 0);
            h += m;

            for &o in &cut {
                cost[o] -= m;
            }
        }
    }
}
