//! Renders a task's initial state, and the states after each skill of an optional plan, to PNG.
//!
//! `cargo run -p vispred-sim --release --example render -- [env.KEY=VALUE]... ENV SPLIT TASK SEED OUT.png [SKILL ARGS..;]...`
//! Skills are written `Pick block0` and separated by `;`. Each state after a skill goes to
//! `OUT-<step>.png`.

use vispred_core::{GroundSkill, SkillOutcome, Split};
use vispred_sim::{EnvConfig, make_env, render::save_png};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (settings, args): (Vec<String>, Vec<String>) = std::env::args().skip(1).partition(|a| a.starts_with("env."));
    if args.len() < 5 {
        return Err("usage: render [env.KEY=VALUE]... ENV train|test TASK SEED OUT.png [SKILL ARG..; ...]".into());
    }
    let env = make_env(&args[0], &EnvConfig::from_assignments(settings.iter().map(String::as_str))?)?;
    let split = if args[1] == "train" { Split::Train } else { Split::Test };
    let (task, seed): (usize, u64) = (args[2].parse()?, args[3].parse()?);
    let out = std::path::PathBuf::from(&args[4]);
    let tasks = env.tasks(split, task + 1, seed)?;
    let mut state = tasks[task].init.clone();
    save_png(&env.render(&state)?, true, &out)?;
    let plan = args[5..].join(" ");
    for (step, text) in plan.split(';').map(str::trim).filter(|s| !s.is_empty()).enumerate() {
        let mut words = text.split_whitespace();
        let name = words.next().unwrap_or_default().to_string();
        let objs =
            words.map(|w| state.objects.get(w).ok_or(format!("no object {w}"))).collect::<Result<Vec<_>, _>>()?;
        match env.execute(&state, &GroundSkill::new(name, &objs))? {
            SkillOutcome::Success(next) => state = next,
            SkillOutcome::Failure { reason } => println!("step {step}: {text}: failed: {reason}"),
        }
        let path = out.with_file_name(format!("{}-{}.png", out.file_stem().unwrap().to_string_lossy(), step + 1));
        save_png(&env.render(&state)?, true, &path)?;
    }
    Ok(())
}
