//! Reflectance that may vary over a surface: one spectrum, or a texture of spectra (each texel
//! an RGB colour uplifted once, at load, to a smooth sigmoid spectrum) filtered bilinearly.

use crate::spectral::{
    DenseSpectrum, N_WAVELENGTHS, SampledSpectrum, Wavelengths, sigmoid_spectrum,
};
use std::sync::Arc;

/// A diffuse reflectance: uniform, or looked up at the hit's texture coordinates.
#[derive(Clone, Debug)]
pub enum Reflectance {
    Uniform(DenseSpectrum),
    /// A texture's reflectances times `scale`.
    Texture {
        texture: Arc<SpectralTexture>,
        scale: f32,
    },
}

impl Reflectance {
    /// The reflectance at texture coordinates `uv` and the wavelengths `wl`.
    #[inline]
    pub fn sample(&self, uv: [f32; 2], wl: &Wavelengths) -> SampledSpectrum {
        match self {
            Self::Uniform(s) => s.sample(wl),
            Self::Texture { texture, scale } => texture.sample(uv, wl) * *scale,
        }
    }

    /// Largest value at any wavelength and place.
    pub fn max_value(&self) -> f32 {
        match self {
            Self::Uniform(s) => s.max_value(),
            Self::Texture { texture, scale } => texture.max_value * scale,
        }
    }
}

/// Texels as sigmoid spectra (Jakob & Hanika 2019 coefficients), row 0 at the top of the
/// image. Texture coordinates repeat outside [0, 1); v points up the image (the OBJ
/// convention), so v = 1 is row 0.
#[derive(Clone, Debug)]
pub struct SpectralTexture {
    width: u32,
    height: u32,
    coeffs: Vec<[f32; 3]>,
    max_value: f32,
}

impl SpectralTexture {
    /// A texture of `width × height` texels given as sigmoid coefficients, row by row from the
    /// top. `None` if the sizes disagree or are zero.
    pub fn new(width: u32, height: u32, coeffs: Vec<[f32; 3]>) -> Option<Self> {
        if width == 0 || height == 0 || coeffs.len() != width as usize * height as usize {
            return None;
        }
        let max_value = coeffs
            .iter()
            .flat_map(|c| (0..=47).map(move |i| sigmoid_spectrum(c, 360.0 + 10.0 * i as f32)))
            .fold(0.0f32, f32::max);
        Some(Self {
            width,
            height,
            coeffs,
            max_value,
        })
    }

    pub fn width(&self) -> u32 {
        self.width
    }

    pub fn height(&self) -> u32 {
        self.height
    }

    /// The reflectance of texel (`x`, `y`) (row `y` from the top) at the wavelengths `wl`.
    #[inline]
    pub fn texel(&self, x: u32, y: u32, wl: &Wavelengths) -> SampledSpectrum {
        let c = &self.coeffs[y as usize * self.width as usize + x as usize];
        let mut s = [0.0; N_WAVELENGTHS];
        for (v, &l) in s.iter_mut().zip(&wl.lambda) {
            *v = sigmoid_spectrum(c, l);
        }
        SampledSpectrum(s)
    }

    /// Bilinear lookup at `uv`, texel centres at half-integer positions, repeating.
    #[inline]
    pub fn sample(&self, uv: [f32; 2], wl: &Wavelengths) -> SampledSpectrum {
        let (w, h) = (self.width as f32, self.height as f32);
        let x = uv[0] * w - 0.5;
        let y = (1.0 - uv[1]) * h - 0.5;
        let (fx, fy) = (x.floor(), y.floor());
        let (tx, ty) = (x - fx, y - fy);
        let wrap = |i: f32, n: u32| -> u32 {
            if !i.is_finite() {
                return 0;
            }
            (i as i64).rem_euclid(n as i64) as u32
        };
        let (x0, x1) = (wrap(fx, self.width), wrap(fx + 1.0, self.width));
        let (y0, y1) = (wrap(fy, self.height), wrap(fy + 1.0, self.height));
        let top = self.texel(x0, y0, wl) * (1.0 - tx) + self.texel(x1, y0, wl) * tx;
        let bottom = self.texel(x0, y1, wl) * (1.0 - tx) + self.texel(x1, y1, wl) * tx;
        top * (1.0 - ty) + bottom * ty
    }
}
