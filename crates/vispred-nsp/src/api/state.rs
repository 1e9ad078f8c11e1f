//! The `state` argument of `holds`: `state.get`, `state.get_objects`, `state.crop_to_objects`,
//! and `state.evaluate_simple_assertion`. The value itself is a marker;
//! the state it stands for is the one of the call being evaluated (see `runtime::ctx`).

use std::fmt;

use allocative::Allocative;
use starlark::any::ProvidesStaticType;
use starlark::environment::{Methods, MethodsBuilder};
use starlark::eval::Evaluator;
use starlark::starlark_module;
use starlark::starlark_simple_value;
use starlark::values::list::AllocList;
use starlark::values::{Heap, NoSerialize, StarlarkPagablePanic, StarlarkValue, Value, ValueLike, starlark_value};
use vispred_core::{BBox, ObjectId, Observation};

use super::ctx::{CallCtx, call_ctx};
use super::values::{ImageValue, ObjectValue, TypeValue};

#[derive(Debug, ProvidesStaticType, NoSerialize, Allocative, StarlarkPagablePanic)]
pub(crate) struct StateValue;
starlark_simple_value!(StateValue);

impl fmt::Display for StateValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("<State>")
    }
}

starlark::methods_static!(STATE_METHODS = state_methods);

#[starlark_value(type = "State")]
impl<'v> StarlarkValue<'v> for StateValue {
    fn get_methods() -> Option<&'static Methods> {
        Some(STATE_METHODS.methods())
    }
}

/// The reference implementation's default crop margin, in pixels, on every side.
pub const DEFAULT_MARGIN: i32 = 30;

fn object_id(value: Value) -> anyhow::Result<ObjectId> {
    match value.downcast_ref::<ObjectValue>() {
        Some(o) => Ok(o.0.id),
        None => anyhow::bail!("expected an Object, got a value of type `{}`", value.get_type()),
    }
}

/// The objects of an iterable of `Object` values.
fn object_ids<'v>(objects: Value<'v>, heap: Heap<'v>) -> anyhow::Result<Vec<ObjectId>> {
    if objects.downcast_ref::<ObjectValue>().is_some() {
        return Ok(vec![object_id(objects)?]);
    }
    let iter = objects.iterate(heap).map_err(|e| anyhow::anyhow!("expected a list of Objects: {e}"))?;
    iter.map(object_id).collect()
}

/// The union of the objects' mask boxes, grown by the margins and clipped to the image.
fn crop(ctx: &CallCtx, objects: &[ObjectId], margins: [i32; 4]) -> anyhow::Result<BBox> {
    let state = ctx.state();
    let Some(obs) = state.observation.as_ref() else {
        anyhow::bail!("this state has no image (it was not rendered), so crop_to_objects cannot be used")
    };
    Ok(crop_box(obs, objects, margins)?)
}

/// Why [`crop_box`] has no box to give.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum CropError {
    #[error("this state's image is empty")]
    EmptyImage,
    /// Negative margins larger than the objects' box.
    #[error("the margins leave an empty crop")]
    EmptyCrop,
}

/// What `state.crop_to_objects(objects, left, lower, right, top)` returns for an image: the
/// union of the objects' mask boxes grown by the margins and clipped to the image, or the
/// whole image when none of them is in view. Native evaluators use it to ask exactly what a
/// program would.
pub fn crop_box(obs: &Observation, objects: &[ObjectId], margins: [i32; 4]) -> Result<BBox, CropError> {
    if obs.width == 0 || obs.height == 0 {
        return Err(CropError::EmptyImage);
    }
    let boxes: Vec<BBox> = objects.iter().filter_map(|o| obs.bboxes.get(o.index()).copied().flatten()).collect();
    let full = BBox { left: 0, lower: 0, right: obs.width - 1, upper: obs.height - 1 };
    let Some(first) = boxes.first().copied() else {
        // None of the objects is visible: a viewer would be shown the whole scene.
        return Ok(full);
    };
    let union = boxes.iter().fold(first, |u, b| BBox {
        left: u.left.min(b.left),
        lower: u.lower.min(b.lower),
        right: u.right.max(b.right),
        upper: u.upper.max(b.upper),
    });
    let [l, lo, r, u] = margins.map(i64::from);
    let clip = |v: i64, max: u32| v.clamp(0, i64::from(max)) as u32;
    let out = BBox {
        left: clip(i64::from(union.left) - l, full.right),
        lower: clip(i64::from(union.lower) - lo, full.upper),
        right: clip(i64::from(union.right) + r, full.right),
        upper: clip(i64::from(union.upper) + u, full.upper),
    };
    if out.left > out.right || out.lower > out.upper {
        return Err(CropError::EmptyCrop);
    }
    Ok(out)
}

#[starlark_module]
fn state_methods(builder: &mut MethodsBuilder) {
    /// The value of a feature of an object. Hidden features (what only the image shows) are
    /// refused.
    fn get<'v>(
        #[starlark(this)] _this: &StateValue,
        #[starlark(require = pos)] obj: Value<'v>,
        #[starlark(require = pos)] feature: &str,
        eval: &mut Evaluator<'v, '_, '_>,
    ) -> anyhow::Result<f64> {
        let ctx = call_ctx(eval)?;
        Ok(ctx.state().get_visible(object_id(obj)?, feature)?)
    }

    /// The objects of a type (a `Type` value such as `_block_type`, or its name), subtypes
    /// included, in the state's order.
    fn get_objects<'v>(
        #[starlark(this)] _this: &StateValue,
        #[starlark(require = pos)] object_type: Value<'v>,
        eval: &mut Evaluator<'v, '_, '_>,
    ) -> anyhow::Result<Value<'v>> {
        let ctx = call_ctx(eval)?;
        let name = match object_type.downcast_ref::<TypeValue>() {
            Some(t) => t.0.to_string(),
            None => match object_type.unpack_str() {
                Some(s) => s.to_string(),
                None => anyhow::bail!("get_objects expects a Type or a type name, got `{}`", object_type.get_type()),
            },
        };
        let objects = ctx.objects_of_type(&name)?;
        Ok(eval.heap().alloc(AllocList(objects.into_iter().map(ObjectValue))))
    }

    /// The labelled image cropped to the objects' mask boxes plus margins (30 px by default;
    /// `margin=` sets all four sides).
    #[allow(clippy::too_many_arguments)]
    fn crop_to_objects<'v>(
        #[starlark(this)] _this: &StateValue,
        #[starlark(require = pos)] objects: Value<'v>,
        left_margin: Option<i32>,
        lower_margin: Option<i32>,
        right_margin: Option<i32>,
        top_margin: Option<i32>,
        #[starlark(require = named)] margin: Option<i32>,
        eval: &mut Evaluator<'v, '_, '_>,
    ) -> anyhow::Result<ImageValue> {
        let ids = object_ids(objects, eval.heap())?;
        let all = margin.unwrap_or(DEFAULT_MARGIN);
        let margins = [left_margin, lower_margin, right_margin, top_margin].map(|m| m.unwrap_or(all));
        let crop = crop(call_ctx(eval)?, &ids, margins)?;
        Ok(ImageValue { crop, objects: ids })
    }

    /// Whether a simple assertion about the image holds, as perception judges it.
    fn evaluate_simple_assertion<'v>(
        #[starlark(this)] _this: &StateValue,
        #[starlark(require = pos)] assertion: &str,
        #[starlark(require = pos)] image: Value<'v>,
        eval: &mut Evaluator<'v, '_, '_>,
    ) -> anyhow::Result<bool> {
        assert_simple(assertion, image, eval)
    }
}

/// Shared by the method and the global function of the same name.
pub(crate) fn assert_simple<'v>(
    assertion: &str,
    image: Value<'v>,
    eval: &mut Evaluator<'v, '_, '_>,
) -> anyhow::Result<bool> {
    let Some(image) = image.downcast_ref::<ImageValue>() else {
        anyhow::bail!(
            "evaluate_simple_assertion expects an image from state.crop_to_objects(...), got `{}`",
            image.get_type()
        )
    };
    call_ctx(eval)?.assertion(assertion, image)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(width: u32, height: u32, bboxes: Vec<Option<BBox>>) -> Observation {
        Observation { width, height, rgb: vec![], labelled: vec![], mask: vec![], bboxes, coverage: vec![] }
    }

    fn bbox(left: u32, lower: u32, right: u32, upper: u32) -> BBox {
        BBox { left, lower, right, upper }
    }

    #[test]
    fn the_crop_is_the_union_grown_by_the_margins() {
        let obs = image(100, 80, vec![Some(bbox(10, 10, 20, 20)), Some(bbox(30, 5, 40, 15))]);
        assert_eq!(crop_box(&obs, &[ObjectId(0), ObjectId(1)], [2, 3, 4, 5]), Ok(bbox(8, 2, 44, 25)));
        assert_eq!(crop_box(&obs, &[ObjectId(1)], [0; 4]), Ok(bbox(30, 5, 40, 15)));
    }

    #[test]
    fn the_crop_is_clipped_to_the_image() {
        let obs = image(50, 40, vec![Some(bbox(2, 3, 45, 38))]);
        assert_eq!(crop_box(&obs, &[ObjectId(0)], [DEFAULT_MARGIN; 4]), Ok(bbox(0, 0, 49, 39)));
    }

    #[test]
    fn objects_out_of_view_give_the_whole_image() {
        let obs = image(50, 40, vec![None, Some(bbox(1, 1, 2, 2))]);
        assert_eq!(crop_box(&obs, &[ObjectId(0), ObjectId(7)], [5; 4]), Ok(bbox(0, 0, 49, 39)));
        assert_eq!(crop_box(&obs, &[], [5; 4]), Ok(bbox(0, 0, 49, 39)));
    }

    #[test]
    fn an_empty_image_or_crop_is_an_error() {
        assert_eq!(crop_box(&image(0, 40, vec![]), &[], [0; 4]), Err(CropError::EmptyImage));
        let obs = image(50, 40, vec![Some(bbox(10, 10, 12, 12))]);
        assert_eq!(crop_box(&obs, &[ObjectId(0)], [-2, 0, -2, 0]), Err(CropError::EmptyCrop));
    }
}
