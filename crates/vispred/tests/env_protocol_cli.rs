//! The environment protocol end to end (docs/env-protocol.md): a built-in world served by
//! `vispred envs serve` and learned through `--env-cmd` gives the model, byte for byte, that
//! the in-process world gives (the protocol's regression test); `envs describe` reads the
//! same through it; a broken environment ends a run with one `error:` line naming the method.

mod common;

use std::path::Path;

use common::{temp_dir, text, vispred};

fn serve(env: &str) -> String {
    format!("{} envs serve {env}", env!("CARGO_BIN_EXE_vispred"))
}

/// Every file of a model folder, by name.
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((p.strip_prefix(dir).unwrap().display().to_string(), std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

/// Learns `env` at `seed` in process and through the protocol and compares the models.
fn same_model_through_the_protocol(env: &str, seeds: &[u64]) {
    for &seed in seeds {
        let dir = temp_dir(&format!("proto-{env}-{seed}"));
        let cache = dir.join("cache");
        let (inside, outside) = (dir.join("in"), dir.join("out"));
        let s = seed.to_string();
        let common = ["--seed", &s, "--num-tasks", "5"];
        let a = vispred(&[&["learn", "--env", env, "--out", inside.to_str().unwrap()], &common[..]].concat(), &cache);
        assert!(a.status.success(), "{}", text(&a));
        let cmd = serve(env);
        let b = vispred(
            &[&["learn", "--env-cmd", &cmd, "--out", outside.to_str().unwrap()], &common[..]].concat(),
            &dir.join("cache2"),
        );
        assert!(b.status.success(), "{}", text(&b));
        let (ma, mb) = (files(&inside.join("model")), files(&outside.join("model")));
        assert!(!ma.is_empty());
        for ((na, fa), (nb, fb)) in ma.iter().zip(&mb) {
            assert_eq!(na, nb, "{env} seed {seed}: the model folders hold different files");
            assert!(fa == fb, "{env} seed {seed}: {na} differs through the protocol");
        }
        assert_eq!(ma.len(), mb.len());
        let results = std::fs::read_to_string(outside.join("results.json")).unwrap();
        let ra: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(inside.join("results.json")).unwrap()).unwrap();
        let rb: serde_json::Value = serde_json::from_str(&results).unwrap();
        assert_eq!(ra["success_rate"], rb["success_rate"], "{env} seed {seed}");
        assert_eq!(ra["learning"]["interactions"], rb["learning"]["interactions"], "{env} seed {seed}");
        assert!(outside.join("env-stderr.log").exists(), "the child's stderr is kept in the run directory");
    }
}

#[test]
fn cover_learned_through_the_protocol_is_the_same_model() {
    same_model_through_the_protocol("cover", &[1, 2, 3]);
}

#[test]
fn cover_heavy_learned_through_the_protocol_is_the_same_model() {
    same_model_through_the_protocol("cover-heavy", &[1, 2, 3]);
}

#[test]
fn blocks_learned_through_the_protocol_is_the_same_model() {
    same_model_through_the_protocol("blocks", &[1, 2, 3]);
}

#[test]
fn coffee_learned_through_the_protocol_is_the_same_model() {
    same_model_through_the_protocol("coffee", &[1, 2, 3]);
}

#[test]
fn balance_learned_through_the_protocol_is_the_same_model() {
    same_model_through_the_protocol("balance", &[1, 2, 3]);
}

#[test]
fn describe_through_the_protocol_reads_what_the_world_says_of_itself() {
    let cache = temp_dir("proto-describe");
    for env in ["cover", "coffee"] {
        let inside = vispred(&["envs", "describe", env], &cache);
        let outside = vispred(&["envs", "describe", "--env-cmd", &serve(env)], &cache);
        assert!(outside.status.success(), "{}", text(&outside));
        assert_eq!(text(&inside), text(&outside), "{env}");
    }
}

/// A shell script standing for an environment.
fn fake(dir: &Path, name: &str, body: &str) -> String {
    let path = dir.join(name);
    std::fs::write(&path, format!("#!/bin/sh\n{body}\n")).unwrap();
    format!("sh {}", path.display())
}

#[test]
fn a_broken_environment_ends_the_run_with_one_line_naming_the_method_and_field() {
    let dir = temp_dir("proto-broken");
    let cases = [
        ("junk", "read l; echo 'hello there'", "describe: its line is not JSON"),
        (
            "wrong-id",
            r#"read l; echo '{"jsonrpc":"2.0","id":9,"result":{}}'"#,
            "describe: id: the response is to request 9",
        ),
        ("exits", "read l; echo 'cannot load the scene' >&2; exit 4", "cannot load the scene"),
        (
            "no-types",
            r#"read l; echo '{"jsonrpc":"2.0","id":1,"result":{"protocol":1,"name":"x","skills":[],"goal_predicates":[]}}'"#,
            "describe: types: missing field `types`",
        ),
        (
            "version",
            r#"read l; echo '{"jsonrpc":"2.0","id":1,"error":{"code":-32001,"message":"I speak 2","data":{"field":"protocol"}}}'"#,
            "describe: protocol: it does not speak protocol version 1",
        ),
    ];
    for (name, body, want) in cases {
        let cmd = fake(&dir, name, body);
        let out = vispred(&["envs", "describe", "--env-cmd", &cmd], &dir.join("cache"));
        assert_eq!(out.status.code(), Some(2), "{name}: {}", text(&out));
        let t = text(&out);
        let errors: Vec<&str> = t.lines().filter(|l| l.starts_with("error:")).collect();
        assert_eq!(errors.len(), 1, "{name}: {t}");
        assert!(errors[0].contains(want), "{name}: {t}");
        assert!(errors[0].contains(&format!("environment `sh {}", dir.join(name).display())), "{name}: {t}");
    }
}

#[test]
fn a_hanging_environment_is_stopped_at_its_time_limit() {
    let dir = temp_dir("proto-hang");
    let cmd = fake(&dir, "hang", "read l; sleep 30");
    let out = vispred(&["envs", "describe", "--env-cmd", &cmd, "--set", "env.timeout_s=0.5"], &dir.join("cache"));
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("describe: no answer within 0.5 s (env.timeout_s)"), "{}", text(&out));
}
