//! The part of the visual judge every environment shares: spatial relations decided from the
//! scene's geometry as a viewer would see it, and the wording of "cannot judge" errors. The
//! semantic relations (holding, on top, inside, covers) and properties are per environment.

use vispred_core::{JudgeError, ObjectId, Relation, State, VisualQuery};

use crate::render::View;
use crate::world::Scene;

/// Surfaces this close count as in contact.
const CONTACT: f32 = 0.004;
/// Side-by-side objects at most this far apart are next to each other.
const NEXT_TO: f32 = 0.06;
/// Image-x difference, in pixels, below which neither object is left of the other.
const SIDE_PX: f64 = 2.0;

/// Decides the geometric relations (touching, next to, above, below, left of, right of);
/// `None` for the others.
pub fn spatial(scene: &Scene, view: &View, state: &State, q: &VisualQuery) -> Option<Result<bool, JudgeError>> {
    let VisualQuery::Relation { rel, a, b, .. } = *q else { return None };
    if !matches!(
        rel,
        Relation::Touching
            | Relation::NextTo
            | Relation::Above
            | Relation::Below
            | Relation::LeftOf
            | Relation::RightOf
    ) {
        return None;
    }
    if a == b {
        return Some(Ok(false));
    }
    let (Some(ba), Some(bb)) = (scene.object_aabb(a), scene.object_aabb(b)) else {
        return Some(Err(cannot(state, q, "one of the objects is not in the scene")));
    };
    Some(Ok(match rel {
        Relation::Touching => ba.gap(&bb) <= CONTACT,
        Relation::Above => ba.footprints_overlap(&bb, 0.002) && ba.min.z >= bb.max.z - CONTACT,
        Relation::Below => ba.footprints_overlap(&bb, 0.002) && bb.min.z >= ba.max.z - CONTACT,
        Relation::NextTo => {
            let side_by_side = ba.min.z < bb.max.z && bb.min.z < ba.max.z;
            side_by_side && !ba.footprints_overlap(&bb, 0.0) && ba.gap(&bb) <= NEXT_TO
        }
        Relation::LeftOf | Relation::RightOf => {
            let cam = view.camera();
            let (Some((xa, _)), Some((xb, _))) = (cam.project(ba.centre()), cam.project(bb.centre())) else {
                return Some(Err(cannot(state, q, "an object is behind the camera")));
            };
            if rel == Relation::LeftOf { xa < xb - SIDE_PX } else { xa > xb + SIDE_PX }
        }
        _ => unreachable!("filtered above"),
    }))
}

/// "cannot judge" for `q`, naming the objects as prompts do (`block3`).
pub fn cannot(state: &State, q: &VisualQuery, why: &str) -> JudgeError {
    let name = |o: ObjectId| state.objects.object(o).name.clone();
    let what = match *q {
        VisualQuery::Relation { rel, a, b, .. } => format!("{rel:?}({}, {})", name(a), name(b)),
        VisualQuery::Property { prop, a, .. } => format!("{prop:?}({})", name(a)),
    };
    JudgeError(format!("cannot judge {what}: {why}"))
}

/// The type name of an object.
pub fn type_of(state: &State, o: ObjectId) -> &str {
    state.types.name(state.objects.object(o).ty)
}
