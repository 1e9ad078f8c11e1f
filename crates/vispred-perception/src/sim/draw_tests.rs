//! The draws: today's misjudgements pinned, calibration of confidences, views and persistence.

use std::sync::Arc;

use vispred_core::{Colour, ObjectId, Objects, Property, State, TypeTable, VisualQuery};

use super::*;

/// 100 blocks with a visible feature `x`.
fn blocks() -> State {
    let mut types = TypeTable::new();
    let t = types.add_with_features("block", None, vec![vispred_core::Feature::visible("x")]).unwrap();
    let mut objects = Objects::new();
    for i in 0..100 {
        objects.add(&format!("b{i}"), t, i).unwrap();
    }
    State::zeros(Arc::new(types), Arc::new(objects))
}

fn red(i: u32) -> VisualQuery {
    VisualQuery::Property { prop: Property::Colour(Colour::Red), a: ObjectId(i), negated: false }
}

fn colour(i: u32, c: Colour) -> VisualQuery {
    VisualQuery::Property { prop: Property::Colour(c), a: ObjectId(i), negated: false }
}

/// The first simulated backend's draw, verbatim: views and persistence must not change it.
fn draw_before_views(seed: u64, fingerprint: &[u8; 32], state: &State, query: &VisualQuery, rate: f64) -> bool {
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
    let u = (u64::from_le_bytes(bytes) >> 11) as f64 / (1u64 << 53) as f64;
    u < rate
}

#[test]
fn view_zero_without_persistence_draws_exactly_as_before() {
    let s = blocks();
    for fp in 0..4u8 {
        for i in 0..100 {
            for c in Colour::ALL {
                for rate in [0.0, 0.05, 0.1, 0.37, 1.0] {
                    let q = colour(i, c);
                    let before = draw_before_views(9, &[fp; 32], &s, &q, rate);
                    assert_eq!(draw(9, &[fp; 32], &s, &q, rate, 0.0, 0).wrong, before);
                    assert_eq!(misjudged(9, &[fp; 32], &s, &q, rate), before);
                }
                assert_eq!(draw(9, &[fp; 32], &s, &colour(i, c), 0.0, 0.5, 3), Draw { wrong: false, confidence: 1.0 });
            }
        }
    }
}

#[test]
fn misjudgement_rate_is_roughly_the_configured_rate_and_deterministic() {
    let s = blocks();
    let mut n = 0;
    for fp in 0..10u8 {
        for i in 0..100 {
            for c in Colour::ALL {
                n += misjudged(3, &[fp; 32], &s, &colour(i, c), 0.2) as usize;
            }
        }
    }
    assert!((1620..1980).contains(&n), "{n} of 9000");
    assert_eq!(misjudged(3, &[1; 32], &s, &red(1), 0.5), misjudged(3, &[1; 32], &s, &red(1), 0.5));
    assert!(!misjudged(3, &[1; 32], &s, &red(1), 0.0) && misjudged(3, &[1; 32], &s, &red(1), 1.0));
}

#[test]
fn confidences_are_calibrated_and_lower_for_wrong_answers() {
    let s = blocks();
    for (rate, persistence) in [(0.1, 0.0), (0.25, 0.0), (0.25, 0.5)] {
        // Ten bins of confidence: (sum of confidences, right answers, answers).
        let mut bins = [(0.0f64, 0usize, 0usize); 10];
        let (mut right, mut wrong) = ((0.0, 0usize), (0.0, 0usize));
        let mut n_wrong = 0;
        for fp in 0..40u8 {
            for i in 0..100 {
                for c in Colour::ALL {
                    let d = draw(5, &[fp; 32], &s, &colour(i, c), rate, persistence, u32::from(fp % 3));
                    let b = &mut bins[((d.confidence * 10.0) as usize).min(9)];
                    *b = (b.0 + d.confidence, b.1 + usize::from(!d.wrong), b.2 + 1);
                    let side = if d.wrong { &mut wrong } else { &mut right };
                    *side = (side.0 + d.confidence, side.1 + 1);
                    n_wrong += usize::from(d.wrong);
                }
            }
        }
        let total = 40 * 100 * Colour::ALL.len();
        let observed = n_wrong as f64 / total as f64;
        assert!((observed - rate).abs() < 0.02, "rate {rate}, persistence {persistence}: {observed}");
        for (k, &(sum, ok, n)) in bins.iter().enumerate().filter(|(_, b)| b.2 >= 300) {
            let (mean, share) = (sum / n as f64, ok as f64 / n as f64);
            assert!((mean - share).abs() < 0.05, "rate {rate}, bin {k}: mean confidence {mean}, right {share} of {n}");
        }
        let (mean_right, mean_wrong) = (right.0 / right.1 as f64, wrong.0 / wrong.1 as f64);
        assert!(mean_wrong + 0.05 < mean_right, "rate {rate}: right {mean_right}, wrong {mean_wrong}");
        assert!(bins[..5].iter().all(|b| b.2 == 0), "no answer is less sure than a coin");
    }
}

#[test]
fn a_reask_from_another_view_redraws_misjudgements_without_persistence() {
    let s = blocks();
    let wrong = |view| (0..100).filter(|&i| draw(1, &[7; 32], &s, &red(i), 0.3, 0.0, view).wrong).collect::<Vec<_>>();
    let (first, again) = (wrong(0), wrong(1));
    assert!(!first.is_empty());
    // Independent draws: most first-look errors are gone on the re-ask.
    let kept = first.iter().filter(|i| again.contains(i)).count();
    assert!(kept * 2 < first.len(), "{kept} of {} kept", first.len());
    assert_eq!(wrong(1), again, "a view's draw is reproducible");
}

#[test]
fn persistent_misjudgements_survive_a_state_change_that_leaves_the_objects_unchanged_and_any_reask() {
    let s = blocks();
    let mut moved = s.clone();
    // Another object changes: the state's fingerprint does, block b0..b49's appearance not.
    moved.set(ObjectId(99), "x", 0.4).unwrap();
    let (fp, fp_moved) = (s.fingerprint(), moved.fingerprint());
    assert_ne!(fp, fp_moved);
    let wrong =
        |state: &State, fp: &[u8; 32], p: f64, view: u32, i: u32| draw(2, fp, state, &red(i), 0.3, p, view).wrong;
    // All persistent: wrong in one state and view is wrong in every other.
    for i in 0..50 {
        let w = wrong(&s, &fp, 1.0, 0, i);
        for view in 0..4 {
            assert_eq!(wrong(&moved, &fp_moved, 1.0, view, i), w, "b{i} view {view}");
        }
    }
    // Half persistent: the first look's errors that survive re-asks in both states are about
    // half of them (and more than chance alone would keep).
    let first: Vec<u32> = (0..50).filter(|&i| wrong(&s, &fp, 0.5, 0, i)).collect();
    let kept: Vec<u32> =
        first.iter().copied().filter(|&i| (1..4).all(|v| wrong(&moved, &fp_moved, 0.5, v, i))).collect();
    assert!(kept.len() * 4 >= first.len() && kept.len() < first.len(), "{} of {}", kept.len(), first.len());
    // Moving an object itself changes how it looks: its persistent errors are drawn again.
    let mut shifted = s.clone();
    for i in 0..50 {
        shifted.set(ObjectId(i), "x", 2.0).unwrap();
    }
    let fp_shifted = shifted.fingerprint();
    let all: Vec<u32> = (0..50).filter(|&i| wrong(&s, &fp, 1.0, 0, i)).collect();
    let after: Vec<u32> = (0..50).filter(|&i| wrong(&shifted, &fp_shifted, 1.0, 0, i)).collect();
    assert_ne!(all, after);
}

#[test]
fn confidences_lie_between_a_coin_and_certainty() {
    assert_eq!(confidence(0.0, true, 0.3), 1.0);
    for rate in [0.01, 0.1, 0.3, 0.5, 0.9] {
        for wrong in [false, true] {
            for u in [0.0, 0.001, 0.3, 0.5, 0.999, 1.0] {
                let c = confidence(rate, wrong, u);
                assert!((0.5..=1.0).contains(&c), "rate {rate}, wrong {wrong}, u {u}: {c}");
            }
        }
        // The least sure wrong answers are coins; below a rate of one half, a right answer
        // drawn low in doubt is near certain; at one half and above every answer is a coin.
        assert!(confidence(rate, true, 1.0) <= 0.5 + 1e-9);
        assert!(if rate < 0.5 { confidence(rate, false, 0.0) > 0.99 } else { confidence(rate, false, 0.0) == 0.5 });
    }
}
