//! Helpers shared by the CLI tests: running the binary, scratch directories, the three VLM
//! APIs' reply formats, a check that no file holds an API key, and a scripted VLM server
//! (`vlm_server`).
#![allow(dead_code)]

pub mod vlm_server;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicUsize, Ordering};

use serde_json::json;

/// Runs the binary with `args`, its perception cache in `cache`.
pub fn vispred(args: &[&str], cache: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vispred")).args(args).env("VISPRED_CACHE_DIR", cache).output().unwrap()
}

/// Runs the binary with `args` and a cache of its own.
pub fn vispred_fresh(args: &[&str]) -> Output {
    vispred(args, &temp_dir("cache"))
}

/// What a run printed: standard output, then standard error.
pub fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// A fresh, empty directory under the system's temporary folder.
pub fn temp_dir(name: &str) -> PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let d = std::env::temp_dir().join(format!(
        "vispred-cli-{}-{}-{name}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[derive(Clone, Copy, PartialEq, Debug)]
pub enum Api {
    OpenAi,
    Anthropic,
    Gemini,
}

impl Api {
    pub const ALL: [Api; 3] = [Api::OpenAi, Api::Anthropic, Api::Gemini];

    pub fn spec(self) -> &'static str {
        match self {
            Api::OpenAi => "openai:test-model",
            Api::Anthropic => "anthropic:test-model",
            Api::Gemini => "gemini:test-model",
        }
    }

    pub fn key_var(self) -> &'static str {
        match self {
            Api::OpenAi => "OPENAI_API_KEY",
            Api::Anthropic => "ANTHROPIC_API_KEY",
            Api::Gemini => "GEMINI_API_KEY",
        }
    }

    /// A successful reply carrying `answer`, in this API's format.
    pub fn reply(self, answer: &str) -> String {
        match self {
            Api::OpenAi => json!({"choices": [{"message": {"role": "assistant", "content": answer}}], "usage": {"prompt_tokens": 100, "completion_tokens": 10}}),
            Api::Anthropic => json!({"type": "message", "role": "assistant", "content": [{"type": "text", "text": answer}], "usage": {"input_tokens": 100, "output_tokens": 10}}),
            Api::Gemini => json!({"candidates": [{"content": {"role": "model", "parts": [{"text": answer}]}}], "usageMetadata": {"promptTokenCount": 100, "candidatesTokenCount": 10}}),
        }
        .to_string()
    }
}

/// No file below `dir` contains `key`.
pub fn assert_no_key(dir: &Path, key: &str) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.is_dir() {
            assert_no_key(&p, key);
        } else {
            let bytes = std::fs::read(&p).unwrap();
            assert!(!bytes.windows(key.len()).any(|w| w == key.as_bytes()), "the key is in {}", p.display());
        }
    }
}

/// A small sweep of Cover over `configs/quick.toml`, as the report and terminal tests run it.
pub struct CoverSweep<'a> {
    pub approaches: &'a str,
    pub seeds: &'a str,
    pub num_tasks: u32,
    pub workers: u32,
    /// More `--set KEY=VALUE` overrides.
    pub sets: &'a [&'a str],
}

impl CoverSweep<'_> {
    /// The `vispred sweep` arguments storing into `db`, run directories under `runs`.
    pub fn args(&self, db: &Path, runs: &Path) -> Vec<String> {
        let cfg = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/quick.toml");
        let mut args: Vec<String> = ["sweep", "--config"].map(String::from).to_vec();
        args.push(cfg.display().to_string());
        args.extend(["--envs", "cover", "--approaches", self.approaches, "--seeds", self.seeds].map(String::from));
        args.extend(["--set".to_string(), format!("experiment.num_tasks={}", self.num_tasks)]);
        for s in self.sets {
            args.extend(["--set".to_string(), s.to_string()]);
        }
        args.extend(["--workers".to_string(), self.workers.to_string()]);
        args.extend(["--db".to_string(), db.display().to_string(), "--runs".to_string(), runs.display().to_string()]);
        args
    }
}
