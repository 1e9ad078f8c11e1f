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

/// The longest line of the model summary; a longer definition or HLA is cut.
const SUMMARY_WIDTH: usize = 160;

/// What `learn` prints at its end about the model: each predicate with its definition (a
/// program's meaning, a rule, or that the environment gives it), each HLA with its skill,
/// preconditions and effects, one line each, cut to [`SUMMARY_WIDTH`].
pub fn model_summary(model: &vispred_learn::model::LearnedModel) -> String {
    let cut = |s: &str| {
        let s = vispred_core::text::escape_control(s);
        match s.chars().count() > SUMMARY_WIDTH {
            true => format!("{}…", s.chars().take(SUMMARY_WIDTH - 1).collect::<String>()),
            false => s.into_owned(),
        }
    };
    let invented = model.predicates.iter().filter(|p| p.kind != "given").count();
    let mut out = format!("predicates ({}, {invented} invented):\n", model.predicates.len());
    for p in &model.predicates {
        let definition = match (p.kind.as_str(), &p.program, &p.rule) {
            ("given", _, _) => "given by the environment".to_string(),
            (_, Some(file), _) => meaning(model, file).unwrap_or_else(|| format!("program {file}")),
            (_, _, Some(rule)) => rule_body(&rule.split_whitespace().collect::<Vec<_>>().join(" ")),
            _ => p.kind.clone(),
        };
        let from = match p.kind.as_str() {
            "given" => String::new(),
            _ => format!("  [{}, iteration {}]", p.origin, p.iteration),
        };
        out.push_str(&format!("  {}\n", cut(&format!("{}({})  {definition}{from}", p.name, p.params.join(", ")))));
    }
    let hlas = hla_lines(&vispred_plan::pddl::write_domain(&model.domain));
    out.push_str(&format!("HLAs ({}):\n", hlas.len()));
    for h in hlas {
        out.push_str(&format!("  {}\n", cut(&h)));
    }
    out
}

/// A `:derived` rule as `:= BODY` (its head is the predicate the line names already).
fn rule_body(rule: &str) -> String {
    let Some(rest) = rule.strip_prefix("(:derived ") else { return rule.to_string() };
    let mut depth = 0usize;
    for (i, c) in rest.char_indices() {
        match c {
            '(' => depth += 1,
            ')' if depth == 1 => {
                let body = rest[i + 1..].trim();
                return format!(":= {}", body.strip_suffix(')').unwrap_or(body).trim());
            }
            ')' => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    rule.to_string()
}

/// The meaning a program's header gives (`# Name(?x: t) — meaning`).
fn meaning(model: &vispred_learn::model::LearnedModel, file: &str) -> Option<String> {
    let (_, source) = model.programs.iter().find(|(f, _)| f == file)?;
    let header = source.lines().find(|l| l.starts_with('#'))?;
    header.split_once('—').map(|(_, m)| m.trim().to_string())
}

/// One line per action of a PDDL domain as `write_domain` writes it: `Name(params)  skill S
/// ?a  pre ...  eff ...`.
fn hla_lines(pddl: &str) -> Vec<String> {
    let strip_and = |s: &str| {
        let s = s.trim();
        match s.strip_prefix("(and").and_then(|r| r.strip_suffix(')')) {
            Some(inner) if inner.trim().is_empty() => "—".to_string(),
            Some(inner) => inner.trim().to_string(),
            None => s.to_string(),
        }
    };
    let (mut out, mut skill, mut current) = (Vec::new(), None::<String>, String::new());
    for line in pddl.lines().map(str::trim) {
        if let Some(s) = line.strip_prefix(";; vispred: skill ") {
            skill = Some(s.to_string());
        } else if let Some(name) = line.strip_prefix("(:action ") {
            current = name.to_string();
        } else if let Some(p) = line.strip_prefix(":parameters ") {
            let params = p.trim().trim_start_matches('(').trim_end_matches(')');
            current = format!("{current}({params})");
            if let Some(s) = skill.take() {
                current.push_str(&format!("  skill {s}"));
            }
        } else if let Some(p) = line.strip_prefix(":precondition ") {
            current.push_str(&format!("  pre {}", strip_and(p)));
        } else if let Some(e) = line.strip_prefix(":effect ") {
            // The line's last parenthesis closes the action.
            let e = e.trim().strip_suffix(')').unwrap_or(e);
            out.push(format!("{current}  eff {}", strip_and(e)));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rule_shows_its_body() {
        assert_eq!(
            rule_body("(:derived (N0 ?a - b) (not (exists (?z - b) (P ?z))))"),
            ":= (not (exists (?z - b) (P ?z)))"
        );
        assert_eq!(rule_body("(:derived (N0) (P))"), ":= (P)");
    }

    #[test]
    fn actions_are_one_line_each_with_skill_preconditions_and_effects() {
        let pddl = "(define (domain d)\n  (:action Pick0\n    :parameters (?b0 - block)\n    :precondition (and)\n    \
                    :effect (and (H ?b0)))\n  ;; vispred: skill Place ?b0 ?t1\n  (:action Place1\n    :parameters (?b0 - \
                    block ?t1 - target)\n    :precondition (and (H ?b0))\n    :effect (and (C ?b0 ?t1) (not (H ?b0))))\n)\n";
        assert_eq!(
            hla_lines(pddl),
            [
                "Pick0(?b0 - block)  pre —  eff (H ?b0)",
                "Place1(?b0 - block ?t1 - target)  skill Place ?b0 ?t1  pre (H ?b0)  eff (C ?b0 ?t1) (not (H ?b0))"
            ]
        );
    }
}
