//! Grammar primitives' truth values (docs/design.md §5.2): decided natively from features, or
//! by the assertions they would ask, put to the perception backend together with their
//! confidences (an answer below `Perception::unsure_below` is unsure).

use vispred_core::{GroundAtom, ObjectId, PredicateId, State};
use vispred_nsp::{DEFAULT_MARGIN, crop_box};
use vispred_perception::{Assertion, AssertionKey, AssertionRequest};

use super::{Invalid, Perception, Plan, TruthContext, Truths};
use crate::candidate::{CandId, Comparison, Pool, Template};

impl Truths {
    /// Grammar primitives: decided natively, or by the assertions they would ask, answered
    /// together (their true atoms added to the rows stored empty).
    pub(super) fn update_native(&mut self, ctx: &TruthContext<'_>, plan: &Plan, state: &State, s: usize) {
        let mut asked: Vec<(CandId, Vec<ObjectId>, Assertion)> = Vec::new();
        let mut found: Vec<(CandId, Vec<GroundAtom>)> = Vec::new();
        for (c, cand) in ctx.pool.iter() {
            let elsewhere =
                matches!(cand.template, Template::Given | Template::Derived { .. } | Template::Program { .. });
            if elsewhere || !(plan.wanted[c as usize] && self.rows[c as usize].lacks(s)) {
                continue;
            }
            match native(c, cand, state, &mut asked) {
                Ok(Some(atoms)) => found.push((c, atoms)),
                Ok(None) => found.push((c, Vec::new())),
                Err(e) => self.invalidate(c, e),
            }
        }
        let answers = self.ask(state, &asked, ctx.perception);
        for (c, atoms) in found {
            self.set(c, s, atoms);
        }
        let below = ctx.perception.unsure_below;
        for ((c, args, a), answer) in asked.iter().zip(answers) {
            match answer {
                Ok((holds, confidence)) => {
                    let atom = GroundAtom::new(PredicateId(*c), args);
                    if holds && let Some(row) = self.rows.get_mut(*c as usize).filter(|r| r.is_live()) {
                        let mut v = row.atoms[s].to_vec();
                        v.push(atom);
                        v.sort_unstable();
                        row.atoms[s] = v.into_boxed_slice();
                    }
                    if confidence < below {
                        self.mark_unsure(*c, s, &[atom]);
                    }
                }
                Err(reason) => self.invalidate(*c, Invalid::Assertion { text: a.text.clone(), reason }),
            }
        }
    }

    /// Answers every assertion of one state, each with its confidence: from the cache, then
    /// the backend in batches.
    fn ask(
        &mut self,
        state: &State,
        asked: &[(CandId, Vec<ObjectId>, Assertion)],
        p: &Perception,
    ) -> Vec<Result<(bool, f64), String>> {
        let mut answers: Vec<Option<Result<(bool, f64), String>>> = vec![None; asked.len()];
        let fingerprint = state.fingerprint();
        let namespace = p.backend.namespace();
        let key = |a: &Assertion| AssertionKey {
            namespace: namespace.clone(),
            state: fingerprint,
            crop: a.crop,
            text: a.text.clone(),
            view: a.view,
        };
        if let Some(cache) = &p.cache {
            let keys: Vec<AssertionKey> = asked.iter().map(|(_, _, a)| key(a)).collect();
            if let Ok(found) = cache.get_assertions(&keys) {
                for (slot, hit) in answers.iter_mut().zip(found) {
                    *slot = hit.map(|h| Ok((h.answer, h.confidence)));
                }
            }
        }
        let misses: Vec<usize> = (0..asked.len()).filter(|&i| answers[i].is_none()).collect();
        let history = state.history.as_deref();
        for chunk in misses.chunks(p.max_per_request.max(1)) {
            let assertions: Vec<Assertion> = chunk.iter().map(|&i| asked[i].2.clone()).collect();
            let request = AssertionRequest {
                state,
                prev_state: history.and_then(|h| h.prev.as_deref()),
                prev_action: history.and_then(|h| h.skills.last()).map(String::as_str),
                image_box: vispred_perception::union(assertions.iter().map(|a| a.crop)),
                prev_image_box: None,
                assertions,
            };
            self.requests += 1;
            let got: Vec<Result<(bool, f64), String>> = match p.backend.answer_judged(&request) {
                Ok(v) => v.into_iter().map(|j| j.answer.map(|b| (b, sane(j.confidence)))).collect(),
                Err(e) => vec![Err(format!("perception backend: {e}")); chunk.len()],
            };
            let mut store = Vec::new();
            for (k, &i) in chunk.iter().enumerate() {
                let a = got.get(k).cloned().unwrap_or_else(|| Err("the backend's reply had no answer for it".into()));
                if let Ok((answer, confidence)) = a {
                    store.push((key(&asked[i].2), vispred_perception::CachedAnswer { answer, confidence }));
                }
                answers[i] = Some(a);
            }
            if let Some(cache) = &p.cache {
                // A failed store loses only the shortcut next time, not the answers.
                let _ = cache.put_assertions(&store);
            }
        }
        answers.into_iter().map(|a| a.unwrap_or_else(|| Err("unanswered".into()))).collect()
    }
}

/// A backend's confidence as the learner keeps it: in [0, 1], and a NaN (no number at all)
/// as unsure as can be.
pub(super) fn sane(confidence: f64) -> f64 {
    if confidence.is_nan() { 0.0 } else { confidence.clamp(0.0, 1.0) }
}

/// A grammar primitive's atoms in `state`, decided natively; assertions it needs answered are
/// appended to `asked` (their atoms are added once answered) and `Ok(None)` returned.
fn native(
    c: CandId,
    cand: &crate::candidate::Candidate,
    state: &State,
    asked: &mut Vec<(CandId, Vec<ObjectId>, Assertion)>,
) -> Result<Option<Vec<GroundAtom>>, Invalid> {
    let name = |o: ObjectId| state.objects.object(o).name.clone();
    let tuples = Pool::groundings(&state.types, &state.objects, &cand.params);
    let get = |o: ObjectId, f: &str| state.get_visible(o, f).map_err(Invalid::Feature);
    let crop = |obs: &vispred_core::Observation, t: &[ObjectId]| {
        crop_box(obs, t, [DEFAULT_MARGIN; 4]).map_err(|e| Invalid::Crop(e.to_string()))
    };
    match &cand.template {
        Template::Relation(rel) => {
            let obs = state.observation.as_deref().ok_or(Invalid::NoImage)?;
            for t in tuples {
                if t[0] == t[1] {
                    continue;
                }
                let crop = crop(obs, &t)?;
                let text = rel.phrase(&name(t[0]), &name(t[1]));
                asked.push((c, t.clone(), Assertion { text, crop, objects: t, prev_value: None, view: 0 }));
            }
            Ok(None)
        }
        Template::Property(prop) => {
            let obs = state.observation.as_deref().ok_or(Invalid::NoImage)?;
            for t in tuples {
                let crop = crop(obs, &t)?;
                let text = prop.phrase(&name(t[0]));
                asked.push((c, t.clone(), Assertion { text, crop, objects: t, prev_value: None, view: 0 }));
            }
            Ok(None)
        }
        Template::Threshold { feature, above, value } => {
            let mut out = Vec::new();
            for t in tuples {
                let v = get(t[0], feature)?;
                if (*above && v > *value) || (!*above && v < *value) {
                    out.push(GroundAtom::new(PredicateId(c), &t));
                }
            }
            Ok(Some(out))
        }
        Template::Compare { feature, cmp } => {
            let mut out = Vec::new();
            for t in tuples {
                if t[0] == t[1] && cand.params[0] == cand.params[1] {
                    continue;
                }
                let (x, y) = (get(t[0], feature)?, get(t[1], feature)?);
                let holds = match cmp {
                    Comparison::Less => x < y,
                    Comparison::Close(eps) => (x - y).abs() < *eps,
                };
                if holds {
                    out.push(GroundAtom::new(PredicateId(c), &t));
                }
            }
            Ok(Some(out))
        }
        // Programs run in the NSP runtime (`run_programs`); given and derived elsewhere.
        Template::Program { .. } | Template::Given | Template::Derived { .. } => Ok(Some(Vec::new())),
    }
}
