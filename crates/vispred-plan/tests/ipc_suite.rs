//! Reader parity over a benchmark collection laid out as `aibasel/downward-benchmarks` (one
//! folder per domain; `domain.pddl`, `domain_PROBLEM`, `PREFIX-domain.pddl` or
//! `domain-PROBLEM` beside each problem): the first problem of every domain is read and
//! grounded, no search. The collection is not ours to commit; point `VISPRED_BENCHMARKS` at
//! a checkout to run it (without it the test says it was skipped).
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

#[test]
fn reads_and_grounds_one_problem_of_every_domain() {
    let Some(root) = std::env::var_os("VISPRED_BENCHMARKS").map(PathBuf::from) else {
        eprintln!("note: VISPRED_BENCHMARKS is not set (a downward-benchmarks checkout); skipped");
        return;
    };
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(&root)
        .unwrap_or_else(|e| panic!("{}: {e}", root.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir() && !p.file_name().is_some_and(|n| n.to_string_lossy().starts_with('.')))
        .collect();
    dirs.sort();
    let (mut read, mut gaps, mut bugs) = (0, Vec::new(), Vec::new());
    for dir in &dirs {
        let mut problems: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
            .filter(|n| n.ends_with(".pddl") && !n.contains("domain"))
            .collect();
        problems.sort();
        let Some(problem) = problems.first() else { continue };
        let name = dir.file_name().unwrap().to_string_lossy().into_owned();
        let Some(domain) = domain_of(dir, problem) else {
            bugs.push(format!("{name}: no domain file for {problem}"));
            continue;
        };
        match read_and_ground(&domain, &dir.join(problem)) {
            Ok(_) => read += 1,
            Err(e) if KNOWN_GAPS.iter().any(|g| e.contains(g)) => gaps.push(format!("{name}: {e}")),
            Err(e) => bugs.push(format!("{name}: {e}")),
        }
    }
    eprintln!("{read} of {} domains read and grounded; {} refused for known gaps", dirs.len(), gaps.len());
    for g in &gaps {
        eprintln!("  gap: {g}");
    }
    assert!(bugs.is_empty(), "{} domains failed for other reasons:\n{}", bugs.len(), bugs.join("\n"));
}
