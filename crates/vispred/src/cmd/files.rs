//! Files the commands read and write: capped text reads, PDDL pairs, run directories,
//! atomic writes and CSV text.

use std::path::Path;

use vispred_core::input::Cap;

use crate::exit::Exit;

/// Reads a regular text file of at most `cap` bytes, naming it in the error (see
/// `vispred_core::input`: FIFOs and devices are refused, the cap is checked first).
pub fn read_text(path: &Path, cap: Cap) -> Result<String, Exit> {
    Ok(vispred_core::input::read_text(path, cap)?)
}

/// Reads and parses a PDDL domain and problem.
pub fn read_pddl(domain: &Path, problem: &Path) -> Result<(vispred_core::Domain, vispred_core::Problem), Exit> {
    let dtext = read_text(domain, Cap::PDDL)?;
    let ptext = read_text(problem, Cap::PDDL)?;
    let d = vispred_plan::pddl::parse_domain(&dtext, &domain.display().to_string())?;
    let p = vispred_plan::pddl::parse_problem(&ptext, &problem.display().to_string(), &d)?;
    Ok((d, p))
}

/// The files that mark a directory as one of vispred's run directories.
pub const RUN_DIR_FILES: [&str; 6] = ["config.toml", "checkpoint.json", "results.json", "log.txt", ".lock", TRACE_FILE];

/// The learning trace in a run directory (see `cmd::trace`).
pub const TRACE_FILE: &str = "trace.jsonl";

/// Creates the output directory `dir` (given with `flag`, e.g. `--out`) after checking it is one vispred may write
/// into: a new or empty directory, or one that already has one of `ours` (a file vispred
/// writes there, so an earlier run of the same kind). Anything else — `/`, a home folder, a
/// source tree — is refused before anything is written.
pub fn make_out_dir(flag: &str, dir: &Path, ours: &[&str]) -> Result<(), Exit> {
    let shown = format!("{flag} {}", dir.display());
    match std::fs::symlink_metadata(dir) {
        Err(_) => {}
        Ok(m) if !m.is_dir() => return Err(Exit::input(format!("{shown}: exists and is not a directory"))),
        Ok(_) => {
            let real = std::fs::canonicalize(dir).map_err(|e| Exit::input(format!("{shown}: {e}")))?;
            let home = std::env::var_os("HOME").map(std::path::PathBuf::from);
            if real.parent().is_none() || home.as_deref().is_some_and(|h| h == real) {
                return Err(Exit::input(format!("{shown}: refusing to write into {}", real.display())));
            }
            let mut entries = std::fs::read_dir(dir).map_err(|e| Exit::input(format!("{shown}: {e}")))?;
            let empty = entries.next().is_none();
            if !empty && !ours.iter().any(|f| dir.join(f).exists()) {
                return Err(Exit::input(format!(
                    "{shown}: an existing directory that vispred did not make (it has none of {}); name a new or empty directory",
                    ours.join(", ")
                )));
            }
        }
    }
    std::fs::create_dir_all(dir).map_err(|e| Exit::input(format!("{shown}: cannot create it: {e}")))
}

/// Writes via a temporary file and a rename, so a crash never leaves half a file.
pub fn write_atomic(path: &Path, text: &str) -> Result<(), Exit> {
    vispred_learn::model::write_atomic(path, text).map_err(Exit::error)
}

/// Rows as CSV text (the `csv` crate: fields quoted where they need it).
pub fn csv_text<R: IntoIterator<Item = Vec<String>>>(header: &[&str], rows: R) -> String {
    let mut w = csv::Writer::from_writer(Vec::new());
    // Writing to memory cannot fail.
    w.write_record(header).expect("CSV to memory");
    for row in rows {
        w.write_record(&row).expect("CSV to memory");
    }
    String::from_utf8(w.into_inner().expect("CSV to memory")).expect("CSV of UTF-8 fields")
}
