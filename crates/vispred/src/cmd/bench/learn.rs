//! `vispred bench learn`: learning wall time and training interactions per environment and
//! approach, each run a whole `vispred learn` process (one core), over seeds; the table goes
//! into the `bench:learn` section of `docs/benchmarks.md`.

use std::fmt::Write as _;
use std::process::{Command, Stdio};
use std::time::Instant;

use serde_json::Value;

use super::report::{machine, today, write_section};
use crate::cli::BenchLearnArgs;
use crate::cmd::report::mean_std;
use crate::exit::Exit;

/// One measured run.
#[derive(Clone, Debug)]
struct Measured {
    env: String,
    approach: String,
    /// Learning alone (`learning.wall_s`), the whole process, training interactions,
    /// iterations (MAPLE: cycles), test success.
    learn_s: f64,
    process_s: f64,
    interactions: f64,
    iterations: f64,
    success: f64,
}

fn one(args: &BenchLearnArgs, exe: &std::path::Path, env: &str, approach: &str, seed: u64) -> Result<Measured, Exit> {
    let out = args.runs.join(format!("{env}-{approach}-s{seed}"));
    let _ = std::fs::remove_dir_all(&out);
    let mut cmd = Command::new(exe);
    cmd.args(["learn", "--env", env, "--approach", approach, "--seed", &seed.to_string(), "--out"]).arg(&out);
    for s in &args.set {
        cmd.args(["--set", s]);
    }
    let t0 = Instant::now();
    let o = cmd.stdin(Stdio::null()).output().map_err(|e| Exit::input(format!("cannot run {}: {e}", exe.display())))?;
    let process_s = t0.elapsed().as_secs_f64();
    if !o.status.success() {
        let err = String::from_utf8_lossy(&o.stderr);
        return Err(Exit::input(format!("learn --env {env} --approach {approach} --seed {seed}: {}", err.trim())));
    }
    let path = out.join("results.json");
    let r: Value = std::fs::read_to_string(&path)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .ok_or_else(|| Exit::input(format!("{}: missing or not JSON", path.display())))?;
    let l = &r["learning"];
    Ok(Measured {
        env: env.into(),
        approach: approach.into(),
        learn_s: l["wall_s"].as_f64().unwrap_or(f64::NAN),
        process_s,
        interactions: l["interactions"].as_f64().unwrap_or(0.0),
        iterations: l["iterations"].as_f64().or_else(|| l["cycles"].as_f64()).unwrap_or(0.0),
        success: 100.0 * r["success_rate"].as_f64().unwrap_or(0.0),
    })
}

/// The section's Markdown.
fn table(runs: &[Measured], args: &BenchLearnArgs, seeds: &[u64]) -> String {
    let mut out = format!(
        "## Learning: wall time and interactions per environment\n\n\
         Measured {} on {} by `vispred bench learn --envs {} --approaches {} --seeds {}{}` (release build): one \
         `vispred learn` process per run, one at a time, each on one core. Learning is exploration, proposal, \
         selection and HLA learning (MAPLE: its training cycles), without the test evaluation; the process time \
         includes evaluation on the test tasks and start-up. Means ± population std over the seeds.\n\n\
         | environment | approach | seeds | learning s | min–max s | process s | interactions | iterations | test success % |\n\
         |---|---|---:|---:|---:|---:|---:|---:|---:|\n",
        today(),
        machine(),
        args.envs.join(","),
        args.approaches.join(","),
        seeds.iter().map(|s| s.to_string()).collect::<Vec<_>>().join(","),
        args.set.iter().map(|s| format!(" --set {s}")).collect::<String>()
    );
    for env in &args.envs {
        for approach in &args.approaches {
            let rs: Vec<&Measured> = runs.iter().filter(|r| &r.env == env && &r.approach == approach).collect();
            if rs.is_empty() {
                continue;
            }
            let col = |f: fn(&Measured) -> f64| mean_std(&rs.iter().map(|r| f(r)).collect::<Vec<_>>());
            let (ls, lsd) = col(|r| r.learn_s);
            let min = rs.iter().map(|r| r.learn_s).fold(f64::INFINITY, f64::min);
            let max = rs.iter().map(|r| r.learn_s).fold(0.0, f64::max);
            let (ps, _) = col(|r| r.process_s);
            let (i, isd) = col(|r| r.interactions);
            let (it, _) = col(|r| r.iterations);
            let (su, sud) = col(|r| r.success);
            let _ = writeln!(
                out,
                "| {env} | {approach} | {} | {ls:.1} ± {lsd:.1} | {min:.1}–{max:.1} | {ps:.1} | {i:.0} ± {isd:.0} | {it:.1} | {su:.1} ± {sud:.1} |",
                rs.len()
            );
        }
    }
    out.push('\n');
    out
}

pub fn run(args: &BenchLearnArgs) -> Result<u8, Exit> {
    for e in &args.envs {
        if !crate::config::ENVS.contains(&e.as_str()) {
            return Err(Exit::input(format!(
                "--envs: unknown environment `{e}` (one of {})",
                crate::config::ENVS.join(", ")
            )));
        }
    }
    for a in &args.approaches {
        if !crate::config::APPROACHES.contains(&a.as_str()) || a == "oracle" || a == "vila" {
            return Err(Exit::input(format!(
                "--approaches: `{a}` is not an approach that learns (ours, sym-pred, ablate-op, no-invent, maple)"
            )));
        }
    }
    let seeds = super::super::sweep::parse_seeds(&args.seeds)?;
    let exe = std::env::current_exe().map_err(|e| Exit::input(format!("cannot find the vispred binary: {e}")))?;
    std::fs::create_dir_all(&args.runs)
        .map_err(|e| Exit::input(format!("cannot create {}: {e}", args.runs.display())))?;
    let mut runs = Vec::new();
    for env in &args.envs {
        for approach in &args.approaches {
            for &seed in &seeds {
                let m = one(args, &exe, env, approach, seed)?;
                println!(
                    "{env} {approach} seed {seed}: learning {:.2} s, process {:.2} s, {} interactions, success {:.1}%",
                    m.learn_s, m.process_s, m.interactions, m.success
                );
                runs.push(m);
            }
        }
    }
    let body = table(&runs, args, &seeds);
    print!("{body}");
    write_section(&args.out, "learn", &body)?;
    println!("bench: wrote the learn section of {}", args.out.display());
    Ok(0)
}
