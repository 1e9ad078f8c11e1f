//! `vispred sweep`: the environment × approach × seed grid of an experiment, each cell one
//! `vispred learn` child process (its own run directory and log), on a local pool of workers;
//! finished runs go into the results database, one transaction each. A cell whose key (the
//! hash of its resolved configuration) is in the database is skipped, so a repeated or
//! interrupted sweep does only what is left; an interrupted cell resumes from its checkpoint.

use std::collections::VecDeque;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::Instant;

use crate::cli::SweepArgs;
use crate::config::{self, Experiment, Loaded};
use crate::exit::Exit;
use crate::results::{Db, RunRecord};

mod board;
mod lock;
mod slurm;

/// One cell of the grid.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Cell {
    pub env: String,
    /// Whether `env` is an external world (`[env] command` in the config): its cells run
    /// `learn` without `--env`, so that the command comes from the config.
    pub external: bool,
    pub approach: String,
    pub seed: u64,
    /// The hash of the cell's resolved configuration.
    pub key: String,
    pub dir: PathBuf,
}

/// The grid of `args`: the config's experiment, with `--envs`, `--approaches`, `--seeds`
/// overriding it.
fn grid(args: &SweepArgs) -> Result<(Experiment, Vec<Cell>), Exit> {
    let base = config::load(args.config.as_deref(), &args.set, None)?;
    let mut x = base.settings.experiment.clone();
    let split = |s: &str| s.split(',').map(|v| v.trim().to_string()).filter(|v| !v.is_empty()).collect::<Vec<_>>();
    // An external world (`[env] command = "..."`) is the grid's one environment, named as it
    // describes itself.
    let external = base.env.get(super::world::COMMAND_KEY).is_some();
    if external {
        if args.envs.is_some() {
            return Err(Exit::input(
                "--envs names built-in worlds, and this config runs an external one (`[env] command`)",
            ));
        }
        let mut probe_config = base.clone();
        let (_, cmd) = super::world::which("", None, &mut probe_config)?;
        let cmd = cmd.unwrap_or_default();
        x.envs = vec![super::world::World::open("", Some(&cmd), &base.env, None)?.name()];
    }
    if let Some(e) = &args.envs {
        x.envs = split(e);
        if let Some(bad) = x.envs.iter().find(|e| !vispred_sim::ENV_NAMES.contains(&e.as_str())) {
            let hint = config::keys::did_you_mean(bad, vispred_sim::ENV_NAMES);
            return Err(Exit::input(format!(
                "--envs: unknown environment `{bad}`{hint} (one of {})",
                vispred_sim::ENV_NAMES.join(", ")
            )));
        }
    }
    if let Some(a) = &args.approaches {
        x.approaches = split(a);
        if let Some(bad) = x.approaches.iter().find(|a| !config::APPROACHES.contains(&a.as_str())) {
            let hint = config::keys::did_you_mean(bad, config::APPROACHES);
            return Err(Exit::input(format!(
                "--approaches: unknown approach `{bad}`{hint} (one of {})",
                config::APPROACHES.join(", ")
            )));
        }
    }
    if let Some(s) = &args.seeds {
        x.seeds = parse_seeds(s)?;
    }
    let mut cells = Vec::new();
    for env in &x.envs {
        // Each environment's own `[env.NAME]` table applies to its cells.
        let loaded = config::load(args.config.as_deref(), &args.set, Some(env))?;
        for approach in &x.approaches {
            for &seed in &x.seeds {
                let key = cell_key(&loaded, env, approach, seed);
                let dir = args.runs.join(format!("{env}-{approach}-s{seed}-{}", &key[..8]));
                cells.push(Cell { env: env.clone(), external, approach: approach.clone(), seed, key, dir });
            }
        }
    }
    Ok((x, cells))
}

/// `1..5`, `1,2,7` or `3`.
pub fn parse_seeds(s: &str) -> Result<Vec<u64>, Exit> {
    let bad = || Exit::input(format!("--seeds {s}: expected a range `1..5`, a list `1,2,7` or one seed"));
    if let Some((a, b)) = s.split_once("..") {
        let (a, b): (u64, u64) = (a.trim().parse().map_err(|_| bad())?, b.trim().parse().map_err(|_| bad())?);
        if a > b {
            return Err(bad());
        }
        return Ok((a..=b).collect());
    }
    s.split(',').map(|v| v.trim().parse::<u64>().map_err(|_| bad())).collect()
}

/// The hash of what decides a cell's result: its environment, approach and seed, and every
/// setting that applies to it (the grid's own lists excepted).
pub fn cell_key(loaded: &Loaded, env: &str, approach: &str, seed: u64) -> String {
    let mut last: Vec<(&str, &str)> = Vec::new();
    for e in &loaded.entries {
        if matches!(e.key.as_str(), "experiment.envs" | "experiment.approaches" | "experiment.seeds") {
            continue;
        }
        last.retain(|(k, _)| *k != e.key);
        last.push((&e.key, &e.value));
    }
    last.sort();
    let mut text = format!("vispred run\nenv={env}\napproach={approach}\nseed={seed}\n");
    for (k, v) in last {
        let _ = writeln!(text, "{k}={v}");
    }
    blake3::hash(text.as_bytes()).to_hex()[..16].to_string()
}

/// The `vispred learn` arguments of a cell.
fn learn_args(args: &SweepArgs, x: &Experiment, cell: &Cell) -> Vec<String> {
    let mut a: Vec<String> = vec!["learn".into()];
    if !cell.external {
        a.extend(["--env".into(), cell.env.clone()]);
    }
    a.extend(["--approach".into(), cell.approach.clone(), "--seed".into(), cell.seed.to_string()]);
    a.extend(["--out".into(), cell.dir.display().to_string()]);
    if let Some(c) = &args.config {
        a.extend(["--config".into(), c.display().to_string()]);
    }
    for s in &args.set {
        a.extend(["--set".into(), s.clone()]);
    }
    a.extend(["--proposer".into(), x.proposer.clone(), "--perception".into(), x.perception.clone()]);
    if x.perception == "sim" {
        a.extend(["--perception-profile".into(), x.perception_profile.clone()]);
    }
    if let Some(v) = &x.vlm {
        a.extend(["--vlm".into(), v.clone()]);
    }
    // The cell's directory is the sweep's: an interrupted run continues, anything else in
    // it (a failed attempt) is replaced.
    if cell.dir.join("checkpoint.json").is_file() && !cell.dir.join("results.json").is_file() {
        a.push("--resume".into());
    } else {
        a.push("--force".into());
    }
    a
}

pub fn run(args: &SweepArgs) -> Result<u8, Exit> {
    let (x, mut cells) = grid(args)?;
    if let Some(n) = args.cell {
        cells = vec![only_cell(cells, n)?];
    }
    // A dry run writes nothing: no database is made, no finished run stored.
    let mut db = match args.dry_run {
        true if !args.db.exists() => None,
        true => Some(Db::open_existing(&args.db)?),
        false => Some(Db::open(&args.db)?),
    };
    let (todo, todo_index) = pending(db.as_mut(), &cells, !args.dry_run)?;
    if args.backend == "slurm" && args.cell.is_none() {
        println!(
            "sweep: {} cells, {} done, {} to submit to Slurm; results in {}",
            cells.len(),
            cells.len() - todo.len(),
            todo.len(),
            args.db.display()
        );
        return slurm::submit(args, &todo_index);
    }
    let total = todo.len();
    println!(
        "sweep: {} cells ({} environments × {} approaches × {} seeds), {} done, {total} to run on {} worker(s); results in {}",
        cells.len(),
        x.envs.len(),
        x.approaches.len(),
        x.seeds.len(),
        cells.len() - total,
        args.workers,
        args.db.display()
    );
    if args.dry_run {
        for c in &todo {
            println!("vispred {}", learn_args(args, &x, c).join(" "));
        }
        return Ok(0);
    }
    let Some(db) = db else { unreachable!("only a dry run has no database") };
    let exe = std::env::current_exe().map_err(|e| Exit::input(format!("cannot find the vispred binary: {e}")))?;
    let ended = run_local(args, &x, &exe, todo, db);
    if !ended.elsewhere.is_empty() {
        println!(
            "sweep: {} run(s) were running in another sweep and were left to it: {}",
            ended.elsewhere.len(),
            ended.elsewhere.join(", ")
        );
    }
    if ended.failed.is_empty() {
        println!("sweep: done; `vispred report --db {}` prints the tables", args.db.display());
        Ok(0)
    } else {
        Err(Exit {
            code: 1,
            message: format!(
                "sweep: {} run(s) failed (see their log.txt): {}",
                ended.failed.len(),
                ended.failed.join(", ")
            ),
        })
    }
}

/// `--cell N`: the grid's cell `n` alone.
fn only_cell(mut cells: Vec<Cell>, n: usize) -> Result<Cell, Exit> {
    if n >= cells.len() {
        return Err(Exit::input(format!("--cell {n}: the grid has {} cells (0..{})", cells.len(), cells.len())));
    }
    Ok(cells.swap_remove(n))
}

/// The cells still to run, and their indices in the grid. A cell that finished but was not
/// stored (the sweep stopped in between) counts as done, and with `store` is stored now.
fn pending(mut db: Option<&mut Db>, cells: &[Cell], store: bool) -> Result<(VecDeque<Cell>, Vec<usize>), Exit> {
    let mut todo = VecDeque::new();
    let mut todo_index = Vec::new();
    for (i, c) in cells.iter().enumerate() {
        if let Some(db) = db.as_deref_mut()
            && db.has(&c.key)?
        {
            continue;
        }
        if c.dir.join("results.json").is_file() && c.dir.join("config.toml").is_file() {
            if let Some(db) = db.as_deref_mut().filter(|_| store) {
                db.insert(&RunRecord::from_dir(&c.dir, &c.key)?)?;
            }
            continue;
        }
        todo.push_back(c.clone());
        todo_index.push(i);
    }
    Ok((todo, todo_index))
}

/// The runs a local sweep could not finish, by name.
struct Ended {
    failed: Vec<String>,
    /// Running in another sweep, left to it.
    elsewhere: Vec<String>,
}

/// What the local workers share: the queue of cells, the database and the board.
struct Workers<'a> {
    args: &'a SweepArgs,
    x: &'a Experiment,
    exe: &'a Path,
    queue: Mutex<VecDeque<Cell>>,
    db: Mutex<Db>,
    failed: Mutex<Vec<String>>,
    elsewhere: Mutex<Vec<String>>,
    board: board::Board,
    t0: Instant,
}

/// Runs `todo` on `--workers` threads, each taking the next cell from the queue.
fn run_local(args: &SweepArgs, x: &Experiment, exe: &Path, todo: VecDeque<Cell>, db: Db) -> Ended {
    let total = todo.len();
    let (queue, db) = (Mutex::new(todo), Mutex::new(db));
    let (failed, elsewhere) = (Mutex::new(Vec::new()), Mutex::new(Vec::new()));
    let workers = args.workers.clamp(1, total.max(1));
    let board = board::Board::new(total, workers);
    let pool = Workers { args, x, exe, queue, db, failed, elsewhere, board, t0: Instant::now() };
    let running = std::sync::atomic::AtomicUsize::new(workers);
    std::thread::scope(|s| {
        // Moves the board's clocks and log lines between runs' ends.
        s.spawn(|| {
            while running.load(std::sync::atomic::Ordering::Relaxed) > 0 {
                std::thread::sleep(std::time::Duration::from_millis(250));
                pool.board.tick();
            }
        });
        for worker in 0..workers {
            let (pool, running) = (&pool, &running);
            s.spawn(move || {
                pool.work(worker);
                running.fetch_sub(1, std::sync::atomic::Ordering::Relaxed);
            });
        }
    });
    pool.board.clear();
    let inner = |m: Mutex<Vec<String>>| m.into_inner().unwrap_or_else(|e| e.into_inner());
    Ended { failed: inner(pool.failed), elsewhere: inner(pool.elsewhere) }
}

impl Workers<'_> {
    /// One worker's loop: cells from the queue until it is empty.
    fn work(&self, worker: usize) {
        loop {
            // The queue's lock is let go before the cell runs.
            let Some(cell) = self.queue.lock().unwrap_or_else(|e| e.into_inner()).pop_front() else { break };
            self.run_one(worker, &cell);
        }
    }

    /// Runs `cell` on `worker`, with its start and end on the board.
    fn run_one(&self, worker: usize, cell: &Cell) {
        let what = format!("{} {} seed {}", cell.env, cell.approach, cell.seed);
        self.board.start(worker, &what, &cell.dir.join("log.txt"));
        let started = Instant::now();
        let outcome = claim_and_run(self.exe, self.args, self.x, cell, &self.db);
        match outcome {
            Ok(Claimed::Elsewhere) => {
                self.elsewhere.lock().unwrap_or_else(|e| e.into_inner()).push(what.clone());
                self.board.finish(worker, true, &format!("worker {worker}: {what}: running in another sweep"))
            }
            Ok(Claimed::Stored) => {
                self.board.finish(worker, true, &format!("worker {worker}: {what}: done by another sweep"))
            }
            Ok(Claimed::Ran(rate)) => self.board.finish(
                worker,
                true,
                &format!(
                    "worker {worker}: {what}: {:.1}% in {:.1} s (elapsed {:.0} s)",
                    100.0 * rate,
                    started.elapsed().as_secs_f64(),
                    self.t0.elapsed().as_secs_f64()
                ),
            ),
            Err(e) => {
                self.failed.lock().unwrap_or_else(|e| e.into_inner()).push(what.clone());
                self.board.finish(worker, false, &format!("worker {worker}: {what}: FAILED: {}", e.message))
            }
        };
    }
}

/// What became of a cell a worker took.
enum Claimed {
    /// Another process holds the cell's run directory.
    Elsewhere,
    /// Another sweep finished it since the grid was read; it is in the database now.
    Stored,
    /// It ran here, with this success rate.
    Ran(f64),
}

/// Claims `cell`'s run directory, then runs it unless another sweep has finished it in the
/// meantime, and stores its record. The claim is held until the record is stored.
fn claim_and_run(exe: &Path, args: &SweepArgs, x: &Experiment, cell: &Cell, db: &Mutex<Db>) -> Result<Claimed, Exit> {
    let Some(_claim) = lock::CellLock::try_claim(&cell.dir)? else { return Ok(Claimed::Elsewhere) };
    let db = || db.lock().unwrap_or_else(|e| e.into_inner());
    if db().has(&cell.key)? {
        return Ok(Claimed::Stored);
    }
    if !(cell.dir.join("results.json").is_file() && cell.dir.join("config.toml").is_file()) {
        run_cell(exe, &learn_args(args, x, cell), &cell.dir)?;
    }
    let record = RunRecord::from_dir(&cell.dir, &cell.key)?;
    db().insert(&record)?;
    Ok(Claimed::Ran(record.results["success_rate"].as_f64().unwrap_or(0.0)))
}

/// Runs `vispred ARGS` with its output in `dir/log.txt`.
fn run_cell(exe: &Path, args: &[String], dir: &Path) -> Result<(), Exit> {
    std::fs::create_dir_all(dir).map_err(|e| Exit::input(format!("cannot create {}: {e}", dir.display())))?;
    let log_path = dir.join("log.txt");
    // Appended to: a resumed run's log keeps what the interrupted one wrote.
    let mut log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log_path)
        .map_err(|e| Exit::input(format!("cannot write {}: {e}", log_path.display())))?;
    let _ = std::io::Write::write_all(&mut log, format!("$ vispred {}\n", args.join(" ")).as_bytes());
    let err = log.try_clone().map_err(|e| Exit::input(format!("{}: {e}", log_path.display())))?;
    let status = Command::new(exe)
        .args(args)
        .stdin(Stdio::null())
        .stdout(log)
        .stderr(err)
        .status()
        .map_err(|e| Exit::input(format!("cannot run {}: {e}", exe.display())))?;
    if status.success() {
        Ok(())
    } else {
        let tail = std::fs::read_to_string(&log_path).unwrap_or_default();
        let last = tail.lines().last().unwrap_or("no output").to_string();
        Err(Exit::input(format!("exit {}: {last}", status.code().map_or("by signal".into(), |c| c.to_string()))))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_parse_as_ranges_lists_and_single_seeds() {
        assert_eq!(parse_seeds("1..5").unwrap(), vec![1, 2, 3, 4, 5]);
        assert_eq!(parse_seeds("1, 2,7").unwrap(), vec![1, 2, 7]);
        assert_eq!(parse_seeds("3").unwrap(), vec![3]);
        assert!(parse_seeds("5..1").is_err() && parse_seeds("a").is_err());
    }

    #[test]
    fn a_cell_key_follows_the_settings_that_change_its_result() {
        let load =
            |set: &[&str]| config::load(None, &set.iter().map(|s| s.to_string()).collect::<Vec<_>>(), None).unwrap();
        let a = cell_key(&load(&["plan.budget=4"]), "cover", "ours", 1);
        assert_eq!(a, cell_key(&load(&["plan.budget=4", "experiment.seeds=[1,2]"]), "cover", "ours", 1));
        assert_ne!(a, cell_key(&load(&["plan.budget=5"]), "cover", "ours", 1));
        assert_ne!(a, cell_key(&load(&["plan.budget=4"]), "cover", "ours", 2));
        assert_ne!(a, cell_key(&load(&["plan.budget=4", "experiment.num_tasks=3"]), "cover", "ours", 1));
    }
}
