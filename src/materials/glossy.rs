//! Glossy paint and plastics (and the MTL Phong rule): a Lambertian base plus a GGX lobe of
//! spectral weight ρ_s without Fresnel, `f = ρ_d/π + ρ_s·D G / (4 cos θo cos θi)`; two-sided.
//! One-sample MIS over the two lobes: the diffuse one is picked with a fixed probability, and
//! every sample carries the whole `f` over the mixture density.

use super::{
    BsdfSample, Ggx, LobeFlags, Reflectance, ShadingGeometry, facing, reflect, reflection_local,
};
use crate::spectral::{DenseSpectrum, SampledSpectrum, Wavelengths};
use crate::util::{Frame, Vec3};
use std::f32::consts::FRAC_1_PI;

#[derive(Clone, Debug)]
pub struct Glossy {
    pub diffuse: Reflectance,
    pub specular: DenseSpectrum,
    pub ggx: Ggx,
    /// Probability of sampling the GGX lobe.
    specular_probability: f32,
}

impl Glossy {
    pub fn new(diffuse: Reflectance, specular: DenseSpectrum, roughness: f32) -> Self {
        let (d, s) = (diffuse.max_value(), specular.max_value());
        let specular_probability = if s <= 0.0 {
            0.0
        } else if d <= 0.0 {
            1.0
        } else {
            (s / (s + d)).clamp(0.1, 0.9)
        };
        Self {
            diffuse,
            specular,
            ggx: Ggx::new(roughness),
            specular_probability,
        }
    }

    pub fn max_albedo(&self) -> f32 {
        (self.diffuse.max_value() + self.specular.max_value()).min(1.0)
    }

    /// `f` and the mixture density for local directions above the shading normal.
    #[inline]
    fn eval_local(
        &self,
        lo: Vec3,
        li: Vec3,
        uv: [f32; 2],
        wl: &Wavelengths,
    ) -> (SampledSpectrum, f32) {
        let p = self.specular_probability;
        let mut f = self.diffuse.sample(uv, wl) * FRAC_1_PI;
        let mut pdf = (1.0 - p) * li.z * FRAC_1_PI;
        let wm = (lo + li).normalize_or_zero();
        let cos_om = lo.dot(wm);
        if wm != Vec3::ZERO && cos_om > 0.0 {
            let d = self.ggx.d(wm);
            f += self.specular.sample(wl) * (d * self.ggx.g(lo, li) / (4.0 * lo.z * li.z));
            pdf += p * self.ggx.visible_pdf(lo, wm) / (4.0 * cos_om);
        }
        (f, pdf)
    }

    #[inline]
    pub fn eval(
        &self,
        wo: Vec3,
        wi: Vec3,
        g: &ShadingGeometry,
        wl: &Wavelengths,
    ) -> SampledSpectrum {
        match reflection_local(wo, wi, g) {
            Some((lo, li)) if lo.z > 0.0 && li.z > 0.0 => self.eval_local(lo, li, g.uv, wl).0,
            _ => SampledSpectrum::ZERO,
        }
    }

    #[inline]
    pub fn pdf(&self, wo: Vec3, wi: Vec3, g: &ShadingGeometry) -> f32 {
        let (ng, ns) = facing(wo, g);
        if wi.dot(ng) <= 0.0 || wo.dot(ns) <= 0.0 {
            return 0.0;
        }
        let frame = Frame::from_normal(ns);
        let (lo, li) = (frame.to_local(wo), frame.to_local(wi));
        if li.z <= 0.0 {
            return 0.0;
        }
        let p = self.specular_probability;
        let mut pdf = (1.0 - p) * li.z * FRAC_1_PI;
        let wm = (lo + li).normalize_or_zero();
        let cos_om = lo.dot(wm);
        if wm != Vec3::ZERO && cos_om > 0.0 {
            pdf += p * self.ggx.visible_pdf(lo, wm) / (4.0 * cos_om);
        }
        pdf
    }

    #[inline]
    pub fn sample(
        &self,
        wo: Vec3,
        g: &ShadingGeometry,
        wl: &Wavelengths,
        uc: f32,
        u: [f32; 2],
    ) -> Option<BsdfSample> {
        let (ng, ns) = facing(wo, g);
        if wo.dot(ns) <= 0.0 {
            return None;
        }
        let frame = Frame::from_normal(ns);
        let lo = frame.to_local(wo);
        let li = if uc < self.specular_probability {
            reflect(lo, self.ggx.sample_visible(lo, u))
        } else {
            crate::sampling::cosine_hemisphere(u)
        };
        if li.z <= 0.0 || lo.z <= 0.0 {
            return None;
        }
        let wi = frame.to_world(li);
        if wi.dot(ng) <= 0.0 {
            return None;
        }
        let (f, pdf) = self.eval_local(lo, li, g.uv, wl);
        if !(pdf > 0.0) {
            return None;
        }
        Some(BsdfSample {
            wi,
            f,
            pdf,
            delta: false,
            lobe: if uc < self.specular_probability {
                LobeFlags::GLOSSY | LobeFlags::REFLECTION
            } else {
                LobeFlags::DIFFUSE | LobeFlags::REFLECTION
            },
            eta: 1.0,
        })
    }
}
