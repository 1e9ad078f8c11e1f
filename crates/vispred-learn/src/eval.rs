//! Evaluation on a task set: run every task, and report the paper's metrics (success rate,
//! planning budget used, nodes, time) per task and in aggregate.

use serde::Serialize;
use vispred_core::{Domain, Environment, Task};

use crate::execute::{Abstractor, ExecConfig, TaskOutcome, run_task};

/// One task's line of `results.json`.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct TaskRecord {
    pub index: usize,
    pub solved: bool,
    pub plans_tried: usize,
    pub failed_plans: usize,
    /// Nodes expanded by the plan stream (the paper's "Node" column counts nodes created:
    /// that is `nodes_generated` here).
    pub nodes: u64,
    pub nodes_generated: u64,
    pub skills_executed: usize,
    /// Closed loop: plans made after the first one, from a perceived state.
    pub replans: usize,
    /// Closed loop: steps after which what the robot perceived did not fit its plan.
    pub mismatches: usize,
    /// Perception questions answered for the task (from the cache or a backend).
    pub questions: u64,
    /// Questions asked again from another view (closed loop, low confidence).
    pub reasks: u64,
    pub time_s: f64,
    pub proved_unreachable: bool,
    pub solvable: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// Why each plan that did not reach the goal failed (`step 3 Stack(robot1:robot,
    /// block4:block): <reason>`, or `ran, goal not reached`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub plan_failures: Vec<String>,
}

/// A task set's metrics. Each field's name says what it averages over: the success rate and
/// the budget are over all tasks, the means over the solved tasks (`_solved`, none when no
/// task was solved: a mean of nothing is not 0) or over all tasks (`_all`, none for no tasks).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct EvalReport {
    pub num_tasks: usize,
    pub solved: usize,
    /// Solved over all tasks.
    pub success_rate: f64,
    /// % of the planning budget used over all tasks (an unsolved task counts the full budget).
    pub budget_used_pct: f64,
    /// Nodes expanded, mean over the solved tasks.
    pub mean_nodes_solved: Option<f64>,
    /// Planning and execution time, mean over the solved tasks.
    pub mean_time_s_solved: Option<f64>,
    /// Nodes expanded, mean over all tasks (a failed task counts what it expanded).
    pub mean_nodes_all: Option<f64>,
    /// Time, mean over all tasks.
    pub mean_time_s_all: Option<f64>,
    /// Skills executed, mean over all tasks.
    pub mean_skills_all: Option<f64>,
    /// Replans, mean over all tasks (0 under the reset protocol).
    pub mean_replans_all: Option<f64>,
    /// Mismatches the closed-loop monitor found, mean over all tasks.
    pub mean_mismatches_all: Option<f64>,
    /// Perception questions over all tasks per solved task: what a success costs in
    /// questions (none when no task was solved).
    pub questions_per_solved: Option<f64>,
    /// Questions re-asked, mean over all tasks.
    pub mean_reasks_all: Option<f64>,
    /// How the tasks were executed (`reset`, `closed-loop`); none for policies (MAPLE).
    pub exec_mode: Option<&'static str>,
    pub tasks: Vec<TaskRecord>,
}

/// Whether an outcome counts as solved: reaching the goal, or — for a task that really has
/// no solution — proving the goal unreachable (Cover Heavy's impossible tasks).
pub fn counts_as_solved(outcome: &TaskOutcome, solvable: bool) -> bool {
    if solvable { outcome.solved } else { outcome.proved_unreachable }
}

/// Runs every task; `solvable[i]` says whether task `i` has a solution at all.
pub fn evaluate(
    env: &dyn Environment,
    tasks: &[Task],
    domain: &Domain,
    abstractor: &dyn Abstractor,
    cfg: &ExecConfig,
    solvable: &[bool],
    mut progress: impl FnMut(usize, &TaskRecord),
) -> EvalReport {
    let mut records = Vec::with_capacity(tasks.len());
    for (i, task) in tasks.iter().enumerate() {
        let out = run_task(env, task, domain, abstractor, cfg);
        let rec = record(i, &out, solvable.get(i).copied().unwrap_or(true));
        progress(i, &rec);
        records.push(rec);
    }
    EvalReport { exec_mode: Some(cfg.mode.name()), ..summarize(records, cfg.max_plans) }
}

/// The results line of one task.
pub fn record(index: usize, out: &TaskOutcome, solvable: bool) -> TaskRecord {
    TaskRecord {
        index,
        solved: counts_as_solved(out, solvable),
        plans_tried: out.plans_tried,
        failed_plans: out.failed_plans(),
        nodes: out.nodes_expanded,
        nodes_generated: out.nodes_generated,
        skills_executed: out.skills_executed,
        replans: out.replans,
        mismatches: out.mismatches,
        questions: out.questions,
        reasks: out.reasks,
        time_s: out.time_s,
        proved_unreachable: out.proved_unreachable,
        solvable,
        error: out.error.clone(),
        plan_failures: out
            .attempts
            .iter()
            .filter(|a| !a.reached_goal)
            .map(|a| match a.failed_at {
                Some(k) => format!(
                    "step {k} {}: {}",
                    a.skills.get(k).map(String::as_str).unwrap_or("?"),
                    a.failure.as_deref().unwrap_or("failed")
                ),
                None => "ran, goal not reached".to_string(),
            })
            .collect(),
    }
}

pub fn summarize(tasks: Vec<TaskRecord>, budget: usize) -> EvalReport {
    let n = tasks.len();
    let solved: Vec<&TaskRecord> = tasks.iter().filter(|t| t.solved).collect();
    let all: Vec<&TaskRecord> = tasks.iter().collect();
    let mean = |over: &[&TaskRecord], f: fn(&TaskRecord) -> f64| {
        (!over.is_empty()).then(|| over.iter().map(|t| f(t)).sum::<f64>() / over.len() as f64)
    };
    // Planning budget: plans tried on solved tasks, the full budget on unsolved ones.
    let used: f64 = tasks.iter().map(|t| if t.solved { t.plans_tried.min(budget) as f64 } else { budget as f64 }).sum();
    EvalReport {
        num_tasks: n,
        solved: solved.len(),
        success_rate: if n == 0 { 0.0 } else { solved.len() as f64 / n as f64 },
        budget_used_pct: if n == 0 || budget == 0 { 0.0 } else { 100.0 * used / (budget * n) as f64 },
        mean_nodes_solved: mean(&solved, |t| t.nodes as f64),
        mean_time_s_solved: mean(&solved, |t| t.time_s),
        mean_nodes_all: mean(&all, |t| t.nodes as f64),
        mean_time_s_all: mean(&all, |t| t.time_s),
        mean_skills_all: mean(&all, |t| t.skills_executed as f64),
        mean_replans_all: mean(&all, |t| t.replans as f64),
        mean_mismatches_all: mean(&all, |t| t.mismatches as f64),
        questions_per_solved: (!solved.is_empty())
            .then(|| tasks.iter().map(|t| t.questions as f64).sum::<f64>() / solved.len() as f64),
        mean_reasks_all: mean(&all, |t| t.reasks as f64),
        exec_mode: None,
        tasks,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn task(index: usize, solved: bool, nodes: u64, time_s: f64) -> TaskRecord {
        TaskRecord {
            index,
            solved,
            plans_tried: 1,
            failed_plans: 0,
            nodes,
            nodes_generated: 2 * nodes,
            skills_executed: 3,
            replans: 0,
            mismatches: 0,
            questions: 0,
            reasks: 0,
            time_s,
            proved_unreachable: false,
            solvable: true,
            error: None,
            plan_failures: Vec::new(),
        }
    }

    #[test]
    fn means_over_solved_tasks_are_none_without_one_and_all_tasks_count_failures() {
        // No task solved (Coffee without invented predicates): nodes were expanded all the
        // same, and the mean over solved tasks is undefined, not 0.
        let r = summarize(vec![task(0, false, 107, 1.0), task(1, false, 138, 3.0)], 10);
        assert_eq!((r.mean_nodes_solved, r.mean_time_s_solved), (None, None));
        assert_eq!((r.mean_nodes_all, r.mean_time_s_all), (Some(122.5), Some(2.0)));
        assert_eq!(r.budget_used_pct, 100.0);
        let r = summarize(vec![task(0, true, 10, 1.0), task(1, false, 30, 3.0)], 10);
        assert_eq!((r.mean_nodes_solved, r.mean_nodes_all), (Some(10.0), Some(20.0)));
        assert_eq!(summarize(Vec::new(), 10).mean_nodes_all, None);
    }
}
