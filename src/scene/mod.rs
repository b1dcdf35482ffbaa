//! Scene files to plain data: TOML scene files, bare OBJ/MTL, the built-in Cornell box.
//! Every error names the file and, where known, the line. Knows nothing of rendering.
//!
//! [`load_scene`] picks the format by extension: `.toml` is a scene file, `.obj` a bare OBJ
//! with its MTL libraries. [`load_scene_from`] does the same through any [`FileSource`], which
//! is how [`builtin_cornell_box`] loads its embedded files. Relative paths inside a file
//! resolve against that file's directory. Problems the loader can fix or ignore (zero-area
//! triangles, colours above 1, unused materials …) become lines in [`SceneDesc::warnings`].
//!
//! # Scene file (TOML)
//!
//! Unknown keys are errors. Units are those of the OBJ files (the Cornell box uses mm).
//!
//! ```toml
//! spectra = ["spectra.csv"]          # optional: CSV spectrum tables, see below
//!
//! [camera]                           # optional: without it the scene is framed (see below)
//! position = [278, 273, -800]
//! look_at = [278, 273, 0]
//! up = [0, 1, 0]                     # optional, default +y
//! focal_length_mm = 35               # with film_mm = [width, height] ...
//! film_mm = [25, 25]
//! # fov_deg = 39.3                   # ... or the full field of view in degrees along the
//!                                    # shorter image side: exactly one of the two
//! resolution = [256, 256]            # optional, default [512, 512]
//!
//! [[mesh]]                           # one or more
//! obj = "cornell-box.obj"            # relative to this file
//! scale = 1.0                        # optional: a number or [sx, sy, sz], non-zero
//! translate = [0, 0, 0]              # optional, applied after scale
//! material = "white"                 # optional: the material of every object of this OBJ
//!
//! [material.white]                   # keyed by the OBJ's `usemtl` names
//! type = "diffuse"                   # diffuse | mirror | dielectric | rough_conductor |
//!                                    # rough_dielectric | glossy | black
//! reflectance = "white"              # a spectrum (below), or { texture = "wood.png" }
//!
//! [material.reflector]
//! type = "rough_conductor"           # GGX microfacet metal
//! roughness = 0.2                    # GGX α in [0, 1]
//! conductor = "Al"                   # measured n, k: Al, Ag, Au, Cu; or eta = …, k = …
//!                                    # (spectra), or reflectance = … (angle-free Fresnel)
//!
//! [material.diffuser]
//! type = "rough_dielectric"          # frosted glass: GGX microfacets on an interface
//! roughness = 0.3
//! ior = 1.5                          # ior_outside, absorption as for dielectric
//!
//! [material.paint]
//! type = "glossy"                    # Lambertian base + GGX lobe without Fresnel
//! reflectance = 0.5                  # the base (or a texture)
//! specular = 0.3                     # the lobe's weight; reflectance + specular ≤ 1
//! roughness = 0.1
//!
//! [material.light]
//! type = "black"
//! emission = "light_emission"        # spectral radiance; any type may emit
//! emission_scale = 1.0               # optional factor on the emission
//!
//! [material.glass]
//! type = "dielectric"
//! ior = 1.5                          # or { cauchy = [a, b_um2] }, or
//!                                    # { sellmeier = { b = [b1, b2, b3], c_um2 = [c1, c2, c3] } }
//! ior_outside = 1.0                  # optional: index on the side the normal points to
//! absorption = 0.0                   # optional spectrum, per scene unit of length
//!
//! [render]                           # optional defaults; command-line flags override them
//! method = "imphoton"
//! spp = 64
//! time = "30s"                       # a duration ("250ms", "30s", "5m", "1h") or seconds
//! seed = 1
//! max_depth = 64
//! photons_per_phase = 1000000
//! ```
//!
//! **Materials.** A name is looked up first in the scene file, then in the MTL libraries of
//! the OBJ that uses it. `[material.NAME]` with a `type` defines the material outright and
//! replaces any MTL material of that name; without `type` it amends the MTL material (its
//! surface type stays; the keys given replace the MTL's values; `emission_scale` alone scales
//! the MTL's `Ke`). Fields per type: `diffuse` needs `reflectance`; `mirror` takes
//! `reflectance` (default 1); `dielectric` takes `ior` (default 1.5, at least 1 everywhere:
//! use `ior_outside` for an interface where the outside is denser), `ior_outside` (default 1)
//! and `absorption`; `rough_conductor` needs `roughness` and takes one of `conductor` (a
//! metal with measured tables: `Al`, `Ag`, `Au`, `Cu`), `eta` with `k`, or `reflectance`
//! (default 1); `rough_dielectric` needs `roughness` and takes what `dielectric` takes;
//! `glossy` needs `reflectance`, `specular` and `roughness` (`f = ρ/π + specular·D·G/(4 cos
//! θᵢ cos θₒ)`, reflectance + specular ≤ 1 at every wavelength); `black` takes none.
//!
//! **Roughness** is the GGX (Trowbridge–Reitz) α, the RMS slope of the microfacets: 0.01 is
//! nearly polished, 0.1 glossy, 0.3 satin, 0.5 and above matte. Below 0.001 a rough conductor
//! is a mirror and a rough dielectric smooth glass (the lobes converge to them). Masking is
//! Smith's, sampling by visible normals (Heitz 2018). Glossy lobes of α ≥ 0.25 (and every
//! lobe with a diffuse base) hold imphotons; narrower ones and rough transmission are followed
//! by camera paths to the next vertex.
//!
//! **Textures**: `reflectance = { texture = "file.png" }` (diffuse and glossy; PNG or JPEG,
//! relative to the scene file) replaces the reflectance by the image at the mesh's texture
//! coordinates (OBJ `vt`; v points up the image; coordinates repeat), filtered bilinearly;
//! texels are decoded from sRGB and uplifted to spectra once, at load. `emission` and `emission_scale` go with any type. A key
//! that does not apply to the type is an error; a table no mesh uses is a warning. Names with
//! dots or spaces need quotes: `[material."my glass"]`.
//!
//! **Spectrum values** (reflectance, emission, absorption):
//! - a number: constant;
//! - a string: a column of the `spectra` CSV files, or a CIE illuminant `E`, `A`, `D65`,
//!   `F1`…`F12`, `TL84` (= F11); a column named like an illuminant is an error;
//! - `{ rgb = [r, g, b] }`: linear Rec.709 uplifted to a smooth spectrum (reflectance: bounded
//!   sigmoid, components above 1 clamped with a warning; emission: sigmoid × D65, any
//!   magnitude; absorption: sigmoid scaled to the largest component);
//! - `{ blackbody = 3000 }`: Planck's law in kelvin (100–1e6), normalised to 1 at its peak;
//! - `{ name = "white" }`: as the string form, so that it can take a `scale`;
//! - `{ illuminant = "D65" }`: a CIE illuminant (D65 and A are 100 at 560 nm);
//! - `{ csv = "file.csv", column = "name" }`: a column of any CSV file;
//! - `{ lambda_nm = [...], values = [...] }`: piecewise linear, zero outside the knots.
//!
//! Every table form takes an optional `scale = k` (k ≥ 0). Spectra must be finite and
//! non-negative over 360–830 nm; reflectances above 1 anywhere are errors (only RGB clamps).
//!
//! **CSV spectrum files**: a header `wavelength_nm,<name>,<name>…`, then one row per
//! wavelength with one number per header cell; wavelengths strictly increase; at least two
//! rows; blank lines and lines starting with `#` are skipped. Each column is piecewise linear
//! and zero outside its first and last wavelength.
//!
//! **Limits**: resolution 1 to 16384 pixels per side and at most 2^26 pixels; field of view
//! strictly between 0° and 179°; focal length and film positive; camera position distinct
//! from look_at and up not parallel to the view direction; coordinates within ±1e12.
//!
//! # Bare OBJ and MTL
//!
//! A `.obj` loads with its MTL libraries (`mtllib`, names separated by whitespace, or one name
//! with spaces when that file exists). Files are read as real exporters write them: UTF-8 with
//! or without a byte-order mark, UTF-16 with one, or Windows-1252 when the bytes are not UTF-8
//! (a warning); CRLF or LF; tabs and indentation; `#` begins a comment after any statement (in
//! statements that take a name, only a `#` that starts a word does, so `Material#25` is a
//! name); keys in any case (`kd`, `MAP_KD`). Faces are triangulated as fans; negative indices
//! count back; `vt u` takes v = 0; vertex normals are kept when every vertex of an object has
//! one. Points, lines, free-form geometry and unknown statements are skipped with one warning
//! per keyword (first line and count). Zero-area triangles are dropped with one warning per
//! file; objects left without triangles disappear.
//!
//! Referenced files (MTL libraries, textures) are found as written, with `\` read as `/`,
//! relative to the referring file; then ignoring case; then as a bare file name beside it
//! (exporters write the author's absolute paths). Found elsewhere or missing is a warning; a
//! missing MTL's materials, and any `usemtl` name nothing defines, render grey diffuse 0.5.
//!
//! MTL materials follow the `illum` model (the MTL spec's table, as tinyobjloader, Assimp and
//! Blender read it):
//!
//! | `illum` | surface | notes |
//! |---|---|---|
//! | 0, 1 | diffuse `Kd` (black `Kd`: absorber) | `Tf`, `Ni`, `d`, `Tr` never transmit; `d` < 1 / `Tr` > 0 warns |
//! | 2, 10; above 10 (warned) | as 0 and 1; with `Ks` > 0 the Phong rule (below) | as 0 and 1 |
//! | 3, 5, 8 | mirror of `Ks` (`Kd` when `Ks` is black) | |
//! | 4, 6, 7, 9 | clear dielectric of index `Ni` (default 1.5, `Ni 0` = unset; below 1 an error) in air | `Tf` ignored, warned |
//! | none | as 2, but `d` < 1 (or `Tr` > 0) makes the clear dielectric (warned) | |
//! | any | `Ke` non-zero emits that RGB radiance (illuminant uplift); a `Ke`-only lamp is black | |
//!
//! **The Phong rule** (one exact rule, so any renderer can reproduce it): an opaque model with
//! `Ks` > 0 is `Kd`·Lambert + `Ks`·GGX lobe (no Fresnel, lobe reflectance 1) with
//! α = √(2 / (`Ns` + 2)) (`Ns` missing: 0); where a channel of `Kd` + `Ks` exceeds 1, both are
//! scaled by 1 / max(`Kd` + `Ks`), with a warning. In Mitsuba 3 it is a `blendbsdf` of weight
//! w = Ks/(Kd + Ks) of `diffuse` (Kd/(1 − w)) and `roughconductor` (material "none",
//! Ks/w, GGX α).
//!
//! `map_Kd` (PNG or JPEG) replaces `Kd` by the texture at the mesh's `vt` (as above; with the
//! Phong rule the texture's brightest channel stands for `Kd` in the scaling); an unreadable
//! one is a warning and the plain `Kd`. `Kd` components above 1 are clamped with a warning,
//! negative ones are errors; no `Kd` gives grey 0.5 with a warning. Colour lines take 3
//! numbers or 1 (grey); `Kd spectral …`/`xyz`, PBR keys and texture statements without a file
//! are skipped with a warning. Other maps (`map_Ks`, bump, alpha …) are not rendered: each kind
//! is one warning per file naming the approximation. Objects without `usemtl` get a grey
//! diffuse 0.5 with a warning.
//!
//! **Automatic camera.** The camera of a bare OBJ (and of a scene file without
//! `position`/`look_at`) frames the bounding box from +z looking along −z (the OBJ convention:
//! most exports face +z), up +y, fov 40° along the shorter side (or the file's fov),
//! resolution 512 × 512 (or the file's), at the distance where the near face of the box fills
//! the view with a 5 % margin. [`SceneDesc::framing`] keeps what is needed to frame it from
//! another [`FramingView`]; the command line probes whether +z sees a lit surface and turns
//! the camera to the view that sees the most light when it does not (this replaces the
//! earlier framing from −z).
//!
//! A scene in which nothing emits is an error ([`SceneErrorKind::NoLight`]).

mod assemble;
mod camera;
mod desc;
mod error;
mod mtl;
mod obj;
mod source;
mod spectra;
mod statements;
mod texture;
mod toml_scene;

pub use camera::{camera_override_text, parse_camera_override};
pub use desc::{
    CameraDesc, ConductorFresnel, Framing, FramingView, IorDesc, MaterialDesc, MeshDesc,
    RenderDefaults, SceneDesc, SurfaceDesc, TextureDesc, TextureRef,
};
pub use error::{SceneError, SceneErrorKind};
pub use source::{DiskSource, FileSource, MemorySource};
pub use texture::{srgb_to_linear, texture_from_srgb8};

use source::{read_foreign_text, read_text};
use std::path::Path;

/// Loads the scene file (`.toml`) or bare OBJ (`.obj`) at `path` from disk.
pub fn load_scene(path: &Path) -> Result<SceneDesc, SceneError> {
    load_path(&DiskSource, path)
}

/// Loads the scene at `path` with every file read through `source`.
pub fn load_scene_from(source: &dyn FileSource, path: &str) -> Result<SceneDesc, SceneError> {
    load_path(source, Path::new(path))
}

fn load_path(source: &dyn FileSource, path: &Path) -> Result<SceneDesc, SceneError> {
    let extension = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match extension.as_deref() {
        Some("toml") => {
            let text = read_text(source, path, None)?;
            toml_scene::load_toml_scene(source, path, &text)
        }
        Some("obj") => {
            let mut warnings = Vec::new();
            let text = read_foreign_text(source, path, None, &mut warnings)?;
            assemble::load_bare_obj(source, path, &text, warnings)
        }
        other => Err(SceneError::in_file(
            &path.display().to_string(),
            SceneErrorKind::Unsupported(format!(
                "unknown scene file type {}: expected .toml (scene file) or .obj",
                other.map_or_else(|| "(no extension)".to_string(), |e| format!("`.{e}`"))
            )),
        )),
    }
}

/// The measured Cornell box (`scenes/cornell-box/`), embedded in the binary and loaded through
/// the same scene-file path as files on disk.
pub fn builtin_cornell_box() -> SceneDesc {
    const DIR: &str = "cornell-box";
    let files = MemorySource::new()
        .with_file(
            "cornell-box/scene.toml",
            include_bytes!("../../scenes/cornell-box/scene.toml").as_slice(),
        )
        .with_file(
            "cornell-box/cornell-box.obj",
            include_bytes!("../../scenes/cornell-box/cornell-box.obj").as_slice(),
        )
        .with_file(
            "cornell-box/cornell-box.mtl",
            include_bytes!("../../scenes/cornell-box/cornell-box.mtl").as_slice(),
        )
        .with_file(
            "cornell-box/spectra.csv",
            include_bytes!("../../scenes/cornell-box/spectra.csv").as_slice(),
        );
    let mut scene = load_path(&files, &Path::new(DIR).join("scene.toml"))
        .expect("the embedded Cornell box (scenes/cornell-box/) is broken: fix the files");
    scene.name = DIR.to_string();
    scene.source = "<built-in cornell-box>".to_string();
    scene
}

#[cfg(test)]
mod tests;
