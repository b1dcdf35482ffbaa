//! The light-guide booth of `scenes/light-guides`: where the straight PMMA rod's light leaves
//! the rod after total internal reflection, the imphoton method and the path tracer agree
//! within their noise, on the exit face itself (camera paths through the rod to its LED, the
//! same kind of chain in both methods) and on the caustic the exit throws on the booth floor
//! (light paths through the rod merged into imphotons on the floor, against floor paths that
//! must find the LED through the rod).
//!
//! The caustic's bound is looser than the exit face's: a floor sample of the path tracer
//! reaches the LED through the rod only about once in a thousand (the face seen at grazing
//! angles, then the LED covering a third of the far face), so its noise per sample is some
//! 50 times its mean; within the test's time the bound is about ±25 % there, enough to catch
//! a guide that leaks, a lost η² or a photon counted twice, not percent-level differences.

mod common;

use common::*;
use imphoton::film::FilmData;
use imphoton::integrator::Estimator;
use imphoton::runtime::Mode;
use imphoton::scene::{CameraDesc, SceneDesc, load_scene};
use imphoton::spectral::luminance_of_rgb;
use imphoton::world::World;
use std::path::Path;

/// The D65 booth scene as committed, seen close up by `camera` at the straight rod's exit,
/// with only that rod's LED emitting: every light path then starts where the guide is fed,
/// and the comparison measures the guide's transport rather than the booth's diffuse light.
fn exit_scene(position: [f32; 3], look_at: [f32; 3], fov_deg: f32, res: [u32; 2]) -> SceneDesc {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/light-guides/scene-d65.toml");
    let mut desc = load_scene(&path).expect("scenes/light-guides/scene-d65.toml must load");
    for m in &mut desc.materials {
        if m.name != "led_rod" {
            m.emission = None;
        }
    }
    desc.camera = CameraDesc {
        position,
        look_at,
        up: [0.0, 1.0, 0.0],
        fov_deg,
        resolution: res,
    };
    desc
}

fn luminance(data: &FilmData, i: usize) -> f64 {
    luminance_of_rgb(data.mean(i)) as f64
}

/// Mean luminance over `pixels`, and the squared standard error of that mean from the
/// film's per-pixel variances (independent pixels: the path tracer's).
fn region_mean(data: &FilmData, pixels: &[usize]) -> (f64, f64) {
    let n = pixels.len() as f64;
    let w = [0.2126f64, 0.7152, 0.0722];
    let mut mean = 0.0;
    let mut var = 0.0;
    for &i in pixels {
        mean += luminance(data, i) / n;
        let v = data.estimate_variance(i);
        // Channels treated as perfectly correlated: an upper bound on the luminance variance.
        let sd: f64 = (0..3).map(|c| w[c] * v[c].sqrt()).sum();
        var += sd * sd / data.count(i) / (n * n);
    }
    (mean, var)
}

/// Pixels of a `w`-wide image within `grow` pixels (Chebyshev) of one where `pick` holds.
fn grown(pick: &[bool], w: usize, grow: i64) -> Vec<bool> {
    let (w, h) = (w as i64, (pick.len() / w) as i64);
    (0..pick.len())
        .map(|i| {
            let (x, y) = ((i as i64) % w, (i as i64) / w);
            (-grow..=grow).any(|dy| {
                (-grow..=grow).any(|dx| {
                    let (u, v) = (x + dx, y + dy);
                    (0..w).contains(&u) && (0..h).contains(&v) && pick[(v * w + u) as usize]
                })
            })
        })
        .collect()
}

/// Pixels where any of 8 × 8 primary rays meets the PMMA rod.
fn sees_pmma(desc: &SceneDesc) -> Vec<bool> {
    let world = World::from_desc(desc).expect("scene must build");
    let [w, h] = desc.camera.resolution;
    (0..w * h)
        .map(|i| {
            (0..64).any(|k| {
                let u = [
                    (k % 8) as f32 / 8.0 + 1.0 / 16.0,
                    (k / 8) as f32 / 8.0 + 1.0 / 16.0,
                ];
                let (o, d) = world.camera.generate_ray(i % w, i / w, u);
                world
                    .intersect(o, d, f32::INFINITY)
                    .is_some_and(|hit| desc.materials[hit.material as usize].name == "pmma")
            })
        })
        .collect()
}

fn pilot_luminance(desc: &SceneDesc) -> Vec<f64> {
    let pilot = render_imphoton_film(desc, imphoton_job(2, 1, 32, 101, Mode::ThreeLevel));
    (0..pilot.pixel_count())
        .map(|i| luminance(&pilot, i))
        .collect()
}

/// Compares the path tracer with both imphoton estimators over `region`, asserting that each
/// agrees within 4.5 standard errors and that the bound is below `tolerance` of the value.
fn compare(
    name: &str,
    desc: &SceneDesc,
    region: &[usize],
    spp: u32,
    tolerance: f64,
    job: impl Fn(u64) -> imphoton::runtime::ImphotonJob,
) {
    let start = std::time::Instant::now();
    let (p, p_var) = region_mean(&render_path_film(desc, spp, 7, 2), region);
    let path_secs = start.elapsed().as_secs_f64();
    for estimator in [Estimator::Mis, Estimator::Seed] {
        // Imphoton pixels of one phase share light paths, so their noise comes from replicates.
        let start = std::time::Instant::now();
        let values: Vec<f64> = (0..8)
            .map(|k| {
                let mut j = job(200 + k);
                j.estimator = estimator;
                region_mean(&render_imphoton_film(desc, j), region).0
            })
            .collect();
        let imphoton_secs = start.elapsed().as_secs_f64();
        let (i, i_se) = mean_and_standard_error(&values);
        let how = estimator.name();
        eprintln!(
            "{name} ({} pixels): path {p:.5} ± {:.5} in {path_secs:.1} s; imphoton ({how}) {i:.5} ± {i_se:.5} in {imphoton_secs:.1} s {values:?}",
            region.len(),
            p_var.sqrt()
        );
        let se = (p_var + i_se * i_se).sqrt();
        assert!(
            4.5 * se < tolerance * p,
            "{name} ({how}): bound too loose: ±{se}"
        );
        assert!(
            (p - i).abs() < 4.5 * se,
            "{name}: path {p} vs imphoton ({how}) {i} ± {se}"
        );
    }
}

#[test]
fn imphoton_and_path_tracing_agree_at_a_light_guide_exit() {
    // The exit face: centre (-134, 5.5, -238), facing (0.8, 0, 0.6) (gen-light-guides.py),
    // seen from 65 mm in front and above; the face fills about half the frame.
    let desc = exit_scene([-86.0, 30.5, -202.0], [-134.0, 5.5, -238.0], 7.0, [14, 14]);
    let lum = pilot_luminance(&desc);
    let top = lum.iter().copied().fold(0.0, f64::max);
    let face: Vec<usize> = (0..lum.len()).filter(|&i| lum[i] > 0.25 * top).collect();
    assert!(
        face.len() >= 50,
        "the exit face covers {} pixels",
        face.len()
    );
    compare("exit face", &desc, &face, 1536, 0.08, |seed| {
        let mut job = imphoton_job(2, 1, 48, seed, Mode::ThreeLevel);
        job.camera_paths = 4;
        job.photons_per_phase = 200;
        job
    });

    // The caustic on the floor in front of the exit, seen from above: floor pixels brighter
    // than 1/4 of the brightest, grown by 2 pixels so the photon kernel (2 pixel footprints
    // at first) blurs little light out of it; pixels that see the rod anywhere are left out.
    let desc = exit_scene(
        [-101.0, 100.0, -213.0],
        [-112.0, 0.0, -221.0],
        22.0,
        [16, 12],
    );
    let lum = pilot_luminance(&desc);
    let rod = sees_pmma(&desc);
    let top = (0..lum.len())
        .filter(|&i| !rod[i])
        .map(|i| lum[i])
        .fold(0.0, f64::max);
    let bright: Vec<bool> = (0..lum.len())
        .map(|i| !rod[i] && lum[i] > 0.25 * top)
        .collect();
    let bright = grown(&bright, 16, 2);
    let caustic: Vec<usize> = (0..lum.len()).filter(|&i| bright[i] && !rod[i]).collect();
    assert!(
        caustic.len() >= 40,
        "the caustic covers {} pixels",
        caustic.len()
    );
    // 20 480 path samples: at 10 240 the path tracer's own standard error (6 % of the value)
    // alone used up the 30 % bound at 4.5 σ, so whether the check could pass hung on the draw.
    compare("floor caustic", &desc, &caustic, 20480, 0.3, |seed| {
        let mut job = imphoton_job(2, 1, 24, seed, Mode::ThreeLevel);
        job.photons_per_phase = 1000;
        job
    });
}
