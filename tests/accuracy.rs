//! Is the renderer's own error estimate honest? On the Cornell box (against the measured
//! reference) and on a caustic scene (against a long path-traced reference), at several
//! times from early to late, the estimated error must lie within a factor of 2 of the true
//! one; and `--target-error` must stop renders whose true error is at or below the target in
//! at least 90 % of seeded trials.

mod common;

use common::*;
use imphoton::accuracy::{
    ErrorMetric, RareEvents, error_bound, estimate_error_sampled, image_error,
};
use imphoton::coordinator::{Machine, Reference, RenderRequest, TargetError, Workers, coordinate};
use imphoton::film::{FilmData, RgbImage, read_exr_rgb};
use imphoton::integrator::initial_radius;
use imphoton::runtime::{JOB_VERSION, JobDescription, MethodJob, Mode, SceneRef, SignalWatcher};
use imphoton::scene::{SceneDesc, builtin_cornell_box, load_scene};
use imphoton::shm::RunId;
use imphoton::world::World;
use std::path::Path;
use std::time::Duration;

/// The Cornell reference's noise at 256² (its README): 0.8 % relative.
const CORNELL_REFERENCE_NOISE: f64 = 0.008;
/// Its luminance's (the same README): 0.63 %.
const CORNELL_REFERENCE_LUMINANCE_NOISE: f64 = 0.0063;

fn cornell_reference(res: u32) -> (RgbImage, f64) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/cornell-box/reference-256.exr"
    );
    let fine = read_exr_rgb(Path::new(path)).expect("reference");
    let factor = (256 / res) as f64;
    (downsample(&fine, res), CORNELL_REFERENCE_NOISE / factor)
}

fn cornell(res: u32) -> SceneDesc {
    let mut d = builtin_cornell_box();
    d.camera.resolution = [res, res];
    d
}

/// (true error with the reference's noise removed, estimated error), both in `metric`.
/// `rare`: as a render of the scene estimates it (the workers' effects analysis: Cornell box
/// `Absent`, caustic `Possible`).
fn true_and_estimated(
    data: &FilmData,
    reference: &RgbImage,
    reference_noise: f64,
    rare: RareEvents,
    metric: ErrorMetric,
) -> (f64, f64) {
    let e = image_error(&data.to_image(), reference, metric.true_metric()).expect("same size");
    (
        (e * e - reference_noise * reference_noise).max(0.0).sqrt(),
        estimate_error_sampled(data, usize::MAX, rare, metric).relative,
    )
}

fn assert_within_factor_two(what: &str, truth: f64, estimate: f64) {
    eprintln!(
        "{what}: true {truth:.4}, estimated {estimate:.4}, ratio {:.2}",
        estimate / truth
    );
    assert!(
        estimate <= 2.0 * truth && truth <= 2.0 * estimate,
        "{what}: true {truth} vs estimated {estimate}"
    );
}

/// [`assert_within_factor_two`] for `data` per channel and in luminance, each against the
/// reference with its own noise (`noise`: per channel, luminance).
fn assert_calibrated_in_both_metrics(
    what: &str,
    data: &FilmData,
    reference: &RgbImage,
    noise: [f64; 2],
    rare: RareEvents,
) {
    for (metric, noise) in [ErrorMetric::Rgb, ErrorMetric::Luminance]
        .into_iter()
        .zip(noise)
    {
        let (t, e) = true_and_estimated(data, reference, noise, rare, metric);
        assert_within_factor_two(&format!("{what} ({metric:?})"), t, e);
    }
}

#[test]
fn cornell_error_estimates_are_within_a_factor_of_two_early_and_late() {
    let res = 64;
    let (reference, noise) = cornell_reference(res);
    let luminance_noise = CORNELL_REFERENCE_LUMINANCE_NOISE * noise / CORNELL_REFERENCE_NOISE;
    let desc = cornell(res);
    let world = World::from_desc(&desc).expect("cornell");
    for (phases, seed) in [(16u64, 31u64), (64, 32), (256, 33)] {
        let mut job = imphoton_job(2, 1, phases, seed, Mode::ThreeLevel);
        // The radius of the default 256² render, in scene units.
        job.radius.initial = initial_radius(&world, 0.5);
        let data = render_imphoton_film(&desc, job);
        assert_calibrated_in_both_metrics(
            &format!("cornell imphoton, {phases} phases"),
            &data,
            &reference,
            [noise, luminance_noise],
            RareEvents::Absent,
        );
    }
    for (spp, seed) in [(16u32, 41u64), (128, 42)] {
        let data = render_path_film(&desc, spp, seed, 2);
        assert_calibrated_in_both_metrics(
            &format!("cornell path, {spp} spp"),
            &data,
            &reference,
            [noise, luminance_noise],
            RareEvents::Absent,
        );
    }
}

#[test]
fn caustic_error_estimates_are_within_a_factor_of_two_early_and_late() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/caustic-sphere");
    let desc = load_scene(&Path::new(dir).join("scene.toml")).expect("caustic scene");
    let reference =
        read_exr_rgb(&Path::new(dir).join("reference-48.exr")).expect("caustic reference");
    // The reference's own estimated relative error (from its metadata: 172 821 path-traced
    // samples per pixel, 10 minutes on 2 CPUs) is 2.1 %; removed in quadrature.
    let noise = 0.0213;
    // Seen through the ball the caustic makes rare, very large estimates: early errors are
    // heavy-tailed. Seed 52 at 64 phases met one of the largest seen (true error 0.73 where
    // other seeds give 0.35); the estimate (0.38) stays within the factor of 2.
    for (phases, seed) in [(16u64, 51u64), (64, 52), (256, 53)] {
        let data = render_imphoton_film(&desc, imphoton_job(2, 1, phases, seed, Mode::ThreeLevel));
        // The reference's luminance noise is not measured; its per-channel figure is the
        // larger, and subtracting more makes the check the stricter for an over-estimate.
        assert_calibrated_in_both_metrics(
            &format!("caustic imphoton, {phases} phases"),
            &data,
            &reference,
            [noise, noise],
            RareEvents::Possible,
        );
    }
}

#[test]
fn target_error_stops_renders_whose_true_error_meets_the_target() {
    const TRIALS: u64 = 40;
    const TARGET: f64 = 0.25;
    const CONFIDENCE: f64 = 0.95;
    let res = 32;
    let (reference, noise) = cornell_reference(res);
    let exe = env!("CARGO_BIN_EXE_imphoton");
    let machine = Machine::read(None).expect("topology");
    let plan = machine.plan(Some(1), None, None).expect("plan");
    let mut met = 0;
    let mut worst = 0.0f64;
    for trial in 0..TRIALS {
        let job = JobDescription {
            version: JOB_VERSION,
            scene: SceneRef::Builtin,
            resolution: Some([res, res]),
            camera: None,
            method: MethodJob::Imphoton {
                single_level: false,
                groups: None,
                threads_per_group: None,
                sync_every: 2,
                photons_per_phase: None,
                radius_scale: Some(2.0),
                alpha: 2.0 / 3.0,
                pin_threads: false,
                estimator: imphoton::integrator::Estimator::Mis,
                adapt_emission: true,
            },
            seed: 1000 + trial,
            max_depth: None,
            nodes: 1,
            quota_per_node: None,
            snapshot_interval_ms: 20,
            first_phase: 1,
            continues: None,
            effects: imphoton::effects::EffectsChoice::Auto,
            sampler: common::test_sampler(),
            sequence_seed: 1000 + trial,
        };
        let out = std::env::temp_dir().join(format!(
            "imphoton-target-{}-{trial}.exr",
            std::process::id()
        ));
        let mut request = RenderRequest::measurement(
            RunId::random().expect("run id"),
            job,
            Workers::Spawn {
                exe: exe.into(),
                nodes: plan.nodes.clone(),
                bind: false,
            },
            out.clone(),
            Duration::from_millis(20),
        );
        // A watchdog: a render that never reaches the target fails the trial.
        request.time = Some(Duration::from_secs(30));
        request.target_error = Some(TargetError {
            error: TARGET,
            confidence: CONFIDENCE,
        });
        request.reference = Some(Reference {
            image: reference.clone(),
            noise,
        });
        let outcome = coordinate(&request, &SignalWatcher::default(), &mut |_| {}).expect("render");
        std::fs::remove_file(&out).ok();
        assert_eq!(
            outcome.status.stop_reason,
            Some("target error reached"),
            "trial {trial}"
        );
        // The Cornell box has no caustics: its workers say so, and the estimate trusts the
        // halves of each pixel's estimates alone.
        assert_eq!(outcome.merged.rare_events(), RareEvents::Absent);
        let (truth, _) = true_and_estimated(
            &outcome.merged.film,
            &reference,
            noise,
            RareEvents::Absent,
            ErrorMetric::Rgb,
        );
        assert!(
            error_bound(&outcome.status.error, CONFIDENCE) <= TARGET * 1.0001 || truth <= TARGET
        );
        worst = worst.max(truth);
        if truth <= TARGET {
            met += 1;
        }
    }
    eprintln!("target {TARGET}: true error met it in {met}/{TRIALS} trials (worst {worst:.4})");
    assert!(
        met as f64 >= 0.9 * TRIALS as f64,
        "only {met}/{TRIALS} trials met the target"
    );
}
