//! CIE 1931 colorimetry: matching functions, XYZ ↔ linear Rec.709, per-wavelength colour weights.

use super::sampled::{N_WAVELENGTHS, SampledSpectrum, Wavelengths};
use super::tables::{CIE_X, CIE_Y, CIE_Z, CMF_SAMPLES, CMF_START_NM};

/// ∫ ȳ(λ) dλ over 360–830 nm at 1 nm: dividing by it makes a constant spectrum of 1 have Y = 1
/// (the normalisation of the Cornell reference, Mitsuba's spectral film and pbrt-v4).
pub const CIE_Y_INTEGRAL: f32 = 106.856_895;

/// lm/W at 555 nm: luminance in cd/m² is `LUMINOUS_EFFICACY · ∫ L ȳ dλ` for L in W·m⁻²·sr⁻¹·nm⁻¹.
pub const LUMINOUS_EFFICACY: f32 = 683.002;

/// The matching functions at `lambda` (nm), linearly interpolated; zero outside 360–830 nm.
#[inline]
pub fn cie_xyz(lambda: f32) -> [f32; 3] {
    let x = lambda - CMF_START_NM;
    if !(0.0..=(CMF_SAMPLES - 1) as f32).contains(&x) {
        return [0.0; 3];
    }
    let i = (x as usize).min(CMF_SAMPLES - 2);
    let t = x - i as f32;
    let lerp = |tab: &[f32; CMF_SAMPLES]| tab[i] + t * (tab[i + 1] - tab[i]);
    [lerp(&CIE_X), lerp(&CIE_Y), lerp(&CIE_Z)]
}

/// XYZ → linear Rec.709 (sRGB primaries, D65 white), derived from the primaries' chromaticities.
const XYZ_TO_RGB: [[f32; 3]; 3] = [
    [3.240_97, -1.537_383, -0.498_611],
    [-0.969_244, 1.875_968, 0.041_555],
    [0.055_630, -0.203_977, 1.056_972],
];

/// Linear Rec.709 → XYZ.
const RGB_TO_XYZ: [[f32; 3]; 3] = [
    [0.412_391, 0.357_584, 0.180_481],
    [0.212_639, 0.715_169, 0.072_192],
    [0.019_331, 0.119_195, 0.950_532],
];

#[inline]
fn mat3(m: &[[f32; 3]; 3], v: [f32; 3]) -> [f32; 3] {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}

#[inline]
pub fn xyz_to_rgb(xyz: [f32; 3]) -> [f32; 3] {
    mat3(&XYZ_TO_RGB, xyz)
}

#[inline]
pub fn rgb_to_xyz(rgb: [f32; 3]) -> [f32; 3] {
    mat3(&RGB_TO_XYZ, rgb)
}

/// The weights of R, G and B in [`luminance_of_rgb`].
pub const REC709_LUMINANCE: [f32; 3] = RGB_TO_XYZ[1];

/// Relative luminance Y of a linear Rec.709 colour.
#[inline]
pub fn luminance_of_rgb(rgb: [f32; 3]) -> f32 {
    RGB_TO_XYZ[1][0] * rgb[0] + RGB_TO_XYZ[1][1] * rgb[1] + RGB_TO_XYZ[1][2] * rgb[2]
}

/// XYZ of a spectral function, integrated at 1 nm over 360–830 nm and normalised by ∫ȳ.
pub fn spectrum_to_xyz(f: impl Fn(f32) -> f32) -> [f32; 3] {
    let mut xyz = [0.0f64; 3];
    for i in 0..CMF_SAMPLES {
        let v = f(CMF_START_NM + i as f32) as f64;
        xyz[0] += v * CIE_X[i] as f64;
        xyz[1] += v * CIE_Y[i] as f64;
        xyz[2] += v * CIE_Z[i] as f64;
    }
    xyz.map(|c| (c / CIE_Y_INTEGRAL as f64) as f32)
}

/// The linear map from a [`SampledSpectrum`] at a fixed wavelength set to its Monte Carlo colour
/// estimate: `Σᵢ L(λᵢ) c̄(λᵢ) / (N pdf(λᵢ) ∫ȳ)`. A phase computes it once for all its paths.
#[derive(Clone, Copy, Debug)]
pub struct XyzWeights {
    rgb: [[f32; N_WAVELENGTHS]; 3],
}

impl XyzWeights {
    pub fn new(wavelengths: &Wavelengths) -> Self {
        let mut rgb = [[0.0; N_WAVELENGTHS]; 3];
        for (i, (&lambda, &pdf)) in wavelengths.lambda.iter().zip(&wavelengths.pdf).enumerate() {
            if pdf <= 0.0 {
                continue;
            }
            let scale = 1.0 / (N_WAVELENGTHS as f32 * pdf * CIE_Y_INTEGRAL);
            let c = xyz_to_rgb(cie_xyz(lambda).map(|v| v * scale));
            for (row, value) in rgb.iter_mut().zip(c) {
                row[i] = value;
            }
        }
        Self { rgb }
    }

    /// Linear Rec.709 estimate of `s`.
    #[inline]
    pub fn rgb(&self, s: &SampledSpectrum) -> [f32; 3] {
        let dot = |w: &[f32; N_WAVELENGTHS]| {
            w[0] * s.0[0] + w[1] * s.0[1] + w[2] * s.0[2] + w[3] * s.0[3]
        };
        [dot(&self.rgb[0]), dot(&self.rgb[1]), dot(&self.rgb[2])]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spectral::{DenseSpectrum, NamedIlluminant, Spectrum};

    #[test]
    fn cmf_integrals_match_the_cie_normalisation() {
        let y: f64 = CIE_Y.iter().map(|&v| v as f64).sum();
        let x: f64 = CIE_X.iter().map(|&v| v as f64).sum();
        let z: f64 = CIE_Z.iter().map(|&v| v as f64).sum();
        assert!((y - CIE_Y_INTEGRAL as f64).abs() < 1e-3, "∫ȳ = {y}");
        // The equal-energy illuminant E has x = y = 1/3: the three integrals agree to < 0.1 %.
        assert!(
            (x / y - 1.0).abs() < 1e-3 && (z / y - 1.0).abs() < 2e-3,
            "{x} {y} {z}"
        );
    }

    #[test]
    fn d65_is_the_rec709_white() {
        let d65 = DenseSpectrum::bake(&Spectrum::Illuminant(NamedIlluminant::D65));
        let xyz = spectrum_to_xyz(|l| d65.eval(l));
        let (x, y) = (
            xyz[0] / (xyz[0] + xyz[1] + xyz[2]),
            xyz[1] / (xyz[0] + xyz[1] + xyz[2]),
        );
        assert!(
            (x - 0.3127).abs() < 2e-4 && (y - 0.3290).abs() < 2e-4,
            "D65 xy = {x} {y}"
        );
        let rgb = xyz_to_rgb(xyz.map(|v| v / xyz[1]));
        for c in rgb {
            assert!((c - 1.0).abs() < 2e-3, "{rgb:?}");
        }
    }

    #[test]
    fn rgb_xyz_matrices_are_inverse() {
        let v = [0.3, 0.7, 0.1];
        let back = xyz_to_rgb(rgb_to_xyz(v));
        for i in 0..3 {
            assert!((back[i] - v[i]).abs() < 1e-5);
        }
        assert!((luminance_of_rgb([1.0, 1.0, 1.0]) - 1.0).abs() < 1e-5);
    }

    #[test]
    fn sampled_colour_estimate_is_unbiased_for_a_constant_spectrum() {
        // E[weights·1] over the wavelength density must equal the XYZ→RGB of E (≈ white).
        let n = 20_000;
        let mut acc = [0.0f64; 3];
        for k in 0..n {
            let w = Wavelengths::sample_visible((k as f32 + 0.5) / n as f32);
            let c = XyzWeights::new(&w).rgb(&SampledSpectrum::ONE);
            for i in 0..3 {
                acc[i] += c[i] as f64 / n as f64;
            }
        }
        let exact = xyz_to_rgb(spectrum_to_xyz(|_| 1.0));
        for i in 0..3 {
            assert!(
                (acc[i] - exact[i] as f64).abs() < 2e-3,
                "{acc:?} vs {exact:?}"
            );
        }
    }
}
