//! Surface scattering: a closed set of BSDFs — Lambertian, mirror, smooth dielectric, rough
//! (GGX) conductor, rough dielectric, glossy (Lambertian + GGX lobe), black — each in its own
//! file, evaluated and sampled in radiance or importance (adjoint) transport mode.
//!
//! [`Material`] dispatches to them (the `match` in each method is the whole seam: a new BSDF
//! is a file, a variant and one arm per method). What the integrators ask of a material is in
//! its [`LobeFlags`] — whether it has diffuse, glossy or specular (delta) lobes, reflects or
//! transmits — never in its variant.

mod dielectric;
mod fresnel;
mod glossy;
mod lambertian;
mod microfacet;
mod mirror;
mod reflectance;
mod rough_conductor;
mod rough_dielectric;

pub use dielectric::Dielectric;
pub use fresnel::{fresnel_conductor, fresnel_dielectric, reflect, refract};
pub use glossy::Glossy;
pub use lambertian::Lambertian;
pub use microfacet::{Ggx, SMOOTH_ALPHA};
pub use mirror::Mirror;
pub use reflectance::{Reflectance, SpectralTexture};
pub use rough_conductor::RoughConductor;
pub use rough_dielectric::RoughDielectric;

use crate::scene::{ConductorFresnel, MaterialDesc, SurfaceDesc};
use crate::spectral::{DenseSpectrum, SampledSpectrum, Spectrum, Wavelengths};
use crate::util::Vec3;
use std::ops::BitOr;

/// Glossy lobes at least this rough (GGX α) store imphotons and gather light paths; narrower
/// ones are followed by camera paths to the next vertex, as pbrt-v4's SPPM follows glossy
/// lobes: a density estimate over a gather disc cannot resolve a lobe narrower than the
/// spread of directions the disc's light vertices arrive from, and its variance grows as
/// 1/α². Lobes with a diffuse part always gather.
pub const GATHER_MIN_ALPHA: f32 = 0.25;

/// Which quantity a path carries: radiance from the camera side, importance from the lights.
/// Refraction scales radiance by 1/η² but not importance (Veach 1997, §5.2).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TransportMode {
    Radiance,
    Importance,
}

/// The kinds of lobe a BSDF has (pbrt-v4's `BxDFFlags`): how it scatters (diffuse, glossy,
/// specular = Dirac delta) and where to (reflection, transmission).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct LobeFlags(u8);

impl LobeFlags {
    pub const NONE: Self = Self(0);
    pub const REFLECTION: Self = Self(1);
    pub const TRANSMISSION: Self = Self(2);
    pub const DIFFUSE: Self = Self(4);
    pub const GLOSSY: Self = Self(8);
    pub const SPECULAR: Self = Self(16);

    #[inline]
    pub fn contains(self, other: Self) -> bool {
        self.0 & other.0 == other.0 && other.0 != 0
    }

    #[inline]
    pub fn intersects(self, other: Self) -> bool {
        self.0 & other.0 != 0
    }

    /// Has a lobe that can be evaluated for a pair of directions (diffuse or glossy), so
    /// next-event estimation and MIS densities make sense there.
    #[inline]
    pub fn is_non_delta(self) -> bool {
        self.intersects(Self::DIFFUSE | Self::GLOSSY)
    }

    /// Only Dirac delta lobes (and at least one).
    #[inline]
    pub fn is_delta(self) -> bool {
        self.contains(Self::SPECULAR) && !self.is_non_delta()
    }
}

impl BitOr for LobeFlags {
    type Output = Self;
    #[inline]
    fn bitor(self, o: Self) -> Self {
        Self(self.0 | o.0)
    }
}

/// Local geometry at a hit: the geometric normal as the mesh defines it (not flipped), the
/// shading normal (interpolated, or the geometric one) oriented into the same hemisphere,
/// and the texture coordinates (zero where the mesh has none).
#[derive(Clone, Copy, Debug)]
pub struct ShadingGeometry {
    pub ng: Vec3,
    pub ns: Vec3,
    pub uv: [f32; 2],
}

impl ShadingGeometry {
    /// Geometry without texture coordinates.
    #[inline]
    pub fn new(ng: Vec3, ns: Vec3) -> Self {
        Self {
            ng,
            ns,
            uv: [0.0; 2],
        }
    }
}

/// A sampled scattering direction.
#[derive(Clone, Copy, Debug)]
pub struct BsdfSample {
    pub wi: Vec3,
    /// BSDF value (for delta lobes: the lobe's weight divided by |cos θᵢ|, so `f·|cos|/pdf`
    /// is the throughput factor as for smooth lobes).
    pub f: SampledSpectrum,
    /// Solid-angle density of `wi` (for delta lobes: the probability of the lobe chosen).
    pub pdf: f32,
    pub delta: bool,
    /// The lobe that was sampled.
    pub lobe: LobeFlags,
    /// Relative index η_t/η_i of the interface a transmission crossed (1 for reflection).
    /// Radiance-mode values carry its 1/η², which Russian roulette must undo to judge how
    /// much a path really carries.
    pub eta: f32,
}

/// How a material scatters: one variant per BSDF file.
#[derive(Clone, Debug)]
pub enum Bsdf {
    Lambertian(Lambertian),
    Mirror(Mirror),
    Dielectric(Dielectric),
    RoughConductor(RoughConductor),
    RoughDielectric(RoughDielectric),
    Glossy(Glossy),
    Black,
}

/// A material: a BSDF and, for emitters, the radiance leaving the front (normal) side.
#[derive(Clone, Debug)]
pub struct Material {
    pub name: String,
    pub bsdf: Bsdf,
    pub emission: Option<DenseSpectrum>,
    flags: LobeFlags,
}

/// A dielectric's index as a dense table, and whether it varies with wavelength.
fn bake_ior(ior: &crate::scene::IorDesc) -> (DenseSpectrum, bool) {
    let table = Spectrum::Tabulated {
        lambda_nm: (360..=830).map(|l| l as f32).collect(),
        values: (360..=830).map(|l| ior.eval(l as f32)).collect(),
    };
    (DenseSpectrum::bake(&table), ior.is_dispersive())
}

/// A Beer–Lambert coefficient per scene unit as one per canonical unit (`None` if zero).
fn bake_absorption(
    absorption: &Option<Spectrum>,
    units_per_scene_unit: f32,
) -> Option<DenseSpectrum> {
    absorption
        .as_ref()
        .filter(|a| a.max_value() > 0.0)
        .map(|a| DenseSpectrum::bake(&a.clone().scaled(1.0 / units_per_scene_unit)))
}

/// The diffuse reflectance of a material: its texture where it has one, else `spectrum`.
fn diffuse_reflectance(desc: &MaterialDesc, spectrum: &Spectrum) -> Reflectance {
    desc.reflectance_texture
        .as_ref()
        .and_then(|t| {
            let texture = &t.texture;
            SpectralTexture::new(texture.width, texture.height, texture.coeffs.clone()).map(
                |texture| Reflectance::Texture {
                    texture: std::sync::Arc::new(texture),
                    scale: t.scale,
                },
            )
        })
        .unwrap_or_else(|| Reflectance::Uniform(DenseSpectrum::bake(spectrum)))
}

impl Material {
    /// A material of `bsdf` (flags derived from it).
    pub fn new(name: impl Into<String>, bsdf: Bsdf, emission: Option<DenseSpectrum>) -> Self {
        let flags = match &bsdf {
            Bsdf::Lambertian(_) => LobeFlags::DIFFUSE | LobeFlags::REFLECTION,
            Bsdf::Mirror(_) => LobeFlags::SPECULAR | LobeFlags::REFLECTION,
            Bsdf::Dielectric(_) => {
                LobeFlags::SPECULAR | LobeFlags::REFLECTION | LobeFlags::TRANSMISSION
            }
            Bsdf::RoughConductor(b) => b.flags(),
            Bsdf::RoughDielectric(_) => {
                LobeFlags::GLOSSY | LobeFlags::REFLECTION | LobeFlags::TRANSMISSION
            }
            Bsdf::Glossy(_) => LobeFlags::DIFFUSE | LobeFlags::GLOSSY | LobeFlags::REFLECTION,
            Bsdf::Black => LobeFlags::NONE,
        };
        Self {
            name: name.into(),
            bsdf,
            emission,
            flags,
        }
    }

    /// Bakes a scene material. `units_per_scene_unit` converts absorption coefficients into the
    /// world's canonical length unit.
    pub fn from_desc(desc: &MaterialDesc, units_per_scene_unit: f32) -> Self {
        let bsdf = match &desc.surface {
            SurfaceDesc::Diffuse { reflectance } => Bsdf::Lambertian(Lambertian {
                reflectance: diffuse_reflectance(desc, reflectance),
            }),
            SurfaceDesc::Mirror { reflectance } => Bsdf::Mirror(Mirror {
                reflectance: DenseSpectrum::bake(reflectance),
            }),
            SurfaceDesc::Dielectric {
                ior,
                ior_outside,
                absorption,
            } => {
                let (ior, dispersive) = bake_ior(ior);
                Bsdf::Dielectric(Dielectric {
                    ior,
                    dispersive,
                    ior_outside: *ior_outside,
                    absorption: bake_absorption(absorption, units_per_scene_unit),
                })
            }
            SurfaceDesc::RoughConductor { roughness, fresnel } => {
                Bsdf::RoughConductor(RoughConductor::new(
                    *roughness,
                    match fresnel {
                        ConductorFresnel::Reflectance(r) => {
                            rough_conductor::ConductorReflectance::Reflectance(DenseSpectrum::bake(
                                r,
                            ))
                        }
                        ConductorFresnel::Index { eta, k } => {
                            rough_conductor::ConductorReflectance::Index {
                                eta: DenseSpectrum::bake(eta),
                                k: DenseSpectrum::bake(k),
                            }
                        }
                    },
                ))
            }
            SurfaceDesc::RoughDielectric {
                roughness,
                ior,
                ior_outside,
                absorption,
            } => {
                let (ior, dispersive) = bake_ior(ior);
                let absorption = bake_absorption(absorption, units_per_scene_unit);
                if *roughness < SMOOTH_ALPHA {
                    Bsdf::Dielectric(Dielectric {
                        ior,
                        dispersive,
                        ior_outside: *ior_outside,
                        absorption,
                    })
                } else {
                    Bsdf::RoughDielectric(RoughDielectric {
                        ggx: Ggx::new(*roughness),
                        ior,
                        dispersive,
                        ior_outside: *ior_outside,
                        absorption,
                    })
                }
            }
            SurfaceDesc::Glossy {
                reflectance,
                specular,
                roughness,
            } => Bsdf::Glossy(Glossy::new(
                diffuse_reflectance(desc, reflectance),
                DenseSpectrum::bake(specular),
                *roughness,
            )),
            SurfaceDesc::Black => Bsdf::Black,
        };
        let emission = desc
            .emission
            .as_ref()
            .filter(|e| e.max_value() > 0.0)
            .map(DenseSpectrum::bake);
        Self::new(desc.name.clone(), bsdf, emission)
    }

    /// The kinds of lobe this material has.
    #[inline]
    pub fn flags(&self) -> LobeFlags {
        self.flags
    }

    /// True if every scattering event is a Dirac delta (no imphoton, no light sampling).
    #[inline]
    pub fn is_delta(&self) -> bool {
        self.flags.is_delta()
    }

    /// True if some lobe can be evaluated for any pair of directions (diffuse or glossy):
    /// next-event estimation happens here, and both sides' MIS densities are the BSDF's.
    #[inline]
    pub fn is_non_delta(&self) -> bool {
        self.flags.is_non_delta()
    }

    /// True if the BSDF value depends on neither direction (Lambertian only): an imphoton can
    /// then carry `β·f` and skip evaluating the BSDF at gather time.
    #[inline]
    pub fn is_lambertian(&self) -> bool {
        matches!(self.bsdf, Bsdf::Lambertian(_))
    }

    /// The GGX roughness α of the material's glossy lobe, if it has one.
    #[inline]
    pub fn roughness(&self) -> Option<f32> {
        match &self.bsdf {
            Bsdf::RoughConductor(b) => b.roughness(),
            Bsdf::RoughDielectric(b) => Some(b.ggx.alpha()),
            Bsdf::Glossy(b) => Some(b.ggx.alpha()),
            _ => None,
        }
    }

    /// True where camera paths leave imphotons and light paths gather: reflecting surfaces with
    /// a diffuse lobe, or a glossy one at least [`GATHER_MIN_ALPHA`] rough. Elsewhere (delta
    /// lobes, narrow glossy lobes, rough transmission) camera paths go on to the next vertex.
    #[inline]
    pub fn gathers(&self) -> bool {
        if self.flags.contains(LobeFlags::DIFFUSE) {
            return true;
        }
        self.flags.contains(LobeFlags::GLOSSY)
            && !self.flags.contains(LobeFlags::TRANSMISSION)
            && self.roughness().is_some_and(|a| a >= GATHER_MIN_ALPHA)
    }

    /// True for an interface whose refraction separates wavelengths: a path reaching it keeps
    /// only its hero wavelength (sampling and evaluation use the hero's index).
    #[inline]
    pub fn is_dispersive(&self) -> bool {
        match &self.bsdf {
            Bsdf::Dielectric(b) => b.dispersive,
            Bsdf::RoughDielectric(b) => b.dispersive,
            _ => false,
        }
    }

    #[inline]
    pub fn is_emissive(&self) -> bool {
        self.emission.is_some()
    }

    /// Radiance emitted towards `wo` (unit, pointing away from the surface).
    #[inline]
    pub fn emitted(&self, wo: Vec3, ng: Vec3, wl: &Wavelengths) -> SampledSpectrum {
        match &self.emission {
            Some(e) if wo.dot(ng) > 0.0 => e.sample(wl),
            _ => SampledSpectrum::ZERO,
        }
    }

    /// Attenuation of a segment of length `t` that ended on this surface travelling along
    /// `dir`: if the segment ran inside an absorbing dielectric (it arrives at the back side of
    /// an outward-facing interface), Beer–Lambert; otherwise 1.
    #[inline]
    pub fn interior_transmittance(
        &self,
        dir: Vec3,
        ng: Vec3,
        t: f32,
        wl: &Wavelengths,
    ) -> SampledSpectrum {
        let sigma = match &self.bsdf {
            Bsdf::Dielectric(b) => b.absorption.as_ref(),
            Bsdf::RoughDielectric(b) => b.absorption.as_ref(),
            _ => None,
        };
        match sigma {
            Some(sigma) if dir.dot(ng) > 0.0 => (sigma.sample(wl) * t).exp_neg(),
            _ => SampledSpectrum::ONE,
        }
    }

    /// BSDF value for a pair of directions (zero for delta lobes), radiance mode: `wo` towards
    /// the camera side. [`Self::eval_mode`] for importance transport.
    #[inline]
    pub fn eval(
        &self,
        wo: Vec3,
        wi: Vec3,
        g: &ShadingGeometry,
        wl: &Wavelengths,
    ) -> SampledSpectrum {
        self.eval_mode(wo, wi, g, wl, TransportMode::Radiance)
    }

    /// BSDF value in either transport mode (they differ only across refraction).
    #[inline]
    pub fn eval_mode(
        &self,
        wo: Vec3,
        wi: Vec3,
        g: &ShadingGeometry,
        wl: &Wavelengths,
        mode: TransportMode,
    ) -> SampledSpectrum {
        match &self.bsdf {
            Bsdf::Lambertian(b) => b.eval(wo, wi, g, wl),
            Bsdf::RoughConductor(b) => b.eval(wo, wi, g, wl),
            Bsdf::RoughDielectric(b) => b.eval(wo, wi, g, wl, mode),
            Bsdf::Glossy(b) => b.eval(wo, wi, g, wl),
            Bsdf::Mirror(_) | Bsdf::Dielectric(_) | Bsdf::Black => SampledSpectrum::ZERO,
        }
    }

    /// Density (solid angle) with which [`Material::sample`] picks `wi` (zero for delta lobes).
    #[inline]
    pub fn pdf(&self, wo: Vec3, wi: Vec3, g: &ShadingGeometry) -> f32 {
        match &self.bsdf {
            Bsdf::Lambertian(b) => b.pdf(wo, wi, g),
            Bsdf::RoughConductor(b) => b.pdf(wo, wi, g),
            Bsdf::RoughDielectric(b) => b.pdf(wo, wi, g, None),
            Bsdf::Glossy(b) => b.pdf(wo, wi, g),
            Bsdf::Mirror(_) | Bsdf::Dielectric(_) | Bsdf::Black => 0.0,
        }
    }

    /// [`Self::pdf`] at the phase's wavelengths: a rough dielectric's density depends on its
    /// index, which for a dispersive one is the hero wavelength's.
    #[inline]
    pub fn pdf_at(&self, wo: Vec3, wi: Vec3, g: &ShadingGeometry, wl: &Wavelengths) -> f32 {
        match &self.bsdf {
            Bsdf::RoughDielectric(b) => b.pdf(wo, wi, g, Some(wl)),
            _ => self.pdf(wo, wi, g),
        }
    }

    /// Both lobes of a smooth dielectric, reflection then transmission, each with its
    /// probability as `pdf` (so `f·|cos|` is the lobe's share of the throughput), for a path
    /// that follows both instead of choosing one. `None` for every other material, and where
    /// one lobe takes everything (total internal reflection) or a lobe leaves the surface on
    /// the wrong side.
    pub fn fresnel_split(
        &self,
        wo: Vec3,
        g: &ShadingGeometry,
        wl: &mut Wavelengths,
        mode: TransportMode,
    ) -> Option<[BsdfSample; 2]> {
        let Bsdf::Dielectric(b) = &self.bsdf else {
            return None;
        };
        // The lobe is chosen by `uc < F`: 0 picks reflection wherever F > 0, 1 transmission.
        let reflected = b.sample(wo, g, wl, 0.0, mode)?;
        let transmitted = b.sample(wo, g, wl, 1.0, mode)?;
        (reflected.lobe != transmitted.lobe).then_some([reflected, transmitted])
    }

    /// Which of [`Self::sample`]'s numbers the BSDF reads: the lobe choice `uc`, the direction
    /// `u`. Samplers need not spend draws on the others.
    #[inline]
    pub fn sample_reads(&self) -> (bool, bool) {
        match &self.bsdf {
            Bsdf::Lambertian(_) | Bsdf::RoughConductor(_) => (false, true),
            Bsdf::Mirror(_) | Bsdf::Black => (false, false),
            Bsdf::Dielectric(_) => (true, false),
            Bsdf::RoughDielectric(_) | Bsdf::Glossy(_) => (true, true),
        }
    }

    /// Samples an incident direction for outgoing `wo`. A dispersive dielectric terminates the
    /// secondary wavelengths of `wl`, since the direction it picks is the hero's alone.
    /// `uc` chooses between lobes, `u` places the direction.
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
        match &self.bsdf {
            Bsdf::Lambertian(b) => b.sample(wo, g, wl, u),
            Bsdf::Mirror(b) => b.sample(wo, g, wl),
            Bsdf::Dielectric(b) => b.sample(wo, g, wl, uc, mode),
            Bsdf::RoughConductor(b) => b.sample(wo, g, wl, u),
            Bsdf::RoughDielectric(b) => b.sample(wo, g, wl, uc, u, mode),
            Bsdf::Glossy(b) => b.sample(wo, g, wl, uc, u),
            Bsdf::Black => None,
        }
    }

    /// Largest reflectance (albedo) this material can have at any wavelength.
    pub fn max_albedo(&self) -> f32 {
        match &self.bsdf {
            Bsdf::Lambertian(b) => b.reflectance.max_value(),
            Bsdf::Mirror(b) => b.reflectance.max_value(),
            Bsdf::Dielectric(_) | Bsdf::RoughDielectric(_) => 1.0,
            Bsdf::RoughConductor(b) => b.max_reflectance(),
            Bsdf::Glossy(b) => b.max_albedo(),
            Bsdf::Black => 0.0,
        }
    }
}

/// Normals flipped to the side `wo` lies on (two-sided surfaces).
#[inline]
pub(crate) fn facing(wo: Vec3, g: &ShadingGeometry) -> (Vec3, Vec3) {
    if wo.dot(g.ng) < 0.0 {
        (-g.ng, -g.ns)
    } else {
        (g.ng, g.ns)
    }
}

/// `wo` and `wi` in the shading frame of the side `wo` lies on, for a reflection-only lobe;
/// `None` when `wi` is below either normal or `wo` below the shading normal.
#[inline]
pub(crate) fn reflection_local(wo: Vec3, wi: Vec3, g: &ShadingGeometry) -> Option<(Vec3, Vec3)> {
    let (ng, ns) = facing(wo, g);
    if wi.dot(ng) <= 0.0 || wi.dot(ns) <= 0.0 || wo.dot(ns) <= 0.0 {
        return None;
    }
    let frame = crate::util::Frame::from_normal(ns);
    Some((frame.to_local(wo), frame.to_local(wi)))
}

/// Veach's adjoint correction for shading normals on light paths (importance transport):
/// `|wo·ns||wi·ng| / (|wo·ng||wi·ns|)`, where `wo` points back along the light path.
#[inline]
pub fn shading_normal_correction(wo: Vec3, wi: Vec3, g: &ShadingGeometry) -> f32 {
    let denom = wo.dot(g.ng).abs() * wi.dot(g.ns).abs();
    if denom == 0.0 {
        return 0.0;
    }
    (wo.dot(g.ns).abs() * wi.dot(g.ng).abs()) / denom
}

#[cfg(test)]
mod tests;
