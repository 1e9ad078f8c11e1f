//! Axiom evaluation: computes the derived facts of a state stratum by stratum. Within a
//! stratum, rules fire by counting their unsatisfied same-stratum conditions (a queue-driven
//! least fixed point); conditions on basic facts and lower strata are checked up front.

use crate::state::Layout;
use crate::task::{CountCond, CountSide, FactId, GroundTask};

struct Rule {
    head: FactId,
    ext_pos: Vec<FactId>,
    ext_neg: Vec<FactId>,
    counts: Vec<CountCond>,
    n_same: u32,
}

struct Stratum {
    rules: Vec<Rule>,
    /// CSR: for a derived fact `f`, the rules of this stratum with `f` as a same-stratum
    /// condition are `watch[watch_start[f - n_basic]..watch_start[f - n_basic + 1]]`.
    watch_start: Vec<u32>,
    watch: Vec<u32>,
}

pub struct AxiomEvaluator {
    strata: Vec<Stratum>,
    n_basic: usize,
    max_rules: usize,
}

/// Reusable buffers for [`AxiomEvaluator::evaluate`].
#[derive(Default)]
pub struct AxiomScratch {
    counters: Vec<u32>,
    queue: Vec<FactId>,
}

impl AxiomEvaluator {
    pub fn new(task: &GroundTask) -> Self {
        let n_basic = task.n_basic;
        let n_derived = task.n_derived();
        let mut stratum_of = vec![usize::MAX; n_derived];
        for (si, rules) in task.axiom_strata.iter().enumerate() {
            for r in rules {
                stratum_of[r.head as usize - n_basic] = si;
            }
        }
        let mut strata = Vec::new();
        let mut max_rules = 0;
        for (si, rules) in task.axiom_strata.iter().enumerate() {
            let same = |f: FactId| f as usize >= n_basic && stratum_of[f as usize - n_basic] == si;
            let mut counts = vec![0u32; n_derived + 1];
            let mut compiled = Vec::with_capacity(rules.len());
            for r in rules {
                let (same_pos, ext_pos): (Vec<FactId>, Vec<FactId>) = r.pos.iter().partition(|&&f| same(f));
                for &f in &same_pos {
                    counts[f as usize - n_basic] += 1;
                }
                compiled.push((
                    Rule {
                        head: r.head,
                        ext_pos,
                        ext_neg: r.neg.clone(),
                        counts: r.counts.clone(),
                        n_same: same_pos.len() as u32,
                    },
                    same_pos,
                ));
            }
            let mut watch_start = vec![0u32; n_derived + 1];
            let mut acc = 0;
            for (i, c) in counts.iter().enumerate().take(n_derived) {
                watch_start[i] = acc;
                acc += c;
            }
            watch_start[n_derived] = acc;
            let mut fill = watch_start.clone();
            let mut watch = vec![0u32; acc as usize];
            for (ri, (_, same_pos)) in compiled.iter().enumerate() {
                for &f in same_pos {
                    let k = &mut fill[f as usize - n_basic];
                    watch[*k as usize] = ri as u32;
                    *k += 1;
                }
            }
            max_rules = max_rules.max(compiled.len());
            strata.push(Stratum { rules: compiled.into_iter().map(|(r, _)| r).collect(), watch_start, watch });
        }
        AxiomEvaluator { strata, n_basic, max_rules }
    }

    pub fn is_empty(&self) -> bool {
        self.strata.is_empty()
    }

    /// Recomputes all derived facts of `bits` from its basic facts.
    pub fn evaluate(&self, layout: &Layout, bits: &mut [u64], scratch: &mut AxiomScratch) {
        if self.strata.is_empty() {
            return;
        }
        layout.clear_derived(bits);
        scratch.counters.resize(self.max_rules, 0);
        for s in &self.strata {
            scratch.queue.clear();
            for (ri, r) in s.rules.iter().enumerate() {
                let enabled = r.ext_pos.iter().all(|&f| Layout::get(bits, f))
                    && !r.ext_neg.iter().any(|&f| Layout::get(bits, f))
                    && r.counts.iter().all(|c| count_holds(c, bits));
                // Disabled rules never reach zero.
                scratch.counters[ri] = if enabled { r.n_same } else { u32::MAX };
                if enabled && r.n_same == 0 && !Layout::get(bits, r.head) {
                    Layout::set(bits, r.head);
                    scratch.queue.push(r.head);
                }
            }
            while let Some(f) = scratch.queue.pop() {
                let i = f as usize - self.n_basic;
                for &ri in &s.watch[s.watch_start[i] as usize..s.watch_start[i + 1] as usize] {
                    let c = &mut scratch.counters[ri as usize];
                    if *c == u32::MAX {
                        continue;
                    }
                    *c -= 1;
                    if *c == 0 {
                        let head = s.rules[ri as usize].head;
                        if !Layout::get(bits, head) {
                            Layout::set(bits, head);
                            scratch.queue.push(head);
                        }
                    }
                }
            }
        }
    }
}

fn count_value(side: &CountSide, bits: &[u64]) -> i64 {
    match side {
        CountSide::Int(i) => *i,
        CountSide::Facts(fs) => fs.iter().filter(|&&f| Layout::get(bits, f)).count() as i64,
    }
}

pub(crate) fn count_holds(c: &CountCond, bits: &[u64]) -> bool {
    c.op.apply(count_value(&c.lhs, bits), count_value(&c.rhs, bits)) != c.negated
}
