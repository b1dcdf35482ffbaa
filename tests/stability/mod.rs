//! Shared helpers of the numerical-stability tests: the hard-case scenes of `scenes/hard/`,
//! render drivers that keep the kernels' counters, and small statistics.
#![allow(dead_code)]

use imphoton::film::{Film, FilmData};
use imphoton::integrator::{Estimator, PathSettings, RadiusSchedule, initial_radius};
use imphoton::runtime::{ImphotonJob, Mode, PathJob, RenderControl, render_imphoton, render_path};
use imphoton::scene::{SceneDesc, load_scene};
use imphoton::util::Counters;
use imphoton::world::World;
use std::path::PathBuf;

/// The sampler the statistical tests render with: the renderer's default, or the one named by
/// `IMPHOTON_TEST_SAMPLER` (`sobol` or `independent`), so the same tests check both.
pub fn test_sampler() -> imphoton::sampling::SamplerKind {
    match std::env::var("IMPHOTON_TEST_SAMPLER").as_deref() {
        Ok("independent") => imphoton::sampling::SamplerKind::Independent,
        Ok("sobol") => imphoton::sampling::SamplerKind::Sobol,
        _ => imphoton::sampling::SamplerKind::default(),
    }
}

/// Every hard case, by directory name under `scenes/hard/`.
pub const HARD_CASES: [&str; 17] = [
    "diffuse-furnace",
    "dielectric-furnace",
    "mirror-box",
    "glass-caustic",
    "acrylic-rod",
    "cornell-translated",
    "cornell-scaled-1e3",
    "cornell-scaled-1e-3",
    "tiny-bright-light",
    "grazing-light",
    "thin-slab",
    "coplanar-triangles",
    "degenerate-triangles",
    "nested-dielectrics",
    "light-on-surface",
    "camera-inside-object",
    "dispersive-prism",
];

pub fn hard_scene_path(case: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("scenes/hard")
        .join(case)
        .join("scene.toml")
}

/// Loads a hard case from its scene file; `res` (if given) replaces its resolution.
pub fn hard_scene(case: &str, res: Option<u32>) -> SceneDesc {
    let path = hard_scene_path(case);
    let mut desc = load_scene(&path).unwrap_or_else(|e| panic!("{case}: {e}"));
    if let Some(r) = res {
        desc.camera.resolution = [r, r];
    }
    desc
}

/// The original Cornell box (`scenes/cornell-box/scene.toml`) at resolution `res`².
pub fn cornell_original(res: u32) -> SceneDesc {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-box/scene.toml");
    let mut desc = load_scene(&path).expect("scenes/cornell-box must load");
    desc.camera.resolution = [res, res];
    desc
}

/// Path-traces `desc` at `spp` samples per pixel; returns the film and the summed counters.
pub fn path_film_and_counters(desc: &SceneDesc, spp: u32, seed: u64) -> (FilmData, Counters) {
    path_film_and_counters_with(desc, spp, seed, test_sampler())
}

/// [`path_film_and_counters`] with the given sampler. Tests whose statistic takes a pixel's
/// samples as independent (z against the pixel's own spread, Student's t) need
/// `Independent`: a Sobol pixel's spread overstates the error of its mean, so E[z²] < 1.
pub fn path_film_and_counters_with(
    desc: &SceneDesc,
    spp: u32,
    seed: u64,
    sampler: imphoton::sampling::SamplerKind,
) -> (FilmData, Counters) {
    let world = World::from_desc(desc).expect("hard scene must build a world");
    let film = Film::new(desc.camera.resolution[0], desc.camera.resolution[1]);
    let job = PathJob {
        settings: PathSettings {
            sampler,
            sequence_seed: seed,
            ..PathSettings::default()
        },
        threads: 2,
        seed,
        spp: Some(spp),
        time: None,
        spp_per_pass: 1,
        first_sample: 0,
        sample_stride: 1,
    };
    let report = render_path(&world, &film, &job, &RenderControl::default(), &mut |_| {});
    (film.snapshot(), report.counters)
}

/// Renders `desc` by the imphoton method for `phases` phases with one light path per pixel and
/// the default footprint radius; returns the film and the summed counters.
pub fn imphoton_film_and_counters(
    desc: &SceneDesc,
    phases: u64,
    seed: u64,
) -> (FilmData, Counters) {
    imphoton_film_and_counters_by(desc, phases, seed, Estimator::Mis)
}

/// [`imphoton_film_and_counters`] with the given estimator.
pub fn imphoton_film_and_counters_by(
    desc: &SceneDesc,
    phases: u64,
    seed: u64,
    estimator: Estimator,
) -> (FilmData, Counters) {
    let world = World::from_desc(desc).expect("hard scene must build a world");
    let (w, h) = (desc.camera.resolution[0], desc.camera.resolution[1]);
    let job = ImphotonJob {
        mode: Mode::ThreeLevel,
        groups: 2,
        threads_per_group: 1,
        sync_every: 2,
        photons_per_phase: w as u64 * h as u64,
        camera_paths: 1,
        max_depth: 1024,
        seed,
        radius: RadiusSchedule {
            initial: initial_radius(&world, 2.0),
            alpha: 2.0 / 3.0,
        },
        first_phase: 1,
        phase_stride: 1,
        phase_offset: 0,
        phases: Some(phases),
        time: None,
        pin_threads: false,
        transport: imphoton::integrator::Transport::ALL,
        estimator,
        adapt_emission: true,
        batch_tiles: imphoton::runtime::DEFAULT_BATCH_TILES,
        sampler: test_sampler(),
        sequence_seed: seed,
    };
    let film = Film::new(w, h);
    let report = render_imphoton(&world, &film, &job, &RenderControl::default(), &mut |_| {});
    (film.snapshot(), report.counters)
}

/// Mean and standard error of the mean of independent values.
pub fn mean_and_se(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}
