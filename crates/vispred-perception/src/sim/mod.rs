//! The simulated perception backend: assertions are parsed into the generic visual vocabulary
//! and decided by the environment's [`Judge`] from the true state, with answers flipped at a
//! configurable rate to model an unreliable perceiver. Flips are decided by hashing the seed,
//! the state and the text, so they do not depend on the order questions are asked in.

mod parse;
mod patterns;

use std::sync::Arc;

pub use parse::{AssertionParser, ParseError};
use vispred_core::{Judge, State, VisualQuery};
use vispred_nsp::Answer;

use crate::error::PerceptionError;
use crate::request::{AssertionRequest, Backend, BackendError};

#[derive(Clone, Debug, PartialEq)]
pub struct SimConfig {
    pub seed: u64,
    /// The probability of each answer being flipped, in [0, 1].
    pub error_rate: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig { seed: 0, error_rate: 0.0 }
    }
}

pub struct SimBackend {
    environment: String,
    judge: Arc<dyn Judge>,
    config: SimConfig,
    parser: AssertionParser,
}

impl SimBackend {
    /// A backend answering with `judge`, which decides queries about states of `environment`.
    pub fn new(environment: &str, judge: Arc<dyn Judge>, config: SimConfig) -> Result<Self, PerceptionError> {
        if !(0.0..=1.0).contains(&config.error_rate) {
            return Err(PerceptionError::Config(format!("error_rate must be in [0, 1], got {}", config.error_rate)));
        }
        Ok(SimBackend { environment: environment.to_string(), judge, config, parser: AssertionParser::new() })
    }

    /// The answer to one assertion about `state` (`fingerprint` is its fingerprint).
    pub fn answer_text(&self, state: &State, fingerprint: &[u8; 32], text: &str) -> Answer {
        let query = self.parser.parse(text, state).map_err(|e| e.to_string())?;
        let truth =
            self.judge.judge(state, &query).map_err(|e| format!("the environment cannot judge `{text}`: {e}"))?;
        let truth = truth != query.negated();
        Ok(truth != flipped(self.config.seed, fingerprint, text, self.config.error_rate))
    }

    pub fn parse(&self, text: &str, state: &State) -> Result<VisualQuery, ParseError> {
        self.parser.parse(text, state)
    }
}

/// Whether the answer to `text` in the state with `fingerprint` is flipped.
fn flipped(seed: u64, fingerprint: &[u8; 32], text: &str, rate: f64) -> bool {
    if rate <= 0.0 {
        return false;
    }
    let mut h = blake3::Hasher::new();
    h.update(b"vispred-sim-flip\0");
    h.update(&seed.to_le_bytes());
    h.update(fingerprint);
    h.update(text.as_bytes());
    let bytes: [u8; 8] = h.finalize().as_bytes()[..8].try_into().expect("8 bytes");
    // The top 53 bits as a uniform number in [0, 1).
    let u = (u64::from_le_bytes(bytes) >> 11) as f64 / (1u64 << 53) as f64;
    u < rate
}

impl Backend for SimBackend {
    fn namespace(&self) -> String {
        format!("sim:{}:seed={}:error_rate={}", self.environment, self.config.seed, self.config.error_rate)
    }

    fn describe(&self) -> String {
        format!("simulated perception ({} judge, error rate {})", self.environment, self.config.error_rate)
    }

    fn wants_context(&self) -> bool {
        false
    }

    fn answer(&self, request: &AssertionRequest<'_>) -> Result<Vec<Answer>, BackendError> {
        let fingerprint = request.state.fingerprint();
        Ok(request.assertions.iter().map(|a| self.answer_text(request.state, &fingerprint, &a.text)).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::flipped;

    #[test]
    fn flip_rate_is_roughly_the_configured_rate_and_deterministic() {
        let fp = [7u8; 32];
        let n = (0..10_000).filter(|i| flipped(3, &fp, &format!("block{i} is red"), 0.2)).count();
        assert!((1800..2200).contains(&n), "{n}");
        assert_eq!(flipped(3, &fp, "x", 0.5), flipped(3, &fp, "x", 0.5));
        assert!(!flipped(3, &fp, "x", 0.0) && flipped(3, &fp, "x", 1.0));
    }
}
