//! The `mis` estimator's camera path past its imphoton: from the first non-delta vertex `z₀`
//! on, BSDF sampling and next-event estimation at every non-delta (diffuse or glossy) vertex, each contribution
//! weighted against the other unidirectional strategy and against merging at `z₀`
//! ([`super::mis`]). With no merge possible (`merge_scale` 0) it is the path tracer's loop.

use super::mis::CameraMis;
use super::path::direct_light_weighted;
use super::phase::{PhaseParams, keep_hero_only, sample_bsdf};
use super::{emission_pdf, russian_roulette};
use crate::materials::TransportMode;
use crate::sampling::Sampler;
use crate::spectral::{SampledSpectrum, Wavelengths};
use crate::util::{Counters, Vec3};
use crate::world::{SurfaceHit, World};

/// Bounces past `z₀` after which Russian roulette plays.
const ROULETTE_AFTER: u32 = 1;

/// Radiance reaching the camera through `z₀` = `hit0` (seen along `-wo0` with camera
/// throughput `beta0`): direct light there and everything the camera path finds beyond, each
/// MIS-weighted. `merge_scale` is `A · N_L` of the imphoton left at `z₀` (0 if none);
/// `prefix_vertices` counts the non-delta vertices the camera path passed before `z₀` (lobes
/// too narrow to gather on), which classify contributions with the rest.
#[allow(clippy::too_many_arguments)]
pub(crate) fn walk_past_imphoton<S: Sampler>(
    world: &World,
    params: &PhaseParams,
    hit0: &SurfaceHit,
    wo0: Vec3,
    beta0: SampledSpectrum,
    wl: &mut Wavelengths,
    sampler: &mut S,
    merge_scale: f32,
    prefix_vertices: u32,
    counters: &mut Counters,
) -> SampledSpectrum {
    let transport = params.transport;
    let mut l = SampledSpectrum::ZERO;
    let mut beta = beta0;
    let start = beta0.max_value();
    if !(start > 0.0) {
        return l;
    }
    let (mut hit, mut wo) = (*hit0, wo0);
    let mut mis = CameraMis::at_imphoton(merge_scale);
    // As in the path tracer: non-delta vertices passed (z₀ is being passed now), and whether a
    // delta bounce followed the last one, classify each contribution.
    let mut diffuse_vertices = prefix_vertices;
    let mut delta_since_diffuse = false;
    let mut eta_scale = 1.0f32;
    for bounce in 0..params.max_depth {
        let mat = world.material(hit.material);
        if transport.dispersion && mat.is_dispersive() && mat.is_non_delta() {
            wl.terminate_secondary();
            keep_hero_only(&mut beta);
        }
        if mat.is_non_delta()
            && (if diffuse_vertices == 0 {
                transport.direct
            } else {
                transport.indirect_diffuse
            })
        {
            let geo = hit.geo;
            let wl_now = *wl;
            l += beta
                * direct_light_weighted(world, &hit, wo, wl, sampler, counters, |s| {
                    // The light side at zⱼ, arriving from the light point, towards zⱼ₋₁.
                    let pdf_reverse = mat.pdf_at(s.wi, wo, &geo, &wl_now);
                    mis.nee_weight(
                        s.pdf_light_area,
                        world.lights.pdf_emission_area(params.emission, s.prim),
                        s.pdf_bsdf,
                        s.dist2,
                        s.cos_light,
                        s.cos_here,
                        s.cos_light * std::f32::consts::FRAC_1_PI,
                        pdf_reverse,
                    )
                });
        }
        let vertices_after = diffuse_vertices + u32::from(mat.is_non_delta());
        let more_wanted = match vertices_after {
            0 => true,
            1 => transport.direct || transport.caustics || transport.indirect_diffuse,
            _ => transport.indirect_diffuse,
        };
        if !more_wanted {
            break;
        }
        let Some(s) = sample_bsdf(
            mat,
            wo,
            &hit,
            wl,
            sampler,
            transport,
            TransportMode::Radiance,
        ) else {
            break;
        };
        if mat.is_non_delta() {
            diffuse_vertices += 1;
            delta_since_diffuse = false;
        } else if s.delta {
            delta_since_diffuse = true;
        }
        let pdf_reverse = if s.delta {
            s.pdf
        } else {
            mat.pdf_at(s.wi, wo, &hit.geo, wl)
        };
        beta *= s.f * (s.wi.dot(hit.geo.ns).abs() / s.pdf);
        if wl.secondary_terminated() {
            keep_hero_only(&mut beta);
        }
        if beta.is_black() || !beta.is_finite() {
            break;
        }
        eta_scale *= s.eta * s.eta;
        let cos_out = s.wi.dot(hit.geo.ng).abs();
        counters.rays += 1;
        let Some(next) = world.trace_from(&hit, s.wi) else {
            break;
        };
        let next_mat = world.material(next.material);
        beta *= next_mat.interior_transmittance(s.wi, next.geo.ng, next.t, wl);
        let cos_in = s.wi.dot(next.geo.ng).abs();
        let emission_wanted = match diffuse_vertices {
            0 => true,
            1 if delta_since_diffuse => transport.caustics,
            1 => transport.direct,
            _ => transport.indirect_diffuse,
        };
        if next_mat.is_emissive() && emission_wanted {
            let le = next_mat.emitted(-s.wi, next.geo.ng, wl);
            if !le.is_black() {
                let w = mis.hit_weight(
                    !s.delta && mat.is_non_delta(),
                    world.lights.pdf_area(next.prim),
                    world.lights.pdf_emission_area(params.emission, next.prim),
                    s.pdf,
                    next.t * next.t,
                    cos_in,
                    cos_out,
                    emission_pdf(next.geo.ng, -s.wi),
                    pdf_reverse,
                );
                l += beta * le * w;
            }
        }
        mis.step(s.pdf, pdf_reverse, cos_out, cos_in);
        let carried = beta.max_value() / start * eta_scale;
        if bounce >= ROULETTE_AFTER && !russian_roulette(&mut beta, carried, sampler) {
            break;
        }
        wo = -s.wi;
        hit = next;
        sampler.next_vertex();
    }
    l
}
