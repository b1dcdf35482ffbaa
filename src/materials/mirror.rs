//! The ideal mirror: a delta lobe of spectral reflectance about the shading normal; two-sided.

use super::{BsdfSample, LobeFlags, ShadingGeometry, facing, reflect};
use crate::spectral::{DenseSpectrum, Wavelengths};
use crate::util::Vec3;

#[derive(Clone, Debug)]
pub struct Mirror {
    pub reflectance: DenseSpectrum,
}

impl Mirror {
    #[inline]
    pub fn sample(&self, wo: Vec3, g: &ShadingGeometry, wl: &Wavelengths) -> Option<BsdfSample> {
        let (ng, ns) = facing(wo, g);
        let wi = reflect(wo, ns);
        let cos = wi.dot(ns);
        if wi.dot(ng) <= 0.0 || cos <= 0.0 {
            return None;
        }
        Some(BsdfSample {
            wi,
            f: self.reflectance.sample(wl) / cos,
            pdf: 1.0,
            delta: true,
            lobe: LobeFlags::SPECULAR | LobeFlags::REFLECTION,
            eta: 1.0,
        })
    }
}
