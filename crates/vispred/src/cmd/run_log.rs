//! `log.txt` in a run directory: every line the command printed (the `println!`,
//! `print!` and `eprintln!` of `cmd`, which `cmd/mod.rs` routes here, and what it passes to
//! [`line`] and [`log_only`]), the library log (the `tracing` layer [`file_layer`] that
//! `main.rs` installs) and the error the run ended with. Opened by the command once it has a
//! run directory; until then, and in commands without one, lines only reach the terminal.
//!
//! A sweep runs each cell with its standard output and error already in the cell's
//! `log.txt`; such a run writes nothing more into it.

use std::fs::File;
use std::io::Write;
use std::path::Path;
use std::sync::Mutex;

use crate::exit::Exit;

/// The open log, if the command has a run directory.
static LOG: Mutex<Option<File>> = Mutex::new(None);

fn with_log(f: impl FnOnce(&mut File)) {
    if let Some(file) = LOG.lock().unwrap_or_else(|e| e.into_inner()).as_mut() {
        f(file);
    }
}

/// Whether standard output is the file at `path` already (a sweep's cell).
fn stdout_is(path: &Path) -> bool {
    use std::os::fd::AsFd;
    use std::os::unix::fs::MetadataExt;
    let Ok(target) = std::fs::metadata(path) else { return false };
    let Ok(fd) = std::io::stdout().as_fd().try_clone_to_owned() else { return false };
    File::from(fd).metadata().is_ok_and(|m| m.dev() == target.dev() && m.ino() == target.ino())
}

/// Starts `dir/log.txt` (appending to it with `append`, as a resumed run does) with the
/// command line, unless standard output goes there already.
pub fn open(dir: &Path, append: bool) -> Result<(), Exit> {
    let path = dir.join("log.txt");
    if stdout_is(&path) {
        return Ok(());
    }
    let file = std::fs::OpenOptions::new()
        .create(true)
        .write(true)
        .append(append)
        .truncate(!append)
        .open(&path)
        .map_err(|e| Exit::input(format!("cannot write {}: {e}", path.display())))?;
    *LOG.lock().unwrap_or_else(|e| e.into_inner()) = Some(file);
    let args: Vec<String> = std::env::args().skip(1).collect();
    log_only(&format!("$ vispred {}", args.join(" ")));
    Ok(())
}

/// Writes `text` to the log only (what reached the terminal another way, or the error line).
pub fn log_only(text: &str) {
    with_log(|f| {
        let _ = writeln!(f, "{text}");
    });
}

/// Prints `text` and a line break on standard output, and logs it.
pub fn line(text: &str) {
    std::println!("{text}");
    log_only(text);
}

/// Prints `text` on standard output as it is, and logs it.
pub fn text(text: &str) {
    std::print!("{text}");
    with_log(|f| {
        let _ = f.write_all(text.as_bytes());
    });
}

/// Prints `text` and a line break on standard error, and logs it.
pub fn error_line(text: &str) {
    std::eprintln!("{text}");
    log_only(text);
}

/// The log as a `tracing` writer: events go to the run's log once it is open, and nowhere
/// before.
#[derive(Clone, Copy, Default)]
pub struct LogWriter;

impl Write for LogWriter {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        with_log(|f| {
            let _ = f.write_all(buf);
        });
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl<'a> tracing_subscriber::fmt::MakeWriter<'a> for LogWriter {
    type Writer = LogWriter;

    fn make_writer(&'a self) -> Self::Writer {
        LogWriter
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_reach_the_log_once_it_is_open() {
        let dir = std::env::temp_dir().join(format!("vispred-run-log-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        line("before");
        open(&dir, false).unwrap();
        line("after");
        error_line("error: bad");
        let _ = LogWriter.write(b"INFO an event\n");
        *LOG.lock().unwrap() = None;
        let log = std::fs::read_to_string(dir.join("log.txt")).unwrap();
        assert!(log.starts_with("$ vispred") && log.contains("after\nerror: bad\nINFO an event\n"), "{log}");
        assert!(!log.contains("before"), "{log}");
    }
}
