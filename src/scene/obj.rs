//! OBJ geometry through tobj, with the checks tobj lacks: comments and key case cleaned first,
//! MTL files found as exporters name them (a missing one is a warning), statements the loader
//! skips warned once per keyword, and a line scanner that locates bad data.

use super::error::{SceneError, SceneErrorKind};
use super::mtl::{MtlMaterial, guard_panics, parse_mtl};
use super::source::{FileSource, Found, display_name, locate, read_foreign_text};
use super::statements::{Language, Skipped, clean_statements};
use std::borrow::Cow;
use std::collections::HashMap;
use std::io::{Cursor, Read};
use std::path::Path;

/// Largest coordinate magnitude accepted; beyond it f32 geometry loses all useful precision.
pub(super) const MAX_COORDINATE: f32 = 1e12;

/// tobj only assigns material ids to names it has seen in an MTL. Every `usemtl` name is handed
/// to it through this pseudo library, prepended to the OBJ, so each model's material name is
/// known whether it comes from an MTL or only from the scene file.
const NAME_LIBRARY: &str = "<imphoton:usemtl-names>";

/// One tobj model: a triangle mesh with the name of its material (`usemtl`), if any.
#[derive(Debug)]
pub(super) struct ObjModel {
    pub name: String,
    pub material: Option<String>,
    pub positions: Vec<[f32; 3]>,
    /// Empty, or one (unnormalised) normal per position.
    pub normals: Vec<[f32; 3]>,
    pub triangles: Vec<[u32; 3]>,
    /// Empty, or one texture coordinate per position.
    pub uvs: Vec<[f32; 2]>,
}

/// An OBJ file and the materials of its MTL libraries.
#[derive(Debug)]
pub(super) struct LoadedObj {
    pub file: String,
    pub models: Vec<ObjModel>,
    /// MTL materials by name; the first library defining a name wins.
    pub mtl_materials: HashMap<String, MtlMaterial>,
    /// Whether the OBJ names any MTL library.
    pub has_mtllib: bool,
    /// Libraries it names that were not found, as `file:line: name` (their materials are
    /// then unknown).
    pub missing_mtllibs: Vec<String>,
    /// Line of the first `usemtl` of each name.
    pub usemtl_lines: HashMap<String, usize>,
}

/// Parses `text`, the OBJ at `path`, and the MTL files it names.
pub(super) fn load_obj(
    source: &dyn FileSource,
    path: &Path,
    text: &str,
    warnings: &mut Vec<String>,
) -> Result<LoadedObj, SceneError> {
    let file = display_name(path);
    let blank_file = text.trim().is_empty();
    let cleaned = clean_statements(text, Language::Obj);
    for (key, line, count) in &cleaned.unknown {
        let times = if *count == 1 {
            String::new()
        } else {
            format!(" ({count} lines)")
        };
        warnings.push(format!(
            "{file}:{line}: unknown OBJ statement `{key}` skipped{times}"
        ));
    }
    let text: &str = &cleaned.text;
    let mut skipped = Skipped::default();
    let directives = scan_directives(&file, text, &mut skipped)?;
    skipped.into_warnings(&file, warnings);
    if directives.faces == 0 {
        let what = if blank_file {
            "the file is empty"
        } else {
            "no faces: an OBJ needs `f` lines of 3 or more vertices"
        };
        return Err(SceneError::in_file(
            &file,
            SceneErrorKind::Empty(what.into()),
        ));
    }

    let mut mtl_materials = HashMap::new();
    let mut missing_mtllibs = Vec::new();
    for (line, names) in &directives.mtllibs {
        // Names are separated by blanks, but exporters also write one name with spaces.
        let joined = [names.join(" ")];
        let libraries =
            if names.len() > 1 && !matches!(locate(source, path, &joined[0]), Found::Missing(_)) {
                &joined[..]
            } else {
                &names[..]
            };
        for library in libraries {
            let mtl_path = match locate(source, path, library) {
                Found::Exact(p) => p,
                Found::Elsewhere { path: p, written } => {
                    warnings.push(format!(
                        "{file}:{line}: MTL library `{written}` found as {}",
                        display_name(&p)
                    ));
                    p
                }
                Found::Missing(p) => {
                    warnings.push(format!(
                        "{file}:{line}: MTL library `{library}` not found (looked for {}); \
                         the materials it would define render grey diffuse {}",
                        display_name(&p),
                        super::mtl::DEFAULT_GREY
                    ));
                    missing_mtllibs.push(format!("{file}:{line}: `{library}`"));
                    continue;
                }
            };
            let mtl_text = read_foreign_text(source, &mtl_path, Some((&file, *line)), warnings)?;
            for m in parse_mtl(source, &mtl_path, &mtl_text, warnings)? {
                if mtl_materials.contains_key(&m.name) {
                    warnings.push(format!(
                        "{}:{}: material `{}` is defined again; the first definition is used",
                        m.file, m.lines.newmtl, m.name
                    ));
                } else {
                    mtl_materials.insert(m.name.clone(), m);
                }
            }
        }
    }

    let names: Vec<tobj::Material> = directives
        .usemtl
        .iter()
        .map(|(name, _)| tobj::Material {
            name: name.clone(),
            ..tobj::Material::default()
        })
        .collect();
    let name_map: tobj::MTLLoadResult = Ok((
        names.clone(),
        names
            .iter()
            .enumerate()
            .map(|(i, m)| (m.name.clone(), i))
            .collect(),
    ));
    let header = format!("mtllib {NAME_LIBRARY}\n");
    let mut reader = Cursor::new(header.as_bytes()).chain(Cursor::new(directives.text.as_bytes()));
    let loaded = guard_panics(&file, "the OBJ parser (tobj)", || {
        tobj::load_obj_buf(&mut reader, &tobj::GPU_LOAD_OPTIONS, |library| {
            if library == Path::new(NAME_LIBRARY) {
                name_map.clone()
            } else {
                // Real libraries were read above, where their errors can name the OBJ line.
                Ok((Vec::new(), Default::default()))
            }
        })
    })
    // tobj overflows on some absurd indices; the scanner can usually say which line.
    .map_err(|panic| match find_bad_obj_line(text) {
        Some((line, msg)) => SceneError::at(&file, line, SceneErrorKind::Syntax(msg)),
        None => panic,
    })?;
    let (tobj_models, _) = loaded.map_err(|e| located_obj_error(&file, text, &format!("{e}")))?;

    let mut models = Vec::with_capacity(tobj_models.len());
    for model in tobj_models {
        let mesh = model.mesh;
        if mesh.indices.is_empty() {
            continue;
        }
        let positions: Vec<[f32; 3]> = mesh
            .positions
            .chunks_exact(3)
            .map(|p| [p[0], p[1], p[2]])
            .collect();
        if positions
            .iter()
            .flatten()
            .any(|c| !c.is_finite() || c.abs() > MAX_COORDINATE)
        {
            return Err(located_obj_error(
                &file,
                text,
                "a vertex coordinate is not finite or out of range",
            ));
        }
        let vertex_count = positions.len();
        let triangles: Vec<[u32; 3]> = mesh
            .indices
            .chunks_exact(3)
            .map(|t| [t[0], t[1], t[2]])
            .collect();
        if triangles
            .iter()
            .flatten()
            .any(|&i| i as usize >= vertex_count)
        {
            return Err(located_obj_error(
                &file,
                text,
                "a face index is out of range",
            ));
        }
        let normals = if mesh.normals.len() == mesh.positions.len() {
            mesh.normals
                .chunks_exact(3)
                .map(|n| [n[0], n[1], n[2]])
                .collect()
        } else {
            if !mesh.normals.is_empty() {
                warnings.push(format!(
                    "{file}: object `{}` has normals on only some vertices; using face normals",
                    model.name
                ));
            }
            Vec::new()
        };
        let material = mesh
            .material_id
            .and_then(|id| directives.usemtl.get(id))
            .map(|(name, _)| name.clone());
        let uvs = if mesh.texcoords.len() == 2 * vertex_count {
            mesh.texcoords
                .chunks_exact(2)
                .map(|t| [t[0], t[1]])
                .collect()
        } else {
            Vec::new()
        };
        models.push(ObjModel {
            name: model.name,
            material,
            positions,
            normals,
            triangles,
            uvs,
        });
    }
    if models.is_empty() {
        return Err(SceneError::in_file(
            &file,
            SceneErrorKind::Empty("no triangles: every face was dropped".into()),
        ));
    }
    Ok(LoadedObj {
        file,
        models,
        mtl_materials,
        has_mtllib: !directives.mtllibs.is_empty(),
        missing_mtllibs,
        usemtl_lines: directives.usemtl.into_iter().collect(),
    })
}

/// What the loader needs before tobj runs, found in one cheap pass over the lines.
struct Directives<'a> {
    /// `(line, file names)` of each `mtllib`.
    mtllibs: Vec<(usize, Vec<String>)>,
    /// Distinct `usemtl` names in order of first use, with that line.
    usemtl: Vec<(String, usize)>,
    faces: usize,
    /// The OBJ as tobj should see it: `usemtl` lines tobj would misread are rewritten.
    text: Cow<'a, str>,
}

/// Statements the format defines that this loader does not render, and why.
fn skipped_reason(key: &str) -> Option<&'static str> {
    match key {
        "p" => Some("(points) are not rendered; skipped"),
        "l" => Some("(polylines) are not rendered; skipped"),
        "vp" | "cstype" | "deg" | "bmat" | "step" | "curv" | "curv2" | "surf" | "parm" | "trim"
        | "hole" | "scrv" | "sp" | "end" | "con" => {
            Some("(free-form curves and surfaces) is not supported; skipped")
        }
        "ctech" | "stech" | "bevel" | "c_interp" | "d_interp" | "lod" | "usemap" | "maplib"
        | "shadow_obj" | "trace_obj" | "call" => Some("(a display or tool attribute) is ignored"),
        _ => None,
    }
}

fn scan_directives<'a>(
    file: &str,
    text: &'a str,
    skipped: &mut Skipped,
) -> Result<Directives<'a>, SceneError> {
    let syntax = |line: usize, msg: String| SceneError::at(file, line, SceneErrorKind::Syntax(msg));
    let mut mtllibs = Vec::new();
    let mut usemtl: Vec<(String, usize)> = Vec::new();
    let mut faces = 0;
    let mut rewrites: Vec<(usize, String)> = Vec::new();
    for (index, raw) in text.lines().enumerate() {
        let line_no = index + 1;
        let line = raw.trim();
        let Some(key) = line.split_whitespace().next() else {
            continue;
        };
        match key {
            "f" => {
                let vertices = line.split_whitespace().count() - 1;
                if vertices < 3 {
                    return Err(syntax(
                        line_no,
                        format!("a face needs at least 3 vertices, found {vertices}"),
                    ));
                }
                faces += 1;
            }
            "mtllib" => {
                let files: Vec<String> = line
                    .split_whitespace()
                    .skip(1)
                    .map(str::to_string)
                    .collect();
                if files.is_empty() {
                    skipped.note(key, line_no, "names no file; skipped");
                    continue;
                }
                mtllibs.push((line_no, files));
            }
            "usemtl" => {
                let name = line.get(key.len()..).unwrap_or("").trim();
                if name.is_empty() {
                    // tobj would slice past the end of a bare `usemtl`.
                    skipped.note(
                        key,
                        line_no,
                        "names no material; skipped (the faces after it keep the material before it)",
                    );
                    rewrites.push((index, String::new()));
                    continue;
                }
                // tobj splits the raw line at its first space: leading blanks or a tab
                // would give it another name than the one recorded here.
                if raw.split_once(' ').map(|(_, rest)| rest.trim()) != Some(name) {
                    rewrites.push((index, format!("usemtl {name}")));
                }
                if !usemtl.iter().any(|(n, _)| n == name) {
                    usemtl.push((name.to_string(), line_no));
                }
            }
            // `vt u` is legal (v and w default to 0); tobj wants two numbers.
            "vt" if line.split_whitespace().count() == 2 => {
                rewrites.push((index, format!("{line} 0")));
            }
            other => {
                if let Some(why) = skipped_reason(other) {
                    skipped.note(other, line_no, why);
                }
            }
        }
    }
    let text = if rewrites.is_empty() {
        Cow::Borrowed(text)
    } else {
        let mut out = String::with_capacity(text.len() + 16 * rewrites.len());
        let mut pending = rewrites.into_iter().peekable();
        for (index, raw) in text.lines().enumerate() {
            match pending.next_if(|(i, _)| *i == index) {
                Some((_, new)) => out.push_str(&new),
                None => out.push_str(raw),
            }
            out.push('\n');
        }
        Cow::Owned(out)
    };
    Ok(Directives {
        mtllibs,
        usemtl,
        faces,
        text,
    })
}

/// An error for bad OBJ data, at the line the scanner blames, or without a line (with tobj's
/// own words) when the scanner finds nothing.
fn located_obj_error(file: &str, text: &str, fallback: &str) -> SceneError {
    match find_bad_obj_line(text) {
        Some((line, msg)) => SceneError::at(file, line, SceneErrorKind::Syntax(msg)),
        None => SceneError::in_file(
            file,
            SceneErrorKind::Syntax(format!("OBJ parse error: {fallback}")),
        ),
    }
}

/// The first line with bad data: `v` needs 3 finite numbers within range (optionally `w` or an
/// RGB colour); `vt`/`vn` need 2/3 numbers; every index of an `f`/`l` (`v`, `v/t`, `v//n`,
/// `v/t/n`, negative = relative) must name an element defined above it; 0 is invalid. Only
/// run once something has failed: it re-reads the whole file.
pub(super) fn find_bad_obj_line(text: &str) -> Option<(usize, String)> {
    let (mut positions, mut texcoords, mut normals) = (0usize, 0usize, 0usize);
    // Whether the first vertex carries an RGB colour: tobj needs all vertices alike.
    let mut coloured: Option<bool> = None;
    for (index, raw) in text.lines().enumerate() {
        let line_no = index + 1;
        let mut words = raw.split_whitespace();
        let key = words.next().unwrap_or("");
        let args: Vec<&str> = words.collect();
        let problem = match key {
            "v" => {
                positions += 1;
                let has_colour = args.len() == 6;
                match coloured {
                    Some(first) if first != has_colour => {
                        Some("vertex colours must be given on every vertex or on none".to_string())
                    }
                    _ => {
                        coloured.get_or_insert(has_colour);
                        check_vertex(&args)
                    }
                }
            }
            "vt" => {
                texcoords += 1;
                check_numbers(&args, 1, "a texture coordinate")
            }
            "vn" => {
                normals += 1;
                check_numbers(&args, 3, "a normal")
            }
            "f" | "l" => args
                .iter()
                .find_map(|vertex| check_face_vertex(vertex, [positions, texcoords, normals])),
            _ => None,
        };
        if let Some(msg) = problem {
            return Some((line_no, msg));
        }
    }
    None
}

fn parse_numbers(args: &[&str]) -> Result<Vec<f32>, String> {
    args.iter()
        .map(|w| {
            w.parse::<f32>()
                .map_err(|_| format!("`{w}` is not a number"))
        })
        .collect()
}

fn check_numbers(args: &[&str], needed: usize, what: &str) -> Option<String> {
    match parse_numbers(args) {
        Err(msg) => Some(format!("{what}: {msg}")),
        Ok(v) if v.len() < needed => {
            Some(format!("{what} needs {needed} numbers, found {}", v.len()))
        }
        Ok(_) => None,
    }
}

fn check_vertex(args: &[&str]) -> Option<String> {
    let values = match parse_numbers(args) {
        Ok(v) => v,
        Err(msg) => return Some(format!("vertex: {msg}")),
    };
    let (xyz, w) = match values.as_slice() {
        [x, y, z] | [x, y, z, _, _, _] => ([*x, *y, *z], 1.0),
        [x, y, z, w] => ([*x, *y, *z], *w),
        _ => {
            return Some(format!(
                "a vertex needs 3 coordinates (optionally w, or r g b), found {} numbers",
                values.len()
            ));
        }
    };
    if w == 0.0 || !w.is_finite() {
        return Some(format!("vertex weight w = {w} is invalid"));
    }
    let xyz = xyz.map(|c| c / w);
    if let Some(c) = xyz.iter().find(|c| !c.is_finite()) {
        return Some(format!("vertex coordinate {c} is not finite"));
    }
    if let Some(c) = xyz.iter().find(|c| c.abs() > MAX_COORDINATE) {
        return Some(format!(
            "vertex coordinate {c} is out of range (|c| > {MAX_COORDINATE:e})"
        ));
    }
    None
}

/// Checks one `v/t/n` group against the counts of positions, texcoords and normals so far.
fn check_face_vertex(vertex: &str, counts: [usize; 3]) -> Option<String> {
    const KINDS: [&str; 3] = ["vertex", "texture coordinate", "normal"];
    let parts: Vec<&str> = vertex.split('/').collect();
    if parts.len() > 3 || parts.first().is_none_or(|p| p.is_empty()) {
        return Some(format!(
            "`{vertex}` is not a face vertex (v, v/t, v//n or v/t/n)"
        ));
    }
    for ((part, kind), count) in parts.iter().zip(KINDS).zip(counts) {
        if part.is_empty() {
            continue;
        }
        // tobj ignores texcoord/normal indices when the file has none of that kind.
        if kind != "vertex" && count == 0 {
            continue;
        }
        let Ok(index) = part.parse::<i64>() else {
            return Some(format!("{kind} index `{part}` is not an integer"));
        };
        let count_i = count as i64;
        if index == 0 {
            return Some(format!("{kind} index 0 is invalid: OBJ indices start at 1"));
        }
        if index > count_i {
            return Some(format!(
                "{kind} index {index} is out of range: {count} defined above this line"
            ));
        }
        if index < 0 && count_i + index < 0 {
            return Some(format!(
                "relative {kind} index {index} reaches before the first ({count} defined above this line)"
            ));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::source::MemorySource;

    const MTL: &str = "newmtl white\nKd 0.5 0.5 0.5\n";

    fn load(obj: &str) -> Result<LoadedObj, SceneError> {
        let src = MemorySource::new().with_file("d/m.mtl", MTL.as_bytes());
        load_obj(&src, Path::new("d/a.obj"), obj, &mut Vec::new())
    }

    #[test]
    fn models_keep_their_usemtl_names_even_without_an_mtl_definition() {
        let obj = "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\no c\nf 3 2 1\no a\nusemtl white\n\
                   f 1 2 3\no b\n  usemtl\tglass\nf 1 3 2\no d\nf 2 3 1\n";
        let loaded = load(obj).unwrap();
        let names: Vec<_> = loaded
            .models
            .iter()
            .map(|m| m.material.as_deref())
            .collect();
        // The current material carries over into later objects, as OBJ defines.
        assert_eq!(names, [None, Some("white"), Some("glass"), Some("glass")]);
        assert!(loaded.mtl_materials.contains_key("white"));
        assert_eq!(loaded.usemtl_lines["glass"], 11);
    }

    #[test]
    fn zero_and_out_of_range_indices_are_located() {
        let e = load("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n").unwrap_err();
        assert_eq!(e.line, Some(4));
        assert!(e.to_string().contains("index 0"), "{e}");
        let e = load("v 0 0 0\nv 1 0 0\nv 0 1 0\n\nf 1 2 4\n").unwrap_err();
        assert_eq!(e.line, Some(5));
        assert!(e.to_string().contains("index 4 is out of range"), "{e}");
        let e = load("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n").unwrap_err();
        assert_eq!(e.line, Some(4));
        let e = load("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/-5 2/1 3/1\n").unwrap_err();
        assert_eq!(e.line, Some(5), "{e}");
        let e = load("v 0 0 0 1 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap_err();
        assert_eq!(e.line, Some(2), "{e}");
        assert!(load("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -3\n").is_ok());
    }

    #[test]
    fn nan_and_huge_coordinates_are_located() {
        let e = load("v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n").unwrap_err();
        assert_eq!(e.line, Some(2));
        let e = load("v 0 0 0\nv 1e13 0 0\nv 0 1 0\nf 1 2 3\n").unwrap_err();
        assert_eq!(e.line, Some(2));
    }

    #[test]
    fn a_missing_mtl_is_a_warning_at_its_mtllib_line() {
        let mut warnings = Vec::new();
        let src = MemorySource::new();
        let obj = "# x\nmtllib nope.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
        let loaded = load_obj(&src, Path::new("d/a.obj"), obj, &mut warnings).unwrap();
        assert_eq!(loaded.missing_mtllibs, ["d/a.obj:2: `nope.mtl`"]);
        assert!(
            warnings.iter().any(|w| w.starts_with("d/a.obj:2:")
                && w.contains("nope.mtl")
                && w.contains("not found")),
            "{warnings:?}"
        );
    }

    #[test]
    fn comments_after_obj_statements_read_as_without_them() {
        let plain = "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nvt 0 0\n\
                     o quad\ng walls\nusemtl white\ns off\nf 1/1/1 2/1/1 3/1/1 4/1/1\nf -4 -2 -1\n";
        let commented: String = plain
            .lines()
            .map(|l| format!("  {l}\t# {l} (exporter note)\r\n"))
            .collect();
        let a = load(plain).unwrap();
        let b = load(&commented).unwrap();
        assert_eq!(format!("{:?}", a.models), format!("{:?}", b.models));
        assert_eq!(b.models[0].material.as_deref(), Some("white"));
        assert_eq!(b.models[0].triangles.len(), 3);
    }

    #[test]
    fn skipped_statements_warn_once_per_keyword_with_a_count() {
        let mut warnings = Vec::new();
        let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nl 1 2\nl 2 3\nl 3 1\ncstype bspline\n\
                   frobnicate 1\nfrobnicate 2\np 1\n";
        let src = MemorySource::new();
        load_obj(&src, Path::new("a.obj"), obj, &mut warnings).unwrap();
        assert_eq!(warnings.len(), 4, "{warnings:?}");
        assert!(
            warnings
                .iter()
                .any(|w| w.starts_with("a.obj:5: `l`") && w.contains("(3 lines)"))
        );
        assert!(warnings.iter().any(|w| w.starts_with("a.obj:8: `cstype`")));
        assert!(warnings.iter().any(|w| w.starts_with("a.obj:11: `p`")));
        assert!(warnings.iter().any(
            |w| w.starts_with("a.obj:9: unknown OBJ statement `frobnicate`")
                && w.contains("(2 lines)")
        ));
    }

    #[test]
    fn files_without_faces_are_empty() {
        for text in ["", "# only a comment\n\n", "v 0 0 0\n"] {
            let e = load(text).unwrap_err();
            assert!(matches!(e.kind, SceneErrorKind::Empty(_)), "{text:?}: {e}");
        }
        let e = load("v 0 0 0\nv 1 0 0\nf 1 2\n").unwrap_err();
        assert_eq!(e.line, Some(3));
    }

    #[test]
    fn one_number_texture_coordinates_and_bare_usemtl_lines_are_read_not_refused() {
        let obj = "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0.5\nvt 0.25\nvt 1\nusemtl white\n\
                   usemtl\nf 1/1 2/2 3/3\n";
        let loaded = load(obj).unwrap();
        assert_eq!(loaded.models[0].triangles.len(), 1);
        assert_eq!(loaded.models[0].material.as_deref(), Some("white"));
    }

    #[test]
    fn quads_are_triangulated_and_normals_kept() {
        let obj = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1 4//1\n";
        let loaded = load(obj).unwrap();
        let m = &loaded.models[0];
        assert_eq!(m.triangles.len(), 2);
        assert_eq!(m.normals.len(), m.positions.len());
    }
}
