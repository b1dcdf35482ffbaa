//! The frozen per-process scene: geometry in a canonical frame, BVH, materials, lights, camera.
//!
//! Built once per process (after the process is bound to its NUMA node, so its pages are
//! node-local) and shared read-only by every thread. Positions are moved into a canonical
//! frame — centred, and scaled by a power of two so the scene spans 512–1024 units — which
//! makes every length-dependent tolerance scale-free and keeps f32 precision near the origin.

mod boundary;
mod clip;

pub use boundary::{BoundaryGrid, NORMAL_COMPATIBILITY, SurfaceBoundaries};
pub use clip::{CLIP_LATTICE, ClipLine, ClipRegion, clipped_disc_area, disc_area_within_lines};

use crate::accel::{Accel, BvhQuality};
use crate::camera::Camera;
use crate::lights::LightSet;
use crate::materials::{Material, ShadingGeometry};
use crate::scene::{CameraDesc, SceneDesc};
use crate::util::{Vec3, gamma, offset_ray_origin};
use std::fmt;
use std::time::Duration;

/// Why a scene could not become a world.
#[derive(Debug, Clone, PartialEq)]
pub enum WorldError {
    NoGeometry,
    NoExtent,
    NoLight,
    BadMaterialIndex {
        mesh: String,
        index: u32,
    },
    BadCamera(String),
    /// `IMPHOTON_BVH_QUALITY` names no preset.
    BadBvhQuality(String),
}

impl fmt::Display for WorldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NoGeometry => write!(f, "scene has no triangles"),
            Self::NoExtent => write!(f, "scene has zero extent (all vertices coincide)"),
            Self::NoLight => write!(
                f,
                "scene has no light: no triangle emits (give a material an emission or Ke)"
            ),
            Self::BadMaterialIndex { mesh, index } => {
                write!(
                    f,
                    "mesh {mesh:?} refers to material {index}, which does not exist"
                )
            }
            Self::BadCamera(why) => write!(f, "bad camera: {why}"),
            Self::BadBvhQuality(why) => write!(f, "{BVH_QUALITY_VARIABLE}: {why}"),
        }
    }
}

impl std::error::Error for WorldError {}

/// Maps scene coordinates to canonical ones: `p' = (p − center)·scale`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CanonicalFrame {
    pub center: [f64; 3],
    pub scale: f64,
}

impl CanonicalFrame {
    #[inline]
    pub fn apply(&self, p: [f32; 3]) -> Vec3 {
        Vec3::new(
            ((p[0] as f64 - self.center[0]) * self.scale) as f32,
            ((p[1] as f64 - self.center[1]) * self.scale) as f32,
            ((p[2] as f64 - self.center[2]) * self.scale) as f32,
        )
    }
}

/// A ray–surface intersection with everything shading needs.
#[derive(Clone, Copy, Debug)]
pub struct SurfaceHit {
    pub p: Vec3,
    /// Per-axis bound on the error of `p`, for robust spawning.
    pub p_error: Vec3,
    pub t: f32,
    pub geo: ShadingGeometry,
    pub prim: u32,
    pub material: u32,
}

/// The renderable scene.
pub struct World {
    pub name: String,
    pub accel: Accel,
    /// Built on first use: only the imphoton method needs them.
    boundaries: std::sync::OnceLock<SurfaceBoundaries>,
    /// The boundaries hashed by position, built on the first clip with that gather radius
    /// as its cell size.
    boundary_grid: std::sync::OnceLock<BoundaryGrid>,
    positions: Vec<Vec3>,
    /// Unit vertex normals, or zero where the mesh has none.
    normals: Vec<Vec3>,
    /// Texture coordinates per vertex (zero where the mesh has none); empty when no mesh has
    /// any, so untextured scenes neither store nor interpolate them.
    uvs: Vec<[f32; 2]>,
    tris: Vec<[u32; 3]>,
    tri_material: Vec<u32>,
    /// Unit geometric normals, oriented to agree with vertex normals where those exist.
    tri_normal: Vec<Vec3>,
    pub materials: Vec<Material>,
    pub lights: LightSet,
    pub camera: Camera,
    pub frame: CanonicalFrame,
    bounds: (Vec3, Vec3),
}

/// The environment variable that chooses the BVH build preset of every world a process builds
/// (workers inherit it from the coordinator): `fast`, `medium`, `slow` or `very-slow`.
pub const BVH_QUALITY_VARIABLE: &str = "IMPHOTON_BVH_QUALITY";

/// The BVH preset [`World::from_desc`] uses: [`BVH_QUALITY_VARIABLE`] if set, else the default.
pub fn bvh_quality_from_env() -> Result<BvhQuality, WorldError> {
    match std::env::var(BVH_QUALITY_VARIABLE) {
        Ok(name) if !name.is_empty() => name.parse().map_err(WorldError::BadBvhQuality),
        _ => Ok(BvhQuality::default()),
    }
}

impl World {
    /// The world of `desc`, its BVH built with the preset of [`bvh_quality_from_env`].
    pub fn from_desc(desc: &SceneDesc) -> Result<Self, WorldError> {
        Self::from_desc_with(desc, bvh_quality_from_env()?)
    }

    /// The world of `desc`, its BVH built with `quality`.
    pub fn from_desc_with(desc: &SceneDesc, quality: BvhQuality) -> Result<Self, WorldError> {
        let (lo, hi) = desc.bounds().ok_or(WorldError::NoGeometry)?;
        let extent = (0..3).map(|a| (hi[a] - lo[a]) as f64).fold(0.0, f64::max);
        if !(extent > 0.0) || !extent.is_finite() {
            return Err(WorldError::NoExtent);
        }
        let frame = CanonicalFrame {
            center: [0, 1, 2].map(|a| 0.5 * (lo[a] as f64 + hi[a] as f64)),
            scale: 2f64.powi((1024.0 / extent).log2().floor() as i32),
        };

        let materials: Vec<Material> = desc
            .materials
            .iter()
            .map(|m| Material::from_desc(m, frame.scale as f32))
            .collect();

        let n_tris = desc.triangle_count();
        let n_verts: usize = desc.meshes.iter().map(|m| m.positions.len()).sum();
        let mut positions = Vec::with_capacity(n_verts);
        let mut normals = Vec::with_capacity(n_verts);
        let any_uvs = desc.meshes.iter().any(|m| !m.uvs.is_empty());
        let mut uvs = Vec::with_capacity(if any_uvs { n_verts } else { 0 });
        let mut tris = Vec::with_capacity(n_tris);
        let mut tri_material = Vec::with_capacity(n_tris);
        for mesh in &desc.meshes {
            if mesh.material as usize >= materials.len() {
                return Err(WorldError::BadMaterialIndex {
                    mesh: mesh.name.clone(),
                    index: mesh.material,
                });
            }
            let base = positions.len() as u32;
            positions.extend(mesh.positions.iter().map(|&p| frame.apply(p)));
            if mesh.normals.len() == mesh.positions.len() {
                normals.extend(
                    mesh.normals
                        .iter()
                        .map(|&n| Vec3::from(n).normalize_or_zero()),
                );
            } else {
                normals.extend(std::iter::repeat_n(Vec3::ZERO, mesh.positions.len()));
            }
            if any_uvs {
                if mesh.uvs.len() == mesh.positions.len() {
                    uvs.extend_from_slice(&mesh.uvs);
                } else {
                    uvs.extend(std::iter::repeat_n([0.0; 2], mesh.positions.len()));
                }
            }
            tris.extend(mesh.triangles.iter().map(|t| t.map(|i| base + i)));
            tri_material.extend(std::iter::repeat_n(mesh.material, mesh.triangles.len()));
        }

        let corners: Vec<[Vec3; 3]> = tris
            .iter()
            .map(|t| t.map(|i| positions[i as usize]))
            .collect();
        let tri_normal: Vec<Vec3> = tris
            .iter()
            .zip(&corners)
            .map(|(t, c)| {
                let ng = (c[1] - c[0]).cross(c[2] - c[0]).normalize_or_zero();
                let shading: Vec3 = t.iter().map(|&i| normals[i as usize]).sum();
                if shading.dot(ng) < 0.0 { -ng } else { ng }
            })
            .collect();
        let lights = LightSet::build(&corners, &tri_normal, &tri_material, &materials)
            .ok_or(WorldError::NoLight)?;
        let accel = Accel::build_with(&corners, quality);
        drop(corners);

        let camera = camera_in_frame(&desc.camera, &frame)?;

        let bounds = (frame.apply(lo), frame.apply(hi));
        Ok(Self {
            name: desc.name.clone(),
            accel,
            boundaries: std::sync::OnceLock::new(),
            boundary_grid: std::sync::OnceLock::new(),
            positions,
            normals,
            uvs,
            tris,
            tri_material,
            tri_normal,
            materials,
            lights,
            camera,
            frame,
            bounds,
        })
    }

    pub fn triangle_count(&self) -> usize {
        self.tris.len()
    }

    /// `desc` as a camera of this world (in its canonical frame), e.g. to try another view.
    pub fn camera_for(&self, desc: &CameraDesc) -> Result<Camera, WorldError> {
        camera_in_frame(desc, &self.frame)
    }

    pub fn bvh_build_time(&self) -> Duration {
        self.accel.build_time()
    }

    /// Canonical-frame bounding box.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        self.bounds
    }

    /// Radius of the bounding sphere around the box centre.
    pub fn radius(&self) -> f32 {
        0.5 * (self.bounds.1 - self.bounds.0).length()
    }

    #[inline]
    pub fn material(&self, id: u32) -> &Material {
        &self.materials[id as usize]
    }

    /// The corners of triangle `prim` (canonical frame).
    pub fn triangle(&self, prim: u32) -> [Vec3; 3] {
        self.tris[prim as usize].map(|i| self.positions[i as usize])
    }

    /// The material of triangle `prim`.
    pub fn triangle_material(&self, prim: u32) -> u32 {
        self.tri_material[prim as usize]
    }

    /// The unit geometric normal of triangle `prim`, as shading and emission use it.
    #[inline]
    pub fn triangle_normal(&self, prim: u32) -> Vec3 {
        self.tri_normal[prim as usize]
    }

    /// Bytes of geometry held by this world (vertex and triangle arrays plus the BVH).
    pub fn geometry_bytes(&self) -> usize {
        self.positions.len() * 2 * size_of::<Vec3>()
            + self.uvs.len() * size_of::<[f32; 2]>()
            + self.tris.len() * (size_of::<[u32; 3]>() + size_of::<u32>() + size_of::<Vec3>())
            + self.accel.memory_bytes()
            + self
                .boundaries
                .get()
                .map_or(0, SurfaceBoundaries::memory_bytes)
            + self
                .boundary_grid
                .get()
                .map_or(0, BoundaryGrid::memory_bytes)
    }

    /// Where the diffuse surfaces end (for clipping gather discs), found on the first call.
    pub fn boundaries(&self) -> &SurfaceBoundaries {
        self.boundaries.get_or_init(|| {
            let corners: Vec<[Vec3; 3]> = (0..self.tris.len() as u32)
                .map(|t| self.triangle(t))
                .collect();
            let diffuse: Vec<bool> = self
                .tri_material
                .iter()
                .map(|&m| self.material(m).gathers())
                .collect();
            SurfaceBoundaries::build(&corners, &self.tri_normal, &diffuse, &self.accel)
        })
    }

    /// The part of the gather disc of `radius` around the point of `hit` that lies on its
    /// surface ([`ClipRegion`]).
    #[inline]
    pub fn clip_region(&self, hit: &SurfaceHit, radius: f32) -> ClipRegion {
        self.boundary_grid(radius)
            .clip_region(hit.p, hit.geo.ng, radius)
    }

    /// The boundaries hashed by position, built on the first call with `cell` as cell size
    /// (later calls return that grid whatever they ask).
    pub fn boundary_grid(&self, cell: f32) -> &BoundaryGrid {
        self.boundary_grid
            .get_or_init(|| BoundaryGrid::build(self.boundaries(), &self.tri_normal, cell))
    }

    /// Closest surface along the ray within (0, `tmax`).
    #[inline]
    pub fn intersect(&self, origin: Vec3, dir: Vec3, tmax: f32) -> Option<SurfaceHit> {
        let h = self.accel.intersect(origin, dir, tmax)?;
        let idx = self.tris[h.prim as usize];
        let b0 = 1.0 - h.b1 - h.b2;
        let terms = [
            self.positions[idx[0] as usize] * b0,
            self.positions[idx[1] as usize] * h.b1,
            self.positions[idx[2] as usize] * h.b2,
        ];
        let p = terms[0] + terms[1] + terms[2];
        let p_error = (terms[0].abs() + terms[1].abs() + terms[2].abs()) * gamma(7);
        let ng = self.tri_normal[h.prim as usize];
        let n0 = self.normals[idx[0] as usize];
        let ns = if n0 == Vec3::ZERO {
            ng
        } else {
            let interpolated = n0 * b0
                + self.normals[idx[1] as usize] * h.b1
                + self.normals[idx[2] as usize] * h.b2;
            let n = interpolated.normalize_or_zero();
            if n == Vec3::ZERO {
                ng
            } else if n.dot(ng) < 0.0 {
                -n
            } else {
                n
            }
        };
        let uv = if self.uvs.is_empty() {
            [0.0; 2]
        } else {
            let t = idx.map(|i| self.uvs[i as usize]);
            [0, 1].map(|k| t[0][k] * b0 + t[1][k] * h.b1 + t[2][k] * h.b2)
        };
        Some(SurfaceHit {
            p,
            p_error,
            t: h.t,
            geo: ShadingGeometry { ng, ns, uv },
            prim: h.prim,
            material: self.tri_material[h.prim as usize],
        })
    }

    /// Origin for a ray leaving `hit` in direction `dir` that cannot re-hit its surface.
    #[inline]
    pub fn spawn_origin(&self, hit: &SurfaceHit, dir: Vec3) -> Vec3 {
        offset_ray_origin(hit.p, hit.p_error, hit.geo.ng, dir)
    }

    /// Closest surface seen from `hit` along `dir`.
    #[inline]
    pub fn trace_from(&self, hit: &SurfaceHit, dir: Vec3) -> Option<SurfaceHit> {
        self.intersect(self.spawn_origin(hit, dir), dir, f32::INFINITY)
    }

    /// True if nothing blocks the segment between a surface point and a point on another
    /// surface (with its own error bound and normal); both ends are offset off their surfaces.
    #[inline]
    pub fn unoccluded(&self, hit: &SurfaceHit, to: Vec3, to_error: Vec3, to_normal: Vec3) -> bool {
        let from = self.spawn_origin(hit, to - hit.p);
        let target = offset_ray_origin(to, to_error, to_normal, from - to);
        let d = target - from;
        let dist = d.length();
        if !(dist > 0.0) {
            return true;
        }
        !self.accel.occluded(from, d / dist, dist * (1.0 - 1e-4))
    }
}

/// A scene camera moved into the canonical frame.
fn camera_in_frame(cam: &CameraDesc, frame: &CanonicalFrame) -> Result<Camera, WorldError> {
    let position = frame.apply(cam.position);
    let look_at = frame.apply(cam.look_at);
    let up = Vec3::from(cam.up);
    let forward = look_at - position;
    if !(forward.length() > 0.0) || forward.normalize().cross(up.normalize()).length() < 1e-6 {
        return Err(WorldError::BadCamera(
            "position equals look_at, or up is parallel to the view direction".into(),
        ));
    }
    let [w, h] = cam.resolution;
    Ok(Camera::new(position, look_at, up, cam.fov_deg, w, h))
}

#[cfg(test)]
pub(crate) mod clip_tests;
#[cfg(test)]
mod tests;
