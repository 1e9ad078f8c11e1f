//! The state space of a ground task: initial state, goal test, applicable actions (through a
//! trigger index: each action is filed under one of its positive preconditions, so only
//! actions whose trigger is true are checked), successor states with axioms evaluated.

use crate::axioms::{AxiomEvaluator, AxiomScratch};
use crate::state::Layout;
use crate::task::{FactId, GroundTask};

pub struct Space {
    pub task: GroundTask,
    pub layout: Layout,
    axioms: AxiomEvaluator,
    by_trigger: Vec<Vec<u32>>,
    always: Vec<u32>,
}

impl Space {
    pub fn new(task: GroundTask) -> Self {
        let layout = Layout::new(task.n_basic, task.n_facts());
        let axioms = AxiomEvaluator::new(&task);
        // Trigger: the precondition fact shared by the fewest actions, so lists stay short.
        let mut freq = vec![0u32; task.n_facts()];
        for a in &task.actions {
            for &f in &a.pre_pos {
                freq[f as usize] += 1;
            }
        }
        let mut by_trigger = vec![Vec::new(); task.n_facts()];
        let mut always = Vec::new();
        for (i, a) in task.actions.iter().enumerate() {
            match a.pre_pos.iter().min_by_key(|&&f| (freq[f as usize], f)) {
                Some(&f) => by_trigger[f as usize].push(i as u32),
                None => always.push(i as u32),
            }
        }
        Space { task, layout, axioms, by_trigger, always }
    }

    pub fn has_axioms(&self) -> bool {
        !self.axioms.is_empty()
    }

    /// The initial state, derived facts included.
    pub fn initial_state(&self, scratch: &mut AxiomScratch) -> Vec<u64> {
        let mut bits = vec![0u64; self.layout.words];
        for &f in &self.task.init {
            Layout::set(&mut bits, f);
        }
        self.axioms.evaluate(&self.layout, &mut bits, scratch);
        bits
    }

    /// A state from a set of basic facts (derived facts are computed).
    pub fn state_from_facts(&self, basic: &[FactId], scratch: &mut AxiomScratch) -> Vec<u64> {
        let mut bits = vec![0u64; self.layout.words];
        for &f in basic {
            debug_assert!((f as usize) < self.task.n_basic);
            Layout::set(&mut bits, f);
        }
        self.axioms.evaluate(&self.layout, &mut bits, scratch);
        bits
    }

    pub fn is_goal(&self, bits: &[u64]) -> bool {
        !self.task.goal_unreachable
            && self.task.goal_pos.iter().all(|&f| Layout::get(bits, f))
            && !self.task.goal_neg.iter().any(|&f| Layout::get(bits, f))
    }

    pub fn is_applicable(&self, bits: &[u64], action: u32) -> bool {
        let a = &self.task.actions[action as usize];
        a.pre_pos.iter().all(|&f| Layout::get(bits, f)) && !a.pre_neg.iter().any(|&f| Layout::get(bits, f))
    }

    /// The applicable actions of `bits`, ascending.
    pub fn applicable(&self, bits: &[u64], out: &mut Vec<u32>) {
        out.clear();
        for &a in &self.always {
            if self.is_applicable(bits, a) {
                out.push(a);
            }
        }
        for (wi, &word) in bits.iter().enumerate() {
            let mut w = word;
            while w != 0 {
                let f = (wi as u32) * 64 + w.trailing_zeros();
                w &= w - 1;
                for &a in &self.by_trigger[f as usize] {
                    if self.is_applicable(bits, a) {
                        out.push(a);
                    }
                }
            }
        }
        out.sort_unstable();
    }

    /// Writes the successor of `bits` under `action` into `out`.
    pub fn apply(&self, bits: &[u64], action: u32, out: &mut Vec<u64>, scratch: &mut AxiomScratch) {
        out.clear();
        out.extend_from_slice(bits);
        let a = &self.task.actions[action as usize];
        for &f in &a.del {
            Layout::clear(out, f);
        }
        // Conditions are read in `bits`, the state before the action; every delete comes
        // before every add, so an add wins over a delete of the same fact.
        for e in a.effects.iter().filter(|e| e.fires(bits)) {
            e.del.iter().for_each(|&f| Layout::clear(out, f));
        }
        for &f in &a.add {
            Layout::set(out, f);
        }
        for e in a.effects.iter().filter(|e| e.fires(bits)) {
            e.add.iter().for_each(|&f| Layout::set(out, f));
        }
        self.axioms.evaluate(&self.layout, out, scratch);
    }
}
