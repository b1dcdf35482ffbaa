//! The TOML scene file: its serde shape, and its camera, mesh, material and render sections
//! interpreted and checked, with every semantic error at its line.

use super::assemble::{
    Assembled, PlacedObj, Transform, assemble, check_geometry_and_light, scene_name,
};
use super::camera::{AUTO_FOV_DEG, DEFAULT_RESOLUTION, check_fov, check_pose, check_resolution};
use super::desc::{
    CameraDesc, ConductorFresnel, Framing, FramingView, IorDesc, MaterialDesc, RenderDefaults,
    SceneDesc, SurfaceDesc, TextureRef,
};
use super::error::{Located, SceneError, SceneErrorKind};
use super::obj::load_obj;
use super::source::{FileSource, display_name, read_foreign_text, resolve};
use super::spectra::{
    SpectrumEnv, SpectrumLibrary, SpectrumRole, as_number, as_numbers, parse_ior,
};
use super::texture::load_texture;
use crate::spectral::{Metal, Spectrum};
use crate::util::parse_duration;
use serde::Deserialize;
use std::collections::{BTreeMap, BTreeSet};
use std::ops::Range;
use std::path::Path;
use std::sync::Arc;
use toml::{Spanned, Value};

/// For a `{ texture = "file" }` value: `Some(Some(file))`, or `Some(None)` when the table
/// names a texture wrongly (not a string, or other keys beside it); `None` for any other value.
fn texture_file(value: &Value) -> Option<Option<&str>> {
    let table = value.as_table()?;
    let file = table.get("texture")?;
    Some(file.as_str().filter(|_| table.len() == 1))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, expecting = "a scene file (TOML tables)")]
struct SceneFile {
    #[serde(default)]
    spectra: Vec<Spanned<String>>,
    camera: Option<Spanned<CameraToml>>,
    #[serde(default)]
    mesh: Vec<Spanned<MeshToml>>,
    #[serde(default)]
    material: BTreeMap<String, Spanned<MaterialToml>>,
    render: Option<Spanned<RenderToml>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, expecting = "a [camera] table")]
struct CameraToml {
    position: Option<Spanned<[f64; 3]>>,
    look_at: Option<Spanned<[f64; 3]>>,
    up: Option<Spanned<[f64; 3]>>,
    focal_length_mm: Option<Spanned<f64>>,
    film_mm: Option<Spanned<[f64; 2]>>,
    fov_deg: Option<Spanned<f64>>,
    resolution: Option<Spanned<[i64; 2]>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, expecting = "a [[mesh]] table")]
struct MeshToml {
    obj: Spanned<String>,
    scale: Option<Spanned<Value>>,
    translate: Option<Spanned<[f64; 3]>>,
    material: Option<Spanned<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, expecting = "a [material.NAME] table")]
struct MaterialToml {
    #[serde(rename = "type")]
    kind: Option<Spanned<String>>,
    reflectance: Option<Spanned<Value>>,
    emission: Option<Spanned<Value>>,
    emission_scale: Option<Spanned<f64>>,
    ior: Option<Spanned<Value>>,
    ior_outside: Option<Spanned<f64>>,
    absorption: Option<Spanned<Value>>,
    roughness: Option<Spanned<f64>>,
    specular: Option<Spanned<Value>>,
    conductor: Option<Spanned<String>>,
    eta: Option<Spanned<Value>>,
    k: Option<Spanned<Value>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, expecting = "a [render] table")]
struct RenderToml {
    method: Option<Spanned<String>>,
    spp: Option<Spanned<i64>>,
    time: Option<Spanned<Value>>,
    seed: Option<Spanned<i64>>,
    max_depth: Option<Spanned<i64>>,
    photons_per_phase: Option<Spanned<i64>>,
}

/// Loads the scene file at `path` whose text is `text`.
pub(super) fn load_toml_scene(
    source: &dyn FileSource,
    path: &Path,
    text: &str,
) -> Result<SceneDesc, SceneError> {
    let file = display_name(path);
    let toml = Located { name: &file, text };
    let scene: SceneFile = toml::from_str(text).map_err(|e| {
        let kind = SceneErrorKind::Syntax(e.message().trim().to_string());
        match e.span() {
            Some(span) => toml.error(&span, kind),
            None => SceneError::in_file(&file, kind),
        }
    })?;
    let mut warnings = Vec::new();
    let camera = camera_plan(scene.camera.as_ref(), toml, &mut warnings)?;
    let render = render_defaults(scene.render.as_ref(), toml)?;

    let mut env = SpectrumEnv {
        toml,
        scene_path: path,
        source,
        library: SpectrumLibrary::default(),
    };
    for csv in &scene.spectra {
        let referrer = (file.as_str(), toml.line(&csv.span()));
        env.library
            .add_named_file(source, &resolve(path, csv.get_ref()), referrer)?;
    }

    if scene.mesh.is_empty() {
        return Err(SceneError::in_file(
            &file,
            SceneErrorKind::Empty("the scene file has no [[mesh]] entries".into()),
        ));
    }
    let mut placed = Vec::with_capacity(scene.mesh.len());
    for entry in &scene.mesh {
        let mesh = entry.get_ref();
        let obj_path = resolve(path, mesh.obj.get_ref());
        let obj_text = read_foreign_text(
            source,
            &obj_path,
            Some((&file, toml.line(&mesh.obj.span()))),
            &mut warnings,
        )?;
        let obj = load_obj(source, &obj_path, &obj_text, &mut warnings)?;
        placed.push(PlacedObj {
            obj,
            transform: transform_of(mesh, toml)?,
            material_override: mesh
                .material
                .as_ref()
                .map(|m| (m.get_ref().clone(), toml.line(&m.span()))),
            entry_site: Some((file.clone(), toml.line(&entry.span()))),
        });
    }

    let mut scene_materials = TomlMaterials {
        entries: &scene.material,
        env,
        used: BTreeSet::new(),
    };
    let assembled = assemble(placed, Some(&mut scene_materials), &mut warnings)?;
    scene_materials.check_unused(&mut warnings)?;
    check_geometry_and_light(&file, &assembled)?;
    let (camera, framing) = match camera {
        CameraPlan::Fixed(c) => (c, None),
        CameraPlan::Frame {
            resolution,
            fov_deg,
            up,
        } => {
            let (lo, hi) = assembled.bounds();
            let framing = Framing {
                lo,
                hi,
                fov_deg,
                up,
                view: FramingView::FromPlusZ,
            };
            (framing.camera(framing.view, resolution), Some(framing))
        }
    };
    let Assembled {
        meshes, materials, ..
    } = assembled;
    Ok(SceneDesc {
        name: scene_name(path),
        source: file,
        meshes,
        materials,
        camera,
        framing,
        render,
        warnings,
    })
}

/// The camera the file fixes, or what framing the geometry needs once it is loaded.
enum CameraPlan {
    Fixed(CameraDesc),
    Frame {
        resolution: [u32; 2],
        fov_deg: f32,
        up: [f32; 3],
    },
}

fn camera_plan(
    camera: Option<&Spanned<CameraToml>>,
    toml: Located<'_>,
    warnings: &mut Vec<String>,
) -> Result<CameraPlan, SceneError> {
    let Some(camera) = camera else {
        return Ok(CameraPlan::Frame {
            resolution: DEFAULT_RESOLUTION,
            fov_deg: AUTO_FOV_DEG,
            up: [0.0, 1.0, 0.0],
        });
    };
    let c = camera.get_ref();
    let out_of_range =
        |span: &Range<usize>, msg: String| toml.error(span, SceneErrorKind::OutOfRange(msg));
    let bad = |span: &Range<usize>, msg: &str| {
        toml.error(span, SceneErrorKind::BadValue(format!("camera: {msg}")))
    };

    let resolution = match &c.resolution {
        Some(r) => {
            let [w, h] = *r.get_ref();
            check_resolution(w, h).map_err(|m| out_of_range(&r.span(), format!("camera: {m}")))?
        }
        None => DEFAULT_RESOLUTION,
    };
    let fov_deg = match (&c.fov_deg, &c.focal_length_mm, &c.film_mm) {
        (Some(fov), None, None) => {
            check_fov(*fov.get_ref())
                .map_err(|m| out_of_range(&fov.span(), format!("camera: {m}")))?;
            Some(*fov.get_ref() as f32)
        }
        (None, Some(focal), Some(film)) => {
            let f = *focal.get_ref();
            let [fw, fh] = *film.get_ref();
            if !(f.is_finite() && f > 0.0) {
                return Err(out_of_range(
                    &focal.span(),
                    format!("camera: focal_length_mm {f} must be positive"),
                ));
            }
            if !(fw.is_finite() && fh.is_finite() && fw > 0.0 && fh > 0.0) {
                return Err(out_of_range(
                    &film.span(),
                    format!("camera: film_mm [{fw}, {fh}] must be positive"),
                ));
            }
            let [w, h] = resolution.map(f64::from);
            if ((fw / fh) / (w / h) - 1.0).abs() > 0.01 {
                warnings.push(format!(
                    "{}:{}: camera: film {fw} × {fh} mm and resolution {w} × {h} have different \
                     aspect ratios; the field of view follows the film along the shorter image side",
                    toml.name,
                    toml.line(&film.span())
                ));
            }
            let film_short = if w <= h { fw } else { fh };
            let fov = 2.0 * (0.5 * film_short / f).atan().to_degrees();
            check_fov(fov).map_err(|m| out_of_range(&focal.span(), format!("camera: {m}")))?;
            Some(fov as f32)
        }
        (None, None, None) => None,
        (Some(fov), _, _) => {
            return Err(bad(
                &fov.span(),
                "give either fov_deg or focal_length_mm with film_mm, not both",
            ));
        }
        (None, Some(focal), None) => {
            return Err(bad(
                &focal.span(),
                "focal_length_mm needs film_mm = [width, height]",
            ));
        }
        (None, None, Some(film)) => return Err(bad(&film.span(), "film_mm needs focal_length_mm")),
    };
    let up = c.up.as_ref().map_or([0.0, 1.0, 0.0], |u| *u.get_ref());
    let up_span = c.up.as_ref().map_or(camera.span(), |u| u.span());
    match (&c.position, &c.look_at) {
        (Some(position), Some(look_at)) => {
            let fov_deg = fov_deg.ok_or_else(|| {
                bad(
                    &camera.span(),
                    "needs fov_deg, or focal_length_mm with film_mm",
                )
            })?;
            check_pose(*position.get_ref(), *look_at.get_ref(), up)
                .map_err(|m| bad(&position.span(), &m))?;
            Ok(CameraPlan::Fixed(CameraDesc {
                position: position.get_ref().map(|v| v as f32),
                look_at: look_at.get_ref().map(|v| v as f32),
                up: up.map(|v| v as f32),
                fov_deg,
                resolution,
            }))
        }
        (None, None) => {
            // Framing first looks along −z.
            check_pose([0.0; 3], [0.0, 0.0, -1.0], up).map_err(|m| bad(&up_span, &m))?;
            Ok(CameraPlan::Frame {
                resolution,
                fov_deg: fov_deg.unwrap_or(AUTO_FOV_DEG),
                up: up.map(|v| v as f32),
            })
        }
        (Some(one), None) | (None, Some(one)) => Err(bad(
            &one.span(),
            "give both position and look_at, or neither to frame the scene automatically",
        )),
    }
}

fn render_defaults(
    render: Option<&Spanned<RenderToml>>,
    toml: Located<'_>,
) -> Result<RenderDefaults, SceneError> {
    let Some(render) = render else {
        return Ok(RenderDefaults::default());
    };
    let r = render.get_ref();
    let positive =
        |v: &Option<Spanned<i64>>, key: &str, max: i64| -> Result<Option<i64>, SceneError> {
            match v {
                None => Ok(None),
                Some(s) if (1..=max).contains(s.get_ref()) => Ok(Some(*s.get_ref())),
                Some(s) => Err(toml.error(
                    &s.span(),
                    SceneErrorKind::OutOfRange(format!(
                        "render: {key} = {} must lie in 1..={max}",
                        s.get_ref()
                    )),
                )),
            }
        };
    let method = match &r.method {
        Some(m) if m.get_ref().trim().is_empty() => {
            return Err(toml.error(
                &m.span(),
                SceneErrorKind::BadValue("render: method is empty".into()),
            ));
        }
        Some(m) => Some(m.get_ref().trim().to_string()),
        None => None,
    };
    let time_s = match &r.time {
        None => None,
        Some(t) => {
            let seconds = match t.get_ref() {
                Value::String(s) => parse_duration(s)
                    .map(|d| d.as_secs_f64())
                    .map_err(|e| e.to_string()),
                v => as_number(v)
                    .filter(|s| s.is_finite() && *s >= 0.0)
                    .ok_or_else(|| {
                        "render: time must be a duration such as \"30s\" or a number of seconds"
                            .to_string()
                    }),
            }
            .map_err(|m| toml.error(&t.span(), SceneErrorKind::BadValue(m)))?;
            if seconds <= 0.0 {
                return Err(toml.error(
                    &t.span(),
                    SceneErrorKind::OutOfRange("render: time must be positive".into()),
                ));
            }
            Some(seconds)
        }
    };
    let seed = match &r.seed {
        Some(s) if *s.get_ref() < 0 => {
            return Err(toml.error(
                &s.span(),
                SceneErrorKind::OutOfRange("render: seed must not be negative".into()),
            ));
        }
        Some(s) => Some(*s.get_ref() as u64),
        None => None,
    };
    Ok(RenderDefaults {
        method,
        spp: positive(&r.spp, "spp", i64::from(u32::MAX))?.map(|v| v as u32),
        time_s,
        seed,
        max_depth: positive(&r.max_depth, "max_depth", 65_536)?.map(|v| v as u32),
        photons_per_phase: positive(&r.photons_per_phase, "photons_per_phase", i64::MAX)?
            .map(|v| v as u64),
    })
}

fn transform_of(mesh: &MeshToml, toml: Located<'_>) -> Result<Transform, SceneError> {
    let scale = match &mesh.scale {
        None => [1.0; 3],
        Some(s) => {
            let v = match s.get_ref() {
                Value::Array(_) => as_numbers::<3>(s.get_ref()),
                v => as_number(v).map(|k| [k; 3]),
            }
            .ok_or_else(|| {
                toml.error(
                    &s.span(),
                    SceneErrorKind::BadValue("mesh: scale must be a number or [sx, sy, sz]".into()),
                )
            })?;
            if v.iter().any(|c| !c.is_finite() || *c == 0.0) {
                return Err(toml.error(
                    &s.span(),
                    SceneErrorKind::OutOfRange(
                        "mesh: scale components must be finite and non-zero".into(),
                    ),
                ));
            }
            v
        }
    };
    let translate = match &mesh.translate {
        None => [0.0; 3],
        Some(t) if t.get_ref().iter().all(|c| c.is_finite()) => *t.get_ref(),
        Some(t) => {
            return Err(toml.error(
                &t.span(),
                SceneErrorKind::OutOfRange("mesh: translate must be finite".into()),
            ));
        }
    };
    Ok(Transform { scale, translate })
}

/// How the scene file mentions a material name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum TomlMaterialUse {
    Absent,
    /// `[material.NAME]` without `type`: changes the MTL material of that name.
    Amends,
    /// `[material.NAME]` with `type`: defines it, replacing any MTL material of that name.
    Complete,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum SurfaceKind {
    Diffuse,
    Mirror,
    Dielectric,
    RoughConductor,
    RoughDielectric,
    Glossy,
    Black,
}

/// The `type` names, in the order messages list them.
const SURFACE_TYPES: &str =
    "diffuse, mirror, dielectric, rough_conductor, rough_dielectric, glossy or black";

impl SurfaceKind {
    fn of(surface: &SurfaceDesc) -> Self {
        match surface {
            SurfaceDesc::Diffuse { .. } => Self::Diffuse,
            SurfaceDesc::Mirror { .. } => Self::Mirror,
            SurfaceDesc::Dielectric { .. } => Self::Dielectric,
            SurfaceDesc::RoughConductor { .. } => Self::RoughConductor,
            SurfaceDesc::RoughDielectric { .. } => Self::RoughDielectric,
            SurfaceDesc::Glossy { .. } => Self::Glossy,
            SurfaceDesc::Black => Self::Black,
        }
    }

    fn parse(name: &str) -> Option<Self> {
        Some(match name {
            "diffuse" => Self::Diffuse,
            "mirror" => Self::Mirror,
            "dielectric" => Self::Dielectric,
            "rough_conductor" => Self::RoughConductor,
            "rough_dielectric" => Self::RoughDielectric,
            "glossy" => Self::Glossy,
            "black" => Self::Black,
            _ => return None,
        })
    }

    fn name(self) -> &'static str {
        match self {
            Self::Diffuse => "diffuse",
            Self::Mirror => "mirror",
            Self::Dielectric => "dielectric",
            Self::RoughConductor => "rough_conductor",
            Self::RoughDielectric => "rough_dielectric",
            Self::Glossy => "glossy",
            Self::Black => "black",
        }
    }
}

/// The `[material.NAME]` tables, built into materials on first use.
pub(super) struct TomlMaterials<'a> {
    entries: &'a BTreeMap<String, Spanned<MaterialToml>>,
    env: SpectrumEnv<'a>,
    used: BTreeSet<String>,
}

impl TomlMaterials<'_> {
    pub fn usage(&self, name: &str) -> TomlMaterialUse {
        match self.entries.get(name) {
            None => TomlMaterialUse::Absent,
            Some(m) if m.get_ref().kind.is_some() => TomlMaterialUse::Complete,
            Some(_) => TomlMaterialUse::Amends,
        }
    }

    pub fn error_at_definition(&self, name: &str, message: String) -> SceneError {
        match self.entries.get(name) {
            Some(m) => self
                .env
                .toml
                .error(&m.span(), SceneErrorKind::BadValue(message)),
            None => SceneError::in_file(self.env.toml.name, SceneErrorKind::BadValue(message)),
        }
    }

    pub fn error_at_line(&self, line: usize, kind: SceneErrorKind) -> SceneError {
        SceneError::at(self.env.toml.name, line, kind)
    }

    /// Tables no mesh used: a warning each, and those with a `type` are still built so that
    /// their mistakes are reported. (Without `type` they amend an MTL material that no mesh
    /// brought in, so there is nothing to build them on.)
    fn check_unused(&mut self, warnings: &mut Vec<String>) -> Result<(), SceneError> {
        let entries = self.entries;
        let unused: Vec<&String> = entries
            .keys()
            .filter(|name| !self.used.contains(*name))
            .collect();
        for name in unused {
            if self.usage(name) == TomlMaterialUse::Complete {
                self.build(name, None, warnings)?;
            }
            let line = entries
                .get(name)
                .map_or(1, |m| self.env.toml.line(&m.span()));
            warnings.push(format!(
                "{}:{line}: material `{name}` is not used by any mesh",
                self.env.toml.name
            ));
        }
        Ok(())
    }

    /// Builds material `name`: from scratch when the table has a `type`, else as `base` (its
    /// MTL material) with the table's values replacing the MTL's.
    pub fn build(
        &mut self,
        name: &str,
        base: Option<MaterialDesc>,
        warnings: &mut Vec<String>,
    ) -> Result<MaterialDesc, SceneError> {
        let Some(entry) = self.entries.get(name) else {
            return base.ok_or_else(|| {
                self.error_at_definition(name, format!("material `{name}` is not defined"))
            });
        };
        self.used.insert(name.to_string());
        let m = entry.get_ref();
        let env = &mut self.env;
        let toml = env.toml;
        let what = |key: &str| format!("material `{name}`: {key}");
        let bad =
            |span: &Range<usize>, msg: String| toml.error(span, SceneErrorKind::BadValue(msg));

        let kind = match (&m.kind, &base) {
            (Some(t), _) => match SurfaceKind::parse(t.get_ref().as_str()) {
                Some(kind) => kind,
                None => {
                    return Err(bad(
                        &t.span(),
                        format!(
                            "{}: unknown type `{}` ({SURFACE_TYPES})",
                            what("type"),
                            t.get_ref()
                        ),
                    ));
                }
            },
            (None, Some(b)) => SurfaceKind::of(&b.surface),
            (None, None) => {
                return Err(bad(
                    &entry.span(),
                    format!("material `{name}` needs a `type` ({SURFACE_TYPES})"),
                ));
            }
        };
        let applies = |key: &str, span: Option<Range<usize>>, fits: bool| match span {
            Some(span) if !fits => Err(bad(
                &span,
                format!(
                    "{}: does not apply to a {} material",
                    what(key),
                    kind.name()
                ),
            )),
            _ => Ok(()),
        };
        let opaque = matches!(
            kind,
            SurfaceKind::Diffuse
                | SurfaceKind::Mirror
                | SurfaceKind::RoughConductor
                | SurfaceKind::Glossy
        );
        applies(
            "reflectance",
            m.reflectance.as_ref().map(Spanned::span),
            opaque,
        )?;
        let rough = matches!(
            kind,
            SurfaceKind::RoughConductor | SurfaceKind::RoughDielectric | SurfaceKind::Glossy
        );
        applies("roughness", m.roughness.as_ref().map(Spanned::span), rough)?;
        applies(
            "specular",
            m.specular.as_ref().map(Spanned::span),
            kind == SurfaceKind::Glossy,
        )?;
        let conductor = kind == SurfaceKind::RoughConductor;
        applies(
            "conductor",
            m.conductor.as_ref().map(Spanned::span),
            conductor,
        )?;
        applies("eta", m.eta.as_ref().map(Spanned::span), conductor)?;
        applies("k", m.k.as_ref().map(Spanned::span), conductor)?;
        let dielectric = matches!(kind, SurfaceKind::Dielectric | SurfaceKind::RoughDielectric);
        applies("ior", m.ior.as_ref().map(Spanned::span), dielectric)?;
        applies(
            "ior_outside",
            m.ior_outside.as_ref().map(Spanned::span),
            dielectric,
        )?;
        applies(
            "absorption",
            m.absorption.as_ref().map(Spanned::span),
            dielectric,
        )?;

        let mut texture = None;
        let reflectance = match &m.reflectance {
            Some(v) if texture_file(v.get_ref()).is_some() => {
                if !matches!(kind, SurfaceKind::Diffuse | SurfaceKind::Glossy) {
                    return Err(bad(
                        &v.span(),
                        format!(
                            "{}: a texture is for diffuse and glossy materials, not {}",
                            what("reflectance"),
                            kind.name()
                        ),
                    ));
                }
                let file = texture_file(v.get_ref()).flatten().ok_or_else(|| {
                    bad(
                        &v.span(),
                        format!(
                            "{}: write {{ texture = \"file.png\" }} (a PNG or JPEG file, nothing else in the table)",
                            what("reflectance")
                        ),
                    )
                })?;
                let loaded = load_texture(env.source, &resolve(env.scene_path, file))
                    .map_err(|msg| bad(&v.span(), format!("{}: {msg}", what("reflectance"))))?;
                // The plain reflectance stands for the texture's brightest channel (what the
                // glossy energy check needs); the texture replaces it everywhere else.
                let brightest = loaded.max_linear.iter().copied().fold(0.0f32, f32::max);
                texture = Some(TextureRef {
                    texture: Arc::new(loaded),
                    scale: 1.0,
                });
                Some(Spectrum::Constant(brightest))
            }
            Some(v) => {
                Some(env.spectrum(v, SpectrumRole::Reflectance, &what("reflectance"), warnings)?)
            }
            None => None,
        };
        let reflectance_given = reflectance.is_some();
        let specular = match &m.specular {
            Some(v) => {
                Some(env.spectrum(v, SpectrumRole::Reflectance, &what("specular"), warnings)?)
            }
            None => None,
        };
        let eta = match &m.eta {
            Some(v) => Some(env.spectrum(v, SpectrumRole::Absorption, &what("eta"), warnings)?),
            None => None,
        };
        let extinction = match &m.k {
            Some(v) => Some(env.spectrum(v, SpectrumRole::Absorption, &what("k"), warnings)?),
            None => None,
        };
        let roughness = match &m.roughness {
            Some(v) if v.get_ref().is_finite() && (0.0..=1.0).contains(v.get_ref()) => {
                Some(*v.get_ref() as f32)
            }
            Some(v) => {
                return Err(toml.error(
                    &v.span(),
                    SceneErrorKind::OutOfRange(format!(
                        "{}: {} must lie in [0, 1] (GGX α)",
                        what("roughness"),
                        v.get_ref()
                    )),
                ));
            }
            None => None,
        };
        let absorption = match &m.absorption {
            Some(v) => {
                Some(env.spectrum(v, SpectrumRole::Absorption, &what("absorption"), warnings)?)
            }
            None => None,
        };
        let emission = match &m.emission {
            Some(v) => {
                Some(env.spectrum(v, SpectrumRole::Emission, &what("emission"), warnings)?)
            }
            None => None,
        };
        let ior = m
            .ior
            .as_ref()
            .map(|v| parse_ior(toml, v, &what("ior")))
            .transpose()?;
        let ior_outside = match &m.ior_outside {
            Some(v) if v.get_ref().is_finite() && *v.get_ref() >= 1.0 => Some(*v.get_ref() as f32),
            Some(v) => {
                return Err(toml.error(
                    &v.span(),
                    SceneErrorKind::OutOfRange(format!(
                        "{}: {} is below 1 (vacuum)",
                        what("ior_outside"),
                        v.get_ref()
                    )),
                ));
            }
            None => None,
        };
        let emission_scale = match &m.emission_scale {
            Some(v) if v.get_ref().is_finite() && *v.get_ref() >= 0.0 => {
                Some((*v.get_ref() as f32, v.span()))
            }
            Some(v) => {
                return Err(toml.error(
                    &v.span(),
                    SceneErrorKind::OutOfRange(format!(
                        "{}: {} must be finite and not negative",
                        what("emission_scale"),
                        v.get_ref()
                    )),
                ));
            }
            None => None,
        };

        let (base_surface, base_emission, base_texture) = match base {
            Some(b) => (Some(b.surface), b.emission, b.reflectance_texture),
            None => (None, None, None),
        };
        // A reflectance the table gives replaces the MTL's texture too.
        let texture = if reflectance_given {
            texture
        } else {
            base_texture
        };
        let base_reflectance = match &base_surface {
            Some(
                SurfaceDesc::Diffuse { reflectance }
                | SurfaceDesc::Mirror { reflectance }
                | SurfaceDesc::Glossy { reflectance, .. },
            ) => Some(reflectance.clone()),
            _ => None,
        };
        let base_roughness = match &base_surface {
            Some(
                SurfaceDesc::RoughConductor { roughness, .. }
                | SurfaceDesc::RoughDielectric { roughness, .. }
                | SurfaceDesc::Glossy { roughness, .. },
            ) => Some(*roughness),
            _ => None,
        };
        let needs_roughness = || {
            roughness.or(base_roughness).ok_or_else(|| {
                bad(
                    &entry.span(),
                    format!(
                        "material `{name}`: a {} material needs `roughness` (GGX α in [0, 1])",
                        kind.name()
                    ),
                )
            })
        };
        let surface = match kind {
            SurfaceKind::Diffuse => SurfaceDesc::Diffuse {
                reflectance: reflectance.or(base_reflectance).ok_or_else(|| {
                    bad(
                        &entry.span(),
                        format!("material `{name}`: a diffuse material needs `reflectance`"),
                    )
                })?,
            },
            SurfaceKind::Mirror => SurfaceDesc::Mirror {
                reflectance: reflectance
                    .or(base_reflectance)
                    .unwrap_or(Spectrum::Constant(1.0)),
            },
            SurfaceKind::RoughConductor => {
                let fresnel = match (reflectance, &m.conductor, eta, extinction) {
                    (Some(r), None, None, None) => ConductorFresnel::Reflectance(r),
                    (None, Some(metal), None, None) => {
                        let found = Metal::parse(metal.get_ref()).ok_or_else(|| {
                            bad(
                                &metal.span(),
                                format!(
                                    "{}: unknown metal `{}` (measured tables: {})",
                                    what("conductor"),
                                    metal.get_ref(),
                                    Metal::ALL.map(Metal::symbol).join(", ")
                                ),
                            )
                        })?;
                        let (eta, k) = found.index();
                        ConductorFresnel::Index { eta, k }
                    }
                    (None, None, Some(eta), Some(k)) => ConductorFresnel::Index { eta, k },
                    (None, None, None, None) => match base_surface {
                        Some(SurfaceDesc::RoughConductor { fresnel, .. }) => fresnel,
                        _ => ConductorFresnel::Reflectance(Spectrum::Constant(1.0)),
                    },
                    _ => {
                        return Err(bad(
                            &entry.span(),
                            format!(
                                "material `{name}`: give one of `reflectance`, `conductor` \
                                 (a metal) or both `eta` and `k`"
                            ),
                        ));
                    }
                };
                SurfaceDesc::RoughConductor {
                    roughness: needs_roughness()?,
                    fresnel,
                }
            }
            SurfaceKind::Glossy => {
                let base_specular = match &base_surface {
                    Some(SurfaceDesc::Glossy { specular, .. }) => Some(specular.clone()),
                    _ => None,
                };
                let reflectance = reflectance.or(base_reflectance).ok_or_else(|| {
                    bad(
                        &entry.span(),
                        format!("material `{name}`: a glossy material needs `reflectance`"),
                    )
                })?;
                let specular = specular.or(base_specular).ok_or_else(|| {
                    bad(
                        &entry.span(),
                        format!("material `{name}`: a glossy material needs `specular`"),
                    )
                })?;
                let worst = (0..=470)
                    .map(|i| {
                        let l = 360.0 + i as f32;
                        reflectance.eval(l) + specular.eval(l)
                    })
                    .fold(0.0f32, f32::max);
                if worst > 1.0 + 1e-4 {
                    return Err(bad(
                        &entry.span(),
                        format!(
                            "material `{name}`: reflectance + specular reaches {worst:.3} > 1; a \
                             glossy surface cannot reflect more than it receives"
                        ),
                    ));
                }
                SurfaceDesc::Glossy {
                    reflectance,
                    specular,
                    roughness: needs_roughness()?,
                }
            }
            SurfaceKind::Dielectric | SurfaceKind::RoughDielectric => {
                let (base_ior, base_outside, base_absorption) = match base_surface {
                    Some(
                        SurfaceDesc::Dielectric {
                            ior,
                            ior_outside,
                            absorption,
                        }
                        | SurfaceDesc::RoughDielectric {
                            ior,
                            ior_outside,
                            absorption,
                            ..
                        },
                    ) => (ior, ior_outside, absorption),
                    _ => (IorDesc::Constant(1.5), 1.0, None),
                };
                let ior = ior.unwrap_or(base_ior);
                let ior_outside = ior_outside.unwrap_or(base_outside);
                if ior == IorDesc::Constant(ior_outside) {
                    warnings.push(format!(
                        "{}:{}: material `{name}`: ior equals ior_outside, so the interface is invisible",
                        toml.name,
                        toml.line(&entry.span())
                    ));
                }
                let absorption = absorption
                    .or(base_absorption)
                    .filter(|a| a.max_value() > 0.0);
                if kind == SurfaceKind::RoughDielectric {
                    SurfaceDesc::RoughDielectric {
                        roughness: needs_roughness()?,
                        ior,
                        ior_outside,
                        absorption,
                    }
                } else {
                    SurfaceDesc::Dielectric {
                        ior,
                        ior_outside,
                        absorption,
                    }
                }
            }
            SurfaceKind::Black => SurfaceDesc::Black,
        };
        let emission = match (emission.or(base_emission), emission_scale) {
            (Some(e), Some((scale, _))) => Some(e.scaled(scale)),
            (Some(e), None) => Some(e),
            (None, Some((_, span))) => {
                return Err(bad(
                    &span,
                    format!("{}: there is no emission to scale", what("emission_scale")),
                ));
            }
            (None, None) => None,
        };
        Ok(MaterialDesc {
            name: name.to_string(),
            surface,
            emission: emission.filter(|e| e.max_value() > 0.0),
            reflectance_texture: texture
                .filter(|_| matches!(kind, SurfaceKind::Diffuse | SurfaceKind::Glossy)),
        })
    }
}
