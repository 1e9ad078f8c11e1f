//! `vispred eval`: an approach on an environment's test tasks, with a results table and
//! `results.json` in the run directory.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use serde_json::{Value, json};
use vispred_core::{Domain, Environment, Split, Task};
use vispred_learn::eval::EvalReport;
use vispred_learn::model::LearnedModel;
use vispred_learn::{Abstractor, GivenClassifier, ModelAbstractor, ProgramClassifier, evaluate};
use vispred_perception::vlm::VlmClient;
use vispred_sim::{SimEnvironment, TruthClassifier};

use super::evaluate::{Revealed, evaluate_model, export_problems, print_task, summary_line};
use super::files::write_atomic;
use super::setup;
use super::world::{Opened, World};
use crate::cli::EvalArgs;
use crate::config::{Loaded, Settings};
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
        if let Some(cmd) = &args.env_cmd {
            return Err(Exit::input(format!(
                "a MAPLE policy is evaluated on built-in worlds only, not on `{cmd}` yet"
            )));
        }
        let out_dir =
            args.out.clone().unwrap_or_else(|| PathBuf::from(format!("runs/eval-{}-maple-s{}", args.env, args.seed)));
        super::run_dir::make_eval_dir(&out_dir, args, "maple")?;
        return super::maple::eval_saved(args, dir, &out_dir);
    }
    let t0 = Instant::now();
    // Every approach acts through the learner's view: visible features, images, skills.
    let opened = Opened::new(args.config.as_deref(), &args.set, &args.env, args.env_cmd.as_deref())?;
    let mut args = args.clone();
    (args.env, args.env_cmd) = (opened.env.clone(), opened.env_cmd.clone());
    let loaded = opened.loaded.clone();
    let args = &EvalArgs { num_tasks: args.num_tasks.or(loaded.settings.experiment.num_tasks), ..args };
    // What cannot work is refused before a run directory is made.
    let saved = args.model.as_deref().map(|dir| load_saved_model(dir, &args.env)).transpose()?;
    let needs_vlm = approach_name(args) == "vila" || args.perception.perception == "vlm";
    if needs_vlm && args.perception.vlm.is_none() {
        return Err(Exit::input("this needs --vlm PROVIDER:MODEL (for example openai:gpt-4o)"));
    }
    let run = loaded.settings.clone();
    let oracle = match approach_name(args).as_str() {
        "oracle" => Some(opened.world.oracle()?),
        _ => None,
    };
    let out_dir = open_run_dir(args, &loaded)?;
    let world = opened.in_run_dir(&out_dir)?;
    let env = world.env();
    let n = args.num_tasks.unwrap_or_else(|| env.default_num_tasks(Split::Test));
    let tasks = env.tasks(Split::Test, n, args.seed).map_err(Exit::error)?;
    let solvable = world.solvable_flags(&tasks)?;
    let eval = Eval { args, run: &run, world: &world, env, tasks: &tasks, solvable: &solvable, out_dir: &out_dir };
    let outcome = match approach_name(args).as_str() {
        "model" => eval.saved_model(saved.expect("a model given with --model was loaded above")),
        "vila" => eval.vila(),
        approach => eval.given_model(approach, oracle),
    };
    // A fault of an external environment is the run's error, whatever the run made of it.
    world.check()?;
    let outcome = outcome?;
    super::setup::check_replay()?;
    print_summary(args, &outcome.report, &outcome.model_note);
    let paper_protocol = run.plan.protocol == crate::config::settings::Protocol::Paper;
    let wall_s = t0.elapsed().as_secs_f64();
    let results = results_json(args, paper_protocol, &outcome.report, outcome.client.as_deref(), &out_dir, wall_s);
    let path = out_dir.join("results.json");
    write_atomic(&path, &serde_json::to_string_pretty(&results).expect("JSON values serialise"))?;
    println!("results: {}", path.display());
    Ok(0)
}

/// Makes the run directory and writes the resolved settings into it (`config.toml`).
fn open_run_dir(args: &EvalArgs, loaded: &Loaded) -> Result<PathBuf, Exit> {
    let out_dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("runs/eval-{}-{}-s{}", args.env, approach_name(args), args.seed)));
    super::run_dir::make_eval_dir(&out_dir, args, &approach_name(args))?;
    let facts = [
        ("command", "eval".to_string()),
        ("env", args.env.clone()),
        ("approach", approach_name(args)),
        ("seed", args.seed.to_string()),
        ("perception", args.perception.perception.clone()),
    ];
    write_atomic(&out_dir.join("config.toml"), &crate::config::resolved_toml(loaded, &facts))?;
    Ok(out_dir)
}

/// What every approach is evaluated with: the run's settings, environment, test tasks and
/// run directory.
struct Eval<'a> {
    args: &'a EvalArgs,
    run: &'a Settings,
    world: &'a World,
    env: &'a dyn Environment,
    tasks: &'a [Task],
    solvable: &'a [bool],
    out_dir: &'a Path,
}

/// An approach's results, what its model was (for the summary line) and the VLM client it
/// used, if any (for its accounting in `results.json`).
struct Outcome {
    report: EvalReport,
    model_note: String,
    client: Option<Arc<VlmClient>>,
}

/// An abstractor and the VLM client its perception asks, if any.
type Classifying<'d> = (Box<dyn Abstractor + 'd>, Option<Arc<VlmClient>>);

impl<'a> Eval<'a> {
    /// `--model DIR`: a saved model, with its perception programs.
    fn saved_model(&self, model: LearnedModel) -> Result<Outcome, Exit> {
        let args = self.args;
        let dir = args.model.clone().expect("`model` is the approach only with --model");
        let cache = setup::open_cache()?;
        let (backend, client) =
            setup::backend(&args.perception, self.run, (self.env.name(), &|| self.world.judge()), args.seed, &cache)?;
        write_model(self.out_dir, &model.domain, &model.programs)?;
        let report = evaluate_model(
            self.env,
            &model,
            backend,
            &args.perception,
            self.run,
            self.tasks,
            self.solvable,
            args.seed,
            args.export_problems.as_deref(),
            &mut crate::progress::Progress::new(),
        )?;
        Ok(Outcome { report, model_note: format!("model {}", dir.display()), client })
    }

    /// `--approach vila`: open-loop plans from the VLM.
    fn vila(&self) -> Result<Outcome, Exit> {
        let cache = setup::open_cache()?;
        let client = setup::vlm_client(&self.args.perception, self.run, &cache)?;
        let report = vispred_learn::vila::evaluate_vila(self.env, self.tasks, self.solvable, &client, print_task);
        Ok(Outcome { report, model_note: "open-loop VLM plans".to_string(), client: Some(client) })
    }

    /// The environment's oracle model (`oracle`) or its initial one (every other approach).
    fn given_model(&self, approach: &str, oracle: Option<Domain>) -> Result<Outcome, Exit> {
        let args = self.args;
        let domain = match oracle {
            Some(d) => d,
            None => self.world.initial_model()?,
        };
        vispred_learn::execute::check_skills(self.env, &domain).map_err(Exit::error)?;
        write_model(self.out_dir, &domain, &[])?;
        let truth_only = approach == "no-invent" || args.perception.perception == "truth";
        if approach == "no-invent" && args.perception.perception != "sim" {
            eprintln!(
                "note: no-invent's initial predicates are classified by the environment's ground truth; --perception is not used"
            );
        }
        let (abstractor, client) = self.abstractor(approach, truth_only, &domain)?;
        // Perception programs look at the image; ground truth needs no render.
        let cfg = self.run.exec_config(!truth_only, args.seed);
        if let Some(dir) = &args.export_problems {
            export_problems(self.env, self.tasks, &domain, abstractor.as_ref(), dir)?;
        }
        let report = evaluate(self.env, self.tasks, &domain, abstractor.as_ref(), &cfg, self.solvable, print_task);
        let note = if truth_only { "ground-truth classifiers" } else { "perception programs" };
        let model_note = format!("{} model ({note})", if approach == "oracle" { "oracle" } else { "initial" });
        Ok(Outcome { report, model_note, client })
    }

    /// How `domain`'s predicates are classified: by the environment's ground truth
    /// (`no-invent`, `--perception truth`), else by the oracle's perception programs.
    fn abstractor<'d>(&self, approach: &str, truth_only: bool, domain: &'d Domain) -> Result<Classifying<'d>, Exit>
    where
        'a: 'd,
    {
        let args = self.args;
        if approach == "no-invent" {
            let classifier = GivenClassifier { env: self.env, preds: domain.predicates.clone() };
            return Ok((Box::new(ModelAbstractor { domain, classifier }), None));
        }
        if truth_only {
            let sim = self.world.sim("--perception truth")?;
            let classifier = TruthClassifier::new(sim.name(), sim.ground_truth(), &domain.predicates, &domain.types)
                .map_err(Exit::error)?;
            return Ok((Box::new(ModelAbstractor { domain, classifier: Revealed(classifier) }), None));
        }
        let sources = oracle_programs(self.world.sim("the oracle's perception programs")?.as_ref())?;
        let cache = setup::open_cache()?;
        let (backend, client) =
            setup::backend(&args.perception, self.run, (self.env.name(), &|| self.world.judge()), args.seed, &cache)?;
        let programs = setup::load_programs(self.env, &sources)?;
        // The oracle's programs are hand-written and trusted: they run in process.
        let max = args.perception.max_per_request as usize;
        let (perceiver, table) = setup::perceiver(self.env, programs, backend, cache, max, true)?;
        write_model(self.out_dir, domain, &sources)?;
        let classifier = ProgramClassifier::new(perceiver, &table, &domain.predicates)
            .map_err(Exit::error)?
            .with_reask(self.run.exec.reask);
        Ok((Box::new(ModelAbstractor { domain, classifier }), client))
    }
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
        "wall_s": wall_s,
        "perception": args.perception.perception,
        "protocol": if paper_protocol { "paper" } else { "ours" },
        "settings": args.set,
        "model": out.join("model").display().to_string(),
        "tasks": serde_json::to_value(&r.tasks).expect("task records serialise"),
    });
    v = super::evaluate::with_metrics(v, r);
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
fn load_saved_model(dir: &Path, env: &str) -> Result<LearnedModel, Exit> {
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
