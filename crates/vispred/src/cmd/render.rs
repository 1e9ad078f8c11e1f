//! `vispred render`: a task's initial state as PNG.

use super::setup::env_and_task;
use crate::cli::RenderArgs;
use crate::exit::Exit;

pub fn run(args: &RenderArgs) -> Result<u8, Exit> {
    let (env, task) = env_and_task(&args.task)?;
    let obs = env.render(&task.init).map_err(Exit::error)?;
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| Exit::input(format!("cannot create {}: {e}", dir.display())))?;
    }
    vispred_sim::render::save_png(&obs, !args.no_labels, &args.out)
        .map_err(|e| Exit::input(format!("cannot write {}: {e}", args.out.display())))?;
    println!(
        "{} {} task {} (seed {}): {}x{} px, {} objects -> {}",
        env.name(),
        args.task.split,
        args.task.task,
        args.task.seed,
        obs.width,
        obs.height,
        obs.bboxes.iter().filter(|b| b.is_some()).count(),
        args.out.display()
    );
    Ok(0)
}
