//! `vispred sweep --backend slurm`: the cells still to run as one sbatch job array (element i
//! runs grid cell i through `vispred sweep --cell i`, the same binary and config, into a
//! database of its own, which is safe on the network file systems clusters share), and a
//! merge job that waits for the array (`afterany`) and folds those databases into the
//! sweep's with `vispred report --merge`. Submitted with `sbatch` when it is on the PATH;
//! `--dry-run` prints the scripts instead.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::cli::SweepArgs;
use crate::exit::Exit;

/// `s` quoted for a POSIX shell.
pub fn shell_quote(s: &str) -> String {
    if !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c)) {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

fn absolute(p: &Path) -> PathBuf {
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        std::env::current_dir().map(|d| d.join(p)).unwrap_or_else(|_| p.to_path_buf())
    }
}

/// The job-array and merge scripts for grid cells `todo` (indices into the full grid).
pub fn scripts(args: &SweepArgs, exe: &Path, todo: &[usize]) -> (String, String) {
    let dir = absolute(&args.runs).join("slurm");
    let mut sweep: Vec<String> = vec![exe.display().to_string(), "sweep".into()];
    if let Some(c) = &args.config {
        sweep.extend(["--config".into(), absolute(c).display().to_string()]);
    }
    for (flag, v) in [("--envs", &args.envs), ("--approaches", &args.approaches), ("--seeds", &args.seeds)] {
        if let Some(v) = v {
            sweep.extend([flag.to_string(), v.clone()]);
        }
    }
    for s in &args.set {
        sweep.extend(["--set".into(), s.clone()]);
    }
    sweep.extend(["--runs".into(), absolute(&args.runs).display().to_string()]);
    let line = sweep.iter().map(|a| shell_quote(a)).collect::<Vec<_>>().join(" ");
    let array = todo.iter().map(|i| i.to_string()).collect::<Vec<_>>().join(",");
    let db_dir = dir.join("db");
    let extra: String = args.sbatch_arg.iter().map(|a| format!("#SBATCH {a}\n")).collect();
    let array_script = format!(
        "#!/bin/bash\n\
         # vispred sweep: one array element per run still to do (grid cell = SLURM_ARRAY_TASK_ID).\n\
         #SBATCH --job-name=vispred-sweep\n\
         #SBATCH --array={array}\n\
         #SBATCH --cpus-per-task=1\n\
         #SBATCH --output={out}/cell-%a.out\n\
         {extra}set -euo pipefail\n\
         exec {line} --cell \"$SLURM_ARRAY_TASK_ID\" --db {db}/cell-\"$SLURM_ARRAY_TASK_ID\".sqlite\n",
        out = shell_quote(&dir.display().to_string()),
        db = shell_quote(&db_dir.display().to_string()),
    );
    let merge_script = format!(
        "#!/bin/bash\n\
         # vispred sweep: fold the array's databases into the sweep's, once the array has ended.\n\
         #SBATCH --job-name=vispred-merge\n\
         #SBATCH --cpus-per-task=1\n\
         #SBATCH --output={out}/merge.out\n\
         {extra}set -euo pipefail\n\
         shopt -s nullglob\n\
         exec {exe} report --db {target} --merge {db}/cell-*.sqlite\n",
        out = shell_quote(&dir.display().to_string()),
        exe = shell_quote(&exe.display().to_string()),
        target = shell_quote(&absolute(&args.db).display().to_string()),
        db = shell_quote(&db_dir.display().to_string()),
    );
    (array_script, merge_script)
}

/// Writes the scripts under `RUNS/slurm/` and submits them (or prints them with `--dry-run`).
pub fn submit(args: &SweepArgs, todo: &[usize]) -> Result<u8, Exit> {
    let exe = std::env::current_exe().map_err(|e| Exit::input(format!("cannot find the vispred binary: {e}")))?;
    let (array, merge) = scripts(args, &exe, todo);
    if args.dry_run {
        println!("# --- array job ---\n{array}\n# --- merge job (after the array) ---\n{merge}");
        return Ok(0);
    }
    if todo.is_empty() {
        println!("sweep: nothing to submit");
        return Ok(0);
    }
    let dir = absolute(&args.runs).join("slurm");
    std::fs::create_dir_all(dir.join("db"))
        .map_err(|e| Exit::input(format!("cannot create {}: {e}", dir.display())))?;
    let (array_path, merge_path) = (dir.join("array.sbatch"), dir.join("merge.sbatch"));
    crate::cmd::files::write_atomic(&array_path, &array)?;
    crate::cmd::files::write_atomic(&merge_path, &merge)?;
    let sbatch =
        |extra: &[String], script: &Path| -> Result<String, Exit> {
            let out =
                Command::new("sbatch").arg("--parsable").args(extra).arg(script).output().map_err(|e| {
                    Exit::input(format!("cannot run sbatch ({e}); the scripts are in {}", dir.display()))
                })?;
            if !out.status.success() {
                return Err(Exit::input(format!(
                    "sbatch {}: {}",
                    script.display(),
                    String::from_utf8_lossy(&out.stderr).trim()
                )));
            }
            // `--parsable` prints `JOBID` or `JOBID;CLUSTER`.
            let text = String::from_utf8_lossy(&out.stdout);
            Ok(text.trim().split(';').next().unwrap_or_default().to_string())
        };
    let job = sbatch(&[], &array_path)?;
    let merge_job = sbatch(&[format!("--dependency=afterany:{job}")], &merge_path)?;
    println!(
        "sweep: submitted {} run(s) as array job {job} and the merge into {} as job {merge_job} (after the array); \
         `squeue -j {job},{merge_job}` shows them, per-run output is in {}",
        todo.len(),
        args.db.display(),
        dir.display()
    );
    Ok(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shell_quoting_leaves_plain_words_and_quotes_the_rest() {
        assert_eq!(shell_quote("plan.budget=4"), "plan.budget=4");
        assert_eq!(shell_quote("a b"), "'a b'");
        assert_eq!(shell_quote("it's"), "'it'\\''s'");
        assert_eq!(shell_quote("experiment.seeds=[1,2]"), "'experiment.seeds=[1,2]'");
    }
}
