//! The deterministic software renderer: a [`Scene`] seen through a [`Camera`] becomes an
//! [`Observation`] — RGB image, exact per-object id mask, mask boxes, and the set-of-marks
//! labelled copy — and PNG bytes on request.

mod camera;
mod label;
mod raster;

pub use camera::Camera;
pub use label::{Label, interior_point, type_offset};

use std::path::{Path, PathBuf};

use ab_glyph::FontRef;
use glam::Vec3;
use vispred_core::{BBox, Coverage, Observation, State};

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

/// Holds the parsed label font, so each render only rasterizes.
pub struct Renderer {
    font: FontRef<'static>,
}

impl Default for Renderer {
    fn default() -> Self {
        Self::new()
    }
}

impl Renderer {
    pub fn new() -> Self {
        // The font is compiled in; failing to parse it is a build defect, not an input error.
        let font = FontRef::try_from_slice(dejavu::sans::regular()).expect("embedded DejaVu Sans parses");
        Renderer { font }
    }

    /// Draws `scene`; every object of `state` that is in view is labelled with its name
    /// (`Object::id_name`), the name assertions, prompts and PDDL atoms use.
    pub fn render(&self, scene: &Scene, view: &View, state: &State) -> Rendered {
        let camera = view.camera();
        let mut frame = Frame::new(view.width, view.height, BACKGROUND);
        draw_scene(&mut frame, scene, &camera);
        let bboxes = mask_boxes(&frame.mask, view.width, view.height, state.objects.len());
        let unoccluded = unoccluded_areas(scene, &camera, view.width, view.height, state.objects.len());
        let mut coverage: Vec<Coverage> =
            unoccluded.into_iter().map(|u| Coverage { visible: 0, unoccluded: u }).collect();
        for &m in &frame.mask {
            if let Some(c) = (m as usize).checked_sub(1).and_then(|i| coverage.get_mut(i)) {
                c.visible += 1;
            }
        }
        let marks: Vec<(u16, String, i32)> = state
            .objects
            .iter()
            .map(|(id, o)| (id.0 as u16 + 1, o.name.clone(), type_offset(state.types.name(o.ty))))
            .collect();
        let Frame { width, height, rgb, mask, .. } = frame;
        // The buffer has exactly width × height RGB pixels by construction.
        let mut img = image::RgbImage::from_raw(width, height, rgb.clone()).expect("frame buffer size");
        let labels = label::draw_labels(&mut img, &mask, &marks, &bboxes, &self.font);
        let observation = Observation { width, height, rgb, labelled: img.into_raw(), mask, bboxes, coverage };
        Rendered { observation, labels }
    }
}

/// Each object's mask box (`BBox`, origin bottom-left), `None` when it is not in view.
pub fn mask_boxes(mask: &[u16], width: u32, height: u32, n_objects: usize) -> Vec<Option<BBox>> {
    // (min col, min row, max col, max row) per object.
    let mut ext: Vec<Option<(u32, u32, u32, u32)>> = vec![None; n_objects];
    for (row, line) in mask.chunks_exact(width as usize).enumerate() {
        for (col, &m) in line.iter().enumerate() {
            if m == 0 || m as usize > n_objects {
                continue;
            }
            let (c, r) = (col as u32, row as u32);
            let e = &mut ext[m as usize - 1];
            *e = Some(match *e {
                None => (c, r, c, r),
                Some((c0, r0, c1, r1)) => (c0.min(c), r0.min(r), c1.max(c), r1.max(r)),
            });
        }
    }
    ext.into_iter()
        .map(|e| e.map(|(c0, r0, c1, r1)| BBox { left: c0, right: c1, lower: height - 1 - r1, upper: height - 1 - r0 }))
        .collect()
}

#[derive(Debug, thiserror::Error)]
pub enum PngError {
    #[error("cannot encode PNG: {0}")]
    Encode(#[source] image::ImageError),
    #[error("cannot write {}: {source}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// The labelled (`labelled = true`) or plain image as PNG bytes.
pub fn png_bytes(obs: &Observation, labelled: bool) -> Result<Vec<u8>, PngError> {
    use image::ImageEncoder;
    let pixels = if labelled { &obs.labelled } else { &obs.rgb };
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(pixels, obs.width, obs.height, image::ExtendedColorType::Rgb8)
        .map_err(PngError::Encode)?;
    Ok(out)
}

/// Writes the labelled or plain image of `obs` to `path` as PNG.
pub fn save_png(obs: &Observation, labelled: bool, path: &Path) -> Result<(), PngError> {
    let bytes = png_bytes(obs, labelled)?;
    std::fs::write(path, bytes).map_err(|source| PngError::Write { path: path.to_path_buf(), source })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boxes_use_a_bottom_left_origin() {
        let (w, h) = (4u32, 3u32);
        // Object 0 (mask value 1) covers column 1 of rows 0 and 1.
        let mask = vec![0, 1, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0];
        let b = mask_boxes(&mask, w, h, 2);
        assert_eq!(b[0], Some(BBox { left: 1, right: 1, lower: 1, upper: 2 }));
        assert_eq!(b[1], None);
    }

    #[test]
    fn a_png_that_cannot_be_written_names_its_path() {
        let obs = Observation {
            width: 2,
            height: 1,
            rgb: vec![0; 6],
            labelled: vec![255; 6],
            mask: vec![0; 2],
            bboxes: Vec::new(),
            coverage: Vec::new(),
        };
        assert!(png_bytes(&obs, true).unwrap().starts_with(b"\x89PNG"));
        let path = Path::new("/nonexistent-vispred-dir/frame.png");
        let e = save_png(&obs, false, path).unwrap_err();
        assert!(matches!(&e, PngError::Write { path: p, .. } if p == path), "{e:?}");
        assert!(e.to_string().starts_with("cannot write /nonexistent-vispred-dir/frame.png: "), "{e}");
        assert!(std::error::Error::source(&e).is_some_and(|s| s.is::<std::io::Error>()));
    }
}
