//! `vispred envs list|describe`.

use vispred_core::Split;

use super::setup::{make_env, settings};
use crate::cli::EnvsCommand;
use crate::exit::Exit;

pub fn run(cmd: &EnvsCommand) -> Result<u8, Exit> {
    match cmd {
        EnvsCommand::List => {
            println!("{:<12} {:<7} {:<7} {:<8} summary", "env", "train", "test", "skills");
            for (name, summary) in vispred_sim::env_summaries() {
                let env = make_env(name, &vispred_sim::EnvConfig::new())?;
                let counts = |s: Split| env.default_num_tasks(s).to_string();
                println!(
                    "{:<12} {:<7} {:<7} {:<8} {summary}",
                    name,
                    counts(Split::Train),
                    counts(Split::Test),
                    env.skills().len()
                );
            }
            println!(
                "\n(train/test: tasks per split; `vispred envs describe ENV` for types, features, skills and settings)"
            );
            Ok(0)
        }
        EnvsCommand::Describe { env, env_cmd, set } => {
            let (config, _) = settings(set)?;
            let world =
                super::world::World::open(env.as_deref().unwrap_or_default(), env_cmd.as_deref(), &config, None)?;
            print!("{}", vispred_sim::describe_text(world.env()));
            world.check()?;
            Ok(0)
        }
        EnvsCommand::Serve { env, set } => {
            let (config, _) = settings(set)?;
            super::world::serve(env, &config)
        }
    }
}
