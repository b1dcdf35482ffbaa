//! A glass sphere's caustic on a diffuse floor: the imphoton method and the path tracer must
//! agree on the light the caustic region receives, within their noise and the imphoton
//! radius bias.

mod common;

use common::*;
use imphoton::film::FilmData;
use imphoton::integrator::Estimator;
use imphoton::runtime::Mode;
use imphoton::scene::{IorDesc, MaterialDesc, SceneDesc, SurfaceDesc};
use imphoton::spectral::{Spectrum, luminance_of_rgb};

const RES: u32 = 40;

/// Floor 8×8 at y = 0, glass ball (radius 1) above it, a 1.5×1.5 light at y = 5 slightly
/// to the side, camera looking down at the caustic from the front.
fn caustic_scene() -> SceneDesc {
    let glass = MaterialDesc {
        name: "glass".into(),
        surface: SurfaceDesc::Dielectric {
            ior: IorDesc::Constant(1.5),
            ior_outside: 1.0,
            absorption: None,
        },
        reflectance_texture: None,
        emission: None,
    };
    scene(
        "caustic",
        vec![
            quad([-4.0, 0.0, -4.0], [0.0, 0.0, 8.0], [8.0, 0.0, 0.0], 0),
            icosphere([0.0, 1.3, 0.0], 1.0, 3, false, 1),
            quad([0.25, 5.0, -0.75], [1.5, 0.0, 0.0], [0.0, 0.0, 1.5], 2),
        ],
        vec![
            diffuse("floor", 0.8, None),
            glass,
            MaterialDesc {
                name: "light".into(),
                surface: SurfaceDesc::Black,
                emission: Some(Spectrum::Constant(20.0)),
                reflectance_texture: None,
            },
        ],
        camera([0.0, 6.0, -6.0], [-0.3, 0.0, 0.3], 30.0, RES),
    )
}

/// Mean luminance over `pixels`, and the squared standard error of that mean from the
/// film's per-pixel variances when pixels are independent (the path tracer's).
fn region_mean(data: &FilmData, pixels: &[usize]) -> (f64, f64) {
    let n = pixels.len() as f64;
    let w = [0.2126f64, 0.7152, 0.0722];
    let mut mean = 0.0;
    let mut var = 0.0;
    for &i in pixels {
        mean += luminance_of_rgb(data.mean(i)) as f64 / n;
        let v = data.estimate_variance(i);
        // Channels treated as perfectly correlated: an upper bound on the luminance variance.
        let sd: f64 = (0..3).map(|c| w[c] * v[c].sqrt()).sum();
        var += sd * sd / data.count(i) / (n * n);
    }
    (mean, var)
}

/// The caustic: pixels a pilot render (its own seed, so the choice does not favour the
/// renders compared) finds brighter than 3× the image median, grown by 3 pixels so the
/// photon kernel (radius 2 pixel footprints at first) blurs little light out of it.
fn caustic_region(desc: &SceneDesc) -> Vec<usize> {
    let pilot = render_imphoton_film(desc, imphoton_job(2, 1, 64, 101, Mode::ThreeLevel));
    let lum: Vec<f32> = (0..pilot.pixel_count())
        .map(|i| luminance_of_rgb(pilot.mean(i)))
        .collect();
    let mut sorted = lum.clone();
    sorted.sort_by(|a, b| a.total_cmp(b));
    let median = sorted[sorted.len() / 2];
    let w = RES as i64;
    let bright = |x: i64, y: i64| {
        (0..w).contains(&x) && (0..w).contains(&y) && lum[(y * w + x) as usize] > 3.0 * median
    };
    (0..lum.len())
        .filter(|&i| {
            let (x, y) = ((i as i64) % w, (i as i64) / w);
            (-3..=3).any(|dy| (-3..=3).any(|dx| bright(x + dx, y + dy)))
        })
        .collect()
}

#[test]
fn imphoton_and_path_tracing_agree_on_a_caustic() {
    let desc = caustic_scene();
    let region = caustic_region(&desc);
    assert!(
        region.len() >= 10,
        "the caustic must cover some pixels, found {}",
        region.len()
    );

    let start = std::time::Instant::now();
    let path = render_path_film(&desc, 4096, 7, 2);
    let path_secs = start.elapsed().as_secs_f64();
    let (p, p_var) = region_mean(&path, &region);

    for estimator in [Estimator::Mis, Estimator::Seed] {
        // Imphoton pixels of one phase share light paths, so their noise comes from replicates.
        let start = std::time::Instant::now();
        let replicates: Vec<f64> = (0..4)
            .map(|k| {
                let mut job = imphoton_job(2, 1, 256, 200 + k, Mode::ThreeLevel);
                job.estimator = estimator;
                region_mean(&render_imphoton_film(&desc, job), &region).0
            })
            .collect();
        let imphoton_secs = start.elapsed().as_secs_f64();
        let (i, i_se) = mean_and_standard_error(&replicates);

        let se = (p_var + i_se * i_se).sqrt();
        let name = estimator.name();
        eprintln!(
            "caustic ({} pixels): path {p:.4} ± {:.4} in {path_secs:.1} s; imphoton ({name}) {i:.4} ± {i_se:.4} in {imphoton_secs:.1} s",
            region.len(),
            p_var.sqrt()
        );
        assert!(
            4.5 * se < 0.05 * p,
            "{name}: bound too loose to mean anything: ±{se}"
        );
        assert!(
            (p - i).abs() < 4.5 * se,
            "path {p} vs imphoton ({name}) {i} ± {se}"
        );
    }
}
