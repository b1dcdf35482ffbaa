//! A glossy room — glossy paint floor, a rough aluminium wall rough enough to gather, a
//! narrow-lobed metal panel camera paths continue through, a frosted glass ball — rendered by
//! the path tracer and by the imphoton method (both estimators) must agree within noise:
//! pixel by pixel (`compare_films`, what `imphoton compare` runs) and in the image mean.

mod common;

use common::*;
use imphoton::accuracy::compare_films;
use imphoton::integrator::Estimator;
use imphoton::runtime::Mode;
use imphoton::scene::{ConductorFresnel, IorDesc, MaterialDesc, SceneDesc, SurfaceDesc};
use imphoton::spectral::{Metal, Spectrum};
use imphoton::world::World;

const RES: u32 = 32;

fn surface(name: &str, surface: SurfaceDesc) -> MaterialDesc {
    MaterialDesc {
        name: name.into(),
        surface,
        emission: None,
        reflectance_texture: None,
    }
}

pub fn glossy_room() -> SceneDesc {
    let (eta, k) = Metal::Aluminium.index();
    scene(
        "glossy room",
        vec![
            quad([-2.0, 0.0, -2.0], [0.0, 0.0, 4.0], [4.0, 0.0, 0.0], 0),
            quad([-2.0, 0.0, 2.0], [4.0, 0.0, 0.0], [0.0, 3.0, 0.0], 1),
            quad([-2.0, 0.0, -2.0], [0.0, 3.0, 0.0], [0.0, 0.0, 4.0], 2),
            quad([2.0, 0.0, -2.0], [0.0, 0.0, 4.0], [0.0, 3.0, 0.0], 3),
            icosphere([0.4, 0.6, 0.5], 0.6, 3, false, 4),
            quad([-0.5, 2.9, -0.5], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0], 5),
        ],
        vec![
            surface(
                "glossy paint",
                SurfaceDesc::Glossy {
                    reflectance: Spectrum::Constant(0.4),
                    specular: Spectrum::Constant(0.5),
                    roughness: 0.3,
                },
            ),
            surface(
                "brushed aluminium",
                SurfaceDesc::RoughConductor {
                    roughness: 0.35,
                    fresnel: ConductorFresnel::Index { eta, k },
                },
            ),
            diffuse("white wall", 0.6, None),
            surface(
                "polished panel",
                SurfaceDesc::RoughConductor {
                    roughness: 0.08,
                    fresnel: ConductorFresnel::Reflectance(Spectrum::Constant(0.9)),
                },
            ),
            surface(
                "frosted glass",
                SurfaceDesc::RoughDielectric {
                    roughness: 0.3,
                    ior: IorDesc::Constant(1.5),
                    ior_outside: 1.0,
                    absorption: None,
                },
            ),
            MaterialDesc {
                name: "light".into(),
                surface: SurfaceDesc::Black,
                emission: Some(Spectrum::Constant(12.0)),
                reflectance_texture: None,
            },
        ],
        camera([0.0, 1.6, -4.5], [0.0, 0.9, 0.0], 55.0, RES),
    )
}

#[test]
fn the_glossy_room_has_materials_of_each_kind_of_vertex() {
    let world = World::from_desc(&glossy_room()).unwrap();
    let m = |i: usize| &world.materials[i];
    assert!(
        m(0).gathers() && !m(0).is_lambertian(),
        "glossy paint gathers"
    );
    assert!(
        m(1).gathers() && !m(1).is_lambertian(),
        "rough aluminium gathers"
    );
    assert!(
        m(3).is_non_delta() && !m(3).gathers(),
        "a narrow lobe is passed through"
    );
    assert!(
        m(4).is_non_delta() && !m(4).gathers(),
        "rough transmission is passed through"
    );
}

#[test]
fn path_tracing_and_imphotons_agree_on_a_glossy_room() {
    let desc = glossy_room();
    let path = render_path_film(&desc, 2048, 7, 2);
    let p = mean_luminance(&path);
    for estimator in [Estimator::Mis, Estimator::Seed] {
        let name = estimator.name();
        let films: Vec<_> = (0..4)
            .map(|k| {
                let mut job = imphoton_job(2, 1, 192, 300 + k, Mode::ThreeLevel);
                job.estimator = estimator;
                render_imphoton_film(&desc, job)
            })
            .collect();
        let means: Vec<f64> = films.iter().map(mean_luminance).collect();
        let (i, i_se) = mean_and_standard_error(&means);
        // The path tracer's image mean: its pixels are independent.
        let p_se = {
            let n = path.pixel_count() as f64;
            let var: f64 = (0..path.pixel_count())
                .map(|px| {
                    let v = path.estimate_variance(px);
                    (0.2126 * v[0].sqrt() + 0.7152 * v[1].sqrt() + 0.0722 * v[2].sqrt()).powi(2)
                        / path.count(px)
                })
                .sum::<f64>()
                / (n * n);
            var.sqrt()
        };
        let se = (p_se * p_se + i_se * i_se).sqrt();
        eprintln!("glossy room: path {p:.4} ± {p_se:.4}, imphoton ({name}) {i:.4} ± {i_se:.4}");
        assert!(4.5 * se < 0.05 * p, "{name}: bound too loose: ±{se}");
        assert!(
            (p - i).abs() < 4.5 * se,
            "path {p} vs imphoton ({name}) {i} ± {se}"
        );
        let cmp = compare_films(&path, &films[0]).expect("comparable films");
        eprintln!(
            "glossy room, per pixel ({name}): mean z² {:.3} (expected {:.3}), {:.2} σ over {} blocks",
            cmp.mean_z2,
            cmp.expected_z2,
            cmp.sigmas(),
            cmp.blocks
        );
        assert!(
            cmp.consistent(4.5),
            "{name}: per-pixel disagreement {cmp:?}"
        );
    }
}
