//! The one list of BSDFs the χ², energy and reciprocity tests run over: a new BSDF is tested
//! by adding a line here.

use imphoton::materials::Material;
use imphoton::scene::{ConductorFresnel, IorDesc, MaterialDesc, SurfaceDesc};
use imphoton::spectral::{Metal, Spectrum};

/// One BSDF under test.
pub struct BsdfCase {
    pub label: &'static str,
    pub material: Material,
    /// It transmits (incident directions from both sides are tested).
    pub transmits: bool,
    /// An upper bound on its directional albedo (importance mode).
    pub max_albedo: f64,
    /// A white conductor (F = 1): its albedo is GGX's single-scattering albedo.
    pub white_conductor: bool,
}

fn material(surface: SurfaceDesc) -> Material {
    Material::from_desc(
        &MaterialDesc {
            name: "under test".into(),
            surface,
            emission: None,
            reflectance_texture: None,
        },
        1.0,
    )
}

fn conductor(roughness: f32, fresnel: ConductorFresnel) -> Material {
    material(SurfaceDesc::RoughConductor { roughness, fresnel })
}

fn rough_glass(roughness: f32, ior: f32, ior_outside: f32) -> Material {
    material(SurfaceDesc::RoughDielectric {
        roughness,
        ior: IorDesc::Constant(ior),
        ior_outside,
        absorption: None,
    })
}

fn glossy(diffuse: f32, specular: f32, roughness: f32) -> Material {
    material(SurfaceDesc::Glossy {
        reflectance: Spectrum::Constant(diffuse),
        specular: Spectrum::Constant(specular),
        roughness,
    })
}

/// Every non-delta BSDF, at several roughnesses.
pub fn bsdf_cases() -> Vec<BsdfCase> {
    let white = || ConductorFresnel::Reflectance(Spectrum::Constant(1.0));
    let metal = |m: Metal| {
        let (eta, k) = m.index();
        ConductorFresnel::Index { eta, k }
    };
    let case = |label, material, transmits, max_albedo, white_conductor| BsdfCase {
        label,
        material,
        transmits,
        max_albedo,
        white_conductor,
    };
    vec![
        case(
            "lambertian 0.6",
            material(SurfaceDesc::Diffuse {
                reflectance: Spectrum::Constant(0.6),
            }),
            false,
            0.6,
            false,
        ),
        case(
            "white conductor α 0.1",
            conductor(0.1, white()),
            false,
            1.0,
            true,
        ),
        case(
            "white conductor α 0.3",
            conductor(0.3, white()),
            false,
            1.0,
            true,
        ),
        case(
            "white conductor α 0.7",
            conductor(0.7, white()),
            false,
            1.0,
            true,
        ),
        case(
            "gold α 0.2",
            conductor(0.2, metal(Metal::Gold)),
            false,
            1.0,
            false,
        ),
        case(
            "aluminium α 0.4",
            conductor(0.4, metal(Metal::Aluminium)),
            false,
            1.0,
            false,
        ),
        case(
            "rough glass α 0.15",
            rough_glass(0.15, 1.5, 1.0),
            true,
            1.0,
            false,
        ),
        case(
            "rough glass α 0.5",
            rough_glass(0.5, 1.5, 1.0),
            true,
            1.0,
            false,
        ),
        case(
            "water in glass α 0.3",
            rough_glass(0.3, 1.33, 1.5),
            true,
            1.0,
            false,
        ),
        case(
            "glossy 0.5 + 0.4, α 0.1",
            glossy(0.5, 0.4, 0.1),
            false,
            0.9,
            false,
        ),
        case(
            "glossy 0.2 + 0.7, α 0.4",
            glossy(0.2, 0.7, 0.4),
            false,
            0.9,
            false,
        ),
    ]
}
