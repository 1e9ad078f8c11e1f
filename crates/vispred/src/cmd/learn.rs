//! `vispred learn`: online predicate invention on an environment's training tasks, then
//! evaluation of the learned model on its test tasks. The run directory gets the model
//! (`model/domain.pddl`, `model/predicates/*.star`, `model/model.json`), the learning curve
//! (`learning_curve.json`, `.csv`), the learning trace (`trace.jsonl`), a checkpoint for
//! `--resume`, and `results.json`.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use serde_json::{Value, json};
use vispred_core::{Environment, Split, Task};
use vispred_learn::invent::{Checkpoint, InventConfig, Invention, Iteration, Learned, Observer};
use vispred_learn::model::{LearnedModel, build_model, write_atomic};
use vispred_learn::operators::FinalLearner;
use vispred_learn::trace::TraceEvent;
use vispred_learn::truth::Perception;
use vispred_perception::vlm::VlmClient;
use vispred_perception::{Backend, Perceiver};

use super::evaluate::{evaluate_model, summary_line};
use super::learn_out::{write_curve, write_transcript};
use super::run_dir::{Reuse, RunFacts, Used, make_run_dir};
use super::setup;
use super::trace::TraceWriter;
use super::world::{Opened, World};
use crate::cli::LearnArgs;
use crate::config::{Loaded, Settings};
use crate::exit::Exit;
use crate::progress::Progress;

/// The learner's settings for `approach`: the run's, with what the approach changes.
fn invent_config(approach: &str, settings: &Settings) -> InventConfig {
    let mut cfg = settings.invent.clone();
    match approach {
        "sym-pred" => {
            cfg.grammar.vocabulary = false;
            cfg.grammar.derived_rules = false;
        }
        "ablate-op" => cfg.final_learner = FinalLearner::Intersection,
        "no-invent" => cfg.learn = false,
        _ => {}
    }
    cfg
}

/// Prints iterations as they finish, under a header, with a bar for the phase under way.
struct Printer {
    progress: Progress,
    /// The cumulative wall time of the iteration printed last (`None` before the header).
    last_wall: Option<f64>,
}

/// The iteration table's header and what its columns mean (80 columns wide).
const ITERATION_HEADER: &str = "iter  solve %  failed  cands  eligible  sel  HLAs  interactions  iter s  total s";
const ITERATION_LEGEND: &str = "solve %: training tasks solved; failed: failed plans; cands: candidate predicates;\n\
     sel: predicates selected; interactions: skills run so far; iter s: the iteration's seconds, total s: all so far";

impl Printer {
    fn new() -> Printer {
        Printer { progress: Progress::new(), last_wall: None }
    }

    fn iteration(&mut self, it: &Iteration) {
        let this = (it.wall_s - self.last_wall.unwrap_or(0.0)).max(0.0);
        let row = iteration_row(it, this);
        let lines = match self.last_wall {
            None => vec![ITERATION_LEGEND, ITERATION_HEADER, row.as_str()],
            Some(_) => vec![row.as_str()],
        };
        for line in lines {
            self.progress.println(line);
            super::run_log::log_only(line);
        }
        self.last_wall = Some(it.wall_s);
    }
}

/// An iteration's row under [`ITERATION_HEADER`]; `this_s` the iteration's own seconds.
fn iteration_row(it: &Iteration, this_s: f64) -> String {
    format!(
        "{:>4}  {:>7.1}  {:>6}  {:>5}  {:>8}  {:>3}  {:>4}  {:>12}  {:>6.1}  {:>7.1}",
        it.iteration,
        100.0 * it.solve_rate,
        it.failed_plans,
        it.candidates,
        it.eligible,
        it.selected.len(),
        it.hlas,
        it.interactions,
        this_s,
        it.wall_s
    )
}

pub fn run(args: &LearnArgs) -> Result<u8, Exit> {
    let t0 = Instant::now();
    let (args, loaded, world, out_dir) = open_world(args)?;
    let args = &args;
    if args.approach == "maple" {
        world.sim("learn --approach maple")?;
        return super::maple::learn(args, &loaded, &out_dir, t0);
    }
    let outcome = learn_in(args, &loaded, &world, &out_dir, t0);
    // A fault of an external environment is the run's error, whatever it made of it.
    world.check()?;
    outcome
}

/// The world of `--env` or `--env-cmd`, the run's settings over its defaults, and the run
/// directory (made, its `config.toml` written). An external world is asked its name first,
/// from a process of its own, since the run directory is named after it and is where the
/// world's process then runs.
fn open_world(args: &LearnArgs) -> Result<(LearnArgs, Loaded, World, PathBuf), Exit> {
    let opened = Opened::new(args.config.as_deref(), &args.set, &args.env, args.env_cmd.as_deref())?;
    let mut args = args.clone();
    (args.env, args.env_cmd) = (opened.env.clone(), opened.env_cmd.clone());
    let args = with_config(&args, &opened.loaded)?;
    let out_dir = open_run_dir(&args, &opened.loaded, opened.world.env())?;
    let loaded = opened.loaded.clone();
    let world = opened.in_run_dir(&out_dir)?;
    Ok((args, loaded, world, out_dir))
}

fn learn_in(args: &LearnArgs, loaded: &Loaded, world: &World, out_dir: &Path, t0: Instant) -> Result<u8, Exit> {
    let (env, run, out_dir) = (world.env(), &loaded.settings, &out_dir.to_path_buf());
    let n_train = run.train_tasks.unwrap_or_else(|| env.default_num_tasks(Split::Train));
    let train = env.tasks(Split::Train, n_train, args.seed).map_err(Exit::error)?;
    let cfg = learner_config(args, run)?;
    let judge = || world.judge();
    let (backend, _) = setup::backend(&args.perception, run, (env.name(), &judge), args.seed, &setup::open_cache()?)?;
    let resume = resume_from(args, out_dir)?;
    println!(
        "learning on {} ({} training tasks, approach {}, seed {}, perception {})",
        args.env,
        train.len(),
        args.approach,
        args.seed,
        backend.describe()
    );
    if args.approach == "oracle" {
        return run_oracle(args, world, out_dir, backend, run, t0);
    }
    let vlm = vlm_proposer(args, run, env, &backend)?;
    // The learner counts an answer as unknown below the same confidence at which the closed
    // loop asks it again (docs/design.md §5.2).
    let perception = Perception {
        backend: backend.clone(),
        cache: None,
        max_per_request: args.perception.max_per_request as usize,
        unsure_below: run.exec.reask.below,
    };
    let mut inv = Invention::new(env, train, cfg, perception, vlm.as_ref().map(|(_, r)| r)).map_err(Exit::error)?;
    if let Some((client, _)) = &vlm {
        inv = inv.with_vlm(client.as_ref());
    }
    let mut printer = Printer::new();
    let (learned, selection_s) = learn(&mut inv, resume, out_dir, &mut printer)?;
    setup::check_replay()?;
    world.check()?;
    let learn_wall = t0.elapsed().as_secs_f64();
    let model_dir = save_model(args, &inv, &learned, out_dir, learn_wall)?;
    let (tasks, solvable) = test_tasks(args, world)?;
    // Evaluate the model as written: read back from its folder.
    let saved = vispred_learn::model::load_model(&model_dir).map_err(Exit::error)?;
    let report = evaluate_model(
        env,
        &saved,
        backend,
        &args.perception,
        run,
        &tasks,
        &solvable,
        args.seed,
        None,
        &mut printer.progress,
    )?;
    let wall = Wall { learning_s: learn_wall, selection_s };
    let learning = learning_json(&inv, &learned, vlm.as_ref().map(|(c, _)| c.as_ref()), n_train, wall);
    let mut ending = super::learn_out::model_summary(&saved);
    if let Some(why) = learned.stop_reason {
        ending.push_str(&format!("stopped ({}): {}\n", why.tag(), why.describe()));
    }
    finish(args, &report, &model_dir, learning, t0, &ending)
}

/// `args` with what the config's `experiment.*` keys give where the flags give nothing: so
/// a run's `config.toml` alone (with --env, --approach and --seed) runs it again. A flag
/// with a default (`--proposer grammar`, `--perception sim`) left at it yields to the config.
fn with_config(args: &LearnArgs, loaded: &Loaded) -> Result<LearnArgs, Exit> {
    let (x, given) = (&loaded.settings.experiment, |k: &str| loaded.settings.given(k));
    let mut a = args.clone();
    a.num_tasks = a.num_tasks.or(x.num_tasks);
    if given("experiment.proposer") && a.proposer == "grammar" {
        a.proposer = x.proposer.clone();
    }
    let p = &mut a.perception;
    if given("experiment.perception") && p.perception == "sim" {
        p.perception = x.perception.clone();
    }
    if given("experiment.perception_profile") && p.perception_profile.is_none() && p.error_rate.is_none() {
        p.perception_profile = Some(x.perception_profile.clone());
    }
    if let (None, Some(v)) = (&p.vlm, &x.vlm) {
        p.vlm = Some(v.parse().map_err(|e| Exit::input(format!("experiment.vlm = {v}: {e}")))?);
    }
    Ok(a)
}

/// Makes the run directory and writes the resolved settings into it (`config.toml`).
fn open_run_dir(args: &LearnArgs, loaded: &Loaded, sim: &dyn Environment) -> Result<PathBuf, Exit> {
    let out_dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("runs/learn-{}-{}-s{}", args.env, args.approach, args.seed)));
    let this = RunFacts {
        command: "learn".into(),
        env: args.env.clone(),
        approach: args.approach.clone(),
        seed: args.seed.to_string(),
    };
    make_run_dir(&out_dir, Reuse::from_flags(args.resume, args.force), &this)?;
    let facts = [
        ("command", "learn".to_string()),
        ("env", args.env.clone()),
        ("approach", args.approach.clone()),
        ("seed", args.seed.to_string()),
        ("proposer", args.proposer.clone()),
        ("perception", args.perception.perception.clone()),
    ];
    let used = Used { num_tasks: args.num_tasks, proposer: Some(&args.proposer), perception: &args.perception };
    super::run_dir::write_config(&out_dir, loaded, &facts, sim, &used)?;
    Ok(out_dir)
}

/// The learner's settings for the approach and `--proposer`; a VLM proposer needs `--vlm`.
fn learner_config(args: &LearnArgs, run: &Settings) -> Result<InventConfig, Exit> {
    let mut cfg = invent_config(&args.approach, run);
    if args.proposer == "grammar" {
        return Ok(cfg);
    }
    if args.perception.vlm.is_none() {
        return Err(Exit::input(format!(
            "--proposer {} needs --vlm PROVIDER:MODEL (for example openai:gpt-4o)",
            args.proposer
        )));
    }
    cfg.vlm = Some(run.vlm_config(args.seed));
    if args.proposer == "grammar+vlm" {
        cfg.vlm_then_grammar = true;
        cfg.grammar.vocabulary = false;
        cfg.grammar.features = false;
    }
    Ok(cfg)
}

/// With `--resume`, the checkpoint in the run directory, if there is one.
fn resume_from(args: &LearnArgs, out_dir: &Path) -> Result<Option<Checkpoint>, Exit> {
    let resume = if args.resume { read_checkpoint(&out_dir.join("checkpoint.json"))? } else { None };
    if let Some(c) = &resume
        && c.done
    {
        println!("note: the run in {} had finished; learning it again from its record", out_dir.display());
    }
    Ok(resume)
}

/// With a VLM proposer, its client (the one of `--vlm`) and the sandbox its programs run in.
fn vlm_proposer(
    args: &LearnArgs,
    run: &Settings,
    env: &dyn Environment,
    backend: &Arc<dyn Backend>,
) -> Result<Option<(Arc<VlmClient>, Perceiver)>, Exit> {
    if args.proposer == "grammar" {
        return Ok(None);
    }
    let cache = setup::open_cache()?;
    let client = setup::vlm_client(&args.perception, run, &cache)?;
    let max = args.perception.max_per_request as usize;
    let (runner, _) = setup::perceiver(env, Vec::new(), backend.clone(), cache, max, false)?;
    Ok(Some((client, runner)))
}

/// The learning loop, printing, checkpointing and tracing every iteration; the model and
/// the seconds spent in selection (this process's, not a resumed run's earlier ones). What
/// the model was asked is kept whether or not the run finished.
fn learn(
    inv: &mut Invention,
    resume: Option<Checkpoint>,
    out_dir: &Path,
    printer: &mut Printer,
) -> Result<(Learned, f64), Exit> {
    let checkpoint_path = out_dir.join("checkpoint.json");
    let resumed_through = resume.as_ref().and_then(|c| c.curve.last()).map(|it| it.iteration);
    let trace = TraceWriter::open(out_dir, resumed_through)?;
    let mut obs = CheckpointingObserver {
        inner: printer,
        path: &checkpoint_path,
        out_dir,
        trace,
        error: None,
        clock: PhaseClock::default(),
    };
    let result = inv.run(resume, &mut obs);
    let selection_s = obs.clock.stop();
    if let Some(p) = inv.vlm_proposer() {
        write_transcript(out_dir, p)?;
    }
    if let Some(e) = obs.error {
        return Err(e);
    }
    let learned = result.map_err(Exit::error)?;
    write_checkpoint(&checkpoint_path, inv.checkpoint())?;
    Ok((learned, selection_s))
}

/// Wall times of learning: the whole loop and its selections.
struct Wall {
    learning_s: f64,
    selection_s: f64,
}

/// Time spent in the loop's selection phase, from the observer's phase changes.
#[derive(Default)]
struct PhaseClock {
    current: Option<(bool, std::time::Instant)>,
    selection: std::time::Duration,
}

impl PhaseClock {
    /// A phase named `name` began: the one before it ended.
    fn enter(&mut self, name: &str) {
        self.stop();
        self.current = Some((name == "selection", std::time::Instant::now()));
    }

    /// Ends the current phase; the seconds spent in selection so far.
    fn stop(&mut self) -> f64 {
        if let Some((true, t0)) = self.current.take() {
            self.selection += t0.elapsed();
        }
        self.selection.as_secs_f64()
    }
}

/// Writes the learned model (`model/`) and the learning curve; returns the model's folder.
fn save_model(
    args: &LearnArgs,
    inv: &Invention,
    learned: &Learned,
    out_dir: &Path,
    learn_wall: f64,
) -> Result<PathBuf, Exit> {
    let model =
        build_model(inv.pool(), &learned.set, &learned.hlas, &format!("{}-learned", args.env)).map_err(Exit::error)?;
    let model_dir = out_dir.join("model");
    let provenance = json!({ "env": args.env, "approach": args.approach, "seed": args.seed });
    model.write(&model_dir, provenance).map_err(Exit::error)?;
    write_curve(out_dir, inv.curve())?;
    println!(
        "learned: {} predicates ({} selected), {} HLAs after {} iterations and {} skill executions ({:.1} s)",
        model.predicates.len(),
        learned.set.len(),
        model.domain.hlas.len(),
        learned.iterations,
        learned.interactions,
        learn_wall
    );
    Ok(model_dir)
}

/// The test tasks and which of them are solvable.
fn test_tasks(args: &LearnArgs, world: &World) -> Result<(Vec<Task>, Vec<bool>), Exit> {
    let env = world.env();
    let n_test = args.num_tasks.unwrap_or_else(|| env.default_num_tasks(Split::Test));
    let tasks = env.tasks(Split::Test, n_test, args.seed).map_err(Exit::error)?;
    let solvable = world.solvable_flags(&tasks)?;
    Ok((tasks, solvable))
}

/// `results.json`'s `learning`: what learning cost and why the loop stopped (`stop_reason`,
/// the trace's name of it). Notes a VLM budget that ran out.
fn learning_json(inv: &Invention, learned: &Learned, client: Option<&VlmClient>, n_train: usize, wall: Wall) -> Value {
    let spent = client.map(|c| c.accounting());
    let budget_spent = inv.vlm_proposer().and_then(|p| p.spent.clone());
    if let Some(why) = &budget_spent {
        println!("note: proposing stopped: {why}; the model learned so far was saved");
    }
    json!({
        "iterations": learned.iterations,
        "interactions": learned.interactions,
        "wall_s": wall.learning_s,
        "selection_s": wall.selection_s,
        "vlm_requests": spent.as_ref().map_or(0, |a| a.http_requests),
        "vlm_cache_hits": spent.as_ref().map_or(0, |a| a.cache_hits),
        "vlm_input_tokens": spent.as_ref().map_or(0, |a| a.input_tokens),
        "vlm_output_tokens": spent.as_ref().map_or(0, |a| a.output_tokens),
        "vlm_budget_spent": budget_spent,
        "train_tasks": n_train,
        "solve_rate": learned.solve_rate,
        "failed_plans": learned.failed_plans,
        "candidates": inv.pool().len(),
        "perception_requests": inv.truths().requests(),
        "stop_reason": learned.stop_reason.map(|r| r.tag()),
    })
}

/// `learn --approach oracle`: nothing is learned; the hand-written model (its perception
/// programs answered by the same perception) is written and evaluated like a learned one.
fn run_oracle(
    args: &LearnArgs,
    world: &World,
    out_dir: &Path,
    backend: Arc<dyn Backend>,
    run: &Settings,
    t0: Instant,
) -> Result<u8, Exit> {
    let (sim, env) = (world.sim("learn --approach oracle")?, world.env());
    let models = sim.models();
    let domain = vispred_plan::pddl::parse_domain(models.oracle, &format!("{}/oracle/domain.pddl", sim.name()))
        .map_err(Exit::error)?;
    let programs: Vec<(String, String)> =
        models.oracle_predicates.iter().map(|(n, s)| (n.to_string(), s.to_string())).collect();
    let predicates = domain
        .predicates
        .iter()
        .map(|(_, p)| {
            let file = format!("{}.star", p.name);
            let has = programs.iter().any(|(f, _)| *f == file);
            vispred_learn::model::PredicateInfo {
                name: p.name.clone(),
                params: p.params.iter().map(|&t| domain.types.name(t).to_string()).collect(),
                kind: if p.kind == vispred_core::PredicateKind::Derived {
                    "derived".into()
                } else {
                    "primitive".into()
                },
                origin: "oracle".into(),
                strategy: None,
                iteration: 0,
                prompt: None,
                reply: None,
                cost: p.arity() as f64 + 1.0,
                program: has.then_some(file),
                rule: None,
                selected: true,
            }
        })
        .collect();
    let model = LearnedModel { domain, programs, predicates, env: Some(args.env.clone()) };
    let model_dir = out_dir.join("model");
    model.write(&model_dir, json!({ "env": args.env, "approach": "oracle" })).map_err(Exit::error)?;
    let (tasks, solvable) = test_tasks(args, world)?;
    let report = evaluate_model(
        env,
        &model,
        backend,
        &args.perception,
        run,
        &tasks,
        &solvable,
        args.seed,
        None,
        &mut Progress::new(),
    )?;
    // No loop ran, so there is no reason it stopped.
    let learning = json!({ "iterations": 0, "interactions": 0, "wall_s": 0.0, "vlm_requests": 0, "stop_reason": null });
    finish(args, &report, &model_dir, learning, t0, "nothing learned: the oracle is the hand-written model\n")
}

/// Prints the results table and `ending` (what was learned and why learning stopped), and
/// writes `results.json`.
fn finish(
    args: &LearnArgs,
    report: &vispred_learn::EvalReport,
    model_dir: &Path,
    learning: Value,
    t0: Instant,
    ending: &str,
) -> Result<u8, Exit> {
    setup::check_replay()?;
    let model = match args.approach.as_str() {
        "oracle" => "oracle model (perception programs)",
        "no-invent" => "initial model (nothing invented)",
        _ => "learned model",
    };
    println!();
    println!("{}", summary_line(&args.env, &args.approach, args.seed, model, report, true));
    println!("\n{ending}");
    let results = crate::cmd::evaluate::with_metrics(
        json!({
            "env": args.env,
            "approach": args.approach,
            "seed": args.seed,
            "split": "test",
            "perception": args.perception.perception,
            "perception_profile": profile_json(&args.perception, args.seed),
            "settings": args.set,
            "model": model_dir.display().to_string(),
            "learning": learning,
            "wall_s": t0.elapsed().as_secs_f64(),
            "tasks": serde_json::to_value(&report.tasks).expect("task records serialise"),
        }),
        report,
    );
    let path = model_dir.parent().unwrap_or(Path::new(".")).join("results.json");
    write_atomic(&path, &serde_json::to_string_pretty(&results).expect("JSON values serialise"))?;
    println!("results: {}", path.display());
    Ok(0)
}

fn profile_json(p: &crate::cli::PerceptionArgs, seed: u64) -> Value {
    match setup::sim_config(p, seed) {
        Ok(c) if p.perception == "sim" => {
            json!({ "name": c.profile.name, "source": c.profile.source, "hash": c.profile.hash })
        }
        _ => Value::Null,
    }
}

/// Prints every finished iteration and saves the checkpoint after it; writes the trace.
struct CheckpointingObserver<'a> {
    inner: &'a mut Printer,
    path: &'a Path,
    /// Where `transcript.md` goes, rewritten after each proposal batch.
    out_dir: &'a Path,
    trace: TraceWriter,
    error: Option<Exit>,
    clock: PhaseClock,
}

impl Observer for CheckpointingObserver<'_> {
    fn phase(&mut self, name: &str, total: usize) {
        self.clock.enter(name);
        self.inner.progress.phase(name, total);
    }
    fn tick(&mut self) {
        self.inner.progress.tick();
    }
    fn iteration(&mut self, it: &Iteration, checkpoint: &Checkpoint) {
        self.inner.iteration(it);
        if let Err(e) = write_checkpoint(self.path, checkpoint) {
            self.error.get_or_insert(e);
        }
    }
    fn proposed(&mut self, proposer: &vispred_learn::propose::vlm::round::VlmProposer) {
        if let Err(e) = write_transcript(self.out_dir, proposer) {
            self.error.get_or_insert(e);
        }
    }
    fn trace(&mut self, event: &TraceEvent) {
        if let Err(e) = self.trace.write(event) {
            self.error.get_or_insert(e);
        }
    }
}

fn read_checkpoint(path: &Path) -> Result<Option<Checkpoint>, Exit> {
    match vispred_core::input::read_text(path, vispred_core::input::Cap::JSON) {
        Ok(text) => serde_json::from_str(&text)
            .map(Some)
            .map_err(|e| Exit::input(format!("{}: not a learning checkpoint: {e}", path.display()))),
        Err(vispred_core::input::InputError::NotFound { .. }) => Ok(None),
        Err(e) => Err(e.into()),
    }
}

fn write_checkpoint(path: &Path, c: &Checkpoint) -> Result<(), Exit> {
    write_atomic(path, &serde_json::to_string(c).expect("checkpoints serialise")).map_err(Exit::error)
}
