//! Loaded OBJs to scene data: materials resolved by name, mesh transforms, zero-area triangles
//! dropped, and the checks that the scene has geometry and light.

use super::camera::{AUTO_FOV_DEG, DEFAULT_RESOLUTION};
use super::desc::{
    Framing, FramingView, MaterialDesc, MeshDesc, RenderDefaults, SceneDesc, SurfaceDesc,
};
use super::error::{SceneError, SceneErrorKind};
use super::mtl::{DEFAULT_GREY, material_from_mtl};
use super::obj::{LoadedObj, MAX_COORDINATE, ObjModel, load_obj};
use super::source::{FileSource, display_name};
use super::toml_scene::{TomlMaterialUse, TomlMaterials};
use crate::spectral::Spectrum;
use std::collections::HashMap;
use std::path::Path;

/// A triangle whose height over its longest edge is below this fraction of that edge has no
/// area worth keeping (beyond f32 resolution); the test is on the cross product, so NaN or
/// infinite coordinates count as zero-area too.
const ZERO_AREA_RELATIVE: f64 = 1e-7;

/// Scale, then translate.
#[derive(Clone, Copy, Debug)]
pub(super) struct Transform {
    pub scale: [f64; 3],
    pub translate: [f64; 3],
}

impl Transform {
    pub const IDENTITY: Self = Self {
        scale: [1.0; 3],
        translate: [0.0; 3],
    };
}

/// One OBJ as the scene places it.
pub(super) struct PlacedObj {
    pub obj: LoadedObj,
    pub transform: Transform,
    /// A material for every object of the OBJ, with the scene-file line that sets it.
    pub material_override: Option<(String, usize)>,
    /// Scene file and line of the mesh entry, for errors about the placement.
    pub entry_site: Option<(String, usize)>,
}

/// Identifies a material so that every mesh using it shares one [`MaterialDesc`].
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
enum MaterialKey {
    /// Defined completely (with `type`) in the scene file.
    Scene(String),
    /// From an MTL library, possibly amended by the scene file.
    Mtl { file: String, name: String },
    /// Objects that name no material.
    Default,
    /// A `usemtl` name that no library or scene table defines: grey, with a warning.
    Undefined(String),
}

/// Meshes and the materials they use, in first-use order.
pub(super) struct Assembled {
    pub meshes: Vec<MeshDesc>,
    pub materials: Vec<MaterialDesc>,
    /// MTL libraries that were named but not found, as `file:line: name`.
    pub missing_libraries: Vec<String>,
}

/// Resolves every model's material, transforms and cleans its triangles.
pub(super) fn assemble(
    placed: Vec<PlacedObj>,
    mut scene_materials: Option<&mut TomlMaterials<'_>>,
    warnings: &mut Vec<String>,
) -> Result<Assembled, SceneError> {
    let mut materials: Vec<MaterialDesc> = Vec::new();
    let mut by_key: HashMap<MaterialKey, u32> = HashMap::new();
    let mut meshes = Vec::new();
    let mut missing_libraries = Vec::new();
    for entry in placed {
        let obj = &entry.obj;
        missing_libraries.extend(obj.missing_mtllibs.iter().cloned());
        let mut zero_area = 0usize;
        let mut without_material = 0usize;
        for model in &obj.models {
            let name = match (&entry.material_override, &model.material) {
                (Some((name, _)), _) => Some(name.as_str()),
                (None, material) => material.as_deref(),
            };
            let key = match name {
                Some(name) => {
                    let known = by_key
                        .keys()
                        .find(|k| matches!(k, MaterialKey::Undefined(n) if n == name));
                    match known {
                        Some(k) => k.clone(),
                        None => resolve_key(name, &entry, scene_materials.as_deref(), warnings)?,
                    }
                }
                None => {
                    without_material += 1;
                    MaterialKey::Default
                }
            };
            let index = match by_key.get(&key) {
                Some(&i) => i,
                None => {
                    let desc = build_material(&key, obj, scene_materials.as_deref_mut(), warnings)?;
                    let i = materials.len() as u32;
                    materials.push(desc);
                    by_key.insert(key, i);
                    i
                }
            };
            let (mesh, dropped) = place_model(model, &entry, index, warnings)?;
            zero_area += dropped;
            meshes.extend(mesh);
        }
        if zero_area > 0 {
            warnings.push(format!(
                "dropped {zero_area} zero-area triangles in {}",
                obj.file
            ));
        }
        if without_material > 0 {
            warnings.push(format!(
                "{}: {without_material} object(s) name no material (usemtl); using grey diffuse {DEFAULT_GREY}",
                obj.file
            ));
        }
    }
    Ok(Assembled {
        meshes,
        materials,
        missing_libraries,
    })
}

impl Assembled {
    /// Axis-aligned bounds of every vertex (a unit box when there are none).
    pub fn bounds(&self) -> ([f32; 3], [f32; 3]) {
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for p in self.meshes.iter().flat_map(|m| &m.positions) {
            for a in 0..3 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        if lo[0] > hi[0] {
            return ([0.0; 3], [1.0; 3]);
        }
        (lo, hi)
    }
}

/// The scene must keep some triangles, and some material it uses must emit.
pub(super) fn check_geometry_and_light(
    scene_file: &str,
    assembled: &Assembled,
) -> Result<(), SceneError> {
    if assembled.meshes.is_empty() {
        return Err(SceneError::in_file(
            scene_file,
            SceneErrorKind::Empty("no triangles with area are left in the scene".into()),
        ));
    }
    if !assembled.materials.iter().any(|m| m.emission.is_some()) {
        if let Some(first) = assembled.missing_libraries.first() {
            return Err(SceneError::in_file(
                scene_file,
                SceneErrorKind::BadValue(format!(
                    "scene has no light, and the MTL library that would define it is missing: \
                     {first} was not found"
                )),
            ));
        }
        return Err(SceneError::in_file(scene_file, SceneErrorKind::NoLight));
    }
    Ok(())
}

/// Which definition a material name resolves to: a complete scene-file material, else the
/// MTL of the OBJ (amended by the scene file if it mentions the name without `type`).
fn resolve_key(
    name: &str,
    entry: &PlacedObj,
    scene_materials: Option<&TomlMaterials<'_>>,
    warnings: &mut Vec<String>,
) -> Result<MaterialKey, SceneError> {
    let obj = &entry.obj;
    let scene_use = scene_materials.map_or(TomlMaterialUse::Absent, |s| s.usage(name));
    if scene_use == TomlMaterialUse::Complete {
        return Ok(MaterialKey::Scene(name.to_string()));
    }
    if let Some(m) = obj.mtl_materials.get(name) {
        return Ok(MaterialKey::Mtl {
            file: m.file.clone(),
            name: name.to_string(),
        });
    }
    if let (TomlMaterialUse::Amends, Some(scene)) = (scene_use, scene_materials) {
        return Err(scene.error_at_definition(
            name,
            format!(
                "material `{name}` has no `type` and no MTL library of {} defines it",
                obj.file
            ),
        ));
    }
    let mtl_note = if !obj.missing_mtllibs.is_empty() {
        format!("the MTL libraries of {} that were found", obj.file)
    } else if obj.has_mtllib {
        format!("the MTL libraries of {}", obj.file)
    } else {
        format!("an MTL library ({} names none)", obj.file)
    };
    let defined_nowhere = if scene_materials.is_some() {
        format!(
            "material `{name}` is defined neither by [material.{name}] in the scene file nor in {mtl_note}"
        )
    } else {
        format!("material `{name}` is not defined in {mtl_note}")
    };
    match (&entry.material_override, scene_materials) {
        // The scene file's own statement names it: that is the scene author's to fix.
        (Some((_, line)), Some(scene)) => {
            Err(scene.error_at_line(*line, SceneErrorKind::BadValue(defined_nowhere)))
        }
        _ => {
            // An OBJ naming a material its library lacks is common in exports: read on.
            let at = obj
                .usemtl_lines
                .get(name)
                .map_or_else(|| obj.file.clone(), |line| format!("{}:{line}", obj.file));
            warnings.push(format!(
                "{at}: {defined_nowhere}; using grey diffuse {DEFAULT_GREY}"
            ));
            Ok(MaterialKey::Undefined(name.to_string()))
        }
    }
}

fn build_material(
    key: &MaterialKey,
    obj: &LoadedObj,
    scene_materials: Option<&mut TomlMaterials<'_>>,
    warnings: &mut Vec<String>,
) -> Result<MaterialDesc, SceneError> {
    match key {
        MaterialKey::Default | MaterialKey::Undefined(_) => Ok(MaterialDesc {
            name: match key {
                MaterialKey::Undefined(name) => name.clone(),
                _ => "default".into(),
            },
            surface: SurfaceDesc::Diffuse {
                reflectance: Spectrum::Constant(DEFAULT_GREY),
            },
            emission: None,
            reflectance_texture: None,
        }),
        MaterialKey::Scene(name) => match scene_materials {
            Some(scene) => scene.build(name, None, warnings),
            None => Err(SceneError::in_file(
                &obj.file,
                SceneErrorKind::Internal(format!("scene material `{name}` without a scene file")),
            )),
        },
        MaterialKey::Mtl { name, .. } => {
            let mtl = obj.mtl_materials.get(name).ok_or_else(|| {
                SceneError::in_file(
                    &obj.file,
                    SceneErrorKind::Internal(format!("MTL material `{name}` vanished")),
                )
            })?;
            let base = material_from_mtl(mtl, warnings)?;
            match scene_materials {
                Some(scene) if scene.usage(name) == TomlMaterialUse::Amends => {
                    scene.build(name, Some(base), warnings)
                }
                _ => Ok(base),
            }
        }
    }
}

/// Applies the placement to one model: transformed positions and normals, winding kept
/// outward under mirroring scales, zero-area triangles dropped (counted), unused vertices
/// removed. `None` when no triangle is left.
fn place_model(
    model: &ObjModel,
    entry: &PlacedObj,
    material: u32,
    warnings: &mut Vec<String>,
) -> Result<(Option<MeshDesc>, usize), SceneError> {
    let Transform { scale, translate } = entry.transform;
    let file = &entry.obj.file;
    let mut positions = Vec::with_capacity(model.positions.len());
    for p in &model.positions {
        let q = [0, 1, 2].map(|a| (f64::from(p[a]) * scale[a] + translate[a]) as f32);
        if q.iter().any(|c| !c.is_finite() || c.abs() > MAX_COORDINATE) {
            let kind = SceneErrorKind::OutOfRange(format!(
                "after scale and translate, a vertex of {file} lies beyond ±{MAX_COORDINATE:e}"
            ));
            return Err(match &entry.entry_site {
                Some((scene_file, line)) => SceneError::at(scene_file, *line, kind),
                None => SceneError::in_file(file, kind),
            });
        }
        positions.push(q);
    }
    // A mirroring scale turns (v1−v0)×(v2−v0) inside out; swapping two vertices restores
    // which side the geometric normal points to relative to the surface.
    let mirrored = scale[0] * scale[1] * scale[2] < 0.0;
    let mut kept = Vec::with_capacity(model.triangles.len());
    let mut dropped = 0;
    for &[a, b, c] in &model.triangles {
        let corner = |i: u32| positions.get(i as usize).copied().unwrap_or([f32::NAN; 3]);
        if is_zero_area(corner(a), corner(b), corner(c)) {
            dropped += 1;
        } else {
            kept.push(if mirrored { [a, c, b] } else { [a, b, c] });
        }
    }
    if kept.is_empty() {
        return Ok((None, dropped));
    }

    let mut normals = Vec::new();
    if !model.normals.is_empty() {
        // Normals transform by the inverse transpose: divide by the scale, renormalise.
        let transformed: Option<Vec<[f32; 3]>> = model
            .normals
            .iter()
            .map(|n| {
                let m = [0, 1, 2].map(|a| f64::from(n[a]) / scale[a]);
                let len = (m[0] * m[0] + m[1] * m[1] + m[2] * m[2]).sqrt();
                (len.is_finite() && len > 0.0).then(|| m.map(|c| (c / len) as f32))
            })
            .collect();
        match transformed {
            Some(n) if n.len() == positions.len() => normals = n,
            _ => warnings.push(format!(
                "{file}: object `{}`: some vertex normals are zero or not finite; using face normals",
                model.name
            )),
        }
    }

    // Drop vertices only dropped triangles used, so bounds and framing ignore them.
    let mut remap = vec![u32::MAX; positions.len()];
    let mut compact_positions = Vec::with_capacity(positions.len());
    let mut compact_normals = Vec::with_capacity(normals.len());
    let uvs_kept = model.uvs.len() == positions.len();
    let mut compact_uvs = Vec::with_capacity(if uvs_kept { positions.len() } else { 0 });
    for t in &mut kept {
        for i in t.iter_mut() {
            let old = *i as usize;
            let Some(slot) = remap.get_mut(old) else {
                continue;
            };
            if *slot == u32::MAX {
                *slot = compact_positions.len() as u32;
                compact_positions.push(positions.get(old).copied().unwrap_or_default());
                if let Some(n) = normals.get(old) {
                    compact_normals.push(*n);
                }
                if uvs_kept && let Some(t) = model.uvs.get(old) {
                    compact_uvs.push(*t);
                }
            }
            *i = *slot;
        }
    }
    Ok((
        Some(MeshDesc {
            name: model.name.clone(),
            positions: compact_positions,
            normals: compact_normals,
            triangles: kept,
            material,
            uvs: compact_uvs,
        }),
        dropped,
    ))
}

/// True when the triangle's height over its longest edge is negligible next to that edge, or
/// the geometry is not finite.
pub(super) fn is_zero_area(a: [f32; 3], b: [f32; 3], c: [f32; 3]) -> bool {
    let d = |p: [f32; 3], q: [f32; 3]| [0, 1, 2].map(|i| f64::from(q[i]) - f64::from(p[i]));
    let (e0, e1, e2) = (d(a, b), d(a, c), d(b, c));
    let dot = |u: [f64; 3]| u[0] * u[0] + u[1] * u[1] + u[2] * u[2];
    let cross = [
        e0[1] * e1[2] - e0[2] * e1[1],
        e0[2] * e1[0] - e0[0] * e1[2],
        e0[0] * e1[1] - e0[1] * e1[0],
    ];
    let twice_area = dot(cross).sqrt();
    let longest_sq = dot(e0).max(dot(e1)).max(dot(e2));
    // |e0×e1| = longest · height, so this is height ≤ tolerance · longest.
    !(twice_area.is_finite() && twice_area > ZERO_AREA_RELATIVE * longest_sq)
}

/// A bare OBJ: MTL materials, a framing camera, no render defaults.
pub(super) fn load_bare_obj(
    source: &dyn FileSource,
    path: &Path,
    text: &str,
    mut warnings: Vec<String>,
) -> Result<SceneDesc, SceneError> {
    let obj = load_obj(source, path, text, &mut warnings)?;
    let file = display_name(path);
    let placed = vec![PlacedObj {
        obj,
        transform: Transform::IDENTITY,
        material_override: None,
        entry_site: None,
    }];
    let assembled = assemble(placed, None, &mut warnings)?;
    check_geometry_and_light(&file, &assembled)?;
    let (lo, hi) = assembled.bounds();
    let framing = Framing {
        lo,
        hi,
        fov_deg: AUTO_FOV_DEG,
        up: [0.0, 1.0, 0.0],
        view: FramingView::FromPlusZ,
    };
    let Assembled {
        meshes, materials, ..
    } = assembled;
    Ok(SceneDesc {
        name: scene_name(path),
        source: file,
        meshes,
        materials,
        camera: framing.camera(framing.view, DEFAULT_RESOLUTION),
        framing: Some(framing),
        render: RenderDefaults::default(),
        warnings,
    })
}

/// The file stem, for logs and metadata.
pub(super) fn scene_name(path: &Path) -> String {
    path.file_stem()
        .map_or_else(|| "scene".to_string(), |s| s.to_string_lossy().into_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_area_test_catches_collinear_repeated_and_non_finite_corners() {
        let o = [0.0; 3];
        assert!(!is_zero_area(o, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]));
        assert!(
            is_zero_area(o, [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]),
            "collinear"
        );
        assert!(is_zero_area(o, o, [0.0, 1.0, 0.0]), "repeated vertex");
        assert!(is_zero_area(o, [1.0, 0.0, 0.0], [0.5, 1e-9, 0.0]), "sliver");
        assert!(is_zero_area(o, [f32::NAN, 0.0, 0.0], [0.0, 1.0, 0.0]));
        // Small but well-shaped triangles far from the origin keep their area.
        let p = [500.0, 500.0, 500.0];
        assert!(!is_zero_area(
            p,
            [500.001, 500.0, 500.0],
            [500.0, 500.001, 500.0]
        ));
    }
}
