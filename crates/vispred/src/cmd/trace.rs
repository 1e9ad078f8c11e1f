//! `trace.jsonl` in a run directory: the learning trace ([`TraceEvent`]s), one JSON object a
//! line, written as the loop emits them so that a killed run keeps what it decided.
//!
//! A resumed run replays its finished iterations, and the loop emits their events again
//! (with less detail: a replayed probe does not know the precondition it tested). So the
//! events of those iterations are kept as the first run wrote them and the replayed ones
//! dropped; the trace continues after the last finished iteration.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde_json::Value;
use vispred_learn::trace::TraceEvent;

pub use super::files::TRACE_FILE;
use super::files::write_atomic;
use crate::exit::Exit;

/// Appends events to `trace.jsonl`.
pub struct TraceWriter {
    path: PathBuf,
    file: File,
    /// Resuming: events of iterations up to this one are in the file already.
    kept_through: Option<usize>,
    /// Whether the kept events include the loop's end.
    kept_stop: bool,
}

/// The `iteration` of a trace line, if it is an event.
fn iteration_of(line: &str) -> Option<u64> {
    serde_json::from_str::<Value>(line).ok()?.get("iteration")?.as_u64()
}

impl TraceWriter {
    /// A new trace in `dir`, or (`resumed_through`: the last finished iteration of the run
    /// being resumed) the existing one cut after that iteration.
    pub fn open(dir: &Path, resumed_through: Option<usize>) -> Result<TraceWriter, Exit> {
        let path = dir.join(TRACE_FILE);
        let mut kept_stop = false;
        let kept = match resumed_through {
            Some(last) => {
                let old = match vispred_core::input::read_text(&path, vispred_core::input::Cap::JSON) {
                    Ok(text) => text,
                    Err(vispred_core::input::InputError::NotFound { .. }) => String::new(),
                    Err(e) => return Err(e.into()),
                };
                let lines: Vec<&str> =
                    old.lines().filter(|l| iteration_of(l).is_some_and(|i| i <= last as u64)).collect();
                kept_stop = lines.iter().any(|l| l.contains("\"event\":\"stopped\""));
                lines.iter().map(|l| format!("{l}\n")).collect()
            }
            None => String::new(),
        };
        write_atomic(&path, &kept)?;
        let file = File::options()
            .append(true)
            .open(&path)
            .map_err(|e| Exit::context(format!("cannot open {}", path.display()), e))?;
        Ok(TraceWriter { path, file, kept_through: resumed_through, kept_stop })
    }

    /// Writes `event` as a line, unless the file has it from the run being resumed.
    pub fn write(&mut self, event: &TraceEvent) -> Result<(), Exit> {
        if let Some(last) = self.kept_through {
            // A run cut after its last iteration's checkpoint has no end yet: that one is new.
            let new_stop = matches!(event, TraceEvent::Stopped { .. }) && !self.kept_stop;
            if event.iteration() <= last && !new_stop {
                return Ok(());
            }
        }
        let mut line = serde_json::to_string(event).expect("trace events serialise");
        line.push('\n');
        self.file
            .write_all(line.as_bytes())
            .map_err(|e| Exit::context(format!("cannot write {}", self.path.display()), e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn start(iteration: usize) -> TraceEvent {
        TraceEvent::IterationStart { iteration, strategy: None, proposes: false }
    }

    #[test]
    fn a_resumed_trace_keeps_the_finished_iterations_and_continues_after_them() {
        let dir = std::env::temp_dir().join(format!("vispred-trace-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut w = TraceWriter::open(&dir, None).unwrap();
        for i in 0..3 {
            w.write(&start(i)).unwrap();
        }
        drop(w);
        // Iterations 0 and 1 finished; 2 was cut short. The replay emits 0 and 1 again.
        let mut w = TraceWriter::open(&dir, Some(1)).unwrap();
        for i in 0..4 {
            w.write(&start(i)).unwrap();
        }
        let text = std::fs::read_to_string(dir.join(TRACE_FILE)).unwrap();
        let its: Vec<u64> = text.lines().map(|l| iteration_of(l).unwrap()).collect();
        assert_eq!(its, [0, 1, 2, 3]);
        assert!(text.lines().all(|l| l.starts_with("{\"event\":\"iteration_start\"")), "{text}");
    }
}
