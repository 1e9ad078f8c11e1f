//! LM-cut (Helmert & Domshlak 2009): repeatedly find a cut of the justification graph between
//! the state and the goal zone, add its minimum cost, and discount it. Admissible; defined for
//! tasks without axioms (as in Fast Downward).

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
    unsat: Vec<u32>,
    in_zone: Vec<bool>,
    in_front: Vec<bool>,
    heap: BinaryHeap<Reverse<(u32, u32)>>,
    /// How often each fact occurs in the goal (the goal operator's preconditions).
    goal_mult: Vec<u32>,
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
            unsat: vec![0; n_ops],
            in_zone: vec![false; n_facts],
            in_front: vec![false; n_facts],
            heap: BinaryHeap::new(),
            goal_mult: {
                let mut m = vec![0u32; n_facts];
                rt.goal.iter().for_each(|&g| m[g as usize] += 1);
                m
            },
        }
    }

    fn pre<'a>(&self, rt: &'a RelaxedTask, o: usize) -> &'a [u32] {
        if o == rt.ops.len() { &rt.goal } else { rt.pre(o) }
    }

    /// hmax under the current operator costs; sets `pcf` (precondition choice) per operator.
    fn compute_hmax(&mut self, rt: &RelaxedTask, bits: &[u64]) {
        let goal_fact = rt.n as u32;
        let init_fact = rt.n as u32 + 1;
        self.hmax.iter_mut().for_each(|h| *h = INF);
        self.heap.clear();
        let n_ops = rt.ops.len() + 1;
        for o in 0..n_ops {
            let pre = self.pre(rt, o);
            self.unsat[o] = pre.len() as u32;
            self.pcf[o] = init_fact;
        }
        let (hmax, heap) = (&mut self.hmax, &mut self.heap);
        rt.true_facts(bits, |f| {
            hmax[f as usize] = 0;
            heap.push(Reverse((0, f)));
        });
        self.hmax[init_fact as usize] = 0;
        let mut fire = |this: &mut Self, o: usize, c: u32| {
            let c = c.saturating_add(this.op_cost[o]);
            let effs: &[u32] = if o == rt.ops.len() { std::slice::from_ref(&goal_fact) } else { rt.eff(o) };
            for &e in effs {
                if c < this.hmax[e as usize] {
                    this.hmax[e as usize] = c;
                    this.heap.push(Reverse((c, e)));
                }
            }
        };
        for o in 0..n_ops {
            if self.unsat[o] == 0 {
                fire(self, o, 0);
            }
        }
        while let Some(Reverse((c, f))) = self.heap.pop() {
            if c > self.hmax[f as usize] || f >= goal_fact {
                continue;
            }
            let ops: Vec<u32> = rt.ops_with_pre(f).to_vec();
            for o in ops {
                self.touch(o as usize, f, c, &mut fire);
            }
            for _ in 0..self.goal_mult[f as usize] {
                self.touch(rt.ops.len(), f, c, &mut fire);
            }
        }
    }

    fn touch(&mut self, o: usize, f: u32, c: u32, fire: &mut impl FnMut(&mut Self, usize, u32)) {
        self.unsat[o] -= 1;
        if self.unsat[o] == 0 {
            // Facts pop in cost order, so the last precondition to arrive has the max cost.
            self.pcf[o] = f;
            fire(self, o, c);
        }
    }

    /// The LM-cut value of `bits`, `None` for a dead end.
    pub fn evaluate(&mut self, rt: &RelaxedTask, bits: &[u64]) -> Option<u32> {
        for (o, op) in rt.ops.iter().enumerate() {
            self.op_cost[o] = op.cost;
        }
        self.op_cost[rt.ops.len()] = 0;
        let goal_fact = rt.n;
        let mut h = 0u32;
        loop {
            self.compute_hmax(rt, bits);
            match self.hmax[goal_fact] {
                INF => return None,
                0 => return Some(h),
                _ => {}
            }
            // Goal zone: facts that reach the goal through zero-cost justification edges.
            self.in_zone.iter_mut().for_each(|z| *z = false);
            self.in_zone[goal_fact] = true;
            let mut stack = vec![goal_fact as u32];
            while let Some(e) = stack.pop() {
                for &o in &self.ach[self.ach_start[e as usize] as usize..self.ach_start[e as usize + 1] as usize] {
                    let o = o as usize;
                    if self.op_cost[o] == 0 && self.unsat[o] == 0 {
                        let p = self.pcf[o] as usize;
                        if !self.in_zone[p] {
                            self.in_zone[p] = true;
                            stack.push(p as u32);
                        }
                    }
                }
            }
            // Forward from the state without entering the zone; the cut is every operator that
            // leads from there into the zone.
            self.in_front.iter_mut().for_each(|z| *z = false);
            let mut stack: Vec<u32> = Vec::new();
            {
                let in_front = &mut self.in_front;
                rt.true_facts(bits, |f| {
                    in_front[f as usize] = true;
                    stack.push(f);
                });
            }
            let init_fact = rt.n + 1;
            self.in_front[init_fact] = true;
            stack.push(init_fact as u32);
            let mut cut = Vec::new();
            while let Some(f) = stack.pop() {
                let candidates: Vec<u32> = if f as usize == init_fact {
                    (0..rt.ops.len() as u32 + 1).filter(|&o| self.pcf[o as usize] == f).collect()
                } else {
                    let mut v: Vec<u32> = rt.ops_with_pre(f).to_vec();
                    if self.goal_mult[f as usize] > 0 {
                        v.push(rt.ops.len() as u32);
                    }
                    v
                };
                for o in candidates {
                    let o = o as usize;
                    if self.unsat[o] != 0 || self.pcf[o] != f {
                        continue;
                    }
                    let effs: Vec<u32> = if o == rt.ops.len() { vec![goal_fact as u32] } else { rt.eff(o).to_vec() };
                    for e in effs {
                        if self.in_zone[e as usize] {
                            cut.push(o);
                        } else if !self.in_front[e as usize] {
                            self.in_front[e as usize] = true;
                            stack.push(e);
                        }
                    }
                }
            }
            cut.sort_unstable();
            cut.dedup();
            let m = cut.iter().map(|&o| self.op_cost[o]).min().unwrap_or(0);
            if m == 0 {
                // Cannot happen for a correct cut; stop rather than loop.
                return Some(h);
            }
            h += m;
            for &o in &cut {
                self.op_cost[o] -= m;
            }
        }
    }
}
