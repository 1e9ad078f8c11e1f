//! Errors of the core model and the derived-predicate language.

use std::fmt;

/// A 1-based line and column in a source text.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, PartialOrd, Ord, Hash)]
pub struct Span {
    pub line: u32,
    pub col: u32,
}

impl fmt::Display for Span {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.line, self.col)
    }
}

/// A problem found at a position of a named source (a file path, or `<input>`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SyntaxError {
    pub source_name: String,
    pub span: Span,
    pub message: String,
}

impl fmt::Display for SyntaxError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}: {}", self.source_name, self.span, self.message)
    }
}

impl std::error::Error for SyntaxError {}

#[derive(Debug, thiserror::Error, Clone, PartialEq, Eq)]
pub enum CoreError {
    #[error("{0}")]
    Syntax(#[from] SyntaxError),
    #[error("duplicate {what} `{name}`")]
    Duplicate { what: &'static str, name: String },
    #[error(
        "derived predicates are not stratifiable: {cycle} (negation, `forall`, `imply` and `count` must only look at lower strata)"
    )]
    NotStratifiable { cycle: String },
    #[error("`{pred}` has a :derived rule but is not declared as a derived predicate")]
    NotDerived { pred: String },
    #[error("type {name}: parent type index {parent} does not exist")]
    NoSuchParent { name: String, parent: u32 },
    #[error("the root type `object` cannot have a parent")]
    RootParent,
    #[error("type hierarchy cycle: {ty} would become its own ancestor")]
    TypeCycle { ty: String },
    #[error("predicate {pred} has {arity} parameters; at most {max} are supported", max = crate::atom::MAX_ARITY)]
    TooManyParams { pred: String, arity: usize },
}

/// An error and its sources on one line, `error: cause: root cause`, for where an error is
/// kept or sent as text (a fault's detail that crosses a process boundary, a record in a
/// file). The message of an error with a `#[source]` names its own context only; this puts the
/// causes back.
pub fn chain(error: &dyn std::error::Error) -> String {
    chain_with(error, ": ")
}

/// [`chain`] with `separator` between an error and each cause. A cause whose text the line
/// already holds (an error that prints its cause itself, `#[error("...: {0}")]`) adds
/// nothing, so no cause appears twice.
pub fn chain_with(error: &dyn std::error::Error, separator: &str) -> String {
    let mut text = error.to_string();
    let mut source = error.source();
    while let Some(cause) = source {
        let more = cause.to_string();
        if !more.is_empty() && !text.contains(&more) {
            text.push_str(separator);
            text.push_str(&more);
        }
        source = cause.source();
    }
    text
}

/// The lookup key of a PDDL name: names are case-insensitive. Borrows when already lower case.
pub fn name_key(name: &str) -> std::borrow::Cow<'_, str> {
    if name.bytes().any(|b| b.is_ascii_uppercase()) || !name.is_ascii() {
        std::borrow::Cow::Owned(name.to_lowercase())
    } else {
        std::borrow::Cow::Borrowed(name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, thiserror::Error)]
    #[error("cannot load the model")]
    struct Outer(#[source] std::io::Error);

    #[test]
    fn a_chain_lists_every_cause_in_order() {
        let e = Outer(std::io::Error::other("disk on fire"));
        assert_eq!(chain(&e), "cannot load the model: disk on fire");
        assert_eq!(chain(&std::io::Error::other("alone")), "alone");
    }

    /// Prints its cause itself, as `#[error("...: {0}")]` does.
    #[derive(Debug, thiserror::Error)]
    #[error("cannot read x: {0}")]
    struct Inline(#[source] std::io::Error);

    #[test]
    fn a_cause_the_message_already_prints_is_not_repeated() {
        let e = Inline(std::io::Error::other("no such file"));
        assert_eq!(chain(&e), "cannot read x: no such file");
        assert_eq!(chain_with(&Outer(std::io::Error::other("gone")), " | "), "cannot load the model | gone");
    }

    #[test]
    fn a_name_key_is_lower_case() {
        assert_eq!(name_key("on-table"), "on-table");
        assert!(matches!(name_key("on-table"), std::borrow::Cow::Borrowed(_)));
        assert_eq!(name_key("On-Table"), "on-table");
    }
}
