//! What `learn` writes about a run beside the model: the VLM proposer's transcript
//! (`transcript.md` and its images) and the learning curve (`learning_curve.json`, `.csv`).

use std::path::Path;

use vispred_learn::invent::Iteration;
use vispred_learn::model::write_atomic;

use crate::exit::Exit;

/// `transcript.md` and, under `transcript/`, the images it names.
pub fn write_transcript(out_dir: &Path, p: &vispred_learn::propose::vlm::round::VlmProposer) -> Result<(), Exit> {
    let dir = out_dir.join("transcript");
    for (k, e) in p.transcript.iter().enumerate() {
        for (name, png) in e.turn.images.iter().zip(&e.turn.pngs) {
            std::fs::create_dir_all(&dir).map_err(|e| Exit::input(format!("cannot create {}: {e}", dir.display())))?;
            let path = dir.join(format!("{}-{name}", k + 1));
            if path.is_file() {
                continue;
            }
            std::fs::write(&path, png.as_slice())
                .map_err(|e| Exit::input(format!("cannot write {}: {e}", path.display())))?;
        }
    }
    Ok(write_atomic(&out_dir.join("transcript.md"), &transcript(p))?)
}

/// The VLM proposer's transcript: every exchange (images by their files under `transcript/`),
/// then what was dropped.
fn transcript(p: &vispred_learn::propose::vlm::round::VlmProposer) -> String {
    let mut out = String::from("# Proposal transcript\n");
    for (k, e) in p.transcript.iter().enumerate() {
        let t = &e.turn;
        out.push_str(&format!(
            "\n## {} · iteration {} · {} · template `{}` · reply {}{}\n\n",
            k + 1,
            e.iteration,
            e.strategy,
            t.template,
            t.reply_hash,
            if t.cached { " (cached)" } else { "" }
        ));
        if !t.images.is_empty() {
            let files: Vec<String> = t.images.iter().map(|n| format!("transcript/{}-{n}", k + 1)).collect();
            out.push_str(&format!("Images: {}\n\n", files.join(", ")));
        }
        out.push_str(&format!(
            "### Prompt\n\n````text\n{}\n````\n\n### Reply\n\n````text\n{}\n````\n",
            t.prompt,
            // A reply is the server's text: no escape sequence of it may reach a terminal
            // that shows the transcript.
            vispred_core::text::escape_control_keep_lines(&t.reply)
        ));
    }
    if !p.dropped.is_empty() {
        out.push_str("\n## Dropped\n\n");
        for (ite, what, why) in &p.dropped {
            let (what, why) =
                (vispred_core::text::for_message(what, 200), vispred_core::text::escape_control_keep_lines(why));
            out.push_str(&format!("- iteration {ite}: {what}: {}\n", why.replace('\n', "\n  ")));
        }
    }
    out
}

/// `learning_curve.json` and `learning_curve.csv`.
pub fn write_curve(dir: &Path, curve: &[Iteration]) -> Result<(), Exit> {
    write_atomic(&dir.join("learning_curve.json"), &serde_json::to_string_pretty(curve).expect("curves serialise"))?;
    let header = [
        "iteration",
        "candidates",
        "eligible",
        "proposed",
        "strategy",
        "score_kind",
        "score",
        "score_evals",
        "selected",
        "hlas",
        "solve_rate",
        "failed_plans",
        "interactions",
        "states",
        "transitions",
        "failures",
        "wall_s",
    ];
    let rows = curve.iter().map(|it| {
        vec![
            it.iteration.to_string(),
            it.candidates.to_string(),
            it.eligible.to_string(),
            it.proposed.to_string(),
            it.strategy.clone().unwrap_or_default(),
            it.score_kind.clone().unwrap_or_default(),
            it.score.map(|s| s.to_string()).unwrap_or_default(),
            it.score_evals.to_string(),
            it.selected.join(" "),
            it.hlas.to_string(),
            it.solve_rate.to_string(),
            it.failed_plans.to_string(),
            it.interactions.to_string(),
            it.states.to_string(),
            it.transitions.to_string(),
            it.failures.to_string(),
            format!("{:.3}", it.wall_s),
        ]
    });
    let csv = super::files::csv_text(&header, rows);
    write_atomic(&dir.join("learning_curve.csv"), &csv)?;
    Ok(())
}
