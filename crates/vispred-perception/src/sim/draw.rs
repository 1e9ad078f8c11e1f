//! Simulated perception's draws, by hash (order-independent and reproducible): whether a
//! question is misjudged, whether a misjudgement persists, and how sure the answer is. The
//! model is in the `sim` module's doc.

use vispred_core::{State, VisualQuery};

/// How one question is answered: misjudged or not, and the confidence reported.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Draw {
    pub wrong: bool,
    pub confidence: f64,
}

/// The draw for `query` at misjudgement `rate`, a `persistence` share of misjudgements
/// persistent, asked from `view` of the state with `fingerprint`.
pub(super) fn draw(
    seed: u64,
    fingerprint: &[u8; 32],
    state: &State,
    query: &VisualQuery,
    rate: f64,
    persistence: f64,
    view: u32,
) -> Draw {
    if rate <= 0.0 {
        return Draw { wrong: false, confidence: 1.0 };
    }
    let sticky = persistence * rate;
    let wrong = if sticky > 0.0 && persistent(seed, state, query) < sticky {
        true
    } else {
        // Given no persistent misjudgement, the rate that makes the total `rate`; with no
        // persistence it is `rate` itself, bit for bit, so the draws are today's.
        let rest = if sticky >= 1.0 { 0.0 } else { rate * (1.0 - persistence) / (1.0 - sticky) };
        transient(seed, fingerprint, state, query, view) < rest
    };
    let u = latent(seed, fingerprint, state, query, view);
    Draw { wrong, confidence: confidence(rate, wrong, u) }
}

/// The confidence of an answer at misjudgement rate `rate`, from the uniform `u`: in
/// [0.5, 1], as a VLM's probability of the answer it gave is, and calibrated (among answers
/// of confidence c, a share c is right). The model: a base distribution of doubt
/// y = 1 − c = w^k / 2 (w uniform) whose mean is `rate` (k = 1/(2·rate) − 1); an answer of
/// doubt y is wrong with probability y. Given right or wrong, y is drawn from the base
/// distribution weighted by 1 − y or by y (inverse transform on w).
pub(super) fn confidence(rate: f64, wrong: bool, u: f64) -> f64 {
    if rate <= 0.0 {
        return 1.0;
    }
    // At rates of one half and more every answer is a coin (k = 0): no answer can be less
    // sure than that, so such rates are not calibrated.
    let k = (0.5 / rate - 1.0).max(0.0);
    let w = if wrong {
        // Density ∝ w^k: the inverse of w^(k+1).
        u.powf(1.0 / (k + 1.0))
    } else {
        // Density ∝ 1 − w^k / 2, CDF ∝ w − w^(k+1) / (2(k+1)): increasing, so bisect.
        let cdf = |w: f64| (w - w.powf(k + 1.0) / (2.0 * (k + 1.0))) / (1.0 - 1.0 / (2.0 * (k + 1.0)));
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if cdf(mid) < u { lo = mid } else { hi = mid }
        }
        0.5 * (lo + hi)
    };
    1.0 - 0.5 * w.powf(k)
}

/// Whether the question behind `query` is misjudged in the state with `fingerprint`, at
/// `rate`, from view 0: the draw every run made before views and persistence existed.
#[cfg(test)]
pub(super) fn misjudged(seed: u64, fingerprint: &[u8; 32], state: &State, query: &VisualQuery, rate: f64) -> bool {
    rate > 0.0 && transient(seed, fingerprint, state, query, 0) < rate
}

/// The question behind `query` (its negation removed): relation or property, colour, objects.
fn question(h: &mut blake3::Hasher, state: &State, query: &VisualQuery) {
    h.update(query.key().as_bytes());
    if let VisualQuery::Property { prop: vispred_core::Property::Colour(c), .. } = query {
        h.update(c.name().as_bytes());
    }
    for o in query.question().objects() {
        h.update(&[0]);
        h.update(state.objects.object(o).name.as_bytes());
    }
}

/// Per state, question and view; view 0 hashes exactly as the first simulated backend did.
fn transient(seed: u64, fingerprint: &[u8; 32], state: &State, query: &VisualQuery, view: u32) -> f64 {
    let mut h = blake3::Hasher::new();
    h.update(b"vispred-sim-question\0");
    h.update(&seed.to_le_bytes());
    h.update(fingerprint);
    question(&mut h, state, query);
    if view > 0 {
        h.update(b"\0view");
        h.update(&view.to_le_bytes());
    }
    unit(h)
}

/// Per question and the appearance of its objects: each one's features to a thousandth and
/// the share of it not hidden by others to a twentieth. Neither the rest of the state nor the
/// crop enters, so the draw holds while those objects look the same, whatever the view.
fn persistent(seed: u64, state: &State, query: &VisualQuery) -> f64 {
    let mut h = blake3::Hasher::new();
    h.update(b"vispred-sim-persistent\0");
    h.update(&seed.to_le_bytes());
    question(&mut h, state, query);
    let obs = state.observation.as_deref();
    for o in query.question().objects() {
        h.update(b"\0looks");
        for v in state.values(o) {
            h.update(&((v * 1000.0).round() as i64).to_le_bytes());
        }
        let visible = obs.and_then(|obs| obs.coverage.get(o.index())).map_or(1.0, |c| c.visible_fraction());
        h.update(&((visible * 20.0).round() as i64).to_le_bytes());
    }
    unit(h)
}

/// The latent behind an answer's confidence, per state, question and view.
fn latent(seed: u64, fingerprint: &[u8; 32], state: &State, query: &VisualQuery, view: u32) -> f64 {
    let mut h = blake3::Hasher::new();
    h.update(b"vispred-sim-confidence\0");
    h.update(&seed.to_le_bytes());
    h.update(fingerprint);
    question(&mut h, state, query);
    h.update(&view.to_le_bytes());
    unit(h)
}

/// The hash's top 53 bits as a uniform number in [0, 1).
fn unit(h: blake3::Hasher) -> f64 {
    let bytes: [u8; 8] = h.finalize().as_bytes()[..8].try_into().expect("8 bytes");
    (u64::from_le_bytes(bytes) >> 11) as f64 / (1u64 << 53) as f64
}

#[cfg(test)]
#[path = "draw_tests.rs"]
mod tests;
