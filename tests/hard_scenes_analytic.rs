//! Hard cases whose right answer is known in closed form: the diffuse, dielectric and nested
//! dielectric furnaces, a light-tight cube around the camera, a closed mirror box, and light
//! grazing a floor at 89.9°. Every bound is k standard errors of the render's own noise.

mod stability;

use imphoton::sampling::SamplerKind;

use imphoton::film::FilmData;
use imphoton::spectral::{luminance_of_rgb, spectrum_to_xyz, xyz_to_rgb};
use stability::*;

/// Bounds are this many standard errors: a false alarm about once in 150 000 per check.
const K: f64 = 4.5;

/// Checks replicate estimates of one quantity against `expected` within K standard errors,
/// and that the bound is below `resolution` (relative) so that passing means something.
fn assert_replicates_match(values: &[f64], expected: f64, resolution: f64, what: &str) {
    let (mean, se) = mean_and_se(values);
    eprintln!("{what}: {mean:.5} ± {se:.5} (expected {expected:.5})");
    assert!(
        (mean - expected).abs() <= K * se,
        "{what}: {mean:.6} ± {se:.6} from replicates {values:?}, expected {expected}"
    );
    assert!(
        K * se < resolution * expected,
        "{what}: too noisy to test ({se})"
    );
}

/// Linear Rec.709 colour of a constant spectrum of 1.
fn rgb_of_unit_spectrum() -> [f64; 3] {
    xyz_to_rgb(spectrum_to_xyz(|_| 1.0)).map(f64::from)
}

/// Per pixel and channel z = (mean − expected)/standard error, from the film's own variance.
/// Returns the mean of z² over pixels (each pixel's three channels averaged first, since they
/// share samples) and its standard error.
fn z_squared_against_constant(data: &FilmData, expected: [f64; 3]) -> (f64, f64) {
    let per_pixel: Vec<f64> = (0..data.pixel_count())
        .map(|i| {
            let (mean, var, n) = (data.mean(i), data.estimate_variance(i), data.count(i));
            (0..3)
                .map(|c| (mean[c] as f64 - expected[c]).powi(2) / (var[c] / n))
                .sum::<f64>()
                / 3.0
        })
        .collect();
    mean_and_se(&per_pixel)
}

#[test]
fn diffuse_furnace_scene_shows_le_over_one_minus_albedo_under_both_methods() {
    let desc = hard_scene("diffuse-furnace", None);
    let expected = 1.0 / (1.0 - 0.5);
    let path: Vec<f64> = (0..6)
        .map(|seed| mean_luminance(&path_film_and_counters(&desc, 32, seed).0))
        .collect();
    assert_replicates_match(&path, expected, 0.01, "diffuse furnace, path");
    // The imphoton estimate is noisier (and its replicate spread varies from run to run, as
    // cross-map gathering depends on timing): eight replicates hold the bound under 2 %,
    // still far below the error a misread albedo or emission would make.
    let imphoton: Vec<f64> = (0..8)
        .map(|seed| mean_luminance(&imphoton_film_and_counters(&desc, 48, 100 + seed).0))
        .collect();
    assert_replicates_match(&imphoton, expected, 0.02, "diffuse furnace, imphoton");
}

#[test]
fn dielectric_furnaces_show_the_enclosure_radiance_in_every_pixel() {
    // Fresnel reflection plus transmission is 1 and radiance/η² is invariant, so a glass
    // sphere (and water inside glass) in an enclosure of radiance 1 is invisible.
    let spp = 256;
    // With the pixel's own variance estimate, z follows Student's t with n − 1 degrees of
    // freedom, whose E[z²] = (n − 1)/(n − 3).
    let n = spp as f64;
    let expected_z2 = (n - 1.0) / (n - 3.0);
    for case in ["dielectric-furnace", "nested-dielectrics"] {
        let desc = hard_scene(case, Some(24));
        // Student's t needs independent samples (see `path_film_and_counters_with`).
        let (data, _) = path_film_and_counters_with(&desc, spp, 3, SamplerKind::Independent);
        let (z2, se) = z_squared_against_constant(&data, rgb_of_unit_spectrum());
        eprintln!("{case}, path: mean z² = {z2:.4} ± {se:.4} (expected {expected_z2:.4})");
        assert!(
            (z2 - expected_z2).abs() <= K * se,
            "{case}: mean z² {z2} ± {se}: some pixels differ from the enclosure's radiance"
        );
        // Imphoton: every camera path of a phase carries exactly the enclosure's radiance at
        // the phase's wavelengths, so whole-image means of independent renders test it.
        let values: Vec<f64> = (0..6)
            .map(|seed| mean_luminance(&imphoton_film_and_counters(&desc, 16, 40 + seed).0))
            .collect();
        assert_replicates_match(&values, 1.0, 0.01, &format!("{case}, imphoton"));
    }
}

#[test]
fn a_closed_cube_around_the_camera_lets_no_light_in() {
    // Light outside a closed opaque cube can reach the camera inside only by leaking through
    // its walls (shadow rays, spawned rays, or gathers across the wall): the image is black.
    let desc = hard_scene("camera-inside-object", Some(32));
    let (path, _) = path_film_and_counters(&desc, 16, 5);
    let (imphoton, counters) = imphoton_film_and_counters(&desc, 16, 5);
    for (method, data) in [("path", &path), ("imphoton", &imphoton)] {
        let lit: Vec<usize> = (0..data.pixel_count())
            .filter(|&i| data.mean(i) != [0.0; 3])
            .collect();
        assert!(
            lit.is_empty(),
            "{method}: {} pixels see light leaking into the cube, e.g. pixel {:?} = {:?}",
            lit.len(),
            lit.first(),
            lit.first().map(|&i| data.mean(i))
        );
    }
    // The forward pass did run and did meet the cube from outside.
    assert!(counters.light_paths > 0 && counters.imphotons > 0);
}

#[test]
fn a_closed_mirror_box_never_shows_more_than_its_light_emits() {
    // Each camera path reaches the light (radiance 10) after k mirror bounces of
    // reflectance 0.9, so every pixel's expectation is at most 10 and the light itself is 10.
    const LE: f64 = 10.0;
    let desc = hard_scene("mirror-box", Some(24));
    let (path, _) = path_film_and_counters(&desc, 64, 11);
    let (imphoton, _) = imphoton_film_and_counters(&desc, 8, 11);
    for (method, data) in [("path", &path), ("imphoton", &imphoton)] {
        let mut brightest = (0.0f64, 0.0f64);
        let mut over = Vec::new();
        for i in 0..data.pixel_count() {
            let (mean, var, n) = (data.mean(i), data.estimate_variance(i), data.count(i));
            let y = luminance_of_rgb(mean) as f64;
            // sd(Σ wᵢ cᵢ) ≤ Σ wᵢ sd(cᵢ) whatever the channels' correlation: a derived,
            // conservative standard error of the pixel's luminance.
            let weights = [0.2126, 0.7152, 0.0722];
            let se: f64 = (0..3).map(|c| weights[c] * (var[c] / n).sqrt()).sum();
            if y > LE + K * se {
                over.push((i, y, se));
            }
            if y > brightest.0 {
                brightest = (y, se);
            }
        }
        eprintln!(
            "mirror box, {method}: brightest pixel Y = {:.4} ± {:.4}, mean Y = {:.4}",
            brightest.0,
            brightest.1,
            mean_luminance(data)
        );
        assert!(
            over.is_empty(),
            "{method}: pixels brighter than the light: {over:?}"
        );
        assert!(
            mean_luminance(data) > 0.0,
            "{method}: the light must be seen"
        );
    }
}

/// Radiance of the grazing-light floor at the origin: (ρ/π) Le ∫ cosθ_floor cosθ_light / d² dA
/// over the 1 × 1 light at distance 1000 whose centre is 0.1° above the floor, by a midpoint
/// rule (the integrand is smooth; 400² points are exact to ~1e-9).
fn grazing_light_expected_radiance() -> f64 {
    let (rho, le, distance) = (0.8, 1.0e9, 1000.0f64);
    let h = distance * 0.1f64.to_radians().tan();
    let steps = 400;
    let mut integral = 0.0;
    for i in 0..steps {
        for j in 0..steps {
            let x = -0.5 + (i as f64 + 0.5) / steps as f64;
            let y = h - 0.5 + (j as f64 + 0.5) / steps as f64;
            let d2 = x * x + y * y + distance * distance;
            let d = d2.sqrt();
            integral += (y / d) * (distance / d) / d2 / (steps * steps) as f64;
        }
    }
    rho / std::f64::consts::PI * le * integral
}

/// Mean luminance of the 2 × 2 pixels around the image centre (where the camera looks at the
/// origin; the floor's radiance is linear there to a part in 10⁶ over that footprint).
fn centre_luminance(data: &FilmData) -> f64 {
    let w = data.width as usize;
    let (cx, cy) = (w / 2, data.height as usize / 2);
    [(cx - 1, cy - 1), (cx, cy - 1), (cx - 1, cy), (cx, cy)]
        .iter()
        .map(|&(x, y)| luminance_of_rgb(data.mean(y * w + x)) as f64)
        .sum::<f64>()
        / 4.0
}

#[test]
fn light_grazing_the_floor_at_89_9_degrees_gives_the_analytic_radiance() {
    let expected = grazing_light_expected_radiance();
    let desc = hard_scene("grazing-light", Some(32));
    let path: Vec<f64> = (0..8)
        .map(|seed| centre_luminance(&path_film_and_counters(&desc, 64, seed).0))
        .collect();
    assert_replicates_match(&path, expected, 0.02, "grazing light, path");
    let imphoton: Vec<f64> = (0..8)
        .map(|seed| centre_luminance(&imphoton_film_and_counters(&desc, 64, 50 + seed).0))
        .collect();
    assert_replicates_match(&imphoton, expected, 0.02, "grazing light, imphoton");
}

fn mean_luminance(data: &FilmData) -> f64 {
    let image = data.to_image();
    image
        .pixels
        .iter()
        .map(|&p| luminance_of_rgb(p) as f64)
        .sum::<f64>()
        / image.pixels.len() as f64
}
