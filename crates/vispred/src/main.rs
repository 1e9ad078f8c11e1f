//! The `vispred` command line.
//!
//! The top-level modules form layers; a module uses only modules below it, never one above
//! (`tests/layering.rs` checks this against the sources):
//!
//! - `cmd`: one module per subcommand; the only layer that uses all the others.
//! - `cli`: the command-line definitions (clap); uses `config` for the settings' help.
//! - `results`: the results database.
//! - `config`: settings from config files and `--set`.
//! - `progress`: the progress bar on standard error.
//! - `exit`: the error every command returns and its exit code; a leaf.
//!
//! `exit`, `config`, `cli` and `results` never use `cmd`: a command is built from them, not
//! the other way round.
//!
//! Exit codes: 0 success; 1 a plan given to `validate` is invalid; 2 bad usage or bad input
//! (the message names the file, line and column); for `plan`, 12 when the task is proven
//! unsolvable, 22 out of memory and 23 on timeout, as Fast Downward does.

mod cli;
mod cmd;
mod config;
mod exit;
mod progress;
mod results;

use std::process::ExitCode;

use clap::Parser;

/// A closed standard output (`vispred ... | head`) ends the process quietly, as it ends
/// other Unix tools. SIGPIPE stays ignored (Rust's default) because the sandbox talks to its
/// worker processes through pipes, and a worker that dies must be an error, not the end of
/// vispred; so the failed print's panic is caught here instead.
fn quiet_on_closed_stdout() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let msg = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if msg.starts_with("failed printing to stdout") && msg.contains("Broken pipe") {
            std::process::exit(141);
        }
        default(info);
    }));
}

fn main() -> ExitCode {
    quiet_on_closed_stdout();
    let cli = match cli::Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return clap_exit(e),
    };
    log_to_stderr(cli.verbose);
    match cmd::run(cli) {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            cmd::run_log::error_line(&format!("error: {}", error_text(&e.message)));
            ExitCode::from(e.code)
        }
    }
}

/// Library `tracing` events go to standard error (standard output may be a plan file or the
/// sandbox worker's protocol), filtered by `RUST_LOG` if it is set, else by `-v`.
fn log_to_stderr(verbose: u8) {
    use tracing_subscriber::EnvFilter;
    let level = match verbose {
        0 => "warn",
        1 => "info",
        2 => "debug",
        _ => "trace",
    };
    use tracing_subscriber::prelude::*;
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(level));
    // A run's log.txt gets at least the info events, whatever the terminal shows.
    let logged =
        EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(if verbose == 0 { "info" } else { level }));
    let ansi = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let terminal = tracing_subscriber::fmt::layer().with_writer(std::io::stderr).with_ansi(ansi).with_filter(filter);
    let file =
        tracing_subscriber::fmt::layer().with_writer(cmd::run_log::LogWriter).with_ansi(false).with_filter(logged);
    // A second subscriber cannot be set; there is none before this one.
    let _ = tracing_subscriber::registry().with(terminal).with(file).try_init();
}

/// The longest error message printed whole; a longer one (a 10 KB name echoed back) is cut.
const MAX_ERROR_CHARS: usize = 4_000;

/// An error message as it reaches the terminal. Messages carry text from outside (a server's
/// error body, a model's names, a file's content), so control characters are escaped here
/// whatever their source, keeping line breaks (Starlark's diagnostics span lines).
fn error_text(message: &str) -> String {
    let safe = vispred_core::text::escape_control_keep_lines(message);
    vispred_core::text::truncate_chars(&safe, MAX_ERROR_CHARS).into_owned()
}

/// `--help` and `--version` print normally; usage errors become one line and exit code 2.
fn clap_exit(e: clap::Error) -> ExitCode {
    use clap::error::ErrorKind;
    match e.kind() {
        ErrorKind::DisplayHelp | ErrorKind::DisplayVersion | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
            let _ = e.print();
            if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
                ExitCode::from(2)
            } else {
                ExitCode::SUCCESS
            }
        }
        _ => {
            eprintln!("{}", usage_error_line(&e.render().to_string()));
            ExitCode::from(2)
        }
    }
}

/// clap's usage error as one line: its first paragraph, then its tips (clap's "a similar
/// subcommand exists: 'learn'", the "did you mean" of mistyped subcommands, flags and values).
fn usage_error_line(rendered: &str) -> String {
    let lines: Vec<&str> = rendered.lines().map(str::trim).collect();
    let first: Vec<&str> = lines.iter().copied().take_while(|l| !l.is_empty()).collect();
    let tips: Vec<&str> = lines.iter().copied().filter(|l| l.starts_with("tip:")).collect();
    let mut hint = tips.join("; ");
    if !hint.is_empty() {
        hint.push_str("; ");
    }
    format!("{} ({hint}see --help)", first.join(" ").trim_end_matches('.'))
}
