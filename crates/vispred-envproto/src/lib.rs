//! The environment protocol (docs/env-protocol.md): a world in another process — any
//! language, any simulator, a robot — behind vispred's [`Environment`] trait, and any
//! `Environment` served over it.
//!
//! - `wire`: the messages as JSON; `convert`: between their names and vispred's tables, each
//!   check naming the field it refuses.
//! - `child`: the process (working directory, no secrets, stderr log, per-call time limit).
//! - `client`: [`RemoteEnv`], the `Environment` of a process, and [`RemoteJudge`], simulated
//!   perception's judge through `perceive`.
//! - `server`: [`serve`], the other side, which `vispred envs serve` runs for built-in worlds.
//!
//! [`Environment`]: vispred_core::Environment

pub mod child;
pub mod client;
mod convert;
mod error;
pub mod server;
pub mod wire;

pub use child::ChildSpec;
pub use client::{RemoteEnv, RemoteJudge, RemoteState};
pub use error::ProtoError;
pub use server::{Maker, Refusal, Served, serve};
