//! The CSV of a `bench plan --suite`: one row per planner run, appended and flushed as each
//! run finishes (a suite takes hours, and an interrupted one keeps what it measured), and read
//! back for `--resume`. Reading and writing go through the `csv` crate, so a note with a comma,
//! a quote or a line break comes back as it was written.

use std::fs::File;
use std::path::{Path, PathBuf};

use super::suite::{Config, System, TaskRun};
use crate::exit::Exit;

/// The columns, in order.
pub const HEADER: [&str; 14] = [
    "group",
    "domain",
    "problem",
    "config",
    "planner",
    "solved",
    "wall_s",
    "search_s",
    "expansions",
    "cost",
    "exit",
    "timeout_s",
    "memory_gib",
    "note",
];

/// The CSV being written.
pub struct RunsCsv {
    writer: csv::Writer<File>,
    path: PathBuf,
}

impl RunsCsv {
    /// Opens `path` to append to (`append`, the rows of an earlier run kept), or starts it with
    /// the header; an existing file that is not appended to is first renamed to `FILE.prev`.
    pub fn open(path: &Path, append: bool) -> Result<RunsCsv, Exit> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| Exit::input(format!("cannot create {}: {e}", dir.display())))?;
        }
        let err = |e: std::io::Error| Exit::input(format!("cannot write {}: {e}", path.display()));
        let file = if append {
            std::fs::OpenOptions::new().append(true).open(path).map_err(err)?
        } else {
            // Forgetting --resume after an interrupted run would otherwise lose hours of rows.
            if path.is_file() {
                let prev = PathBuf::from(format!("{}.prev", path.display()));
                std::fs::rename(path, &prev)
                    .map_err(|e| Exit::input(format!("cannot move {} to {}: {e}", path.display(), prev.display())))?;
                eprintln!("the previous {} is now {}", path.display(), prev.display());
            }
            File::create(path).map_err(err)?
        };
        let mut csv = RunsCsv {
            writer: csv::WriterBuilder::new().has_headers(false).from_writer(file),
            path: path.to_path_buf(),
        };
        if !append {
            csv.write(&HEADER)?;
        }
        Ok(csv)
    }

    /// Appends the row of `r`, measured under `timeout` (s) and `memory_gib`, and flushes it.
    pub fn append(&mut self, r: &TaskRun, timeout: f64, memory_gib: f64) -> Result<(), Exit> {
        self.write(&row(r, timeout, memory_gib))
    }

    fn write<S: AsRef<[u8]>>(&mut self, fields: &[S]) -> Result<(), Exit> {
        let path = &self.path;
        self.writer.write_record(fields).map_err(|e| Exit::input(format!("cannot write {}: {e}", path.display())))?;
        self.writer.flush().map_err(|e| Exit::input(format!("cannot write {}: {e}", path.display())))
    }
}

fn row(r: &TaskRun, timeout: f64, memory_gib: f64) -> [String; 14] {
    let opt = |x: Option<String>| x.unwrap_or_default();
    [
        r.group.clone(),
        r.domain.clone(),
        r.problem.clone(),
        r.config.name().into(),
        r.planner.name().into(),
        r.solved.to_string(),
        format!("{:.4}", r.wall_s),
        opt(r.search_s.map(|s| format!("{s:.6}"))),
        opt(r.expansions.map(|e| e.to_string())),
        opt(r.cost.map(|c| c.to_string())),
        r.exit.clone(),
        timeout.to_string(),
        memory_gib.to_string(),
        r.note.clone(),
    ]
}

/// The rows of an earlier run for `--resume` (none if there is no file). A row measured under
/// other limits would mix two experiments, so it is an error rather than dropped or kept.
pub fn read(path: &Path, timeout: f64, memory_gib: f64) -> Result<Vec<TaskRun>, Exit> {
    let Ok(bytes) = std::fs::read(path) else { return Ok(Vec::new()) };
    let mut reader = csv::ReaderBuilder::new().has_headers(true).flexible(true).from_reader(&bytes[..]);
    let mut runs = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| Exit::input(format!("{}: {e}", path.display())))?;
        let at = format!("{}:{}", path.display(), record.position().map_or(0, |p| line_at(&bytes, p.byte())));
        let f: Vec<&str> = record.iter().collect();
        if f.iter().all(|s| s.trim().is_empty()) {
            continue;
        }
        let bad = || Exit::input(format!("{at}: not a row of `bench plan --suite` ({})", HEADER.join(",")));
        if f.len() != HEADER.len() {
            return Err(bad());
        }
        let num = |s: &str| if s.is_empty() { Ok(None) } else { s.parse::<f64>().map(Some).map_err(|_| bad()) };
        let int = |s: &str| if s.is_empty() { Ok(None) } else { s.parse::<u64>().map(Some).map_err(|_| bad()) };
        let (t, m) = (num(f[11])?, num(f[12])?);
        if t != Some(timeout) || m != Some(memory_gib) {
            return Err(Exit::input(format!(
                "{at}: measured with --timeout {} --memory-limit {}, not {timeout} and {memory_gib}; \
                 use another --csv or drop --resume",
                f[11], f[12]
            )));
        }
        runs.push(TaskRun {
            group: f[0].to_string(),
            domain: f[1].to_string(),
            problem: f[2].to_string(),
            config: Config::parse(f[3]).ok_or_else(bad)?,
            planner: System::parse(f[4]).ok_or_else(bad)?,
            solved: f[5].parse().map_err(|_| bad())?,
            wall_s: num(f[6])?.ok_or_else(bad)?,
            search_s: num(f[7])?,
            expansions: int(f[8])?,
            cost: int(f[9])?,
            exit: f[10].to_string(),
            note: f[13].to_string(),
        });
    }
    Ok(runs)
}

/// The line of the record that starts at byte `at` (or after the blank lines from there, which
/// the reader passes over and counts into the record's position).
fn line_at(bytes: &[u8], at: u64) -> usize {
    let mut at = (at as usize).min(bytes.len());
    while bytes.get(at).is_some_and(|&c| c == b'\n' || c == b'\r') {
        at += 1;
    }
    1 + bytes[..at].iter().filter(|&&c| c == b'\n').count()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(note: &str) -> TaskRun {
        TaskRun {
            group: "rooms".into(),
            domain: "rooms/domain.pddl".into(),
            problem: "rooms/p01.pddl".into(),
            config: Config::Sat,
            planner: System::Vispred,
            solved: true,
            wall_s: 0.5,
            search_s: Some(0.25),
            expansions: Some(7),
            cost: Some(2),
            exit: "0".into(),
            note: note.into(),
        }
    }

    fn temp(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("vispred-suite-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join(name)
    }

    #[test]
    fn rows_round_trip_whatever_their_notes_hold() {
        let path = temp("round-trip.csv");
        let notes = ["plain", "with, comma", "with \"quotes\"", "two\nlines and a \r", ""];
        let mut csv = RunsCsv::open(&path, false).unwrap();
        for n in notes {
            csv.append(&run(n), 60.0, 8.0).unwrap();
        }
        drop(csv);
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.starts_with(&format!("{}\n", HEADER.join(","))), "{text}");
        assert!(
            text.contains("rooms,rooms/domain.pddl,rooms/p01.pddl,sat,vispred,true,0.5000,0.250000,7,2,0,60,8,plain\n")
        );
        let back = read(&path, 60.0, 8.0).unwrap();
        assert_eq!(back.iter().map(|r| r.note.as_str()).collect::<Vec<_>>(), notes);
        assert_eq!(back[0].search_s, Some(0.25));

        // Appending keeps the rows; other limits are refused with the line they are on.
        let mut csv = RunsCsv::open(&path, true).unwrap();
        csv.append(&run("later"), 60.0, 8.0).unwrap();
        drop(csv);
        assert_eq!(read(&path, 60.0, 8.0).unwrap().len(), notes.len() + 1);
        let Err(e) = read(&path, 30.0, 8.0) else { panic!("other limits accepted") };
        assert!(e.message.contains("round-trip.csv:2: measured with --timeout 60"), "{}", e.message);
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn a_new_csv_keeps_the_old_one_as_prev() {
        let path = temp("prev.csv");
        std::fs::write(&path, "old rows\n").unwrap();
        drop(RunsCsv::open(&path, false).unwrap());
        let prev = PathBuf::from(format!("{}.prev", path.display()));
        assert_eq!(std::fs::read_to_string(&prev).unwrap(), "old rows\n");
        assert!(read(&path, 60.0, 8.0).unwrap().is_empty());
        let _ = (std::fs::remove_file(&path), std::fs::remove_file(&prev));
    }

    #[test]
    fn a_row_that_is_not_one_names_its_line() {
        let path = temp("bad.csv");
        std::fs::write(&path, format!("{}\n\nonly,three,fields\n", HEADER.join(","))).unwrap();
        let Err(e) = read(&path, 60.0, 8.0) else { panic!("a short row accepted") };
        assert!(e.message.contains("bad.csv:3: not a row of `bench plan --suite`"), "{}", e.message);
        let _ = std::fs::remove_file(&path);
    }
}
