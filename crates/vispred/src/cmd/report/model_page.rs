//! An HTML page per learned model: its predicates (with their perception program or derived
//! rule, origin, cost and a plain-words gloss of its definition, [`gloss`]), its HLAs in PDDL,
//! and for each predicate a labelled example where it is true and one where it is false, each
//! a crop of the frame around the atom's objects at the renderer's own scale, so the labels
//! stay as legible as the VLM saw them. The examples come from the run's own data —
//! the plans its checkpoint recorded, replayed in the simulator — classified by the model
//! itself, as a robot running it would see them. Last, the run's learning trace as a timeline
//! ([`super::timeline`]).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::cmd::world::World;
use image::RgbImage;
use serde_json::Value;
use vispred_core::{AbstractState, Environment, ObjectId, PredicateId, Split, State};
use vispred_learn::Abstractor;
use vispred_learn::data::Dataset;
use vispred_learn::explore::{Renders, replay};
use vispred_learn::invent::Checkpoint;
use vispred_learn::model::LearnedModel;

use crate::cli::PerceptionArgs;
use crate::cmd::files::TRACE_FILE;
use crate::cmd::setup;
use crate::exit::Exit;

mod gloss;

/// HTML-escapes `s`.
pub(super) fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// The `(:action …)` blocks of a PDDL domain text, each with the comment lines before it.
pub fn action_blocks(pddl: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = pddl;
    while let Some(at) = rest.find("(:action") {
        let comments: String = rest[..at]
            .trim_end()
            .lines()
            .rev()
            .take_while(|l| l.trim_start().starts_with(";;"))
            .collect::<Vec<_>>()
            .into_iter()
            .rev()
            .map(|l| format!("{}\n", l.trim()))
            .collect();
        let mut depth = 0i32;
        let mut end = at;
        for (i, ch) in rest[at..].char_indices() {
            match ch {
                '(' => depth += 1,
                ')' => {
                    depth -= 1;
                    if depth == 0 {
                        end = at + i + 1;
                        break;
                    }
                }
                _ => {}
            }
        }
        if end == at {
            break;
        }
        out.push(format!("{comments}{}", dedent(&rest[at..end])));
        rest = &rest[end..];
    }
    out
}

/// Removes the common leading indentation of the lines after the first.
fn dedent(block: &str) -> String {
    let indent = block.lines().skip(1).filter(|l| !l.trim().is_empty()).map(|l| l.len() - l.trim_start().len()).min();
    let cut = indent.unwrap_or(0).saturating_sub(2);
    block
        .lines()
        .enumerate()
        .map(|(i, l)| if i == 0 { l } else { &l[cut.min(l.len())..] })
        .collect::<Vec<_>>()
        .join("\n")
}

/// One example: a state and the atom's objects in it.
struct Example {
    state: usize,
    args: Vec<ObjectId>,
}

/// For each predicate id: a state where an atom of it holds, and a state where the same atom
/// (the same objects) does not; when it never holds, the first state as a false example.
fn examples(states: &[State], abs: &[AbstractState], n_preds: usize) -> Vec<(Option<Example>, Option<Example>)> {
    (0..n_preds)
        .map(|p| {
            let pred = PredicateId(p as u32);
            let hit = abs.iter().enumerate().find_map(|(i, a)| a.iter().find(|g| g.pred == pred).map(|g| (i, *g)));
            match hit {
                Some((i, atom)) => {
                    let args = atom.args.to_vec();
                    let ok = |j: usize| {
                        let objs = &states[j].objects;
                        args.iter().all(|o| o.index() < objs.len()) && !abs[j].contains(&atom)
                    };
                    let f = (0..states.len()).find(|&j| ok(j)).map(|j| Example { state: j, args: args.clone() });
                    (Some(Example { state: i, args }), f)
                }
                None => (None, (!states.is_empty()).then(|| Example { state: 0, args: Vec::new() })),
            }
        })
        .collect()
}

const BOX_COLOURS: [[u8; 3]; 4] = [[230, 30, 30], [30, 90, 230], [240, 160, 0], [20, 170, 60]];

/// Margin around the objects of an example, and the smallest crop (pixels of the frame, shown
/// one to one): wide enough for a label and what it stands on.
const CROP_MARGIN: u32 = 40;
const MIN_CROP: (u32, u32) = (280, 210);

/// The part of a `width` × `height` frame to show for the boxes `(x0, y0, x1, y1)` (image
/// rows, inclusive): their union with a margin, grown to [`MIN_CROP`] about its middle, inside
/// the frame. No boxes: the whole frame.
fn crop_rect(boxes: &[(u32, u32, u32, u32)], width: u32, height: u32) -> (u32, u32, u32, u32) {
    let Some(u) = boxes.iter().copied().reduce(|a, b| (a.0.min(b.0), a.1.min(b.1), a.2.max(b.2), a.3.max(b.3))) else {
        return (0, 0, width, height);
    };
    let span = |lo: u32, hi: u32, min: u32, size: u32| -> (u32, u32) {
        let (lo, hi) = (lo.saturating_sub(CROP_MARGIN), (hi + CROP_MARGIN).min(size - 1));
        let len = (hi - lo + 1).max(min.min(size));
        let start = (lo + hi + 1).saturating_sub(len) / 2;
        let start = start.min(size - len);
        (start, len)
    };
    let (x, w) = span(u.0, u.2, MIN_CROP.0, width);
    let (y, h) = span(u.1, u.3, MIN_CROP.1, height);
    (x, y, w, h)
}

/// The state's labelled image with a box around each of `args` (by argument position),
/// cropped to them.
fn example_image(state: &State, args: &[ObjectId]) -> Option<RgbImage> {
    let obs = state.observation.as_ref()?;
    let mut img = RgbImage::from_raw(obs.width, obs.height, obs.labelled.clone())?;
    let mut boxes = Vec::new();
    for (k, o) in args.iter().enumerate() {
        let Some(Some(b)) = obs.bboxes.get(o.index()) else { continue };
        let c = image::Rgb(BOX_COLOURS[k % BOX_COLOURS.len()]);
        let (x0, x1) = (b.left.min(b.right), b.left.max(b.right).min(obs.width - 1));
        // Boxes count up from the bottom; image rows grow downwards.
        let (lo, hi) = (b.lower.min(b.upper).min(obs.height - 1), b.lower.max(b.upper).min(obs.height - 1));
        let (y0, y1) = (obs.height - 1 - hi, obs.height - 1 - lo);
        boxes.push((x0, y0, x1, y1));
        for t in 0..3u32 {
            for x in x0..=x1 {
                for y in [y0.saturating_add(t).min(y1), y1.saturating_sub(t).max(y0)] {
                    img.put_pixel(x, y, c);
                }
            }
            for y in y0..=y1 {
                for x in [x0.saturating_add(t).min(x1), x1.saturating_sub(t).max(x0)] {
                    img.put_pixel(x, y, c);
                }
            }
        }
    }
    let (x, y, w, h) = crop_rect(&boxes, obs.width, obs.height);
    Some(image::imageops::crop_imm(&img, x, y, w, h).to_image())
}

/// A number as a table shows it: integers bare, others to two decimals (`3`, `3.5`, `0.12`).
fn round(x: f64) -> String {
    if x.fract() == 0.0 && x.abs() < 1e15 {
        return format!("{x:.0}");
    }
    let s = format!("{x:.2}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// The states the run's learner saw: its first and last explorations replayed.
fn run_states(env: &dyn Environment, run_dir: &Path, results: &Value, seed: u64) -> Result<Vec<State>, Exit> {
    let path = run_dir.join("checkpoint.json");
    let text = crate::cmd::files::read_text(&path, vispred_core::input::Cap::JSON)?;
    let cp: Checkpoint = serde_json::from_str(&text)
        .map_err(|e| Exit::input(format!("{}: not a learning checkpoint: {e}", path.display())))?;
    let n_train =
        results["learning"]["train_tasks"].as_u64().map_or_else(|| env.default_num_tasks(Split::Train), |n| n as usize);
    let tasks = env.tasks(Split::Train, n_train, seed).map_err(Exit::error)?;
    let mut data = Dataset::new(tasks.iter().map(|t| t.goal.clone()).collect());
    let mut renders = Renders::default();
    let last = cp.explorations.len().saturating_sub(1);
    let mut picks = vec![0, last];
    picks.dedup();
    for i in picks {
        let Some(plans) = cp.plans(i) else { continue };
        let relaxed = cp.relaxed.get(i).cloned().unwrap_or_default();
        replay(env, &tasks[..plans.len().min(tasks.len())], &plans, &relaxed, &mut data, &mut renders)
            .map_err(|e| Exit::context(format!("replaying {}", path.display()), e))?;
    }
    Ok(data.states().to_vec())
}

/// The perception a page classifies with: the run's own (a VLM's answers from the cache only).
fn perception_of(results: &Value) -> PerceptionArgs {
    let perception = match results["perception"].as_str().unwrap_or("sim") {
        "vlm" => "replay",
        p => p,
    };
    let profile = &results["perception_profile"];
    let spec = match profile["source"].as_str() {
        Some("preset") | None => profile["name"].as_str().map(str::to_string),
        Some(file) => Some(file.to_string()),
    };
    PerceptionArgs {
        perception: perception.to_string(),
        error_rate: None,
        perception_profile: spec,
        vlm: None,
        vlm_base_url: None,
        max_per_request: 10,
    }
}

/// Writes `out/NAME.html` (and its images under `out/NAME/`) for the run in `run_dir`.
pub fn write(run_dir: &Path, out: &Path, name: &str) -> Result<PathBuf, Exit> {
    let read = |p: PathBuf| crate::cmd::files::read_text(&p, vispred_core::input::Cap::JSON);
    let results: Value = serde_json::from_str(&read(run_dir.join("results.json"))?)
        .map_err(|e| Exit::input(format!("{}: {e}", run_dir.join("results.json").display())))?;
    let env_name = results["env"].as_str().unwrap_or_default().to_string();
    let seed = results["seed"].as_u64().unwrap_or(1);
    let model_dir = run_dir.join("model");
    // A built-in world by its name; an external one by the command its config.toml records
    // (started in the run directory again).
    let config = run_dir.join("config.toml");
    let external = crate::config::load(Some(&config), &[], None)?.env.get(crate::cmd::world::COMMAND_KEY).is_some();
    let built_in = !external && vispred_sim::ENV_NAMES.contains(&env_name.as_str());
    let mut loaded = crate::config::load(Some(&config), &[], built_in.then_some(&*env_name))?;
    let world = match built_in {
        true => World::open(&env_name, None, &loaded.env, None)?,
        false => {
            let (_, cmd) = crate::cmd::world::which("", None, &mut loaded)?;
            World::open("", cmd.as_deref(), &loaded.env, Some(run_dir))?
        }
    };
    let page = write_page(&world, &loaded, run_dir, out, name, &results, &model_dir, seed);
    world.check()?;
    page
}

/// The page of a run whose world is `world`.
#[allow(clippy::too_many_arguments)]
fn write_page(
    world: &World,
    loaded: &crate::config::Loaded,
    run_dir: &Path,
    out: &Path,
    name: &str,
    results: &Value,
    model_dir: &Path,
    seed: u64,
) -> Result<PathBuf, Exit> {
    let read = |p: PathBuf| crate::cmd::files::read_text(&p, vispred_core::input::Cap::JSON);
    let (results, model_dir) = (results.clone(), model_dir.to_path_buf());
    let model = vispred_learn::model::load_model(&model_dir).map_err(Exit::error)?;
    let env = world.env();
    let states = run_states(env, run_dir, &results, seed)?;
    let perception = perception_of(&results);
    let cache = setup::open_cache()?;
    let (backend, _) = setup::backend(&perception, &loaded.settings, (env.name(), &|| world.judge()), seed, &cache)?;
    let abstractor = crate::cmd::evaluate::model_abstractor(env, &model, backend, &perception, Default::default())?;
    // A state the model cannot classify (a program error, an answer missing from the cache)
    // is left out of the examples, and the page says so.
    let (mut kept, mut abs, mut unclassified) = (Vec::new(), Vec::new(), (0usize, None));
    for s in states {
        match abstractor.abstract_state(&s) {
            Ok(a) => {
                kept.push(s);
                abs.push(a);
            }
            Err(e) => {
                unclassified.0 += 1;
                unclassified.1.get_or_insert_with(|| e.to_string());
            }
        }
    }
    let states = kept;
    let img_dir = out.join(name);
    std::fs::create_dir_all(&img_dir).map_err(|e| Exit::input(format!("cannot create {}: {e}", img_dir.display())))?;
    let ex = examples(&states, &abs, model.domain.predicates.len());
    let pddl = read(model_dir.join("domain.pddl"))?;
    let mut html = page(&model, &results, &states, &ex, &pddl, name, &img_dir)?;
    if let (n, Some(first)) = unclassified {
        let note = format!(
            "<p class=\"warning\">{n} state(s) could not be classified and are left out (first error: {}).</p>\n<h2>Predicates</h2>",
            esc(&first)
        );
        html = html.replacen("<h2>Predicates</h2>", &note, 1);
    }
    let trace = match vispred_core::input::read_text(&run_dir.join(TRACE_FILE), vispred_core::input::Cap::JSON) {
        Ok(text) => super::timeline::events(&text),
        Err(vispred_core::input::InputError::NotFound { .. }) => Vec::new(),
        Err(e) => return Err(e.into()),
    };
    html = html.replacen("</body>", &format!("{}</body>", super::timeline::section(&trace)), 1);
    let path = out.join(format!("{name}.html"));
    crate::cmd::files::write_atomic(&path, &html)?;
    Ok(path)
}

/// The plain-words gloss of a predicate's definition (its program's header, or its rule).
fn meaning(model: &LearnedModel, p: &vispred_learn::model::PredicateInfo) -> Option<String> {
    let program = p.program.as_ref().and_then(|f| model.programs.iter().find(|(g, _)| g == f)).map(|(_, s)| s.as_str());
    gloss::gloss(program, p.rule.as_deref())
}

fn atom_text(model: &LearnedModel, pred: usize, state: &State, args: &[ObjectId]) -> String {
    let p = model.domain.predicates.pred(PredicateId(pred as u32));
    let names: Vec<&str> = args.iter().map(|o| state.objects.name(*o)).collect();
    format!("{}({})", p.name, names.join(", "))
}

#[allow(clippy::too_many_arguments)]
fn figure(
    model: &LearnedModel,
    pred: usize,
    states: &[State],
    e: &Example,
    holds: bool,
    name: &str,
    img_dir: &Path,
) -> Result<String, Exit> {
    let state = &states[e.state];
    let label = if holds { "true" } else { "false" };
    let Some(img) = example_image(state, &e.args) else {
        return Ok(format!("<figure><figcaption>{label}: no image</figcaption></figure>"));
    };
    let file = format!("p{pred}_{label}.png");
    let path = img_dir.join(&file);
    img.save(&path).map_err(|e| Exit::input(format!("cannot write {}: {e}", path.display())))?;
    let atom = if e.args.is_empty() {
        format!("no atom of {} holds here", esc(&model.domain.predicates.pred(PredicateId(pred as u32)).name))
    } else {
        format!("{} is <b>{label}</b>", esc(&atom_text(model, pred, state, &e.args)))
    };
    Ok(format!(
        "<figure class=\"{label}\"><img src=\"{}/{file}\" alt=\"{} {label}\" width=\"{}\" height=\"{}\"><figcaption>{atom} (state {})</figcaption></figure>",
        esc(name),
        esc(&model.domain.predicates.pred(PredicateId(pred as u32)).name),
        img.width(),
        img.height(),
        e.state
    ))
}

fn page(
    model: &LearnedModel,
    results: &Value,
    states: &[State],
    ex: &[(Option<Example>, Option<Example>)],
    pddl: &str,
    name: &str,
    img_dir: &Path,
) -> Result<String, Exit> {
    let env = results["env"].as_str().unwrap_or("?");
    let approach = results["approach"].as_str().unwrap_or("?");
    let seed = results["seed"].as_u64().unwrap_or(0);
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{t}</title>\n<style>\n\
         body {{ font-family: sans-serif; margin: 2em; max-width: 70em; }}\n\
         pre {{ background: #f4f4f4; padding: 0.6em; overflow-x: auto; }}\n\
         figure {{ display: inline-block; margin: 0.5em; vertical-align: top; }}\n\
         figure img {{ max-width: 36em; height: auto; }}\n\
         td.gloss, p.gloss {{ color: #333; font-style: italic; }}\n\
         figure.true figcaption {{ color: #176317; }} figure.false figcaption {{ color: #8a1b1b; }}\n\
         table {{ border-collapse: collapse; }} td, th {{ border: 1px solid #ccc; padding: 0.2em 0.5em; }}\n\
         </style>\n</head>\n<body>\n<h1>{t}</h1>\n<p>Success on {n} test tasks: {sr:.1}%. Examples are states from this run's \
         own exploration ({ns} states), classified by the model.</p>\n",
        t = esc(&format!("{env} · {approach} · seed {seed}")),
        n = results["num_tasks"].as_u64().unwrap_or(0),
        sr = 100.0 * results["success_rate"].as_f64().unwrap_or(0.0),
        ns = states.len(),
    );
    h.push_str("<h2>Predicates</h2>\n<table>\n<tr><th>predicate</th><th>meaning</th><th>kind</th><th>origin</th><th>iteration</th><th>cost</th></tr>\n");
    for p in &model.predicates {
        let _ = writeln!(
            h,
            "<tr><td><a href=\"#{id}\">{n}</a>({a})</td><td class=\"gloss\">{g}</td><td>{k}</td><td>{o}</td><td>{i}</td><td>{c}</td></tr>",
            g = esc(&meaning(model, p).unwrap_or_default()),
            id = esc(&p.name),
            n = esc(&p.name),
            a = esc(&p.params.join(", ")),
            k = esc(&p.kind),
            o = esc(&format!("{}{}", p.origin, p.strategy.as_deref().map(|s| format!(" ({s})")).unwrap_or_default())),
            i = p.iteration,
            c = round(p.cost)
        );
    }
    h.push_str("</table>\n");
    for p in &model.predicates {
        let Some(id) = model.domain.predicates.get(&p.name) else { continue };
        let _ = writeln!(h, "<h3 id=\"{0}\">{0}({1})</h3>", esc(&p.name), esc(&p.params.join(", ")));
        if let Some(g) = meaning(model, p) {
            let _ = writeln!(h, "<p class=\"gloss\">True when {}.</p>", esc(&g));
        }
        let source = match (&p.program, &p.rule) {
            (Some(file), _) => model.programs.iter().find(|(f, _)| f == file).map(|(_, s)| s.clone()),
            (None, Some(rule)) => Some(rule.clone()),
            _ => None,
        };
        match source {
            Some(s) => {
                let _ = writeln!(h, "<pre><code>{}</code></pre>", esc(&s));
            }
            None if p.kind == "given" => {
                h.push_str("<p>Given (a goal predicate, classified by the environment).</p>\n")
            }
            None => {}
        }
        let (t, f) = &ex[id.index()];
        match t {
            Some(e) => h.push_str(&figure(model, id.index(), states, e, true, name, img_dir)?),
            None => h.push_str("<p>Never true in the data.</p>"),
        }
        match f {
            Some(e) => h.push_str(&figure(model, id.index(), states, e, false, name, img_dir)?),
            None => h.push_str("<p>Never false in the data.</p>"),
        }
        h.push('\n');
    }
    h.push_str("<h2>High-level actions</h2>\n");
    for block in action_blocks(pddl) {
        let _ = writeln!(h, "<pre><code>{}</code></pre>", esc(&block));
    }
    h.push_str("</body>\n</html>\n");
    Ok(h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn action_blocks_keep_their_comments_and_balance_parentheses() {
        let pddl = "(define (domain d)\n  (:predicates (p ?x))\n  ;; vispred: skill Pick ?b\n  (:action A\n    :parameters (?b)\n    :effect (and (p ?b)))\n  (:action B :parameters () :effect (and))\n)\n";
        let blocks = action_blocks(pddl);
        assert_eq!(blocks.len(), 2);
        assert!(blocks[0].starts_with(";; vispred: skill Pick ?b\n(:action A"), "{}", blocks[0]);
        assert!(blocks[0].ends_with("(p ?b)))"), "{}", blocks[0]);
        assert_eq!(blocks[1], "(:action B :parameters () :effect (and))");
        assert_eq!(esc("<a & \"b\">"), "&lt;a &amp; &quot;b&quot;&gt;");
    }

    #[test]
    fn crops_frame_the_objects_at_least_the_minimum_size_inside_the_frame() {
        // One small block near the left edge of an 800 x 900 frame.
        let (x, y, w, h) = crop_rect(&[(5, 400, 45, 440)], 800, 900);
        assert!(w >= MIN_CROP.0 && h >= MIN_CROP.1, "{w}x{h}");
        assert!(x <= 5 && x + w > 45 && y <= 400 && y + h > 440 && x + w <= 800 && y + h <= 900);
        // Two objects far apart: the crop holds both, with the margin.
        let (x, _, w, _) = crop_rect(&[(100, 100, 150, 150), (600, 500, 700, 600)], 800, 900);
        assert!(x <= 60 && x + w >= 740, "{x} {w}");
        // A frame smaller than the minimum is shown whole; no objects, the whole frame.
        assert_eq!(crop_rect(&[(1, 1, 2, 2)], 100, 50), (0, 0, 100, 50));
        assert_eq!(crop_rect(&[], 800, 900), (0, 0, 800, 900));
        assert_eq!(
            (round(3.0), round(3.5), round(0.123456), round(12.3456)),
            ("3".into(), "3.5".into(), "0.12".into(), "12.35".into())
        );
    }
}
