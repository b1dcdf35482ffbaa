//! Tests that the kernels draw every random number through a named role, and that no Sobol
//! dimension slot serves two roles or two draws of one path.

use super::path::trace_radiance;
use super::phase::{Estimator, PhaseParams, camera_path, delta_chain_emission, forward_path_with};
use super::{PathSettings, Transport};
use crate::lights::EmissionSelection;
use crate::sampling::{Draw, PathSampler, RecordingSampler, Role, SamplerKind};
use crate::scene::{builtin_cornell_box, load_scene};
use crate::spectral::Wavelengths;
use crate::util::{Counters, Rng};
use crate::world::World;
use std::collections::HashMap;

fn worlds() -> Vec<(String, World)> {
    let mut out = Vec::new();
    let mut cornell = builtin_cornell_box();
    cornell.camera.resolution = [16, 16];
    out.push((
        "cornell".to_string(),
        World::from_desc(&cornell).expect("cornell"),
    ));
    // Glass, glossy and dispersive scenes exercise the delta chains and lobe choices.
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    for rel in [
        "caustic-sphere/scene.toml",
        "glossy/scene.toml",
        "hard/dispersive-prism/scene.toml",
    ] {
        let mut desc = load_scene(&root.join(rel)).expect(rel);
        desc.camera.resolution = [16, 16];
        out.push((rel.to_string(), World::from_desc(&desc).expect(rel)));
    }
    out
}

fn sampler(i: u64) -> RecordingSampler<PathSampler> {
    RecordingSampler::new(PathSampler::new(SamplerKind::Sobol, i, i, Rng::new(i, 1)))
}

/// Checks one path's draws: no slot twice, and every slot always of one role, one vertex
/// (for per-vertex roles) and one dimensionality across all paths seen.
fn check(draws: &[Draw], owners: &mut HashMap<u32, (Role, u32, u8)>, what: &str) {
    let mut used = std::collections::HashSet::new();
    for d in draws {
        let Some(slot) = d.slot else {
            continue;
        };
        assert!(
            used.insert(slot),
            "{what}: slot {slot} drawn twice in one path ({draws:?})"
        );
        let start_role = matches!(
            d.role,
            Role::PixelPosition
                | Role::Wavelength
                | Role::EmitterChoice
                | Role::EmitterPoint
                | Role::EmitterDirection
        );
        let owner = (d.role, if start_role { 0 } else { d.vertex }, d.dims);
        let previous = *owners.entry(slot).or_insert(owner);
        assert_eq!(previous, owner, "{what}: slot {slot} serves two roles");
    }
}

#[test]
fn no_dimension_is_reused_by_two_roles_along_any_path() {
    let emission = EmissionSelection::from_weights(&[1.0]).expect("selection");
    let mut owners = HashMap::new();
    let mut vertices_seen = 0u32;
    for (name, world) in worlds() {
        let mut counters = Counters::default();
        let (w, h) = (world.camera.width, world.camera.height);
        // The path tracer.
        let settings = PathSettings::default();
        for i in 0..256u64 {
            let (px, py) = ((i as u32 * 7) % w, (i as u32 * 3) % h);
            let mut s = sampler(i);
            let mut wl = Wavelengths::sample_visible(s_get_wavelength(&mut s));
            let (o, d) = world.camera.generate_ray(
                px,
                py,
                crate::sampling::Sampler::get_2d(&mut s, Role::PixelPosition),
            );
            let _ = trace_radiance(&world, o, d, &mut wl, &mut s, &settings, &mut counters);
            vertices_seen = vertices_seen.max(s.draws.iter().map(|d| d.vertex).max().unwrap_or(0));
            check(&s.draws, &mut owners, &format!("{name}: path tracer"));
        }
        // Camera paths of both estimators, and light paths.
        for estimator in [Estimator::Mis, Estimator::Seed] {
            let mut params = PhaseParams::new(1, 3, 0.05, 1, 64, &emission);
            params.estimator = estimator;
            params.transport = Transport::ALL;
            let mut out = Vec::new();
            for i in 0..256u64 {
                let (px, py) = ((i as u32 * 5) % w, (i as u32 * 11) % h);
                let mut s = sampler(i);
                let _ = camera_path(
                    &world,
                    &params,
                    px,
                    py,
                    0,
                    (1.0, 1.0),
                    &mut s,
                    &mut out,
                    &mut counters,
                );
                check(
                    &s.draws,
                    &mut owners,
                    &format!("{name}: camera path {estimator:?}"),
                );
                let mut s = sampler(i);
                let _ = forward_path_with(&world, &params, &mut s, &mut counters, |_, _| {});
                check(&s.draws, &mut owners, &format!("{name}: light path"));
                // A delta chain's branches share one sampler (splits draw nothing).
                let mut s = sampler(i);
                let _ = delta_chain_emission(&world, &params, px, py, 1.0, &mut s, &mut counters);
                check(&s.draws, &mut owners, &format!("{name}: delta chain"));
            }
        }
    }
    // The walks reached the vertices past the Sobol ones (padding), and every role was seen.
    assert!(
        vertices_seen >= crate::sampling::SOBOL_VERTICES,
        "{vertices_seen}"
    );
    let roles: std::collections::HashSet<Role> = owners.values().map(|o| o.0).collect();
    assert_eq!(roles.len(), 10, "{roles:?}");
}

fn s_get_wavelength(s: &mut RecordingSampler<PathSampler>) -> f32 {
    crate::sampling::Sampler::get_1d(s, Role::Wavelength)
}
