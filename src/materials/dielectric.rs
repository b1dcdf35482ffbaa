//! The smooth dielectric interface: Fresnel-weighted delta reflection and refraction, with
//! dispersion (the hero wavelength's direction) and Beer–Lambert absorption inside.

use super::{
    BsdfSample, LobeFlags, ShadingGeometry, TransportMode, fresnel_dielectric, reflect, refract,
};
use crate::spectral::{DenseSpectrum, SampledSpectrum, Wavelengths};
use crate::util::Vec3;

#[derive(Clone, Debug)]
pub struct Dielectric {
    /// Index inside (the side the geometric normal points away from).
    pub ior: DenseSpectrum,
    pub dispersive: bool,
    pub ior_outside: f32,
    /// Beer–Lambert coefficient inside, per canonical world unit.
    pub absorption: Option<DenseSpectrum>,
}

impl Dielectric {
    #[inline]
    pub fn sample(
        &self,
        wo: Vec3,
        g: &ShadingGeometry,
        wl: &mut Wavelengths,
        uc: f32,
        mode: TransportMode,
    ) -> Option<BsdfSample> {
        if self.dispersive {
            wl.terminate_secondary();
        }
        let inside_ior = self.ior.eval(wl.lambda[0]);
        let entering = wo.dot(g.ng) > 0.0;
        let (eta_i, eta_t) = if entering {
            (self.ior_outside, inside_ior)
        } else {
            (inside_ior, self.ior_outside)
        };
        let eta = eta_t / eta_i;
        let n = if entering { g.ns } else { -g.ns };
        let ng_wo = if entering { g.ng } else { -g.ng };
        let cos_i = wo.dot(n);
        if cos_i <= 0.0 {
            return None;
        }
        let fr = fresnel_dielectric(cos_i, eta);
        if uc < fr {
            let wi = reflect(wo, n);
            let cos = wi.dot(n);
            if wi.dot(ng_wo) <= 0.0 || cos <= 0.0 {
                return None;
            }
            return Some(BsdfSample {
                wi,
                f: SampledSpectrum::splat(fr / cos),
                pdf: fr,
                delta: true,
                lobe: LobeFlags::SPECULAR | LobeFlags::REFLECTION,
                eta: 1.0,
            });
        }
        let wi = refract(wo, n, eta)?;
        let cos = -wi.dot(n);
        if wi.dot(ng_wo) >= 0.0 || cos <= 0.0 {
            return None;
        }
        let mut ft = (1.0 - fr) / cos;
        if mode == TransportMode::Radiance {
            ft /= eta * eta;
        }
        Some(BsdfSample {
            wi,
            f: SampledSpectrum::splat(ft),
            pdf: 1.0 - fr,
            delta: true,
            lobe: LobeFlags::SPECULAR | LobeFlags::TRANSMISSION,
            eta,
        })
    }
}
