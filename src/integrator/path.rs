//! The reference method: unidirectional path tracing with next-event estimation, BSDF
//! sampling combined by the power heuristic, and Russian roulette.

use super::{Transport, guarded_rgb, next_hit};
use crate::materials::TransportMode;
use crate::sampling::{PathSampler, Role, Sampler, SamplerKind, power_heuristic};
use crate::spectral::{SampledSpectrum, Wavelengths};
use crate::util::{Counters, Rng, Vec3, hash_u64s};
use crate::world::World;

/// Path-tracer parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathSettings {
    /// Bounces after which a path ends regardless of roulette.
    pub max_depth: u32,
    /// Russian roulette starts at this bounce. 5, as in Mitsuba 3: on the measured Cornell box
    /// (256², 256 spp) starting at bounce 3 cost 1.43× the variance for 0.78× the rays, at 5 the
    /// same time to equal error is about 0.86× bounce 3's; 6 and 8 measured no better.
    pub rr_depth: u32,
    /// Kinds of transport to simulate.
    pub transport: Transport,
    /// Which sequence samples come from.
    pub sampler: SamplerKind,
    /// Keys the Sobol scrambles: the same for every process and resumed run of a render, so
    /// that their sample numbers continue one sequence per pixel.
    pub sequence_seed: u64,
}

impl Default for PathSettings {
    fn default() -> Self {
        Self {
            max_depth: 1024,
            rr_depth: 5,
            transport: Transport::ALL,
            sampler: SamplerKind::default(),
            sequence_seed: 0,
        }
    }
}

/// Tag of the path tracer's pixel sequences among the scramble keys.
const PIXEL_SEQUENCE: u64 = 0x5041_5448;

/// Sample `index` of pixel (`px`, `py`): an RGB estimate of the pixel's mean radiance, or
/// `None` if the guard discarded it. Sample `index` of a pixel is reproducible; with the Sobol
/// sampler it is point `⌊index/2⌋` of one of the pixel's two sequences keyed by
/// `settings.sequence_seed` (odd and even samples scrambled independently, so the two halves
/// of its estimates are independent randomised-QMC estimates whose difference measures
/// their noise: [`crate::film::FilmData::half_difference_variance_g`]), so `index` must be
/// the render's global sample number.
pub fn path_sample(
    world: &World,
    settings: &PathSettings,
    px: u32,
    py: u32,
    index: u64,
    seed: u64,
    counters: &mut Counters,
) -> Option<[f32; 3]> {
    let pixel = py as u64 * world.camera.width as u64 + px as u64;
    let mut sampler = PathSampler::new(
        settings.sampler,
        hash_u64s(&[settings.sequence_seed, pixel, PIXEL_SEQUENCE, index & 1]),
        index >> 1,
        Rng::keyed(&[seed, pixel, index]),
    );
    let mut wl = Wavelengths::sample_visible(sampler.get_1d(Role::Wavelength));
    let (o, d) = world
        .camera
        .generate_ray(px, py, sampler.get_2d(Role::PixelPosition));
    counters.camera_paths += 1;
    let l = trace_radiance(world, o, d, &mut wl, &mut sampler, settings, counters);
    guarded_rgb(&l, &wl, counters)
}

/// Radiance arriving at `origin` from direction `-dir`, estimated along one path.
pub fn trace_radiance<S: Sampler>(
    world: &World,
    origin: Vec3,
    dir: Vec3,
    wl: &mut Wavelengths,
    sampler: &mut S,
    settings: &PathSettings,
    counters: &mut Counters,
) -> SampledSpectrum {
    let mut l = SampledSpectrum::ZERO;
    let mut beta = SampledSpectrum::ONE;
    let (mut o, mut d) = (origin, dir);
    let mut came_by_delta = true;
    let mut prev_bsdf_pdf = 0.0f32;
    // Product of η² over the interfaces crossed: β·eta_scale is the throughput without the
    // 1/η² radiance scaling of refraction.
    let mut eta_scale = 1.0f32;
    let transport = settings.transport;
    // Non-delta (diffuse or glossy) vertices so far, and whether a delta bounce followed the
    // last one: together they classify every contribution as direct, caustic or indirect.
    let mut diffuse_vertices = 0u32;
    let mut delta_since_diffuse = false;
    for depth in 0..settings.max_depth {
        let Some((hit, mat)) = next_hit(world, (o, d), &mut beta, wl, counters) else {
            break;
        };
        let wo = -d;

        let emission_wanted = match diffuse_vertices {
            0 => true,
            1 if delta_since_diffuse => transport.caustics,
            1 => transport.direct,
            _ => transport.indirect_diffuse,
        };
        if mat.is_emissive() && emission_wanted {
            let le = mat.emitted(wo, hit.geo.ng, wl);
            if !le.is_black() {
                let weight = if came_by_delta {
                    1.0
                } else {
                    power_heuristic(prev_bsdf_pdf, super::emitter_hit_pdf(world, &hit, wo))
                };
                l += beta * le * weight;
            }
        }

        // Stop once nothing the transport set wants can follow.
        let vertices_after = diffuse_vertices + u32::from(mat.is_non_delta());
        let more_wanted = match vertices_after {
            0 => transport.camera_specular || !mat.is_delta(),
            1 => transport.direct || transport.caustics || transport.indirect_diffuse,
            _ => transport.indirect_diffuse,
        };
        if !more_wanted {
            break;
        }
        if transport.dispersion && mat.is_dispersive() && mat.is_non_delta() {
            // A rough dispersive interface scatters each wavelength its own way: the path
            // keeps the hero, whose index every evaluation here uses.
            wl.terminate_secondary();
        }
        if mat.is_non_delta()
            && (if diffuse_vertices == 0 {
                transport.direct
            } else {
                transport.indirect_diffuse
            })
        {
            l += beta * direct_light(world, &hit, wo, wl, sampler, counters);
        }

        let before = *wl;
        let (uc, u) = super::bsdf_numbers(mat, sampler);
        let Some(s) = mat.sample(wo, &hit.geo, wl, uc, u, TransportMode::Radiance) else {
            break;
        };
        if !transport.dispersion {
            *wl = before;
        }
        if mat.is_non_delta() {
            diffuse_vertices += 1;
            delta_since_diffuse = false;
        } else if s.delta {
            delta_since_diffuse = true;
        }
        beta *= s.f * (s.wi.dot(hit.geo.ns).abs() / s.pdf);
        if beta.is_black() || !beta.is_finite() {
            break;
        }
        came_by_delta = s.delta;
        prev_bsdf_pdf = s.pdf;
        eta_scale *= s.eta * s.eta;

        let carried = beta.max_value() * eta_scale;
        if depth + 1 >= settings.rr_depth && !super::russian_roulette(&mut beta, carried, sampler) {
            break;
        }
        o = world.spawn_origin(&hit, s.wi);
        d = s.wi;
        sampler.next_vertex();
    }
    l
}

/// What a next-event estimate knows of its light sample when it weighs it.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LightSample {
    /// Light choice × area density of the point.
    pub pdf_light_area: f32,
    /// The BSDF's solid-angle density of the direction to it.
    pub pdf_bsdf: f32,
    pub dist2: f32,
    /// Cosine at the emitter and (geometric) at the shaded point.
    pub cos_light: f32,
    pub cos_here: f32,
    /// Unit direction from the shaded point to the light point.
    pub wi: Vec3,
    /// The emitting triangle.
    pub prim: u32,
}

impl LightSample {
    /// The light sample's solid-angle density at the shaded point.
    #[inline]
    pub fn pdf_solid_angle(&self) -> f32 {
        self.pdf_light_area * self.dist2 / self.cos_light
    }
}

/// Next-event estimation at a non-delta hit: one point on a light chosen by power, weighted
/// against BSDF sampling by the power heuristic. Returns `f·|cos|·Le·w / pdf` (without β).
#[inline]
pub(crate) fn direct_light<S: Sampler>(
    world: &World,
    hit: &crate::world::SurfaceHit,
    wo: Vec3,
    wl: &Wavelengths,
    sampler: &mut S,
    counters: &mut Counters,
) -> SampledSpectrum {
    direct_light_weighted(world, hit, wo, wl, sampler, counters, |s| {
        power_heuristic(s.pdf_solid_angle(), s.pdf_bsdf)
    })
}

/// [`direct_light`] with the MIS weight of the light sample given by `weight`.
#[inline]
pub(crate) fn direct_light_weighted<S: Sampler>(
    world: &World,
    hit: &crate::world::SurfaceHit,
    wo: Vec3,
    wl: &Wavelengths,
    sampler: &mut S,
    counters: &mut Counters,
    weight: impl FnOnce(&LightSample) -> f32,
) -> SampledSpectrum {
    let mat = world.material(hit.material);
    let lp = world.lights.sample_point(
        sampler.get_1d(Role::LightChoice),
        sampler.get_2d(Role::LightPoint),
    );
    let to_light = lp.p - hit.p;
    let dist2 = to_light.length_squared();
    if !(dist2 > 0.0) {
        return SampledSpectrum::ZERO;
    }
    let wi = to_light / dist2.sqrt();
    let cos_l = -wi.dot(lp.n);
    if cos_l <= 0.0 {
        return SampledSpectrum::ZERO;
    }
    let f = mat.eval(wo, wi, &hit.geo, wl);
    if f.is_black() {
        return SampledSpectrum::ZERO;
    }
    let le = world.material(lp.material).emitted(-wi, lp.n, wl);
    if le.is_black() {
        return SampledSpectrum::ZERO;
    }
    counters.shadow_rays += 1;
    if !world.unoccluded(hit, lp.p, lp.p_error, lp.n) {
        return SampledSpectrum::ZERO;
    }
    let sample = LightSample {
        pdf_light_area: lp.pdf_area,
        pdf_bsdf: mat.pdf_at(wo, wi, &hit.geo, wl),
        dist2,
        cos_light: cos_l,
        cos_here: wi.dot(hit.geo.ng).abs(),
        wi,
        prim: lp.prim,
    };
    let w = weight(&sample);
    f * le * (wi.dot(hit.geo.ns).abs() * w / sample.pdf_solid_angle())
}
