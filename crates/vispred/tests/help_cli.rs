//! `--help` reads like a clap-based tool's: wrapped to the terminal's width (here `COLUMNS`,
//! as standard output is a pipe), and never wider than 100 columns however wide it is.

use std::process::Command;

/// The widest line of `vispred ARGS --help` (in characters) with `COLUMNS=columns`.
fn widest(args: &[&str], columns: u16) -> usize {
    let o = Command::new(env!("CARGO_BIN_EXE_vispred"))
        .args(args)
        .arg("--help")
        .env("COLUMNS", columns.to_string())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).lines().map(|l| l.chars().count()).max().unwrap_or(0)
}

#[test]
fn help_is_wrapped_to_the_terminal_and_at_most_100_columns() {
    for args in [&[][..], &["learn"], &["eval"], &["sweep"], &["report"]] {
        assert!(widest(args, 80) <= 80, "{args:?} at 80 columns");
        let wide = widest(args, 300);
        assert!(wide <= 100, "{args:?} at 300 columns: {wide}");
    }
}
