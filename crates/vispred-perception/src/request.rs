//! What a perception backend is asked: a batch of assertions about one state, with the
//! context the paper gives a VLM (appendix B.1) — the previous action, the previous image, and
//! each assertion's truth value before that action.

use vispred_core::{BBox, ObjectId, State};
use vispred_nsp::Answer;

use crate::cache::CacheError;
use crate::vlm::VlmError;
use crate::vlm::images::ImageError;
use crate::vlm::template::TemplateError;

/// One assertion of a request.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Assertion {
    pub text: String,
    /// The attention crop the program made for it.
    pub crop: BBox,
    /// The objects the crop is about.
    pub objects: Vec<ObjectId>,
    /// The truth value of the atom that asked it, in the previous state (when known).
    pub prev_value: Option<bool>,
    /// 0: the program's own crop; k > 0: the k-th re-ask, on a crop widened by
    /// [`crate::perceiver::widen`]. Backends that draw answers (the simulated one) draw view
    /// k > 0 afresh; the cache keys answers by it.
    pub view: u32,
}

/// One answer and how sure its backend is of it.
#[derive(Clone, Debug, PartialEq)]
pub struct Judged {
    pub answer: Answer,
    /// The probability the backend gives the answer it gave: from a VLM's token
    /// log-probabilities, or a simulated profile's calibrated draw, both in [0.5, 1] (a
    /// backend answers what it finds likelier). 1 when the backend says
    /// nothing of it (the answer is taken as certain, as before confidences existed). The
    /// perceiver clamps it into [0, 1] and turns a NaN into an error answer.
    pub confidence: f64,
}

impl Judged {
    /// An answer its backend gives no confidence for.
    pub fn certain(answer: Answer) -> Self {
        Judged { answer, confidence: 1.0 }
    }
}

/// A batch of at most `max_per_request` assertions about one state.
#[derive(Clone, Debug)]
pub struct AssertionRequest<'a> {
    /// The state, with its observation (a VLM looks at the labelled image; the simulated
    /// backend reads the true state).
    pub state: &'a State,
    /// The state before the last executed skill, if any.
    pub prev_state: Option<&'a State>,
    /// The last executed skill (`Pick(robby:robot, block0:block)`); `None` at the start of a task.
    pub prev_action: Option<&'a str>,
    /// The smallest box holding every assertion's crop: the part of the image to show.
    pub image_box: Option<BBox>,
    /// The attention objects' box in the previous image.
    pub prev_image_box: Option<BBox>,
    pub assertions: Vec<Assertion>,
}

/// A failure of a whole request (the backend is unreachable, misconfigured, ...). A problem
/// with one assertion is an `Err` answer for it instead.
#[derive(Debug, thiserror::Error)]
pub enum BackendError {
    /// The vlm backend looks at images, and the state has none.
    #[error("the vlm backend needs rendered states (the state has no observation)")]
    NoObservation,
    #[error(transparent)]
    Image(#[from] ImageError),
    #[error(transparent)]
    Template(#[from] TemplateError),
    #[error(transparent)]
    Vlm(#[from] VlmError),
    #[error(transparent)]
    Cache(#[from] CacheError),
    /// A backend defined outside this crate, failing its own way.
    #[error(transparent)]
    Other(Box<dyn std::error::Error + Send + Sync>),
}

/// Who answers assertions.
pub trait Backend: Send + Sync {
    /// Identifies the answers this backend gives, for the cache: two backends with the same
    /// namespace must give the same answers.
    fn namespace(&self) -> String;

    /// A human-readable name for reports.
    fn describe(&self) -> String;

    /// Whether requests should carry the previous state's truth values (abstracting the
    /// previous state costs requests of its own).
    fn wants_context(&self) -> bool {
        true
    }

    /// One answer per assertion, in order.
    fn answer(&self, request: &AssertionRequest<'_>) -> Result<Vec<Answer>, BackendError>;

    /// The answers with their confidences; backends that know none answer with certainty.
    fn answer_judged(&self, request: &AssertionRequest<'_>) -> Result<Vec<Judged>, BackendError> {
        Ok(self.answer(request)?.into_iter().map(Judged::certain).collect())
    }
}

/// The smallest box holding all of `boxes`.
pub fn union(boxes: impl IntoIterator<Item = BBox>) -> Option<BBox> {
    boxes.into_iter().reduce(|u, b| BBox {
        left: u.left.min(b.left),
        lower: u.lower.min(b.lower),
        right: u.right.max(b.right),
        upper: u.upper.max(b.upper),
    })
}
