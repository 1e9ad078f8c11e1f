//! The deterministic software renderer: a [`Scene`] seen through a [`Camera`] becomes an
//! [`Observation`] — RGB image, exact per-object id mask, mask boxes, and the set-of-marks
//! labelled copy (drawn by `vispred-marks`, as for every environment) — and PNG bytes on
//! request.

mod camera;
mod raster;

pub use camera::Camera;
pub use vispred_marks::png::{PngError, png_bytes, save_png};
pub use vispred_marks::{Label, Mark, interior_point, mask_boxes};

use glam::Vec3;
use vispred_core::{Coverage, Observation, State};
use vispred_marks::Labeller;

use crate::world::Scene;
use raster::{Frame, draw_scene, unoccluded_areas};

/// The sky behind everything.
const BACKGROUND: [u8; 3] = [206, 214, 226];

/// Where a camera looks from, in Bullet's yaw/pitch/distance terms, and the image size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    pub target: Vec3,
    pub distance: f64,
    pub yaw_deg: f64,
    pub pitch_deg: f64,
    pub width: u32,
    pub height: u32,
}

impl View {
    pub fn camera(&self) -> Camera {
        Camera::bullet(self.target, self.distance, self.yaw_deg, self.pitch_deg, self.width, self.height)
    }
}

/// The image height of every environment.
pub const HEIGHT: u32 = 900;

/// The default view of Cover, Cover Heavy, Blocks and Balance.
pub const TABLE_VIEW: View = View {
    target: Vec3::new(1.65, 0.75, 0.42),
    distance: 0.8,
    yaw_deg: 90.0,
    pitch_deg: -24.0,
    width: 800,
    height: HEIGHT,
};

/// Coffee's view.
pub const COFFEE_VIEW: View = View {
    target: Vec3::new(0.75, 1.25, 0.42),
    distance: 1.3,
    yaw_deg: 70.0,
    pitch_deg: -38.0,
    width: 1200,
    height: HEIGHT,
};

/// A render and the labels drawn on it.
#[derive(Clone, Debug)]
pub struct Rendered {
    pub observation: Observation,
    pub labels: Vec<Label>,
}

/// Holds the labeller (its parsed font), so each render only rasterizes.
pub struct Renderer {
    labeller: Labeller,
}

impl Default for Renderer {
    fn default() -> Self {
        Self::new()
    }
}

impl Renderer {
    pub fn new() -> Self {
        Renderer { labeller: Labeller::new() }
    }

    /// Draws `scene`; every object of `state` that is in view is labelled with its name
    /// (`Object::id_name`), the name assertions, prompts and PDDL atoms use.
    pub fn render(&self, scene: &Scene, view: &View, state: &State) -> Rendered {
        let frame = self.frame(scene, view, state);
        let (observation, labels) = self.labeller.label(frame, &marks(state), state.objects.len());
        Rendered { observation, labels }
    }

    /// Draws `scene` without labels: what `vispred envs serve` sends, since the protocol's
    /// client labels frames itself.
    pub fn frame(&self, scene: &Scene, view: &View, state: &State) -> vispred_marks::Frame {
        let camera = view.camera();
        let mut frame = Frame::new(view.width, view.height, BACKGROUND);
        draw_scene(&mut frame, scene, &camera);
        let unoccluded = unoccluded_areas(scene, &camera, view.width, view.height, state.objects.len());
        let mut coverage: Vec<Coverage> =
            unoccluded.into_iter().map(|u| Coverage { visible: 0, unoccluded: u }).collect();
        for &m in &frame.mask {
            if let Some(c) = (m as usize).checked_sub(1).and_then(|i| coverage.get_mut(i)) {
                c.visible += 1;
            }
        }
        let Frame { width, height, rgb, mask, .. } = frame;
        vispred_marks::Frame { width, height, rgb, mask, coverage }
    }
}

/// The reference's extra downward shift of a label by type name, in pixels (`vispred envs
/// serve` sends it as the protocol's `label_offsets`).
pub fn type_offset(type_name: &str) -> i32 {
    match type_name {
        "jug" => 40,
        "cup" => 10,
        "target" => 15,
        "plate" => 30,
        _ => 0,
    }
}

/// Every object of `state` marked with its name and its type's offset.
pub fn marks(state: &State) -> Vec<Mark> {
    state
        .objects
        .iter()
        .map(|(id, o)| Mark {
            mask_value: id.0 as u16 + 1,
            text: o.name.clone(),
            offset: type_offset(state.types.name(o.ty)),
        })
        .collect()
}
