//! Shared helpers of the integration tests: programmatic scenes and small render drivers.
#![allow(dead_code)]

pub mod bsdfs;
pub mod processes;

use imphoton::film::{Film, FilmData};
use imphoton::integrator::{PathSettings, RadiusSchedule, initial_radius};
use imphoton::runtime::{ImphotonJob, Mode, PathJob, RenderControl, render_imphoton, render_path};
use imphoton::scene::{CameraDesc, MaterialDesc, MeshDesc, RenderDefaults, SceneDesc, SurfaceDesc};
use imphoton::spectral::{Spectrum, luminance_of_rgb};
use imphoton::world::World;

/// The sampler the statistical tests render with: the renderer's default, or the one named by
/// `IMPHOTON_TEST_SAMPLER` (`sobol` or `independent`), so the same tests check both.
pub fn test_sampler() -> imphoton::sampling::SamplerKind {
    match std::env::var("IMPHOTON_TEST_SAMPLER").as_deref() {
        Ok("independent") => imphoton::sampling::SamplerKind::Independent,
        Ok("sobol") => imphoton::sampling::SamplerKind::Sobol,
        _ => imphoton::sampling::SamplerKind::default(),
    }
}

/// An icosphere of `radius` around `center`, subdivided `levels` times. With `inward` the
/// triangles wind so their normals point to the centre.
pub fn icosphere(
    center: [f32; 3],
    radius: f32,
    levels: u32,
    inward: bool,
    material: u32,
) -> MeshDesc {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut v: Vec<[f32; 3]> = vec![
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ];
    let mut f: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    let norm = |p: [f32; 3]| {
        let l = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        [p[0] / l, p[1] / l, p[2] / l]
    };
    for p in &mut v {
        *p = norm(*p);
    }
    for _ in 0..levels {
        let mut cache = std::collections::HashMap::new();
        let mut mid = |a: u32, b: u32, v: &mut Vec<[f32; 3]>| {
            let key = (a.min(b), a.max(b));
            *cache.entry(key).or_insert_with(|| {
                let (pa, pb) = (v[a as usize], v[b as usize]);
                v.push(norm([
                    (pa[0] + pb[0]) / 2.0,
                    (pa[1] + pb[1]) / 2.0,
                    (pa[2] + pb[2]) / 2.0,
                ]));
                (v.len() - 1) as u32
            })
        };
        let mut next = Vec::with_capacity(f.len() * 4);
        for [a, b, c] in f {
            let (ab, bc, ca) = (mid(a, b, &mut v), mid(b, c, &mut v), mid(c, a, &mut v));
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        f = next;
    }
    if inward {
        for t in &mut f {
            t.swap(1, 2);
        }
    }
    MeshDesc {
        name: "sphere".into(),
        positions: v
            .iter()
            .map(|p| {
                [
                    center[0] + radius * p[0],
                    center[1] + radius * p[1],
                    center[2] + radius * p[2],
                ]
            })
            .collect(),
        normals: vec![],
        uvs: vec![],
        triangles: f,
        material,
    }
}

/// A quad with corners `p0, p0+u, p0+u+v, p0+v`; its normal is `u × v`.
pub fn quad(p0: [f32; 3], u: [f32; 3], v: [f32; 3], material: u32) -> MeshDesc {
    let add = |a: [f32; 3], b: [f32; 3]| [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
    MeshDesc {
        name: "quad".into(),
        positions: vec![p0, add(p0, u), add(add(p0, u), v), add(p0, v)],
        normals: vec![],
        uvs: vec![],
        triangles: vec![[0, 1, 2], [0, 2, 3]],
        material,
    }
}

pub fn diffuse(name: &str, albedo: f32, emission: Option<f32>) -> MaterialDesc {
    MaterialDesc {
        name: name.into(),
        surface: SurfaceDesc::Diffuse {
            reflectance: Spectrum::Constant(albedo),
        },
        emission: emission.map(Spectrum::Constant),
        reflectance_texture: None,
    }
}

pub fn camera(position: [f32; 3], look_at: [f32; 3], fov: f32, res: u32) -> CameraDesc {
    CameraDesc {
        position,
        look_at,
        up: [0.0, 1.0, 0.0],
        fov_deg: fov,
        resolution: [res, res],
    }
}

pub fn scene(
    name: &str,
    meshes: Vec<MeshDesc>,
    materials: Vec<MaterialDesc>,
    camera: CameraDesc,
) -> SceneDesc {
    SceneDesc {
        name: name.into(),
        source: "test".into(),
        meshes,
        materials,
        camera,
        framing: None,
        render: RenderDefaults::default(),
        warnings: vec![],
    }
}

/// The furnace: a closed sphere of albedo `a` emitting `le` inwards, camera at its centre.
/// Every pixel sees radiance `le / (1 − a)`.
pub fn furnace(a: f32, le: f32, res: u32) -> SceneDesc {
    scene(
        "furnace",
        vec![icosphere([0.0; 3], 10.0, 3, true, 0)],
        vec![diffuse("shell", a, Some(le))],
        camera([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 60.0, res),
    )
}

pub fn render_path_film(desc: &SceneDesc, spp: u32, seed: u64, threads: usize) -> FilmData {
    let world = World::from_desc(desc).expect("test scene must build");
    let film = Film::new(desc.camera.resolution[0], desc.camera.resolution[1]);
    let job = PathJob {
        settings: PathSettings {
            sampler: test_sampler(),
            sequence_seed: seed,
            ..PathSettings::default()
        },
        threads,
        seed,
        spp: Some(spp),
        time: None,
        spp_per_pass: 1,
        first_sample: 0,
        sample_stride: 1,
    };
    render_path(&world, &film, &job, &RenderControl::default(), &mut |_| {});
    film.snapshot()
}

pub fn imphoton_job(
    groups: usize,
    threads_per_group: usize,
    phases: u64,
    seed: u64,
    mode: Mode,
) -> ImphotonJob {
    ImphotonJob {
        mode,
        groups,
        threads_per_group,
        sync_every: 2,
        photons_per_phase: 0,
        camera_paths: 1,
        max_depth: 1024,
        seed,
        radius: RadiusSchedule {
            initial: 0.0,
            alpha: 2.0 / 3.0,
        },
        first_phase: 1,
        phase_stride: 1,
        phase_offset: 0,
        phases: Some(phases),
        time: None,
        pin_threads: false,
        transport: imphoton::integrator::Transport::ALL,
        estimator: imphoton::integrator::Estimator::Mis,
        adapt_emission: true,
        batch_tiles: imphoton::runtime::DEFAULT_BATCH_TILES,
        sampler: test_sampler(),
        sequence_seed: seed,
    }
}

/// Renders with the imphoton method; `job.photons_per_phase == 0` means one per pixel and a
/// zero initial radius means the default footprint-derived one.
pub fn render_imphoton_film(desc: &SceneDesc, job: ImphotonJob) -> FilmData {
    render_imphoton_with_progress(desc, job).0
}

/// [`render_imphoton_film`], with the render's final progress report (its counters).
pub fn render_imphoton_with_progress(
    desc: &SceneDesc,
    mut job: ImphotonJob,
) -> (FilmData, imphoton::runtime::ImphotonProgress) {
    let world = World::from_desc(desc).expect("test scene must build");
    let (w, h) = (desc.camera.resolution[0], desc.camera.resolution[1]);
    if job.photons_per_phase == 0 {
        job.photons_per_phase = w as u64 * h as u64;
    }
    if job.radius.initial == 0.0 {
        job.radius.initial = initial_radius(&world, 2.0);
    }
    let film = Film::new(w, h);
    let progress = render_imphoton(&world, &film, &job, &RenderControl::default(), &mut |_| {});
    (film.snapshot(), progress)
}

/// Mean luminance over all pixels of a film's mean image.
pub fn mean_luminance(data: &FilmData) -> f64 {
    let image = data.to_image();
    image
        .pixels
        .iter()
        .map(|&p| luminance_of_rgb(p) as f64)
        .sum::<f64>()
        / image.pixels.len() as f64
}

/// Mean and standard error of independent replicate values.
pub fn mean_and_standard_error(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

/// `image` box-filtered down by an integer factor to `res`².
pub fn downsample(image: &imphoton::film::RgbImage, res: u32) -> imphoton::film::RgbImage {
    let f = (image.width / res) as usize;
    let mut pixels = vec![[0.0f32; 3]; (res * res) as usize];
    for y in 0..image.height as usize {
        for x in 0..image.width as usize {
            let p = image.pixels[y * image.width as usize + x];
            let c = &mut pixels[(y / f) * res as usize + x / f];
            for k in 0..3 {
                c[k] += p[k] / (f * f) as f32;
            }
        }
    }
    imphoton::film::RgbImage {
        width: res,
        height: res,
        pixels,
    }
}
