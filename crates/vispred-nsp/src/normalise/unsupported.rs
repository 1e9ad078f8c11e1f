//! Python that Starlark lacks and that has no faithful rewrite: each use becomes a
//! [`SourceProblem`] with the position and what to write instead. `assert` is the exception: it
//! has a one-line equivalent and is rewritten.

use super::lexer::{Kind, Tok};
use super::nav::{Nav, synth};
use crate::error::SourceProblem;

/// Keywords with no Starlark counterpart, and the advice given for each.
const UNSUPPORTED: [(&str, &str); 12] = [
    ("while", "Starlark has no `while`: loop with `for _ in range(N):` and `break` when done"),
    ("try", "Starlark has no exceptions: test the condition first (e.g. `if key in d:`)"),
    ("except", "Starlark has no exceptions: test the condition first (e.g. `if key in d:`)"),
    ("finally", "Starlark has no exceptions: remove the `try`/`finally`"),
    ("class", "Starlark has no classes: use functions, dicts or `struct(...)`"),
    ("with", "Starlark has no `with`: remove it (there are no files or resources)"),
    ("raise", "write `fail(\"message\")`"),
    ("global", "pass values in as arguments and return results"),
    ("nonlocal", "pass values in as arguments and return results"),
    ("yield", "build a list and return it"),
    ("async", "remove it: there is no concurrency"),
    ("await", "remove it: there is no concurrency"),
];

/// Reports every unsupported construct.
pub(crate) fn find_unsupported(toks: &[Tok]) -> Vec<SourceProblem> {
    let nav = Nav::new(toks);
    let mut problems = Vec::new();
    let mut report = |t: &Tok, message: String, suggestion: &str| {
        problems.push(SourceProblem { line: t.line, col: t.col, message, suggestion: Some(suggestion.to_string()) })
    };
    for (i, t) in toks.iter().enumerate() {
        let after_dot = nav.prev(i).is_some_and(|p| toks[p].is_op("."));
        if t.kind == Kind::Name
            && !after_dot
            && let Some((kw, advice)) = UNSUPPORTED.iter().find(|(kw, _)| t.text == *kw)
        {
            report(t, format!("`{kw}` is not supported in Starlark"), advice);
        }
        if t.is_op(":=") {
            report(t, "assignment expressions (`:=`) are not supported".into(), "assign on a separate line first");
        }
        if t.is_op("**=") {
            report(t, "`**=` is not supported".into(), "write `x = pow(x, y)`");
        }
        if t.is_op("@") && nav.prev(i).is_none_or(|p| toks[p].kind == Kind::Newline) {
            report(t, "decorators are not supported".into(), "call the wrapper function explicitly");
        }
        if t.kind == Kind::FStr
            && let Some(offset) = fstring_format_spec(&t.text)
        {
            let at = Tok::new(t.kind, "", t.line, t.col + offset as u32);
            report(
                &at,
                "format specs in f-strings (`{x:.2f}`) are not supported".into(),
                "use `{round(x, 2)}` or `{x}`",
            );
        }
        if t.kind == Kind::Str && uses_precision_formatting(toks, &nav, i) {
            report(t, "precision in string formatting (`%.2f`, `{:.2f}`) is not supported".into(), "use `round(x, 2)`");
        }
    }
    problems
}

/// The character offset of the first `:` that starts a format spec in an f-string literal.
fn fstring_format_spec(text: &str) -> Option<usize> {
    let chars: Vec<char> = text.chars().collect();
    let mut i = 0;
    while i < chars.len() {
        if chars[i] == '{' {
            if chars.get(i + 1) == Some(&'{') {
                i += 2;
                continue;
            }
            let mut depth = 0usize;
            let mut j = i + 1;
            while j < chars.len() && !(chars[j] == '}' && depth == 0) {
                match chars[j] {
                    '(' | '[' | '{' => depth += 1,
                    ')' | ']' | '}' => depth = depth.saturating_sub(1),
                    ':' if depth == 0 => return Some(j),
                    _ => {}
                }
                j += 1;
            }
            i = j;
        }
        i += 1;
    }
    None
}

/// `"%.2f" % x` or `"{:.2f}".format(x)`: precision, which Starlark's formatting rejects.
fn uses_precision_formatting(toks: &[Tok], nav: &Nav, i: usize) -> bool {
    let text = &toks[i].text;
    let Some(next) = nav.next(i) else { return false };
    if toks[next].is_op("%") {
        return text.as_bytes().windows(3).any(|w| w[0] == b'%' && w[1] == b'.' && w[2].is_ascii_digit());
    }
    let is_format = toks[next].is_op(".") && nav.next(next).is_some_and(|n| toks[n].is_name("format"));
    is_format && text.split('{').skip(1).any(|part| part.split('}').next().is_some_and(|inner| inner.contains(':')))
}

/// `assert cond[, msg]` → `if not (cond): fail(msg)`.
pub(crate) fn rewrite_assert(toks: Vec<Tok>) -> Vec<Tok> {
    let nav = Nav::new(&toks);
    let mut out = Vec::with_capacity(toks.len());
    let mut i = 0;
    while i < toks.len() {
        let t = &toks[i];
        let is_stmt = t.is_name("assert") && nav.prev(i).is_none_or(|p| toks[p].kind == Kind::Newline);
        if !is_stmt {
            out.push(t.clone());
            i += 1;
            continue;
        }
        let depth = nav.depth[i];
        let end = (i..toks.len())
            .find(|&j| nav.depth[j] == depth && (toks[j].kind == Kind::Newline || toks[j].is_op(";")))
            .unwrap_or(toks.len());
        let comma = (i + 1..end).find(|&j| nav.depth[j] == depth && toks[j].is_op(","));
        let cond_end = comma.unwrap_or(end);
        out.push(synth(Kind::Name, "if not (", t));
        out.extend_from_slice(&toks[i + 1..cond_end]);
        out.push(synth(Kind::Op, "): fail(", t));
        match comma {
            Some(c) => out.extend_from_slice(&toks[c + 1..end]),
            None => out.push(synth(Kind::Str, "\"assertion failed\"", t)),
        }
        out.push(synth(Kind::Close, ")", t));
        i = end;
    }
    out
}
