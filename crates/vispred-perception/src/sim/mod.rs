//! The simulated perception backend: a stand-in for a VLM that sees only what it is shown.
//! Assertions are parsed into the generic visual vocabulary and decided by the environment's
//! [`Judge`] from the true state — but only about objects the assertion's crop shows (enough
//! of their mask inside the crop, not mostly hidden by other objects); about anything else it
//! answers as a cautious VLM does ("no", or a "cannot see" error). A [`PerceptionProfile`]
//! sets how often each kind of question is misjudged and how that grows for small or occluded
//! objects. Whether a question is misjudged is decided by hashing the seed, the state and the
//! *parsed* question (without its negation), so paraphrases and negations of one question are
//! misjudged together and the order of asking does not matter.
//!
//! # The model of errors and confidences
//!
//! Each question has a misjudgement rate r (the profile's rate for its relation or property,
//! grown for small or occluded objects).
//!
//! * **Views.** A re-ask from view k > 0 (a widened crop) hashes k in as well, so it is a new
//!   draw; view 0 hashes exactly as before views existed, so runs keep their answers.
//! * **Persistence.** A profile's `persistence` p (default 0) is the share of misjudgements
//!   that persist: with probability p·r the question is misjudged by a draw hashed from the
//!   seed, the question and the appearance of its objects alone (their features to a
//!   thousandth, the share of each not hidden to a twentieth) — not the rest of the state,
//!   not the view — so it stays wrong across states in which those objects look the same, and
//!   no re-ask undoes it. Otherwise it is misjudged with probability r(1 − p)/(1 − p·r), drawn
//!   per state and view, which makes the total rate r (and is r, bit for bit, when p = 0).
//! * **Confidence**, in [0.5, 1] as a VLM's probability of the answer it gave is, and
//!   calibrated (among answers reported at c, a share c is right): a base distribution of
//!   doubt y = 1 − c = w^k / 2 (w uniform, k = 1/(2r) − 1, so its mean is r), in which an
//!   answer of doubt y is wrong with probability y. Whether an answer is wrong is drawn as
//!   above; its doubt is then drawn from the base distribution weighted by y (wrong) or 1 − y
//!   (right), so wrong answers are less sure on average. c = 1 when r = 0 (the `perfect`
//!   profile's answers stay certain); at r ≥ 1/2 every answer is a coin (c = 0.5, not
//!   calibrated). An answer about an object the crop does not show ("no") has
//!   confidence 0.5 under every profile, `perfect` included: it is a guess, and a robot that
//!   looks again from elsewhere, or keeps what it predicted, does better than one that
//!   believes it. Errors are certain.

mod draw;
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
use crate::request::{AssertionRequest, Backend, BackendError, Judged};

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
        if let Some(bad) = rates.chain([p.persistence]).find(|r| !(0.0..=1.0).contains(r)) {
            return Err(PerceptionError::Config(format!("error rates and persistence must be in [0, 1], got {bad}")));
        }
        Ok(SimBackend { environment: environment.to_string(), judge, config, parser: AssertionParser::new() })
    }

    pub fn profile(&self) -> &PerceptionProfile {
        &self.config.profile
    }

    /// The answer to one assertion about `state` (`fingerprint` is its fingerprint), asked
    /// about the image `crop` from view 0.
    pub fn answer_text(&self, state: &State, fingerprint: &[u8; 32], crop: BBox, text: &str) -> Answer {
        self.judge_text(state, fingerprint, crop, text, 0).answer
    }

    /// The answer and its confidence, asked from `view` (0: the program's own crop).
    pub fn judge_text(&self, state: &State, fingerprint: &[u8; 32], crop: BBox, text: &str, view: u32) -> Judged {
        match self.parser.parse(text, state) {
            Ok(query) => self.judge_query(state, fingerprint, crop, &query, view),
            Err(e) => Judged::certain(Err(e.to_string())),
        }
    }

    /// The answer to a parsed question about `crop` of `state`'s image, from view 0.
    pub fn answer_query(&self, state: &State, fingerprint: &[u8; 32], crop: BBox, query: &VisualQuery) -> Answer {
        self.judge_query(state, fingerprint, crop, query, 0).answer
    }

    /// The answer to a parsed question and its confidence, asked from `view`.
    pub fn judge_query(
        &self,
        state: &State,
        fingerprint: &[u8; 32],
        crop: BBox,
        query: &VisualQuery,
        view: u32,
    ) -> Judged {
        match self.sight(state, crop, query) {
            Err(seen) => seen,
            Ok(sight) => self.conclude(state, fingerprint, query, view, sight, self.judge.judge(state, query)),
        }
    }

    /// How well `crop` shows the objects of `query` (fill, visible fraction), or the answer
    /// when it does not show them: a guess or an error, by the profile.
    fn sight(&self, state: &State, crop: BBox, query: &VisualQuery) -> Result<(f64, f64), Judged> {
        let Some(obs) = state.observation.as_deref() else {
            return Err(Judged::certain(Err(
                "the state has no image: simulated perception sees only rendered states".into()
            )));
        };
        let profile = &self.config.profile;
        let (mut fill, mut visible) = (1.0f64, 1.0f64);
        for o in query.objects() {
            let a = appearance(obs, crop, o);
            if a.in_crop < profile.sight.min_in_crop || a.visible < profile.sight.min_visible {
                let name = state.objects.object(o).name.clone();
                return Err(match profile.sight.unseen {
                    // A guess: the backend says no, and is as unsure as it can be.
                    Unseen::No => Judged { answer: Ok(false), confidence: UNSEEN_CONFIDENCE },
                    Unseen::Error => Judged::certain(Err(format!(
                        "cannot see {name} in the image crop ({:.0}% of it inside the crop, {:.0}% not hidden)",
                        100.0 * a.in_crop,
                        100.0 * a.visible
                    ))),
                });
            }
            fill = fill.min(a.fill);
            visible = visible.min(a.visible);
        }
        Ok((fill, visible))
    }

    /// The answer from the judge's `truth`, misjudged as the profile draws it.
    fn conclude(
        &self,
        state: &State,
        fingerprint: &[u8; 32],
        query: &VisualQuery,
        view: u32,
        (fill, visible): (f64, f64),
        truth: Result<bool, vispred_core::JudgeError>,
    ) -> Judged {
        let name = |o| state.objects.object(o).name.clone();
        let truth = match truth {
            Ok(t) => t,
            Err(e) => {
                let what = match *query {
                    VisualQuery::Relation { rel, a, b, .. } => format!("{}({}, {})", rel.key(), name(a), name(b)),
                    VisualQuery::Property { prop, a, .. } => format!("{}({})", prop.key(), name(a)),
                };
                return Judged::certain(Err(format!("the environment cannot judge {what}: {e}")));
            }
        };
        let profile = &self.config.profile;
        let rate = profile.rate(query, fill, visible);
        let d = draw::draw(self.config.seed, fingerprint, state, query, rate, profile.persistence, view);
        Judged { answer: Ok((truth != query.negated()) != d.wrong), confidence: d.confidence }
    }

    pub fn parse(&self, text: &str, state: &State) -> Result<VisualQuery, ParseError> {
        self.parser.parse(text, state)
    }
}

/// The confidence of an answer about an object the crop does not show.
pub const UNSEEN_CONFIDENCE: f64 = 0.5;

impl Backend for SimBackend {
    fn namespace(&self) -> String {
        // `sim2`: answers depend on what the crop shows, unlike the first simulated backend's.
        // `sim4`: answers carry confidences in [0.5, 1] (below 1 for guesses about unseen
        // objects under every profile), so rows stored before (certain, or by the first
        // confidence model) are not taken for them.
        let p = &self.config.profile;
        format!("sim4:{}:seed={}:profile={}#{}", self.environment, self.config.seed, p.name, p.hash)
    }

    fn describe(&self) -> String {
        format!("simulated perception ({} judge, profile {})", self.environment, self.config.profile.name)
    }

    fn wants_context(&self) -> bool {
        false
    }

    fn answer(&self, request: &AssertionRequest<'_>) -> Result<Vec<Answer>, BackendError> {
        Ok(self.answer_judged(request)?.into_iter().map(|j| j.answer).collect())
    }

    /// The judge is asked once for the whole batch (one `perceive` call for an external
    /// world), then each answer is drawn as [`SimBackend::judge_query`] draws it.
    fn answer_judged(&self, request: &AssertionRequest<'_>) -> Result<Vec<Judged>, BackendError> {
        let (state, fingerprint) = (request.state, request.state.fingerprint());
        let mut out: Vec<Option<Judged>> = vec![None; request.assertions.len()];
        let mut pending = Vec::new();
        for (i, a) in request.assertions.iter().enumerate() {
            let query = match self.parser.parse(&a.text, state) {
                Ok(q) => q,
                Err(e) => {
                    out[i] = Some(Judged::certain(Err(e.to_string())));
                    continue;
                }
            };
            match self.sight(state, a.crop, &query) {
                Err(seen) => out[i] = Some(seen),
                Ok(sight) => pending.push((i, query, sight)),
            }
        }
        let queries: Vec<VisualQuery> = pending.iter().map(|(_, q, _)| *q).collect();
        let truths = self.judge.judge_all(state, &queries);
        for ((i, query, sight), truth) in pending.into_iter().zip(truths) {
            out[i] = Some(self.conclude(state, &fingerprint, &query, request.assertions[i].view, sight, truth));
        }
        // Every slot is filled above: by a parse error, by sight, or by the judge.
        Ok(out.into_iter().map(|j| j.unwrap_or_else(|| Judged::certain(Err("not judged".into())))).collect())
    }
}
