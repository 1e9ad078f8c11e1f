//! A one-line progress bar on standard error, drawn only when standard error is a terminal
//! (so logs and pipes get the plain lines and nothing else). Hand-written rather than a
//! dependency: one line, a phase name, a count and the elapsed time is all `learn` needs.
//! Whatever is redrawn in place is cut to the terminal's width ([`fit`]): a line that wraps
//! takes two rows, and moving the cursor back over it would leave a stale copy behind.

use std::io::Write;
use std::time::{Duration, Instant};

/// The bar of the current phase.
pub struct Progress {
    enabled: bool,
    phase: String,
    total: usize,
    done: usize,
    started: Instant,
    last_draw: Option<Instant>,
    /// The phase's count reached its total: the bar is off the screen until the next phase,
    /// so a line printed by anyone after a finished phase never lands on a stale bar.
    finished: bool,
}

impl Progress {
    /// A bar that draws if standard error is a terminal.
    pub fn new() -> Self {
        let enabled = std::io::IsTerminal::is_terminal(&std::io::stderr());
        Progress {
            enabled,
            phase: String::new(),
            total: 0,
            done: 0,
            started: Instant::now(),
            last_draw: None,
            finished: false,
        }
    }

    /// Starts a phase of `total` steps (0 when unknown).
    pub fn phase(&mut self, name: &str, total: usize) {
        self.phase = name.to_string();
        self.total = total;
        self.done = 0;
        self.started = Instant::now();
        self.last_draw = None;
        self.finished = false;
        self.draw();
    }

    /// One step of the current phase done.
    pub fn tick(&mut self) {
        self.done += 1;
        if self.total > 0 && self.done >= self.total {
            self.clear();
            self.finished = true;
            return;
        }
        // Redraw at most ten times a second: a terminal is slower than a tick.
        if self.last_draw.is_none_or(|t| t.elapsed() >= Duration::from_millis(100)) {
            self.draw();
        }
    }

    /// Erases the bar so that a normal line can be printed where it was.
    pub fn clear(&mut self) {
        if self.enabled {
            let mut err = std::io::stderr().lock();
            let _ = write!(err, "\r\x1b[2K");
            let _ = err.flush();
        }
    }

    /// Prints a line to standard output above the bar.
    pub fn println(&mut self, line: &str) {
        self.clear();
        println!("{line}");
        let _ = std::io::stdout().flush();
        self.draw();
    }

    fn draw(&mut self) {
        if !self.enabled || self.phase.is_empty() || self.finished {
            return;
        }
        self.last_draw = Some(Instant::now());
        let line = fit(&render(&self.phase, self.done, self.total, self.started.elapsed()), terminal_size().0);
        let mut err = std::io::stderr().lock();
        let _ = write!(err, "\r\x1b[2K{line}");
        let _ = err.flush();
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.clear();
    }
}

/// The bar's text: `phase [#####.....] done/total elapsed`.
fn render(phase: &str, done: usize, total: usize, elapsed: Duration) -> String {
    const WIDTH: usize = 24;
    let secs = elapsed.as_secs_f64();
    if total == 0 {
        return format!("{phase:>13}  {done} {secs:.1} s");
    }
    let filled = (done.min(total) * WIDTH) / total;
    format!("{phase:>13} [{}{}] {done}/{total} {secs:.1} s", "#".repeat(filled), ".".repeat(WIDTH - filled))
}

/// The terminal's size on standard error as (columns, rows): the kernel's (`TIOCGWINSZ`),
/// else `$COLUMNS` and `$LINES`, else 80 × 24. Asked at each redraw, so a resized window is
/// followed.
pub fn terminal_size() -> (usize, usize) {
    let mut ws = libc::winsize { ws_row: 0, ws_col: 0, ws_xpixel: 0, ws_ypixel: 0 };
    // SAFETY: TIOCGWINSZ writes one `winsize` through the pointer, which outlives the call.
    let ok = unsafe { libc::ioctl(libc::STDERR_FILENO, libc::TIOCGWINSZ, &mut ws) } == 0;
    let var = |name: &str| std::env::var(name).ok().and_then(|v| v.trim().parse::<usize>().ok()).filter(|&n| n > 0);
    let cols = if ok && ws.ws_col > 0 { usize::from(ws.ws_col) } else { var("COLUMNS").unwrap_or(80) };
    let rows = if ok && ws.ws_row > 0 { usize::from(ws.ws_row) } else { var("LINES").unwrap_or(24) };
    (cols, rows)
}

/// `line` made safe to redraw on a terminal `width` columns wide: control characters (a
/// child's escape sequences, tabs) become spaces, and it is cut to `width - 1` characters,
/// ending in `…` when cut. One column is left free because some terminals wrap as soon as the
/// last column is written.
pub fn fit(line: &str, width: usize) -> String {
    let room = width.saturating_sub(1).max(1);
    let clean = line.chars().map(|c| if c.is_control() { ' ' } else { c });
    if line.chars().count() <= room {
        return clean.collect();
    }
    clean.take(room - 1).chain(['…']).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_are_cut_to_the_width_with_an_ellipsis() {
        assert_eq!(fit("short", 80), "short");
        let long = "x".repeat(200);
        let cut = fit(&long, 80);
        assert_eq!(cut.chars().count(), 79);
        assert!(cut.ends_with('…'));
        assert_eq!(fit("a\tb\x1b[2Kc", 80), "a b [2Kc");
        assert_eq!(fit("abc", 1), "…");
    }

    #[test]
    fn the_bar_fills_with_the_count_and_never_overflows() {
        let zero = render("exploration", 0, 4, Duration::ZERO);
        assert!(zero.contains(&format!("[{}]", ".".repeat(24))), "{zero}");
        let half = render("exploration", 2, 4, Duration::ZERO);
        assert!(half.contains(&format!("[{}{}]", "#".repeat(12), ".".repeat(12))), "{half}");
        let over = render("exploration", 9, 4, Duration::ZERO);
        assert!(over.contains(&format!("[{}]", "#".repeat(24))), "{over}");
        assert!(over.contains("9/4"));
        let unknown = render("selection", 3, 0, Duration::from_millis(1500));
        assert!(unknown.contains("selection") && unknown.contains("1.5 s") && !unknown.contains('['), "{unknown}");
    }
}
