//! The PyBullet worlds (`python/vispred_pybullet`, issue: the paper's worlds with real physics)
//! end to end: their Python tests (every skill once, the physics' failures, a render, the
//! conformance checker), the oracle models shipped with Cover and Blocks evaluated through the
//! protocol, and a small learning run on Cover.
//!
//! They need a Python with pybullet: `scripts/setup-pybullet.sh` makes one and prints its
//! path, which goes in VISPRED_PYBULLET_PYTHON. `.ci/run` does so (through
//! `scripts/ci-services.sh`) and sets VISPRED_REQUIRE_PYBULLET, so that on CI the tests cannot
//! be skipped; elsewhere, without it, they say they were skipped.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{temp_dir, text};

/// The Python with pybullet, or `None` (and a note) when there is none here.
fn python() -> Option<PathBuf> {
    match std::env::var_os("VISPRED_PYBULLET_PYTHON") {
        Some(p) if Path::new(&p).exists() => Some(PathBuf::from(p)),
        _ => {
            assert!(
                std::env::var_os("VISPRED_REQUIRE_PYBULLET").is_none(),
                "VISPRED_REQUIRE_PYBULLET is set but VISPRED_PYBULLET_PYTHON names no python"
            );
            eprintln!("note: no VISPRED_PYBULLET_PYTHON (scripts/setup-pybullet.sh makes one); skipped");
            None
        }
    }
}

fn sdk() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../python").canonicalize().unwrap()
}

/// `vispred ARGS` with the world's package (from the working tree) on the path.
fn vispred(args: &[&str], cache: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_vispred"))
        .args(args)
        .env("VISPRED_CACHE_DIR", cache)
        .env("PYTHONPATH", sdk())
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .output()
        .unwrap()
}

fn results(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("results.json")).unwrap()).unwrap()
}

#[test]
fn the_pybullet_worlds_python_tests_pass() {
    let Some(py) = python() else { return };
    let out = Command::new(&py)
        .args(["-m", "unittest", "discover", "-s", "tests_pybullet"])
        .current_dir(sdk())
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
}

/// `eval --model` of a world's shipped oracle on its first `n` test tasks of seed 1: the
/// success rate.
fn oracle_success(py: &Path, world: &str, n: usize, dir: &Path) -> f64 {
    let cmd = format!("{} -m vispred_pybullet.{world}", py.display());
    let oracle = sdk().join(format!("vispred_pybullet/models/{world}/oracle"));
    let out_dir = dir.join(format!("oracle-{world}"));
    let n = n.to_string();
    let args = [
        "eval",
        "--env-cmd",
        &cmd,
        "--model",
        oracle.to_str().unwrap(),
        "--num-tasks",
        &n,
        "--out",
        out_dir.to_str().unwrap(),
    ];
    let out = vispred(&args, &dir.join("cache"));
    assert!(out.status.success(), "{}", text(&out));
    results(&out_dir)["success_rate"].as_f64().unwrap()
}

#[test]
fn pybullet_blocks_is_solved_by_its_oracle() {
    let Some(py) = python() else { return };
    let dir = temp_dir("pybullet-blocks");
    assert_eq!(oracle_success(&py, "blocks", 3, &dir), 1.0);
}

#[test]
fn pybullet_cover_is_solved_by_its_oracle_and_learned_through_the_protocol() {
    let Some(py) = python() else { return };
    let dir = temp_dir("pybullet-cover");
    assert_eq!(oracle_success(&py, "cover", 6, &dir), 1.0);
    let cmd = format!("{} -m vispred_pybullet.cover", py.display());
    let learn_dir = dir.join("learn");
    let out = vispred(
        &["learn", "--env-cmd", &cmd, "--seed", "1", "--num-tasks", "6", "--out", learn_dir.to_str().unwrap()],
        &dir.join("cache"),
    );
    assert!(out.status.success(), "{}", text(&out));
    let r = results(&learn_dir);
    assert!(r["learning"]["interactions"].as_u64().unwrap_or(0) > 0, "{r}");
    let domain = std::fs::read_to_string(learn_dir.join("model/domain.pddl")).unwrap();
    // Seed 1 learns "the block is raised in the image" and "no block is raised" from the
    // camera, as the kinematic Cover does, and solves its test tasks.
    assert!(r["success_rate"].as_f64().unwrap_or(0.0) >= 5.0 / 6.0, "{r}\n{domain}");
    assert!(domain.contains("none0_bbox"), "{domain}");
}
