//! [`World`]: the environment a command runs, built in (`--env NAME`, a `vispred-sim` world
//! behind its learner view) or external (`--env-cmd "CMD ARGS"`, a process speaking
//! docs/env-protocol.md). Commands ask it for what only some worlds have — a judge for
//! simulated perception, the oracle model, which tasks are solvable — and get a clear error
//! where an external world does not offer it. `envs serve` is here too: a built-in world
//! served over the protocol.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use vispred_core::{Domain, Environment, Judge, ObjectId, PredicateTable, State, Task};
use vispred_envproto::{ChildSpec, Refusal, RemoteEnv, RemoteJudge, Served};
use vispred_sim::{EnvConfig, LearnerView, SimEnvironment};

use super::setup::{self, EnvJudge};
use crate::config::{Entry, Loaded, Origin};
use crate::exit::Exit;

/// The setting of the per-call time limit; vispred's, never sent to the environment.
pub const TIMEOUT_KEY: &str = "env.timeout_s";
/// The setting that names an external environment's command in a config file (`[env]
/// command = "python3 -m my_world"` or an array of words); vispred's, never sent to it.
pub const COMMAND_KEY: &str = "env.command";
const DEFAULT_TIMEOUT_S: f64 = 60.0;

pub enum World {
    BuiltIn {
        sim: Arc<dyn SimEnvironment>,
        view: Arc<LearnerView>,
    },
    /// The process, and the scratch folder it runs in when it has no run directory (held
    /// only to be removed when the world is dropped).
    External(Arc<RemoteEnv>, #[allow(dead_code)] Option<Scratch>),
}

/// A folder removed when dropped.
pub struct Scratch(std::path::PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

impl World {
    /// The world of `--env NAME` or, when given, `--env-cmd CMD` (its process started in
    /// `run_dir`, its stderr kept there as `env-stderr.log`).
    pub fn open(env: &str, env_cmd: Option<&str>, config: &EnvConfig, run_dir: Option<&Path>) -> Result<World, Exit> {
        let Some(cmd) = env_cmd else {
            let sim = setup::make_env(env, &config.without(TIMEOUT_KEY).without(COMMAND_KEY))?;
            return Ok(World::BuiltIn { view: Arc::new(LearnerView::new(sim.clone())), sim });
        };
        let mut argv = split_command(cmd)?;
        // A program named by a relative path is found from here, not from the run directory
        // it runs in (its arguments are passed as they are).
        if argv[0].contains('/') && Path::new(&argv[0]).is_relative() {
            let here =
                std::env::current_dir().map_err(|e| Exit::input(format!("cannot read the current directory: {e}")))?;
            argv[0] = here.join(&argv[0]).display().to_string();
        }
        let timeout = match config.get(TIMEOUT_KEY) {
            None => Some(Duration::from_secs_f64(DEFAULT_TIMEOUT_S)),
            Some(v) => match v.to_string().parse::<f64>() {
                Ok(0.0) => None,
                Ok(s) if s > 0.0 => match Duration::try_from_secs_f64(s) {
                    Ok(d) => Some(d),
                    Err(_) => return Err(Exit::input(format!("{TIMEOUT_KEY} = {v}: too many seconds"))),
                },
                _ => return Err(Exit::input(format!("{TIMEOUT_KEY} = {v}: seconds, a number ≥ 0 (0: no limit)"))),
            },
        };
        let settings: BTreeMap<String, String> = config
            .keys()
            .filter(|k| *k != TIMEOUT_KEY && *k != COMMAND_KEY)
            .filter_map(|k| Some((k.strip_prefix("env.")?.to_string(), config.get(k)?.to_string())))
            .collect();
        // Without a run directory (describe, render, the name probe) the process runs in an
        // empty folder of its own, so it finds no more there than in a run directory.
        let scratch = match run_dir {
            Some(_) => None,
            None => Some(Scratch(scratch_dir()?)),
        };
        let cwd = run_dir.map_or_else(|| scratch.as_ref().map(|s| s.0.clone()).unwrap_or_default(), Path::to_path_buf);
        let spec = ChildSpec { argv, cwd: Some(cwd), log: run_dir.map(|d| d.join("env-stderr.log")), timeout };
        let remote = RemoteEnv::start(spec, settings).map_err(Exit::error)?;
        let world = World::External(Arc::new(remote), scratch);
        // Refused now, naming the field, rather than when learning starts or ends.
        if world.env().initial_model().is_some() {
            check_initial_model(&world.initial_model()?, world.env().skills())
                .map_err(|e| Exit::input(format!("environment `{cmd}`: describe: initial_model: {}", e.message)))?;
        }
        Ok(world)
    }

    /// The environment as the learner sees it.
    pub fn env(&self) -> &dyn Environment {
        match self {
            World::BuiltIn { view, .. } => view.as_ref(),
            World::External(r, _) => r.as_ref(),
        }
    }

    pub fn name(&self) -> String {
        self.env().name().to_string()
    }

    /// The built-in simulator, for what only built-in worlds offer.
    pub fn sim(&self, what: &str) -> Result<&Arc<dyn SimEnvironment>, Exit> {
        match self {
            World::BuiltIn { sim, .. } => Ok(sim),
            World::External(r, _) => {
                Err(Exit::input(format!("{what} is not available for an external environment (`{}`) yet", r.command())))
            }
        }
    }

    /// Simulated perception's judge: the built-in world's, or `perceive` of an external one.
    pub fn judge(&self) -> Result<Arc<dyn Judge>, Exit> {
        match self {
            World::BuiltIn { sim, .. } => Ok(Arc::new(EnvJudge(sim.clone()))),
            World::External(r, _) if r.perceives() => Ok(Arc::new(RemoteJudge(r.clone()))),
            // Feature-only learning (`sym-pred`, `no-invent`) asks nothing; a question asked
            // anyway is answered with this error, which fails that candidate, not the run.
            World::External(r, _) => Ok(Arc::new(NoPerceive(r.command()))),
        }
    }

    /// Per task, whether it has a solution at all: the oracle model's verdict for a built-in
    /// world, the environment's `solvable` for an external one.
    pub fn solvable_flags(&self, tasks: &[Task]) -> Result<Vec<bool>, Exit> {
        match self {
            World::BuiltIn { sim, .. } => super::evaluate::solvable_flags(sim.as_ref(), tasks),
            World::External(r, _) => Ok(tasks.iter().map(|t| r.solvable(t)).collect()),
        }
    }

    /// The hand-written oracle model (built-in worlds only).
    pub fn oracle(&self) -> Result<Domain, Exit> {
        super::evaluate::model(self.sim("the oracle model")?.as_ref(), "oracle")
    }

    /// The model learning starts from: the paper's Ψ0 and Ω0 (an external world's
    /// `initial_model`).
    pub fn initial_model(&self) -> Result<Domain, Exit> {
        match self {
            World::BuiltIn { sim, .. } => super::evaluate::model(sim.as_ref(), "initial"),
            World::External(r, _) => {
                let text = r.initial_model().ok_or_else(|| {
                    Exit::input(format!(
                        "environment `{}` gives no initial model (describe's initial_model)",
                        r.command()
                    ))
                })?;
                vispred_plan::pddl::parse_domain(text, &format!("{}: initial_model", r.command())).map_err(Exit::error)
            }
        }
    }

    /// A state's render with the labels drawn on it (for `vispred render`).
    pub fn render_labelled(&self, state: &State) -> Result<vispred_sim::render::Rendered, Exit> {
        let (observation, labels) = match self {
            World::BuiltIn { sim, .. } => {
                let truth = vispred_sim::reveal(state).unwrap_or(state);
                return Ok(sim.render_labelled(truth));
            }
            World::External(r, _) => r.render_labelled(state).map_err(Exit::error)?,
        };
        Ok(vispred_sim::render::Rendered { observation, labels })
    }

    /// The first fault of an external environment: a run that met one ends with it.
    pub fn check(&self) -> Result<(), Exit> {
        match self {
            World::External(r, _) => r.fault().map_or(Ok(()), |f| Err(Exit::error(f))),
            World::BuiltIn { .. } => Ok(()),
        }
    }
}

/// A fresh, empty folder under the system's temporary folder (`envs describe`, `render` and the
/// name probe run an external world there).
fn scratch_dir() -> Result<std::path::PathBuf, Exit> {
    static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("vispred-env-{}-{n}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).map_err(|e| Exit::input(format!("cannot create {}: {e}", dir.display())))?;
    Ok(dir)
}

/// What a learned model must be able to hold of an initial model: predicate names that are
/// no PDDL or Starlark word (they become program file names and Starlark identifiers), and
/// HLA preconditions that are conjunctions of atoms (the learner adds what else is needed).
fn check_initial_model(domain: &Domain, skills: &[vispred_core::SkillSpec]) -> Result<(), Exit> {
    for (_, p) in domain.predicates.iter() {
        vispred_core::name::check_name(&p.name).map_err(|e| Exit::input(format!("predicate `{}`: {e}", p.name)))?;
    }
    for h in &domain.hlas {
        let parts = match &h.pre {
            vispred_core::Formula::And(parts) => parts.as_slice(),
            other => std::slice::from_ref(other),
        };
        if parts.iter().any(|f| !matches!(f, vispred_core::Formula::Atom(_))) {
            return Err(Exit::input(format!(
                "action `{}`: a precondition must be a conjunction of atoms (no `not`, `or`, quantifiers)",
                h.name
            )));
        }
        // Skills are run by the name they were declared with.
        let skill = &h.skill.name;
        match skills.iter().find(|k| k.name.eq_ignore_ascii_case(skill)) {
            Some(k) if k.name == *skill => {}
            Some(k) => {
                return Err(Exit::input(format!(
                    "action `{}` runs skill `{skill}`: write it `{}`, as the world declares it",
                    h.name, k.name
                )));
            }
            None => {
                return Err(Exit::input(format!(
                    "action `{}` runs skill `{skill}`, which the world does not declare",
                    h.name
                )));
            }
        }
    }
    Ok(())
}

/// A command's settings and world before its run directory exists: a built-in world as it
/// will run, or an external one asked its name (and its run defaults) from a first process,
/// since the run directory is named after it and is where its process then runs.
pub struct Opened {
    pub loaded: Loaded,
    pub world: World,
    /// The world's name (`--env`, or what the external world calls itself).
    pub env: String,
    /// The external world's command, if it is one.
    pub env_cmd: Option<String>,
}

impl Opened {
    /// `--config`, `--set` and the world of `--env`, `--env-cmd` or `[env] command`.
    pub fn new(config: Option<&Path>, set: &[String], env: &str, env_cmd: Option<&str>) -> Result<Opened, Exit> {
        if env_cmd.is_none() && !env.is_empty() {
            let loaded = crate::config::load(config, set, Some(env))?;
            let world = World::open(env, None, &loaded.env, None).map_err(|e| loaded.locate(e))?;
            return Ok(Opened { loaded, world, env: env.to_string(), env_cmd: None });
        }
        let mut loaded = crate::config::load(config, set, None)?;
        let cmd = which(env, env_cmd, &mut loaded)?.1.unwrap_or_default();
        let world = World::open("", Some(&cmd), &loaded.env, None)?;
        crate::config::apply_env_defaults(&mut loaded, world.env().setting_defaults())?;
        Ok(Opened { env: world.name(), loaded, world, env_cmd: Some(cmd) })
    }

    /// The world to run in `run_dir`: a built-in one as it is, an external one started again
    /// there.
    pub fn in_run_dir(self, run_dir: &Path) -> Result<World, Exit> {
        match self.env_cmd {
            None => Ok(self.world),
            Some(cmd) => {
                drop(self.world);
                World::open("", Some(&cmd), &self.loaded.env, Some(run_dir))
            }
        }
    }
}

/// Which world a command runs: `--env NAME`, or `--env-cmd CMD` (recorded as `env.command` in
/// `config`, so that the run's `config.toml` runs it again), or, with neither, `env.command`
/// from a config file. Returns (env, env_cmd) with exactly one of them given.
pub fn which(env: &str, env_cmd: Option<&str>, loaded: &mut Loaded) -> Result<(String, Option<String>), Exit> {
    if let Some(cmd) = env_cmd {
        let value = quote_words(&split_command(cmd)?);
        // Kept as the text it is: a command is no list or number.
        loaded.env.set_value(COMMAND_KEY, vispred_sim::config::Value::Str(value.clone())).map_err(Exit::error)?;
        let origin = Origin::Flag("--env-cmd");
        loaded.entries.push(Entry { key: COMMAND_KEY.into(), value, toml_type: None, origin });
        return Ok((String::new(), Some(cmd.to_string())));
    }
    if !env.is_empty() {
        return Ok((env.to_string(), None));
    }
    match loaded.env.get(COMMAND_KEY).cloned() {
        Some(vispred_sim::config::Value::List(words)) => {
            // Kept as one string, which the run's config.toml writes quoted.
            let cmd = quote_words(&words.iter().map(ToString::to_string).collect::<Vec<_>>());
            loaded.env.set_value(COMMAND_KEY, vispred_sim::config::Value::Str(cmd.clone())).map_err(Exit::error)?;
            Ok((String::new(), Some(cmd)))
        }
        Some(v) => Ok((String::new(), Some(v.to_string()))),
        None => Err(Exit::input(
            "which environment? give --env NAME (`vispred envs list`), --env-cmd \"CMD\" (docs/env-protocol.md) or `[env] command = \"CMD\"` in the --config file",
        )),
    }
}

/// Words as one command line [`split_command`] splits back into them.
fn quote_words(words: &[String]) -> String {
    let quote = |w: &String| {
        if !w.is_empty() && w.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c)) {
            w.clone()
        } else {
            format!("'{}'", w.replace('\'', r"'\''"))
        }
    };
    words.iter().map(quote).collect::<Vec<_>>().join(" ")
}

/// `"python3 -m my_world --size '3 4'"` as words, split as a shell would without running one:
/// whitespace separates, single and double quotes group, a backslash escapes.
pub fn split_command(cmd: &str) -> Result<Vec<String>, Exit> {
    let (mut words, mut cur, mut in_word) = (Vec::new(), String::new(), false);
    let mut quote: Option<char> = None;
    let mut chars = cmd.chars();
    while let Some(c) = chars.next() {
        match (quote, c) {
            (Some(q), c) if c == q => quote = None,
            (Some('"'), '\\') | (None, '\\') => {
                cur.extend(chars.next());
                in_word = true;
            }
            (Some(_), c) => cur.push(c),
            (None, '\'' | '"') => {
                quote = Some(c);
                in_word = true;
            }
            (None, c) if c.is_whitespace() => {
                if in_word {
                    words.push(std::mem::take(&mut cur));
                    in_word = false;
                }
            }
            (None, c) => {
                cur.push(c);
                in_word = true;
            }
        }
    }
    if quote.is_some() {
        return Err(Exit::input(format!("--env-cmd {cmd}: a quote is not closed")));
    }
    if in_word {
        words.push(cur);
    }
    if words.is_empty() {
        return Err(Exit::input("--env-cmd is empty: give the command that starts the environment"));
    }
    Ok(words)
}

/// The judge of an external world without `perceive`.
struct NoPerceive(String);

impl Judge for NoPerceive {
    fn judge(&self, _: &State, _: &vispred_core::VisualQuery) -> Result<bool, vispred_core::JudgeError> {
        Err(vispred_core::JudgeError(format!(
            "environment `{}` does not offer `perceive`, so simulated perception cannot answer (use --perception vlm)",
            self.0
        )))
    }
}

/// A built-in world as `envs serve` serves it.
struct ServedSim {
    sim: Arc<dyn SimEnvironment>,
    given: PredicateTable,
    oracle: Domain,
}

impl Served for ServedSim {
    fn env(&self) -> &dyn Environment {
        self.sim.as_ref()
    }

    fn judge(&self) -> Option<&dyn Judge> {
        self.sim.judge()
    }

    fn given(&self) -> &PredicateTable {
        &self.given
    }

    fn solvable(&self, task: &Task) -> bool {
        super::evaluate::solvable_with(self.sim.as_ref(), &self.oracle, task)
    }

    fn label_offset(&self, state: &State, object: ObjectId) -> i32 {
        vispred_sim::render::type_offset(state.types.name(state.objects.object(object).ty))
    }

    fn frame(&self, state: &State) -> Result<vispred_marks::Frame, vispred_core::EnvError> {
        Ok(self.sim.render_frame(state))
    }
}

/// `vispred envs serve ENV`: the built-in world on stdin and stdout until stdin ends.
pub fn serve(env: &str, base: &EnvConfig) -> Result<u8, Exit> {
    let name = env.to_string();
    let base = base.clone();
    let mut make = move |settings: &BTreeMap<String, String>| -> Result<Box<dyn Served>, Refusal> {
        let mut config = base.clone();
        for (k, v) in settings {
            config.set(&format!("env.{k}"), v).map_err(|e| Refusal::params(format!("settings.{k}"), e.to_string()))?;
        }
        let sim = setup::make_env(&name, &config).map_err(|e| {
            // The world's error names the setting it refused as `env.KEY`.
            let key = settings.keys().find(|k| e.message.contains(&format!("env.{k}")));
            Refusal::params(key.map_or("settings".into(), |k| format!("settings.{k}")), e.message.clone())
        })?;
        let internal =
            |e: Exit| Refusal { code: vispred_envproto::wire::code::INTERNAL, message: e.message, field: None };
        let initial = super::evaluate::model(sim.as_ref(), "initial").map_err(internal)?;
        let oracle = super::evaluate::model(sim.as_ref(), "oracle").map_err(internal)?;
        Ok(Box::new(ServedSim { sim, given: initial.predicates, oracle }))
    };
    let (stdin, stdout) = (std::io::stdin(), std::io::stdout());
    vispred_envproto::serve(&mut make, stdin.lock(), stdout.lock())
        .map_err(|e| Exit::input(format!("envs serve: the connection failed: {e}")))?;
    Ok(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_split_like_a_shell_without_one() {
        let w = |s: &str| split_command(s).unwrap();
        assert_eq!(w("python3 -m my_world"), ["python3", "-m", "my_world"]);
        assert_eq!(w(r#"run "a b" 'c d' e\ f"#), ["run", "a b", "c d", "e f"]);
        assert_eq!(w(r#"x "" y"#), ["x", "", "y"]);
        assert!(split_command("x 'open").is_err());
        for words in [vec!["python3", "-m", "w"], vec!["a b", "it's", "", "x\\y"]] {
            let words: Vec<String> = words.into_iter().map(String::from).collect();
            assert_eq!(split_command(&quote_words(&words)).unwrap(), words);
        }
        assert!(split_command("   ").is_err());
    }
}
