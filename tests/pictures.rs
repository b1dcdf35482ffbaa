//! Pictures a lighting engineer reads (issue 19): the auto-exposed PNG preview, the
//! `falsecolor` command, and the live preview rewritten during a render — through the library
//! and the real binary.

mod common;

use common::processes::{EXE, start_render, temp, wait_bounded};
use common::*;
use imphoton::film::{
    ERROR_CHANNEL, Exposure, ImageMetadata, RgbImage, choose_exposure, exposed_srgb8, write_exr,
    write_png,
};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

/// Width, height and RGB bytes of a PNG written by imphoton (8-bit RGB), decoded by the
/// image crate so the check does not depend on how the encoder compresses.
fn png_pixels(path: &Path) -> (u32, u32, Vec<u8>) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
    let decoded = image::load_from_memory_with_format(&bytes, image::ImageFormat::Png)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(decoded.color(), image::ColorType::Rgb8, "8-bit RGB");
    let rgb = decoded.to_rgb8();
    (rgb.width(), rgb.height(), rgb.into_raw())
}

/// A floor, a back wall and a ceiling light emitting `le`.
fn lit_room(le: f32) -> imphoton::scene::SceneDesc {
    scene(
        "lit-room",
        vec![
            quad([-1.0, 0.0, -1.0], [0.0, 0.0, 2.0], [2.0, 0.0, 0.0], 0),
            quad([-1.0, 0.0, 1.0], [0.0, 2.0, 0.0], [2.0, 0.0, 0.0], 0),
            quad([-0.3, 1.9, -0.3], [0.6, 0.0, 0.0], [0.0, 0.0, 0.6], 1),
        ],
        vec![diffuse("grey", 0.5, None), diffuse("light", 0.0, Some(le))],
        camera([0.0, 1.0, -3.0], [0.0, 0.6, 0.0], 50.0, 24),
    )
}

#[test]
fn exposure_chosen_from_the_image_is_invariant_to_scaling_the_scenes_emission() {
    // The same render (seed, one thread) with every light 1000 times brighter.
    let dim = render_path_film(&lit_room(0.01), 4, 7, 1).to_image();
    let bright = render_path_film(&lit_room(10.0), 4, 7, 1).to_image();
    for (a, b) in dim.pixels.iter().zip(&bright.pixels) {
        for c in 0..3 {
            assert!(
                (b[c] - 1000.0 * a[c]).abs() <= 1e-4 * b[c].abs() + 1e-30,
                "{a:?} {b:?}"
            );
        }
    }
    let (pa, pb) = (temp("dim.png"), temp("bright.png"));
    let ea = write_png(&pa, &dim, Exposure::Auto).unwrap();
    let eb = write_png(&pb, &bright, Exposure::Auto).unwrap();
    let ((wa, ha, a), (wb, hb, b)) = (png_pixels(&pa), png_pixels(&pb));
    std::fs::remove_file(&pa).ok();
    std::fs::remove_file(&pb).ok();
    assert_eq!((wa, ha, wb, hb), (24, 24, 24, 24));
    assert!(
        (ea.stops - eb.stops - 1000f64.log2()).abs() < 1e-4,
        "{ea:?} {eb:?}"
    );
    let worst = a.iter().zip(&b).map(|(x, y)| x.abs_diff(*y)).max().unwrap();
    assert!(worst <= 1, "the PNGs differ by up to {worst} levels");
    // Not trivially equal: the room is lit, neither black nor white.
    let mean = a.iter().map(|&v| v as f64).sum::<f64>() / a.len() as f64;
    assert!((30.0..220.0).contains(&mean), "mean 8-bit value {mean}");
    // At a fixed exposure the two differ: the invariance is the auto exposure's doing.
    let fixed = choose_exposure(&dim, Exposure::Stops(0.0));
    assert_ne!(exposed_srgb8(&dim, &fixed), exposed_srgb8(&bright, &fixed));
}

#[test]
fn a_black_render_gives_a_black_png_at_exposure_one() {
    // The camera inside a closed cube: every pixel is exactly 0.
    let out = temp("black.exr");
    let output = Command::new(EXE)
        .args(["render", "scenes/hard/camera-inside-object/scene.toml"])
        .args([
            "--spp",
            "2",
            "--threads",
            "1",
            "--no-checkpoint",
            "-q",
            "--out",
        ])
        .arg(&out)
        .output()
        .expect("the binary runs");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let png = out.with_extension("png");
    let (w, h, rgb) = png_pixels(&png);
    std::fs::remove_file(&out).ok();
    std::fs::remove_file(&png).ok();
    assert_eq!((w, h), (32, 32));
    assert!(
        rgb.iter().all(|&v| v == 0),
        "a black image must give a black PNG"
    );
    assert!(
        stdout.contains("PNG preview at +0.0 EV (auto: no light in the image)"),
        "the summary states the exposure: {stdout}"
    );
    assert!(!stdout.contains("NaN"), "{stdout}");
}

/// Runs `imphoton falsecolor ARGS…`: (exit code, stdout + stderr).
fn falsecolor(args: &[&std::ffi::OsStr]) -> (Option<i32>, String) {
    let output = Command::new(EXE)
        .arg("falsecolor")
        .args(args)
        .output()
        .expect("the binary runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(!text.contains("panicked"), "{text}");
    (output.status.code(), text)
}

fn os(s: &str) -> &std::ffi::OsStr {
    s.as_ref()
}

#[test]
fn falsecolor_on_a_bad_or_missing_exr_exits_2_with_a_message() {
    let missing = temp("no-such-image.exr");
    let (code, text) = falsecolor(&[missing.as_os_str()]);
    assert_eq!(code, Some(2), "{text}");
    assert!(
        text.contains("imphoton: error: ") && text.contains("no-such-image.exr"),
        "{text}"
    );

    let garbage = temp("garbage.exr");
    std::fs::write(&garbage, b"not an EXR at all").unwrap();
    let (code, text) = falsecolor(&[garbage.as_os_str()]);
    std::fs::remove_file(&garbage).ok();
    assert_eq!(code, Some(2), "{text}");
    assert!(
        text.contains("garbage.exr") && text.contains("not a readable EXR"),
        "{text}"
    );

    // An EXR without the error layer, asked for it.
    let plain = temp("plain.exr");
    let image = RgbImage {
        width: 4,
        height: 4,
        pixels: vec![[0.01; 3]; 16],
    };
    write_exr(&plain, &image, None, &ImageMetadata::default()).unwrap();
    let (code, text) = falsecolor(&[plain.as_os_str(), os("--layer"), os("error")]);
    assert_eq!(code, Some(2), "{text}");
    assert!(
        text.contains("plain.exr") && text.contains(ERROR_CHANNEL),
        "{text}"
    );
    // Ranges that cannot be drawn.
    let (code, text) = falsecolor(&[
        plain.as_os_str(),
        os("--min"),
        os("5"),
        os("--max"),
        os("1"),
    ]);
    assert_eq!(code, Some(2), "{text}");
    let (code, text) = falsecolor(&[plain.as_os_str(), os("--log"), os("--min"), os("0")]);
    assert_eq!(code, Some(2), "{text}");
    assert!(text.contains("positive"), "{text}");
    std::fs::remove_file(&plain).ok();
}

#[test]
fn falsecolor_draws_the_layer_with_a_legend_beside_it() {
    let exr = temp("ramp.exr");
    // Luminance rising left to right; the error layer 0–10 %.
    let (w, h) = (64u32, 48u32);
    let image = RgbImage {
        width: w,
        height: h,
        pixels: (0..w * h).map(|i| [(i % w) as f32 * 1e-4; 3]).collect(),
    };
    let error: Vec<f32> = (0..w * h)
        .map(|i| (i / w) as f32 * 0.1 / h as f32)
        .collect();
    write_exr(
        &exr,
        &image,
        Some((ERROR_CHANNEL, &error)),
        &ImageMetadata::default(),
    )
    .unwrap();
    let out = temp("ramp-fc.png");
    let (code, text) = falsecolor(&[
        exr.as_os_str(),
        os("--out"),
        out.as_os_str(),
        os("--contours"),
        os("3"),
    ]);
    assert_eq!(code, Some(0), "{text}");
    assert!(
        text.contains("cd/m²") && text.contains("linear scale 0–"),
        "{text}"
    );
    let (pw, ph, rgb) = png_pixels(&out);
    assert!(pw > w + 20 && ph >= h, "legend beside the image: {pw}×{ph}");
    // Left to right the map grows lighter (viridis), row 0.
    let lightness = |x: u32| {
        let i = 3 * x as usize;
        rgb[i] as u32 + rgb[i + 1] as u32 * 2 + rgb[i + 2] as u32 / 2
    };
    assert!(lightness(w - 1) > lightness(w / 2) && lightness(w / 2) > lightness(0));
    std::fs::remove_file(&out).ok();

    // The default output name of the error layer, in %.
    let (code, text) = falsecolor(&[exr.as_os_str(), os("--layer"), os("error")]);
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains(" %"), "{text}");
    let default_out = exr.with_extension("error.png");
    assert!(png_pixels(&default_out).0 > w);
    std::fs::remove_file(&default_out).ok();
    std::fs::remove_file(&exr).ok();
}

#[test]
fn the_live_preview_is_rewritten_while_the_render_runs() {
    let out = temp("live.exr");
    let png = out.with_extension("png");
    std::fs::remove_file(&png).ok();
    let out_text = out.to_string_lossy().into_owned();
    let (mut child, _run, _stderr) = start_render(&[
        "--time",
        "120s",
        "--resolution",
        "32x32",
        "--threads",
        "1",
        "--snapshot-interval-ms",
        "100",
        "--merge-every",
        "100ms",
        "--preview-every",
        "200ms",
        "--no-checkpoint",
        "--out",
        &out_text,
    ]);
    use std::os::unix::fs::MetadataExt;
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut inodes = Vec::new();
    while inodes.len() < 2 && Instant::now() < deadline {
        if let Ok(meta) = std::fs::metadata(&png)
            && inodes.last() != Some(&meta.ino())
        {
            inodes.push(meta.ino());
            // Every version a viewer can open is a whole picture.
            assert_eq!(png_pixels(&png).0, 32);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let still_running = child.try_wait().expect("try_wait").is_none();
    let pid = nix::unistd::Pid::from_raw(child.id() as i32);
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGINT).expect("SIGINT");
    let status = wait_bounded(&mut child, Duration::from_secs(60), "render after Ctrl-C");
    std::fs::remove_file(&out).ok();
    std::fs::remove_file(&png).ok();
    assert!(status.success(), "{status:?}");
    assert!(
        inodes.len() >= 2,
        "the preview was not written and then replaced during the render"
    );
    assert!(
        still_running,
        "the preview must appear before the render ends"
    );
    // No temp files of the atomic writes are left beside the output.
    let prefix = format!(".{}", png.file_name().unwrap().to_string_lossy());
    let leftovers: Vec<_> = std::fs::read_dir(png.parent().unwrap())
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}
