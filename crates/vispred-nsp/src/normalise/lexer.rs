//! A lossless tokenizer for Python-like source: every character belongs to exactly one token,
//! so concatenating the token texts gives the source back and rewrites keep the layout (and
//! therefore line numbers) intact.

use crate::error::SourceProblem;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Kind {
    Name,
    Number,
    Str,
    /// An f-string (any prefix containing `f`).
    FStr,
    Op,
    Open,
    Close,
    Newline,
    Space,
    Comment,
    /// A backslash line continuation (the backslash and its newline).
    Continuation,
    Other,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct Tok {
    pub kind: Kind,
    pub text: String,
    pub line: u32,
    pub col: u32,
}

impl Tok {
    pub fn new(kind: Kind, text: &str, line: u32, col: u32) -> Self {
        Tok { kind, text: text.to_string(), line, col }
    }

    pub fn is(&self, kind: Kind, text: &str) -> bool {
        self.kind == kind && self.text == text
    }

    pub fn is_name(&self, text: &str) -> bool {
        self.is(Kind::Name, text)
    }

    pub fn is_op(&self, text: &str) -> bool {
        self.is(Kind::Op, text)
    }

    /// Layout only: spaces, comments, continuations (newlines are decided by context).
    pub fn is_trivia(&self) -> bool {
        matches!(self.kind, Kind::Space | Kind::Comment | Kind::Continuation)
    }
}

/// Python keywords that can never end an operand.
pub(crate) const KEYWORDS: [&str; 32] = [
    "and", "as", "assert", "async", "await", "break", "class", "continue", "def", "del", "elif", "else", "except",
    "finally", "for", "from", "global", "if", "import", "in", "is", "lambda", "nonlocal", "not", "or", "pass", "raise",
    "return", "try", "while", "with", "yield",
];

pub(crate) fn is_keyword(name: &str) -> bool {
    KEYWORDS.contains(&name)
}

const OPS: [&str; 40] = [
    "**=", "//=", ">>=", "<<=", "...", "**", "//", "==", "!=", "<=", ">=", "->", "+=", "-=", "*=", "/=", "%=", "&=",
    "|=", "^=", "<<", ">>", ":=", "+", "-", "*", "/", "%", "<", ">", "=", ".", ",", ":", ";", "@", "&", "|", "^", "~",
];

struct Lexer<'a> {
    src: &'a str,
    pos: usize,
    line: u32,
    col: u32,
    out: Vec<Tok>,
}

/// Splits `src` into tokens. Fails only on an unterminated string.
pub(crate) fn lex(src: &str) -> Result<Vec<Tok>, SourceProblem> {
    let mut lx = Lexer { src, pos: 0, line: 1, col: 1, out: Vec::new() };
    while lx.pos < src.len() {
        lx.next_token()?;
    }
    Ok(lx.out)
}

impl Lexer<'_> {
    fn rest(&self) -> &str {
        &self.src[self.pos..]
    }

    fn push(&mut self, kind: Kind, len: usize) {
        let text = &self.src[self.pos..self.pos + len];
        self.out.push(Tok::new(kind, text, self.line, self.col));
        for c in text.chars() {
            if c == '\n' {
                self.line += 1;
                self.col = 1;
            } else {
                self.col += 1;
            }
        }
        self.pos += len;
    }

    fn next_token(&mut self) -> Result<(), SourceProblem> {
        let rest = self.rest();
        let c = rest.chars().next().unwrap_or(' ');
        if c == '\n' {
            self.push(Kind::Newline, 1);
        } else if c == ' ' || c == '\t' || c == '\r' || c == '\x0c' {
            let n = rest.find(|c: char| !matches!(c, ' ' | '\t' | '\r' | '\x0c')).unwrap_or(rest.len());
            self.push(Kind::Space, n);
        } else if c == '#' {
            let n = rest.find('\n').unwrap_or(rest.len());
            self.push(Kind::Comment, n);
        } else if rest.starts_with("\\\n") || rest.starts_with("\\\r\n") {
            self.push(Kind::Continuation, if rest.starts_with("\\\n") { 2 } else { 3 });
        } else if let Some((kind, n)) = string_start(rest) {
            let len = self.string_len(n)?;
            self.push(kind, len);
        } else if c.is_ascii_digit() || (c == '.' && rest[1..].starts_with(|d: char| d.is_ascii_digit())) {
            self.push(Kind::Number, number_len(rest));
        } else if c.is_alphabetic() || c == '_' {
            let n = rest.find(|c: char| !(c.is_alphanumeric() || c == '_')).unwrap_or(rest.len());
            self.push(Kind::Name, n);
        } else if "([{".contains(c) {
            self.push(Kind::Open, 1);
        } else if ")]}".contains(c) {
            self.push(Kind::Close, 1);
        } else if let Some(op) = OPS.iter().find(|op| rest.starts_with(**op)) {
            self.push(Kind::Op, op.len());
        } else {
            self.push(Kind::Other, c.len_utf8());
        }
        Ok(())
    }

    /// Length of the string literal starting here whose opening quote(s) end at `open`.
    fn string_len(&self, open: usize) -> Result<usize, SourceProblem> {
        let rest = self.rest();
        let prefix_len = rest.find(['"', '\'']).unwrap_or(0);
        let quote = &rest[prefix_len..open];
        let triple = quote.len() == 3;
        let bytes = rest.as_bytes();
        let mut i = open;
        while i < bytes.len() {
            let b = bytes[i];
            if b == b'\\' {
                i += 2;
                continue;
            }
            if bytes[i..].starts_with(quote.as_bytes()) {
                return Ok(i + quote.len());
            }
            if b == b'\n' && !triple {
                break;
            }
            i += 1;
        }
        Err(SourceProblem {
            line: self.line,
            col: self.col,
            message: "unterminated string literal".into(),
            suggestion: Some("close the string on the same line, or use triple quotes".into()),
        })
    }
}

/// If a string literal (with an optional `r`, `b`, `f`, `u` prefix) starts here: its kind and the
/// length up to the end of its opening quote(s).
fn string_start(rest: &str) -> Option<(Kind, usize)> {
    let prefix_len = rest.find(|c: char| !matches!(c.to_ascii_lowercase(), 'r' | 'b' | 'f' | 'u')).unwrap_or(0);
    if prefix_len > 2 {
        return None;
    }
    let after = &rest[prefix_len..];
    let quote_len = if after.starts_with("\"\"\"") || after.starts_with("'''") {
        3
    } else if after.starts_with(['"', '\'']) {
        1
    } else {
        return None;
    };
    let kind = if rest[..prefix_len].to_ascii_lowercase().contains('f') { Kind::FStr } else { Kind::Str };
    Some((kind, prefix_len + quote_len))
}

fn number_len(rest: &str) -> usize {
    let bytes = rest.as_bytes();
    let hex = rest.starts_with("0x") || rest.starts_with("0X");
    let mut i = 0;
    while i < bytes.len() {
        let b = bytes[i];
        let exponent_sign = !hex && (b == b'+' || b == b'-') && i > 0 && matches!(bytes[i - 1], b'e' | b'E');
        if b.is_ascii_alphanumeric() || b == b'_' || b == b'.' || exponent_sign {
            i += 1;
        } else {
            break;
        }
    }
    i
}

/// Concatenates token texts.
pub(crate) fn render(toks: &[Tok]) -> String {
    toks.iter().map(|t| t.text.as_str()).collect()
}

/// Bracket depth of every token (an opening bracket has the depth outside it, its contents one
/// more). Unbalanced closers clamp at zero; the parser reports them.
pub(crate) fn depths(toks: &[Tok]) -> Vec<usize> {
    let mut d = 0usize;
    toks.iter()
        .map(|t| match t.kind {
            Kind::Open => {
                d += 1;
                d - 1
            }
            Kind::Close => {
                d = d.saturating_sub(1);
                d
            }
            _ => d,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lexing_is_lossless_and_positions_are_one_based() {
        let src = "def f(x):\n    s = f'{x}' + r\"a\\\"b\" # c\n    return x ** 2 != 1e-3\n";
        let toks = lex(src).unwrap();
        assert_eq!(render(&toks), src);
        let pow = toks.iter().find(|t| t.is_op("**")).unwrap();
        assert_eq!((pow.line, pow.col), (3, 14));
        assert!(toks.iter().any(|t| t.kind == Kind::FStr && t.text == "f'{x}'"));
        assert!(toks.iter().any(|t| t.kind == Kind::Number && t.text == "1e-3"));
    }

    #[test]
    fn unterminated_string_is_reported_where_it_starts() {
        let e = lex("x = 1\ny = 'abc\n").unwrap_err();
        assert_eq!((e.line, e.col), (2, 5));
    }

    #[test]
    fn triple_quoted_strings_span_lines() {
        let toks = lex("\"\"\"a\nb\"\"\"\nx").unwrap();
        assert_eq!(toks[0].kind, Kind::Str);
        assert_eq!(toks.last().unwrap().line, 3);
    }
}
