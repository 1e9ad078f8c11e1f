//! Experiment configuration: a TOML file (`--config F`) and `--set KEY=VALUE` overrides,
//! checked against the settings of [`table`] — an unknown key or a value of the wrong type is
//! an error naming the file, line and key — and resolved, over the environment's defaults,
//! into the environment's settings (`env.*`) and [`Settings`]. Every run directory gets the
//! resolved configuration as `config.toml`, which `--config` reads back.
//!
//! In a file, `[plan]`, `[learn]`, `[vlm]`, `[maple]` and `[experiment]` hold their keys
//! (`plan.budget = 8` as a dotted key works too); `[env]` holds environment settings for
//! every environment and `[env.NAME]` for one (`[env.blocks] train_objects = [3, 4]`).

pub mod docs;
mod experiment;
pub mod keys;
pub mod settings;
pub mod table;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use toml::Spanned;
use toml::de::{DeTable, DeValue};
use vispred_sim::{ENV_NAMES, EnvConfig};

pub use experiment::{APPROACHES, Experiment};
pub use settings::Settings;
/// The environments: vispred-sim's list (the name `bench learn` still uses).
pub use vispred_sim::ENV_NAMES as ENVS;

use crate::exit::Exit;

/// Where a setting came from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Origin {
    File {
        path: PathBuf,
        line: usize,
    },
    Set,
    /// A command-line flag that gives an `experiment.*` setting (`--num-tasks`).
    Flag(&'static str),
}

/// One assignment, in the order given (a later one of a key wins).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Entry {
    pub key: String,
    /// The value as text (a list as `[a, b]`, strings unquoted).
    pub value: String,
    /// The TOML type it was written as (`None` for `--set`).
    pub toml_type: Option<&'static str>,
    pub origin: Origin,
}

impl Entry {
    /// `F:LINE: key = value` or `--set key=value`, for messages.
    fn place(&self) -> String {
        match &self.origin {
            Origin::File { path, line } => format!("{}:{line}: {} = {}", path.display(), self.key, self.value),
            Origin::Set => format!("--set {}={}", self.key, self.value),
            Origin::Flag(flag) => format!("{flag} {}", self.value),
        }
    }
}

/// A resolved configuration.
#[derive(Clone, Debug, Default)]
pub struct Loaded {
    pub env: EnvConfig,
    pub settings: Settings,
    /// What was set, file first, then `--set`, with environment tables of other
    /// environments left out.
    pub entries: Vec<Entry>,
}

impl Loaded {
    /// `e` with the place of the setting it names (a value the environment refused when it
    /// was built: only the environment knows its own settings' rules).
    pub fn locate(&self, e: Exit) -> Exit {
        let named = self.entries.iter().rev().find(|x| e.message.contains(&format!("`{}`", x.key)));
        match named {
            Some(x) if !e.message.contains(&x.place()) => {
                Exit { message: format!("{}: {}", x.place(), e.message), ..e }
            }
            _ => e,
        }
    }
}

/// Reads `file` (if any), then `set`, for the environment `env` (whose defaults apply, and
/// which `[env.NAME]` tables; `None`: only `[env]`).
pub fn load(file: Option<&Path>, set: &[String], env: Option<&str>) -> Result<Loaded, Exit> {
    let mut entries = match file {
        Some(path) => read_file(path, env)?,
        None => Vec::new(),
    };
    for a in set {
        let (key, value) = a
            .split_once('=')
            .map(|(k, v)| (k.trim(), v.trim()))
            .ok_or_else(|| Exit::input(format!("--set {a}: expected KEY=VALUE")))?;
        entries.push(Entry { key: key.into(), value: value.into(), toml_type: None, origin: Origin::Set });
    }
    resolve(entries, env)
}

/// An external environment's defaults of run settings (its `describe`'s `run_defaults`)
/// under what a config file or `--set` gave.
pub fn apply_env_defaults(loaded: &mut Loaded, defaults: &[(&str, &str)]) -> Result<(), Exit> {
    for &(key, value) in defaults {
        let k = keys::find(key)
            .ok_or_else(|| Exit::input(format!("the environment's run_defaults name unknown setting `{key}`")))?;
        if !loaded.settings.given(k.name) {
            k.set(&mut loaded.settings, value)
                .map_err(|e| Exit::input(format!("the environment's run_defaults `{key} = {value}`: {e}")))?;
        }
    }
    Ok(())
}

/// The environment's defaults, then `entries` in order.
fn resolve(entries: Vec<Entry>, env: Option<&str>) -> Result<Loaded, Exit> {
    let mut out = Loaded { settings: Settings::for_env(env).map_err(Exit::input)?, ..Loaded::default() };
    for e in &entries {
        let fail = |msg: String| Exit::input(format!("{}: {msg}", e.place()));
        if e.key.starts_with("env.") {
            out.env.set(&e.key, &e.value).map_err(|err| fail(err.to_string()))?;
            continue;
        }
        let Some(k) = keys::find(&e.key) else {
            let hint = keys::nearest(&e.key).map(|n| format!(" (did you mean `{n}`?)")).unwrap_or_default();
            return Err(fail(format!(
                "unknown setting `{}`{hint}; `vispred config keys` lists the settings, `vispred envs describe ENV` the env.* ones",
                e.key
            )));
        };
        if let Some(written) = e.toml_type
            && !k.toml_types().contains(&written)
        {
            return Err(fail(format!("`{}` is {}, written as a TOML {written}", e.key, k.kind_text())));
        }
        let value = match &e.origin {
            Origin::File { path, .. } if e.key == "experiment.perception_profile" => {
                profile_in_config(path, &e.value).map_err(fail)?
            }
            _ => e.value.clone(),
        };
        // The experiment's messages name what is wrong themselves ("unknown environment ...").
        out.settings
            .set_given(k, &value)
            .map_err(|m| if e.key.starts_with("experiment.") { fail(m) } else { fail(format!("`{}` {m}", e.key)) })?;
    }
    out.entries = entries;
    Ok(out)
}

/// A perception profile named in the config file `config`: a preset, or a file resolved
/// against the config's folder and kept inside it (no absolute path, no `..`, no symlink out),
/// so a config read from elsewhere can name no file outside its own folder.
fn profile_in_config(config: &Path, value: &str) -> Result<String, String> {
    if vispred_perception::sim::PRESETS.iter().any(|(n, _)| *n == value) {
        return Ok(value.to_string());
    }
    let base = config.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let path = vispred_core::input::resolve_within(base, value).map_err(|e| e.to_string())?;
    Ok(path.display().to_string())
}

/// The 1-based line of byte `offset` in `text`.
fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].bytes().filter(|&b| b == b'\n').count() + 1
}

fn read_file(path: &Path, env: Option<&str>) -> Result<Vec<Entry>, Exit> {
    let text = vispred_core::input::read_text(path, vispred_core::input::Cap::CONFIG)?;
    let table = DeTable::parse(&text).map_err(|e| {
        let at = e.span().map(|s| format!("{}:", line_of(&text, s.start))).unwrap_or_default();
        Exit::input(format!("{}:{at} {}", path.display(), e.message().trim()))
    })?;
    let mut out = Vec::new();
    let mut walk = Walk { path, text: &text, env, out: &mut out };
    walk.table(table.get_ref(), "")?;
    Ok(out)
}

struct Walk<'a> {
    path: &'a Path,
    text: &'a str,
    env: Option<&'a str>,
    out: &'a mut Vec<Entry>,
}

impl Walk<'_> {
    fn table(&mut self, table: &DeTable<'_>, prefix: &str) -> Result<(), Exit> {
        for (k, v) in table.iter() {
            let name = k.get_ref().as_ref();
            let full = if prefix.is_empty() { name.to_string() } else { format!("{prefix}.{name}") };
            let line = line_of(self.text, k.span().start);
            match v.get_ref() {
                DeValue::Table(sub) => {
                    if prefix == "env" {
                        // `[env.NAME]`: one environment's settings.
                        if !ENV_NAMES.contains(&name) {
                            return Err(Exit::input(format!(
                                "{}:{line}: `[env.{name}]`: unknown environment (one of {})",
                                self.path.display(),
                                ENV_NAMES.join(", ")
                            )));
                        }
                        if self.env == Some(name) {
                            self.table(sub, "env")?;
                        }
                    } else {
                        self.table(sub, &full)?;
                    }
                }
                value => {
                    let (text, ty) = render(value);
                    self.out.push(Entry {
                        key: full,
                        value: text,
                        toml_type: Some(ty),
                        origin: Origin::File { path: self.path.to_path_buf(), line },
                    });
                }
            }
        }
        Ok(())
    }
}

/// A value as setting text, and its TOML type.
fn render(v: &DeValue<'_>) -> (String, &'static str) {
    match v {
        DeValue::String(s) => (s.to_string(), "string"),
        DeValue::Integer(i) => (i.as_str().replace('_', ""), "integer"),
        DeValue::Float(f) => (f.as_str().replace('_', ""), "float"),
        DeValue::Boolean(b) => (b.to_string(), "boolean"),
        DeValue::Datetime(d) => (d.to_string(), "datetime"),
        DeValue::Array(items) => {
            let parts: Vec<String> = items.iter().map(|i: &Spanned<DeValue<'_>>| render(i.get_ref()).0).collect();
            (format!("[{}]", parts.join(", ")), "array")
        }
        DeValue::Table(_) => (String::new(), "table"),
    }
}

/// The resolved configuration as a TOML file `--config` reads back: every setting with the
/// value the run used and where it came from (`--set`, a file and line, a default), and the
/// environment settings in `loaded.env` under `[env.NAME]` (`NAME` the `env` of `facts`). A
/// key that sets fields with different defaults (`plan.timeout`: evaluation and exploration)
/// is written only where it was given, since writing one value would set both. `facts` (the
/// command, environment, approach, seed) head the file as `# key: value` comments.
pub fn resolved_toml(loaded: &Loaded, facts: &[(&str, String)]) -> String {
    let mut out = String::from(
        "# The resolved configuration of this run: every setting as the run used it. `--config` reads it back:\n\
         # with the same --env, --approach and --seed it runs the run again.\n",
    );
    for (k, v) in facts {
        let _ = writeln!(out, "# {k}: {v}");
    }
    out.push('\n');
    let env = facts.iter().find(|(k, _)| *k == "env").map(|(_, v)| v.as_str());
    let env_defaults = env.map(settings::env_defaults).unwrap_or_default();
    // The last assignment of each key wins.
    let from = |key: &str| match loaded.entries.iter().rev().find(|e| e.key == key).map(|e| &e.origin) {
        Some(Origin::File { path, line }) => format!("{}:{line}", path.display()),
        Some(Origin::Set) => "--set".into(),
        Some(Origin::Flag(flag)) => (*flag).into(),
        None if env_defaults.iter().any(|(k, _)| *k == key) => format!("{} default", env.unwrap_or("environment")),
        None => "default".into(),
    };
    for k in table::KEYS {
        let (value, origin) = (k.get(&loaded.settings), from(k.name));
        match k.also {
            Some(also) if !loaded.settings.given(k.name) => {
                let _ = writeln!(
                    out,
                    "# {} = {value}  # {origin} ({}; setting it sets both)",
                    k.name,
                    also(&loaded.settings)
                );
            }
            _ => {
                let _ = writeln!(out, "{} = {}  # {origin}", k.name, toml_text(k.name, &value));
            }
        }
    }
    let env_keys: Vec<&str> = loaded.env.keys().collect();
    if !env_keys.is_empty() {
        // An external world's settings (with its command) go under `[env]`, whatever its
        // name: `[env.NAME]` is read for built-in worlds only.
        let external = loaded.env.get("env.command").is_some();
        let _ = match env {
            Some(name) if ENV_NAMES.contains(&name) && !external => writeln!(out, "\n[env.{name}]"),
            _ => writeln!(out, "\n[env]"),
        };
        for key in env_keys {
            let Some(value) = loaded.env.get(key) else { continue };
            let short = key.strip_prefix("env.").unwrap_or(key);
            let origin = match loaded.entries.iter().any(|e| e.key == key) {
                true => from(key),
                false => "the environment's default".into(),
            };
            let _ = writeln!(out, "{short} = {}  # {origin}", toml_text(key, &value.to_string()));
        }
    }
    out
}

/// `value` of setting `key` as TOML of the type the key takes.
fn toml_text(key: &str, value: &str) -> String {
    toml_value(&Entry { key: key.into(), value: value.into(), toml_type: None, origin: Origin::Set })
}

/// An entry's value written as TOML of the type its key takes.
fn toml_value(e: &Entry) -> String {
    let ty = e.toml_type.unwrap_or_else(|| match keys::find(&e.key).map(keys::Key::toml_types) {
        Some(t) if t.contains(&"array") => "array",
        Some(t) if t.contains(&"integer") && e.value.parse::<f64>().is_ok() => "integer",
        Some(t) if t.contains(&"boolean") => "boolean",
        // Environment settings: numbers and lists stay as written.
        None if e.value.starts_with('[')
            || e.value.parse::<f64>().is_ok()
            || e.value == "true"
            || e.value == "false" =>
        {
            "integer"
        }
        _ => "string",
    });
    match ty {
        "string" => format!("{:?}", e.value),
        "array" => {
            let items: Vec<String> = experiment::list(&e.value)
                .into_iter()
                .map(|i| if i.parse::<f64>().is_ok() { i } else { format!("{i:?}") })
                .collect();
            format!("[{}]", items.join(", "))
        }
        _ => e.value.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(text: &str) -> PathBuf {
        static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("vispred-config-{}-{n}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("exp.toml");
        std::fs::write(&p, text).unwrap();
        p
    }

    fn error(r: Result<Loaded, Exit>) -> String {
        match r {
            Err(e) => e.message,
            Ok(_) => panic!("expected an error"),
        }
    }

    #[test]
    fn tables_dotted_keys_env_tables_and_set_overrides() {
        let p = file(
            "learn.iterations = 3\n[experiment]\nenvs = [\"cover\", \"blocks\"]\nseeds = [1, 2]\n\n[plan]\nbudget = 4\n\n\
             [env]\ntest_objects = [3]\n\n[env.blocks]\ntrain_objects = [3]\n",
        );
        let l = load(Some(&p), &["plan.budget=6".into()], Some("blocks")).unwrap();
        assert_eq!(l.settings.experiment.envs, ["cover", "blocks"]);
        assert_eq!(l.settings.experiment.seeds, [1, 2]);
        assert_eq!(l.settings.exec.max_plans, 6, "--set wins over the file");
        assert_eq!(l.settings.invent.max_iterations, 3);
        assert!(l.env.get("env.train_objects").is_some() && l.env.get("env.test_objects").is_some());
        // [env.blocks] is for Blocks only.
        let cover = load(Some(&p), &[], Some("cover")).unwrap();
        assert!(cover.env.get("env.train_objects").is_none());
        // The resolved file reads back to the same settings.
        let again = file(&resolved_toml(&l, &[("command", "learn".into())]));
        let back = load(Some(&again), &[], Some("blocks")).unwrap();
        assert_eq!(back.settings.exec.max_plans, 6);
        assert_eq!(back.settings.experiment, l.settings.experiment);
        assert_eq!(back.env.get("env.train_objects"), l.env.get("env.train_objects"));
    }

    /// What every key reads in `l`, and what else the keys with two defaults set.
    fn every_value(l: &Loaded) -> Vec<String> {
        table::KEYS
            .iter()
            .map(|k| format!("{}={} {:?}", k.name, k.get(&l.settings), k.also.map(|a| a(&l.settings))))
            .collect()
    }

    #[test]
    fn the_resolved_file_holds_every_value_and_reads_back_to_the_same_settings() {
        for env in vispred_sim::ENV_NAMES {
            let set = ["plan.budget=6".to_string(), "plan.timeout=3".into(), "env.num_train_tasks=4".into()];
            let l = load(None, &set, Some(env)).unwrap();
            let facts = [("command", "learn".to_string()), ("env", env.to_string())];
            let text = resolved_toml(&l, &facts);
            assert!(text.contains("learn.iterations = ") && !text.contains("# learn.iterations"), "{text}");
            assert!(text.contains("plan.budget = 6  # --set") && text.contains(&format!("[env.{env}]")), "{text}");
            assert!(text.contains("# plan.heuristic = "), "a key of two defaults not given stays a comment: {text}");
            let back = load(Some(&file(&text)), &[], Some(env)).unwrap();
            assert_eq!(every_value(&back), every_value(&l), "{env}: {text}");
            assert_eq!(back.env.get("env.num_train_tasks"), l.env.get("env.num_train_tasks"));
        }
    }

    #[test]
    fn unknown_keys_wrong_types_and_bad_values_name_the_file_and_line() {
        let e = error(load(Some(&file("[plan]\nbudget = 4\nbudgte = 5\n")), &[], None));
        assert!(e.contains("exp.toml:3: plan.budgte = 5") && e.contains("did you mean `plan.budget`"), "{e}");
        let e = error(load(Some(&file("[plan]\n\nbudget = \"eight\"\n")), &[], None));
        assert!(
            e.contains("exp.toml:3:") && e.contains("`plan.budget` is integer in 1..=100000, written as a TOML string"),
            "{e}"
        );
        let e = error(load(Some(&file("plan.budget = 0\n")), &[], None));
        assert!(e.contains("exp.toml:1: plan.budget = 0: `plan.budget` must be a whole number in 1..=100000"), "{e}");
        let e = error(load(Some(&file("[experiment]\nenvs = [\"cover\", \"kitchen\"]\n")), &[], None));
        assert!(e.contains("exp.toml:2:") && e.contains("unknown environment `kitchen`"), "{e}");
        let e = error(load(Some(&file("[env.kitchen]\ntrain_objects = [1]\n")), &[], None));
        assert!(e.contains("exp.toml:1:") && e.contains("unknown environment"), "{e}");
        let e = error(load(Some(&file("[plan\nbudget = 4\n")), &[], None));
        assert!(e.contains("exp.toml:1:"), "{e}");
        let e = error(load(None, &["maple.cycles=0".into()], None));
        assert!(e.contains("--set maple.cycles=0: `maple.cycles` must be a whole number in 1..=100000"), "{e}");
    }

    /// Config files come from users: mutated and random ones never panic the reader, and an
    /// error names the file (proptest-driven fuzzing, bounded to run in `cargo test`).
    mod fuzz {
        use proptest::prelude::*;

        use super::*;

        const SEEDS: [&str; 3] = [
            "learn.iterations = 3\n[experiment]\nenvs = [\"cover\", \"blocks\"]\nseeds = [1, 2]\n\n[plan]\nbudget = 4\ntimeout = 2.5\n",
            "[env]\ntest_objects = [3]\n\n[env.blocks]\ntrain_objects = [3]\n[vlm]\ntimeout = 60\nbackoff = 0.5\n",
            "[learn]\nexpected_nodes_after = \"never\"\nsupport = 1e300\nprobes = 18446744073709551615\n[maple]\nbatch = -1\n",
        ];

        fn check(text: &str) {
            let path = file(text);
            if let Err(e) = load(Some(&path), &[], Some("blocks")) {
                assert!(e.message.contains("exp.toml"), "{}", e.message);
                assert_eq!(e.code, 2);
            }
        }

        proptest! {
            #![proptest_config(ProptestConfig {
                cases: 300,
                rng_seed: proptest::test_runner::RngSeed::Fixed(0xc0f1_6000),
                failure_persistence: None,
                ..ProptestConfig::default()
            })]

            #[test]
            fn mutated_configs_never_panic(
                seed in 0usize..SEEDS.len(),
                edits in prop::collection::vec((any::<usize>(), any::<char>(), any::<bool>()), 1..12)
            ) {
                let mut text: Vec<char> = SEEDS[seed].chars().collect();
                for (at, c, insert) in edits {
                    let at = at % (text.len() + 1);
                    if insert || at == text.len() { text.insert(at, c) } else { text[at] = c }
                }
                check(&text.into_iter().collect::<String>());
            }

            #[test]
            fn any_key_with_any_value_never_panics(
                key in prop::sample::select(table::KEYS.iter().map(|k| k.name).collect::<Vec<_>>()),
                value in prop_oneof![
                    Just("1e20".to_string()), Just("-0".to_string()), Just("nan".to_string()),
                    Just("inf".to_string()), Just("18446744073709551616".to_string()),
                    Just("\"\\u001b[31m\"".to_string()), Just("[]".to_string()),
                    "-?[0-9]{1,25}(\\.[0-9]{0,5})?(e-?[0-9]{1,3})?",
                ]
            ) {
                check(&format!("{key} = {value}\n"));
                // --set takes the same values as text.
                let _ = load(None, &[format!("{key}={value}")], None);
            }
        }
    }

    #[test]
    fn a_profile_file_in_a_config_is_found_beside_it_and_never_outside() {
        let p = file("[experiment]\nperception_profile = \"mine.toml\"\n");
        let dir = p.parent().unwrap();
        std::fs::write(dir.join("mine.toml"), "name = \"mine\"\n").unwrap();
        let l = load(Some(&p), &[], None).unwrap();
        assert_eq!(l.settings.experiment.perception_profile, dir.join("mine.toml").display().to_string());
        let l = load(Some(&file("[experiment]\nperception_profile = \"vlm-like\"\n")), &[], None).unwrap();
        assert_eq!(l.settings.experiment.perception_profile, "vlm-like");
        for bad in ["../mine.toml", "/etc/passwd", "sub/../../x.toml"] {
            let e = error(load(Some(&file(&format!("[experiment]\nperception_profile = \"{bad}\"\n"))), &[], None));
            assert!(e.contains("exp.toml:2:") && e.contains(bad), "{e}");
        }
        // On the command line a path is the user's own, relative to where vispred runs.
        let l = load(None, &["experiment.perception_profile=../x.toml".into()], None).unwrap();
        assert_eq!(l.settings.experiment.perception_profile, "../x.toml");
    }
}
