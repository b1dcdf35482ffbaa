//! Spectral transport: sampled wavelengths (hero sampling), spectra, CIE colorimetry, RGB uplift.
//!
//! Every spectral quantity a path carries is a [`SampledSpectrum`]: its values at the four
//! wavelengths of a [`Wavelengths`] set. Scene spectra are plain data ([`Spectrum`]) baked into
//! [`DenseSpectrum`] tables (1 nm over 360–830 nm) so evaluation on hot paths is one lerp.

mod cie;
mod conductors;
mod sampled;
mod spectrum;
mod tables;
mod uplift;

pub use cie::{
    CIE_Y_INTEGRAL, LUMINOUS_EFFICACY, REC709_LUMINANCE, XyzWeights, cie_xyz, luminance_of_rgb,
    rgb_to_xyz, spectrum_to_xyz, xyz_to_rgb,
};
pub use conductors::Metal;
pub use sampled::{LAMBDA_MAX, LAMBDA_MIN, N_WAVELENGTHS, SampledSpectrum, Wavelengths};
pub use spectrum::{DenseSpectrum, NamedIlluminant, Spectrum, sigmoid_spectrum};
pub use uplift::{
    UpliftError, rgb_illuminant_spectrum, rgb_reflectance_coefficients, rgb_reflectance_spectrum,
};
