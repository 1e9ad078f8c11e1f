//! What several commands build the same way: environments from `--set` settings, tasks and
//! the perception stack (programs, engine, backend, cache).

use std::sync::Arc;

use vispred_core::{Environment, Judge, JudgeError, Split, State, Task, VisualQuery};
use vispred_nsp::worker::{WorkerCommand, WorkerConfig, WorkerPool};
use vispred_nsp::{Engine, Limits, LocalEngine, NspProgram, NspSet};
use vispred_perception::vlm::{ClientConfig, StoredReplies, VlmBackend, VlmBackendConfig, VlmClient};
use vispred_perception::{
    Backend, Cache, Perceiver, PerceiverConfig, PerceptionProfile, ReplayBackend, SimBackend, SimConfig,
};
use vispred_sim::{EnvConfig, SimEnvironment};

use crate::cli::{PerceptionArgs, TaskArgs};
use crate::config::Settings;
use crate::exit::Exit;

/// Splits `--set` assignments into the environment's (`env.*`) and the run's (see
/// [`crate::config`], which also reads config files).
pub fn settings(set: &[String]) -> Result<(EnvConfig, Settings), Exit> {
    crate::config::load(None, set, None).map(|l| (l.env, l.settings))
}

pub fn make_env(name: &str, config: &EnvConfig) -> Result<Arc<dyn SimEnvironment>, Exit> {
    vispred_sim::make_env(name, config).map(Arc::from).map_err(Exit::error)
}

pub fn split(name: &str) -> Split {
    if name == "train" { Split::Train } else { Split::Test }
}

/// Task `index` of a split.
pub fn task(env: &dyn Environment, split: Split, index: usize, seed: u64) -> Result<Task, Exit> {
    let n = env.default_num_tasks(split);
    if index >= n {
        return Err(Exit::input(format!(
            "--task {index} is out of range: the {} split of {} has {n} tasks (0..{})",
            split.name(),
            env.name(),
            n - 1
        )));
    }
    let mut tasks = env.tasks(split, index + 1, seed).map_err(Exit::error)?;
    Ok(tasks.swap_remove(index))
}

pub fn env_and_task(args: &TaskArgs) -> Result<(Arc<dyn SimEnvironment>, Task), Exit> {
    if let Some(cmd) = &args.env_cmd {
        return Err(Exit::input(format!(
            "--env-cmd works with render, learn, eval and envs describe, not here (`{cmd}`)"
        )));
    }
    let (config, _) = settings(&args.set)?;
    let env = make_env(&args.env, &config)?;
    let t = task(env.as_ref(), split(&args.split), args.task, args.seed)?;
    Ok((env, t))
}

/// An environment's judge, owned (the simulated backend keeps it across threads).
pub struct EnvJudge(pub Arc<dyn SimEnvironment>);

impl Judge for EnvJudge {
    fn judge(&self, state: &State, query: &VisualQuery) -> Result<bool, JudgeError> {
        // A learner's state stands for a true one: the judge sees the truth, as a camera does.
        let truth = vispred_sim::reveal(state).unwrap_or(state);
        match self.0.judge() {
            Some(j) => j.judge(truth, query),
            None => Err(JudgeError(format!("environment `{}` has no judge", self.0.name()))),
        }
    }
}

/// The shared cache file ($VISPRED_CACHE_DIR, default ~/.cache/vispred).
pub fn open_cache() -> Result<Arc<Cache>, Exit> {
    let path = Cache::default_path();
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| Exit::input(format!("cannot create {}: {e}", dir.display())))?;
    }
    Cache::open(&path).map(Arc::new).map_err(Exit::error)
}

/// The VLM client of `--vlm` (replies cached in `cache`).
pub fn vlm_client(args: &PerceptionArgs, settings: &Settings, cache: &Arc<Cache>) -> Result<Arc<VlmClient>, Exit> {
    let spec =
        args.vlm.clone().ok_or_else(|| Exit::input("this needs --vlm PROVIDER:MODEL (for example openai:gpt-4o)"))?;
    let base_url =
        args.vlm_base_url.clone().or_else(|| std::env::var("VISPRED_VLM_BASE_URL").ok()).filter(|u| !u.is_empty());
    let stored = Arc::new(StoredReplies {
        cache: cache.clone(),
        provider: spec.provider.to_string(),
        model: spec.model.clone(),
    });
    let config = ClientConfig { base_url, ..settings.client.clone() };
    VlmClient::new(spec, config, None, Some(stored)).map(Arc::new).map_err(Exit::error)
}

/// Simulated perception's settings from `--error-rate` or `--perception-profile`.
pub fn sim_config(args: &PerceptionArgs, seed: u64) -> Result<SimConfig, Exit> {
    let profile = match (&args.perception_profile, args.error_rate) {
        (Some(spec), _) => PerceptionProfile::load(spec).map_err(|e| {
            // A name that is no file and near a preset is a mistyped preset.
            let presets = vispred_perception::sim::PRESETS.map(|(n, _)| n);
            let hint = match std::path::Path::new(spec).exists() {
                true => String::new(),
                false => crate::config::keys::did_you_mean(spec, presets),
            };
            Exit::input(format!("--perception-profile {spec}: {}{hint}", crate::exit::chain(&e)))
        })?,
        (None, Some(rate)) if (0.0..=1.0).contains(&rate) => PerceptionProfile::uniform(rate),
        (None, Some(rate)) => return Err(Exit::input(format!("--error-rate {rate} must be between 0 and 1"))),
        (None, None) => PerceptionProfile::perfect(),
    };
    Ok(SimConfig { seed, profile })
}

/// A perception backend, and the VLM client behind it if there is one (for accounting).
pub type Answerer = (Arc<dyn Backend>, Option<Arc<VlmClient>>);

/// Gives simulated perception its judge, when it is needed.
pub type JudgeFn<'a> = &'a dyn Fn() -> Result<Arc<dyn Judge>, Exit>;

/// The judge of a built-in world, as [`backend`] takes it.
pub fn sim_judge(env: &Arc<dyn SimEnvironment>) -> impl Fn() -> Result<Arc<dyn Judge>, Exit> + '_ {
    move || Ok(Arc::new(EnvJudge(env.clone())) as Arc<dyn Judge>)
}

/// The backend of `--perception` (not `truth`, which uses no programs) for the world named
/// `env`; `judge` gives simulated perception its judge (asked for only when it is needed).
pub fn backend(
    args: &PerceptionArgs,
    settings: &Settings,
    (env, judge): (&str, JudgeFn<'_>),
    seed: u64,
    cache: &Arc<Cache>,
) -> Result<Answerer, Exit> {
    match args.perception.as_str() {
        "sim" => {
            let b = SimBackend::new(env, judge()?, sim_config(args, seed)?).map_err(Exit::error)?;
            Ok((Arc::new(b), None))
        }
        "replay" => {
            // Replays what the simulated backend with these settings answered before.
            let sim = SimBackend::new(env, judge()?, sim_config(args, seed)?).map_err(Exit::error)?;
            let (ns, context) = match &args.vlm {
                Some(_) => {
                    let vlm = VlmBackend::new(vlm_client(args, settings, cache)?, VlmBackendConfig::default());
                    (vlm.namespace(), vlm.wants_context())
                }
                None => (sim.namespace(), sim.wants_context()),
            };
            // A replay asks what the replayed run asked, previous states' context included.
            let replay = Arc::new(ReplayBackend::new(cache.clone(), &ns).with_context(context));
            REPLAYS.lock().unwrap_or_else(|e| e.into_inner()).push(replay.clone());
            Ok((replay, None))
        }
        "vlm" => {
            let client = vlm_client(args, settings, cache)?;
            Ok((Arc::new(VlmBackend::new(client.clone(), VlmBackendConfig::default())), Some(client)))
        }
        other => Err(Exit::input(format!("--perception {other} does not run perception programs"))),
    }
}

/// Every replay backend this process made. The learner and the evaluation take an assertion
/// the cache cannot answer as a predicate that failed to evaluate, so a replay run would end
/// as a run of failed tasks; [`check_replay`] turns the first miss into the run's error.
static REPLAYS: std::sync::Mutex<Vec<Arc<ReplayBackend>>> = std::sync::Mutex::new(Vec::new());

/// An error naming the first question a replay backend could not answer, if one missed.
pub fn check_replay() -> Result<(), Exit> {
    let replays = REPLAYS.lock().unwrap_or_else(|e| e.into_inner());
    match replays.iter().find_map(|r| r.first_miss()) {
        Some(miss) => Err(Exit::input(format!(
            "--perception replay: {miss}; a run with the backend that answers them (--perception sim or vlm, with \
             the same settings) fills the cache"
        ))),
        None => Ok(()),
    }
}

/// Loads perception programs (`(file name, source)` pairs) for `env`'s types.
pub fn load_programs(env: &dyn Environment, sources: &[(String, String)]) -> Result<Vec<Arc<NspProgram>>, Exit> {
    let types = env.types();
    sources
        .iter()
        .map(|(name, text)| {
            NspProgram::parse(name, text, &types, &Limits::default()).map(Arc::new).map_err(Exit::error)
        })
        .collect()
}

/// A perceiver for `programs`: trusted programs run in process, untrusted ones in sandboxed
/// worker processes (this binary re-executed).
pub fn perceiver(
    env: &dyn Environment,
    programs: Vec<Arc<NspProgram>>,
    backend: Arc<dyn Backend>,
    cache: Arc<Cache>,
    max_per_request: usize,
    trusted: bool,
) -> Result<(Perceiver, vispred_core::PredicateTable), Exit> {
    let checked = programs.clone();
    let (set, table) = NspSet::from_programs(env.types(), programs).map_err(Exit::error)?;
    let engine: Box<dyn Engine> = if trusted {
        Box::new(LocalEngine::new(Limits::default()).map_err(Exit::error)?)
    } else {
        let exe = std::env::current_exe().map_err(|e| Exit::input(format!("cannot find this program's path: {e}")))?;
        let config = WorkerConfig::new(WorkerCommand::new(exe).arg("__nsp-worker"));
        let mut pool: Box<dyn Engine> = Box::new(WorkerPool::new(config).map_err(Exit::error)?);
        // A program of a saved model that cannot load is refused here, before any task, not
        // reported as an error of every task (compiled in the sandbox, under its limits).
        for p in &checked {
            pool.check(p).map_err(Exit::error)?;
        }
        pool
    };
    let config = PerceiverConfig { max_per_request, ..PerceiverConfig::default() };
    let p = Perceiver::new(set, engine, backend, Some(cache), config).map_err(Exit::error)?;
    Ok((p, table))
}
