//! The rough conductor: GGX microfacets with a metal's Fresnel reflectance (an angle-free
//! spectrum, or the exact equations for a complex index), two-sided; below
//! [`SMOOTH_ALPHA`] a delta mirror with the same Fresnel term.
//!
//! `f = D(h) G(wo, wi) F(wo·h) / (4 cos θo cos θi)`, sampled by the normals visible from
//! `wo`, so the throughput weight of a sample is `F·G/G1(wo)` ≤ F.

use super::{
    BsdfSample, Ggx, LobeFlags, SMOOTH_ALPHA, ShadingGeometry, facing, fresnel_conductor, reflect,
    reflection_local,
};
use crate::spectral::{DenseSpectrum, N_WAVELENGTHS, SampledSpectrum, Wavelengths};
use crate::util::{Frame, Vec3};

/// A conductor's Fresnel term.
#[derive(Clone, Debug)]
pub enum ConductorReflectance {
    Reflectance(DenseSpectrum),
    Index {
        eta: DenseSpectrum,
        k: DenseSpectrum,
    },
}

#[derive(Clone, Debug)]
pub struct RoughConductor {
    ggx: Ggx,
    smooth: bool,
    fresnel: ConductorReflectance,
}

impl RoughConductor {
    pub fn new(roughness: f32, fresnel: ConductorReflectance) -> Self {
        Self {
            ggx: Ggx::new(roughness),
            smooth: roughness < SMOOTH_ALPHA,
            fresnel,
        }
    }

    pub fn flags(&self) -> LobeFlags {
        if self.smooth {
            LobeFlags::SPECULAR | LobeFlags::REFLECTION
        } else {
            LobeFlags::GLOSSY | LobeFlags::REFLECTION
        }
    }

    /// α, or `None` when the lobe is a delta.
    pub fn roughness(&self) -> Option<f32> {
        (!self.smooth).then_some(self.ggx.alpha())
    }

    /// Largest Fresnel reflectance at any wavelength (at grazing incidence every conductor
    /// reflects everything).
    pub fn max_reflectance(&self) -> f32 {
        match &self.fresnel {
            ConductorReflectance::Reflectance(r) => r.max_value(),
            ConductorReflectance::Index { .. } => 1.0,
        }
    }

    /// Fresnel reflectance at `cos` (the angle to the microfacet normal) per wavelength.
    #[inline]
    pub fn fresnel(&self, cos: f32, wl: &Wavelengths) -> SampledSpectrum {
        match &self.fresnel {
            ConductorReflectance::Reflectance(r) => r.sample(wl),
            ConductorReflectance::Index { eta, k } => {
                let mut f = [0.0; N_WAVELENGTHS];
                for (v, &l) in f.iter_mut().zip(&wl.lambda) {
                    *v = fresnel_conductor(cos, eta.eval(l), k.eval(l));
                }
                SampledSpectrum(f)
            }
        }
    }

    /// The local directions on the side of `wo` (z = shading normal), if both lie above
    /// both normals.
    #[inline]
    pub fn eval(
        &self,
        wo: Vec3,
        wi: Vec3,
        g: &ShadingGeometry,
        wl: &Wavelengths,
    ) -> SampledSpectrum {
        if self.smooth {
            return SampledSpectrum::ZERO;
        }
        let Some((lo, li)) = reflection_local(wo, wi, g) else {
            return SampledSpectrum::ZERO;
        };
        let wm = (lo + li).normalize_or_zero();
        if wm == Vec3::ZERO || lo.z <= 0.0 || li.z <= 0.0 {
            return SampledSpectrum::ZERO;
        }
        let d_g = self.ggx.d(wm) * self.ggx.g(lo, li) / (4.0 * lo.z * li.z);
        self.fresnel(lo.dot(wm), wl) * d_g
    }

    #[inline]
    pub fn pdf(&self, wo: Vec3, wi: Vec3, g: &ShadingGeometry) -> f32 {
        if self.smooth {
            return 0.0;
        }
        let Some((lo, li)) = reflection_local(wo, wi, g) else {
            return 0.0;
        };
        let wm = (lo + li).normalize_or_zero();
        let cos_om = lo.dot(wm);
        if wm == Vec3::ZERO || cos_om <= 0.0 {
            return 0.0;
        }
        self.ggx.visible_pdf(lo, wm) / (4.0 * cos_om)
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
        if self.smooth {
            let wi = reflect(wo, ns);
            let cos = wi.dot(ns);
            if wi.dot(ng) <= 0.0 || cos <= 0.0 {
                return None;
            }
            return Some(BsdfSample {
                wi,
                f: self.fresnel(cos, wl) / cos,
                pdf: 1.0,
                delta: true,
                lobe: LobeFlags::SPECULAR | LobeFlags::REFLECTION,
                eta: 1.0,
            });
        }
        let frame = Frame::from_normal(ns);
        let lo = frame.to_local(wo);
        let wm = self.ggx.sample_visible(lo, u);
        let li = reflect(lo, wm);
        let cos_om = lo.dot(wm);
        if li.z <= 0.0 || cos_om <= 0.0 {
            return None;
        }
        let wi = frame.to_world(li);
        if wi.dot(ng) <= 0.0 {
            return None;
        }
        let pdf = self.ggx.visible_pdf(lo, wm) / (4.0 * cos_om);
        let d_g = self.ggx.d(wm) * self.ggx.g(lo, li) / (4.0 * lo.z * li.z);
        Some(BsdfSample {
            wi,
            f: self.fresnel(cos_om, wl) * d_g,
            pdf,
            delta: false,
            lobe: LobeFlags::GLOSSY | LobeFlags::REFLECTION,
            eta: 1.0,
        })
    }
}
