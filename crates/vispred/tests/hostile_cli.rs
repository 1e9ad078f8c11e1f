//! The adversarial pass's findings (issue 26) as end-to-end tests: a hostile model folder
//! never makes vispred read or write outside it, files that are not regular or are too big
//! are refused at once, settings out of range are one clear error, and nothing panics.

use std::path::{Path, PathBuf};
use std::process::Output;

mod common;

use common::{temp_dir, text, vispred};
use serde_json::Value;

/// The command failed with exit 2 and one `error:` line containing `needle`, no panic.
fn refused(o: &Output, needle: &str) {
    assert_eq!(o.status.code(), Some(2), "{}", text(o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.starts_with("error: ") && err.contains(needle) && !err.contains("panicked"), "`{needle}` not in {err}");
}

/// A small learned Cover model (a learned primitive with a program, a derived predicate).
fn learned_model(cache: &Path) -> PathBuf {
    let run = temp_dir("learned");
    let o = vispred(&["learn", "--env", "cover", "--num-tasks", "2", "--out", run.to_str().unwrap()], cache);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let model = run.join("model");
    let json = model_json(&model);
    assert!(json["predicates"].as_array().unwrap().iter().any(|p| p["program"].is_string()), "{json}");
    model
}

fn model_json(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("model.json")).unwrap()).unwrap()
}

/// A copy of `model` with `edit` applied to its `model.json`.
fn edited(model: &Path, name: &str, edit: impl FnOnce(&mut Value)) -> PathBuf {
    let dir = temp_dir(name).join("model");
    std::fs::create_dir_all(dir.join("predicates")).unwrap();
    for sub in ["", "predicates"] {
        for e in std::fs::read_dir(model.join(sub)).unwrap().flatten() {
            if e.path().is_file() {
                std::fs::copy(e.path(), dir.join(sub).join(e.file_name())).unwrap();
            }
        }
    }
    let mut json = model_json(&dir);
    edit(&mut json);
    std::fs::write(dir.join("model.json"), serde_json::to_string_pretty(&json).unwrap()).unwrap();
    dir
}

/// The first predicate with a program.
fn program_entry(json: &mut Value) -> &mut Value {
    json["predicates"].as_array_mut().unwrap().iter_mut().find(|p| p["program"].is_string()).unwrap()
}

fn eval_model(model: &Path, out: &Path, cache: &Path) -> Output {
    vispred(
        &[
            "eval",
            "--env",
            "cover",
            "--model",
            model.to_str().unwrap(),
            "--num-tasks",
            "2",
            "--out",
            out.to_str().unwrap(),
        ],
        cache,
    )
}

#[test]
fn a_model_cannot_make_eval_read_or_write_outside_its_folder() {
    let cache = temp_dir("c");
    let model = learned_model(&cache);
    for (k, program) in
        ["../../../victim.txt", "../../victim.txt", "/ABSOLUTE", "sub/../../x.star", "./x.star"].into_iter().enumerate()
    {
        let root = temp_dir("escape");
        let victim = root.join("victim.txt");
        std::fs::write(&victim, "# P(?a: block) — x\ndef holds(state, objects):\n    return True\n").unwrap();
        let program = program.replace("/ABSOLUTE", victim.to_str().unwrap());
        let bad = edited(&model, &format!("bad{k}"), |j| program_entry(j)["program"] = program.clone().into());
        let out = root.join("out").join("run");
        let before = std::fs::read(&victim).unwrap();
        let o = eval_model(&bad, &out, &cache);
        refused(&o, "model.json");
        assert_eq!(std::fs::read(&victim).unwrap(), before, "{program}: the victim was rewritten");
        // Nothing was written next to (or above) the run directory.
        let written: Vec<_> = std::fs::read_dir(&root).unwrap().flatten().map(|e| e.file_name()).collect();
        assert!(written.iter().all(|n| n == "victim.txt" || n == "out"), "{program}: {written:?}");
        assert!(!out.join("model").exists(), "{program}: a model was written before validation");
    }
}

#[test]
fn a_program_that_is_a_symlink_out_of_the_model_a_device_or_a_fifo_is_refused() {
    let cache = temp_dir("c");
    let model = learned_model(&cache);
    let file = program_entry(&mut model_json(&model))["program"].as_str().unwrap().to_string();
    let outside = temp_dir("outside").join("secret.star");
    std::fs::write(&outside, "# P(?a: block) — x\ndef holds(state, objects):\n    return True\n").unwrap();
    for (k, target) in [outside.as_path(), Path::new("/dev/zero")].into_iter().enumerate() {
        let bad = edited(&model, &format!("link{k}"), |_| {});
        let path = bad.join("predicates").join(&file);
        std::fs::remove_file(&path).unwrap();
        std::os::unix::fs::symlink(target, &path).unwrap();
        let o = eval_model(&bad, &temp_dir("out"), &cache);
        refused(&o, &file);
    }
    let bad = edited(&model, "fifo", |_| {});
    let path = bad.join("predicates").join(&file);
    std::fs::remove_file(&path).unwrap();
    let c = std::ffi::CString::new(path.to_str().unwrap()).unwrap();
    // SAFETY: mkfifo with a NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    // Before the fix this blocked forever opening the FIFO.
    refused(&eval_model(&bad, &temp_dir("out"), &cache), "not a regular file (a FIFO)");
}

#[test]
fn model_json_that_disagrees_with_its_domain_or_environment_is_refused() {
    let cache = temp_dir("c");
    let model = learned_model(&cache);
    let params = edited(&model, "params", |j| program_entry(j)["params"] = serde_json::json!(["target", "target"]));
    refused(&eval_model(&params, &temp_dir("out"), &cache), "differ from domain.pddl's");
    let kind = edited(&model, "kind", |j| program_entry(j)["kind"] = "derived".into());
    refused(&eval_model(&kind, &temp_dir("out"), &cache), "has no :derived rule");
    let name = edited(&model, "name", |j| program_entry(j)["name"] = "and".into());
    refused(&eval_model(&name, &temp_dir("out"), &cache), "reserved");
    let o = vispred(&["eval", "--env", "blocks", "--model", model.to_str().unwrap(), "--num-tasks", "1"], &cache);
    refused(&o, "the model was learned on `cover`, not `blocks`");
}

#[test]
fn a_program_that_does_not_load_is_an_error_before_any_task() {
    let cache = temp_dir("c");
    let model = learned_model(&cache);
    let bad = edited(&model, "noload", |_| {});
    let file = program_entry(&mut model_json(&bad))["program"].as_str().unwrap().to_string();
    let path = bad.join("predicates").join(&file);
    let header = std::fs::read_to_string(&path).unwrap().lines().next().unwrap().to_string();
    std::fs::write(&path, format!("{header}\ndef holds(state, objects):\n    return undefined_name(1)\n")).unwrap();
    let out = temp_dir("out");
    let o = eval_model(&bad, &out, &cache);
    refused(&o, "undefined_name");
    assert!(!String::from_utf8_lossy(&o.stdout).contains("task   0"), "{}", text(&o));
    assert!(!out.join("results.json").exists());
}

#[test]
fn inputs_that_are_not_regular_files_or_too_big_are_refused_at_once() {
    let cache = temp_dir("c");
    let dir = temp_dir("inputs");
    refused(&vispred(&["plan", "/dev/zero", "/dev/zero"], &cache), "/dev/zero: not a regular file");
    refused(&vispred(&["plan", "/dev/urandom", "/dev/urandom"], &cache), "not a regular file");
    let fifo = dir.join("domain.pddl");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: mkfifo with a NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    refused(&vispred(&["plan", fifo.to_str().unwrap(), fifo.to_str().unwrap()], &cache), "(a FIFO)");
    let big = dir.join("big.pddl");
    let f = std::fs::File::create(&big).unwrap();
    f.set_len(65 << 20).unwrap();
    refused(&vispred(&["plan", big.to_str().unwrap(), big.to_str().unwrap()], &cache), "64 MiB cap for a PDDL file");
    refused(
        &vispred(&["eval", "--env", "cover", "--approach", "oracle", "--config", "/dev/zero"], &cache),
        "not a regular file",
    );
    let o = vispred(
        &["eval", "--env", "cover", "--approach", "oracle", "--num-tasks", "1", "--perception-profile", "/dev/zero"],
        &cache,
    );
    refused(&o, "/dev/zero: not a regular file");
    let toml = dir.join("big.toml");
    std::fs::File::create(&toml).unwrap().set_len(2 << 20).unwrap();
    refused(
        &vispred(&["eval", "--env", "cover", "--approach", "oracle", "--config", toml.to_str().unwrap()], &cache),
        "1 MiB cap",
    );
}

#[test]
fn settings_out_of_range_are_one_error_not_a_panic() {
    let cache = temp_dir("c");
    for set in ["plan.timeout=1e20", "vlm.timeout=1e20", "vlm.backoff=1e300", "plan.timeout=NaN", "plan.timeout=-1"] {
        let key = set.split('=').next().unwrap();
        let o = vispred(&["eval", "--env", "cover", "--approach", "oracle", "--num-tasks", "1", "--set", set], &cache);
        refused(&o, &format!("`{key}` must be a number of seconds in (0, "));
    }
    let dir = temp_dir("cfg");
    let cfg = dir.join("c.toml");
    std::fs::write(&cfg, "[vlm]\ntimeout = 1e20\n").unwrap();
    let o = vispred(&["eval", "--env", "cover", "--approach", "oracle", "--config", cfg.to_str().unwrap()], &cache);
    refused(&o, "c.toml:2: vlm.timeout");
    for n in ["100000000000", "10000000", "0"] {
        let o = vispred(&["eval", "--env", "cover", "--approach", "oracle", "--num-tasks", n], &cache);
        refused(&o, "must be a whole number in 1..=100000");
    }
    let o = vispred(&["plan", "--timeout", "1e20", "x.pddl", "y.pddl"], &cache);
    refused(&o, "--timeout");
}

#[test]
fn out_must_be_new_empty_or_a_run_directory() {
    let cache = temp_dir("c");
    let o = vispred(&["learn", "--env", "cover", "--num-tasks", "1", "--out", "/"], &cache);
    refused(&o, "--out /: refusing to write into /");
    let project = temp_dir("project");
    std::fs::write(project.join("notes.txt"), "mine").unwrap();
    let p = project.to_str().unwrap();
    for args in [
        vec!["learn", "--env", "cover", "--num-tasks", "1", "--out", p],
        vec!["eval", "--env", "cover", "--approach", "oracle", "--num-tasks", "1", "--out", p],
    ] {
        refused(&vispred(&args, &cache), "an existing directory that vispred did not make");
    }
    assert_eq!(std::fs::read_dir(&project).unwrap().count(), 1, "something was written into the refused folder");
    let file = project.join("notes.txt");
    let o = vispred(&["eval", "--env", "cover", "--approach", "oracle", "--out", file.to_str().unwrap()], &cache);
    refused(&o, "exists and is not a directory");
    // A run directory vispred made is taken again only when told to (`--force`; learn also
    // `--resume`): a finished run is never silently replaced.
    let run = temp_dir("run");
    let r = run.to_str().unwrap();
    let eval = ["eval", "--env", "cover", "--approach", "oracle", "--num-tasks", "1", "--out", r];
    for (extra, code) in [(None, 0), (None, 2), (Some("--force"), 0)] {
        let o = vispred(&[&eval[..], extra.as_slice()].concat(), &cache);
        assert_eq!(o.status.code(), Some(code), "{}", text(&o));
    }
}
