//! PNG in and out: frames as vispred writes them (`vispred render`, model pages, VLM
//! prompts), and the images and masks an external environment sends.

use std::path::{Path, PathBuf};

use image::ImageEncoder;
use vispred_core::Observation;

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
    #[error("not a PNG image: {0}")]
    Decode(#[source] image::ImageError),
    #[error("{0}")]
    Shape(String),
}

/// The labelled (`labelled = true`) or plain image of `obs` as PNG bytes.
pub fn png_bytes(obs: &Observation, labelled: bool) -> Result<Vec<u8>, PngError> {
    let pixels = if labelled { &obs.labelled } else { &obs.rgb };
    encode_rgb(pixels, obs.width, obs.height)
}

/// RGB pixels (3 bytes each, from the top row) as PNG bytes.
pub fn encode_rgb(pixels: &[u8], width: u32, height: u32) -> Result<Vec<u8>, PngError> {
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(pixels, width, height, image::ExtendedColorType::Rgb8)
        .map_err(PngError::Encode)?;
    Ok(out)
}

/// As [`encode_rgb`], compressed for speed rather than size (frames sent between processes).
pub fn encode_rgb_fast(pixels: &[u8], width: u32, height: u32) -> Result<Vec<u8>, PngError> {
    let mut out = Vec::new();
    fast_encoder(&mut out)
        .write_image(pixels, width, height, image::ExtendedColorType::Rgb8)
        .map_err(PngError::Encode)?;
    Ok(out)
}

fn fast_encoder(out: &mut Vec<u8>) -> image::codecs::png::PngEncoder<&mut Vec<u8>> {
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    PngEncoder::new_with_quality(out, CompressionType::Fast, FilterType::Sub)
}

/// A mask (one value per pixel, from the top row) as a 16-bit grayscale PNG.
pub fn encode_mask(mask: &[u16], width: u32, height: u32) -> Result<Vec<u8>, PngError> {
    // `write_image` takes 16-bit samples in native byte order (PNG stores them big-endian).
    let bytes: Vec<u8> = mask.iter().flat_map(|v| v.to_ne_bytes()).collect();
    let mut out = Vec::new();
    fast_encoder(&mut out)
        .write_image(&bytes, width, height, image::ExtendedColorType::L16)
        .map_err(PngError::Encode)?;
    Ok(out)
}

/// Writes the labelled or plain image of `obs` to `path` as PNG.
pub fn save_png(obs: &Observation, labelled: bool, path: &Path) -> Result<(), PngError> {
    let bytes = png_bytes(obs, labelled)?;
    std::fs::write(path, bytes).map_err(|source| PngError::Write { path: path.to_path_buf(), source })
}

/// Decoding refuses images larger than this many pixels (a 4K frame is 8.3 M).
pub const MAX_PIXELS: u64 = 16 << 20;

fn decode(bytes: &[u8]) -> Result<image::DynamicImage, PngError> {
    let mut reader = image::ImageReader::with_format(std::io::Cursor::new(bytes), image::ImageFormat::Png);
    let mut limits = image::Limits::default();
    limits.max_alloc = Some(MAX_PIXELS * 8);
    reader.limits(limits);
    let img = reader.decode().map_err(PngError::Decode)?;
    if u64::from(img.width()) * u64::from(img.height()) > MAX_PIXELS {
        return Err(PngError::Shape(format!("{}×{} pixels is more than {MAX_PIXELS}", img.width(), img.height())));
    }
    Ok(img)
}

/// A PNG image as (width, height, RGB pixels); alpha is dropped, grayscale spread.
pub fn decode_rgb(bytes: &[u8]) -> Result<(u32, u32, Vec<u8>), PngError> {
    let img = decode(bytes)?;
    let (w, h) = (img.width(), img.height());
    Ok((w, h, img.into_rgb8().into_raw()))
}

/// A grayscale PNG (8 or 16 bits) as (width, height, one value per pixel).
pub fn decode_mask(bytes: &[u8]) -> Result<(u32, u32, Vec<u16>), PngError> {
    let img = decode(bytes)?;
    let (w, h) = (img.width(), img.height());
    let values = match img {
        image::DynamicImage::ImageLuma8(g) => g.into_raw().into_iter().map(u16::from).collect(),
        image::DynamicImage::ImageLuma16(g) => g.into_raw(),
        other => {
            return Err(PngError::Shape(format!(
                "a mask must be a grayscale PNG (8 or 16 bits), not {:?}",
                other.color()
            )));
        }
    };
    Ok((w, h, values))
}

#[cfg(test)]
mod tests {
    use super::*;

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

    #[test]
    fn frames_and_masks_round_trip_and_bad_bytes_are_refused() {
        let rgb: Vec<u8> = (0..2 * 3 * 3).map(|i| i as u8 * 7).collect();
        assert_eq!(decode_rgb(&encode_rgb(&rgb, 3, 2).unwrap()).unwrap(), (3, 2, rgb));
        let mask = vec![0u16, 1, 2, 300, 0, 65535];
        assert_eq!(decode_mask(&encode_mask(&mask, 3, 2).unwrap()).unwrap(), (3, 2, mask));
        assert!(matches!(decode_rgb(b"GIF89a"), Err(PngError::Decode(_))));
        let colour = encode_rgb(&[0; 3], 1, 1).unwrap();
        assert!(decode_mask(&colour).unwrap_err().to_string().contains("grayscale"));
    }
}
