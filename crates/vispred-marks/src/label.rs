//! Set-of-marks labels as the reference draws them (`label_all_objects`): each labelled object's
//! label at the pixel of its mask farthest from the mask's border (exact Euclidean distance
//! transform; the middle of ties in scan order), moved up 8 px and down by the object's offset,
//! as white text on a translucent black box whose top edge is at that point.

use ab_glyph::{FontRef, PxScale};
use imageproc::drawing::{draw_text_mut, text_size};

use vispred_core::BBox;

use crate::Mark;

/// Font size 14 pt at the reference figure's 100 dpi.
const FONT_PX: f32 = 19.0;
const PAD: i32 = 3;
const BOX_ALPHA: f32 = 0.8;
const RAISE: i32 = 8;

/// A label as drawn.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Label {
    /// The mask value it labels (`ObjectId` + 1).
    pub mask_value: u16,
    pub text: String,
    /// The most interior pixel of the mask, (column, row): what the label marks.
    pub anchor: (u32, u32),
    /// The drawn box: left, top, width, height in pixels (clipped to the image).
    pub rect: (u32, u32, u32, u32),
}

/// The pixel of the `value` region of `mask` farthest from any other pixel (image borders count
/// as outside), `bbox` being that region's box in row/column terms: (min col, min row, max col,
/// max row).
pub fn interior_point(mask: &[u16], width: u32, value: u16, bbox: (u32, u32, u32, u32)) -> (u32, u32) {
    let (c0, r0, c1, r1) = bbox;
    // One ring of background around the box: the transform inside the ring equals the
    // transform over the padded whole image, since the ring separates the region from the rest.
    let (cw, ch) = ((c1 - c0 + 3) as usize, (r1 - r0 + 3) as usize);
    let mut f = vec![0.0f64; cw * ch];
    for r in 0..ch - 2 {
        let row = (r0 as usize + r) * width as usize;
        for c in 0..cw - 2 {
            if mask[row + c0 as usize + c] == value {
                f[(r + 1) * cw + c + 1] = f64::INFINITY;
            }
        }
    }
    squared_edt(&mut f, cw, ch);
    let best = f.iter().copied().fold(0.0f64, f64::max);
    let ties: Vec<usize> = (0..f.len()).filter(|&i| f[i] == best).collect();
    let i = ties[ties.len() / 2];
    ((i % cw) as u32 + c0 - 1, (i / cw) as u32 + r0 - 1)
}

/// Squared Euclidean distance to the nearest zero, in place (Felzenszwalb and Huttenlocher:
/// a 1-D lower envelope of parabolas over columns, then over rows). Exact on integers.
fn squared_edt(f: &mut [f64], w: usize, h: usize) {
    let n = w.max(h);
    let (mut line, mut out) = (vec![0.0; n], vec![0.0; n]);
    let (mut v, mut z) = (vec![0usize; n], vec![0.0f64; n + 1]);
    for c in 0..w {
        for r in 0..h {
            line[r] = f[r * w + c];
        }
        edt_1d(&line[..h], &mut out[..h], &mut v, &mut z);
        for r in 0..h {
            f[r * w + c] = out[r];
        }
    }
    for r in 0..h {
        line[..w].copy_from_slice(&f[r * w..(r + 1) * w]);
        edt_1d(&line[..w], &mut out[..w], &mut v, &mut z);
        f[r * w..(r + 1) * w].copy_from_slice(&out[..w]);
    }
}

fn edt_1d(f: &[f64], d: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    // Sites with infinite cost never form part of the envelope; a line without finite sites
    // stays infinite.
    let mut k: isize = -1;
    for q in 0..n {
        if !f[q].is_finite() {
            continue;
        }
        loop {
            if k < 0 {
                k = 0;
                v[0] = q;
                z[0] = f64::NEG_INFINITY;
                z[1] = f64::INFINITY;
                break;
            }
            let p = v[k as usize];
            let s = ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * (q as f64 - p as f64));
            if s <= z[k as usize] {
                k -= 1;
                continue;
            }
            k += 1;
            v[k as usize] = q;
            z[k as usize] = s;
            z[k as usize + 1] = f64::INFINITY;
            break;
        }
    }
    if k < 0 {
        d.fill(f64::INFINITY);
        return;
    }
    let mut j = 0usize;
    for (q, dq) in d.iter_mut().enumerate() {
        while z[j + 1] < q as f64 {
            j += 1;
        }
        let p = v[j];
        let dist = q as f64 - p as f64;
        *dq = dist * dist + f[p];
    }
}

/// Computes and draws every label onto `img` (the labelled copy); `boxes` holds each mask
/// value's box. A mark whose object is not in view draws nothing.
pub(crate) fn draw_labels(
    img: &mut image::RgbImage,
    mask: &[u16],
    marks: &[Mark],
    boxes: &[Option<BBox>],
    font: &FontRef<'_>,
) -> Vec<Label> {
    let (width, height) = img.dimensions();
    let mut labels = Vec::new();
    for m in marks {
        let Some(b) = (m.mask_value as usize).checked_sub(1).and_then(|i| boxes.get(i)).copied().flatten() else {
            continue;
        };
        let rows = (height - 1 - b.upper, height - 1 - b.lower);
        let anchor = interior_point(mask, width, m.mask_value, (b.left, rows.0, b.right, rows.1));
        let rect = draw_label(img, anchor, m.offset, &m.text, font);
        labels.push(Label { mask_value: m.mask_value, text: m.text.clone(), anchor, rect });
    }
    labels
}

fn draw_label(
    img: &mut image::RgbImage,
    anchor: (u32, u32),
    offset: i32,
    text: &str,
    font: &FontRef<'_>,
) -> (u32, u32, u32, u32) {
    let (width, height) = img.dimensions();
    let scale = PxScale::from(FONT_PX);
    let (tw, th) = text_size(scale, font, text);
    let (bw, bh) = (tw as i32 + 2 * PAD, th as i32 + 2 * PAD);
    let left = anchor.0 as i32 - bw / 2;
    let top = anchor.1 as i32 - RAISE + offset;
    let clip = |v: i32, hi: u32| v.clamp(0, hi as i32) as u32;
    let (x0, y0, x1, y1) = (clip(left, width), clip(top, height), clip(left + bw, width), clip(top + bh, height));
    for y in y0..y1 {
        for x in x0..x1 {
            for c in img.get_pixel_mut(x, y).0.iter_mut() {
                *c = ((1.0 - BOX_ALPHA) * f32::from(*c) + 0.5) as u8;
            }
        }
    }
    draw_text_mut(img, image::Rgb([255, 255, 255]), left + PAD, top + PAD - 1, scale, font, text);
    (x0, y0, x1 - x0, y1 - y0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interior_point_is_the_farthest_from_the_border() {
        // A 7x5 rectangle at columns 2..=8, rows 1..=5 of a 12x8 image: the centre row 3 has
        // three columns at distance 3 from the outside (columns 4, 5, 6); the middle tie wins.
        let (w, h) = (12u32, 8u32);
        let mut mask = vec![0u16; (w * h) as usize];
        for r in 1..=5 {
            for c in 2..=8 {
                mask[(r * w + c) as usize] = 4;
            }
        }
        assert_eq!(interior_point(&mask, w, 4, (2, 1, 8, 5)), (5, 3));
    }

    #[test]
    fn edge_of_image_counts_as_outside() {
        let (w, h) = (6u32, 6u32);
        let mask = vec![1u16; (w * h) as usize];
        let (c, r) = interior_point(&mask, w, 1, (0, 0, 5, 5));
        assert!((2..=3).contains(&c) && (2..=3).contains(&r));
    }

    #[test]
    fn one_dimensional_transform() {
        let f = [f64::INFINITY, 0.0, f64::INFINITY, f64::INFINITY, f64::INFINITY, 0.0];
        let mut d = [0.0; 6];
        let (mut v, mut z) = ([0usize; 6], [0.0; 7]);
        edt_1d(&f, &mut d, &mut v, &mut z);
        assert_eq!(d, [1.0, 0.0, 1.0, 4.0, 1.0, 0.0]);
    }
}
