//! The plain data a scene loads into: meshes, materials, camera, render defaults, warnings.

use crate::spectral::Spectrum;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// A whole scene, validated, in the file's own units. Knows nothing of rendering.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SceneDesc {
    /// Short name for logs and image metadata (file stem, or "cornell-box" for the built-in).
    pub name: String,
    /// Where it came from: a path, or `"<built-in cornell-box>"`.
    pub source: String,
    pub meshes: Vec<MeshDesc>,
    pub materials: Vec<MaterialDesc>,
    pub camera: CameraDesc,
    /// How the camera was framed when the scene gives none (`None`: the scene fixes it).
    /// Not serialised: what the image depends on is the camera itself (checkpoint digests of
    /// earlier versions stay valid).
    #[serde(skip)]
    pub framing: Option<Framing>,
    pub render: RenderDefaults,
    /// Things the loader fixed or dropped (zero-area triangles, clamped colours …), to print.
    pub warnings: Vec<String>,
}

/// One triangle mesh with a single material.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct MeshDesc {
    pub name: String,
    pub positions: Vec<[f32; 3]>,
    /// Empty, or one unit shading normal per position.
    pub normals: Vec<[f32; 3]>,
    /// Vertex indices into `positions`; every index is in range and every triangle has area.
    pub triangles: Vec<[u32; 3]>,
    /// Empty, or one texture coordinate (u, v; v up the image, the OBJ convention) per
    /// position.
    #[serde(default)]
    pub uvs: Vec<[f32; 2]>,
    /// Index into [`SceneDesc::materials`].
    pub material: u32,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct MaterialDesc {
    pub name: String,
    pub surface: SurfaceDesc,
    /// Emitted spectral radiance (already multiplied by any emission scale), from the side the
    /// geometric normal `(v1−v0)×(v2−v0)` points to. `None` for non-emitters.
    pub emission: Option<Spectrum>,
    /// A texture that replaces the diffuse reflectance (of a diffuse or glossy surface),
    /// looked up at the mesh's texture coordinates.
    #[serde(default)]
    pub reflectance_texture: Option<TextureRef>,
}

/// A texture as one material uses it: its texels' reflectances times `scale` (below 1 where
/// the MTL Phong rule scales `Kd` + `Ks` down to 1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TextureRef {
    pub texture: Arc<TextureDesc>,
    pub scale: f32,
}

/// A reflectance texture: texels decoded from sRGB and uplifted to spectra once, at load.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TextureDesc {
    /// The image file, as messages name it.
    pub source: String,
    pub width: u32,
    pub height: u32,
    /// Per texel, row by row from the top of the image: the coefficients of the smooth
    /// sigmoid spectrum ([`Spectrum::Sigmoid`]) whose colour is the texel's linear colour.
    pub coeffs: Vec<[f32; 3]>,
    /// The largest linear Rec.709 value of each channel over the texels.
    pub max_linear: [f32; 3],
}

/// How a surface scatters light.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub enum SurfaceDesc {
    /// Lambertian, reflectance in [0, 1]; two-sided.
    Diffuse { reflectance: Spectrum },
    /// Ideal specular reflector with spectral reflectance in [0, 1]; two-sided.
    Mirror { reflectance: Spectrum },
    /// Smooth dielectric interface. The medium on the side the geometric normal points to has
    /// index `ior_outside`, the other side `ior` (so closed meshes need outward normals).
    /// `absorption` is the Beer–Lambert coefficient inside, per scene unit of length.
    Dielectric {
        ior: IorDesc,
        ior_outside: f32,
        absorption: Option<Spectrum>,
    },
    /// Rough metal: GGX microfacets of roughness `roughness` (α; see [`SurfaceDesc::Glossy`])
    /// with a conductor's Fresnel reflectance; two-sided, never transmits.
    RoughConductor {
        roughness: f32,
        fresnel: ConductorFresnel,
    },
    /// Rough dielectric interface (frosted glass, diffusers): GGX microfacets of roughness α
    /// on an interface like [`SurfaceDesc::Dielectric`]'s, reflecting and transmitting.
    RoughDielectric {
        roughness: f32,
        ior: IorDesc,
        ior_outside: f32,
        absorption: Option<Spectrum>,
    },
    /// Glossy paint and plastics: a Lambertian base of `reflectance` plus a GGX lobe of
    /// weight `specular` without Fresnel, `f = ρ_d/π + ρ_s·D·G/(4 cos θᵢ cos θₒ)`; two-sided.
    /// `reflectance + specular` ≤ 1 at every wavelength. Roughness α is the GGX width (the RMS
    /// slope of the microfacets): 0.01 is nearly polished, 0.1 glossy, 0.5 and above matte;
    /// below 0.001 lobes are perfectly smooth (the glossy lobe is held at 0.001).
    Glossy {
        reflectance: Spectrum,
        specular: Spectrum,
        roughness: f32,
    },
    /// Absorbs everything (emitters with no reflectance).
    Black,
}

/// How a conductor's Fresnel reflectance is given.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub enum ConductorFresnel {
    /// A reflectance in [0, 1] that does not depend on the angle (Mitsuba's `roughconductor`
    /// with `material = "none"`).
    Reflectance(Spectrum),
    /// The metal's complex index `eta + i·k` relative to the outside medium (air): the exact
    /// Fresnel equations.
    Index { eta: Spectrum, k: Spectrum },
}

/// Index of refraction as a function of wavelength.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum IorDesc {
    Constant(f32),
    /// `n(λ) = a + b / λ²`, λ in µm.
    Cauchy {
        a: f32,
        b_um2: f32,
    },
    /// `n²(λ) = 1 + Σᵢ bᵢ λ² / (λ² − cᵢ)`, λ in µm, `c` in µm².
    Sellmeier {
        b: [f32; 3],
        c_um2: [f32; 3],
    },
}

impl IorDesc {
    /// The index at `lambda_nm`.
    pub fn eval(&self, lambda_nm: f32) -> f32 {
        let l = lambda_nm * 1e-3;
        let l2 = l * l;
        match *self {
            Self::Constant(n) => n,
            Self::Cauchy { a, b_um2 } => a + b_um2 / l2,
            Self::Sellmeier { b, c_um2 } => {
                let mut n2 = 1.0;
                for i in 0..3 {
                    n2 += b[i] * l2 / (l2 - c_um2[i]);
                }
                n2.max(0.0).sqrt()
            }
        }
    }

    /// True when the index varies with wavelength, so refraction separates colours.
    pub fn is_dispersive(&self) -> bool {
        match *self {
            Self::Constant(_) => false,
            Self::Cauchy { b_um2, .. } => b_um2 != 0.0,
            Self::Sellmeier { .. } => true,
        }
    }
}

/// A pinhole camera.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CameraDesc {
    pub position: [f32; 3],
    pub look_at: [f32; 3],
    pub up: [f32; 3],
    /// Full field of view in degrees along the image's shorter axis (pixels are square).
    pub fov_deg: f32,
    /// Width, height in pixels.
    pub resolution: [u32; 2],
}

/// Where an automatically framed camera stands (see [`Framing`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum FramingView {
    /// On the +z side looking along −z, +y up: the OBJ convention (most exports face +z).
    FromPlusZ,
    FromMinusZ,
    FromPlusX,
    FromMinusX,
    /// Above, looking down.
    FromPlusY,
    FromMinusY,
    /// At the centre of the bounding box looking along −z (closed rooms).
    Inside,
}

impl FramingView {
    /// Every view, the OBJ convention first: the order in which a tie is broken.
    pub const ALL: [Self; 7] = [
        Self::FromPlusZ,
        Self::FromMinusZ,
        Self::FromPlusX,
        Self::FromMinusX,
        Self::FromPlusY,
        Self::FromMinusY,
        Self::Inside,
    ];

    /// The direction the camera looks along.
    pub fn direction(self) -> [f32; 3] {
        match self {
            Self::FromPlusZ | Self::Inside => [0.0, 0.0, -1.0],
            Self::FromMinusZ => [0.0, 0.0, 1.0],
            Self::FromPlusX => [-1.0, 0.0, 0.0],
            Self::FromMinusX => [1.0, 0.0, 0.0],
            Self::FromPlusY => [0.0, -1.0, 0.0],
            Self::FromMinusY => [0.0, 1.0, 0.0],
        }
    }

    /// How messages name the view: `+z`, `−x`, `inside` …
    pub fn label(self) -> &'static str {
        match self {
            Self::FromPlusZ => "+z",
            Self::FromMinusZ => "-z",
            Self::FromPlusX => "+x",
            Self::FromMinusX => "-x",
            Self::FromPlusY => "+y",
            Self::FromMinusY => "-y",
            Self::Inside => "inside",
        }
    }
}

/// What automatic framing needs to frame the scene again from another view or at another
/// resolution: the bounding box, field of view and up vector.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Framing {
    pub lo: [f32; 3],
    pub hi: [f32; 3],
    pub fov_deg: f32,
    pub up: [f32; 3],
    /// The view the camera currently has.
    pub view: FramingView,
}

impl Framing {
    /// The camera that frames the box from `view` at `resolution`.
    pub fn camera(&self, view: FramingView, resolution: [u32; 2]) -> CameraDesc {
        super::camera::frame_bounds(self.lo, self.hi, resolution, self.fov_deg, self.up, view)
    }
}

/// Settings a scene file may suggest; command-line flags override them.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RenderDefaults {
    pub method: Option<String>,
    pub spp: Option<u32>,
    pub time_s: Option<f64>,
    pub seed: Option<u64>,
    pub max_depth: Option<u32>,
    pub photons_per_phase: Option<u64>,
}

impl SceneDesc {
    /// Frames the camera again from `view` (at its current resolution); no-op for a scene
    /// whose camera is fixed.
    pub fn reframe(&mut self, view: FramingView) {
        if let Some(framing) = self.framing.as_mut() {
            framing.view = view;
            self.camera = framing.camera(view, self.camera.resolution);
        }
    }

    /// Changes the resolution, framing again (for the new aspect ratio) when the camera is
    /// automatic.
    pub fn set_resolution(&mut self, resolution: [u32; 2]) {
        self.camera.resolution = resolution;
        if let Some(view) = self.framing.as_ref().map(|f| f.view) {
            self.reframe(view);
        }
    }

    pub fn triangle_count(&self) -> usize {
        self.meshes.iter().map(|m| m.triangles.len()).sum()
    }

    /// Axis-aligned bounds of every vertex of every mesh, or `None` for an empty scene.
    pub fn bounds(&self) -> Option<([f32; 3], [f32; 3])> {
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        let mut any = false;
        for m in &self.meshes {
            for p in &m.positions {
                any = true;
                for a in 0..3 {
                    lo[a] = lo[a].min(p[a]);
                    hi[a] = hi[a].max(p[a]);
                }
            }
        }
        any.then_some((lo, hi))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pmma_sellmeier_gives_the_known_index() {
        // PMMA (Sultanova et al. 2009, two-term fit as one Sellmeier term): n_d ≈ 1.4905.
        let pmma = IorDesc::Sellmeier {
            b: [1.1819, 0.0, 0.0],
            c_um2: [0.011313, 0.0, 0.0],
        };
        assert!(
            (pmma.eval(587.6) - 1.4905).abs() < 2e-3,
            "{}",
            pmma.eval(587.6)
        );
        assert!(pmma.eval(450.0) > pmma.eval(650.0));
        assert!(pmma.is_dispersive());
        let bk7 = IorDesc::Cauchy {
            a: 1.5046,
            b_um2: 0.00420,
        };
        assert!((bk7.eval(587.6) - 1.5168).abs() < 1e-3);
        assert!(!IorDesc::Constant(1.5).is_dispersive());
    }
}
