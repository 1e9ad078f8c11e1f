//! Images for VLM requests: crops of a state's labelled image, captioned as the paper's
//! interpretation prompt shows them ("prev. state" / "curr. state" in red at the bottom
//! right), encoded as PNG.

use ab_glyph::{FontRef, PxScale};
use image::{ImageBuffer, Rgb, RgbImage};
use vispred_core::{BBox, Observation};

/// Why an observation could not be made into a request image.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    /// The labelled image's bytes do not match its width and height.
    #[error("the observation's labelled image has {bytes} bytes, expected {expected}")]
    Size { bytes: usize, expected: u64 },
    /// A crop was asked of an image without pixels.
    #[error("cannot crop an empty ({width}x{height}) image")]
    Empty { width: u32, height: u32 },
    #[error("PNG encoding failed: {0}")]
    Png(#[source] image::ImageError),
}

/// The labelled image of `obs`, cropped to `bbox` (bottom-left origin, as bbox features are)
/// or whole when `None`.
pub fn crop(obs: &Observation, bbox: Option<BBox>) -> Result<RgbImage, ImageError> {
    let (w, h) = (obs.width, obs.height);
    // In u64: a width and height from a hostile file could overflow u32.
    let expected = u64::from(w) * u64::from(h) * 3;
    let size = ImageError::Size { bytes: obs.labelled.len(), expected };
    if obs.labelled.len() as u64 != expected {
        return Err(size);
    }
    let full: RgbImage = ImageBuffer::from_raw(w, h, obs.labelled.clone()).ok_or(size)?;
    let Some(b) = bbox else { return Ok(full) };
    if w == 0 || h == 0 {
        return Err(ImageError::Empty { width: w, height: h });
    }
    let left = b.left.min(w - 1);
    let right = b.right.clamp(left, w - 1);
    let lower = b.lower.min(h - 1);
    let upper = b.upper.clamp(lower, h - 1);
    // Rows grow downwards in the image; boxes count up from the bottom.
    let top_row = h - 1 - upper;
    let bottom_row = h - 1 - lower;
    Ok(image::imageops::crop_imm(&full, left, top_row, right - left + 1, bottom_row - top_row + 1).to_image())
}

/// Writes `text` in red at the bottom right of `img` (font size max(h / 20, 30), shrunk to fit).
pub fn caption(img: &mut RgbImage, text: &str) {
    let font = FontRef::try_from_slice(dejavu::sans::regular()).expect("the embedded DejaVu font parses");
    let mut size = (img.height() as f32 / 20.0).max(30.0);
    loop {
        let (tw, th) = imageproc::drawing::text_size(PxScale::from(size), &font, text);
        if (tw + 8 <= img.width() && th + 8 <= img.height()) || size <= 8.0 {
            let x = img.width().saturating_sub(tw + 4) as i32;
            let y = img.height().saturating_sub(th + 4) as i32;
            imageproc::drawing::draw_text_mut(img, Rgb([230, 20, 20]), x, y, PxScale::from(size), &font, text);
            return;
        }
        size *= 0.8;
    }
}

/// `img` encoded as PNG.
pub fn png(img: &RgbImage) -> Result<Vec<u8>, ImageError> {
    let mut out = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png).map_err(ImageError::Png)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn observation(width: u32, height: u32) -> Observation {
        let labelled: Vec<u8> = (0..width * height).flat_map(|i| [i as u8, 0, 0]).collect();
        Observation {
            width,
            height,
            rgb: labelled.clone(),
            labelled,
            mask: vec![0; (width * height) as usize],
            bboxes: Vec::new(),
            coverage: Vec::new(),
        }
    }

    #[test]
    fn crops_count_rows_from_the_bottom() {
        let obs = observation(4, 3);
        // Columns 1-2 of the bottom two rows (image rows 1 and 2).
        let img = crop(&obs, Some(BBox { left: 1, right: 2, lower: 0, upper: 1 })).unwrap();
        assert_eq!(img.dimensions(), (2, 2));
        assert_eq!(img.get_pixel(0, 0)[0], 5);
        assert_eq!(img.get_pixel(1, 1)[0], 10);
        assert_eq!(crop(&obs, None).unwrap().dimensions(), (4, 3));
        assert!(png(&img).unwrap().starts_with(b"\x89PNG"));
    }

    #[test]
    fn a_crop_of_an_empty_image_is_an_error_not_a_panic() {
        let obs = observation(0, 3);
        let err = crop(&obs, Some(BBox { left: 0, right: 1, lower: 0, upper: 1 })).unwrap_err();
        assert!(matches!(err, ImageError::Empty { width: 0, height: 3 }), "{err}");
        assert_eq!(crop(&obs, None).unwrap().dimensions(), (0, 3));
    }

    #[test]
    fn an_image_whose_bytes_do_not_fit_its_size_is_refused() {
        let mut obs = observation(4, 3);
        obs.labelled.pop();
        let e = crop(&obs, None).unwrap_err();
        assert!(matches!(e, ImageError::Size { bytes: 35, expected: 36 }), "{e:?}");
        assert_eq!(e.to_string(), "the observation's labelled image has 35 bytes, expected 36");
    }
}
