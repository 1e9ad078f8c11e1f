//! `vispred bench growth`: how the cost of learning grows with the number of training tasks
//! and with the objects per training task. Each run is a whole `vispred learn` process (one at
//! a time, so runs do not share cores), read back from its `results.json` and
//! `learning_curve.json`; the tables go into the `bench:growth` section of
//! `docs/benchmarks.md` (`growth_table.rs`) and a log-log plot per environment beside it
//! (`growth_plot.rs`).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;
use vispred_core::Split;
use vispred_core::input::{Cap, read_text};

use super::growth_plot;
use super::growth_table::{self, EnvGrowth};
use super::report::write_section;
use crate::cli::BenchGrowthArgs;
use crate::cmd::setup::make_env;
use crate::exit::Exit;

/// Which size a point varies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Axis {
    Tasks,
    Objects,
}

/// One point of an axis: the size it stands for and the settings that make it.
#[derive(Clone, Debug)]
pub(super) struct Point {
    pub axis: Axis,
    /// The row's label: `2×` or `6–8`.
    pub label: String,
    pub tasks: usize,
    /// The allowed objects per training task.
    pub objects: Vec<usize>,
    /// What the fit takes as the size: training tasks, or the mean objects per task.
    pub size: f64,
    /// Settings this point adds to --set; none where it is the environment's default, so
    /// that the default point of both axes is one run.
    pub extra: Vec<String>,
}

/// What one finished run cost.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Measured {
    /// `learning.wall_s`: exploration, proposal, selection and HLA learning, no test tasks.
    pub learn_s: f64,
    /// `learning.selection_s`, the seconds spent selecting, where the run records it (NaN
    /// where not).
    pub selection_s: f64,
    /// Sets the selection's subset search scored, summed over the run's selections: what
    /// stands for selection's cost where no selection time is recorded.
    pub score_evals: f64,
    pub interactions: f64,
    pub iterations: f64,
}

/// How one run ended.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Outcome {
    Done(Measured),
    /// Stopped after this many seconds, still learning; how far it had got (empty if no
    /// iteration had finished).
    TimedOut(f64, String),
    /// The process failed: its last line of standard error.
    Failed(String),
}

/// One environment's defaults under --set: training tasks, objects per training task, and
/// the key that sets the number of training tasks.
struct Defaults {
    tasks: usize,
    objects: Option<Vec<usize>>,
    tasks_key: &'static str,
}

fn defaults(env: &str, set: &[String]) -> Result<Defaults, Exit> {
    let loaded = crate::config::load(None, set, Some(env))?;
    let sim = make_env(env, &loaded.env).map_err(|e| loaded.locate(e))?;
    let settings = sim.describe().settings;
    let objects = settings.iter().find(|s| s.key == "env.train_objects").and_then(|s| parse_counts(&s.value));
    // `learn.train_tasks`, when given, wins over the environment's count, so it is the one
    // to scale then.
    Ok(match loaded.settings.train_tasks {
        Some(n) => Defaults { tasks: n, objects, tasks_key: "learn.train_tasks" },
        None => Defaults { tasks: sim.default_num_tasks(Split::Train), objects, tasks_key: "env.num_train_tasks" },
    })
}

/// `[3, 4]` as the environment prints its counts.
fn parse_counts(text: &str) -> Option<Vec<usize>> {
    let inner = text.trim().strip_prefix('[')?.strip_suffix(']')?;
    inner.split(',').map(|v| v.trim().parse().ok()).collect()
}

/// `3–4` for a run of counts, `3, 5` otherwise.
pub(super) fn counts_text(counts: &[usize]) -> String {
    let run = counts.windows(2).all(|w| w[1] == w[0] + 1);
    match (counts.first(), counts.last()) {
        (Some(a), Some(b)) if a == b => a.to_string(),
        (Some(a), Some(b)) if run => format!("{a}–{b}"),
        _ => counts.iter().map(|c| c.to_string()).collect::<Vec<_>>().join(", "),
    }
}

/// The points of `env`: the task axis at each scale, then the object axis if --objects gives
/// one for it.
fn points(args: &BenchGrowthArgs, env: &str, d: &Defaults) -> Result<Vec<Point>, Exit> {
    let objects = d.objects.clone().unwrap_or_default();
    let mut scales = args.scales.clone();
    scales.sort_unstable();
    scales.dedup();
    let mut out: Vec<Point> = scales
        .iter()
        .map(|&k| {
            let tasks = d.tasks * k as usize;
            let extra = if k == 1 { Vec::new() } else { vec![format!("{}={tasks}", d.tasks_key)] };
            Point {
                axis: Axis::Tasks,
                label: format!("{k}×"),
                tasks,
                objects: objects.clone(),
                size: tasks as f64,
                extra,
            }
        })
        .collect();
    let Some(axis) = args.objects.iter().find(|a| a.env == env) else { return Ok(out) };
    if d.objects.is_none() {
        return Err(Exit::input(format!("--objects {env}:...: {env} has no env.train_objects setting")));
    }
    let mut ranges = axis.ranges.clone();
    ranges.sort_by_key(|r| r.0 + r.1);
    ranges.dedup();
    for (lo, hi) in ranges {
        let counts: Vec<usize> = (lo..=hi).collect();
        let extra = if counts == objects {
            Vec::new()
        } else {
            let list = counts.iter().map(|c| c.to_string()).collect::<Vec<_>>().join(",");
            vec![format!("env.train_objects=[{list}]")]
        };
        let size = (lo + hi) as f64 / 2.0;
        out.push(Point {
            axis: Axis::Objects,
            label: counts_text(&counts),
            tasks: d.tasks,
            objects: counts,
            size,
            extra,
        });
    }
    Ok(out)
}

/// The run directory's name for a point and seed.
fn run_name(env: &str, p: &Point, seed: u64) -> String {
    match (p.axis, p.extra.is_empty()) {
        (_, true) => format!("{env}-default-s{seed}"),
        (Axis::Tasks, false) => format!("{env}-tasks{}-s{seed}", p.tasks),
        (Axis::Objects, false) => {
            format!("{env}-objects{}-{}-s{seed}", p.objects[0], p.objects[p.objects.len() - 1])
        }
    }
}

/// One `vispred learn` of `env` at point `p`, stopped after --run-timeout.
fn one(args: &BenchGrowthArgs, exe: &Path, env: &str, p: &Point, seed: u64) -> Result<Outcome, Exit> {
    let name = run_name(env, p, seed);
    let out = args.runs.join(&name);
    let _ = std::fs::remove_dir_all(&out);
    let log_path = args.runs.join(format!("{name}.log"));
    let log = std::fs::File::create(&log_path)
        .map_err(|e| Exit::input(format!("cannot create {}: {e}", log_path.display())))?;
    let err_log = log.try_clone().map_err(|e| Exit::input(format!("{}: {e}", log_path.display())))?;
    let mut cmd = Command::new(exe);
    // One test task: only learning is measured, and the process should end soon after it.
    cmd.args(["learn", "--env", env, "--approach", "ours", "--num-tasks", "1", "--seed", &seed.to_string(), "--out"])
        .arg(&out);
    for s in args.set.iter().chain(&p.extra) {
        cmd.args(["--set", s]);
    }
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(log)
        .stderr(err_log)
        .spawn()
        .map_err(|e| Exit::input(format!("cannot run {}: {e}", exe.display())))?;
    let t0 = Instant::now();
    let limit = Duration::from_secs_f64(args.run_timeout);
    let status = loop {
        if let Some(status) = child.try_wait().map_err(|e| Exit::input(format!("waiting for learn: {e}")))? {
            break status;
        }
        if t0.elapsed() >= limit {
            let _ = child.kill();
            let _ = child.wait();
            return Ok(Outcome::TimedOut(args.run_timeout, progress(&out)));
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    if !status.success() {
        let text = read_text(&log_path, Cap::JSON).unwrap_or_default();
        let last = text.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("no output").trim();
        return Ok(Outcome::Failed(format!("{status}: {}", vispred_core::text::for_message(last, 200))));
    }
    measured(&out, p.tasks).map(Outcome::Done)
}

/// How far a stopped run had got, from the learning curve in its checkpoint.
fn progress(dir: &Path) -> String {
    let text = read_text(&dir.join("checkpoint.json"), Cap::JSON).unwrap_or_default();
    let last = serde_json::from_str::<Value>(&text).ok().and_then(|c| c["curve"].as_array()?.last().cloned());
    let Some(it) = last else { return String::new() };
    format!(
        "{} iterations done, training solve rate {:.0} %, {} interactions",
        it["iteration"].as_u64().map_or(0, |i| i + 1),
        100.0 * it["solve_rate"].as_f64().unwrap_or(0.0),
        it["interactions"]
    )
}

/// The 1-minute load average (`/proc/loadavg`), where the system has one.
fn load_average() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg").ok()?.split_whitespace().next()?.parse().ok()
}

/// A finished run's cost, from its `results.json` and `learning_curve.json`.
fn measured(dir: &Path, tasks: usize) -> Result<Measured, Exit> {
    let json = |name: &str| -> Result<Value, Exit> {
        let path = dir.join(name);
        let text = read_text(&path, Cap::JSON)?;
        serde_json::from_str(&text).map_err(|e| Exit::input(format!("{}: not JSON: {e}", path.display())))
    };
    let l = json("results.json")?["learning"].clone();
    if l["train_tasks"].as_u64() != Some(tasks as u64) {
        return Err(Exit::input(format!(
            "{}: learned on {} training tasks, not the {tasks} asked for",
            dir.display(),
            l["train_tasks"]
        )));
    }
    let curve = json("learning_curve.json")?;
    // Iterations without a selection (the first exploration) carry no score kind.
    let score_evals = curve
        .as_array()
        .map(|its| {
            its.iter().filter(|it| !it["score_kind"].is_null()).filter_map(|it| it["score_evals"].as_f64()).sum()
        })
        .unwrap_or(0.0);
    Ok(Measured {
        learn_s: l["wall_s"].as_f64().unwrap_or(f64::NAN),
        selection_s: l["selection_s"].as_f64().unwrap_or(f64::NAN),
        score_evals,
        interactions: l["interactions"].as_f64().unwrap_or(0.0),
        iterations: l["iterations"].as_f64().unwrap_or(0.0),
    })
}

fn check_envs(args: &BenchGrowthArgs) -> Result<(), Exit> {
    for e in &args.envs {
        if !crate::config::ENVS.contains(&e.as_str()) {
            return Err(Exit::input(format!(
                "--envs: unknown environment `{e}` (one of {})",
                crate::config::ENVS.join(", ")
            )));
        }
    }
    Ok(())
}

/// Runs `env`'s points seed by seed. Once a run times out, the rest of its axis is not run:
/// larger points would take longer still.
fn measure_env(
    args: &BenchGrowthArgs,
    exe: &Path,
    env: &str,
    seeds: &[u64],
    cache: &mut HashMap<String, Outcome>,
    loads: &mut Vec<f64>,
) -> Result<EnvGrowth, Exit> {
    let d = defaults(env, &args.set)?;
    let points = points(args, env, &d)?;
    let mut runs = vec![Vec::new(); points.len()];
    let mut stopped: Vec<Axis> = Vec::new();
    for (i, p) in points.iter().enumerate() {
        for &seed in seeds {
            if stopped.contains(&p.axis) {
                break;
            }
            let key = format!("{env} {:?} {seed}", p.extra);
            let outcome = match cache.get(&key) {
                Some(o) => o.clone(),
                None => {
                    loads.extend(load_average());
                    one(args, exe, env, p, seed)?
                }
            };
            println!("{env} {:?} {} seed {seed}: {}", p.axis, p.label, growth_table::outcome_text(&outcome));
            if matches!(outcome, Outcome::TimedOut(..)) {
                stopped.push(p.axis);
            }
            cache.insert(key, outcome.clone());
            runs[i].push((seed, outcome));
        }
    }
    Ok(EnvGrowth { env: env.to_string(), seeds: seeds.to_vec(), points, runs })
}

/// Where the figures go: `figures/` beside the report.
fn figures_dir(out: &Path) -> PathBuf {
    out.parent().unwrap_or(Path::new("")).join("figures")
}

pub fn run(args: &BenchGrowthArgs) -> Result<u8, Exit> {
    check_envs(args)?;
    let seeds = super::super::sweep::parse_seeds(&args.seeds)?;
    let exe = std::env::current_exe().map_err(|e| Exit::input(format!("cannot find the vispred binary: {e}")))?;
    std::fs::create_dir_all(&args.runs)
        .map_err(|e| Exit::input(format!("cannot create {}: {e}", args.runs.display())))?;
    let figures = figures_dir(&args.out);
    std::fs::create_dir_all(&figures).map_err(|e| Exit::input(format!("cannot create {}: {e}", figures.display())))?;
    let (mut cache, mut loads) = (HashMap::new(), Vec::new());
    let mut envs = Vec::new();
    for env in &args.envs {
        let g = measure_env(args, &exe, env, &seeds, &mut cache, &mut loads)?;
        growth_plot::save(&figures.join(format!("growth-{env}.png")), &g)?;
        envs.push(g);
    }
    let body = growth_table::section(&envs, args, &seeds, &loads);
    print!("{body}");
    write_section(&args.out, "growth", &body)?;
    println!("bench: wrote the growth section of {} and its figures in {}", args.out.display(), figures.display());
    Ok(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_read_and_print() {
        assert_eq!(parse_counts("[3, 4]"), Some(vec![3, 4]));
        assert_eq!(parse_counts("[10]"), Some(vec![10]));
        assert_eq!(parse_counts("3, 4"), None);
        assert_eq!(counts_text(&[6, 7, 8]), "6–8");
        assert_eq!(counts_text(&[4]), "4");
        assert_eq!(counts_text(&[1, 3]), "1, 3");
    }
}
