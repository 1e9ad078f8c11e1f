//! `vispred eval`: an approach on an environment's test tasks, with a results table and
//! `results.json` in the run directory.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use serde_json::{Value, json};
use vispred_core::{Domain, Environment, Split};
use vispred_learn::eval::EvalReport;
use vispred_learn::{Abstractor, GivenClassifier, ModelAbstractor, ProgramClassifier, evaluate};
use vispred_perception::vlm::VlmClient;
use vispred_sim::{LearnerView, SimEnvironment, TruthClassifier};

use super::evaluate::{Revealed, evaluate_model, export_problems, model, print_task, solvable_flags, summary_line};
use super::files::{RUN_DIR_FILES, make_out_dir, write_atomic};
use super::setup;
use crate::cli::EvalArgs;
use crate::exit::Exit;

/// `--approach`, or `model` for a saved model.
fn approach_name(args: &EvalArgs) -> String {
    args.approach.clone().unwrap_or_else(|| "model".to_string())
}

pub fn run(args: &EvalArgs) -> Result<u8, Exit> {
    if args.approach.as_deref() == Some("maple") {
        return Err(Exit::input(
            "maple learns its policy: run `vispred learn --approach maple --env ENV`, then `vispred eval --model RUN/model`"
                .to_string(),
        ));
    }
    if let Some(dir) = args.model.as_deref().filter(|d| super::maple::is_maple_model(d)) {
        let out_dir =
            args.out.clone().unwrap_or_else(|| PathBuf::from(format!("runs/eval-{}-maple-s{}", args.env, args.seed)));
        make_out_dir("--out", &out_dir, &RUN_DIR_FILES)?;
        return super::maple::eval_saved(args, dir, &out_dir);
    }
    let t0 = Instant::now();
    let loaded = crate::config::load(args.config.as_deref(), &args.set, Some(&args.env))?;
    let args = &EvalArgs { num_tasks: args.num_tasks.or(loaded.settings.experiment.num_tasks), ..args.clone() };
    // What cannot work is refused before a run directory is made.
    let mut saved = args.model.as_deref().map(|dir| load_saved_model(dir, &args.env)).transpose()?;
    let needs_vlm = approach_name(args) == "vila" || args.perception.perception == "vlm";
    if needs_vlm && args.perception.vlm.is_none() {
        return Err(Exit::input("this needs --vlm PROVIDER:MODEL (for example openai:gpt-4o)"));
    }
    let (env_config, run) = (loaded.env.clone(), loaded.settings.clone());
    let sim = setup::make_env(&args.env, &env_config).map_err(|e| loaded.locate(e))?;
    // Every approach acts through the learner's view: visible features, images, skills.
    let view = LearnerView::new(sim.clone());
    let env: &dyn Environment = &view;
    let n = args.num_tasks.unwrap_or_else(|| env.default_num_tasks(Split::Test));
    let tasks = env.tasks(Split::Test, n, args.seed).map_err(Exit::error)?;
    let oracle = model(sim.as_ref(), "oracle")?;
    let solvable_flags = solvable_flags(sim.as_ref(), &tasks)?;
    let out_dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("runs/eval-{}-{}-s{}", args.env, approach_name(args), args.seed)));
    make_out_dir("--out", &out_dir, &RUN_DIR_FILES)?;
    let facts = [
        ("command", "eval".to_string()),
        ("env", args.env.clone()),
        ("approach", approach_name(args)),
        ("seed", args.seed.to_string()),
        ("perception", args.perception.perception.clone()),
    ];
    write_atomic(&out_dir.join("config.toml"), &crate::config::resolved_toml(&loaded, &facts))?;

    let mut client: Option<Arc<VlmClient>> = None;
    let (report, model_note) = match approach_name(args).as_str() {
        "model" => {
            let dir = args.model.clone().expect("`model` is the approach only with --model");
            let model = saved.take().expect("a model given with --model was loaded above");
            let cache = setup::open_cache()?;
            let (backend, c) = setup::backend(&args.perception, &run, &sim, args.seed, &cache)?;
            client = c;
            write_model(&out_dir, &model.domain, &model.programs)?;
            let report = evaluate_model(
                env,
                &model,
                backend,
                &args.perception,
                &run,
                &tasks,
                &solvable_flags,
                args.seed,
                args.export_problems.as_deref(),
                &mut crate::progress::Progress::new(),
            )?;
            (report, format!("model {}", dir.display()))
        }
        "vila" => {
            let cache = setup::open_cache()?;
            let c = setup::vlm_client(&args.perception, &run, &cache)?;
            client = Some(c.clone());
            let report = vispred_learn::vila::evaluate_vila(env, &tasks, &solvable_flags, &c, print_task);
            (report, "open-loop VLM plans".to_string())
        }
        approach => {
            let domain = if approach == "oracle" { oracle.clone() } else { model(sim.as_ref(), "initial")? };
            vispred_learn::execute::check_skills(env, &domain).map_err(Exit::error)?;
            write_model(&out_dir, &domain, &[])?;
            let truth_only = approach == "no-invent" || args.perception.perception == "truth";
            if approach == "no-invent" && args.perception.perception != "sim" {
                eprintln!(
                    "note: no-invent's initial predicates are classified by the environment's ground truth; --perception is not used"
                );
            }
            let abstractor: Box<dyn Abstractor + '_> = if approach == "no-invent" {
                let classifier = GivenClassifier { env, preds: domain.predicates.clone() };
                Box::new(ModelAbstractor { domain: &domain, classifier })
            } else if truth_only {
                let classifier =
                    TruthClassifier::new(sim.name(), sim.ground_truth(), &domain.predicates, &domain.types)
                        .map_err(Exit::error)?;
                Box::new(ModelAbstractor { domain: &domain, classifier: Revealed(classifier) })
            } else {
                let sources = oracle_programs(sim.as_ref())?;
                let cache = setup::open_cache()?;
                let (backend, c) = setup::backend(&args.perception, &run, &sim, args.seed, &cache)?;
                client = c;
                let programs = setup::load_programs(env, &sources)?;
                // The oracle's programs are hand-written and trusted: they run in process.
                let max = args.perception.max_per_request as usize;
                let (perceiver, table) = setup::perceiver(env, programs, backend, cache, max, true)?;
                write_model(&out_dir, &domain, &sources)?;
                let classifier = ProgramClassifier::new(perceiver, &table, &domain.predicates).map_err(Exit::error)?;
                Box::new(ModelAbstractor { domain: &domain, classifier })
            };
            // Perception programs look at the image; ground truth needs no render.
            let cfg = run.exec_config(!truth_only, args.seed);
            if let Some(dir) = &args.export_problems {
                export_problems(env, &tasks, &domain, abstractor.as_ref(), dir)?;
            }
            let report = evaluate(env, &tasks, &domain, abstractor.as_ref(), &cfg, &solvable_flags, print_task);
            let note = if truth_only { "ground-truth classifiers" } else { "perception programs" };
            (report, format!("{} model ({note})", if approach == "oracle" { "oracle" } else { "initial" }))
        }
    };
    print_summary(args, &report, &model_note);
    let paper_protocol = run.plan.protocol == crate::config::settings::Protocol::Paper;
    let results = results_json(args, paper_protocol, &report, client.as_deref(), &out_dir, t0.elapsed().as_secs_f64());
    let path = out_dir.join("results.json");
    write_atomic(&path, &serde_json::to_string_pretty(&results).expect("JSON values serialise"))?;
    println!("results: {}", path.display());
    Ok(0)
}

fn print_summary(args: &EvalArgs, r: &EvalReport, model: &str) {
    println!();
    println!("{}", summary_line(&args.env, &approach_name(args), args.seed, model, r, true));
}

fn results_json(
    args: &EvalArgs,
    paper_protocol: bool,
    r: &EvalReport,
    client: Option<&VlmClient>,
    out: &Path,
    wall_s: f64,
) -> Value {
    let mut v = json!({
        "env": args.env,
        "approach": approach_name(args),
        "seed": args.seed,
        "split": "test",
        "num_tasks": r.num_tasks,
        "solved": r.solved,
        "success_rate": r.success_rate,
        "budget_used_pct": r.budget_used_pct,
        "mean_nodes": r.mean_nodes,
        "mean_time_s": r.mean_time_s,
        "wall_s": wall_s,
        "perception": args.perception.perception,
        "protocol": if paper_protocol { "paper" } else { "ours" },
        "settings": args.set,
        "model": out.join("model").display().to_string(),
        "tasks": serde_json::to_value(&r.tasks).expect("task records serialise"),
    });
    if matches!(args.perception.perception.as_str(), "sim" | "replay")
        && !matches!(approach_name(args).as_str(), "no-invent" | "vila")
        && let Ok(sim) = setup::sim_config(&args.perception, args.seed)
    {
        let p = &sim.profile;
        v["perception_profile"] = json!({ "name": p.name, "source": p.source, "hash": p.hash });
    }
    if let Some(c) = client {
        let a = c.accounting();
        v["vlm"] = json!({
            "model": c.spec().to_string(),
            "requests": a.http_requests,
            "answered": a.answered,
            "cache_hits": a.cache_hits,
            "retries": a.retries,
            "failures": a.failures,
            "input_tokens": a.input_tokens,
            "output_tokens": a.output_tokens,
            "latency_s": a.latency.as_secs_f64(),
        });
    }
    v
}

/// A saved model, read and checked (see `load_model`), refused if it was learned on another
/// environment than the one it is evaluated on.
fn load_saved_model(dir: &Path, env: &str) -> Result<vispred_learn::model::LearnedModel, Exit> {
    let model = vispred_learn::model::load_model(dir).map_err(Exit::error)?;
    match &model.env {
        Some(learned) if !learned.eq_ignore_ascii_case(env) => Err(Exit::input(format!(
            "{}: the model was learned on `{learned}`, not `{env}` (run with --env {learned})",
            dir.join("model.json").display()
        ))),
        _ => Ok(model),
    }
}

/// The model a run used: `model/domain.pddl` and its perception programs. A program's file
/// name must be a plain file name, so nothing is written outside `model/predicates/`.
fn write_model(out: &Path, domain: &Domain, programs: &[(String, String)]) -> Result<(), Exit> {
    let dir = out.join("model");
    let pdir = dir.join("predicates");
    let mut paths = Vec::with_capacity(programs.len());
    for (name, _) in programs {
        let path = vispred_core::input::check_relative(&pdir, name)?;
        if name.contains('/') {
            return Err(Exit::input(format!(
                "program `{}` is not a plain file name",
                vispred_core::text::for_message(name, 80)
            )));
        }
        paths.push(path);
    }
    std::fs::create_dir_all(&pdir).map_err(|e| Exit::input(format!("cannot create {}: {e}", dir.display())))?;
    write_atomic(&dir.join("domain.pddl"), &vispred_plan::pddl::write_domain(domain))?;
    for (path, (_, text)) in paths.iter().zip(programs) {
        write_atomic(path, text)?;
    }
    Ok(())
}

/// The oracle model's perception programs, as (file name, source).
fn oracle_programs(env: &dyn SimEnvironment) -> Result<Vec<(String, String)>, Exit> {
    Ok(env.models().oracle_predicates.iter().map(|(n, s)| (n.to_string(), s.to_string())).collect())
}
