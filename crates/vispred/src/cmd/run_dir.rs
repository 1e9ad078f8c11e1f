//! Run directories that are never silently reused: a directory holding a run is refused
//! unless the command is told to continue it (`--resume`, and only a run of the same
//! environment, approach and seed) or to replace it (`--force`, which removes the files a
//! run writes before the new one starts, so nothing of the old run can pass for the new).

use std::path::Path;

use super::files::{RUN_DIR_FILES, make_out_dir, write_atomic};
use crate::config::{Entry, Loaded, Origin};
use crate::exit::Exit;

/// What may become of a run directory that holds files already.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reuse {
    /// Refuse it.
    Refuse,
    /// Continue the run in it (`--resume`).
    Resume,
    /// Replace the run in it (`--force`).
    Force,
}

impl Reuse {
    pub fn from_flags(resume: bool, force: bool) -> Reuse {
        match (resume, force) {
            (true, _) => Reuse::Resume,
            (false, true) => Reuse::Force,
            (false, false) => Reuse::Refuse,
        }
    }
}

/// Which run a directory holds (or is to hold): the `# key: value` lines at the head of its
/// `config.toml`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RunFacts {
    pub command: String,
    pub env: String,
    pub approach: String,
    pub seed: String,
}

impl RunFacts {
    /// The facts of the run in `dir`, if its `config.toml` names them.
    pub fn read(dir: &Path) -> Option<RunFacts> {
        let text = vispred_core::input::read_text(&dir.join("config.toml"), vispred_core::input::Cap::CONFIG).ok()?;
        let mut f = RunFacts::default();
        for line in text.lines().take_while(|l| l.starts_with('#') || l.trim().is_empty()) {
            let Some((k, v)) = line.trim_start_matches('#').split_once(':') else { continue };
            let v = vispred_core::text::for_message(v.trim(), 80);
            match k.trim() {
                "command" => f.command = v,
                "env" => f.env = v,
                "approach" => f.approach = v,
                "seed" => f.seed = v,
                _ => {}
            }
        }
        (!f.env.is_empty()).then_some(f)
    }

    /// `a blocks run (approach ours, seed 1)`.
    fn describe(&self) -> String {
        let command = if self.command.is_empty() { String::new() } else { format!("{} ", self.command) };
        format!("a {} {command}run (approach {}, seed {})", self.env, self.approach, self.seed)
    }
}

/// Whether the run in `dir` finished, for messages: its test result, or that it has only a
/// checkpoint.
fn state_of(dir: &Path) -> String {
    let results = vispred_core::input::read_text(&dir.join("results.json"), vispred_core::input::Cap::JSON)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok());
    match results {
        Some(r) => format!(
            "finished: {}/{} test tasks solved",
            r["solved"].as_u64().unwrap_or(0),
            r["num_tasks"].as_u64().unwrap_or(0)
        ),
        None if dir.join("checkpoint.json").is_file() => "unfinished: a checkpoint, no results".into(),
        None => "no results".into(),
    }
}

/// What `dir` holds, for messages: the run and how far it got, or its first few entries.
fn holds(dir: &Path) -> String {
    match RunFacts::read(dir) {
        Some(f) => format!("{}; {}", f.describe(), state_of(dir)),
        None => {
            let mut names: Vec<String> = std::fs::read_dir(dir)
                .into_iter()
                .flatten()
                .flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect();
            names.sort();
            let more = if names.len() > 5 { ", ..." } else { "" };
            names.truncate(5);
            format!("{}{more}", names.join(", "))
        }
    }
}

/// Whether `dir` holds what a run made: results, or a checkpoint of learning. An attempt
/// that failed before either (a mistyped setting, an evaluation that could not start) left
/// only files the next attempt writes again, so that one may replace them; so does a
/// sweep's lock.
fn has_run(dir: &Path) -> bool {
    ["results.json", "checkpoint.json"].iter().any(|f| dir.join(f).exists())
}

/// The files and folders a run writes into its directory, which `--force` removes. The
/// sweep's lock and `log.txt` stay (a sweep holds the one and writes the run's output to the
/// other).
const RUN_OUTPUTS: [&str; 10] = [
    PROFILE_COPY,
    "results.json",
    "checkpoint.json",
    "config.toml",
    super::files::TRACE_FILE,
    "learning_curve.json",
    "learning_curve.csv",
    "transcript.md",
    "transcript",
    "model",
];

/// Creates the run directory `dir` (given with `--out`) for the run `this`, refusing one
/// that holds a run unless `reuse` says what to do with it.
pub fn make_run_dir(dir: &Path, reuse: Reuse, this: &RunFacts) -> Result<(), Exit> {
    claim(dir, reuse, this)?;
    super::run_log::open(dir, reuse == Reuse::Resume)
}

/// [`make_run_dir`] but for the log.
fn claim(dir: &Path, reuse: Reuse, this: &RunFacts) -> Result<(), Exit> {
    make_out_dir("--out", dir, &RUN_DIR_FILES)?;
    match has_run(dir) {
        true => reuse_run(dir, reuse, this),
        false => Ok(()),
    }
}

/// What becomes of the run in `dir` (`reuse`) when `this` is to run there.
fn reuse_run(dir: &Path, reuse: Reuse, this: &RunFacts) -> Result<(), Exit> {
    let shown = dir.display();
    match reuse {
        Reuse::Refuse => {
            let resume = if this.command == "learn" { "--resume to continue it, " } else { "" };
            Err(Exit::input(format!(
                "--out {shown} holds {}; give {resume}--force to replace it, or another --out",
                holds(dir)
            )))
        }
        Reuse::Resume => match RunFacts::read(dir) {
            Some(f) if (&f.env, &f.approach, &f.seed) != (&this.env, &this.approach, &this.seed) => {
                Err(Exit::input(format!(
                    "--resume: {shown} is {}, not {}; resume it with --env {} --approach {} --seed {}, or give \
                     --force to replace it",
                    f.describe(),
                    this.describe(),
                    f.env,
                    f.approach,
                    f.seed
                )))
            }
            _ => Ok(()),
        },
        Reuse::Force => remove_outputs(dir),
    }
}

/// What a run used that flags give (flags win over a config's `experiment.*` keys).
pub struct Used<'a> {
    pub num_tasks: Option<usize>,
    /// `learn`'s `--proposer`.
    pub proposer: Option<&'a str>,
    pub perception: &'a crate::cli::PerceptionArgs,
}

/// The profile file a run used, copied into its directory so that its `config.toml` names
/// a file beside it (a config may name no file outside its own folder).
const PROFILE_COPY: &str = "perception_profile.toml";

/// Writes `dir/config.toml`: `loaded` with what the flags of `used` gave as the settings
/// that give it, and every setting of the environment `sim` with its resolved value.
pub fn write_config(
    dir: &Path,
    loaded: &Loaded,
    facts: &[(&str, String)],
    sim: &dyn vispred_core::Environment,
    used: &Used<'_>,
) -> Result<(), Exit> {
    let mut run = loaded.clone();
    let mut flag = |key: &str, flag: &'static str, value: String| -> Result<(), Exit> {
        let k = crate::config::keys::find(key).expect("experiment keys are listed");
        if k.get(&run.settings) != value {
            run.settings.set_given(k, &value).map_err(|e| Exit::input(format!("{flag} {value}: {e}")))?;
            run.entries.push(Entry { key: key.into(), value, toml_type: None, origin: Origin::Flag(flag) });
        }
        Ok(())
    };
    flag("experiment.num_tasks", "--num-tasks", used.num_tasks.map_or("env".into(), |n| n.to_string()))?;
    if let Some(p) = used.proposer {
        flag("experiment.proposer", "--proposer", p.into())?;
    }
    let p = used.perception;
    if p.perception != "truth" {
        flag("experiment.perception", "--perception", p.perception.clone())?;
    }
    if let Some(v) = &p.vlm {
        flag("experiment.vlm", "--vlm", v.to_string())?;
    }
    if let Some(profile) = &p.perception_profile {
        let kept = match vispred_perception::sim::PRESETS.iter().any(|(n, _)| n == profile) {
            true => profile.clone(),
            false => {
                let copy = dir.join(PROFILE_COPY);
                let same = |a: &Path, b: &Path| std::fs::canonicalize(a).ok() == std::fs::canonicalize(b).ok();
                // Resuming with the run's own config names the copy itself.
                if !same(Path::new(profile), &copy) {
                    std::fs::copy(profile, &copy)
                        .map_err(|e| Exit::input(format!("--perception-profile {profile}: cannot copy it: {e}")))?;
                }
                PROFILE_COPY.to_string()
            }
        };
        flag("experiment.perception_profile", "--perception-profile", kept)?;
    }
    for s in sim.describe().settings {
        if run.env.get(&s.key).is_none() {
            run.env.set(&s.key, &s.value).map_err(Exit::error)?;
        }
    }
    let mut facts = facts.to_vec();
    if let Some(rate) = p.error_rate {
        facts.push(("error_rate", format!("{rate} (--error-rate: not a setting, give it again)")));
    }
    write_atomic(&dir.join("config.toml"), &crate::config::resolved_toml(&run, &facts))
}

/// [`make_run_dir`] for `eval` (which has `--force` and no `--resume`) of `approach`.
pub fn make_eval_dir(dir: &Path, args: &crate::cli::EvalArgs, approach: &str) -> Result<(), Exit> {
    let this = RunFacts {
        command: "eval".into(),
        env: args.env.clone(),
        approach: approach.into(),
        seed: args.seed.to_string(),
    };
    make_run_dir(dir, Reuse::from_flags(false, args.force), &this)
}

/// Removes what an earlier run wrote into `dir` (`RUN_OUTPUTS`), nothing else.
fn remove_outputs(dir: &Path) -> Result<(), Exit> {
    for name in RUN_OUTPUTS {
        let path = dir.join(name);
        let Ok(meta) = std::fs::symlink_metadata(&path) else { continue };
        let removed = if meta.is_dir() { std::fs::remove_dir_all(&path) } else { std::fs::remove_file(&path) };
        removed.map_err(|e| Exit::input(format!("--force: cannot remove {}: {e}", path.display())))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("vispred-run-dir-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    fn facts(env: &str) -> RunFacts {
        RunFacts { command: "learn".into(), env: env.into(), approach: "ours".into(), seed: "1".into() }
    }

    #[test]
    fn a_run_is_refused_resumed_only_as_itself_and_replaced_with_force() {
        let d = scratch("reuse");
        claim(&d, Reuse::Refuse, &facts("blocks")).unwrap();
        std::fs::write(d.join("config.toml"), "# command: learn\n# env: blocks\n# approach: ours\n# seed: 1\n")
            .unwrap();
        std::fs::write(d.join("results.json"), r#"{"solved": 3, "num_tasks": 4}"#).unwrap();
        std::fs::write(d.join("notes.txt"), "mine").unwrap();
        let e = claim(&d, Reuse::Refuse, &facts("blocks")).unwrap_err().message;
        assert!(
            e.contains("holds a blocks learn run (approach ours, seed 1); finished: 3/4") && e.contains("--force"),
            "{e}"
        );
        let e = claim(&d, Reuse::Resume, &facts("cover")).unwrap_err().message;
        assert!(e.contains("is a blocks learn run (approach ours, seed 1), not a cover learn run"), "{e}");
        claim(&d, Reuse::Resume, &facts("blocks")).unwrap();
        assert!(d.join("results.json").is_file());
        claim(&d, Reuse::Force, &facts("cover")).unwrap();
        assert!(!d.join("results.json").exists() && !d.join("config.toml").exists());
        assert!(d.join("notes.txt").is_file(), "--force removes only what a run writes");
    }

    #[test]
    fn a_sweep_cells_lock_and_a_failed_attempt_are_no_run() {
        let d = scratch("sweep");
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join(".lock"), "").unwrap();
        std::fs::write(d.join("log.txt"), "$ vispred learn\n").unwrap();
        std::fs::write(d.join("config.toml"), "# env: cover\n").unwrap();
        claim(&d, Reuse::Refuse, &facts("cover")).unwrap();
    }
}
