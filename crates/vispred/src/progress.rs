//! A one-line progress bar on standard error, drawn only when standard error is a terminal
//! (so logs and pipes get the plain lines and nothing else). Hand-written rather than a
//! dependency: one line, a phase name, a count and the elapsed time is all `learn` needs.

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
}

impl Progress {
    /// A bar that draws if standard error is a terminal.
    pub fn new() -> Self {
        let enabled = std::io::IsTerminal::is_terminal(&std::io::stderr());
        Progress { enabled, phase: String::new(), total: 0, done: 0, started: Instant::now(), last_draw: None }
    }

    /// Starts a phase of `total` steps (0 when unknown).
    pub fn phase(&mut self, name: &str, total: usize) {
        self.phase = name.to_string();
        self.total = total;
        self.done = 0;
        self.started = Instant::now();
        self.last_draw = None;
        self.draw();
    }

    /// One step of the current phase done.
    pub fn tick(&mut self) {
        self.done += 1;
        // Redraw at most ten times a second: a terminal is slower than a tick.
        if self.last_draw.is_none_or(|t| t.elapsed() >= Duration::from_millis(100)) || self.done == self.total {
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
        if !self.enabled || self.phase.is_empty() {
            return;
        }
        self.last_draw = Some(Instant::now());
        let line = render(&self.phase, self.done, self.total, self.started.elapsed());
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

#[cfg(test)]
mod tests {
    use super::*;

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
