//! Reflectance textures: PNG and JPEG files decoded by the `image` crate, each texel decoded
//! from sRGB to linear Rec.709 and uplifted once, at load, to a smooth sigmoid spectrum
//! (texels of one colour share one fit).

use super::desc::TextureDesc;
use super::source::{FileSource, display_name};
use crate::spectral::rgb_reflectance_coefficients;
use std::collections::HashMap;
use std::path::Path;

/// The sRGB transfer function undone: an 8-bit sRGB value as linear light in [0, 1].
pub fn srgb_to_linear(v: u8) -> f32 {
    let c = v as f32 / 255.0;
    if c <= 0.040_45 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// A texture of 8-bit sRGB texels (row-major RGB from the top row), uplifted per texel.
pub fn texture_from_srgb8(source: &str, width: u32, height: u32, rgb: &[u8]) -> TextureDesc {
    let mut fits: HashMap<[u8; 3], [f32; 3]> = HashMap::new();
    let mut max_linear = [0.0f32; 3];
    for t in rgb.chunks_exact(3) {
        for (m, &v) in max_linear.iter_mut().zip(t) {
            *m = m.max(srgb_to_linear(v));
        }
    }
    let coeffs = rgb
        .chunks_exact(3)
        .map(|t| {
            let key = [t[0], t[1], t[2]];
            *fits.entry(key).or_insert_with(|| {
                // Decoded sRGB lies in [0, 1], so the uplift cannot fail; black if it did.
                rgb_reflectance_coefficients(key.map(srgb_to_linear)).unwrap_or([
                    0.0,
                    0.0,
                    f32::NEG_INFINITY,
                ])
            })
        })
        .collect();
    TextureDesc {
        source: source.to_string(),
        width,
        height,
        coeffs,
        max_linear,
    }
}

/// Reads and decodes the image at `path` (PNG or JPEG; alpha is ignored) into a texture.
pub(super) fn load_texture(source: &dyn FileSource, path: &Path) -> Result<TextureDesc, String> {
    let name = display_name(path);
    let bytes = source
        .read(path)
        .map_err(|e| format!("texture {name} cannot be read: {e}"))?;
    let image = image::load_from_memory(&bytes)
        .map_err(|e| format!("texture {name} is not a readable PNG or JPEG image: {e}"))?
        .to_rgb8();
    let (width, height) = image.dimensions();
    if width == 0 || height == 0 {
        return Err(format!("texture {name} has no pixels"));
    }
    Ok(texture_from_srgb8(&name, width, height, image.as_raw()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_decoding_has_the_standard_end_points_and_knee() {
        assert_eq!(srgb_to_linear(0), 0.0);
        assert!((srgb_to_linear(255) - 1.0).abs() < 1e-6);
        // 188/255 ≈ 0.737 → 0.5 linear.
        assert!((srgb_to_linear(188) - 0.5029).abs() < 1e-3);
    }

    #[test]
    fn texels_of_one_colour_share_one_fit_and_greys_stay_grey() {
        let t = texture_from_srgb8("t", 2, 1, &[188, 188, 188, 255, 0, 0]);
        let grey = crate::spectral::sigmoid_spectrum(&t.coeffs[0], 500.0);
        assert!((grey - srgb_to_linear(188)).abs() < 1e-4, "{grey}");
        let red = &t.coeffs[1];
        assert!(
            crate::spectral::sigmoid_spectrum(red, 650.0)
                > crate::spectral::sigmoid_spectrum(red, 450.0) + 0.5
        );
    }
}
