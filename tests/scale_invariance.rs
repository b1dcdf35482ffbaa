//! Translation and scale invariance: the Cornell box moved by 1e5 mm, and scaled by 1e3 and
//! 1e-3 (camera moved and scaled with it), converges to the same image as the original.
//!
//! Independent path-traced renders (different seeds) are compared pixel by pixel: with each
//! pixel's own variance estimate, z = (a − b)/√(σ²ₐ/nₐ + σ²_b/n_b) is close to Student's t, so
//! the mean of z² over pixels must be ν/(ν − 2) within K of its own standard error; and the
//! image's channel means must agree within K standard errors.

mod stability;

use imphoton::sampling::SamplerKind;

use imphoton::film::FilmData;
use stability::*;

const RES: u32 = 32;
const SPP: u32 = 512;
const K: f64 = 4.5;

/// Mean over pixels of z² (each pixel's channels averaged, as they share samples) and its
/// standard error, plus how many pixels were left out for having no variance in either
/// image (pixels that see only the void past the open front).
fn z_squared(a: &FilmData, b: &FilmData) -> (f64, f64, usize) {
    let mut values = Vec::new();
    let mut flat = 0;
    for i in 0..a.pixel_count() {
        let (ma, mb) = (a.mean(i), b.mean(i));
        let (va, vb) = (a.estimate_variance(i), b.estimate_variance(i));
        let (na, nb) = (a.count(i), b.count(i));
        let mut sum = 0.0;
        let mut all_flat = true;
        for c in 0..3 {
            let var = va[c] / na + vb[c] / nb;
            if var > 0.0 {
                all_flat = false;
                sum += (ma[c] as f64 - mb[c] as f64).powi(2) / var;
            } else {
                assert_eq!(
                    ma[c], mb[c],
                    "pixel {i}: constant but different in the two images"
                );
            }
        }
        if all_flat {
            flat += 1;
        } else {
            values.push(sum / 3.0);
        }
    }
    let (mean, se) = mean_and_se(&values);
    (mean, se, flat)
}

/// Per channel, the image mean and its standard error (pixels are independent).
fn channel_means(data: &FilmData) -> [(f64, f64); 3] {
    let p = data.pixel_count() as f64;
    [0, 1, 2].map(|c| {
        let (mut sum, mut var) = (0.0, 0.0);
        for i in 0..data.pixel_count() {
            sum += data.mean(i)[c] as f64;
            var += data.estimate_variance(i)[c] / data.count(i);
        }
        (sum / p, var.sqrt() / p)
    })
}

#[test]
fn translated_and_scaled_cornell_boxes_converge_to_the_original_image() {
    // Welch's t needs independent samples (see `path_film_and_counters_with`).
    let original =
        path_film_and_counters_with(&cornell_original(RES), SPP, 1, SamplerKind::Independent).0;
    // z is close to t with ν = 2(n − 1) degrees of freedom (Welch, equal sample counts).
    let nu = 2.0 * (SPP as f64 - 1.0);
    let expected_z2 = nu / (nu - 2.0);
    let reference_means = channel_means(&original);
    for (seed, case) in [
        "cornell-translated",
        "cornell-scaled-1e3",
        "cornell-scaled-1e-3",
    ]
    .into_iter()
    .enumerate()
    {
        let variant = path_film_and_counters_with(
            &hard_scene(case, Some(RES)),
            SPP,
            10 + seed as u64,
            SamplerKind::Independent,
        )
        .0;
        let (z2, se, flat) = z_squared(&original, &variant);
        eprintln!(
            "{case}: mean z² = {z2:.4} ± {se:.4} (expected {expected_z2:.4}; {flat} empty pixels)"
        );
        assert!(
            (z2 - expected_z2).abs() <= K * se,
            "{case}: mean z² {z2} ± {se}: the image differs from the original's"
        );
        let variant_means = channel_means(&variant);
        for c in 0..3 {
            let ((ma, sa), (mb, sb)) = (reference_means[c], variant_means[c]);
            let se = (sa * sa + sb * sb).sqrt();
            eprintln!("  channel {c}: {mb:.5} vs original {ma:.5} ± {se:.5}");
            assert!(
                (ma - mb).abs() <= K * se,
                "{case}, channel {c}: mean {mb} vs original {ma} ± {se}"
            );
        }
        // The bound must be able to see a few-percent error, as a scale-dependent bug (units,
        // offsets, leaks) would make: judged on luminance, whose standard error is at most
        // the weighted sum of the channels' (the blue channel alone is dim in this box).
        let weights = [0.2126, 0.7152, 0.0722];
        let luminance: f64 = (0..3).map(|c| weights[c] * reference_means[c].0).sum();
        let se: f64 = (0..3)
            .map(|c| weights[c] * reference_means[c].1.hypot(variant_means[c].1))
            .sum();
        assert!(
            K * se < 0.03 * luminance,
            "{case}: too noisy to test ({se} of {luminance})"
        );
    }
}
