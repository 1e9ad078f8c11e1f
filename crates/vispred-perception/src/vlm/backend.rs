//! The `vlm` perception backend: one batched interpretation request per group of assertions
//! (paper appendix B.1) — the cropped current image, the previous image and action for
//! context, each assertion with its previous truth value — and tolerant reading of the
//! numbered answers, so a bad line is an error for its assertion only. Judged answers carry
//! the model's confidence, read from its token log-probabilities where the API gives them
//! ([`super::confidence`]).

use std::sync::Arc;

use vispred_nsp::Answer;

use super::answers::parse_numbered_answers;
use super::confidence::answer_confidences;
use super::images::{caption, crop, png};
use super::template::render;
use super::{Message, Part, Request, VlmClient};
use crate::request::{AssertionRequest, Backend, BackendError, Judged};

pub const SYSTEM: &str = include_str!("../../prompts/interpret_system.txt");
pub const USER: &str = include_str!("../../prompts/interpret_user.txt");
pub const CONTEXT_FIRST: &str = include_str!("../../prompts/interpret_context_first.txt");
pub const CONTEXT_AFTER: &str = include_str!("../../prompts/interpret_context_after.txt");

#[derive(Clone, Debug)]
pub struct VlmBackendConfig {
    pub temperature: f64,
    pub max_tokens: u32,
    pub seed: Option<u64>,
    /// Send the previous image when the state has one (the paper does).
    pub include_prev_image: bool,
}

impl Default for VlmBackendConfig {
    fn default() -> Self {
        VlmBackendConfig { temperature: 0.0, max_tokens: 1024, seed: Some(0), include_prev_image: true }
    }
}

pub struct VlmBackend {
    client: Arc<VlmClient>,
    config: VlmBackendConfig,
}

impl VlmBackend {
    pub fn new(client: Arc<VlmClient>, config: VlmBackendConfig) -> Self {
        VlmBackend { client, config }
    }

    pub fn client(&self) -> &Arc<VlmClient> {
        &self.client
    }

    /// The numbered answers of a reply, an unusable one an error naming the model.
    fn answers(&self, text: &str, n: usize) -> Vec<Answer> {
        parse_numbered_answers(text, n)
            .into_iter()
            .map(|v| v.map_err(|e| format!("{}: {e}", self.client.spec())))
            .collect()
    }

    /// The request for a batch: system instruction, then the images and the assertion text.
    pub fn build_request(&self, req: &AssertionRequest<'_>) -> Result<Request, BackendError> {
        let obs = req.state.observation.as_ref().ok_or(BackendError::NoObservation)?;
        let mut parts = Vec::new();
        let prev = match (req.prev_state.and_then(|p| p.observation.as_ref()), req.prev_action) {
            (Some(prev_obs), Some(_)) if self.config.include_prev_image => Some(prev_obs),
            _ => None,
        };
        if let Some(prev_obs) = prev {
            let mut img = crop(prev_obs, req.prev_image_box.or(req.image_box))?;
            caption(&mut img, "prev. state");
            parts.push(Part::Png(Arc::new(png(&img)?)));
        }
        let mut img = crop(obs, req.image_box)?;
        caption(&mut img, "curr. state");
        parts.push(Part::Png(Arc::new(png(&img)?)));
        let context = match (prev, req.prev_action) {
            (Some(_), Some(action)) => render(CONTEXT_AFTER, &[("action", action)]),
            _ => render(CONTEXT_FIRST, &[]),
        }?;
        let lines: Vec<String> = req
            .assertions
            .iter()
            .enumerate()
            .map(|(i, a)| match (a.prev_value, prev.is_some()) {
                (Some(v), true) => {
                    let v = if v { "True" } else { "False" };
                    format!(
                        "{}. {} (which was {v} before the successful execution of the previous action)",
                        i + 1,
                        a.text
                    )
                }
                _ => format!("{}. {}", i + 1, a.text),
            })
            .collect();
        let text = render(USER, &[("context", context.trim_end()), ("assertions", &lines.join("\n"))])?;
        parts.push(Part::Text(text));
        Ok(Request {
            messages: vec![Message::system(SYSTEM.trim_end()), Message::user(parts)],
            temperature: self.config.temperature,
            max_tokens: self.config.max_tokens,
            seed: self.config.seed,
        })
    }
}

impl Backend for VlmBackend {
    fn namespace(&self) -> String {
        // Answers depend on the model, the sampling and the prompt text.
        let prompt = blake3::hash(format!("{SYSTEM}{USER}{CONTEXT_FIRST}{CONTEXT_AFTER}").as_bytes());
        format!("vlm:{}:t={}:prompt={}", self.client.spec(), self.config.temperature, &prompt.to_hex()[..12])
    }

    fn describe(&self) -> String {
        format!("VLM {}", self.client.spec())
    }

    fn answer(&self, req: &AssertionRequest<'_>) -> Result<Vec<Answer>, BackendError> {
        let request = self.build_request(req)?;
        let reply = self.client.complete(&request)?;
        Ok(self.answers(&reply.text, req.assertions.len()))
    }

    /// The answers with their confidences: asks for log-probabilities, and an answer they
    /// cannot be read for (none sent, none cached, not aligned) is certain.
    fn answer_judged(&self, req: &AssertionRequest<'_>) -> Result<Vec<Judged>, BackendError> {
        let request = self.build_request(req)?;
        let scored = self.client.complete_scored(&request)?;
        let n = req.assertions.len();
        let text = &scored.reply.text;
        let confidences = answer_confidences(text, scored.logprobs.as_deref().unwrap_or_default(), n);
        Ok(self
            .answers(text, n)
            .into_iter()
            .zip(confidences)
            .map(|(answer, confidence)| Judged { answer, confidence })
            .collect())
    }
}
