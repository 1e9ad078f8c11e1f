//! What a terminal shows of `vispred sweep`'s board and `vispred learn`'s progress bar: the
//! binary runs on a pseudo-terminal of a given size (its size set with `TIOCSWINSZ`, and
//! `$COLUMNS` set to a wrong value, so the kernel's answer must win), its output is replayed
//! through a small VT100 screen (printing with automatic wrap at the last column, CR, LF with
//! scrolling, cursor up, erase in line), and the screen is checked after every line feed and
//! escape sequence: a redrawn line never wraps, and no stale copy of the board or the bar stays
//! on the screen.

use std::io::Read;
use std::os::fd::{FromRawFd, OwnedFd};
use std::path::Path;
use std::process::{Command, Stdio};

mod common;

use common::{CoverSweep, temp_dir};

/// Runs the binary with `args` on a new pseudo-terminal of `cols` × `rows` (standard output
/// and standard error both on it) and returns everything it wrote.
fn on_pty(cols: u16, rows: u16, args: &[&str], cache: &Path) -> (Option<i32>, Vec<u8>) {
    // SAFETY: plain libc calls on descriptors this function owns; `name` is a buffer of the
    // size given to ptsname_r.
    let (master, slave) = unsafe {
        let m = libc::posix_openpt(libc::O_RDWR | libc::O_NOCTTY);
        assert!(m >= 0, "posix_openpt: {}", std::io::Error::last_os_error());
        assert_eq!(libc::grantpt(m), 0);
        assert_eq!(libc::unlockpt(m), 0);
        let mut name = [0 as libc::c_char; 128];
        assert_eq!(libc::ptsname_r(m, name.as_mut_ptr(), name.len()), 0);
        let ws = libc::winsize { ws_row: rows, ws_col: cols, ws_xpixel: 0, ws_ypixel: 0 };
        assert_eq!(libc::ioctl(m, libc::TIOCSWINSZ, &ws), 0);
        let s = libc::open(name.as_ptr(), libc::O_RDWR | libc::O_NOCTTY);
        assert!(s >= 0, "open pty slave: {}", std::io::Error::last_os_error());
        (OwnedFd::from_raw_fd(m), OwnedFd::from_raw_fd(s))
    };
    let mut child = Command::new(env!("CARGO_BIN_EXE_vispred"))
        .args(args)
        .env("VISPRED_CACHE_DIR", cache)
        .env("COLUMNS", "300")
        .env("LINES", "100")
        .stdin(Stdio::null())
        .stdout(Stdio::from(slave.try_clone().unwrap()))
        .stderr(Stdio::from(slave))
        .spawn()
        .unwrap();
    // The slave's last descriptor is the child's now: reading the master ends (EIO) when the
    // child and everything it started have closed it.
    let mut out = Vec::new();
    let mut master = std::fs::File::from(master);
    let mut buf = [0u8; 8192];
    loop {
        match master.read(&mut buf) {
            Ok(0) | Err(_) => break,
            Ok(n) => out.extend_from_slice(&buf[..n]),
        }
    }
    (child.wait().unwrap().code(), out)
}

/// A VT100 screen, as much of it as vispred's output uses.
struct Screen {
    cols: usize,
    grid: Vec<Vec<char>>,
    row: usize,
    col: usize,
    /// The last column was written: the next printable character goes to the next row.
    pending_wrap: bool,
    /// The rows (as they were) that a printable character wrapped out of.
    wrapped: Vec<String>,
    unknown: Vec<String>,
}

impl Screen {
    fn new(cols: usize, rows: usize) -> Screen {
        Screen {
            cols,
            grid: vec![vec![' '; cols]; rows],
            row: 0,
            col: 0,
            pending_wrap: false,
            wrapped: Vec::new(),
            unknown: Vec::new(),
        }
    }

    fn rows(&self) -> Vec<String> {
        self.grid.iter().map(|r| r.iter().collect::<String>().trim_end().to_string()).collect()
    }

    fn line_feed(&mut self) {
        if self.row + 1 == self.grid.len() {
            self.grid.remove(0);
            self.grid.push(vec![' '; self.cols]);
        } else {
            self.row += 1;
        }
    }

    fn print(&mut self, c: char) {
        if self.pending_wrap {
            self.wrapped.push(self.rows()[self.row].clone());
            self.line_feed();
            self.col = 0;
            self.pending_wrap = false;
        }
        self.grid[self.row][self.col] = c;
        if self.col + 1 == self.cols {
            self.pending_wrap = true;
        } else {
            self.col += 1;
        }
    }

    fn csi(&mut self, params: &str, end: char) {
        let n = params.parse::<usize>().unwrap_or(1).max(1);
        self.pending_wrap = false;
        match (end, params) {
            ('A', _) => self.row = self.row.saturating_sub(n),
            ('K', "2") => self.grid[self.row].fill(' '),
            ('K', "" | "0") => self.grid[self.row][self.col..].fill(' '),
            _ => self.unknown.push(format!("ESC[{params}{end}")),
        }
    }

    /// Feeds `text`, calling `check` after every line feed and escape sequence.
    fn feed(&mut self, text: &str, mut check: impl FnMut(&Screen)) {
        let mut chars = text.chars().peekable();
        while let Some(c) = chars.next() {
            match c {
                '\r' => {
                    self.col = 0;
                    self.pending_wrap = false;
                }
                '\n' => {
                    self.line_feed();
                    self.pending_wrap = false;
                    check(self);
                }
                '\x1b' if chars.peek() == Some(&'[') => {
                    // What was drawn up to here is on the screen until the sequence acts.
                    check(self);
                    chars.next();
                    let mut params = String::new();
                    while let Some(&p) = chars.peek() {
                        if p.is_ascii_digit() || p == ';' {
                            params.push(p);
                            chars.next();
                        } else {
                            break;
                        }
                    }
                    let end = chars.next().unwrap_or('?');
                    self.csi(&params, end);
                    check(self);
                }
                c if c.is_control() => self.unknown.push(format!("{c:?}")),
                c => self.print(c),
            }
        }
    }
}

/// Replays `out` on a `cols` × `rows` screen. `redrawn` tells the rows drawn in place (the
/// board's or the bar's) by a key: the same key twice on the screen at once is a stale copy.
/// Returns the final screen and the most rows that were ever on screen at once.
fn replay(out: &[u8], cols: usize, rows: usize, redrawn: impl Fn(&str) -> Option<String>) -> (Vec<String>, usize) {
    let text = String::from_utf8_lossy(out);
    let mut screen = Screen::new(cols, rows);
    let mut most = 0;
    let mut stale: Option<Vec<String>> = None;
    screen.feed(&text, |s| {
        let keys: Vec<String> = s.rows().iter().filter_map(|r| redrawn(r)).collect();
        most = most.max(keys.len());
        let mut sorted = keys.clone();
        sorted.sort();
        sorted.dedup();
        if sorted.len() != keys.len() && stale.is_none() {
            stale = Some(s.rows());
        }
    });
    assert!(stale.is_none(), "{cols}x{rows}: a stale copy stays on the screen:\n{}", stale.unwrap().join("\n"));
    let wrapped: Vec<&String> = screen.wrapped.iter().filter(|r| redrawn(r).is_some()).collect();
    assert!(wrapped.is_empty(), "{cols}x{rows}: redrawn lines wrapped: {wrapped:#?}");
    assert!(screen.unknown.is_empty(), "{cols}x{rows}: unexpected output {:?}", screen.unknown);
    for r in screen.rows() {
        assert!(r.chars().count() <= cols, "{r}");
    }
    (screen.rows(), most)
}

/// The board's rows: the overall bar, and each worker's line by its number.
fn board_row(row: &str) -> Option<String> {
    if row.starts_with("sweep [") {
        return Some("bar".into());
    }
    let rest = row.strip_prefix("  worker ")?;
    let (n, _) = rest.split_once(':')?;
    n.chars().all(|c| c.is_ascii_digit()).then(|| format!("worker {n}"))
}

#[test]
fn the_sweep_board_fits_80x24_and_200x50_and_leaves_nothing_behind() {
    for (cols, rows) in [(80u16, 24u16), (200, 50)] {
        let dir = temp_dir("terminal");
        let (db, runs) = (dir.join("r.db"), dir.join("runs"));
        let sweep = CoverSweep {
            approaches: "ours,no-invent",
            seeds: "1,2",
            num_tasks: 3,
            workers: 2,
            sets: &["learn.iterations=1"],
        };
        let args = sweep.args(&db, &runs);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let (code, out) = on_pty(cols, rows, &args, &dir.join("cache"));
        let text = String::from_utf8_lossy(&out);
        assert_eq!(code, Some(0), "{text}");
        let (screen, most) = replay(&out, cols as usize, rows as usize, board_row);
        assert_eq!(most, 3, "{cols}x{rows}: the bar and two workers were drawn\n{text}");
        assert!(screen.iter().all(|r| board_row(r).is_none()), "{cols}x{rows}: the board is cleared:\n{screen:#?}");
        assert!(screen.iter().any(|r| r.starts_with("sweep: done")), "{screen:#?}");
        // Every finished run's line is on the screen once, none eaten by a redraw.
        for k in 1..=4 {
            let n = screen.iter().filter(|r| r.starts_with(&format!("[{k}/4] "))).count();
            assert_eq!(n, 1, "{cols}x{rows}: run {k}: {screen:#?}");
        }
    }
}

/// A progress bar's row: `   exploration [###...] 3/5 0.1 s`, by its phase.
fn bar_row(row: &str) -> Option<String> {
    let (phase, rest) = row.trim_start().split_once(" [")?;
    let bar = rest.starts_with(['#', '.']) && phase.chars().all(|c| c.is_ascii_lowercase() || c == ' ');
    bar.then(|| "bar".to_string())
}

#[test]
fn the_progress_bar_of_learn_fits_a_narrow_terminal() {
    let dir = temp_dir("terminal-learn");
    let out_dir = dir.join("run");
    let args = [
        "learn",
        "--env",
        "cover",
        "--num-tasks",
        "2",
        "--set",
        "learn.iterations=1",
        "--out",
        out_dir.to_str().unwrap(),
    ];
    for (cols, rows) in [(40u16, 24u16), (80, 24)] {
        let _ = std::fs::remove_dir_all(&out_dir);
        let (code, out) = on_pty(cols, rows, &args, &dir.join("cache"));
        let text = String::from_utf8_lossy(&out);
        assert_eq!(code, Some(0), "{text}");
        assert!(text.contains("\x1b[2K"), "the bar was drawn on the terminal: {text}");
        let (screen, most) = replay(&out, cols as usize, rows as usize, bar_row);
        assert_eq!(most, 1, "{cols}x{rows}: {text}");
        assert!(screen.iter().all(|r| bar_row(r).is_none()), "{cols}x{rows}: the bar is cleared:\n{screen:#?}");
    }
}
