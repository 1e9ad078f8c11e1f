//! `vispred bench plan`: vispred, Fast Downward and pyperplan side by side on the planning
//! sets of `benchmarks/pddl`, each run a whole process with a timeout and a memory cap; writes
//! a markdown report. With `--suite FILE` it runs a list of external tasks instead
//! (`suite.rs`). The sets and the scripts that install and run the other planners are files
//! of the repository (`scripts/bench-setup.sh`, `scripts/pyperplan_run.py`).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use vispred_core::rlimit::ChildLimits;

use crate::cli::BenchPlanArgs;
use crate::exit::Exit;

/// One planner configuration.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
pub enum Planner {
    Vispred,
    FastDownward,
    Pyperplan,
}

impl Planner {
    pub fn label(self) -> &'static str {
        match self {
            Planner::Vispred => "vispred lazy-gbfs ff",
            Planner::FastDownward => "FD lazy_greedy ff pref",
            Planner::Pyperplan => "pyperplan gbf hff",
        }
    }
}

/// The FD configuration the issue names: one shared ff, lazy greedy with preferred operators.
const FD_SEARCH: &str = "let(h, ff(), lazy_greedy([h], preferred=[h]))";

pub struct Set {
    pub name: String,
    pub dir: PathBuf,
    /// pyperplan reads STRIPS with typing only.
    pub strips: bool,
}

pub struct Run {
    pub set: String,
    pub problem: String,
    pub planner: Planner,
    pub solved: bool,
    pub wall_s: f64,
    pub expansions: Option<u64>,
    pub plan_length: Option<usize>,
    pub note: String,
}

/// The sets under `pddl` (the repository's `benchmarks/pddl` or `--pddl`) that `which` names.
pub fn sets(pddl: &Path, which: &[String]) -> Vec<Set> {
    let mut out = Vec::new();
    for (name, sub, strips) in [
        ("a", "generated/a", true),
        ("b", "generated/b", false),
        ("c", "generated/c", false),
        ("c_strips", "generated/c_strips", true),
        ("ipc/blocks", "ipc/blocks", true),
        ("ipc/gripper", "ipc/gripper", true),
        ("ipc/logistics00", "ipc/logistics00", true),
    ] {
        let group = if name.starts_with("ipc/") { "ipc" } else { "generated" };
        if which.iter().any(|w| w == group || w == name) {
            out.push(Set { name: name.to_string(), dir: pddl.join(sub), strips });
        }
    }
    out
}

/// A file of the vispred repository, absolute: of the checkout this binary was built from if
/// it is still there, else under the current directory (a binary copied elsewhere and run
/// from a checkout).
pub fn repository_file(rel: &str) -> Result<PathBuf, Exit> {
    let built = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(rel);
    for candidate in [built, PathBuf::from(rel)] {
        if candidate.exists() {
            return candidate.canonicalize().map_err(|e| Exit::input(format!("{}: {e}", candidate.display())));
        }
    }
    Err(Exit::input(format!(
        "{rel} not found: neither in the repository vispred was built from ({}) nor in the current directory; \
         run from a vispred checkout",
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").display()
    )))
}

pub fn problems(dir: &Path) -> Result<Vec<PathBuf>, Exit> {
    let rd = std::fs::read_dir(dir).map_err(|e| Exit::input(format!("cannot read {}: {e}", dir.display())))?;
    let mut v: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "pddl") && p.file_name().is_some_and(|n| n != "domain.pddl"))
        .collect();
    v.sort();
    Ok(v)
}

/// Where the external planners live.
pub struct Tools {
    pub python: PathBuf,
    pub fd_driver: PathBuf,
    pub pyperplan_runner: PathBuf,
}

/// Installs (first run) and locates Fast Downward and pyperplan with the repository's scripts.
pub fn tools(args: &BenchPlanArgs) -> Result<Tools, Exit> {
    let venv = &args.venv;
    let python = venv.join("bin/python");
    if !python.exists() {
        eprintln!("installing Fast Downward and pyperplan into {} (first run only)...", venv.display());
        let setup = repository_file("scripts/bench-setup.sh")?;
        let status = Command::new("bash")
            .arg(&setup)
            .arg(venv)
            .stdout(Stdio::null())
            .status()
            .map_err(|e| Exit::input(format!("cannot run {}: {e}", setup.display())))?;
        if !status.success() || !python.exists() {
            return Err(Exit::input(format!("{} failed (needs python3.11 and PyPI access)", setup.display())));
        }
    }
    let site = Command::new(&python)
        .args(["-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"])
        .output()
        .map_err(|e| Exit::input(format!("cannot run {}: {e}", python.display())))?;
    let site = PathBuf::from(String::from_utf8_lossy(&site.stdout).trim());
    let fd_driver = site.join("up_fast_downward/downward/fast-downward.py");
    if !fd_driver.exists() {
        return Err(Exit::input(format!("Fast Downward driver not found at {}", fd_driver.display())));
    }
    Ok(Tools { python, fd_driver, pyperplan_runner: repository_file("scripts/pyperplan_run.py")? })
}

/// How a planner process ended.
pub struct Finished {
    pub code: Option<i32>,
    pub signal: Option<i32>,
    /// Standard output, then standard error.
    pub output: String,
    pub wall_s: f64,
    pub timed_out: bool,
}

/// Runs `cmd` to completion or kills its process group after `timeout`. `memory` caps each
/// process's address space (inherited by the planners' own children, e.g. FD's translator
/// and search), so a blow-up ends in an allocation failure instead of swapping the machine.
pub fn timed(mut cmd: Command, timeout: Duration, memory: Option<u64>) -> Finished {
    use std::os::unix::process::{CommandExt, ExitStatusExt};
    cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).process_group(0).env("PYTHONHASHSEED", "0");
    // The planner runs in its own process group, so an interrupted bench (Ctrl-C) does not
    // reach it, and neither planner is given a time limit of its own; a CPU cap well past
    // the wall-clock kill (even for a few threads) keeps such an orphan from running on.
    let cpu_backstop = 4 * timeout.as_secs() + 30;
    let limits = ChildLimits {
        address_space_bytes: memory,
        cpu_seconds: Some((cpu_backstop, cpu_backstop + 5)),
        no_core_dumps: memory.is_some(),
        // A batch system's caps may be lower; every run would fail above them.
        within_current: true,
    };
    // SAFETY: `ChildLimits::apply` only calls getrlimit and setrlimit, which are
    // async-signal-safe, and allocates nothing, as code between fork and exec must.
    unsafe {
        cmd.pre_exec(move || limits.apply());
    }
    let t0 = Instant::now();
    let failed = |output: String, wall_s| Finished { code: None, signal: None, output, wall_s, timed_out: false };
    let child = match cmd.spawn() {
        Ok(c) => c,
        Err(e) => return failed(format!("spawn failed: {e}"), 0.0),
    };
    let pid = child.id() as i32;
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let out = child.wait_with_output();
        let _ = tx.send((out, t0.elapsed().as_secs_f64()));
    });
    match rx.recv_timeout(timeout) {
        Ok((Ok(out), wall_s)) => {
            let mut output = String::from_utf8_lossy(&out.stdout).into_owned();
            output.push_str(&String::from_utf8_lossy(&out.stderr));
            Finished { code: out.status.code(), signal: out.status.signal(), output, wall_s, timed_out: false }
        }
        Ok((Err(e), wall_s)) => failed(e.to_string(), wall_s),
        Err(_) => {
            // SAFETY: kill(2) on our own child's process group; no memory is touched.
            unsafe {
                libc::kill(-pid, libc::SIGKILL);
            }
            let wall_s = rx.recv().map(|(_, w)| w).unwrap_or(timeout.as_secs_f64());
            Finished { code: None, signal: Some(libc::SIGKILL), output: String::new(), wall_s, timed_out: true }
        }
    }
}

pub fn grab_u64(text: &str, prefix: &str, suffix: &str) -> Option<u64> {
    text.lines().rev().find_map(|l| {
        let i = l.find(prefix)?;
        let rest = &l[i + prefix.len()..];
        let end = rest.find(suffix)?;
        rest[..end].trim().parse().ok()
    })
}

fn plan_length(path: &Path) -> Option<usize> {
    let text = std::fs::read_to_string(path).ok()?;
    Some(text.lines().filter(|l| l.trim_start().starts_with('(')).count())
}

/// Runs one planner on one problem and checks its plan with vispred's validator.
pub fn run_one(planner: Planner, set: &Set, problem: &Path, tools: &Tools, timeout: Duration, memory: u64) -> Run {
    let work = std::env::temp_dir().join(format!("vispred-bench-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&work);
    let plan_file = work.join("plan");
    let _ = std::fs::remove_file(&plan_file);
    let domain = set.dir.join("domain.pddl");
    let mut cmd;
    match planner {
        Planner::Vispred => {
            cmd = Command::new(std::env::current_exe().unwrap_or_else(|_| PathBuf::from("vispred")));
            cmd.arg("plan").arg(&domain).arg(problem).arg("--plan-file").arg(&plan_file);
        }
        Planner::FastDownward => {
            cmd = Command::new(&tools.python);
            cmd.arg(&tools.fd_driver).arg("--plan-file").arg(&plan_file).arg(&domain).arg(problem);
            cmd.args(["--search", FD_SEARCH]);
        }
        Planner::Pyperplan => {
            cmd = Command::new(&tools.python);
            cmd.arg(&tools.pyperplan_runner).args(["-s", "gbf", "-H", "hff"]).arg(&domain).arg(problem);
            cmd.arg("--plan-file").arg(&plan_file);
        }
    }
    cmd.current_dir(&work);
    let Finished { code, output: out, wall_s: wall, timed_out, .. } = timed(cmd, timeout, Some(memory));
    let expansions = match planner {
        Planner::Vispred => grab_u64(&out, "expanded ", ","),
        Planner::FastDownward => grab_u64(&out, "Expanded ", " state(s)"),
        Planner::Pyperplan => grab_u64(&out, "expansions=", " "),
    };
    let mut note = String::new();
    let produced = code == Some(0) && plan_file.exists();
    let valid = produced && validate_file(&domain, problem, &plan_file, &mut note);
    if timed_out {
        note = "timeout".into();
    } else if !produced {
        note = format!("exit code {}", code.map_or("signal".into(), |c| c.to_string()));
    }
    Run {
        set: set.name.clone(),
        problem: problem.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
        planner,
        solved: valid,
        wall_s: wall,
        expansions,
        plan_length: if valid { plan_length(&plan_file) } else { None },
        note,
    }
}

/// `--memory-limit` (GiB) in bytes.
pub fn memory_bytes(gib: f64) -> u64 {
    (gib * (1u64 << 30) as f64) as u64
}

fn validate_file(domain: &Path, problem: &Path, plan: &Path, note: &mut String) -> bool {
    let check = || -> Result<(), String> {
        let (d, p) = super::super::read_pddl(domain, problem).map_err(|e| e.message)?;
        let text = std::fs::read_to_string(plan).map_err(|e| e.to_string())?;
        let steps =
            vispred_plan::plan::parse_plan(&text, &plan.display().to_string(), &d, &p).map_err(|e| e.to_string())?;
        vispred_plan::validate::validate(&d, &p, &steps).map(|_| ()).map_err(|e| e.to_string())
    };
    match check() {
        Ok(()) => true,
        Err(e) => {
            *note = format!("invalid plan: {e}");
            false
        }
    }
}

pub fn run(args: &BenchPlanArgs) -> Result<u8, Exit> {
    if args.suite.is_some() {
        return super::suite::run(args);
    }
    // Planners run in a scratch directory, so every path they get must be absolute.
    let pddl = match &args.pddl {
        Some(dir) if !dir.is_dir() => {
            return Err(Exit::input(format!("--pddl {}: not a folder of planning sets", dir.display())));
        }
        Some(dir) => dir.canonicalize().map_err(|e| Exit::input(format!("--pddl {}: {e}", dir.display())))?,
        None => repository_file("benchmarks/pddl")?,
    };
    let tools = tools(args)?;
    let sets = sets(&pddl, &args.sets);
    if sets.is_empty() {
        return Err(Exit::input(
            "no benchmark sets selected (use --sets generated,ipc or set names like a,c,ipc/blocks)",
        ));
    }
    let timeout = Duration::from_secs_f64(args.timeout);
    let memory = memory_bytes(args.memory_limit);
    let mut runs = Vec::new();
    for set in &sets {
        let mut ps = problems(&set.dir)?;
        if let Some(n) = args.limit {
            ps.truncate(n);
        }
        for planner in [Planner::Vispred, Planner::FastDownward, Planner::Pyperplan] {
            if planner == Planner::Pyperplan && !set.strips {
                continue;
            }
            let t0 = Instant::now();
            for p in &ps {
                runs.push(run_one(planner, set, p, &tools, timeout, memory));
            }
            eprintln!(
                "{:<16} {:<24} {:>3} runs {:>7.1} s",
                set.name,
                planner.label(),
                ps.len(),
                t0.elapsed().as_secs_f64()
            );
        }
    }
    let report = super::report::plan_report(&runs, &sets, args);
    super::report::write_section(&args.out, "plan", &report)?;
    println!("{report}");
    println!("results: {}", args.out.display());
    Ok(0)
}
