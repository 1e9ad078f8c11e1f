//! Heuristics: blind, goal-count, hmax, hadd, hFF (with preferred operators) and LM-cut.
//! hmax, hadd and hFF see derived predicates through relaxed axioms; LM-cut refuses tasks
//! with axioms, as Fast Downward's does.

pub(crate) mod exploration;
pub(crate) mod lmcut;
pub(crate) mod relaxed;

use std::fmt;
use std::str::FromStr;

use crate::error::{PlanError, UnknownName};
use crate::search::Space;
use crate::state::Layout;
use exploration::{Combine, Exploration, INF};
pub use relaxed::RelaxedTask;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum HeuristicKind {
    Blind,
    GoalCount,
    Max,
    Add,
    Ff,
    LmCut,
}

impl HeuristicKind {
    pub const NAMES: &'static str = "ff, add, max, lmcut, goal-count, blind";

    pub fn name(self) -> &'static str {
        match self {
            HeuristicKind::Blind => "blind",
            HeuristicKind::GoalCount => "goal-count",
            HeuristicKind::Max => "max",
            HeuristicKind::Add => "add",
            HeuristicKind::Ff => "ff",
            HeuristicKind::LmCut => "lmcut",
        }
    }

    /// Whether it never overestimates (needed for optimal A* and cost-ordered plan streams).
    pub fn is_admissible(self) -> bool {
        matches!(self, HeuristicKind::Blind | HeuristicKind::Max | HeuristicKind::LmCut)
    }
}

impl fmt::Display for HeuristicKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for HeuristicKind {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        Ok(match s.to_ascii_lowercase().as_str() {
            "blind" => HeuristicKind::Blind,
            "goal-count" | "goalcount" | "goal_count" => HeuristicKind::GoalCount,
            "max" | "hmax" => HeuristicKind::Max,
            "add" | "hadd" => HeuristicKind::Add,
            "ff" | "hff" => HeuristicKind::Ff,
            "lmcut" | "lm-cut" => HeuristicKind::LmCut,
            _ => return Err(UnknownName { kind: "heuristic", name: s.to_string(), expected: Self::NAMES }),
        })
    }
}

/// A state evaluator. `None` means the state is a dead end (the goal is unreachable from it);
/// every heuristic says so everywhere when grounding proved the goal unreachable.
pub trait Heuristic {
    /// Evaluates `bits`; heuristics that compute preferred operators put them in `preferred`
    /// (ascending; not necessarily applicable), others leave it empty.
    fn evaluate(&mut self, space: &Space, bits: &[u64], preferred: &mut Vec<u32>) -> Option<u32>;
}

/// Builds a heuristic for `space`.
pub fn make(kind: HeuristicKind, space: &Space) -> Result<Box<dyn Heuristic>, PlanError> {
    Ok(match kind {
        HeuristicKind::Blind => {
            Box::new(Blind { min_cost: space.task.actions.iter().map(|a| a.cost).min().unwrap_or(0) })
        }
        HeuristicKind::GoalCount => Box::new(GoalCount),
        HeuristicKind::Max | HeuristicKind::Add | HeuristicKind::Ff => {
            let rt = RelaxedTask::simplified(&space.task);
            let exploration = Exploration::new(&rt);
            Box::new(Relaxation { rt, exploration, kind })
        }
        HeuristicKind::LmCut => {
            // Axioms are free operators of the relaxation (sound, so LM-cut stays admissible;
            // Fast Downward refuses them instead).
            if space.task.has_conditional_effects() {
                // An action with several effect operators could be counted in several cuts.
                return Err(PlanError::Unsupported(
                    "the lmcut heuristic does not support conditional effects (as in Fast Downward); use max for optimal plans, or ff, add, goal-count or blind".into(),
                ));
            }
            let rt = RelaxedTask::new(&space.task);
            let lmcut = lmcut::LmCut::new(&rt);
            Box::new(LmCutHeuristic { rt, lmcut })
        }
    })
}

/// 0 in goal states, else the cheapest action cost (1).
/// 0 in goal states, otherwise the cheapest action's cost (Fast Downward's blind
/// heuristic): admissible with zero-cost actions too.
struct Blind {
    min_cost: u32,
}

impl Heuristic for Blind {
    fn evaluate(&mut self, space: &Space, bits: &[u64], preferred: &mut Vec<u32>) -> Option<u32> {
        preferred.clear();
        if space.task.goal_unreachable {
            return None;
        }
        Some(if space.is_goal(bits) { 0 } else { self.min_cost })
    }
}

/// The number of unsatisfied goal literals (the paper's planner uses this one).
struct GoalCount;

impl Heuristic for GoalCount {
    fn evaluate(&mut self, space: &Space, bits: &[u64], preferred: &mut Vec<u32>) -> Option<u32> {
        preferred.clear();
        if space.task.goal_unreachable {
            return None;
        }
        let t = &space.task;
        let pos = t.goal_pos.iter().filter(|&&f| !Layout::get(bits, f)).count();
        let neg = t.goal_neg.iter().filter(|&&f| Layout::get(bits, f)).count();
        Some((pos + neg) as u32)
    }
}

struct Relaxation {
    rt: RelaxedTask,
    exploration: Exploration,
    kind: HeuristicKind,
}

impl Heuristic for Relaxation {
    fn evaluate(&mut self, space: &Space, bits: &[u64], preferred: &mut Vec<u32>) -> Option<u32> {
        preferred.clear();
        if space.task.goal_unreachable {
            return None;
        }
        let combine = if self.kind == HeuristicKind::Max { Combine::Max } else { Combine::Add };
        let h = self.exploration.run(&self.rt, bits, combine);
        if h == INF {
            return None;
        }
        if self.kind == HeuristicKind::Ff {
            return Some(self.exploration.relaxed_plan(&self.rt, preferred));
        }
        Some(h)
    }
}

struct LmCutHeuristic {
    rt: RelaxedTask,
    lmcut: lmcut::LmCut,
}

impl Heuristic for LmCutHeuristic {
    fn evaluate(&mut self, space: &Space, bits: &[u64], preferred: &mut Vec<u32>) -> Option<u32> {
        preferred.clear();
        if space.task.goal_unreachable {
            return None;
        }
        self.lmcut.evaluate(&self.rt, bits)
    }
}

#[cfg(test)]
mod tests;
