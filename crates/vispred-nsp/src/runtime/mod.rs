//! Running programs in this process: compiling them and calling `holds` under the limits, one
//! batch of jobs at a time. The engines put this on a thread with a big stack
//! ([`on_big_stack`](crate::base::on_big_stack)) for the parser and deep call stacks.

pub(crate) mod batch;
pub(crate) mod call;
pub(crate) mod compile;
