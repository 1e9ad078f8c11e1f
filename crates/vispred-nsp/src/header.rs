//! The header of a predicate program: `Name(?var: type, ...) — meaning`, written as a comment
//! line or as the first line of a docstring (the module's or `holds`'s). It is the program's
//! signature; the code never has to repeat it.

use vispred_core::name::{MAX_NAME_LEN, NameError, check_name};

/// A typed parameter as declared in the header (`?robot: robot`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct HeaderParam {
    pub var: String,
    pub ty: String,
}

/// A parsed header.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Header {
    pub name: String,
    pub params: Vec<HeaderParam>,
    pub meaning: String,
    /// The 1-based line it was found on.
    pub line: u32,
}

const SEPARATORS: [&str; 5] = ["—", "–", "--", "-", ":"];

/// The lines a header may be on — comment lines and docstring starts, up to a few lines into
/// `holds` — as (0-based index, the line's text without its comment or quote marks).
fn header_lines(source: &str) -> impl Iterator<Item = (usize, &str)> {
    let mut after_holds = None;
    source
        .lines()
        .enumerate()
        .take_while(move |(_, raw)| {
            let line = raw.trim();
            if line.starts_with("def holds") || (line.starts_with("def _") && line.contains("_NSP_holds")) {
                after_holds = Some(0);
            }
            match after_holds.as_mut() {
                Some(n) => {
                    *n += 1;
                    *n <= 4
                }
                None => true,
            }
        })
        .filter_map(|(i, raw)| {
            let line = raw.trim();
            let text = line.trim_start_matches('#').trim().trim_matches(|c| c == '"' || c == '\'').trim();
            (raw.trim_start().starts_with('#') || line.starts_with("\"\"\"") || line.starts_with("'''"))
                .then_some((i, text))
        })
}

/// A source with no line that parses as a header.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "no header found: the file must start with a line like \
     `# Holding(?robot: robot, ?block: block) — the robot is holding the block`"
)]
pub struct NoHeader;

/// Finds the header: the first comment or docstring line, before the end of `holds`'s first
/// lines, that parses as a signature.
pub fn find_header(source: &str) -> Result<Header, NoHeader> {
    for (i, text) in header_lines(source) {
        if let Some(h) = parse_signature(text, i as u32 + 1) {
            return Ok(h);
        }
    }
    Err(NoHeader)
}

/// A header name that breaks the identifier rule ([`vispred_core::name`]): its 1-based line
/// and column and why. It is the found header's name, or the name of a line before it that is
/// a signature but for its name (`a/b(?x: t)`, `Is\u{1b}[31mRed(?x: t)`, which
/// [`parse_signature`] does not take), since the model meant that line, not a later comment,
/// as the header.
pub fn misnamed(source: &str) -> Option<(u32, u32, NameError)> {
    for (i, text) in header_lines(source) {
        let Some(h) = parse_signature_any_name(text, i as u32 + 1) else { continue };
        if let Err(e) = check_name(&h.name) {
            let raw = source.lines().nth(i).unwrap_or_default();
            let col = raw.find(&h.name).map_or(0, |b| raw[..b].chars().count() as u32 + 1);
            return Some((i as u32 + 1, col, e));
        }
        if is_identifier(&h.name) {
            return None;
        }
    }
    None
}

/// The identifier rule in words, for messages that go back to a model.
pub fn name_rule() -> String {
    format!(
        "a name is an ASCII letter, then ASCII letters, digits, `_` or `-`, at most {MAX_NAME_LEN} characters, \
         and not a PDDL or Starlark keyword"
    )
}

/// Parses `Name(?a: t, ?b - u) — meaning`; `None` if the text is not a signature.
pub fn parse_signature(text: &str, line: u32) -> Option<Header> {
    parse_signature_any_name(text, line).filter(|h| is_identifier(&h.name))
}

/// [`parse_signature`] with any name without whitespace (`a/b`, `1st`, a 10 KB run), for
/// telling a model what is wrong with the name of a line it meant as a signature.
pub fn parse_signature_any_name(text: &str, line: u32) -> Option<Header> {
    let open = text.find('(')?;
    let name = text[..open].trim();
    if name.is_empty() || name.chars().any(char::is_whitespace) {
        return None;
    }
    let close = open + text[open..].find(')')?;
    let params = parse_params(&text[open + 1..close])?;
    let mut meaning = text[close + 1..].trim();
    for sep in SEPARATORS {
        if let Some(rest) = meaning.strip_prefix(sep) {
            meaning = rest.trim();
            break;
        }
    }
    Some(Header { name: name.to_string(), params, meaning: meaning.to_string(), line })
}

fn parse_params(text: &str) -> Option<Vec<HeaderParam>> {
    if text.trim().is_empty() {
        return Some(Vec::new());
    }
    text.split(',').filter(|p| !p.trim().is_empty()).map(parse_param).collect()
}

fn parse_param(text: &str) -> Option<HeaderParam> {
    let (var, ty) = text.split_once(':').or_else(|| text.split_once(" - "))?;
    let var = var.trim().trim_start_matches('?');
    let ty = ty.trim();
    (is_identifier(var) && is_identifier(ty)).then(|| HeaderParam { var: var.to_string(), ty: ty.to_string() })
}

fn is_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn comment_header_with_em_dash() {
        let h =
            find_header("# Holding(?robot: robot, ?block: block) — the robot holds it.\ndef holds(s, o):\n").unwrap();
        assert_eq!(h.name, "Holding");
        assert_eq!(h.params.len(), 2);
        assert_eq!(h.params[1], HeaderParam { var: "block".into(), ty: "block".into() });
        assert_eq!(h.meaning, "the robot holds it.");
        assert_eq!(h.line, 1);
    }

    #[test]
    fn docstring_header_pddl_style_and_nullary() {
        let h = find_header("def holds(state, objects):\n    \"\"\"On(?x - block, ?y - block): x is on y.\"\"\"\n")
            .unwrap();
        assert_eq!((h.name.as_str(), h.params.len(), h.line), ("On", 2, 2));
        assert_eq!(find_header("# HandEmpty() — nothing held\n").unwrap().params.len(), 0);
    }

    #[test]
    fn a_header_meant_with_a_bad_name_is_found_with_its_place() {
        let at = |src: &str| misnamed(src).map(|(l, c, e)| (l, c, e.to_string()));
        assert_eq!(at("# On(?a: block, ?b: block) — a on b\ndef holds(s, o):\n"), None);
        let (line, col, why) = at("import math\n# and(?b: block) — x\ndef holds(s, o):\n").unwrap();
        assert_eq!((line, col), (2, 3));
        assert!(why.contains("reserved PDDL word"), "{why}");
        for bad in ["a/b", "../x", "Is\u{1b}[31mRed", "_x", "1st"] {
            let src = format!("# {bad}(?b: block) — x\ndef holds(s, o):\n    # Bare(?b: block) is true\n");
            assert!(at(&src).is_some(), "{bad}: the comment inside holds is not taken instead");
        }
        let long = format!("# {}(?b: block) — x\n", "x".repeat(10_000));
        assert!(at(&long).unwrap().2.len() < 200);
        // A comment that is no signature (params without types) is passed over.
        assert_eq!(at("# _near(?a, ?b) is a helper\n# Near(?a: block, ?b: block) — x\n"), None);
    }

    #[test]
    fn missing_or_malformed_header_is_an_error() {
        assert!(find_header("def holds(state, objects):\n    return True\n").is_err());
        assert!(find_header("# Holding(?robot robot) — bad\n").is_err());
        assert!(find_header("# just a comment (with parens)\n").is_err());
    }
}
