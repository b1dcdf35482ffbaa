//! MTL material libraries: comments and odd key case cleaned, a guard scan ahead of tobj (which
//! panics on short colour lines), the `illum` rules that turn an MTL material into a
//! [`MaterialDesc`], and the warnings that say what those rules approximate.

use super::desc::{IorDesc, MaterialDesc, SurfaceDesc, TextureDesc, TextureRef};
use super::error::{SceneError, SceneErrorKind};
use super::source::{FileSource, Found, display_name, locate};
use super::statements::{Language, Skipped, clean_statements};
use super::texture::load_texture;
use crate::spectral::{Spectrum, rgb_illuminant_spectrum, rgb_reflectance_spectrum};
use std::borrow::Cow;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;
use std::sync::Arc;

/// Reflectance of objects that name no material, and of MTL materials without `Kd`.
pub(super) const DEFAULT_GREY: f32 = 0.5;
/// Index of MTL dielectrics without `Ni` (or with the `Ni 0` some exporters write for "unset").
const DEFAULT_IOR: f32 = 1.5;
/// Material names listed in one aggregated warning before "…".
const NAMES_SHOWN: usize = 3;

/// One material of an MTL file, with the lines its values came from.
#[derive(Debug)]
pub(super) struct MtlMaterial {
    pub file: String,
    pub name: String,
    pub lines: MtlLines,
    pub data: tobj::Material,
    /// The decoded `map_Kd`, when it names a readable PNG or JPEG.
    pub diffuse_texture: Option<Arc<TextureDesc>>,
}

/// Line of the `newmtl` and of each key the conversion looks at, and the texture maps.
#[derive(Clone, Debug, Default)]
pub(super) struct MtlLines {
    pub newmtl: usize,
    kd: Option<usize>,
    ks: Option<usize>,
    ke: Option<usize>,
    tf: Option<usize>,
    ni: Option<usize>,
    d: Option<usize>,
    tr: Option<usize>,
    illum: Option<usize>,
    /// `(key, file name, line)` of each texture map.
    textures: Vec<(String, String, usize)>,
}

/// What an MTL material is, decided by its `illum` model (the MTL spec's table, as
/// tinyobjloader, Assimp and Blender read it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum MtlKind {
    /// illum 0, 1, 2, 10 (and unknown models): `Kd`, never transmitting.
    Opaque,
    /// illum 3, 5, 8: a mirror of reflectance `Ks`.
    Mirror,
    /// illum 4, 6, 7, 9 (or no illum with `d` < 1): clear glass of index `Ni`.
    Glass,
}

impl MtlMaterial {
    fn illum(&self) -> Option<u8> {
        self.data.illumination_model
    }

    /// `d`, or `1 − Tr` when only `Tr` is given, with the line and key it came from.
    fn dissolve(&self) -> Option<(f32, Option<usize>, &'static str)> {
        match (self.data.dissolve, self.data.unknown_param.get("Tr")) {
            (Some(d), _) => Some((d, self.lines.d, "d")),
            (None, Some(tr)) => tr
                .split_whitespace()
                .next()
                .and_then(|t| t.parse::<f32>().ok())
                .map(|t| (1.0 - t, self.lines.tr, "Tr")),
            (None, None) => None,
        }
    }

    fn is_see_through(&self) -> bool {
        self.dissolve().is_some_and(|(d, _, _)| d < 1.0)
    }

    pub(super) fn kind(&self) -> MtlKind {
        match self.illum() {
            Some(3 | 5 | 8) => MtlKind::Mirror,
            Some(4 | 6 | 7 | 9) => MtlKind::Glass,
            None if self.is_see_through() => MtlKind::Glass,
            _ => MtlKind::Opaque,
        }
    }

    /// Whether `Ks` carries a specular lobe that the Lambertian reading drops.
    fn has_gloss(&self) -> bool {
        self.kind() == MtlKind::Opaque
            && !matches!(self.illum(), Some(0 | 1))
            && self
                .data
                .specular
                .is_some_and(|ks| ks.iter().any(|&c| c > 0.0))
    }
}

/// Runs a third-party parser, turning a panic into an error instead of unwinding into the
/// caller (tobj 4.0.5 unwraps on some malformed input).
pub(super) fn guard_panics<T>(
    file: &str,
    parser: &str,
    run: impl FnOnce() -> T,
) -> Result<T, SceneError> {
    catch_unwind(AssertUnwindSafe(run)).map_err(|payload| {
        let message = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".into());
        SceneError::in_file(
            file,
            SceneErrorKind::Internal(format!(
                "{parser} panicked ({message}); the file is probably malformed"
            )),
        )
    })
}

/// Parses the MTL file at `path` (its text `text`) into its materials, in file order. What the
/// loader approximates or skips becomes warnings, one per kind of thing per file.
pub(super) fn parse_mtl(
    source: &dyn FileSource,
    path: &Path,
    text: &str,
    warnings: &mut Vec<String>,
) -> Result<Vec<MtlMaterial>, SceneError> {
    let file = display_name(path);
    let file = file.as_str();
    let cleaned = clean_statements(text, Language::Mtl);
    for (key, line, count) in &cleaned.unknown {
        let times = if *count == 1 {
            String::new()
        } else {
            format!(" ({count} lines)")
        };
        warnings.push(format!(
            "{file}:{line}: unknown MTL statement `{key}` skipped{times}"
        ));
    }
    let mut skipped = Skipped::default();
    let scanned = scan_mtl(file, &cleaned.text, &mut skipped)?;
    skipped.into_warnings(file, warnings);
    let parsed = guard_panics(file, "the MTL parser (tobj)", || {
        tobj::load_mtl_buf(&mut scanned.text.as_bytes())
    })?;
    let (materials, _) = parsed.map_err(|e| {
        SceneError::in_file(
            file,
            SceneErrorKind::Syntax(format!("MTL parse error: {e}")),
        )
    })?;
    let mut records = scanned.records.into_iter();
    let mut materials: Vec<MtlMaterial> = materials
        .into_iter()
        .map(|data| {
            // tobj keeps every named `newmtl` in order, as the scan does; match by name anyway.
            let lines = match records.next() {
                Some((name, lines)) if name == data.name => lines,
                _ => MtlLines::default(),
            };
            MtlMaterial {
                file: file.to_string(),
                name: data.name.clone(),
                lines,
                data,
                diffuse_texture: None,
            }
        })
        .collect();
    note_approximations(file, &materials, warnings);
    note_texture_files(source, path, &materials, warnings);
    load_diffuse_textures(source, path, &mut materials, warnings);
    Ok(materials)
}

/// Decodes each `map_Kd` once per file it names (missing files were warned about already);
/// an unreadable one is a warning, and its materials keep their plain `Kd`.
fn load_diffuse_textures(
    source: &dyn FileSource,
    path: &Path,
    materials: &mut [MtlMaterial],
    warnings: &mut Vec<String>,
) {
    let mut loaded: Vec<(String, Option<Arc<TextureDesc>>)> = Vec::new();
    for m in materials.iter_mut() {
        let Some((_, name, line)) = m.lines.textures.iter().find(|(k, _, _)| k == "map_Kd") else {
            continue;
        };
        if let Some((_, t)) = loaded.iter().find(|(n, _)| n == name) {
            m.diffuse_texture = t.clone();
            continue;
        }
        let found = match locate(source, path, name) {
            Found::Exact(p) | Found::Elsewhere { path: p, .. } => Some(p),
            Found::Missing(_) => None,
        };
        let texture = found.and_then(|p| match load_texture(source, &p) {
            Ok(t) => Some(Arc::new(t)),
            Err(msg) => {
                warnings.push(format!(
                    "{}:{line}: {msg}; material `{}` uses its plain `Kd`",
                    m.file, m.name
                ));
                None
            }
        });
        loaded.push((name.clone(), texture.clone()));
        m.diffuse_texture = texture;
    }
}

/// Materials of one file that share a property, for one warning naming a few of them.
#[derive(Default)]
struct Grouped {
    first_line: Option<usize>,
    names: Vec<String>,
}

impl Grouped {
    fn add(&mut self, m: &MtlMaterial, line: Option<usize>) {
        let line = line.unwrap_or(m.lines.newmtl);
        self.first_line = Some(self.first_line.map_or(line, |l| l.min(line)));
        self.names.push(m.name.clone());
    }

    fn warn(self, file: &str, what: &str, consequence: &str, warnings: &mut Vec<String>) {
        let Some(line) = self.first_line else {
            return;
        };
        let n = self.names.len();
        let mut shown: Vec<String> = self
            .names
            .iter()
            .take(NAMES_SHOWN)
            .map(|s| format!("`{s}`"))
            .collect();
        if n > NAMES_SHOWN {
            shown.push("…".into());
        }
        let materials = if n == 1 { "material" } else { "materials" };
        warnings.push(format!(
            "{file}:{line}: {what} in {n} {materials} ({}): {consequence}",
            shown.join(", ")
        ));
    }
}

/// One warning per kind of approximation the MTL rules make in this file.
fn note_approximations(file: &str, materials: &[MtlMaterial], warnings: &mut Vec<String>) {
    let mut opaque_dissolve = Grouped::default();
    let mut implicit_glass = Grouped::default();
    let mut glass_filter = Grouped::default();
    let mut odd_illum = Grouped::default();
    for m in materials {
        match (m.kind(), m.illum()) {
            (MtlKind::Opaque, Some(0..=2)) if m.is_see_through() => {
                let line = m.dissolve().and_then(|(_, line, _)| line);
                opaque_dissolve.add(m, line);
            }
            (MtlKind::Glass, None) => {
                let line = m.dissolve().and_then(|(_, line, _)| line);
                implicit_glass.add(m, line);
            }
            (MtlKind::Glass, Some(_)) if m.data.unknown_param.contains_key("Tf") => {
                glass_filter.add(m, m.lines.tf);
            }
            (_, Some(illum)) if illum > 10 => odd_illum.add(m, m.lines.illum),
            _ => {}
        }
    }
    opaque_dissolve.warn(
        file,
        "`d` < 1 (or `Tr` > 0) under illum 0–2",
        "ignored, the surfaces stay opaque (illum 4, 6 or 7 makes clear glass)",
        warnings,
    );
    implicit_glass.warn(
        file,
        "`d` < 1 (or `Tr` > 0) without `illum`",
        "read as clear glass of index `Ni` (give `illum 2` for an opaque material)",
        warnings,
    );
    glass_filter.warn(
        file,
        "`Tf` under illum 4, 6, 7 or 9",
        "ignored: these are clear glass of index `Ni`",
        warnings,
    );
    odd_illum.warn(
        file,
        "an illum model above 10",
        "not an MTL model; read as illum 2 (opaque `Kd`)",
        warnings,
    );
    let mut maps: Vec<(&str, Grouped)> = Vec::new();
    for m in materials {
        // `map_Kd` is rendered; only its unreadable files are warned about.
        for (key, _, line) in m.lines.textures.iter().filter(|(k, _, _)| k != "map_Kd") {
            match maps.iter_mut().find(|(k, _)| k == key) {
                Some((_, g)) => g.add(m, Some(*line)),
                None => {
                    let mut g = Grouped::default();
                    g.add(m, Some(*line));
                    maps.push((key, g));
                }
            }
        }
    }
    for (key, group) in maps {
        let consequence = match key {
            "map_Ks" | "map_Ns" => "not supported; the gloss uses the plain `Ks` and `Ns`",
            "map_d" | "map_Tr" => "not supported (alpha cut-outs); the surfaces stay opaque",
            "map_Bump" | "bump" | "norm" | "disp" => "bump and normal maps are ignored",
            "map_Ka" => "ambient maps have no part in physically based light; ignored",
            "map_Ke" => "not supported; the emission is the plain `Ke`",
            _ => "ignored",
        };
        group.warn(file, &format!("`{key}` textures"), consequence, warnings);
    }
}

/// Texture files are looked for as exporters name them; names found only by their case or by
/// their bare file name, and files that are missing, are one warning each per MTL file (with
/// a count and the first few names).
fn note_texture_files(
    source: &dyn FileSource,
    path: &Path,
    materials: &[MtlMaterial],
    warnings: &mut Vec<String>,
) {
    let file = display_name(path);
    let mut seen: Vec<&str> = Vec::new();
    let (mut elsewhere, mut missing) = (Vec::new(), Vec::new());
    for (_, name, line) in materials.iter().flat_map(|m| &m.lines.textures) {
        if seen.contains(&name.as_str()) {
            continue;
        }
        seen.push(name);
        match locate(source, path, name) {
            Found::Exact(_) => {}
            Found::Elsewhere { path, written } => {
                elsewhere.push((*line, format!("`{written}` as {}", display_name(&path))))
            }
            Found::Missing(path) => {
                missing.push((
                    *line,
                    format!("`{name}` (looked for {})", display_name(&path)),
                ));
            }
        }
    }
    let mut warn = |found: Vec<(usize, String)>, what: &str| {
        let Some(first) = found.first().map(|(line, _)| *line) else {
            return;
        };
        let n = found.len();
        let mut shown: Vec<String> = found
            .into_iter()
            .take(NAMES_SHOWN)
            .map(|(_, s)| s)
            .collect();
        if n > NAMES_SHOWN {
            shown.push("…".into());
        }
        let textures = if n == 1 { "texture" } else { "textures" };
        warnings.push(format!(
            "{file}:{first}: {n} {textures} {what}: {}",
            shown.join(", ")
        ));
    };
    warn(elsewhere, "found under another case or directory");
    warn(missing, "not found");
}

struct ScannedMtl<'a> {
    /// The text tobj may safely parse: one-number colours expanded to three, lines it would
    /// refuse blanked.
    text: Cow<'a, str>,
    records: Vec<(String, MtlLines)>,
}

/// The file name of a texture statement's arguments, after its options (`-s 1 1 1`,
/// `-bm 0.5`, `-clamp on` …); names with spaces are kept whole.
fn texture_file_name(args: &[&str]) -> String {
    let mut rest = args;
    while let [option, after @ ..] = rest
        && option.starts_with('-')
        && option.len() > 1
    {
        let numbers_up_to = match *option {
            "-o" | "-s" | "-t" => 3,
            "-mm" => 2,
            // Every other option takes one argument (`-clamp on`, `-imfchan l`, `-bm 0.5`).
            _ => {
                rest = after.get(1..).unwrap_or(&[]);
                continue;
            }
        };
        let numbers = after
            .iter()
            .take(numbers_up_to)
            .take_while(|a| a.parse::<f32>().is_ok())
            .count();
        rest = &after[numbers..];
    }
    rest.join(" ")
}

/// Checks every line tobj would unwrap or reject, and records where each key is. Colour lines
/// (`Kd Ka Ks Ke Tf`) take 3 numbers, or 1 meaning grey (spec-legal; expanded here because tobj
/// panics on it). Valid statements this renderer cannot read (`Kd spectral …`, a texture
/// statement without a file) are blanked and noted in `skipped`.
fn scan_mtl<'a>(
    file: &str,
    text: &'a str,
    skipped: &mut Skipped,
) -> Result<ScannedMtl<'a>, SceneError> {
    let syntax = |line: usize, msg: String| SceneError::at(file, line, SceneErrorKind::Syntax(msg));
    let mut rewritten: Option<String> = None;
    let mut records: Vec<(String, MtlLines)> = Vec::new();
    for (index, raw) in text.lines().enumerate() {
        let line_no = index + 1;
        let line = raw.trim();
        let mut words = line.split_whitespace();
        let key = words.next().unwrap_or("");
        let args: Vec<&str> = words.collect();
        let mut replacement: Option<String> = None;
        let is_texture =
            key.starts_with("map_") || matches!(key, "bump" | "disp" | "decal" | "refl" | "norm");
        match key {
            "" => {}
            "newmtl" => {
                let name = line.get(6..).unwrap_or("").trim();
                if name.is_empty() {
                    return Err(syntax(line_no, "`newmtl` needs a material name".into()));
                }
                records.push((
                    name.to_string(),
                    MtlLines {
                        newmtl: line_no,
                        ..MtlLines::default()
                    },
                ));
            }
            "Kd" | "Ka" | "Ks" | "Ke" | "Tf" => {
                if let Some(form @ ("spectral" | "xyz")) = args.first().copied() {
                    let fallback = if key == "Kd" {
                        "; the material uses grey 0.5"
                    } else {
                        ""
                    };
                    skipped.note(
                        key,
                        line_no,
                        &format!("`{form}` colours are not supported: give `{key} r g b`; skipped{fallback}"),
                    );
                    replacement = Some(String::new());
                } else {
                    if let Some(word) = args.iter().find(|w| w.parse::<f32>().is_err()) {
                        return Err(syntax(
                            line_no,
                            format!("`{key}` expects numbers, found `{word}`"),
                        ));
                    }
                    match args.as_slice() {
                        [grey] => replacement = Some(format!("{key} {grey} {grey} {grey}")),
                        [_, _, _] => {}
                        _ => {
                            return Err(syntax(
                                line_no,
                                format!(
                                    "`{key}` needs 3 numbers (r g b) or 1 (grey), found {}",
                                    args.len()
                                ),
                            ));
                        }
                    }
                }
            }
            "Ni" | "Ns" | "d" | "Tr" => {
                // `d -halo f` is legal MTL; tobj would fail on `-halo`, and halo is not modelled.
                let number = match args.as_slice() {
                    ["-halo", value, ..] if key == "d" => {
                        replacement = Some(format!("d {value}"));
                        Some(*value)
                    }
                    [value, ..] => Some(*value),
                    [] => None,
                };
                if number.is_none_or(|n| n.parse::<f32>().is_err()) {
                    return Err(syntax(
                        line_no,
                        format!("`{key}` expects a number, found `{}`", args.join(" ")),
                    ));
                }
            }
            "illum" if args.first().is_none_or(|n| n.parse::<u8>().is_err()) => {
                return Err(syntax(
                    line_no,
                    format!(
                        "`illum` expects a model number 0–10, found `{}`",
                        args.join(" ")
                    ),
                ));
            }
            "Pr" | "Pm" | "Ps" | "Pc" | "Pcr" | "aniso" | "anisor" => {
                skipped.note(key, line_no, "(a PBR extension) is not supported; skipped");
            }
            _ if is_texture && texture_file_name(&args).is_empty() => {
                skipped.note(key, line_no, "names no texture file; skipped");
                replacement = Some(String::new());
            }
            _ => {}
        }
        if let Some((_, lines)) = records.last_mut() {
            let slot = match key {
                "Kd" => Some(&mut lines.kd),
                "Ks" => Some(&mut lines.ks),
                "Ke" => Some(&mut lines.ke),
                "Tf" => Some(&mut lines.tf),
                "Ni" => Some(&mut lines.ni),
                "d" => Some(&mut lines.d),
                "Tr" => Some(&mut lines.tr),
                "illum" => Some(&mut lines.illum),
                _ => None,
            };
            if let Some(slot) = slot {
                *slot = Some(line_no);
            }
            if is_texture && replacement.is_none() {
                lines
                    .textures
                    .push((key.to_string(), texture_file_name(&args), line_no));
            }
        }
        // Copy the text only once a line must change; most files pass through untouched.
        match (&mut rewritten, replacement) {
            (Some(out), Some(new)) => {
                out.push_str(&new);
                out.push('\n');
            }
            (Some(out), None) => {
                out.push_str(raw);
                out.push('\n');
            }
            (None, Some(new)) => {
                let mut out = String::with_capacity(text.len() + 64);
                for previous in text.lines().take(index) {
                    out.push_str(previous);
                    out.push('\n');
                }
                out.push_str(&new);
                out.push('\n');
                rewritten = Some(out);
            }
            (None, None) => {}
        }
    }
    Ok(ScannedMtl {
        text: rewritten.map_or(Cow::Borrowed(text), Cow::Owned),
        records,
    })
}

/// The MTL rules (see the scene module doc's table): `Ke` non-zero → emission; the `illum`
/// model decides the surface ([`MtlKind`]): mirrors of `Ks` (or `Kd` when `Ks` is black),
/// clear glass of index `Ni` (default 1.5) in air, or diffuse `Kd` (black → `Black`).
/// `Tf`, `Ni`, `d` and `Tr` never make an opaque model transmit.
pub(super) fn material_from_mtl(
    m: &MtlMaterial,
    warnings: &mut Vec<String>,
) -> Result<MaterialDesc, SceneError> {
    let located = |line: Option<usize>, kind: SceneErrorKind| {
        SceneError::new(&m.file, Some(line.unwrap_or(m.lines.newmtl)), kind)
    };
    let what = |key: &str| format!("material `{}`: {key}", m.name);

    let emission =
        match m.data.emissive {
            Some(ke) => {
                check_colour(ke, &what("Ke"))
                    .map_err(|msg| located(m.lines.ke, SceneErrorKind::OutOfRange(msg)))?;
                if ke.iter().any(|&c| c > 0.0) {
                    Some(rgb_illuminant_spectrum(ke).map_err(|e| {
                        located(m.lines.ke, SceneErrorKind::OutOfRange(e.to_string()))
                    })?)
                } else {
                    None
                }
            }
            None => None,
        };

    if let Some((d, line, key)) = m.dissolve()
        && !(0.0..=1.0).contains(&d)
    {
        return Err(located(
            line,
            SceneErrorKind::OutOfRange(format!("{}: must lie in [0, 1]", what(key))),
        ));
    }
    if let Some(tf) = m.data.unknown_param.get("Tf") {
        let values: Vec<f32> = tf
            .split_whitespace()
            .filter_map(|t| t.parse().ok())
            .collect();
        let rgb: [f32; 3] = values.try_into().map_err(|_| {
            located(
                m.lines.tf,
                SceneErrorKind::Syntax(format!("{}: needs 3 numbers", what("Tf"))),
            )
        })?;
        check_colour(rgb, &what("Tf"))
            .map_err(|msg| located(m.lines.tf, SceneErrorKind::OutOfRange(msg)))?;
    }

    let mut texture_scale = 1.0;
    let surface = match m.kind() {
        MtlKind::Mirror => {
            let ks = match m.data.specular {
                Some(ks) => reflectance(m, ks, m.lines.ks, "Ks", warnings)?,
                None => None,
            };
            match ks {
                Some(rho) => Some(SurfaceDesc::Mirror { reflectance: rho }),
                None => diffuse_reflectance(m, warnings)?
                    .map(|rho| SurfaceDesc::Mirror { reflectance: rho }),
            }
            .unwrap_or(SurfaceDesc::Black)
        }
        MtlKind::Glass => {
            let ni = match m.data.optical_density {
                // Exporters write `Ni 0` for "not set".
                Some(0.0) => {
                    warnings.push(format!(
                        "{}:{}: {} 0 of a transparent material means unset; using {DEFAULT_IOR}",
                        m.file,
                        m.lines.ni.unwrap_or(m.lines.newmtl),
                        what("Ni")
                    ));
                    DEFAULT_IOR
                }
                Some(n) => n,
                None => DEFAULT_IOR,
            };
            if !ni.is_finite() || ni < 1.0 {
                return Err(located(
                    m.lines.ni,
                    SceneErrorKind::OutOfRange(format!(
                        "{}: index {ni} of a transparent material is below 1; use a scene file \
                         with ior_outside for an interface where the outside is denser",
                        what("Ni")
                    )),
                ));
            }
            SurfaceDesc::Dielectric {
                ior: IorDesc::Constant(ni),
                ior_outside: 1.0,
                absorption: None,
            }
        }
        // A lamp that gives only `Ke` is an emitter, not a grey wall that glows.
        MtlKind::Opaque if m.data.diffuse.is_none() && emission.is_some() => SurfaceDesc::Black,
        MtlKind::Opaque if m.has_gloss() => {
            let (surface, scale) = phong(m, warnings)?;
            texture_scale = scale;
            surface
        }
        MtlKind::Opaque => match diffuse_reflectance(m, warnings)? {
            Some(rho) => SurfaceDesc::Diffuse { reflectance: rho },
            // A texture replaces `Kd`, black or not.
            None if m.diffuse_texture.is_some() => SurfaceDesc::Diffuse {
                reflectance: Spectrum::Constant(DEFAULT_GREY),
            },
            None => SurfaceDesc::Black,
        },
    };
    let reflectance_texture = match (&surface, &m.diffuse_texture) {
        (SurfaceDesc::Diffuse { .. } | SurfaceDesc::Glossy { .. }, Some(texture)) => {
            Some(TextureRef {
                texture: texture.clone(),
                scale: texture_scale,
            })
        }
        _ => None,
    };
    Ok(MaterialDesc {
        name: m.name.clone(),
        surface,
        emission,
        reflectance_texture,
    })
}

/// The MTL Phong rule, one exact rule any renderer can reproduce: an opaque model with
/// `Ks` > 0 is `Kd`·Lambert + `Ks`·GGX (no Fresnel, lobe reflectance 1) with
/// α = √(2 / (`Ns` + 2)) (`Ns` missing or negative: 0, so α = 1); where a channel of
/// `Kd` + `Ks` exceeds 1 both are scaled by 1 / max(`Kd` + `Ks`), with a warning.
///
/// With a `map_Kd` the texture takes `Kd`'s place, and the scale comes from its brightest
/// linear channel: the texture's reflectances are multiplied by the scale this returns.
fn phong(m: &MtlMaterial, warnings: &mut Vec<String>) -> Result<(SurfaceDesc, f32), SceneError> {
    let line = m.lines.ks.unwrap_or(m.lines.newmtl);
    let what = format!("material `{}`", m.name);
    let kd = m.data.diffuse.unwrap_or([DEFAULT_GREY; 3]);
    let rule_kd = m.diffuse_texture.as_ref().map_or(kd, |t| t.max_linear);
    let ks = m.data.specular.unwrap_or([0.0; 3]);
    for (rgb, key, key_line) in [(kd, "Kd", m.lines.kd), (ks, "Ks", m.lines.ks)] {
        check_colour(rgb, &format!("{what}: {key}")).map_err(|msg| {
            SceneError::at(
                &m.file,
                key_line.unwrap_or(m.lines.newmtl),
                SceneErrorKind::OutOfRange(msg),
            )
        })?;
    }
    if m.data.diffuse.is_none() && m.diffuse_texture.is_none() {
        warnings.push(format!(
            "{}:{}: material `{}` has no Kd; using grey {DEFAULT_GREY}",
            m.file, m.lines.newmtl, m.name
        ));
    }
    let sum = [0, 1, 2].map(|c| rule_kd[c] + ks[c]);
    let largest = sum.iter().copied().fold(0.0f32, f32::max);
    let (kd, ks) = if largest > 1.0 {
        warnings.push(format!(
            "{}:{line}: {what}: Kd + Ks reaches {largest} in a channel; both scaled by 1/{largest} \
             so the surface reflects at most what it receives",
            m.file
        ));
        (kd.map(|c| c / largest), ks.map(|c| c / largest))
    } else {
        (kd, ks)
    };
    let texture_scale = 1.0 / largest.max(1.0);
    let ns = m
        .data
        .shininess
        .filter(|n| n.is_finite())
        .unwrap_or(0.0)
        .max(0.0);
    let uplift = |rgb: [f32; 3], key: &str| {
        rgb_reflectance_spectrum(rgb).map_err(|e| {
            SceneError::at(
                &m.file,
                line,
                SceneErrorKind::OutOfRange(format!("{what}: {key}: {e}")),
            )
        })
    };
    Ok((
        SurfaceDesc::Glossy {
            reflectance: uplift(kd, "Kd")?,
            specular: uplift(ks, "Ks")?,
            roughness: phong_roughness(ns),
        },
        texture_scale,
    ))
}

/// The GGX roughness the Phong rule gives a Phong exponent: α = √(2 / (Ns + 2)).
pub(super) fn phong_roughness(ns: f32) -> f32 {
    (2.0 / (ns.max(0.0) + 2.0)).sqrt()
}

/// `Kd` as a reflectance (`None` when black); grey with a warning when the material has none.
fn diffuse_reflectance(
    m: &MtlMaterial,
    warnings: &mut Vec<String>,
) -> Result<Option<Spectrum>, SceneError> {
    match m.data.diffuse {
        Some(kd) => reflectance(m, kd, m.lines.kd, "Kd", warnings),
        None => {
            warnings.push(format!(
                "{}:{}: material `{}` has no Kd; using grey {DEFAULT_GREY}",
                m.file, m.lines.newmtl, m.name
            ));
            Ok(Some(Spectrum::Constant(DEFAULT_GREY)))
        }
    }
}

/// An MTL colour as a reflectance: negative is an error, above 1 is clamped with a warning,
/// black is `None`.
fn reflectance(
    m: &MtlMaterial,
    rgb: [f32; 3],
    line: Option<usize>,
    key: &str,
    warnings: &mut Vec<String>,
) -> Result<Option<Spectrum>, SceneError> {
    let line = line.unwrap_or(m.lines.newmtl);
    let what = format!("material `{}`: {key}", m.name);
    check_colour(rgb, &what)
        .map_err(|msg| SceneError::at(&m.file, line, SceneErrorKind::OutOfRange(msg)))?;
    if rgb.iter().all(|&c| c == 0.0) {
        return Ok(None);
    }
    if rgb.iter().any(|&c| c > 1.0) {
        warnings.push(format!(
            "{}:{line}: {what} {rgb:?} has components above 1; clamped to 1",
            m.file
        ));
    }
    rgb_reflectance_spectrum(rgb).map(Some).map_err(|e| {
        SceneError::at(
            &m.file,
            line,
            SceneErrorKind::OutOfRange(format!("{what}: {e}")),
        )
    })
}

fn check_colour(rgb: [f32; 3], what: &str) -> Result<(), String> {
    if rgb.iter().any(|c| !c.is_finite()) {
        return Err(format!("{what} {rgb:?} is not finite"));
    }
    if rgb.iter().any(|&c| c < 0.0) {
        return Err(format!("{what} {rgb:?} has a negative component"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::source::MemorySource;

    fn parse(text: &str, warnings: &mut Vec<String>) -> Result<Vec<MtlMaterial>, SceneError> {
        parse_mtl(&MemorySource::new(), Path::new("m.mtl"), text, warnings)
    }

    fn one(text: &str) -> MaterialDesc {
        let mut warnings = Vec::new();
        let mats = parse(text, &mut warnings).unwrap();
        material_from_mtl(&mats[0], &mut warnings).unwrap()
    }

    #[test]
    fn short_colour_line_is_an_error_with_its_line() {
        let e = parse("newmtl a\nKd 1 1\n", &mut Vec::new()).unwrap_err();
        assert_eq!((e.file.as_str(), e.line), ("m.mtl", Some(2)));
        assert!(e.to_string().contains("found 2"), "{e}");
        let e = parse("newmtl a\n\nKs 1 x 1\n", &mut Vec::new()).unwrap_err();
        assert_eq!(e.line, Some(3));
    }

    #[test]
    fn one_number_colour_means_grey() {
        let m = one("newmtl a\nKd 0.25\n");
        assert!(
            matches!(m.surface, SurfaceDesc::Diffuse { reflectance: Spectrum::Constant(v) } if v == 0.25)
        );
    }

    #[test]
    fn panics_inside_a_parser_become_errors() {
        let e = guard_panics("x.obj", "test parser", || -> u32 { panic!("boom") }).unwrap_err();
        assert!(matches!(e.kind, SceneErrorKind::Internal(_)));
        assert!(e.to_string().contains("boom"));
    }

    #[test]
    fn mtl_rules_pick_emitter_mirror_dielectric_diffuse_and_black() {
        let light = one("newmtl l\nKd 0 0 0\nKe 10 5 1\n");
        assert!(light.emission.is_some());
        assert!(matches!(light.surface, SurfaceDesc::Black));
        let mirror = one("newmtl m\nKd 0.5 0.5 0.5\nKs 0 0 0\nillum 3\n");
        assert!(matches!(mirror.surface, SurfaceDesc::Mirror { .. }));
        let glass = one("newmtl g\nKd 1 1 1\nd 0.5\nNi 1.33\n");
        assert!(
            matches!(glass.surface, SurfaceDesc::Dielectric { ior: IorDesc::Constant(n), .. } if n == 1.33)
        );
        let clear = one("newmtl g\nTf 0.9\nillum 7\n");
        assert!(
            matches!(clear.surface, SurfaceDesc::Dielectric { ior: IorDesc::Constant(n), .. } if n == 1.5)
        );
        let red = one("newmtl r\nKd 0.6 0.1 0.1\n");
        assert!(matches!(red.surface, SurfaceDesc::Diffuse { .. }) && red.emission.is_none());
        assert!(matches!(
            one("newmtl b\nKd 0 0 0\n").surface,
            SurfaceDesc::Black
        ));
    }

    #[test]
    fn transparent_mtl_with_ni_below_one_is_an_error_at_the_ni_line() {
        let mut w = Vec::new();
        let mats = parse("newmtl g\nillum 7\nNi 0.7\n", &mut w).unwrap();
        let e = material_from_mtl(&mats[0], &mut w).unwrap_err();
        assert_eq!(e.line, Some(3));
        // Opaque materials often carry a meaningless `Ni 0`; it is ignored.
        let mats = parse("newmtl w\nKd 0.5 0.5 0.5\nNi 0\n", &mut w).unwrap();
        assert!(material_from_mtl(&mats[0], &mut w).is_ok());
    }

    #[test]
    fn negative_kd_is_an_error_and_kd_above_one_is_clamped_with_a_warning() {
        let mut w = Vec::new();
        let mats = parse("newmtl a\nKd -0.1 0.5 0.5\n", &mut w).unwrap();
        assert_eq!(
            material_from_mtl(&mats[0], &mut w).unwrap_err().line,
            Some(2)
        );
        let mats = parse("newmtl a\nKd 1.5 0.5 0.5\n", &mut w).unwrap();
        assert!(material_from_mtl(&mats[0], &mut w).is_ok());
        assert!(
            w.iter()
                .any(|s| s.contains("m.mtl:2") && s.contains("clamped")),
            "{w:?}"
        );
    }

    fn is_diffuse(m: &MaterialDesc) -> bool {
        matches!(m.surface, SurfaceDesc::Diffuse { .. })
    }

    #[test]
    fn illum_0_to_2_never_transmit_whatever_tf_ni_d_and_tr_say() {
        for illum in 0..=2 {
            for extra in [
                "Tf 1 1 1",
                "Ni 1.5",
                "d 1",
                "Tr 0",
                "Tf 1 1 1\nNi 1.5\nd 1\nTr 0",
            ] {
                let m = one(&format!(
                    "newmtl w\nKd 0.5 0.5 0.5\n{extra}\nillum {illum}\n"
                ));
                assert!(
                    is_diffuse(&m),
                    "illum {illum} with {extra}: {:?}",
                    m.surface
                );
            }
        }
        let mut w = Vec::new();
        let mats = parse("newmtl w\nKd 0.5 0.5 0.5\nd 0.4\nillum 2\n", &mut w).unwrap();
        assert!(is_diffuse(&material_from_mtl(&mats[0], &mut w).unwrap()));
        assert!(
            w.iter()
                .any(|s| s.contains("m.mtl:3") && s.contains("stay opaque")),
            "{w:?}"
        );
    }

    #[test]
    fn illum_3_and_5_are_mirrors_and_4_6_7_clear_glass_of_index_ni() {
        for illum in [3, 5] {
            let m = one(&format!(
                "newmtl m\nKd 0.2 0.2 0.2\nKs 0.9 0.9 0.9\nillum {illum}\n"
            ));
            assert!(matches!(m.surface, SurfaceDesc::Mirror { .. }), "{illum}");
        }
        for illum in [4, 6, 7] {
            let mut w = Vec::new();
            let text = format!("newmtl g\nKd 0 0 0\nTf 0.2 0.9 0.2\nNi 1.33\nillum {illum}\n");
            let mats = parse(&text, &mut w).unwrap();
            let m = material_from_mtl(&mats[0], &mut w).unwrap();
            assert!(
                matches!(m.surface, SurfaceDesc::Dielectric { ior: IorDesc::Constant(n), absorption: None, .. } if n == 1.33),
                "{illum}: {:?}",
                m.surface
            );
            assert!(
                w.iter()
                    .any(|s| s.contains("m.mtl:3") && s.contains("`Tf`")),
                "{w:?}"
            );
        }
    }

    #[test]
    fn phong_gloss_is_kd_lambert_plus_ks_ggx_with_alpha_from_ns() {
        let m = one("newmtl p\nKd 0.5 0.5 0.5\nKs 0.3 0.3 0.3\nNs 98\nillum 2\n");
        match m.surface {
            SurfaceDesc::Glossy {
                reflectance: Spectrum::Constant(kd),
                specular: Spectrum::Constant(ks),
                roughness,
            } => {
                assert_eq!((kd, ks), (0.5, 0.3));
                // α = √(2 / (98 + 2)) = √0.02.
                assert!((roughness - 0.02f32.sqrt()).abs() < 1e-6, "{roughness}");
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(phong_roughness(0.0), 1.0);
        assert!((phong_roughness(1000.0) - (2.0f32 / 1002.0).sqrt()).abs() < 1e-7);
        // No gloss without Ks, and none under illum 1.
        assert!(is_diffuse(&one(
            "newmtl d\nKd 0.5 0.5 0.5\nKs 0 0 0\nNs 50\nillum 2\n"
        )));
        assert!(is_diffuse(&one(
            "newmtl d\nKd 0.5 0.5 0.5\nKs 0.5 0.5 0.5\nillum 1\n"
        )));
    }

    #[test]
    fn phong_kd_plus_ks_above_one_scales_both_by_the_largest_channel_with_a_warning() {
        let mut w = Vec::new();
        let mats = parse(
            "newmtl p\nKd 0.8 0.4 0.2\nKs 0.4 0.4 0.4\nNs 10\nillum 2\n",
            &mut w,
        )
        .unwrap();
        let m = material_from_mtl(&mats[0], &mut w).unwrap();
        let SurfaceDesc::Glossy {
            reflectance,
            specular: Spectrum::Constant(ks),
            ..
        } = m.surface
        else {
            panic!("{:?}", m.surface);
        };
        // max(Kd + Ks) = 1.2: Ks 0.4 / 1.2, Kd's red channel 0.8 / 1.2.
        assert!((ks - 0.4 / 1.2).abs() < 1e-6, "{ks}");
        // The uplifted Kd (0.67, 0.33, 0.17) is darker than the unscaled one.
        let unscaled = rgb_reflectance_spectrum([0.8, 0.4, 0.2]).unwrap();
        assert!(reflectance.eval(610.0) < unscaled.eval(610.0) - 0.05);
        assert!(
            w.iter()
                .any(|s| s.contains("m.mtl:3") && s.contains("scaled by 1/1.2")),
            "{w:?}"
        );
    }

    #[test]
    fn gloss_and_textures_warn_once_per_file_naming_the_approximation() {
        let mut text = String::new();
        for i in 0..5 {
            text.push_str(&format!(
                "newmtl m{i}\nKd 0.5 0.5 0.5\nKs 0.3 0.3 0.3\nNs 50\nmap_Kd -s 1 1 1 tex{i}.png\nillum 2\n"
            ));
        }
        let mut w = Vec::new();
        let mats = parse(&text, &mut w).unwrap();
        assert_eq!(mats.len(), 5);
        // Gloss is rendered (the Phong rule), not approximated: no warning.
        assert!(!w.iter().any(|s| s.contains("Lambertian")), "{w:?}");
        // `map_Kd` is rendered, not approximated: only its missing files are warned about.
        assert!(!w.iter().any(|s| s.contains("`map_Kd` textures")), "{w:?}");
        // Missing texture files are one warning, named without their options.
        let missing: Vec<_> = w.iter().filter(|s| s.contains("not found")).collect();
        assert_eq!(missing.len(), 1, "{w:?}");
        assert!(
            missing[0].contains("5 textures not found: `tex0.png` (looked for")
                && missing[0].contains("…"),
            "{w:?}"
        );
        for m in &mats {
            assert!(matches!(
                material_from_mtl(m, &mut w).unwrap().surface,
                SurfaceDesc::Glossy { .. }
            ));
        }
    }

    #[test]
    fn texture_options_are_not_file_names() {
        let name = |s: &str| texture_file_name(&s.split_whitespace().collect::<Vec<_>>());
        assert_eq!(name("a.png"), "a.png");
        assert_eq!(
            name("-s 2 2 -o 0.5 0.5 0 -clamp on my tex.png"),
            "my tex.png"
        );
        assert_eq!(name("-bm 0.3 -imfchan l bump.tga"), "bump.tga");
        assert_eq!(name("-mm 0 1 -s 1 x.jpg"), "x.jpg");
        assert_eq!(name("-clamp on"), "");
    }

    #[test]
    fn statements_this_renderer_cannot_read_are_skipped_not_refused() {
        let mut w = Vec::new();
        let text =
            "newmtl a\nKd spectral wood.rfl\nKs xyz 0.1 0.1 0.1\nPr 0.5\nmap_Kd\nfoo 1\nfoo 2\n";
        let mats = parse(text, &mut w).unwrap();
        let m = material_from_mtl(&mats[0], &mut w).unwrap();
        assert!(
            matches!(m.surface, SurfaceDesc::Diffuse { reflectance: Spectrum::Constant(v) } if v == DEFAULT_GREY)
        );
        for expected in [
            "m.mtl:2: `Kd`",
            "m.mtl:3: `Ks`",
            "m.mtl:4: `Pr`",
            "m.mtl:5: `map_Kd`",
        ] {
            assert!(
                w.iter().any(|s| s.starts_with(expected)),
                "{expected}: {w:?}"
            );
        }
        let unknown: Vec<_> = w.iter().filter(|s| s.contains("`foo`")).collect();
        assert_eq!(unknown.len(), 1, "{w:?}");
        assert!(unknown[0].starts_with("m.mtl:6:") && unknown[0].contains("(2 lines)"));
    }

    #[test]
    fn trailing_comments_after_every_statement_read_as_without_them() {
        let plain = "newmtl red\nKa 0.63 0.065 0.05\nKd 0.63 0.065 0.05\nKs 0 0 0\nNs 10\nNi 1\nd 1\nTr 0\nTf 1 1 1\nillum 2\nnewmtl lamp\nKd 0.78 0.78 0.78\nKe 17 12 4\n";
        let commented: String = plain
            .lines()
            .map(|l| format!("\t{l}   # Red {l}\r\n"))
            .collect();
        let (mut wp, mut wc) = (Vec::new(), Vec::new());
        let a = parse(plain, &mut wp).unwrap();
        let b = parse(&commented, &mut wc).unwrap();
        assert_eq!(a.len(), b.len());
        let fields = |m: &MtlMaterial| {
            let d = &m.data;
            let mut unknown: Vec<_> = d.unknown_param.iter().collect();
            unknown.sort();
            format!(
                "{} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {unknown:?}",
                m.name,
                d.ambient,
                d.diffuse,
                d.specular,
                d.emissive,
                d.shininess,
                d.optical_density,
                d.dissolve,
                d.illumination_model
            )
        };
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(fields(x), fields(y));
        }
        assert_eq!(wp, wc);
    }
}
