//! Scene files as other programs write them (tests/fixtures/exporters/, made by
//! scripts/gen-exporter-fixtures.py in the style of 3ds Max's and Blender's OBJ exporters):
//! they load with the meaning their authors gave them, their byte-level variants (BOM, CRLF,
//! trailing comments) render the same pixels, and a bare OBJ is framed so it shows its lit
//! interior, whichever side it is open to.

mod common;

use imphoton::film::read_exr_rgb;
use imphoton::scene::{FramingView, SceneDesc, SurfaceDesc, load_scene};
use imphoton::spectral::luminance_of_rgb;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/exporters")
        .join(name)
        .join("cornell.obj")
}

/// A fresh directory under the system temp dir, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> Self {
        static NEXT: AtomicUsize = AtomicUsize::new(0);
        let dir = std::env::temp_dir().join(format!(
            "imphoton-elsewhere-{tag}-{}-{}",
            std::process::id(),
            NEXT.fetch_add(1, Ordering::Relaxed)
        ));
        std::fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }

    fn write(&self, name: &str, contents: impl AsRef<[u8]>) -> PathBuf {
        let path = self.0.join(name);
        std::fs::write(&path, contents).unwrap();
        path
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A change to a file's bytes, as another program would write the same content.
type Edit = dyn Fn(&str) -> Vec<u8>;

/// Copies a fixture's OBJ and MTL into `dir`, each text passed through `edit`.
fn twin(dir: &TempDir, name: &str, edit: impl Fn(&str) -> Vec<u8>) -> PathBuf {
    let source = fixture(name);
    let obj = std::fs::read_to_string(&source).unwrap();
    let mtl = std::fs::read_to_string(source.with_extension("mtl")).unwrap();
    dir.write("cornell.mtl", edit(&mtl));
    dir.write("cornell.obj", edit(&obj))
}

fn lf(text: &str) -> String {
    text.replace("\r\n", "\n")
}

fn with_bom(text: &[u8]) -> Vec<u8> {
    let mut out = vec![0xEF, 0xBB, 0xBF];
    out.extend_from_slice(text);
    out
}

fn crlf(text: &str) -> String {
    lf(text).replace('\n', "\r\n")
}

/// What a scene renders from: geometry and materials, without names of files or warnings.
fn content(scene: &SceneDesc) -> String {
    format!(
        "{:?}\n{:?}\n{:?}",
        scene.meshes, scene.materials, scene.camera
    )
}

/// Opaque reflectors: Lambertian, or glossy by the MTL Phong rule where `Ks` > 0.
fn opaque_count(scene: &SceneDesc) -> usize {
    scene
        .materials
        .iter()
        .filter(|m| {
            matches!(
                m.surface,
                SurfaceDesc::Diffuse { .. } | SurfaceDesc::Glossy { .. }
            )
        })
        .count()
}

#[test]
fn exporter_style_cornell_boxes_are_diffuse_rooms_with_one_lamp() {
    for name in ["max-cornell", "blender-cornell"] {
        let scene = load_scene(&fixture(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(scene.triangle_count(), 32, "{name}");
        // Tf 1 1 1, Ni 1.5, d 1, Tr 0 under illum 2 are no glass: every wall is opaque.
        assert_eq!(opaque_count(&scene), 3, "{name}: {:?}", scene.materials);
        let lamps: Vec<_> = scene
            .materials
            .iter()
            .filter(|m| m.emission.is_some())
            .collect();
        assert_eq!(lamps.len(), 1, "{name}");
        assert!(
            !scene
                .materials
                .iter()
                .any(|m| matches!(m.surface, SurfaceDesc::Dielectric { .. })),
            "{name}"
        );
    }
    let max = load_scene(&fixture("max-cornell")).unwrap();
    let said = |needle: &str| max.warnings.iter().any(|w| w.contains(needle));
    assert!(
        // The fixture's map is only a PNG signature: a warning, and the plain `Kd`.
        said("is not a readable PNG or JPEG image") && said("`Material#25` uses its plain `Kd`"),
        "{:?}",
        max.warnings
    );
    assert!(
        said("1 texture found under another case or directory: `Maps\\White.PNG` as"),
        "{:?}",
        max.warnings
    );
    let blender = load_scene(&fixture("blender-cornell")).unwrap();
    // Blender writes Ks 0.5, Ns 225 on every wall: the Phong rule makes them glossy
    // (α = √(2/227)), scaled where Kd + Ks exceeds 1 (white: 0.75 + 0.5), with a warning.
    let glossy = blender
        .materials
        .iter()
        .filter(|m| matches!(m.surface, SurfaceDesc::Glossy { roughness, .. } if (roughness - (2.0f32 / 227.0).sqrt()).abs() < 1e-6))
        .count();
    assert_eq!(glossy, 3, "{:?}", blender.materials);
    let scaled: Vec<_> = blender
        .warnings
        .iter()
        .filter(|w| w.contains("Kd + Ks reaches"))
        .collect();
    assert!(
        scaled
            .iter()
            .any(|w| w.contains("`white`") && w.contains("scaled by")),
        "{:?}",
        blender.warnings
    );
    assert!(!blender.warnings.iter().any(|w| w.contains("Lambertian")));
}

#[test]
fn byte_order_marks_line_ends_and_trailing_comments_change_nothing() {
    let dir = TempDir::new("twins");
    let plain = load_scene(&twin(&dir, "blender-cornell", |t| lf(t).into_bytes())).unwrap();
    let variants: [(&str, Box<Edit>); 4] = [
        ("BOM", Box::new(|t: &str| with_bom(lf(t).as_bytes()))),
        ("CRLF", Box::new(|t: &str| crlf(t).into_bytes())),
        (
            "BOM + CRLF",
            Box::new(|t: &str| with_bom(crlf(t).as_bytes())),
        ),
        (
            "comments, tabs and indentation",
            Box::new(|t: &str| {
                lf(t)
                    .lines()
                    .map(|l| format!("\t {l}\t# {l} (exported)\n"))
                    .collect::<String>()
                    .into_bytes()
            }),
        ),
    ];
    for (what, edit) in variants {
        let scene = load_scene(&twin(&dir, "blender-cornell", edit))
            .unwrap_or_else(|e| panic!("{what}: {e}"));
        assert_eq!(content(&scene), content(&plain), "{what}");
    }
}

#[test]
fn a_twin_with_a_bom_and_crlf_renders_the_same_pixels_with_the_same_seed() {
    let dir = TempDir::new("pixels");
    let mut a = load_scene(&twin(&dir, "max-cornell", |t| with_bom(t.as_bytes()))).unwrap();
    let dir_b = TempDir::new("pixels-lf");
    let mut b = load_scene(&twin(&dir_b, "max-cornell", |t| lf(t).into_bytes())).unwrap();
    for scene in [&mut a, &mut b] {
        scene.set_resolution([24, 24]);
    }
    let fa = common::render_path_film(&a, 4, 7, 1);
    let fb = common::render_path_film(&b, 4, 7, 1);
    assert_eq!(fa.values, fb.values);
    assert!(common::mean_luminance(&fa) > 0.0);
}

/// Runs `imphoton render ARGS…` into `dir` and returns (exit code, stderr + stdout, mean
/// luminance of the image written).
fn render_cli(dir: &TempDir, args: &[&str]) -> (Option<i32>, String, f64) {
    let out = dir.0.join("out.exr");
    let output = Command::new(env!("CARGO_BIN_EXE_imphoton"))
        .arg("render")
        .args(args)
        .args(["--threads", "2", "--no-png", "--no-checkpoint", "--out"])
        .arg(&out)
        .output()
        .expect("the binary runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&output.stderr),
        String::from_utf8_lossy(&output.stdout)
    );
    let mean = read_exr_rgb(&out).map_or(f64::NAN, |image| {
        image
            .pixels
            .iter()
            .map(|&p| f64::from(luminance_of_rgb(p)))
            .sum::<f64>()
            / image.pixels.len() as f64
    });
    (output.status.code(), text, mean)
}

#[test]
fn a_box_open_towards_plus_z_is_framed_from_plus_z_and_shows_its_lit_interior() {
    let dir = TempDir::new("plus-z");
    let obj = fixture("max-cornell");
    let obj = obj.to_str().unwrap();
    let (code, text, mean) = render_cli(&dir, &[obj, "--spp", "4", "--resolution", "32x32"]);
    assert_eq!(code, Some(0), "{text}");
    assert!(
        text.contains("camera: framed from +z (no camera given)"),
        "{text}"
    );
    assert!(text.contains("camera framed from +z (automatic"), "{text}");
    // The same box seen from behind its back wall is black: the interior is what lit it.
    let outside = "278,273,-1400:278,273,0:40";
    let (code, text_behind, behind) = render_cli(
        &dir,
        &[
            obj,
            "--spp",
            "4",
            "--resolution",
            "32x32",
            "--camera",
            outside,
        ],
    );
    assert_eq!(code, Some(0), "{text_behind}");
    assert!(
        mean > 0.0 && behind == 0.0,
        "interior {mean}, behind {behind}"
    );
}

#[test]
fn a_box_open_towards_minus_z_is_turned_to_face_its_opening() {
    let dir = TempDir::new("minus-z");
    let obj = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-box/cornell-box.obj");
    let scene = load_scene(&obj).unwrap();
    assert_eq!(scene.framing.map(|f| f.view), Some(FramingView::FromPlusZ));
    let (code, text, mean) = render_cli(
        &dir,
        &[obj.to_str().unwrap(), "--spp", "4", "--resolution", "32x32"],
    );
    assert_eq!(code, Some(0), "{text}");
    assert!(
        text.contains("camera: framed from -z (+z saw no lit surface"),
        "{text}"
    );
    assert!(mean > 0.0, "{mean}");
}

#[test]
fn a_negative_camera_coordinate_is_a_value_and_a_black_view_has_no_nan() {
    let dir = TempDir::new("black");
    let obj = fixture("blender-cornell");
    // From behind the back wall, looking away from the box: nothing lit is in view.
    let away = "-12,3,-900:10,5,-2000:60";
    let (code, text, mean) = render_cli(
        &dir,
        &[
            obj.to_str().unwrap(),
            "--spp",
            "4",
            "--resolution",
            "16x16",
            "--camera",
            away,
        ],
    );
    assert_eq!(code, Some(0), "{text}");
    assert_eq!(mean, 0.0);
    assert!(
        text.contains("no error estimate: the image is black"),
        "{text}"
    );
    assert!(!text.contains("NaN") && !text.contains("inf%"), "{text}");
    // A target error on a black image ends the render and says why instead of running on.
    let (code, text, _) = render_cli(
        &dir,
        &[
            obj.to_str().unwrap(),
            "--target-error",
            "0.05",
            "--time",
            "10m",
            "--resolution",
            "16x16",
            "--camera",
            away,
        ],
    );
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("--target-error cannot be met"), "{text}");
}
