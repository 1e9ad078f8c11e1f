//! `vispred render`: a task's initial state as PNG, with the legend of its set-of-marks labels
//! (label → object, type, box) printed and written beside the image as `<stem>.labels.json`.

use std::path::{Path, PathBuf};

use vispred_core::State;
use vispred_sim::render::{Label, Rendered};

use super::setup::env_and_task;
use crate::cli::RenderArgs;
use crate::exit::Exit;

pub fn run(args: &RenderArgs) -> Result<u8, Exit> {
    let (name, task, rendered) = match &args.task.env_cmd {
        None => {
            let (env, task) = env_and_task(&args.task)?;
            // A render of the truth: the labels are drawn where the learner's renders draw them.
            let rendered = env.render_labelled(&task.init);
            (env.name().to_string(), task, rendered)
        }
        Some(cmd) => external(args, cmd)?,
    };
    let obs = &rendered.observation;
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| Exit::input(format!("cannot create {}: {e}", dir.display())))?;
    }
    vispred_sim::render::save_png(obs, !args.no_labels, &args.out)
        .map_err(|e| Exit::input(format!("cannot write {}: {e}", args.out.display())))?;
    let legend = legend_path(&args.out);
    let json = labels_json(&task.init, &rendered.labels, obs, &args.out);
    super::files::write_atomic(&legend, &(serde_json::to_string_pretty(&json).map_err(Exit::error)? + "\n"))?;
    println!(
        "{} {} task {} (seed {}): {}x{} px, {} objects -> {}",
        name,
        args.task.split,
        args.task.task,
        args.task.seed,
        obs.width,
        obs.height,
        obs.bboxes.iter().filter(|b| b.is_some()).count(),
        args.out.display()
    );
    print!("{}", legend_text(&task.init, &rendered.labels, obs));
    println!("legend: {}", legend.display());
    Ok(0)
}

/// The task of an external world (`--env-cmd`) and its render, labelled by vispred.
fn external(args: &RenderArgs, cmd: &str) -> Result<(String, vispred_core::Task, Rendered), Exit> {
    let (config, _) = super::setup::settings(&args.task.set)?;
    let world = super::world::World::open("", Some(cmd), &config, None)?;
    let t = &args.task;
    let task = super::setup::task(world.env(), super::setup::split(&t.split), t.task, t.seed);
    let rendered = task.and_then(|task| {
        let r = world.render_labelled(&task.init)?;
        Ok((world.name(), task, r))
    });
    world.check()?;
    rendered
}

/// `frame.png` → `frame.labels.json`, so that several renders can share a folder.
pub fn legend_path(image: &Path) -> PathBuf {
    let stem = image.file_stem().map_or_else(|| "render".into(), |s| s.to_string_lossy().into_owned());
    image.with_file_name(format!("{stem}.labels.json"))
}

/// Each drawn label with its object: the label text is the object's name, and the box is the
/// object's mask box (bottom-left origin, as the `bbox_*` features).
fn labels_json(state: &State, labels: &[Label], obs: &vispred_core::Observation, image: &Path) -> serde_json::Value {
    let rows: Vec<serde_json::Value> = labels
        .iter()
        .map(|l| {
            let id = vispred_core::ObjectId(u32::from(l.mask_value) - 1);
            let o = state.objects.object(id);
            let b = obs.bboxes.get(id.index()).copied().flatten().unwrap_or_default();
            serde_json::json!({
                "label": l.text,
                "object": o.name,
                "type": state.types.name(o.ty),
                "box": { "left": b.left, "lower": b.lower, "right": b.right, "upper": b.upper },
                "label_rect": { "left": l.rect.0, "top": l.rect.1, "width": l.rect.2, "height": l.rect.3 },
            })
        })
        .collect();
    let hidden = not_in_view(state, labels);
    let file = image.file_name().map(|n| n.to_string_lossy().into_owned());
    serde_json::json!({
        "image": file,
        "width": obs.width,
        "height": obs.height,
        "box_origin": "bottom-left",
        "labels": rows,
        "not_in_view": hidden,
    })
}

/// The objects no label was drawn for (out of view or hidden).
fn not_in_view<'s>(state: &'s State, labels: &[Label]) -> Vec<&'s str> {
    state
        .objects
        .iter()
        .filter(|(id, _)| !labels.iter().any(|l| u32::from(l.mask_value) == id.0 + 1))
        .map(|(_, o)| o.name.as_str())
        .collect()
}

/// The printed legend: one line per label, and the objects out of view.
fn legend_text(state: &State, labels: &[Label], obs: &vispred_core::Observation) -> String {
    let mut out = String::from("label      object     type            box (left..right x lower..upper, px)\n");
    for l in labels {
        let id = vispred_core::ObjectId(u32::from(l.mask_value) - 1);
        let o = state.objects.object(id);
        let b = obs.bboxes.get(id.index()).copied().flatten().unwrap_or_default();
        out += &format!(
            "{:<10} {:<10} {:<15} {}..{} x {}..{}\n",
            l.text,
            o.name,
            state.types.name(o.ty),
            b.left,
            b.right,
            b.lower,
            b.upper
        );
    }
    let hidden = not_in_view(state, labels);
    if !hidden.is_empty() {
        out += &format!("not in view: {}\n", hidden.join(", "));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn legends_sit_beside_their_image() {
        assert_eq!(legend_path(Path::new("out/frame.png")), PathBuf::from("out/frame.labels.json"));
        assert_eq!(legend_path(Path::new("frame")), PathBuf::from("frame.labels.json"));
    }
}
