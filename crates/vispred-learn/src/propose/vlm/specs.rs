//! Predicate specifications in a reply (the "# Predicate Proposals" list of docs/design.md §3.3): one
//! `Name(?v: type, …): assertion` per line. Replies decorate these lines with list markers,
//! bold and backticks, and mix them with prose; the decoration is stripped, prose is passed
//! over, and a line that means to be a spec but does not parse, has a name that breaks the
//! identifier rule (`vispred_core::name`), or names a type the environment lacks, is
//! reported with its line number, cut and escaped (it goes back to the model).

use vispred_core::TypeTable;
use vispred_core::name::{NameError, check_name};
use vispred_core::text::for_message;
use vispred_nsp::header::{name_rule, parse_signature};

/// One proposed predicate, before it has code.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Spec {
    pub name: String,
    /// (variable, type name) per parameter.
    pub params: Vec<(String, String)>,
    /// What must hold, in words (the text after the signature).
    pub assertion: String,
}

impl Spec {
    /// `Name(?a: t, ?b: u)`.
    pub fn signature(&self) -> String {
        let params: Vec<String> = self.params.iter().map(|(v, t)| format!("?{v}: {t}")).collect();
        format!("{}({})", self.name, params.join(", "))
    }
}

/// A spec line that could not be used: its 1-based line in the reply and why.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SpecProblem {
    pub line: usize,
    /// The line as written, cut and escaped.
    pub text: String,
    /// The name it proposed, cut and escaped.
    pub name: String,
    pub message: String,
}

impl std::fmt::Display for SpecProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "line {} `{}`: {}", self.line, self.text, self.message)
    }
}

/// The specs in `reply`, first of each name kept; parameter types must be types of `types`.
pub fn parse_specs(reply: &str, types: &TypeTable) -> (Vec<Spec>, Vec<SpecProblem>) {
    let mut specs: Vec<Spec> = Vec::new();
    let mut problems = Vec::new();
    for (i, raw) in reply.lines().enumerate() {
        let text = undecorate(raw);
        // Only a line that opens a parameter list right after a word means to be a spec
        // (prose has spaces before its parentheses); the word is its name, whatever it holds.
        let Some(open) = text.find("(?").or_else(|| text.find("()")) else { continue };
        let name = &text[..open];
        if name.is_empty() || name.chars().any(char::is_whitespace) {
            continue;
        }
        let problem = |message: String| SpecProblem {
            line: i + 1,
            text: for_message(raw.trim(), 100),
            name: for_message(name, 100),
            message,
        };
        if let Err(e) = check_name(name) {
            problems.push(problem(format!("the predicate name {e}; {}", name_rule())));
            continue;
        }
        let Some(h) = parse_signature(&text, i as u32 + 1) else {
            problems.push(problem("expected `Name(?var: type, …): assertion`".into()));
            continue;
        };
        if let Some(e) = h.params.iter().find_map(|p| check_name(&p.var).err().filter(is_too_long)) {
            problems.push(problem(format!("the parameter name {e}")));
            continue;
        }
        if let Some(p) = h.params.iter().find(|p| types.get(&p.ty).is_none()) {
            let known: Vec<&str> = types.ids().map(|t| types.name(t)).collect();
            problems.push(problem(format!(
                "type `{}` does not exist; use one of: {} (specialise the name instead, e.g. `IsRed(?b: block)`)",
                for_message(&p.ty, 60),
                known.join(", ")
            )));
            continue;
        }
        if h.meaning.is_empty() {
            problems.push(problem("the assertion after the signature is missing".into()));
            continue;
        }
        if specs.iter().any(|s| s.name.eq_ignore_ascii_case(&h.name)) {
            continue;
        }
        specs.push(Spec {
            name: h.name,
            params: h.params.into_iter().map(|p| (p.var, p.ty)).collect(),
            assertion: h.meaning,
        });
    }
    (specs, problems)
}

/// A variable is not a name of the model (`?in` reads fine in PDDL), so only its length is
/// held to the rule.
fn is_too_long(e: &NameError) -> bool {
    matches!(e, NameError::TooLong { .. })
}

/// A line without list markers, emphasis and code quotes.
fn undecorate(line: &str) -> String {
    let mut t = line.trim().replace("**", "").replace('`', "");
    loop {
        let s = t.trim_start();
        let stripped = s
            .strip_prefix("- ")
            .or_else(|| s.strip_prefix("* "))
            .or_else(|| s.strip_prefix("• "))
            .or_else(|| s.strip_prefix("# "))
            .or_else(|| {
                let digits = s.chars().take_while(|c| c.is_ascii_digit()).count();
                (digits > 0).then(|| &s[digits..]).and_then(|r| r.strip_prefix(". ").or_else(|| r.strip_prefix(") ")))
            });
        match stripped {
            Some(r) => t = r.to_string(),
            None => return s.to_string(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn types() -> TypeTable {
        let mut t = TypeTable::new();
        t.add("robot", None).unwrap();
        t.add("block", None).unwrap();
        t
    }

    #[test]
    fn decorated_lines_parse_and_prose_is_passed_over() {
        let reply = "# Predicate Proposals\nProperty 1: whether the gripper holds a block.\n\
                     1. **Grasped(?r: robot, ?b: block)**: the robot is holding the block.\n\
                     - `Bare(?b:block)`: nothing is on top of the block.\n\n\
                     * PalmOpen(?r - robot) — the gripper is empty\n\
                     Grasped(?x: robot, ?y: block): a repeated name is ignored\n";
        let (specs, problems) = parse_specs(reply, &types());
        assert!(problems.is_empty(), "{problems:?}");
        let sigs: Vec<String> = specs.iter().map(Spec::signature).collect();
        assert_eq!(sigs, ["Grasped(?r: robot, ?b: block)", "Bare(?b: block)", "PalmOpen(?r: robot)"]);
        assert_eq!(specs[1].assertion, "nothing is on top of the block.");
    }

    #[test]
    fn unknown_types_and_broken_lines_are_reported_with_their_line() {
        let reply = "IsRed(?c: colour): the block is red\nOn(?a: block ?b: block): a on b\nTall(?b: block)\n";
        let (specs, problems) = parse_specs(reply, &types());
        assert!(specs.is_empty());
        assert_eq!(problems.iter().map(|p| p.line).collect::<Vec<_>>(), [1, 2, 3]);
        assert!(problems[0].message.contains("`colour` does not exist") && problems[0].message.contains("block"));
        assert!(problems[1].message.contains("expected"));
        assert!(problems[2].message.contains("assertion"));
    }
}
