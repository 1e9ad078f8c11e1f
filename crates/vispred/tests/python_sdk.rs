//! The Python SDK's own tests (`python/tests`: the server loop, PNG writer and reader, the
//! example world, the conformance checker against good and broken environments), run with
//! the machine's `python3` and the standard library only, so that `cargo test` covers them.

use std::path::Path;
use std::process::Command;

#[test]
fn the_python_sdk_tests_pass() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../python");
    let out = Command::new("python3")
        .args(["-m", "unittest", "discover", "-s", "tests"])
        .current_dir(&dir)
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .output()
        .expect("python3 runs (the SDK's tests need it)");
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{text}");
    assert!(text.contains("OK"), "{text}");
}
