//! Decoding a Player/Stage floorplan PNG into a [`Floorplan`] of wall pixels.

use image::ImageFormat;

use crate::sim::floorplan::{Floorplan, FloorplanError};

/// Why a floorplan PNG could not be turned into wall pixels.
#[derive(Debug, thiserror::Error)]
pub enum BitmapError {
    /// The bytes are not a PNG the `image` crate can decode.
    #[error("not a decodable PNG: {0}")]
    Decode(#[from] image::ImageError),
    /// The decoded pixels did not fit the floorplan (a bug in the decoder, not the file).
    #[error(transparent)]
    Floorplan(#[from] FloorplanError),
}

/// Decodes PNG bytes into a floorplan: each pixel is reduced to grey (Rec. 709
/// weights, as the `image` crate does) and alpha, then judged by
/// [`crate::sim::floorplan::is_wall_pixel`].
pub fn decode_png_floorplan(png_bytes: &[u8]) -> Result<Floorplan, BitmapError> {
    let image = image::load_from_memory_with_format(png_bytes, ImageFormat::Png)?;
    let has_alpha = image.color().has_alpha();
    let luma_alpha = image.to_luma_alpha8();
    let width_px = luma_alpha.width() as usize;
    let height_px = luma_alpha.height() as usize;
    // The buffer interleaves grey and alpha; split them into the two planes
    // `Floorplan::from_luma` takes. Its rows already run top to bottom.
    let interleaved = luma_alpha.into_raw();
    let luma: Vec<u8> = interleaved.iter().step_by(2).copied().collect();
    let alpha: Vec<u8> = interleaved.iter().skip(1).step_by(2).copied().collect();
    let floorplan = Floorplan::from_luma(
        width_px,
        height_px,
        &luma,
        if has_alpha { Some(&alpha) } else { None },
    )?;
    Ok(floorplan)
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::{GrayImage, Luma, Rgba, RgbaImage};
    use std::io::Cursor;

    fn encode_png(image: impl Into<image::DynamicImage>) -> Vec<u8> {
        let mut bytes = Cursor::new(Vec::new());
        image
            .into()
            .write_to(&mut bytes, ImageFormat::Png)
            .expect("encode png in memory");
        bytes.into_inner()
    }

    #[test]
    fn grey_png_keeps_rows_top_to_bottom() {
        // 2 x 2: top-left black, bottom-right mid-grey 100 (darker than 50%).
        let mut image = GrayImage::from_pixel(2, 2, Luma([255]));
        image.put_pixel(0, 0, Luma([0]));
        image.put_pixel(1, 1, Luma([100]));
        let floorplan = decode_png_floorplan(&encode_png(image)).expect("valid png");
        assert_eq!((floorplan.width_px, floorplan.height_px), (2, 2));
        assert_eq!(floorplan.dark, vec![true, false, false, true]);
    }

    #[test]
    fn transparent_pixels_are_free_floor() {
        // Black but fully transparent is free; black and opaque is a wall; a light
        // red (luma about 0.2126 * 255 + 0.7152 * 200 + 0.0722 * 200 = 212) is free.
        let mut image = RgbaImage::from_pixel(3, 1, Rgba([0, 0, 0, 0]));
        image.put_pixel(1, 0, Rgba([0, 0, 0, 255]));
        image.put_pixel(2, 0, Rgba([255, 200, 200, 255]));
        let floorplan = decode_png_floorplan(&encode_png(image)).expect("valid png");
        assert_eq!(floorplan.dark, vec![false, true, false]);
    }

    #[test]
    fn rejects_bytes_that_are_not_a_png() {
        assert!(matches!(
            decode_png_floorplan(b"not a png at all"),
            Err(BitmapError::Decode(_))
        ));
    }
}
