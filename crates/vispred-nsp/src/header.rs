//! The header of a predicate program: `Name(?var: type, ...) — meaning`, written as a comment
//! line or as the first line of a docstring (the module's or `holds`'s). It is the program's
//! signature; the code never has to repeat it.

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

/// Finds the header: the first comment or docstring line, before the end of `holds`'s first
/// lines, that parses as a signature.
pub fn find_header(source: &str) -> Result<Header, String> {
    let mut after_holds = None;
    for (i, raw) in source.lines().enumerate() {
        let line = raw.trim();
        if line.starts_with("def holds") || (line.starts_with("def _") && line.contains("_NSP_holds")) {
            after_holds = Some(0);
        }
        if let Some(n) = after_holds.as_mut() {
            *n += 1;
            if *n > 4 {
                break;
            }
        }
        let text = line.trim_start_matches('#').trim().trim_matches(|c| c == '"' || c == '\'').trim();
        if !(raw.trim_start().starts_with('#') || line.starts_with("\"\"\"") || line.starts_with("'''")) {
            continue;
        }
        if let Some(h) = parse_signature(text, i as u32 + 1) {
            return Ok(h);
        }
    }
    Err("no header found: the file must start with a line like \
         `# Holding(?robot: robot, ?block: block) — the robot is holding the block`"
        .to_string())
}

/// Parses `Name(?a: t, ?b - u) — meaning`; `None` if the text is not a signature.
pub fn parse_signature(text: &str, line: u32) -> Option<Header> {
    let open = text.find('(')?;
    let name = text[..open].trim();
    if !is_identifier(name) {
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
    fn missing_or_malformed_header_is_an_error() {
        assert!(find_header("def holds(state, objects):\n    return True\n").is_err());
        assert!(find_header("# Holding(?robot robot) — bad\n").is_err());
        assert!(find_header("# just a comment (with parens)\n").is_err());
    }
}
