//! The delete relaxation of a ground task, axioms included, as Fast Downward builds it:
//! actions become relaxed operators of cost 1, axioms operators of cost 0. Negative conditions
//! get facts of their own: `not p` for a basic fact is added by the actions that delete `p`;
//! `not d` for a derived fact gets *negated axioms*, the dual of d's rules (each rule body
//! falsified by one literal), computed exactly where that stays small and non-recursive and
//! otherwise over-approximated as always reachable. Conditions on counts are dropped.

use crate::state::Layout;
use crate::task::{FactId, GroundTask};

/// Above this many disjuncts a negated axiom is over-approximated instead.
const MAX_DUAL_DISJUNCTS: usize = 64;
/// Total budget for negated-axiom operators.
const MAX_DUAL_OPS: usize = 200_000;

pub const NO_ACTION: u32 = u32::MAX;

#[derive(Clone, Debug)]
pub struct ROp {
    pub pre: (u32, u32),
    pub eff: (u32, u32),
    pub cost: u32,
    /// The ground action, or `NO_ACTION` for an axiom.
    pub action: u32,
}

pub struct RelaxedTask {
    /// Relaxed facts `0..n_pos` are the task's facts; the rest negate `neg_base[i - n_pos]`.
    pub n_pos: usize,
    pub n: usize,
    pub neg_base: Vec<FactId>,
    pub ops: Vec<ROp>,
    pub pre: Vec<u32>,
    pub eff: Vec<u32>,
    /// CSR: operators with fact f as precondition are `pre_of[pre_of_start[f]..pre_of_start[f+1]]`.
    pub pre_of_start: Vec<u32>,
    pub pre_of: Vec<u32>,
    pub no_pre_ops: Vec<u32>,
    pub goal: Vec<u32>,
    /// Number of ground actions; with conditional effects an action has several operators
    /// (one per effect), and FF counts its cost once.
    pub n_actions: usize,
    pub multi_op_actions: bool,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Dual {
    Unknown,
    InProgress,
    Free,
    Fact(u32),
}

struct Builder<'a> {
    task: &'a GroundTask,
    neg_id: Vec<Option<u32>>,
    dual: Vec<Dual>,
    neg_base: Vec<FactId>,
    rules_of: Vec<Vec<(usize, usize)>>,
    stratum_of: Vec<usize>,
    ops: Vec<(Vec<u32>, Vec<u32>, u32, u32)>,
    dual_ops: usize,
}

impl Builder<'_> {
    fn new_neg(&mut self, f: FactId) -> u32 {
        let id = (self.task.n_facts() + self.neg_base.len()) as u32;
        self.neg_base.push(f);
        self.neg_id[f as usize] = Some(id);
        id
    }

    /// The relaxed fact for `not f`, or `None` when it is treated as always reachable.
    fn neg(&mut self, f: FactId) -> Option<u32> {
        if let Some(id) = self.neg_id[f as usize] {
            return Some(id);
        }
        if !self.task.is_derived(f) {
            return Some(self.new_neg(f));
        }
        let di = f as usize - self.task.n_basic;
        match self.dual[di] {
            Dual::Free | Dual::InProgress => return None,
            Dual::Fact(id) => return Some(id),
            Dual::Unknown => {}
        }
        self.dual[di] = Dual::InProgress;
        let result = self.build_dual(f);
        self.dual[di] = match result {
            Some(id) => Dual::Fact(id),
            None => Dual::Free,
        };
        result
    }

    /// Negated axioms for derived fact `d`: not d <=> every rule of d has a false literal.
    fn build_dual(&mut self, d: FactId) -> Option<u32> {
        let di = d as usize - self.task.n_basic;
        let my_stratum = self.stratum_of[di];
        let mut per_rule: Vec<Vec<u32>> = Vec::new();
        let task = self.task;
        for &(s, r) in &self.rules_of[di].clone() {
            let rule = &task.axiom_strata[s][r];
            let recursive = rule
                .pos
                .iter()
                .any(|&f| task.is_derived(f) && self.stratum_of[f as usize - task.n_basic] == my_stratum);
            if recursive || !rule.counts.is_empty() {
                continue; // this rule's negation is over-approximated as true
            }
            let mut alts = Vec::new();
            let mut free = false;
            for &f in &rule.pos {
                match self.neg(f) {
                    Some(n) => alts.push(n),
                    None => free = true,
                }
            }
            alts.extend(rule.neg.iter().copied());
            if free || alts.is_empty() {
                if alts.is_empty() && !free {
                    // An unconditional rule: d always holds, so `not d` is unreachable.
                    per_rule.push(Vec::new());
                }
                continue;
            }
            per_rule.push(alts);
        }
        if per_rule.is_empty() {
            return None;
        }
        let mut conjs: Vec<Vec<u32>> = vec![Vec::new()];
        for alts in &per_rule {
            let mut next = Vec::with_capacity(conjs.len() * alts.len());
            for c in &conjs {
                for &l in alts {
                    let mut c2 = c.clone();
                    if !c2.contains(&l) {
                        c2.push(l);
                    }
                    next.push(c2);
                }
            }
            if next.len() > MAX_DUAL_DISJUNCTS || self.dual_ops + next.len() > MAX_DUAL_OPS {
                return None;
            }
            conjs = next;
        }
        // Drop contradictory disjuncts (f and not f): no real state satisfies them.
        let n_pos = self.task.n_facts() as u32;
        conjs.retain(|c| !c.iter().any(|&l| l >= n_pos && c.contains(&self.neg_base[(l - n_pos) as usize])));
        for c in &mut conjs {
            c.sort_unstable();
        }
        conjs.sort();
        conjs.dedup();
        let id = self.new_neg(d);
        self.dual_ops += conjs.len();
        for c in conjs {
            self.ops.push((c, vec![id], 0, NO_ACTION));
        }
        Some(id)
    }
}

/// At most this many preconditions have their strict subsets looked up for a dominating
/// operator (2^n lookups each; Fast Downward's limit). Larger ones only lose exact duplicates.
const MAX_SUBSET_PRECONDITIONS: usize = 5;

/// Removes every effect that another operator achieves at no higher cost from a subset of the
/// preconditions (an earlier operator, when the two are equal), and operators left without
/// effects: Fast Downward's `simplify` of unary operators, an effect of an operator being one
/// of its unary operators. A dominated effect can never be reached more cheaply through its
/// operator, so hmax and hadd are unchanged; only ties between equally cheap supporters, and
/// so FF's relaxed plans, can differ. Trucks p16, as `vispred plan` grounds it, keeps 925
/// of its 7,980 operators (most lost every effect to goal relevance) and 1,240 of their
/// 2,095 effects, and each evaluation explores that much less.
fn drop_dominated_effects(ops: &mut Vec<(Vec<u32>, Vec<u32>, u32, u32)>) {
    use std::collections::HashMap;
    for op in ops.iter_mut() {
        op.0.sort_unstable();
        op.0.dedup();
    }
    // Key: the preconditions followed by the effect. Value: the cheapest (cost, operator,
    // effect position) with that key; on equal cost the earliest.
    let key = |pre: &[u32], e: u32| -> Vec<u32> {
        let mut k = Vec::with_capacity(pre.len() + 1);
        k.extend_from_slice(pre);
        k.push(e);
        k
    };
    let mut best: HashMap<Vec<u32>, (u32, usize, usize)> = HashMap::new();
    for (i, (pre, eff, cost, _)) in ops.iter().enumerate() {
        for (k, &e) in eff.iter().enumerate() {
            let entry = best.entry(key(pre, e)).or_insert((*cost, i, k));
            if (*cost, i, k) < *entry {
                *entry = (*cost, i, k);
            }
        }
    }
    let mut subset = Vec::new();
    let dominated = |i: usize, k: usize, pre: &[u32], e: u32, cost: u32, subset: &mut Vec<u32>| -> bool {
        if best[&key(pre, e)] != (cost, i, k) {
            return true;
        }
        if pre.len() > MAX_SUBSET_PRECONDITIONS {
            return false;
        }
        // Every strict subset (the full mask is the operator itself).
        (0u32..(1 << pre.len()) - 1).any(|mask| {
            subset.clear();
            subset.extend(pre.iter().enumerate().filter(|(b, _)| mask & (1 << b) != 0).map(|(_, &f)| f));
            subset.push(e);
            best.get(subset.as_slice()).is_some_and(|&(c, _, _)| c <= cost)
        })
    };
    let mut kept = Vec::with_capacity(ops.len());
    for (i, (pre, eff, cost, action)) in std::mem::take(ops).into_iter().enumerate() {
        let eff: Vec<u32> = eff
            .iter()
            .enumerate()
            .filter(|&(k, &e)| !dominated(i, k, &pre, e, cost, &mut subset))
            .map(|(_, &e)| e)
            .collect();
        if !eff.is_empty() {
            kept.push((pre, eff, cost, action));
        }
    }
    *ops = kept;
}

impl RelaxedTask {
    /// The relaxation with every operator (what LM-cut reads: its cuts are over actions).
    pub fn new(task: &GroundTask) -> Self {
        Self::build(task, false)
    }

    /// The relaxation without dominated effects (see `drop_dominated_effects`), for hmax, hadd
    /// and hFF: the same hmax and hadd values from a smaller exploration.
    pub fn simplified(task: &GroundTask) -> Self {
        Self::build(task, true)
    }

    fn build(task: &GroundTask, simplify: bool) -> Self {
        let n_derived = task.n_derived();
        let mut rules_of = vec![Vec::new(); n_derived];
        let mut stratum_of = vec![0usize; n_derived];
        for (s, rules) in task.axiom_strata.iter().enumerate() {
            for (r, rule) in rules.iter().enumerate() {
                rules_of[rule.head as usize - task.n_basic].push((s, r));
                stratum_of[rule.head as usize - task.n_basic] = s;
            }
        }
        let mut b = Builder {
            task,
            neg_id: vec![None; task.n_facts()],
            dual: vec![Dual::Unknown; n_derived],
            neg_base: Vec::new(),
            rules_of,
            stratum_of,
            ops: Vec::new(),
            dual_ops: 0,
        };
        // Every negative condition gets its fact (or is found free) before operators are built,
        // so actions know which `not p` facts their deletes add.
        for f in negated_conditions(task) {
            b.neg(f);
        }
        // Operators, then axioms, then negated axioms (Fast Downward's order; ties between
        // equally cheap supporters follow it).
        let duals = std::mem::take(&mut b.ops);
        let mut ops = action_ops(task, &b.neg_id);
        ops.reserve(duals.len());
        for s in &task.axiom_strata {
            for r in s {
                let mut pre: Vec<u32> = r.pos.clone();
                pre.extend(r.neg.iter().filter_map(|&f| b.neg_id[f as usize]));
                ops.push((pre, vec![r.head], 0, NO_ACTION));
            }
        }
        ops.extend(duals);
        if simplify {
            drop_dominated_effects(&mut ops);
        }
        let mut goal: Vec<u32> = task.goal_pos.clone();
        goal.extend(task.goal_neg.iter().filter_map(|&f| b.neg_id[f as usize]));
        let n = task.n_facts() + b.neg_base.len();
        let mut t = Self::assemble(task.n_facts(), n, b.neg_base, ops, goal);
        t.n_actions = task.actions.len();
        t.multi_op_actions = task.has_conditional_effects();
        t
    }

    fn assemble(
        n_pos: usize,
        n: usize,
        neg_base: Vec<FactId>,
        ops: Vec<(Vec<u32>, Vec<u32>, u32, u32)>,
        goal: Vec<u32>,
    ) -> Self {
        let mut t = RelaxedTask {
            n_pos,
            n,
            neg_base,
            ops: Vec::with_capacity(ops.len()),
            pre: Vec::new(),
            eff: Vec::new(),
            pre_of_start: Vec::new(),
            pre_of: Vec::new(),
            no_pre_ops: Vec::new(),
            goal,
            n_actions: 0,
            multi_op_actions: false,
        };
        let mut counts = vec![0u32; n + 1];
        for (oi, (mut pre, eff, cost, action)) in ops.into_iter().enumerate() {
            pre.sort_unstable();
            pre.dedup();
            if pre.is_empty() {
                t.no_pre_ops.push(oi as u32);
            }
            for &f in &pre {
                counts[f as usize] += 1;
            }
            let p0 = t.pre.len() as u32;
            t.pre.extend(&pre);
            let e0 = t.eff.len() as u32;
            t.eff.extend(&eff);
            t.ops.push(ROp { pre: (p0, t.pre.len() as u32), eff: (e0, t.eff.len() as u32), cost, action });
        }
        let mut start = vec![0u32; n + 1];
        let mut acc = 0;
        for f in 0..n {
            start[f] = acc;
            acc += counts[f];
        }
        start[n] = acc;
        let mut fill = start.clone();
        let mut pre_of = vec![0u32; acc as usize];
        for (oi, op) in t.ops.iter().enumerate() {
            for &f in &t.pre[op.pre.0 as usize..op.pre.1 as usize] {
                pre_of[fill[f as usize] as usize] = oi as u32;
                fill[f as usize] += 1;
            }
        }
        t.pre_of_start = start;
        t.pre_of = pre_of;
        t
    }

    pub fn pre(&self, o: usize) -> &[u32] {
        let (a, b) = self.ops[o].pre;
        &self.pre[a as usize..b as usize]
    }

    pub fn eff(&self, o: usize) -> &[u32] {
        let (a, b) = self.ops[o].eff;
        &self.eff[a as usize..b as usize]
    }

    pub fn ops_with_pre(&self, f: u32) -> &[u32] {
        &self.pre_of[self.pre_of_start[f as usize] as usize..self.pre_of_start[f as usize + 1] as usize]
    }

    /// Calls `visit` for every relaxed fact true in the state `bits`.
    pub fn true_facts(&self, bits: &[u64], mut visit: impl FnMut(u32)) {
        for (wi, &word) in bits.iter().enumerate() {
            let mut w = word;
            while w != 0 {
                let f = wi as u32 * 64 + w.trailing_zeros();
                w &= w - 1;
                if (f as usize) < self.n_pos {
                    visit(f);
                }
            }
        }
        for (i, &base) in self.neg_base.iter().enumerate() {
            if !Layout::get(bits, base) {
                visit((self.n_pos + i) as u32);
            }
        }
    }
}

/// The facts some condition needs false (the goal's, actions' and effects' negative
/// conditions, and negated axiom bodies), ascending.
fn negated_conditions(task: &GroundTask) -> Vec<FactId> {
    let mut needed: Vec<FactId> = task.goal_neg.clone();
    for a in &task.actions {
        needed.extend(&a.pre_neg);
        a.effects.iter().for_each(|e| needed.extend(&e.cond_neg));
    }
    for s in &task.axiom_strata {
        for r in s {
            needed.extend(&r.neg);
        }
    }
    needed.sort_unstable();
    needed.dedup();
    needed
}

/// The actions' operators in action order: the action's own (when it has effects), then one
/// per conditional effect. `neg_id[f]`: the fact standing for `not f`, if any.
fn action_ops(task: &GroundTask, neg_id: &[Option<u32>]) -> Vec<(Vec<u32>, Vec<u32>, u32, u32)> {
    let mut ops = Vec::with_capacity(task.actions.len());
    for (i, a) in task.actions.iter().enumerate() {
        let mut pre: Vec<u32> = a.pre_pos.clone();
        pre.extend(a.pre_neg.iter().filter_map(|&f| neg_id[f as usize]));
        let mut eff: Vec<u32> = a.add.clone();
        eff.extend(a.del.iter().filter_map(|&f| neg_id[f as usize]));
        // One operator per conditional effect, as Fast Downward's unary operators: the
        // action's precondition plus the effect's condition.
        let effect_ops: Vec<_> = a
            .effects
            .iter()
            .map(|e| {
                let mut e_pre = pre.clone();
                e_pre.extend(&e.cond_pos);
                e_pre.extend(e.cond_neg.iter().filter_map(|&f| neg_id[f as usize]));
                let mut e_eff = e.add.clone();
                e_eff.extend(e.del.iter().filter_map(|&f| neg_id[f as usize]));
                (e_pre, e_eff, a.cost, i as u32)
            })
            .filter(|op| !op.1.is_empty())
            .collect();
        // An operator without effects supports nothing (goal relevance leaves many).
        if !eff.is_empty() {
            ops.push((pre, eff, a.cost, i as u32));
        }
        ops.extend(effect_ops);
    }
    ops
}

#[cfg(test)]
mod tests {
    use super::drop_dominated_effects;

    #[test]
    fn an_effect_is_dropped_when_a_no_costlier_operator_needs_less_for_it() {
        let mut ops = vec![
            (vec![1], vec![5, 6], 1, 0),
            // 5 is A's at the same cost from a superset: dropped; 7 is its own.
            (vec![2, 1], vec![5, 7], 1, 1),
            // Cheaper than A: kept, although it needs more.
            (vec![1, 2], vec![5], 0, 2),
            // A again: the later of two equal operators goes.
            (vec![1], vec![6, 5], 1, 3),
            // No preconditions but dearer: nothing needs a subset of nothing, so it keeps 5.
            (vec![], vec![5], 2, 4),
        ];
        drop_dominated_effects(&mut ops);
        assert_eq!(
            ops,
            vec![
                (vec![1], vec![5, 6], 1, 0),
                (vec![1, 2], vec![7], 1, 1),
                (vec![1, 2], vec![5], 0, 2),
                (vec![], vec![5], 2, 4)
            ]
        );
    }
}
