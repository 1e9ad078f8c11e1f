//! `learn --approach maple` and `eval --model DIR` for a MAPLE run: train the Q-learning
//! baseline on the training tasks, save it as `model/maple.json`, and run its greedy policy
//! on test tasks drawn at the *training* object counts (docs/design.md §8: its goal encoding cannot
//! express goals over more objects, so the paper evaluates it in distribution only).

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use serde_json::{Value, json};
use vispred_core::{Environment, Split, Task};
use vispred_learn::maple::{self, Cycle, MapleConfig, MapleModel, MapleObserver};
use vispred_sim::{EnvConfig, LearnerView, SimEnvironment};

use super::evaluate::solvable_flags;
use super::files::{read_text, write_atomic};
use super::setup;
use crate::cli::{EvalArgs, LearnArgs};
use crate::config::Loaded;
use crate::exit::Exit;
use crate::progress::Progress;

/// What `model/maple.json` holds: the trained agent and what it was trained with.
const MODEL_FILE: &str = "maple.json";

/// Why MAPLE's test tasks are of the training distribution.
pub const IN_DISTRIBUTION_ONLY: &str = "MAPLE's goal one-hot cannot express goals over more objects than training had, so \
     (as in the paper) its test tasks are drawn at the training object counts; the out-of-distribution test tasks \
     were not attempted";

/// The environment with its test counts set to its training counts (unless `--set` chose
/// test counts).
fn in_distribution(name: &str, env_config: &EnvConfig, set: &[String]) -> Result<Arc<dyn SimEnvironment>, Exit> {
    let sim = setup::make_env(name, env_config)?;
    let mut config = env_config.clone();
    for s in sim.describe().settings {
        if let Some(rest) = s.key.strip_prefix("env.train_objects") {
            let test_key = format!("env.test_objects{rest}");
            let chosen = set.iter().any(|a| a.trim_start().starts_with(&format!("{test_key}=")));
            if !chosen {
                config.set(&test_key, &s.value).map_err(|e| Exit::context(&test_key, e))?;
            }
        }
    }
    setup::make_env(name, &config)
}

struct Printer {
    progress: Progress,
}

impl MapleObserver for Printer {
    fn cycle(&mut self, c: &Cycle) {
        self.progress.println(&format!(
            "cycle {:>2}: {} episodes, {} reached the goal, {} skills run, buffer {}, fit loss {:.4} after {} steps, {:.1} s",
            c.cycle, c.episodes, c.reached, c.interactions, c.buffer, c.loss, c.fit_steps, c.wall_s
        ));
    }
}

/// `learn --approach maple`.
pub fn learn(args: &LearnArgs, loaded: &Loaded, out_dir: &Path, t0: Instant) -> Result<u8, Exit> {
    let (env_config, run) = (&loaded.env, &loaded.settings);
    let sim = setup::make_env(&args.env, env_config).map_err(|e| loaded.locate(e))?;
    let view = LearnerView::new(sim.clone());
    let n_train = run.train_tasks.unwrap_or(1000);
    let train = view.tasks(Split::Train, n_train, args.seed).map_err(Exit::error)?;
    let cfg = run.maple_config(args.seed);
    println!(
        "learning on {} ({} training tasks, approach maple, seed {}: {} cycles of {} episodes)",
        args.env,
        train.len(),
        args.seed,
        cfg.cycles,
        cfg.episodes_per_cycle
    );
    let mut printer = Printer { progress: Progress::new() };
    let trained = maple::train(&view, &train, &cfg, &mut printer).map_err(Exit::error)?;
    let learn_wall = t0.elapsed().as_secs_f64();
    let model_dir = out_dir.join("model");
    std::fs::create_dir_all(&model_dir)
        .map_err(|e| Exit::input(format!("cannot create {}: {e}", model_dir.display())))?;
    let saved = json!({
        "env": args.env,
        "approach": "maple",
        "seed": args.seed,
        "horizon": cfg.horizon,
        "model": trained.model,
    });
    write_atomic(&model_dir.join(MODEL_FILE), &serde_json::to_string(&saved).expect("the model serialises"))?;
    let learning = json!({
        "cycles": trained.cycles.len(),
        "interactions": trained.interactions,
        "wall_s": learn_wall,
        "vlm_requests": 0,
        "curve": trained.cycles,
    });
    let test_env = in_distribution(&args.env, env_config, &args.set)?;
    let n_test = args.num_tasks.unwrap_or_else(|| view.default_num_tasks(Split::Test));
    let tasks = LearnerView::new(test_env.clone()).tasks(Split::Test, n_test, args.seed).map_err(Exit::error)?;
    let results = evaluate(test_env, &trained.model, &tasks, cfg.horizon)?;
    finish(&args.env, args.seed, &model_dir, out_dir, results, learning, &args.set, t0)
}

/// Runs the greedy policy on `tasks` and summarises it.
fn evaluate(
    sim: Arc<dyn SimEnvironment>,
    model: &MapleModel,
    tasks: &[Task],
    horizon: usize,
) -> Result<vispred_learn::EvalReport, Exit> {
    let solvable = solvable_flags(sim.as_ref(), tasks)?;
    let view = LearnerView::new(sim);
    let mut records = maple::evaluate(&view, model, tasks, horizon);
    for (r, s) in records.iter_mut().zip(solvable) {
        r.solvable = s;
    }
    Ok(vispred_learn::eval::summarize(records, 1))
}

/// `eval --model DIR` where DIR holds `maple.json`; results go to `out_dir`.
pub fn eval_saved(args: &EvalArgs, model_dir: &Path, out_dir: &Path) -> Result<u8, Exit> {
    let (env_name, seed, set) = (args.env.as_str(), args.seed, &args.set);
    let t0 = Instant::now();
    let path = model_dir.join(MODEL_FILE);
    let text = read_text(&path, vispred_core::input::Cap::JSON)?;
    let saved: Value =
        serde_json::from_str(&text).map_err(|e| Exit::input(format!("{}: not a MAPLE model: {e}", path.display())))?;
    if saved["env"].as_str() != Some(env_name) {
        return Err(Exit::input(format!(
            "{}: the model was trained on {}, not {env_name}",
            path.display(),
            saved["env"].as_str().unwrap_or("an unknown environment")
        )));
    }
    let model: MapleModel = serde_json::from_value(saved["model"].clone())
        .map_err(|e| Exit::input(format!("{}: field `model`: {e}", path.display())))?;
    let horizon = saved["horizon"].as_u64().map_or(MapleConfig::default().horizon, |h| h as usize);
    let loaded = crate::config::load(args.config.as_deref(), set, Some(env_name))?;
    let test_env = in_distribution(env_name, &loaded.env, set)?;
    let view = LearnerView::new(test_env.clone());
    let n =
        args.num_tasks.or(loaded.settings.experiment.num_tasks).unwrap_or_else(|| view.default_num_tasks(Split::Test));
    let tasks = view.tasks(Split::Test, n, seed).map_err(Exit::error)?;
    let report = evaluate(test_env, &model, &tasks, horizon)?;
    finish(env_name, seed, model_dir, out_dir, report, json!(null), set, t0)
}

/// Prints the results table and writes `out_dir/results.json`.
#[allow(clippy::too_many_arguments)]
fn finish(
    env: &str,
    seed: u64,
    model_dir: &Path,
    out_dir: &Path,
    report: vispred_learn::EvalReport,
    learning: Value,
    set: &[String],
    t0: Instant,
) -> Result<u8, Exit> {
    println!();
    let mean_skills =
        report.tasks.iter().map(|t| t.skills_executed as f64).sum::<f64>() / report.num_tasks.max(1) as f64;
    println!(
        "| env | approach | seed | policy | solved | success | mean skills run (all tasks) | mean time s (all tasks) |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    println!(
        "| {env} | maple | {seed} | greedy Q | {}/{} | {:.1}% | {mean_skills:.1} | {:.3} |",
        report.solved,
        report.num_tasks,
        100.0 * report.success_rate,
        report.mean_time_s_all.unwrap_or(0.0)
    );
    println!("note: {IN_DISTRIBUTION_ONLY}.");
    let results = json!({
        "env": env,
        "approach": "maple",
        "seed": seed,
        "split": "test",
        "test_distribution": "train",
        "not_attempted": IN_DISTRIBUTION_ONLY,
        "num_tasks": report.num_tasks,
        "solved": report.solved,
        "success_rate": report.success_rate,
        "budget_used_pct": Value::Null,
        "mean_nodes_solved": Value::Null,
        "mean_time_s_solved": report.mean_time_s_solved,
        "mean_time_s_all": report.mean_time_s_all,
        "settings": set,
        "model": model_dir.display().to_string(),
        "learning": learning,
        "wall_s": t0.elapsed().as_secs_f64(),
        "tasks": serde_json::to_value(&report.tasks).expect("task records serialise"),
    });
    let path = out_dir.join("results.json");
    write_atomic(&path, &serde_json::to_string_pretty(&results).expect("JSON values serialise"))?;
    println!("results: {}", path.display());
    Ok(0)
}

/// Whether `dir` holds a MAPLE model.
pub fn is_maple_model(dir: &Path) -> bool {
    dir.join(MODEL_FILE).is_file()
}
