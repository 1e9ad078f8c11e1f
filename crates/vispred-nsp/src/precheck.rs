//! Checks made before a source is parsed: its size, and how deeply it nests. Starlark's parser
//! and compiler recurse on nesting, so a source with 10 000 nested brackets would overflow the
//! native stack instead of failing cleanly.

use crate::error::{LoadError, LoadErrorKind};
use crate::limits::Limits;
use crate::normalise::lexer::{Kind, Tok};

pub(crate) fn check_size(origin: &str, source: &str, limits: &Limits) -> Result<(), LoadError> {
    if source.len() > limits.max_source_bytes {
        return Err(LoadError::new(
            origin,
            LoadErrorKind::TooLarge { bytes: source.len(), limit: limits.max_source_bytes },
        ));
    }
    Ok(())
}

/// Bracket depth and runs of prefix operators (`- - - x`, `not not x`), which nest as deeply.
pub(crate) fn check_nesting(origin: &str, toks: &[Tok], limits: &Limits) -> Result<(), LoadError> {
    let limit = limits.max_nesting;
    let mut depth = 0usize;
    let mut run = 0usize;
    for t in toks {
        match t.kind {
            Kind::Open => depth += 1,
            Kind::Close => depth = depth.saturating_sub(1),
            _ => {}
        }
        let prefix = (t.kind == Kind::Op && matches!(t.text.as_str(), "-" | "+" | "~")) || t.is_name("not");
        if prefix {
            run += 1;
        } else if !t.is_trivia() {
            run = 0;
        }
        let too_deep = |what: &str, depth| {
            Err(LoadError::at(origin, t.line, t.col, LoadErrorKind::TooDeep { what: what.to_string(), depth, limit }))
        };
        if depth > limit {
            return too_deep("brackets", depth);
        }
        if run > limit {
            return too_deep("prefix operators", run);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::normalise::lexer::lex;

    #[test]
    fn deep_brackets_and_prefix_runs_are_refused_at_their_position() {
        let limits = Limits::default();
        let deep = format!("x = {}1{}\n", "(".repeat(10_000), ")".repeat(10_000));
        let e = check_nesting("p.star", &lex(&deep).unwrap(), &limits).unwrap_err();
        assert_eq!((e.line, e.col), (1, 5 + 64));
        assert!(e.to_string().contains("brackets nest 65 deep; the limit is 64"), "{e}");
        let negs = format!("x = {}1\n", "- ".repeat(100));
        assert!(check_nesting("p", &lex(&negs).unwrap(), &limits).is_err());
        let fine = "x = -(a - -b) + [[1], [2]]\n";
        assert!(check_nesting("p", &lex(fine).unwrap(), &limits).is_ok());
        assert!(check_size("p", &"#".repeat(40_000), &limits).is_err());
    }
}
