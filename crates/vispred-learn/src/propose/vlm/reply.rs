//! From a model's reply to candidate sources. Replies put code in fenced blocks, mostly: a
//! block may hold several programs or rules, a fence may be left open when the reply was cut
//! off, and some replies give the code bare between sentences of prose. Each program becomes
//! one [`Piece::Program`] (a header comment, helpers, `def holds`), each `(:derived …)` form
//! one [`Piece::Rule`]; what is neither is left out and counted, so the repair prompt can say
//! what was not understood.

use vispred_nsp::header::parse_signature;

/// One candidate source found in a reply.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Piece {
    /// A `.star` program (our Starlark dialect), as written.
    Program(String),
    /// One `(:derived …)` form.
    Rule(String),
}

/// What [`extract`] found.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Extracted {
    pub pieces: Vec<Piece>,
    /// Whether the code came from fenced blocks (else from bare lines among prose).
    pub fenced: bool,
    /// Whether a fence was still open at the end of the reply (a cut-off reply).
    pub unterminated: bool,
    /// Blocks that held neither a program nor a rule.
    pub skipped: usize,
}

/// The programs and rules in `reply`: from its fenced blocks when it has any, else from its
/// runs of code-like lines.
pub fn extract(reply: &str) -> Extracted {
    let (blocks, unterminated) = fenced_blocks(reply);
    let fenced = !blocks.is_empty();
    let blocks = if fenced { blocks } else { bare_blocks(reply) };
    let mut out = Extracted { fenced, unterminated, ..Extracted::default() };
    for block in blocks {
        let pieces = pieces_of(&block);
        if pieces.is_empty() {
            out.skipped += 1;
        }
        out.pieces.extend(pieces);
    }
    out
}

/// The contents of the reply's fenced blocks (``` or ~~~, any language tag), and whether the
/// last one was left open.
fn fenced_blocks(reply: &str) -> (Vec<String>, bool) {
    let mut blocks = Vec::new();
    let mut open: Option<(&str, Vec<&str>)> = None;
    for line in reply.lines() {
        let t = line.trim_start();
        match &mut open {
            None => {
                for fence in ["```", "~~~"] {
                    if t.starts_with(fence) {
                        open = Some((fence, Vec::new()));
                        break;
                    }
                }
            }
            Some((fence, lines)) => {
                if t.starts_with(*fence) && t.trim_start_matches(*fence).trim().is_empty() {
                    blocks.push(lines.join("\n"));
                    open = None;
                } else {
                    lines.push(line);
                }
            }
        }
    }
    let unterminated = open.is_some();
    if let Some((_, lines)) = open
        && !lines.is_empty()
    {
        blocks.push(lines.join("\n"));
    }
    (blocks, unterminated)
}

/// Runs of code-like lines in a reply without fences: a line of prose at the margin ends a
/// run, unless it falls inside an open S-expression.
fn bare_blocks(reply: &str) -> Vec<String> {
    let mut blocks = Vec::new();
    let mut run: Vec<&str> = Vec::new();
    let mut depth: i64 = 0;
    for line in reply.lines() {
        let code = depth > 0 || looks_like_code(line);
        if code {
            if !(run.is_empty() && line.trim().is_empty()) {
                run.push(line);
            }
            depth = (depth + paren_balance(line)).max(0);
        } else if !run.is_empty() {
            blocks.push(run.join("\n"));
            run.clear();
        }
    }
    if !run.is_empty() {
        blocks.push(run.join("\n"));
    }
    blocks
}

/// Whether a line outside any fence reads as code rather than prose.
fn looks_like_code(line: &str) -> bool {
    let t = line.trim();
    if t.is_empty() || line.starts_with([' ', '\t']) {
        return true;
    }
    let starts = ["#", "def ", "(", ")", ";", "\"\"\"", "'''", "return", "if ", "for ", "elif ", "else:"];
    if starts.iter().any(|s| t.starts_with(s)) {
        return true;
    }
    // An assignment at the margin (`_MARGIN = 10`, `name = "..."`).
    t.split_once('=').is_some_and(|(lhs, rhs)| {
        let lhs = lhs.trim();
        !rhs.starts_with('=') && !lhs.is_empty() && lhs.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
    })
}

/// Opening minus closing parentheses outside comments and strings.
fn paren_balance(line: &str) -> i64 {
    let mut n = 0;
    let mut in_string = false;
    for c in line.chars() {
        match c {
            '"' => in_string = !in_string,
            ';' if !in_string => break,
            '(' if !in_string => n += 1,
            ')' if !in_string => n -= 1,
            _ => {}
        }
    }
    n
}

/// The programs or rules of one block.
fn pieces_of(block: &str) -> Vec<Piece> {
    if block.contains("(:derived") {
        return derived_forms(block).into_iter().map(Piece::Rule).collect();
    }
    split_programs(block).into_iter().map(Piece::Program).collect()
}

/// The top-level `(:derived …)` forms of a block, each as written (a form left open at the
/// end is kept, so its parse error can be sent back).
fn derived_forms(block: &str) -> Vec<String> {
    let mut forms = Vec::new();
    let mut depth = 0i64;
    let mut start: Option<usize> = None;
    let mut in_string = false;
    let mut in_comment = false;
    for (i, c) in block.char_indices() {
        if in_comment {
            in_comment = c != '\n';
            continue;
        }
        match c {
            '"' => in_string = !in_string,
            ';' if !in_string => in_comment = true,
            '(' if !in_string => {
                if depth == 0 {
                    start = Some(i);
                }
                depth += 1;
            }
            ')' if !in_string && depth > 0 => {
                depth -= 1;
                if depth == 0
                    && let Some(s) = start.take()
                {
                    forms.push(block[s..=i].to_string());
                }
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        forms.push(block[s..].trim_end().to_string());
    }
    forms.retain(|f| f.trim_start_matches('(').trim_start().starts_with(":derived"));
    forms
}

/// A block cut into programs: a header line that comes after the current program's `holds`
/// starts the next one. A block with no `def` at all is not a program.
fn split_programs(block: &str) -> Vec<String> {
    let mut programs = Vec::new();
    let mut current: Vec<&str> = Vec::new();
    let mut has_holds = false;
    for (i, line) in block.lines().enumerate() {
        let t = line.trim();
        // A comment inside `holds` may look like a signature; a header starts at the margin.
        if has_holds && line.starts_with('#') && is_header(t, i) {
            programs.push(current.join("\n"));
            current.clear();
            has_holds = false;
        }
        if t.starts_with("def holds") || (t.starts_with("def _") && t.contains("_NSP_holds")) {
            has_holds = true;
        }
        current.push(line);
    }
    programs.push(current.join("\n"));
    programs
        .into_iter()
        .map(|p| format!("{}\n", p.trim_matches('\n').trim_end()))
        .filter(|p| p.lines().any(|l| l.trim_start().starts_with("def ")))
        .collect()
}

/// Whether a line is a program header (`# Name(?x: type, …) — meaning`).
fn is_header(line: &str, index: usize) -> bool {
    line.starts_with('#') && parse_signature(line.trim_start_matches('#').trim(), index as u32 + 1).is_some()
}

#[cfg(test)]
mod tests {
    use super::*;

    const GRASPED: &str = "# Grasped(?r: robot, ?b: block) — the robot holds the block\n\
                           def holds(state, objects):\n    r, b = objects\n    return state.get(r, \"fingers\") < 0.5\n";

    fn programs(e: &Extracted) -> Vec<&str> {
        e.pieces.iter().filter_map(|p| if let Piece::Program(s) = p { Some(s.as_str()) } else { None }).collect()
    }

    #[test]
    fn fenced_blocks_with_two_programs_and_prose_between() {
        let reply = format!(
            "Here are the predicates.\n\n```python\n{GRASPED}\n# Bare(?b: block) — nothing is on it\ndef holds(state, objects):\n    return True\n```\n\nAnd a rule:\n```pddl\n(:derived (Above ?a - block ?b - block)\n  (Atop ?a ?b)) ; direct\n(:derived (Free ?b - block) (not (Grasped ?r ?b)))\n```\nThat is all."
        );
        let e = extract(&reply);
        assert!(e.fenced && !e.unterminated);
        assert_eq!(programs(&e).len(), 2);
        assert_eq!(programs(&e)[0], GRASPED);
        assert!(programs(&e)[1].starts_with("# Bare(?b: block)"));
        let rules: Vec<&Piece> = e.pieces.iter().filter(|p| matches!(p, Piece::Rule(_))).collect();
        assert_eq!(rules.len(), 2);
        assert_eq!(rules[0], &Piece::Rule("(:derived (Above ?a - block ?b - block)\n  (Atop ?a ?b))".into()));
    }

    #[test]
    fn prose_without_a_code_block_keeps_the_code_lines() {
        let reply = format!(
            "Sure! The predicate below checks the gripper.\n{GRASPED}This works because closed fingers mean a grasp.\n"
        );
        let e = extract(&reply);
        assert!(!e.fenced);
        assert_eq!(programs(&e), [GRASPED]);
    }

    #[test]
    fn a_cut_off_reply_keeps_its_open_block() {
        let reply = format!("```python\n{GRASPED}\n# Bare(?b: block) — nothing is on it\ndef holds(state, obj");
        let e = extract(&reply);
        assert!(e.unterminated);
        assert_eq!(programs(&e).len(), 2, "the cut program is kept, to be sent back with its error");
        let rule = extract("```\n(:derived (Above ?a - block ?b - block) (or (Atop ?a ?b)");
        assert_eq!(rule.pieces, [Piece::Rule("(:derived (Above ?a - block ?b - block) (or (Atop ?a ?b)".into())]);
    }

    #[test]
    fn blocks_with_neither_are_counted_and_helpers_stay_with_their_program() {
        let reply = "```json\n{\"a\": 1}\n```\n```python\n_MARGIN = 10\n\ndef _near(a, b):\n    return abs(a - b) < 1\n\n# Near(?a: block, ?b: block) — close together\ndef holds(state, objects):\n    a, b = objects\n    return _near(state.get(a, \"x\"), state.get(b, \"x\"))\n```";
        let e = extract(reply);
        assert_eq!(e.skipped, 1);
        let p = programs(&e);
        assert_eq!(p.len(), 1);
        assert!(p[0].starts_with("_MARGIN = 10\n") && p[0].contains("def holds"));
    }

    #[test]
    fn a_comment_inside_holds_that_reads_like_a_header_does_not_split_the_program() {
        let program = "# Bare(?b: block) — nothing on it\ndef holds(state, objects):\n    b, = objects\n    # Bare(?b: block) must hold when nothing is above\n    return True\n";
        let e = extract(&format!("```python\n{program}```"));
        assert_eq!(programs(&e), [program]);
    }

    #[test]
    fn a_bare_rule_among_prose_spans_its_lines() {
        let reply = "The concept is:\n(:derived (Above ?a - block ?b - block)\n(or (Atop ?a ?b)\n(exists (?c - block) (and (Atop ?a ?c) (Above ?c ?b)))))\nIt is transitive.";
        let e = extract(reply);
        assert_eq!(e.pieces.len(), 1);
        let Piece::Rule(r) = &e.pieces[0] else { panic!("{e:?}") };
        assert!(r.ends_with("(Above ?c ?b)))))"), "{r}");
    }
}
