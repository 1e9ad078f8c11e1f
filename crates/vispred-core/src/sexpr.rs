//! S-expression reader for PDDL and the derived-predicate language: tokens with line and column,
//! `;` comments. PDDL is case-insensitive: every symbol keeps its spelling (for names) and a
//! lower-case form (for keywords); name tables look names up case-insensitively. The reader is
//! iterative and caps nesting depth, so hostile input cannot overflow the stack.

use crate::error::{Span, SyntaxError};

/// Deepest list nesting accepted. Real PDDL rarely exceeds 20.
pub const MAX_DEPTH: usize = 256;

#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SExpr {
    /// A symbol or number: `text` as written, `lower` lower-cased.
    Atom {
        text: String,
        lower: String,
        span: Span,
    },
    List {
        items: Vec<SExpr>,
        span: Span,
    },
}

impl SExpr {
    pub fn span(&self) -> Span {
        match self {
            SExpr::Atom { span, .. } | SExpr::List { span, .. } => *span,
        }
    }

    /// The lower-cased symbol, for matching keywords.
    pub fn as_atom(&self) -> Option<&str> {
        match self {
            SExpr::Atom { lower, .. } => Some(lower),
            SExpr::List { .. } => None,
        }
    }

    /// The symbol as written, for declared names.
    pub fn name(&self) -> Option<&str> {
        match self {
            SExpr::Atom { text, .. } => Some(text),
            SExpr::List { .. } => None,
        }
    }

    pub fn as_list(&self) -> Option<&[SExpr]> {
        match self {
            SExpr::List { items, .. } => Some(items),
            SExpr::Atom { .. } => None,
        }
    }

    /// The lower-cased head symbol of a list, e.g. `and` for `(AND ...)`.
    pub fn head(&self) -> Option<&str> {
        self.as_list().and_then(|l| l.first()).and_then(|h| h.as_atom())
    }
}

/// Reads all top-level expressions of `text`. Also extracts `;; vispred:` pragma comments,
/// returned with the position of the comment, so writers can carry extra information (skill
/// bindings of HLAs) that other PDDL tools ignore.
pub fn parse_all(text: &str, source_name: &str) -> Result<(Vec<SExpr>, Vec<Pragma>), SyntaxError> {
    let mut reader = Reader { chars: text.char_indices().peekable(), line: 1, col: 1, text };
    let mut stack: Vec<(Vec<SExpr>, Span)> = Vec::new();
    let mut top = Vec::new();
    let mut pragmas = Vec::new();
    let err = |span: Span, message: String| SyntaxError { source_name: source_name.to_string(), span, message };
    loop {
        reader.skip_space(&mut pragmas);
        let span = reader.span();
        let Some(&(_, c)) = reader.chars.peek() else { break };
        match c {
            '(' => {
                reader.bump();
                if stack.len() >= MAX_DEPTH {
                    return Err(err(span, format!("expressions nested deeper than {MAX_DEPTH} levels")));
                }
                stack.push((Vec::new(), span));
            }
            ')' => {
                reader.bump();
                let Some((items, open)) = stack.pop() else {
                    return Err(err(span, "unexpected `)`".into()));
                };
                let list = SExpr::List { items, span: open };
                match stack.last_mut() {
                    Some((parent, _)) => parent.push(list),
                    None => top.push(list),
                }
            }
            _ => {
                let text = reader.symbol();
                if text.is_empty() {
                    let bad = reader.bump().unwrap_or(' ');
                    return Err(err(span, format!("unexpected character {bad:?}")));
                }
                let atom = SExpr::Atom { lower: text.to_lowercase(), text, span };
                match stack.last_mut() {
                    Some((parent, _)) => parent.push(atom),
                    None => top.push(atom),
                }
            }
        }
    }
    if let Some((_, open)) = stack.last() {
        return Err(err(*open, "unclosed `(`: the input ended before its `)`".into()));
    }
    Ok((top, pragmas))
}

/// A `;; vispred: ...` comment (the text after the colon, trimmed, case kept).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Pragma {
    pub span: Span,
    pub text: String,
}

struct Reader<'a> {
    chars: std::iter::Peekable<std::str::CharIndices<'a>>,
    line: u32,
    col: u32,
    text: &'a str,
}

impl Reader<'_> {
    fn span(&self) -> Span {
        Span { line: self.line, col: self.col }
    }

    fn bump(&mut self) -> Option<char> {
        let (_, c) = self.chars.next()?;
        if c == '\n' {
            self.line += 1;
            self.col = 1;
        } else {
            self.col += 1;
        }
        Some(c)
    }

    fn skip_space(&mut self, pragmas: &mut Vec<Pragma>) {
        while let Some(&(pos, c)) = self.chars.peek() {
            if c.is_whitespace() {
                self.bump();
            } else if c == ';' {
                let span = self.span();
                let rest = &self.text[pos..];
                let end = rest.find('\n').unwrap_or(rest.len());
                let comment = rest[..end].trim_start_matches(';').trim();
                if let Some(p) = comment.strip_prefix("vispred:") {
                    pragmas.push(Pragma { span, text: p.trim().to_string() });
                }
                while let Some(&(_, c)) = self.chars.peek() {
                    if c == '\n' {
                        break;
                    }
                    self.bump();
                }
            } else {
                break;
            }
        }
    }

    fn symbol(&mut self) -> String {
        let mut s = String::new();
        while let Some(&(_, c)) = self.chars.peek() {
            // A `?` starts a variable even without a space before it (`(aircraft?a)` in
            // IPC 2002's Zenotravel), as Fast Downward's tokenizer reads it.
            if c.is_whitespace() || c == '(' || c == ')' || c == ';' || c.is_control() || (c == '?' && !s.is_empty()) {
                break;
            }
            s.push(c);
            self.bump();
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_nested_lists_with_positions() {
        let (top, _) = parse_all("(define (Domain X)\n  ; c\n  (:types a))", "t").unwrap();
        assert_eq!(top.len(), 1);
        let items = top[0].as_list().unwrap();
        assert_eq!(items[1].head(), Some("domain"));
        assert_eq!(items[1].as_list().unwrap()[1].as_atom(), Some("x"));
        assert_eq!(items[1].as_list().unwrap()[1].name(), Some("X"));
        assert_eq!(items[2].span(), Span { line: 3, col: 3 });
    }

    #[test]
    fn a_question_mark_starts_a_new_symbol() {
        let (top, _) = parse_all("(aircraft?a ??b)", "t").unwrap();
        let names: Vec<&str> = top[0].as_list().unwrap().iter().filter_map(|e| e.as_atom()).collect();
        assert_eq!(names, ["aircraft", "?a", "?", "?b"]);
    }

    #[test]
    fn reports_unbalanced_parentheses() {
        let e = parse_all("(a (b)", "f.pddl").unwrap_err();
        assert_eq!(e.span, Span { line: 1, col: 1 });
        let e = parse_all("(a))", "f.pddl").unwrap_err();
        assert_eq!(e.span, Span { line: 1, col: 4 });
        assert!(e.to_string().starts_with("f.pddl:1:4:"));
    }

    #[test]
    fn caps_nesting_depth() {
        let deep = "(".repeat(100_000);
        assert!(parse_all(&deep, "x").unwrap_err().message.contains("nested deeper"));
    }

    #[test]
    fn collects_pragmas() {
        let (_, p) = parse_all(";; vispred: skill Pick ?r ?b\n(a)", "x").unwrap();
        assert_eq!(p[0].text, "skill Pick ?r ?b");
    }
}
