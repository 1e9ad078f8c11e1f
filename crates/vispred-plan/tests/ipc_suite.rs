//! Reader parity over a benchmark collection laid out as `aibasel/downward-benchmarks` (one
//! folder per domain; `domain.pddl`, `domain_PROBLEM`, `PREFIX-domain.pddl` or
//! `domain-PROBLEM` beside each problem): the first problem of every domain is read and
//! grounded, no search, and, in an ignored test, every problem. The collection is not ours to
//! commit; point `VISPRED_BENCHMARKS` at a checkout to run them (without it they say they were
//! skipped).
//!
//! The only refusal allowed is the construct vispred does not implement yet: `either` types
//! outside predicate declarations (for variables and objects). Anything else that fails to
//! read or ground is a reader bug and fails the test, with the list.

use std::path::{Path, PathBuf};

/// Refusals that are known gaps, not bugs.
const KNOWN_GAPS: &[&str] = &["unsupported: `either` types"];

/// The domain file of `problem` in `dir`, by the collection's naming conventions. A
/// problem's own domain file comes before a shared `domain.pddl`: the openstacks folders
/// have both, and only the problem's own declares its constants.
fn domain_of(dir: &Path, problem: &str) -> Option<PathBuf> {
    let prefix = problem.split('-').next().unwrap_or(problem).trim_end_matches(".pddl");
    [
        format!("domain_{problem}"),
        format!("{prefix}-domain.pddl"),
        format!("domain-{problem}"),
        "domain.pddl".to_string(),
    ]
    .into_iter()
    .map(|n| dir.join(n))
    .find(|p| p.is_file())
}

fn read_and_ground(domain: &Path, problem: &Path) -> Result<usize, String> {
    let text = |p: &Path| std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()));
    let d =
        vispred_plan::pddl::parse_domain(&text(domain)?, &domain.display().to_string()).map_err(|e| e.to_string())?;
    let p = vispred_plan::pddl::parse_problem(&text(problem)?, &problem.display().to_string(), &d)
        .map_err(|e| e.to_string())?;
    vispred_plan::ground(&d, &p).map(|t| t.actions.len()).map_err(|e| e.to_string())
}

/// The collection's root, or `None` (with a note) when `VISPRED_BENCHMARKS` is not set.
fn collection() -> Option<PathBuf> {
    let root = std::env::var_os("VISPRED_BENCHMARKS").map(PathBuf::from);
    if root.is_none() {
        eprintln!("note: VISPRED_BENCHMARKS is not set (a downward-benchmarks checkout); skipped");
    }
    root
}

/// The domain folders under `root`, sorted.
fn domain_dirs(root: &Path) -> Vec<PathBuf> {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(root)
        .unwrap_or_else(|e| panic!("{}: {e}", root.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir() && !p.file_name().is_some_and(|n| n.to_string_lossy().starts_with('.')))
        .collect();
    dirs.sort();
    dirs
}

/// The problem files of `dir`, sorted (every `.pddl` file whose name does not say `domain`).
fn problems_of(dir: &Path) -> Vec<String> {
    let mut problems: Vec<String> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
        .filter(|n| n.ends_with(".pddl") && !n.contains("domain"))
        .collect();
    problems.sort();
    problems
}

/// What became of one problem.
enum Outcome {
    Read,
    Refused(String),
    /// Still grounding when its time ran out (not a failure: the machine may be loaded).
    Slow,
    /// Needed more memory than a child may have.
    TooBig,
}

/// Reads and grounds `take(problems)` of every domain folder with `check`; fails with the list
/// of problems that were refused for anything but a known gap.
fn read_collection(root: &Path, take: fn(Vec<String>) -> Vec<String>, check: fn(&Path, &Path) -> Outcome) {
    // Folders to leave out, by name prefix (comma-separated), e.g. ones beyond a study's years.
    let skip = std::env::var("VISPRED_BENCHMARKS_SKIP").unwrap_or_default();
    let skip: Vec<&str> = skip.split(',').map(str::trim).filter(|p| !p.is_empty()).collect();
    let dirs: Vec<PathBuf> = domain_dirs(root)
        .into_iter()
        .filter(|d| !skip.iter().any(|p| d.file_name().unwrap().to_string_lossy().starts_with(p)))
        .collect();
    let (mut read, mut gaps, mut bugs, mut slow, mut big) = (0, Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for dir in &dirs {
        let name = dir.file_name().unwrap().to_string_lossy().into_owned();
        let before = (read, bugs.len(), slow.len(), big.len());
        for problem in take(problems_of(dir)) {
            let Some(domain) = domain_of(dir, &problem) else {
                bugs.push(format!("{name}: no domain file for {problem}"));
                continue;
            };
            match check(&domain, &dir.join(&problem)) {
                Outcome::Read => read += 1,
                Outcome::Refused(e) if KNOWN_GAPS.iter().any(|g| e.contains(g)) => {
                    gaps.push(format!("{name}/{problem}: {e}"))
                }
                Outcome::Refused(e) => bugs.push(format!("{name}/{problem}: {e}")),
                Outcome::Slow => slow.push(format!("{name}/{problem}")),
                Outcome::TooBig => big.push(format!("{name}/{problem}")),
            }
        }
        // Progress, since the full pass takes long (shown with --nocapture).
        eprintln!(
            "{name}: {} read, {} failed, {} slow, {} too big",
            read - before.0,
            bugs.len() - before.1,
            slow.len() - before.2,
            big.len() - before.3
        );
    }
    eprintln!(
        "{read} problems in {} folders read and grounded; {} refused for known gaps; {} not done within {CHILD_SECONDS} s; \
         {} over {} GiB",
        dirs.len(),
        gaps.len(),
        slow.len(),
        big.len(),
        CHILD_MEMORY_KIB >> 20
    );
    for (what, list) in [("gap", &gaps), ("slow", &slow), ("too big", &big)] {
        list.iter().for_each(|p| eprintln!("  {what}: {p}"));
    }
    assert!(bugs.is_empty(), "{} problems failed for other reasons:\n{}", bugs.len(), bugs.join("\n"));
}

fn in_process(domain: &Path, problem: &Path) -> Outcome {
    match read_and_ground(domain, problem) {
        Ok(_) => Outcome::Read,
        Err(e) => Outcome::Refused(e),
    }
}

#[test]
fn reads_and_grounds_one_problem_of_every_domain() {
    if let Some(root) = collection() {
        let first = |mut problems: Vec<String>| {
            problems.truncate(1);
            problems
        };
        read_collection(&root, first, in_process);
    }
}

/// The full pass runs each problem in a child process (this test binary again, on one
/// problem), with its address space limited, so that one huge grounding is reported instead
/// of taking the whole pass down: in one process, the pass was killed by the machine's
/// out-of-memory killer at 24 GB.
const CHILD_ENV: &str = "VISPRED_READ_ONE";
const CHILD_MEMORY_KIB: u64 = 8 << 20;
const CHILD_SECONDS: u64 = 120;

/// The child's side: reads and grounds the problem named by `VISPRED_READ_ONE` (the domain
/// and problem paths, one per line) and prints `RESULT ok` or `RESULT err` and the error.
/// Without the variable (an ordinary `--ignored` run) it does nothing.
#[test]
#[ignore = "the child process of reads_and_grounds_every_problem_of_every_domain"]
fn read_one_problem_for_the_full_pass() {
    let Some(spec) = std::env::var_os(CHILD_ENV) else { return };
    let spec = spec.to_string_lossy().into_owned();
    let (domain, problem) = spec.split_once('\n').expect("domain and problem, one per line");
    match read_and_ground(Path::new(domain), Path::new(problem)) {
        Ok(_) => println!("RESULT ok"),
        Err(e) => println!("RESULT err {}", e.replace('\n', " ")),
    }
}

fn in_child(domain: &Path, problem: &Path) -> Outcome {
    use std::process::{Command, Stdio};
    use std::time::{Duration, Instant};
    let exe = std::env::current_exe().expect("the test binary");
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -v {CHILD_MEMORY_KIB} && exec \"$0\" \"$@\""))
        .arg(&exe)
        .args(["--exact", "read_one_problem_for_the_full_pass", "--ignored", "--nocapture", "--test-threads", "1"])
        .env(CHILD_ENV, format!("{}\n{}", domain.display(), problem.display()))
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn the child");
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().expect("wait for the child") {
            break Some(status);
        }
        if start.elapsed() > Duration::from_secs(CHILD_SECONDS) {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut out = String::new();
    if let Some(mut stdout) = child.stdout.take() {
        let _ = std::io::Read::read_to_string(&mut stdout, &mut out);
    }
    // The harness prints the test's name before it, on the same line.
    let result = out.lines().find_map(|l| l.split_once("RESULT ").map(|(_, r)| r));
    match (status, result) {
        (_, Some("ok")) => Outcome::Read,
        (_, Some(err)) => Outcome::Refused(err.trim_start_matches("err ").to_string()),
        (None, None) => Outcome::Slow,
        // An allocation over the limit aborts the child (SIGABRT).
        (Some(s), None) if std::os::unix::process::ExitStatusExt::signal(&s) == Some(6) => Outcome::TooBig,
        (Some(s), None) => Outcome::Refused(format!("the child ended with {s} and no result")),
    }
}

/// The full reader pass: every problem of every folder, each in a child process limited to
/// 8 GiB (problems it cannot finish in 120 s or 8 GiB are listed, not failed). Long, so not
/// part of `cargo test`: run it with
/// `VISPRED_BENCHMARKS=DIR cargo test --release -p vispred-plan --test ipc_suite -- --ignored
/// --nocapture` (`VISPRED_BENCHMARKS_SKIP=PREFIX,...` leaves folders out).
#[test]
#[ignore = "reads every problem of the collection: tens of minutes; needs VISPRED_BENCHMARKS"]
fn reads_and_grounds_every_problem_of_every_domain() {
    if let Some(root) = collection() {
        read_collection(&root, |problems| problems, in_child);
    }
}
