//! The source normaliser: rewrites the Python that VLM-written predicates commonly use and
//! Starlark lacks (`is None`, `is not`, `**`, chained comparisons, generator arguments,
//! `x, = objects`, `assert`, `Optional[T]`, `typing.X`, `from typing import ...` and `import math` lines), and
//! reports everything else it finds that Starlark cannot run as a precise [`SourceProblem`].
//!
//! Rewrites never add or remove lines, so line numbers in later errors refer to the original
//! text; [`Normalised::rewritten_lines`] says which lines changed.

mod imports;
pub(crate) mod lexer;
mod nav;
mod rewrite;
mod unsupported;

use crate::error::SourceProblem;

/// The normalised source.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Normalised {
    pub text: String,
    /// 1-based numbers of lines whose text was changed.
    pub rewritten_lines: Vec<u32>,
}

/// Rewrites `source` into Starlark, or reports every construct that cannot be rewritten.
pub fn normalise(source: &str) -> Result<Normalised, Vec<SourceProblem>> {
    let expanded = expand_leading_tabs(source);
    let toks = lexer::lex(&expanded).map_err(|p| vec![p])?;
    let (toks, mut problems) = imports::rewrite_imports(toks);
    problems.extend(unsupported::find_unsupported(&toks));
    if !problems.is_empty() {
        problems.sort_by_key(|p| (p.line, p.col));
        return Err(problems);
    }
    let toks = imports::rewrite_typing_names(toks);
    let toks = unsupported::rewrite_assert(toks);
    let toks = rewrite::rewrite_trailing_comma_targets(toks);
    let toks = rewrite::rewrite_is(toks);
    let toks = rewrite::rewrite_generators(toks);
    let toks = rewrite::rewrite_pow(toks).map_err(|p| vec![p])?;
    let toks = rewrite::rewrite_chains(toks).map_err(|p| vec![p])?;
    let text = lexer::render(&toks);
    let rewritten_lines = changed_lines(source, &text);
    Ok(Normalised { text, rewritten_lines })
}

/// Each tab in a line's indentation as four spaces: Starlark refuses tabs, and models indent
/// with them now and then (sometimes mixed with spaces, which Python reads the same way when
/// a tab stands for one level).
fn expand_leading_tabs(source: &str) -> std::borrow::Cow<'_, str> {
    if !source.contains('\t') {
        return source.into();
    }
    let lines: Vec<String> = source
        .split('\n')
        .map(|line| {
            let indent = line.len() - line.trim_start_matches([' ', '\t']).len();
            let (lead, rest) = line.split_at(indent);
            format!("{}{rest}", lead.replace('\t', "    "))
        })
        .collect();
    lines.join("\n").into()
}

fn changed_lines(before: &str, after: &str) -> Vec<u32> {
    let a: Vec<&str> = before.split('\n').collect();
    let b: Vec<&str> = after.split('\n').collect();
    (0..a.len().max(b.len())).filter(|&i| a.get(i) != b.get(i)).map(|i| i as u32 + 1).collect()
}

#[cfg(test)]
mod tests;
