//! The environment's process: started with the run directory as its working directory and
//! without secrets in its environment, one JSON-RPC request at a time over its stdin, each
//! response read by a thread so that a call can time out, its stderr appended to a log whose
//! last line error messages quote (docs/env-protocol.md §1).

use std::io::{BufRead, BufReader, Read, Write};
use std::path::PathBuf;
use std::process::{ChildStdin, Command, Stdio};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use serde_json::{Value, json};

/// How to start an environment.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ChildSpec {
    /// The program and its arguments.
    pub argv: Vec<String>,
    /// Its working directory (the run directory); `None`: vispred's own.
    pub cwd: Option<PathBuf>,
    /// Where its stderr goes (appended); `None`: kept in memory only (last line).
    pub log: Option<PathBuf>,
    /// The time limit of one call; `None`: none.
    pub timeout: Option<Duration>,
}

impl ChildSpec {
    /// The command as the user wrote it, for messages.
    pub fn display(&self) -> String {
        self.argv.join(" ")
    }
}

/// The longest response line read (images travel inside lines).
pub const MAX_LINE: usize = 256 << 20;

/// What went wrong with one call, before it is put into words with the method's name.
#[derive(Clone, Debug, PartialEq)]
pub enum Fault {
    /// The process could not be started.
    Spawn(String),
    /// It exited (or closed its stdout) before answering.
    Exited(String),
    /// It did not answer within the time limit (and was killed).
    Timeout(Duration),
    /// Its line was not a JSON-RPC response.
    Garbled(String),
    /// The response's id is not the request's.
    WrongId { want: u64, got: String },
    /// A JSON-RPC error response.
    Rpc { code: i64, message: String, field: Option<String> },
}

impl Fault {
    /// Whether restarting the process may help: it went away, it did not misbehave.
    pub fn is_exit(&self) -> bool {
        matches!(self, Fault::Exited(_))
    }
}

/// A running environment process.
pub struct Child {
    process: std::process::Child,
    /// Lines for the writer thread: a child that stops reading cannot block a call past its
    /// time limit (the write waits in that thread, not in the caller).
    stdin: Option<mpsc::Sender<String>>,
    writer: Option<std::thread::JoinHandle<()>>,
    lines: Receiver<Result<String, String>>,
    last_stderr: Arc<Mutex<String>>,
    /// Signals that stderr reached its end (so its last line is read).
    stderr_done: Receiver<()>,
    next_id: u64,
    timeout: Option<Duration>,
}

/// Variables that may hold secrets never reach an environment (docs/env-protocol.md §1).
pub fn is_secret(name: &str) -> bool {
    let upper = name.to_ascii_uppercase();
    upper.ends_with("_KEY")
        || upper.ends_with("_TOKEN")
        || upper.ends_with("_SECRET")
        || upper.starts_with("VISPRED_VLM_")
}

impl Child {
    pub fn spawn(spec: &ChildSpec) -> Result<Child, Fault> {
        let (program, args) =
            spec.argv.split_first().ok_or_else(|| Fault::Spawn("the environment command is empty".into()))?;
        let mut cmd = Command::new(program);
        cmd.args(args).stdin(Stdio::piped()).stdout(Stdio::piped()).stderr(Stdio::piped());
        // A group of its own, so that stopping it stops what it started (`sh script` → world).
        std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
        if let Some(dir) = &spec.cwd {
            cmd.current_dir(dir);
        }
        for (name, _) in std::env::vars_os() {
            if name.to_str().is_none_or(is_secret) {
                cmd.env_remove(&name);
            }
        }
        let mut process = cmd.spawn().map_err(|e| Fault::Spawn(format!("cannot start `{program}`: {e}")))?;
        let (stdout, stderr) = match (process.stdout.take(), process.stderr.take()) {
            (Some(o), Some(e)) => (o, e),
            _ => return Err(Fault::Spawn("the environment's pipes were not opened".into())),
        };
        let last_stderr = Arc::new(Mutex::new(String::new()));
        let (done, stderr_done) = mpsc::channel();
        spawn_stderr_reader(stderr, spec.log.clone(), last_stderr.clone(), done);
        // Bounded: a child that floods stdout between calls waits instead of filling memory.
        let (tx, lines) = mpsc::sync_channel(4);
        std::thread::Builder::new()
            .name("env-stdout".into())
            .spawn(move || read_lines(BufReader::new(stdout), &tx))
            .map_err(|e| Fault::Spawn(format!("cannot start a reader thread: {e}")))?;
        let stdin =
            process.stdin.take().ok_or_else(|| Fault::Spawn("the environment's stdin was not opened".into()))?;
        let (to_child, outbox) = mpsc::channel::<String>();
        let writer = std::thread::Builder::new()
            .name("env-stdin".into())
            .spawn(move || write_lines(stdin, &outbox))
            .map_err(|e| Fault::Spawn(format!("cannot start a writer thread: {e}")))?;
        Ok(Child {
            stdin: Some(to_child),
            writer: Some(writer),
            process,
            lines,
            last_stderr,
            stderr_done,
            next_id: 1,
            timeout: spec.timeout,
        })
    }

    /// The last line the process wrote to stderr (empty if none).
    pub fn last_stderr(&self) -> String {
        self.last_stderr.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    /// Sends one request and waits for its response's `result`.
    pub fn call(&mut self, method: &str, params: Value) -> Result<Value, Fault> {
        let id = self.next_id;
        self.next_id += 1;
        let request = json!({"jsonrpc": "2.0", "id": id, "method": method, "params": params});
        self.send_line(&request.to_string())?;
        let line = match self.timeout {
            Some(t) => match self.lines.recv_timeout(t) {
                Ok(line) => line,
                Err(RecvTimeoutError::Timeout) => {
                    self.kill();
                    return Err(Fault::Timeout(t));
                }
                Err(RecvTimeoutError::Disconnected) => Err("it closed its stdout".to_string()),
            },
            None => self.lines.recv().unwrap_or_else(|_| Err("it closed its stdout".to_string())),
        };
        let line = line.map_err(|why| Fault::Exited(self.exit_status(&why)))?;
        parse_response(&line, id)
    }

    /// Queues a raw line for the child (tests send garbage this way). A write that fails
    /// (the child went away) shows as the child's exit when its answer is awaited.
    pub fn send_line(&mut self, line: &str) -> Result<(), Fault> {
        let stdin = self.stdin.as_ref().ok_or_else(|| Fault::Exited("its stdin is closed".into()))?;
        stdin.send(format!("{line}\n")).map_err(|_| Fault::Exited(self.exit_status("writing to it failed")))
    }

    /// "it exited with status 3" when it did, else `why`.
    fn exit_status(&mut self, why: &str) -> String {
        // Give a process that is going away a moment to be reaped.
        for _ in 0..20 {
            if let Ok(Some(status)) = self.process.try_wait() {
                // Its last words are in the pipe still: let the reader get to them.
                let _ = self.stderr_done.recv_timeout(Duration::from_millis(500));
                return format!("it exited ({status})");
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        why.to_string()
    }

    fn kill(&mut self) {
        // The whole group the child leads (its pid is the group's id), then the child itself.
        if let Ok(pid) = i32::try_from(self.process.id()) {
            // SAFETY: kill(2) with a negative pid signals a process group; no memory is involved.
            unsafe {
                libc::kill(-pid, libc::SIGKILL);
            }
        }
        let _ = self.process.kill();
        let _ = self.process.wait();
    }
}

impl Drop for Child {
    /// Closes stdin (the signal to exit), waits up to 2 s, then kills.
    fn drop(&mut self) {
        drop(self.stdin.take());
        // The writer closes the pipe when its queue ends; a child that never reads keeps it
        // blocked, so it is not waited for here (killing the child below ends the write).
        for _ in 0..200 {
            if let Ok(Some(_)) = self.process.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        self.kill();
        if let Some(w) = self.writer.take() {
            let _ = w.join();
        }
    }
}

/// Writes queued lines to the child's stdin until the queue ends or a write fails.
fn write_lines(mut stdin: ChildStdin, outbox: &Receiver<String>) {
    for line in outbox {
        if stdin.write_all(line.as_bytes()).and_then(|_| stdin.flush()).is_err() {
            return;
        }
    }
}

/// Reads newline-ended lines of at most [`MAX_LINE`] bytes until end of file.
fn read_lines(mut reader: impl BufRead, tx: &mpsc::SyncSender<Result<String, String>>) {
    loop {
        let mut buf = Vec::new();
        let read = (&mut reader).take(MAX_LINE as u64 + 2).read_until(b'\n', &mut buf);
        let last = matches!(read, Ok(0) | Err(_));
        let sent = match read {
            Ok(0) => tx.send(Err("it closed its stdout".into())),
            Err(e) => tx.send(Err(format!("reading its stdout failed: {e}"))),
            Ok(_) if buf.len() - usize::from(buf.ends_with(b"\n")) > MAX_LINE => {
                tx.send(Ok(format!("<a line longer than {MAX_LINE} bytes>")))
            }
            Ok(_) => match String::from_utf8(buf) {
                Ok(s) => tx.send(Ok(s.trim_end_matches(['\n', '\r']).to_string())),
                Err(_) => tx.send(Ok("<a line that is not UTF-8>".into())),
            },
        };
        if sent.is_err() || last {
            return;
        }
    }
}

fn spawn_stderr_reader(
    stderr: impl Read + Send + 'static,
    log: Option<PathBuf>,
    last: Arc<Mutex<String>>,
    done: mpsc::Sender<()>,
) {
    let _ = std::thread::Builder::new().name("env-stderr".into()).spawn(move || {
        let mut file = log.and_then(|p| std::fs::OpenOptions::new().create(true).append(true).open(p).ok());
        for line in BufReader::new(stderr).split(b'\n') {
            let Ok(line) = line else { break };
            if let Some(f) = file.as_mut() {
                let _ = f.write_all(&line).and_then(|_| f.write_all(b"\n"));
            }
            let text = String::from_utf8_lossy(&line).trim().to_string();
            if !text.is_empty() {
                *last.lock().unwrap_or_else(|e| e.into_inner()) = vispred_core::text::for_message(&text, 300);
            }
        }
        let _ = done.send(());
    });
}

/// The `result` of a response line to request `id`.
fn parse_response(line: &str, id: u64) -> Result<Value, Fault> {
    let shown = || vispred_core::text::for_message(line, 120);
    let mut v: Value =
        serde_json::from_str(line).map_err(|e| Fault::Garbled(format!("its line is not JSON ({e}): {}", shown())))?;
    let Some(obj) = v.as_object_mut() else {
        return Err(Fault::Garbled(format!("its line is not a JSON object: {}", shown())));
    };
    if obj.get("jsonrpc").and_then(Value::as_str) != Some("2.0") {
        return Err(Fault::Garbled(format!("its response lacks \"jsonrpc\": \"2.0\": {}", shown())));
    }
    match obj.get("id") {
        Some(got) if got.as_u64() == Some(id) => {}
        // An error to a request the child could not read carries no id (JSON-RPC 2.0).
        Some(Value::Null) if obj.contains_key("error") => {}
        got => {
            let got = got.map_or("none".to_string(), Value::to_string);
            return Err(Fault::WrongId { want: id, got });
        }
    }
    if let Some(err) = obj.get("error") {
        let code = err.get("code").and_then(Value::as_i64).unwrap_or(0);
        let message = err.get("message").and_then(Value::as_str).unwrap_or("(no message)");
        let field = err.get("data").and_then(|d| d.get("field")).and_then(Value::as_str).map(str::to_string);
        return Err(Fault::Rpc { code, message: vispred_core::text::for_message(message, 500), field });
    }
    obj.remove("result")
        .ok_or_else(|| Fault::Garbled(format!("its response has neither result nor error: {}", shown())))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn responses_are_checked_for_shape_and_id() {
        assert_eq!(parse_response(r#"{"jsonrpc":"2.0","id":3,"result":{"a":1}}"#, 3), Ok(json!({"a": 1})));
        assert!(matches!(parse_response("hello", 1), Err(Fault::Garbled(m)) if m.contains("not JSON")));
        assert!(matches!(parse_response(r#"{"id":1,"result":1}"#, 1), Err(Fault::Garbled(m)) if m.contains("jsonrpc")));
        assert_eq!(
            parse_response(r#"{"jsonrpc":"2.0","id":2,"result":1}"#, 1),
            Err(Fault::WrongId { want: 1, got: "2".into() })
        );
        let e = r#"{"jsonrpc":"2.0","id":1,"error":{"code":-32602,"message":"bad","data":{"field":"skill.args[0]"}}}"#;
        assert_eq!(
            parse_response(e, 1),
            Err(Fault::Rpc { code: -32602, message: "bad".into(), field: Some("skill.args[0]".into()) })
        );
    }

    #[test]
    fn secrets_stay_out_of_the_environment() {
        for name in ["OPENAI_API_KEY", "GEMINI_API_KEY", "HF_TOKEN", "AWS_SECRET", "VISPRED_VLM_BASE_URL"] {
            assert!(is_secret(name), "{name}");
        }
        for name in ["PATH", "HOME", "PYTHONPATH", "KEYBOARD"] {
            assert!(!is_secret(name), "{name}");
        }
    }

    #[test]
    fn a_call_reads_the_answer_and_a_silent_child_times_out() {
        let echo = ChildSpec {
            argv: vec![
                "sh".into(),
                "-c".into(),
                r#"read l; echo '{"jsonrpc":"2.0","id":1,"result":{"ok":true}}'; echo bye >&2; read l; sleep 60"#
                    .into(),
            ],
            cwd: None,
            log: None,
            // Ample for the first answer on a loaded machine; the second never comes.
            timeout: Some(Duration::from_secs(3)),
        };
        let mut child = Child::spawn(&echo).unwrap();
        assert_eq!(child.call("describe", json!({})), Ok(json!({"ok": true})));
        assert!(matches!(child.call("tasks", json!({})), Err(Fault::Timeout(_))), "the silent call is cut off");
        assert_eq!(child.last_stderr(), "bye");
    }

    #[test]
    fn a_child_that_exits_is_reported_with_its_status() {
        let spec = ChildSpec {
            argv: vec!["sh".into(), "-c".into(), "read l; echo dying >&2; exit 3".into()],
            cwd: None,
            log: None,
            timeout: Some(Duration::from_secs(10)),
        };
        let mut child = Child::spawn(&spec).unwrap();
        let Err(Fault::Exited(why)) = child.call("describe", json!({})) else { panic!("expected an exit") };
        assert!(why.contains("exit status: 3"), "{why}");
    }
}
