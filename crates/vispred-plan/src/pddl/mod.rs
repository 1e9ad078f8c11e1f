//! PDDL in and out: [`parse_domain`], [`parse_problem`], [`write_domain`], [`write_problem`].

mod read;
mod write;

pub use read::{parse_domain, parse_problem};
pub use write::{needed_requirements, write_domain, write_problem};

#[cfg(test)]
mod tests;
