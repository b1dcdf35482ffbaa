//! Light paths that pick their emitters by what their merges carried (adapted between
//! phases) converge to the same image as light paths picked by power and as the path tracer.

mod common;

use common::*;
use imphoton::runtime::{Mode, RenderControl, render_imphoton};
use imphoton::scene::{SceneDesc, builtin_cornell_box};
use imphoton::world::World;

/// The Cornell box with a second luminaire on its roof, shining up into the empty sky: half
/// the power of the scene, none of it reaching anything the camera sees. Light paths picked by
/// power waste half their number on it; adapted ones should drop it to the floor share.
fn two_luminaires(res: u32) -> SceneDesc {
    let mut desc = builtin_cornell_box();
    desc.camera.resolution = [res, res];
    let lamp = desc
        .materials
        .iter()
        .find_map(|m| m.emission.clone())
        .expect("the lamp emits");
    let material = desc.materials.len() as u32;
    desc.materials.push(imphoton::scene::MaterialDesc {
        name: "sky lamp".into(),
        surface: imphoton::scene::SurfaceDesc::Black,
        emission: Some(lamp.scaled(0.9)),
        reflectance_texture: None,
    });
    // Corners p0, p0+u, p0+u+v with normal u × v = +y (away from the box).
    desc.meshes.push(quad(
        [200.0, 600.0, 200.0],
        [0.0, 0.0, 150.0],
        [150.0, 0.0, 0.0],
        material,
    ));
    desc
}

fn imphoton_means(desc: &SceneDesc, adapt: bool, seed: u64) -> (Vec<f64>, Vec<f32>) {
    let mut means = Vec::new();
    let mut selection = Vec::new();
    for k in 0..8 {
        let mut job = imphoton_job(2, 1, 48, seed + k, Mode::ThreeLevel);
        job.adapt_emission = adapt;
        job.photons_per_phase = 1024;
        let world = World::from_desc(desc).expect("scene");
        job.radius.initial = imphoton::integrator::initial_radius(&world, 2.0);
        let film = imphoton::film::Film::new(desc.camera.resolution[0], desc.camera.resolution[1]);
        let report = render_imphoton(&world, &film, &job, &RenderControl::default(), &mut |_| {});
        means.push(mean_luminance(&film.snapshot()));
        selection = report.emission;
    }
    (means, selection)
}

#[test]
fn adapted_emitter_choice_keeps_the_image_of_power_choice_and_of_path_tracing() {
    let desc = two_luminaires(32);
    let path: Vec<f64> = (0..4)
        .map(|k| mean_luminance(&render_path_film(&desc, 256, 70 + k, 2)))
        .collect();
    let (p, p_se) = mean_and_standard_error(&path);
    let world = World::from_desc(&desc).expect("scene");
    let power = world.lights.power_shares();
    assert_eq!(power.len(), 2, "two emission groups");
    for adapt in [true, false] {
        let (means, selection) = imphoton_means(&desc, adapt, if adapt { 300 } else { 400 });
        let (i, i_se) = mean_and_standard_error(&means);
        let se = (p_se * p_se + i_se * i_se).sqrt();
        eprintln!(
            "adaptive {adapt}: imphoton {i:.5} ± {i_se:.5}, path {p:.5} ± {p_se:.5}; selection {selection:?} (power {power:?})"
        );
        // The comparison must be able to see a bias of a few per cent.
        assert!(4.5 * se < 0.03 * p, "bound too loose: ±{se}");
        assert!(
            (i - p).abs() < 4.5 * se,
            "adaptive {adapt}: {i} vs path {p} ± {se}"
        );
        let moved = (selection[1] as f64 - power[1]).abs();
        if adapt {
            // The test means something only if the choice really moved away from power.
            assert!(
                moved > 0.05,
                "selection {selection:?} stayed at power {power:?}"
            );
        } else {
            assert!(moved < 1e-6, "{selection:?}");
        }
    }
}
