//! Levels 1–2 and the single-level baseline compute the same estimator: one group, four
//! groups with cross-map gathering, and the baseline converge to statistically identical
//! images (same radius schedule, so the same bias; differences are noise only). Batches
//! sized by the pixels that see a surface do too, with light paths for those pixels only.

mod common;

use common::*;
use imphoton::film::FilmData;
use imphoton::runtime::Mode;
use imphoton::scene::builtin_cornell_box;

/// Mean over pixels and channels of z² = (a − b)²/(σa² + σb²), and its standard error.
fn difference_z_squared(a: &FilmData, b: &FilmData) -> (f64, f64) {
    let mut z2 = Vec::new();
    for i in 0..a.pixel_count() {
        let (va, vb) = (a.estimate_variance(i), b.estimate_variance(i));
        let (ma, mb) = (a.mean(i), b.mean(i));
        for c in 0..3 {
            let v = va[c] / a.count(i) + vb[c] / b.count(i);
            if v > 0.0 {
                z2.push((ma[c] as f64 - mb[c] as f64).powi(2) / v);
            }
        }
    }
    mean_and_standard_error(&z2)
}

#[test]
fn one_group_four_groups_and_single_level_agree_statistically() {
    let mut desc = builtin_cornell_box();
    desc.camera.resolution = [48, 48];
    let phases = 96;
    let one = render_imphoton_film(&desc, imphoton_job(1, 2, phases, 11, Mode::ThreeLevel));
    let four = render_imphoton_film(&desc, imphoton_job(4, 1, phases, 12, Mode::ThreeLevel));
    let single = render_imphoton_film(&desc, imphoton_job(1, 2, phases, 13, Mode::SingleLevel));
    // Phases in batches of at most 2 tiles (of 4 per group): maps and light paths per batch.
    let mut batched_job = imphoton_job(2, 1, phases, 14, Mode::ThreeLevel);
    batched_job.batch_tiles = 2;
    let batched = render_imphoton_film(&desc, batched_job);
    for (name, other) in [
        ("four groups", &four),
        ("single-level", &single),
        ("batches of 2 tiles", &batched),
    ] {
        let (m, se) = difference_z_squared(&one, other);
        eprintln!("one group vs {name}: mean z² {m:.3} ± {se:.3}");
        // One-sided: the golden-ratio wavelength sequence makes phases negatively correlated
        // in colour, so the spread of phase estimates overstates the noise of their mean and
        // agreeing renders give mean z² below 1; a systematic difference would push it above.
        assert!(m < 1.0 + 5.0 * se, "{name}: mean z² {m} ± {se}");
        assert!(se < 0.05, "{name}: too noisy to test");
    }
}

#[test]
fn every_pixel_gets_one_estimate_per_phase_whatever_the_layout() {
    let mut desc = builtin_cornell_box();
    desc.camera.resolution = [70, 45];
    for (groups, tpg, mode, batch_tiles) in [
        (1, 1, Mode::ThreeLevel, 64),
        (3, 1, Mode::ThreeLevel, 64),
        (2, 2, Mode::SingleLevel, 64),
        (2, 1, Mode::ThreeLevel, 1),
        (1, 2, Mode::SingleLevel, 3),
    ] {
        let mut job = imphoton_job(groups, tpg, 5, 1, mode);
        job.batch_tiles = batch_tiles;
        let data = render_imphoton_film(&desc, job);
        for i in 0..data.pixel_count() {
            assert_eq!(data.count(i), 5.0, "{groups}×{tpg} {mode:?}: pixel {i}");
        }
    }
}

#[test]
fn one_group_renders_are_reproducible_from_their_seed() {
    // Within one group every light path of a phase is tested against the group's map, so a
    // seed fixes the image up to the order of floating-point additions.
    let mut desc = builtin_cornell_box();
    desc.camera.resolution = [32, 32];
    let a = render_imphoton_film(&desc, imphoton_job(1, 2, 24, 11, Mode::ThreeLevel));
    let b = render_imphoton_film(&desc, imphoton_job(1, 2, 24, 11, Mode::ThreeLevel));
    for i in 0..a.pixel_count() {
        let (ma, mb) = (a.mean(i), b.mean(i));
        for c in 0..3 {
            assert!(
                (ma[c] - mb[c]).abs() <= 1e-5 * (ma[c].abs() + 1e-3),
                "pixel {i}: {ma:?} vs {mb:?}"
            );
        }
    }
}

#[test]
fn light_paths_follow_the_pixels_that_see_a_surface_and_batches_sized_by_them_agree() {
    // A 3:1 view of the Cornell box: about two thirds of the pixels look past the box into
    // nothing, leave no imphoton and ask for no light paths.
    let mut desc = builtin_cornell_box();
    desc.camera.resolution = [144, 48];
    let phases = 96;
    let pixels = 144 * 48;
    let (whole, whole_progress) =
        render_imphoton_with_progress(&desc, imphoton_job(1, 2, phases, 21, Mode::ThreeLevel));
    // Batches of one tile's worth of gathering pixels (at most 4 tiles): background tiles
    // widen them, and each batch's light paths follow its own estimate.
    let mut batched_job = imphoton_job(2, 1, phases, 22, Mode::ThreeLevel);
    batched_job.batch_tiles = 1;
    let (batched, batched_progress) = render_imphoton_with_progress(&desc, batched_job);
    for (name, progress) in [
        ("whole masks", &whole_progress),
        ("batched", &batched_progress),
    ] {
        let per_phase = progress.counters.light_paths as f64 / phases as f64;
        let camera_hits = progress.counters.imphotons as f64 / phases as f64;
        eprintln!("{name}: {per_phase:.0} light paths and {camera_hits:.0} imphotons per phase");
        assert!(
            per_phase < 0.6 * pixels as f64,
            "{name}: {per_phase} per phase"
        );
        // One light path per pixel that left an imphoton, give or take the tiles' floors
        // and the probe's guess for the first phase.
        assert!(
            (per_phase / camera_hits - 1.0).abs() < 0.15,
            "{name}: {per_phase} light paths for {camera_hits} imphotons"
        );
    }
    for i in 0..whole.pixel_count() {
        assert_eq!(batched.count(i), phases as f64, "pixel {i}");
    }
    let (m, se) = difference_z_squared(&whole, &batched);
    eprintln!("whole masks vs batches by gathering pixels: mean z² {m:.3} ± {se:.3}");
    assert!(m < 1.0 + 5.0 * se, "mean z² {m} ± {se}");
    assert!(se < 0.05, "too noisy to test");
}
