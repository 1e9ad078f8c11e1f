//! Set-of-marks labels drawn from an object mask, the same way for every environment: the
//! built-in renderer and the environment protocol's client (an external world sends an image
//! and a mask, vispred labels it) both call [`Labeller::label`], so what a VLM is shown does not
//! depend on who rendered the frame. Also the objects' mask boxes ([`mask_boxes`]) and PNG
//! encoding and decoding of frames and masks ([`png`]).

mod label;
pub mod png;

pub use label::{Label, interior_point};

use ab_glyph::FontRef;
use vispred_core::{BBox, Coverage, Observation};

/// One object to label: its mask value (`ObjectId` + 1), the text drawn (its name) and how
/// many pixels to move the label down from the interior point (the reference shifts some
/// types' labels, e.g. a jug's by 40 px, so that they do not cover what matters).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Mark {
    pub mask_value: u16,
    pub text: String,
    pub offset: i32,
}

/// Holds the parsed label font, so each frame only rasterizes.
pub struct Labeller {
    font: FontRef<'static>,
}

impl Default for Labeller {
    fn default() -> Self {
        Self::new()
    }
}

impl Labeller {
    pub fn new() -> Self {
        // The font is compiled in; failing to parse it is a build defect, not an input error.
        let font = FontRef::try_from_slice(dejavu::sans::regular()).expect("embedded DejaVu Sans parses");
        Labeller { font }
    }

    /// The observation of a frame: `rgb` (row-major from the top row, 3 bytes a pixel) with
    /// `marks` drawn on a copy of it, `mask` (0 for no object, else `ObjectId` + 1), the boxes of
    /// the `n_objects` objects' masks and `coverage` (when empty: every object's visible pixels
    /// counted from the mask, nothing occluded). Returns the labels drawn beside it.
    ///
    /// `rgb` must hold `width * height * 3` bytes and `mask` `width * height` values; the
    /// protocol client checks both before it calls this.
    pub fn label(&self, frame: Frame, marks: &[Mark], n_objects: usize) -> (Observation, Vec<Label>) {
        let Frame { width, height, rgb, mask, coverage } = frame;
        let bboxes = mask_boxes(&mask, width, height, n_objects);
        let coverage = if coverage.is_empty() { visible_counts(&mask, n_objects) } else { coverage };
        // Callers pass exactly width × height RGB pixels (see above).
        let mut img = image::RgbImage::from_raw(width, height, rgb.clone()).expect("frame buffer size");
        let labels = label::draw_labels(&mut img, &mask, marks, &bboxes, &self.font);
        (Observation { width, height, rgb, labelled: img.into_raw(), mask, bboxes, coverage }, labels)
    }
}

/// A rendered frame before labelling.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
    pub mask: Vec<u16>,
    /// Per object; empty when the renderer did not compute it.
    pub coverage: Vec<Coverage>,
}

/// Per object, the pixels of its mask, with nothing taken to be occluded.
fn visible_counts(mask: &[u16], n_objects: usize) -> Vec<Coverage> {
    let mut out = vec![Coverage::default(); n_objects];
    for &m in mask {
        if let Some(c) = (m as usize).checked_sub(1).and_then(|i| out.get_mut(i)) {
            c.visible += 1;
        }
    }
    out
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
    fn a_frame_is_labelled_where_its_objects_are_and_counted_from_its_mask() {
        let (w, h) = (60u32, 40u32);
        let mut mask = vec![0u16; (w * h) as usize];
        for r in 10..30 {
            for c in 5..45 {
                mask[(r * w + c) as usize] = 1;
            }
        }
        let frame = Frame { width: w, height: h, rgb: vec![200; (w * h * 3) as usize], mask, coverage: Vec::new() };
        let marks = [
            Mark { mask_value: 1, text: "box0".into(), offset: 0 },
            Mark { mask_value: 2, text: "gone".into(), offset: 0 },
        ];
        let (obs, labels) = Labeller::new().label(frame, &marks, 2);
        assert_eq!(labels.len(), 1, "an object not in view gets no label");
        assert_eq!(labels[0].text, "box0");
        assert_ne!(obs.labelled, obs.rgb, "the label is drawn on the copy");
        assert_eq!(obs.coverage[0], Coverage { visible: 800, unoccluded: 0 });
        assert_eq!(obs.bboxes[0], Some(BBox { left: 5, right: 44, lower: 10, upper: 29 }));
        assert_eq!(obs.bboxes[1], None);
    }
}
