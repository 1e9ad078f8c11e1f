//! The sweep's progress on a terminal: one overall bar (runs done of all, failures, elapsed)
//! and one line per worker (its run, how long it has been going, the last line of its log),
//! redrawn in place on standard error. Finished runs are printed above the board on standard
//! output, so a log or a pipe gets those lines and nothing else. Each redraw fits the
//! terminal as it is then: lines cut to its width (`progress::fit`), and no more lines than
//! its height allows (the rest of the workers summed up in one line), since the cursor cannot
//! go back up past the top of the screen to erase them.

use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

struct Slot {
    what: String,
    log: PathBuf,
    started: Instant,
}

struct State {
    done: usize,
    failed: usize,
    workers: Vec<Option<Slot>>,
    /// Lines of the board on the screen now.
    drawn: usize,
}

pub struct Board {
    total: usize,
    tty: bool,
    started: Instant,
    state: Mutex<State>,
}

/// The last non-empty line of a log (its last 4 KiB read).
fn last_line(path: &Path) -> String {
    let Ok(mut f) = std::fs::File::open(path) else { return String::new() };
    let len = f.metadata().map(|m| m.len()).unwrap_or(0);
    let _ = f.seek(SeekFrom::Start(len.saturating_sub(4096)));
    let mut buf = Vec::new();
    let _ = f.read_to_end(&mut buf);
    String::from_utf8_lossy(&buf).lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("").trim().to_string()
}

fn clock(s: u64) -> String {
    if s >= 3600 { format!("{}h{:02}m", s / 3600, s / 60 % 60) } else { format!("{}m{:02}s", s / 60, s % 60) }
}

impl Board {
    pub fn new(total: usize, workers: usize) -> Board {
        let tty = std::io::IsTerminal::is_terminal(&std::io::stderr());
        let state = State { done: 0, failed: 0, workers: (0..workers).map(|_| None).collect(), drawn: 0 };
        Board { total, tty, started: Instant::now(), state: Mutex::new(state) }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Worker `w` starts a run whose output goes to `log`.
    pub fn start(&self, w: usize, what: &str, log: &Path) {
        let mut s = self.lock();
        s.workers[w] = Some(Slot { what: what.to_string(), log: log.to_path_buf(), started: Instant::now() });
        self.redraw(&mut s);
    }

    /// Worker `w` finished its run; `line` says how (printed above the board). Returns the
    /// number of runs done so far.
    pub fn finish(&self, w: usize, ok: bool, line: &str) -> usize {
        let mut s = self.lock();
        s.workers[w] = None;
        s.done += 1;
        s.failed += usize::from(!ok);
        self.erase(&mut s);
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "[{}/{}] {line}", s.done, self.total);
        let _ = out.flush();
        drop(out);
        self.redraw(&mut s);
        s.done
    }

    /// Redraws the board (called by a ticker so elapsed times and log lines move).
    pub fn tick(&self) {
        let mut s = self.lock();
        self.redraw(&mut s);
    }

    /// Removes the board from the screen.
    pub fn clear(&self) {
        let mut s = self.lock();
        self.erase(&mut s);
    }

    fn erase(&self, s: &mut State) {
        if !self.tty || s.drawn == 0 {
            return;
        }
        let mut err = std::io::stderr().lock();
        let _ = write!(err, "\r\x1b[2K");
        for _ in 1..s.drawn {
            let _ = write!(err, "\x1b[1A\x1b[2K");
        }
        let _ = err.flush();
        s.drawn = 0;
    }

    fn redraw(&self, s: &mut State) {
        if !self.tty {
            return;
        }
        self.erase(s);
        let (cols, rows) = crate::progress::terminal_size();
        let lines = self.lines(s, cols, rows);
        let mut err = std::io::stderr().lock();
        let _ = write!(err, "{}", lines.join("\n"));
        let _ = err.flush();
        s.drawn = lines.len();
    }

    /// The board for a terminal of `cols` × `rows`: every line shorter than `cols`, and at
    /// most `rows - 1` lines (the row below is where the cursor waits).
    fn lines(&self, s: &State, cols: usize, rows: usize) -> Vec<String> {
        let width = 30usize.min(cols.saturating_sub(40)).max(10);
        let filled = (width * s.done).checked_div(self.total).unwrap_or(width);
        let mut lines = vec![format!(
            "sweep [{}{}] {}/{} runs{}, {}",
            "#".repeat(filled),
            "-".repeat(width - filled),
            s.done,
            self.total,
            if s.failed > 0 { format!(" ({} failed)", s.failed) } else { String::new() },
            clock(self.started.elapsed().as_secs())
        )];
        let room = rows.saturating_sub(2).max(1);
        let shown = if s.workers.len() <= room { s.workers.len() } else { room - 1 };
        for (w, slot) in s.workers.iter().enumerate().take(shown) {
            lines.push(match slot {
                Some(slot) => format!(
                    "  worker {w}: {} {} | {}",
                    slot.what,
                    clock(slot.started.elapsed().as_secs()),
                    last_line(&slot.log)
                ),
                None => format!("  worker {w}: idle"),
            });
        }
        let rest = &s.workers[shown..];
        if !rest.is_empty() {
            let busy = rest.iter().filter(|w| w.is_some()).count();
            lines.push(format!("  … {} more workers ({busy} running)", rest.len()));
        }
        lines.into_iter().map(|l| crate::progress::fit(&l, cols)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_log_s_last_line_and_short_clocks() {
        let dir = std::env::temp_dir().join(format!("vispred-board-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let log = dir.join("log.txt");
        std::fs::write(&log, "first\niteration 2: solve rate 0.8\n\n").unwrap();
        assert_eq!(last_line(&log), "iteration 2: solve rate 0.8");
        assert_eq!(last_line(&dir.join("none")), "");
        assert_eq!((clock(65), clock(3725)), ("1m05s".to_string(), "1h02m".to_string()));
    }

    #[test]
    fn the_board_fits_the_terminal() {
        let dir = std::env::temp_dir().join(format!("vispred-board-fit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let log = dir.join("log.txt");
        std::fs::write(&log, format!("iteration 3: {}\n", "x".repeat(300))).unwrap();
        let board = Board::new(8, 30);
        let mut s = board.lock();
        for w in 0..30 {
            s.workers[w] = Some(Slot { what: "coffee ours seed 12".into(), log: log.clone(), started: Instant::now() });
        }
        for (cols, rows) in [(80, 24), (200, 50), (20, 5)] {
            let lines = board.lines(&s, cols, rows);
            assert!(lines.len() < rows, "{cols}x{rows}: {} lines", lines.len());
            assert!(lines.iter().all(|l| l.chars().count() < cols), "{cols}x{rows}: {lines:?}");
            assert!(lines[1].ends_with('…'), "{lines:?}");
            let summed = lines.last().unwrap().contains(" more ");
            assert_eq!(summed, 31 > rows - 1, "{cols}x{rows}: {lines:?}");
        }
        drop(s);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
