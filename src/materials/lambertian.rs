//! The Lambertian BSDF: `ρ/π`, two-sided, never transmitting; cosine-weighted sampling.

use super::{BsdfSample, LobeFlags, Reflectance, ShadingGeometry, facing};
use crate::spectral::{SampledSpectrum, Wavelengths};
use crate::util::{Frame, Vec3};
use std::f32::consts::FRAC_1_PI;

#[derive(Clone, Debug)]
pub struct Lambertian {
    pub reflectance: Reflectance,
}

impl Lambertian {
    #[inline]
    pub fn eval(
        &self,
        wo: Vec3,
        wi: Vec3,
        g: &ShadingGeometry,
        wl: &Wavelengths,
    ) -> SampledSpectrum {
        let (ng, ns) = facing(wo, g);
        // Both directions must lie on the side `wo` came from, by both normals: the
        // geometric test stops light leaking through, the shading one keeps cos > 0.
        if wi.dot(ng) <= 0.0 || wi.dot(ns) <= 0.0 || wo.dot(ns) <= 0.0 {
            return SampledSpectrum::ZERO;
        }
        self.reflectance.sample(g.uv, wl) * FRAC_1_PI
    }

    #[inline]
    pub fn pdf(&self, wo: Vec3, wi: Vec3, g: &ShadingGeometry) -> f32 {
        let (ng, ns) = facing(wo, g);
        if wi.dot(ng) <= 0.0 || wo.dot(ns) <= 0.0 {
            return 0.0;
        }
        wi.dot(ns).max(0.0) * FRAC_1_PI
    }

    #[inline]
    pub fn sample(
        &self,
        wo: Vec3,
        g: &ShadingGeometry,
        wl: &Wavelengths,
        u: [f32; 2],
    ) -> Option<BsdfSample> {
        let (ng, ns) = facing(wo, g);
        if wo.dot(ns) <= 0.0 {
            return None;
        }
        let local = crate::sampling::cosine_hemisphere(u);
        let wi = Frame::from_normal(ns).to_world(local);
        if wi.dot(ng) <= 0.0 || local.z <= 0.0 {
            return None;
        }
        Some(BsdfSample {
            wi,
            f: self.reflectance.sample(g.uv, wl) * FRAC_1_PI,
            pdf: local.z * FRAC_1_PI,
            delta: false,
            lobe: LobeFlags::DIFFUSE | LobeFlags::REFLECTION,
            eta: 1.0,
        })
    }
}
