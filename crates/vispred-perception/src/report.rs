//! Plain-text reports of an abstraction: the atoms that hold with the questions behind each,
//! the assertions asked with their answers, where the answers came from and the atoms that
//! asked them, and the predicates that failed. Objects are named as everywhere else: by name,
//! which is also the label drawn on the image.

use std::fmt::Write;

use vispred_core::{AbstractState, PredicateTable, State};

use crate::perceiver::{Abstraction, AnswerSource};

/// The report `vispred predicate eval` prints.
pub fn format_abstraction(a: &Abstraction, preds: &PredicateTable, state: &State, backend: &str) -> String {
    let mut out = String::new();
    let atoms = AbstractState::from_atoms(a.evaluation.atoms.clone());
    let _ = writeln!(out, "atoms that hold ({}):", atoms.len());
    for atom in atoms.iter() {
        let _ = writeln!(out, "  {}", atom.display(preds, &state.objects));
        for q in a.assertions.iter().filter(|q| q.origins.contains(atom)) {
            let _ = writeln!(out, "      asked \"{}\" -> {}", q.query.text, answer_text(q));
        }
    }
    let _ = writeln!(out, "assertions asked ({}, {} request(s) to {backend}):", a.assertions.len(), a.requests);
    for q in &a.assertions {
        let c = &q.query.crop;
        let answer = answer_text(q);
        let source = match q.source {
            AnswerSource::Cache => " (cached)",
            AnswerSource::Backend | AnswerSource::None => "",
        };
        let origins: Vec<String> = q.origins.iter().map(|g| g.display(preds, &state.objects).to_string()).collect();
        let asker = if origins.is_empty() { String::new() } else { format!("; asked for {}", origins.join(", ")) };
        let _ = writeln!(
            out,
            "  \"{}\" [crop {},{} to {},{}] -> {answer}{source}{asker}",
            q.query.text, c.left, c.lower, c.right, c.upper
        );
    }
    if !a.evaluation.errors.is_empty() {
        let _ = writeln!(out, "errors ({}):", a.evaluation.errors.len());
        for e in &a.evaluation.errors {
            let _ = writeln!(out, "  {e}");
        }
    }
    out
}

/// The answer; a doubted one with its confidence, a re-ask's with its view (certain answers
/// of the first look print as they always did).
fn answer_text(q: &crate::perceiver::AnsweredAssertion) -> String {
    let view = if q.view > 0 { format!(" from view {}", q.view) } else { String::new() };
    match &q.answer {
        Some(Ok(b)) if q.confidence < 1.0 => format!("{b} (confidence {:.2}){view}", q.confidence),
        Some(Ok(b)) => format!("{b}{view}"),
        Some(Err(e)) => format!("error: {e}"),
        None => "unanswered".to_string(),
    }
}
