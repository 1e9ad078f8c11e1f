//! Running a model on test tasks, as `eval`, `learn` (its learned model), MAPLE's in-distribution
//! check and `report`'s model pages do: the environment's models, which tasks are solvable
//! at all, the abstraction of a saved model, the evaluation loop and its results lines.

use std::path::Path;
use std::sync::Arc;

use vispred_core::{Domain, Environment, Task};
use vispred_learn::eval::{EvalReport, TaskRecord};
use vispred_learn::model::LearnedModel;
use vispred_learn::{Abstractor, ModelAbstractor, ModelClassifier, ProgramClassifier, evaluate};
use vispred_sim::{SimEnvironment, TruthClassifier};

use super::files::{make_out_dir, write_atomic};
use super::setup;
use crate::cli::PerceptionArgs;
use crate::config::Settings;
use crate::exit::Exit;
use crate::progress::Progress;

/// Which model an approach plans with, read from the environment's model files.
pub fn model(env: &dyn SimEnvironment, which: &str) -> Result<Domain, Exit> {
    let models = env.models();
    let (text, name) = match which {
        "oracle" => (models.oracle, "oracle"),
        _ => (models.initial, "initial"),
    };
    let source = format!("{}/{name}/domain.pddl", env.name());
    vispred_plan::pddl::parse_domain(text, &source).map_err(Exit::error)
}

/// Writes every task as a PDDL problem over `domain`'s predicates: the abstracted initial
/// state and the goal (`DIR/task-NNN.pddl`, and the domain as `DIR/domain.pddl`).
pub fn export_problems(
    env: &dyn Environment,
    tasks: &[Task],
    domain: &Domain,
    abstractor: &dyn Abstractor,
    dir: &Path,
) -> Result<(), Exit> {
    make_out_dir("--export-problems", dir, &["domain.pddl"])?;
    write_atomic(&dir.join("domain.pddl"), &vispred_plan::pddl::write_domain(domain))?;
    for (i, task) in tasks.iter().enumerate() {
        let state = env.observe(&task.init).map_err(Exit::error)?;
        let atoms = abstractor.abstract_state(&state).map_err(|e| Exit::context(format!("task {i}"), e))?;
        let mut problem = vispred_learn::problem::problem_for(env, task, domain, &state, &atoms)
            .map_err(|e| Exit::context(format!("task {i}"), e))?;
        problem.name = format!("task-{i:03}");
        write_atomic(&dir.join(format!("task-{i:03}.pddl")), &vispred_plan::pddl::write_problem(&problem, domain))?;
    }
    println!("problems: {} ({} tasks)", dir.display(), tasks.len());
    Ok(())
}

/// Per task, whether it has a solution at all (decided by the oracle model on the truth).
pub fn solvable_flags(sim: &dyn SimEnvironment, tasks: &[Task]) -> Result<Vec<bool>, Exit> {
    let oracle = model(sim, "oracle")?;
    Ok(tasks.iter().map(|t| solvable_with(sim, &oracle, t)).collect())
}

/// The results table (header and one row). Each column says what it averages over: the
/// means over solved tasks are `—` when none was solved.
pub fn summary_line(env: &str, approach: &str, seed: u64, model: &str, r: &EvalReport, header: bool) -> String {
    let mut out = String::new();
    if header {
        out.push_str(
            "| env | approach | seed | model | solved | success | budget used (all tasks) | mean nodes (solved) | \
             mean nodes (all tasks) | mean time s (solved) | mean time s (all tasks) |\n",
        );
        out.push_str("|---|---|---|---|---|---|---|---|---|---|---|\n");
    }
    let num = |x: Option<f64>, digits: usize| x.map_or("—".to_string(), |v| format!("{v:.digits$}"));
    out.push_str(&format!(
        "| {env} | {approach} | {seed} | {model} | {}/{} | {:.1}% | {:.1}% | {} | {} | {} | {} |",
        r.solved,
        r.num_tasks,
        100.0 * r.success_rate,
        r.budget_used_pct,
        num(r.mean_nodes_solved, 1),
        num(r.mean_nodes_all, 1),
        num(r.mean_time_s_solved, 3),
        num(r.mean_time_s_all, 3)
    ));
    out
}

/// The metrics of `r` as `results.json` holds them, each name saying what it averages over
/// (`averaged_over` says it in words).
pub fn metrics_json(r: &EvalReport) -> serde_json::Value {
    serde_json::json!({
        "num_tasks": r.num_tasks,
        "solved": r.solved,
        "success_rate": r.success_rate,
        "budget_used_pct": r.budget_used_pct,
        "mean_nodes_solved": r.mean_nodes_solved,
        "mean_time_s_solved": r.mean_time_s_solved,
        "mean_nodes_all": r.mean_nodes_all,
        "mean_time_s_all": r.mean_time_s_all,
        "exec_mode": r.exec_mode,
        "mean_skills_all": r.mean_skills_all,
        "mean_replans_all": r.mean_replans_all,
        "mean_mismatches_all": r.mean_mismatches_all,
        "questions_per_solved": r.questions_per_solved,
        "mean_reasks_all": r.mean_reasks_all,
        "averaged_over": AVERAGED_OVER,
    })
}

/// What each metric of `results.json` is over, as its `averaged_over` says.
const AVERAGED_OVER: &str = "success_rate and budget_used_pct: all test tasks (an unsolved task uses its \
    whole budget); *_solved: the solved test tasks (null when none was solved); *_all: all test tasks; \
    questions_per_solved: the perception questions of all test tasks over the solved ones";

/// `results` with the metrics of `r` merged in (see [`metrics_json`]).
pub fn with_metrics(mut results: serde_json::Value, r: &EvalReport) -> serde_json::Value {
    if let (Some(out), serde_json::Value::Object(m)) = (results.as_object_mut(), metrics_json(r)) {
        out.extend(m);
    }
    results
}

/// The oracle's ground truth on the true state behind a learner's view of it.
pub struct Revealed<'a>(pub TruthClassifier<'a>);

impl vispred_core::Classifier for Revealed<'_> {
    type Error = std::convert::Infallible;

    fn classify(&self, state: &vispred_core::State) -> Result<Vec<vispred_core::GroundAtom>, Self::Error> {
        self.0.classify(vispred_sim::reveal(state).unwrap_or(state))
    }
}

/// Whether a task has a solution at all: the oracle model on the true state does not prove
/// its goal unreachable (Cover Heavy's tasks naming a heavy block have none).
pub fn solvable_with(env: &dyn SimEnvironment, oracle: &Domain, task: &Task) -> bool {
    let Ok(classifier) = TruthClassifier::new(env.name(), env.ground_truth(), &oracle.predicates, &oracle.types) else {
        return true;
    };
    let abs = ModelAbstractor { domain: oracle, classifier: Revealed(classifier) };
    let (Ok(init), Ok(goal)) =
        (abs.abstract_state(&task.init), vispred_learn::problem::goal_in_model(env, task, oracle))
    else {
        return true;
    };
    let problem = vispred_learn::problem::problem_over("check", oracle, &task.init.objects, &init, &goal);
    let distinct = vispred_plan::GroundConfig { distinct_objects: true, goal_relevance: false, sort_by_name: false };
    vispred_plan::ground_with(oracle, &problem, &distinct).map(|t| !t.goal_unreachable).unwrap_or(true)
}

pub fn print_task(i: usize, r: &TaskRecord) {
    println!("{}", task_line(i, r));
}

/// One task's results line.
pub fn task_line(i: usize, r: &TaskRecord) -> String {
    let status = match (r.solved, r.proved_unreachable, r.solvable) {
        (true, true, false) => "proved impossible",
        (true, _, _) => "solved",
        (false, _, _) if r.error.is_some() => "error",
        _ => "failed",
    };
    let mut line = format!(
        "task {i:>3}  {status:<17} plans {:>3}  nodes {:>7}  skills {:>4}  {:>8.3} s",
        r.plans_tried, r.nodes, r.skills_executed, r.time_s
    );
    if r.replans > 0 || r.mismatches > 0 {
        line.push_str(&format!("  replans {}  mismatches {}", r.replans, r.mismatches));
    }
    if let Some(e) = &r.error {
        line.push_str(&format!("  ({e})"));
    }
    line
}

/// How `model` sees states: its given predicates by the environment's ground truth, its
/// learned primitives by their programs (sandboxed), its derived predicates by their rules.
pub fn model_abstractor<'a>(
    env: &'a dyn Environment,
    model: &'a LearnedModel,
    backend: Arc<dyn vispred_perception::Backend>,
    perception: &PerceptionArgs,
    reask: vispred_learn::abstraction::Reask,
) -> Result<ModelAbstractor<'a, ModelClassifier<'a>>, Exit> {
    let given: Vec<String> = model.predicates.iter().filter(|p| p.kind == "given").map(|p| p.name.clone()).collect();
    let programs = if model.programs.is_empty() {
        None
    } else {
        let loaded = setup::load_programs(env, &model.programs)?;
        let cache = setup::open_cache()?;
        // Programs of a saved model may come from anywhere: they run sandboxed.
        let (perceiver, table) =
            setup::perceiver(env, loaded, backend, cache, perception.max_per_request as usize, false)?;
        Some(
            ProgramClassifier::new(perceiver, &table, &model.domain.predicates).map_err(Exit::error)?.with_reask(reask),
        )
    };
    let classifier = ModelClassifier::new(env, &model.domain.predicates, &given, programs).map_err(Exit::error)?;
    Ok(ModelAbstractor { domain: &model.domain, classifier })
}

/// Evaluates a learned model on `tasks`: given predicates by ground truth, learned primitives
/// by their perception programs, derived ones by their rules. Optionally exports the tasks as
/// PDDL problems over the model first.
#[allow(clippy::too_many_arguments)]
pub fn evaluate_model(
    env: &dyn Environment,
    model: &LearnedModel,
    backend: Arc<dyn vispred_perception::Backend>,
    perception: &PerceptionArgs,
    run: &Settings,
    tasks: &[vispred_core::Task],
    solvable: &[bool],
    seed: u64,
    export: Option<&Path>,
    progress: &mut Progress,
) -> Result<vispred_learn::EvalReport, Exit> {
    let abstractor = model_abstractor(env, model, backend, perception, run.exec.reask)?;
    vispred_learn::execute::check_skills(env, &model.domain).map_err(Exit::error)?;
    if let Some(dir) = export {
        export_problems(env, tasks, &model.domain, &abstractor, dir)?;
    }
    let cfg = run.exec_config(true, seed);
    progress.phase("evaluation", tasks.len());
    let report = evaluate(env, tasks, &model.domain, &abstractor, &cfg, solvable, |i, r| {
        progress.println(&task_line(i, r));
        super::run_log::log_only(&task_line(i, r));
        progress.tick();
    });
    progress.clear();
    Ok(report)
}
