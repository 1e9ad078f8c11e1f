//! [`Exit`]: the error every command returns, which decides the process's exit code and the
//! one `error:` line it prints. A leaf module: every other module may use it, it uses none.

use std::error::Error;

/// An error that decides the process's exit code.
#[derive(Debug)]
pub struct Exit {
    pub code: u8,
    pub message: String,
}

impl Exit {
    /// Bad usage or bad input: exit code 2.
    pub fn input(message: impl Into<String>) -> Self {
        Exit { code: 2, message: message.into() }
    }

    /// `e` as bad input (exit code 2), with its chain of sources.
    pub fn error(e: impl Error) -> Self {
        Exit::input(chain(&e))
    }

    /// `e` with its chain of sources after `what` (`task 3: ...`).
    pub fn context(what: impl std::fmt::Display, e: impl Error) -> Self {
        Exit::input(format!("{what}: {}", chain(&e)))
    }
}

/// `e`'s message followed by each of its sources' (`top: caused by: source: caused by: ...`),
/// each cause once (see [`vispred_core::error::chain_with`]).
pub fn chain(e: &dyn Error) -> String {
    vispred_core::error::chain_with(e, ": caused by: ")
}

/// `From` for each error type that commands pass on with `?`: all bad input (exit code 2),
/// printed with their chains of sources.
macro_rules! from_errors {
    ($($ty:ty),+ $(,)?) => {
        $(impl From<$ty> for Exit {
            fn from(e: $ty) -> Self {
                Exit::error(e)
            }
        })+
    };
}

from_errors!(
    vispred_core::input::InputError,
    vispred_core::SyntaxError,
    vispred_learn::LearnError,
    vispred_plan::PlanError,
);

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, thiserror::Error)]
    #[error("cannot read the model")]
    struct Top(#[source] Middle);

    #[derive(Debug, thiserror::Error)]
    #[error("model.json: bad field")]
    struct Middle(#[source] std::io::Error);

    /// Prints its source itself, as `#[error("...: {0}")]` does.
    #[derive(Debug, thiserror::Error)]
    #[error("cannot open x: {0}")]
    struct Inline(#[source] std::io::Error);

    #[test]
    fn the_chain_names_every_source_once() {
        let e = Top(Middle(std::io::Error::other("permission denied")));
        assert_eq!(chain(&e), "cannot read the model: caused by: model.json: bad field: caused by: permission denied");
        let e = Inline(std::io::Error::other("no such file"));
        assert_eq!(chain(&e), "cannot open x: no such file");
        assert_eq!(Exit::error(e).code, 2);
    }
}
