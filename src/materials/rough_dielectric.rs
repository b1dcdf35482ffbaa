//! The rough dielectric interface (frosted glass, diffusers): GGX microfacets on an interface
//! of index `ior` inside and `ior_outside` on the side the geometric normal points to,
//! reflecting and transmitting by the Fresnel term of each microfacet (Walter et al. 2007,
//! "Microfacet models for refraction through rough surfaces", with visible-normal sampling).
//!
//! With `η` the relative index of the side `wi` lies in over that of `wo` (1 for reflection)
//! and the generalised half vector `h ∝ η wi + wo`:
//! reflection `f = D G F / (4 |cos θo cos θi|)`; transmission
//! `f = D G (1 − F) |wi·h| |wo·h| / (|cos θo cos θi| (wi·h + wo·h/η)²)`, divided by η² in
//! radiance mode. A dispersive index is the hero wavelength's for every lane (paths keep only
//! the hero once they reach such an interface).

use super::{
    BsdfSample, Ggx, LobeFlags, ShadingGeometry, TransportMode, fresnel_dielectric, reflect,
    refract,
};
use crate::spectral::{DenseSpectrum, SampledSpectrum, Wavelengths};
use crate::util::{Frame, Vec3};

#[derive(Clone, Debug)]
pub struct RoughDielectric {
    pub ggx: Ggx,
    pub ior: DenseSpectrum,
    pub dispersive: bool,
    pub ior_outside: f32,
    /// Beer–Lambert coefficient inside, per canonical world unit.
    pub absorption: Option<DenseSpectrum>,
}

/// Fresnel reflectance at a microfacet for `cos` measured from the side `wo` is on (negative:
/// from inside), `eta` the inside index over the outside one.
#[inline]
fn fresnel_signed(cos: f32, eta: f32) -> f32 {
    if cos < 0.0 {
        fresnel_dielectric(-cos, 1.0 / eta)
    } else {
        fresnel_dielectric(cos, eta)
    }
}

impl RoughDielectric {
    /// Inside over outside index at the hero wavelength.
    #[inline]
    fn eta(&self, lambda: f32) -> f32 {
        self.ior.eval(lambda) / self.ior_outside
    }

    /// Local directions (z = shading normal, pointing outside), if the shading and geometric
    /// normals put each direction on the same side.
    #[inline]
    fn local(wo: Vec3, wi: Vec3, g: &ShadingGeometry) -> Option<(Vec3, Vec3)> {
        let frame = Frame::from_normal(g.ns);
        let (lo, li) = (frame.to_local(wo), frame.to_local(wi));
        let agrees = |l: Vec3, w: Vec3| l.z * w.dot(g.ng) > 0.0;
        (agrees(lo, wo) && agrees(li, wi)).then_some((lo, li))
    }

    /// The generalised half vector (upper hemisphere) and η of `wi`'s side over `wo`'s, or
    /// `None` where the pair has no microfacet (back-facing, or degenerate).
    #[inline]
    fn half_vector(lo: Vec3, li: Vec3, eta: f32) -> Option<(Vec3, f32)> {
        if lo.z == 0.0 || li.z == 0.0 {
            return None;
        }
        let reflect = lo.z * li.z > 0.0;
        let etap = if reflect {
            1.0
        } else if lo.z > 0.0 {
            eta
        } else {
            1.0 / eta
        };
        let mut wm = (li * etap + lo).normalize_or_zero();
        if wm == Vec3::ZERO {
            return None;
        }
        if wm.z < 0.0 {
            wm = -wm;
        }
        // Microfacets facing away from either direction contribute nothing.
        if wm.dot(li) * li.z < 0.0 || wm.dot(lo) * lo.z < 0.0 {
            return None;
        }
        Some((wm, etap))
    }

    #[inline]
    pub fn eval(
        &self,
        wo: Vec3,
        wi: Vec3,
        g: &ShadingGeometry,
        wl: &Wavelengths,
        mode: TransportMode,
    ) -> SampledSpectrum {
        let Some((lo, li)) = Self::local(wo, wi, g) else {
            return SampledSpectrum::ZERO;
        };
        let eta = self.eta(wl.lambda[0]);
        let Some((wm, etap)) = Self::half_vector(lo, li, eta) else {
            return SampledSpectrum::ZERO;
        };
        let fr = fresnel_signed(lo.dot(wm), eta);
        let (d, gg) = (self.ggx.d(wm), self.ggx.g(lo, li));
        if etap == 1.0 && lo.z * li.z > 0.0 {
            return SampledSpectrum::splat(d * gg * fr / (4.0 * lo.z * li.z).abs());
        }
        let denom = (li.dot(wm) + lo.dot(wm) / etap).powi(2) * li.z * lo.z;
        let mut ft = d * (1.0 - fr) * gg * (li.dot(wm) * lo.dot(wm) / denom).abs();
        if mode == TransportMode::Radiance {
            ft /= etap * etap;
        }
        SampledSpectrum::splat(ft)
    }

    /// Density of [`Self::sample`] picking `wi`, with the index at the hero wavelength of `wl`
    /// (550 nm without one).
    #[inline]
    pub fn pdf(&self, wo: Vec3, wi: Vec3, g: &ShadingGeometry, wl: Option<&Wavelengths>) -> f32 {
        let Some((lo, li)) = Self::local(wo, wi, g) else {
            return 0.0;
        };
        let eta = self.eta(wl.map_or(550.0, |w| w.lambda[0]));
        let Some((wm, etap)) = Self::half_vector(lo, li, eta) else {
            return 0.0;
        };
        let r = fresnel_signed(lo.dot(wm), eta);
        let visible = self.ggx.visible_pdf(lo, wm);
        if lo.z * li.z > 0.0 {
            visible / (4.0 * lo.dot(wm).abs()) * r
        } else {
            let denom = (li.dot(wm) + lo.dot(wm) / etap).powi(2);
            visible * li.dot(wm).abs() / denom * (1.0 - r)
        }
    }

    #[inline]
    pub fn sample(
        &self,
        wo: Vec3,
        g: &ShadingGeometry,
        wl: &mut Wavelengths,
        uc: f32,
        u: [f32; 2],
        mode: TransportMode,
    ) -> Option<BsdfSample> {
        if self.dispersive {
            wl.terminate_secondary();
        }
        let eta = self.eta(wl.lambda[0]);
        let frame = Frame::from_normal(g.ns);
        let lo = frame.to_local(wo);
        if lo.z == 0.0 || lo.z * wo.dot(g.ng) <= 0.0 {
            return None;
        }
        let wm = self.ggx.sample_visible(lo, u);
        let cos_om = lo.dot(wm);
        let r = fresnel_signed(cos_om, eta);
        let visible = self.ggx.visible_pdf(lo, wm);
        let (d, agrees) = (self.ggx.d(wm), |l: Vec3, w: Vec3| l.z * w.dot(g.ng) > 0.0);
        if uc < r {
            let li = reflect(lo, wm);
            let wi = frame.to_world(li);
            if li.z * lo.z <= 0.0 || !agrees(li, wi) {
                return None;
            }
            let f = d * self.ggx.g(lo, li) * r / (4.0 * lo.z * li.z).abs();
            return Some(BsdfSample {
                wi,
                f: SampledSpectrum::splat(f),
                pdf: visible / (4.0 * cos_om.abs()) * r,
                delta: false,
                lobe: LobeFlags::GLOSSY | LobeFlags::REFLECTION,
                eta: 1.0,
            });
        }
        let (n, etap) = if cos_om < 0.0 {
            (-wm, 1.0 / eta)
        } else {
            (wm, eta)
        };
        let li = refract(lo, n, etap)?;
        let wi = frame.to_world(li);
        if li.z * lo.z >= 0.0 || li.z == 0.0 || !agrees(li, wi) {
            return None;
        }
        let denom = (li.dot(wm) + cos_om / etap).powi(2);
        let t = 1.0 - r;
        let pdf = visible * li.dot(wm).abs() / denom * t;
        let mut ft =
            t * d * self.ggx.g(lo, li) * (li.dot(wm) * cos_om / (li.z * lo.z * denom)).abs();
        if mode == TransportMode::Radiance {
            ft /= etap * etap;
        }
        Some(BsdfSample {
            wi,
            f: SampledSpectrum::splat(ft),
            pdf,
            delta: false,
            lobe: LobeFlags::GLOSSY | LobeFlags::TRANSMISSION,
            eta: etap,
        })
    }
}
