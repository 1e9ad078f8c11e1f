//! The simulated perception backend: a stand-in for a VLM that sees only what it is shown.
//! Assertions are parsed into the generic visual vocabulary and decided by the environment's
//! [`Judge`] from the true state — but only about objects the assertion's crop shows (enough
//! of their mask inside the crop, not mostly hidden by other objects); about anything else it
//! answers as a cautious VLM does ("no", or a "cannot see" error). A [`PerceptionProfile`]
//! sets how often each kind of question is misjudged and how that grows for small or occluded
//! objects. Whether a question is misjudged is decided by hashing the seed, the state and the
//! *parsed* question (without its negation), so paraphrases and negations of one question are
//! misjudged together and the order of asking does not matter.

mod parse;
mod patterns;
mod profile;
mod sight;

use std::sync::Arc;

pub use parse::{AssertionParser, ParseError};
pub use profile::{Difficulty, PRESETS, PerceptionProfile, ProfileError, Sight, Unseen};
pub use sight::{Appearance, appearance};
use vispred_core::{BBox, Judge, State, VisualQuery};
use vispred_nsp::Answer;

use crate::error::PerceptionError;
use crate::request::{AssertionRequest, Backend, BackendError};

#[derive(Clone, Debug, PartialEq)]
pub struct SimConfig {
    pub seed: u64,
    pub profile: PerceptionProfile,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig { seed: 0, profile: PerceptionProfile::perfect() }
    }
}

impl SimConfig {
    /// The seed with a uniform error rate (`--error-rate`).
    pub fn uniform(seed: u64, error_rate: f64) -> Self {
        SimConfig { seed, profile: PerceptionProfile::uniform(error_rate) }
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
        let p = &config.profile;
        let rates = std::iter::once(p.default_rate).chain(p.rates.values().copied());
        if let Some(bad) = rates.into_iter().find(|r| !(0.0..=1.0).contains(r)) {
            return Err(PerceptionError::Config(format!("error rates must be in [0, 1], got {bad}")));
        }
        Ok(SimBackend { environment: environment.to_string(), judge, config, parser: AssertionParser::new() })
    }

    pub fn profile(&self) -> &PerceptionProfile {
        &self.config.profile
    }

    /// The answer to one assertion about `state` (`fingerprint` is its fingerprint), asked
    /// about the image `crop`.
    pub fn answer_text(&self, state: &State, fingerprint: &[u8; 32], crop: BBox, text: &str) -> Answer {
        let query = self.parser.parse(text, state).map_err(|e| e.to_string())?;
        self.answer_query(state, fingerprint, crop, &query)
    }

    /// The answer to a parsed question about `crop` of `state`'s image.
    pub fn answer_query(&self, state: &State, fingerprint: &[u8; 32], crop: BBox, query: &VisualQuery) -> Answer {
        let Some(obs) = state.observation.as_deref() else {
            return Err("the state has no image: simulated perception sees only rendered states".into());
        };
        let profile = &self.config.profile;
        let (mut fill, mut visible) = (1.0f64, 1.0f64);
        for o in query.objects() {
            let a = appearance(obs, crop, o);
            if a.in_crop < profile.sight.min_in_crop || a.visible < profile.sight.min_visible {
                let name = state.objects.object(o).name.clone();
                return match profile.sight.unseen {
                    Unseen::No => Ok(false),
                    Unseen::Error => Err(format!(
                        "cannot see {name} in the image crop ({:.0}% of it inside the crop, {:.0}% not hidden)",
                        100.0 * a.in_crop,
                        100.0 * a.visible
                    )),
                };
            }
            fill = fill.min(a.fill);
            visible = visible.min(a.visible);
        }
        let name = |o| state.objects.object(o).name.clone();
        let truth = self.judge.judge(state, query).map_err(|e| {
            let what = match *query {
                VisualQuery::Relation { rel, a, b, .. } => format!("{}({}, {})", rel.key(), name(a), name(b)),
                VisualQuery::Property { prop, a, .. } => format!("{}({})", prop.key(), name(a)),
            };
            format!("the environment cannot judge {what}: {e}")
        })?;
        let rate = profile.rate(query, fill, visible);
        let wrong = misjudged(self.config.seed, fingerprint, state, query, rate);
        Ok((truth != query.negated()) != wrong)
    }

    pub fn parse(&self, text: &str, state: &State) -> Result<VisualQuery, ParseError> {
        self.parser.parse(text, state)
    }
}

/// Whether the question behind `query` (its negation removed) is misjudged in the state with
/// `fingerprint`, at `rate`.
fn misjudged(seed: u64, fingerprint: &[u8; 32], state: &State, query: &VisualQuery, rate: f64) -> bool {
    if rate <= 0.0 {
        return false;
    }
    let mut h = blake3::Hasher::new();
    h.update(b"vispred-sim-question\0");
    h.update(&seed.to_le_bytes());
    h.update(fingerprint);
    h.update(query.key().as_bytes());
    if let VisualQuery::Property { prop: vispred_core::Property::Colour(c), .. } = query {
        h.update(c.name().as_bytes());
    }
    for o in query.question().objects() {
        h.update(&[0]);
        h.update(state.objects.object(o).name.as_bytes());
    }
    let bytes: [u8; 8] = h.finalize().as_bytes()[..8].try_into().expect("8 bytes");
    // The top 53 bits as a uniform number in [0, 1).
    let u = (u64::from_le_bytes(bytes) >> 11) as f64 / (1u64 << 53) as f64;
    u < rate
}

impl Backend for SimBackend {
    fn namespace(&self) -> String {
        // `sim2`: answers depend on what the crop shows, unlike the first simulated backend's.
        let p = &self.config.profile;
        format!("sim2:{}:seed={}:profile={}#{}", self.environment, self.config.seed, p.name, p.hash)
    }

    fn describe(&self) -> String {
        format!("simulated perception ({} judge, profile {})", self.environment, self.config.profile.name)
    }

    fn wants_context(&self) -> bool {
        false
    }

    fn answer(&self, request: &AssertionRequest<'_>) -> Result<Vec<Answer>, BackendError> {
        let fingerprint = request.state.fingerprint();
        Ok(request.assertions.iter().map(|a| self.answer_text(request.state, &fingerprint, a.crop, &a.text)).collect())
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::misjudged;
    use vispred_core::{Colour, ObjectId, Objects, Property, State, TypeTable, VisualQuery};

    #[test]
    fn misjudgement_rate_is_roughly_the_configured_rate_and_deterministic() {
        let mut types = TypeTable::new();
        let t = types.add_with_features("block", None, vec![]).unwrap();
        let mut objects = Objects::new();
        for i in 0..100 {
            objects.add(&format!("b{i}"), t, i).unwrap();
        }
        let s = State::zeros(Arc::new(types), Arc::new(objects));
        let q = |i: u32, c| VisualQuery::Property { prop: Property::Colour(c), a: ObjectId(i), negated: false };
        let mut n = 0;
        for fp in 0..10u8 {
            for i in 0..100 {
                for c in Colour::ALL {
                    n += misjudged(3, &[fp; 32], &s, &q(i, c), 0.2) as usize;
                }
            }
        }
        assert!((1620..1980).contains(&n), "{n} of 9000");
        assert_eq!(
            misjudged(3, &[1; 32], &s, &q(1, Colour::Red), 0.5),
            misjudged(3, &[1; 32], &s, &q(1, Colour::Red), 0.5)
        );
        assert!(
            !misjudged(3, &[1; 32], &s, &q(1, Colour::Red), 0.0) && misjudged(3, &[1; 32], &s, &q(1, Colour::Red), 1.0)
        );
    }
}
