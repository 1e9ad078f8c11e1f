//! [`ProtoError`]: what went wrong talking to an environment, in one line that names the
//! command, the method, the field and the child's last stderr line.

use std::fmt;

use crate::child::Fault;
use crate::wire::code;

#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub struct ProtoError {
    /// The environment's command, as given.
    pub command: String,
    pub method: String,
    /// The offending field (`tasks[2].state.features.block0.x`), when one is to blame.
    pub field: Option<String>,
    pub what: String,
    /// The child's last stderr line (empty if it wrote none).
    pub stderr: String,
}

impl fmt::Display for ProtoError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // What the child sent is escaped here, so a newline in it never starts a second line.
        let clean = |t: &str| vispred_core::text::for_message(t, 500);
        write!(f, "environment `{}`: {}: ", clean(&self.command), self.method)?;
        if let Some(field) = &self.field {
            write!(f, "{}: ", clean(field))?;
        }
        f.write_str(&clean(&self.what))?;
        if !self.stderr.is_empty() {
            write!(f, " (its last stderr line: {})", self.stderr)?;
        }
        Ok(())
    }
}

/// A fault of one call in words.
pub(crate) fn describe_fault(fault: &Fault) -> (Option<String>, String) {
    match fault {
        Fault::Spawn(why) => (None, why.clone()),
        Fault::Exited(why) => (None, format!("the environment process stopped: {why}")),
        Fault::Timeout(t) => {
            (None, format!("no answer within {:.1} s (env.timeout_s), so the process was stopped", t.as_secs_f64()))
        }
        Fault::Garbled(why) => (None, why.clone()),
        Fault::WrongId { want, got } => (Some("id".into()), format!("the response is to request {got}, not {want}")),
        Fault::Rpc { code: c, message, field } => {
            let kind = match *c {
                code::PARSE => "it could not parse the request",
                code::INVALID_REQUEST => "it took the request for an invalid one",
                code::NO_METHOD => "it does not offer this method",
                code::INVALID_PARAMS => "it refused the parameters",
                code::BAD_STATE => "it cannot restore the state handle",
                code::VERSION => "it does not speak protocol version 1",
                _ => "it failed",
            };
            (field.clone(), format!("{kind} (error {c}: {message})"))
        }
    }
}
