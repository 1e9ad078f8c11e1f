//! Mistyped subcommands, flags and names get a "did you mean": clap's for subcommands, flags
//! and choices, vispred's for environments, approaches, perception profiles and settings.

mod common;

use common::{text, vispred_fresh};

/// `args` fail with exit code 2 and one line that suggests `meant`.
fn suggests(args: &[&str], meant: &str) {
    let o = vispred_fresh(args);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {t}");
    assert_eq!(t.trim().lines().count(), 1, "{args:?}: one line: {t}");
    assert!(t.contains(meant), "{args:?} should suggest {meant}: {t}");
}

#[test]
fn mistyped_subcommands_flags_and_choices_get_clap_suggestions() {
    suggests(&["lern"], "'learn'");
    suggests(&["learn", "--aproach", "ours", "--env", "cover"], "'--approach'");
    suggests(&["learn", "--env", "cover", "--approach", "our"], "'ours'");
    suggests(&["eval", "--env", "cover", "--approach", "oracle", "--perception", "replya"], "'replay'");
}

#[test]
fn mistyped_environments_approaches_profiles_and_settings_get_suggestions() {
    suggests(&["learn", "--env", "cvoer"], "did you mean `cover`?");
    suggests(&["envs", "describe", "blcoks"], "did you mean `blocks`?");
    suggests(&["sweep", "--dry-run", "--db", "/nonexistent/x.sqlite", "--envs", "cvoer"], "did you mean `cover`?");
    suggests(
        &["sweep", "--dry-run", "--db", "/nonexistent/x.sqlite", "--approaches", "sympred"],
        "did you mean `sym-pred`?",
    );
    suggests(
        &[
            "eval",
            "--env",
            "cover",
            "--approach",
            "oracle",
            "--perception-profile",
            "unifrm-5",
            "--out",
            "/nonexistent/x",
        ],
        "did you mean `uniform-5`?",
    );
    suggests(&["envs", "describe", "cover", "--set", "learn.iteratons=2"], "did you mean `learn.iterations`?");
}
