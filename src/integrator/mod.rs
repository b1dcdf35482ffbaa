//! Pure light-transport kernels: the reference path tracer and the imphoton phase passes.
//! No threads, I/O or shared memory here; callers pass counters and random streams in.

mod camera_walk;
mod mis;
mod path;
mod phase;
mod probe;
#[cfg(test)]
mod sampler_tests;

pub use mis::{CameraMis, LightMis, merge_weight};
pub use path::{PathSettings, path_sample, trace_radiance};
pub use phase::{
    DEFAULT_ALPHA, DEFAULT_RADIUS_SCALE, DELTA_CHAIN_SAMPLES, DeltaTally, Estimator, GatherPoint,
    Moments, PhaseParams, RadiusSchedule, backward_pixel, bias_per_delta,
    default_light_paths_per_pixel, default_radius_scale, forward_path, gather_contribution,
    gather_normalisation, gathered_estimate, initial_radius, pixel_sees_delta_surface,
    radius_bias_per_delta,
};
pub use probe::{PROBE_GRID, ViewProbe, probe_view};

use crate::sampling::{Role, Sampler};
use crate::spectral::{SampledSpectrum, Wavelengths, XyzWeights};
use crate::util::{Counters, Vec3};
use crate::world::{SurfaceHit, World};

/// Solid-angle density with which next-event estimation at the previous vertex would have
/// picked the emitter point `hit`, seen along `-wo` (light choice × area, converted).
#[inline]
pub(crate) fn emitter_hit_pdf(world: &World, hit: &SurfaceHit, wo: Vec3) -> f32 {
    let cos_l = wo.dot(hit.geo.ng).abs();
    world.lights.pdf_area(hit.prim) * hit.t * hit.t / cos_l
}

/// Solid-angle density with which a light path leaves an emitter's point with geometric normal
/// `ng` in direction `dir` (cosine-weighted on the emitting side).
#[inline]
pub(crate) fn emission_pdf(ng: Vec3, dir: Vec3) -> f32 {
    dir.dot(ng).max(0.0) * std::f32::consts::FRAC_1_PI
}

/// The next surface a path meets along the ray (`o`, `d`), with its material, and the
/// throughput `beta` carried through the medium it crossed (Beer–Lambert inside absorbing
/// dielectrics); one closest-hit ray counted. `None` where the ray leaves the scene.
#[inline]
pub(crate) fn next_hit<'w>(
    world: &'w World,
    (o, d): (Vec3, Vec3),
    beta: &mut SampledSpectrum,
    wl: &Wavelengths,
    counters: &mut Counters,
) -> Option<(SurfaceHit, &'w crate::materials::Material)> {
    counters.rays += 1;
    let hit = world.intersect(o, d, f32::INFINITY)?;
    let mat = world.material(hit.material);
    *beta *= mat.interior_transmittance(d, hit.geo.ng, hit.t, wl);
    Some((hit, mat))
}

/// Russian roulette, the one rule every path here plays: survival in proportion to
/// `carried` (the throughput relative to what the path started with, refraction's radiance
/// scaling undone), and no roulette once that reaches 1. Inside glass β is small only because
/// radiance is compressed there; a survival capped below 1 on lossless chains (glass, TIR,
/// mirrors) would end them at a fixed rate per bounce and grow the survivors' weights
/// geometrically with the chain's length, a heavy tail finite sample counts miss. Returns
/// false when the path ends; a survivor's β is divided by its survival probability.
#[inline]
pub(crate) fn russian_roulette<S: Sampler>(
    beta: &mut SampledSpectrum,
    carried: f32,
    sampler: &mut S,
) -> bool {
    if carried >= 1.0 {
        return true;
    }
    if !(sampler.get_1d(Role::Roulette) < carried) {
        return false;
    }
    *beta = *beta / carried;
    true
}

/// The lobe-choice and direction numbers for `mat.sample`, drawn only where the BSDF reads
/// them (a Lambertian surface reads no lobe choice, a mirror nothing): each draw of the Sobol
/// sampler costs a few scrambles.
#[inline]
pub(crate) fn bsdf_numbers<S: Sampler>(
    mat: &crate::materials::Material,
    sampler: &mut S,
) -> (f32, [f32; 2]) {
    let (reads_component, reads_direction) = mat.sample_reads();
    let uc = if reads_component {
        sampler.get_1d(Role::BsdfComponent)
    } else {
        0.5
    };
    let u = if reads_direction {
        sampler.get_2d(Role::BsdfDirection)
    } else {
        [0.5, 0.5]
    };
    (uc, u)
}

/// Which kinds of light transport the kernels simulate (the `effects` room decides from the
/// scene; forcing one off changes the image, turning on one the scene cannot have does not).
/// Paths are classified by their non-delta (diffuse or glossy) vertices between light and
/// camera: emission seen along the camera's delta chain (always simulated), *direct* (one
/// non-delta vertex lit straight from an emitter), *caustic* (one lit through mirrors or
/// glass), *indirect* (two or more non-delta vertices; glossy interreflection is counted
/// here with diffuse).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Transport {
    pub direct: bool,
    pub indirect_diffuse: bool,
    pub caustics: bool,
    /// Camera paths follow mirror and glass bounces (otherwise they end at them).
    pub camera_specular: bool,
    /// Dispersive dielectrics refract each wavelength differently (dropping the secondary
    /// wavelengths); otherwise every wavelength takes the hero's direction.
    pub dispersion: bool,
}

impl Transport {
    pub const ALL: Self = Self {
        direct: true,
        indirect_diffuse: true,
        caustics: true,
        camera_specular: true,
        dispersion: true,
    };

    /// Whether light paths (the forward pass and its maps) are needed at all.
    pub fn needs_light_paths(&self) -> bool {
        self.indirect_diffuse || self.caustics
    }
}

impl Default for Transport {
    fn default() -> Self {
        Self::ALL
    }
}

/// Converts a path's spectral estimate to linear Rec.709, or `None` (counted) when it is not
/// finite or negative — a guard so no NaN or infinity ever reaches a film.
#[inline]
pub fn guarded_rgb(
    l: &SampledSpectrum,
    wl: &Wavelengths,
    counters: &mut Counters,
) -> Option<[f32; 3]> {
    if !l.is_finite() {
        counters.nonfinite_discarded += 1;
        return None;
    }
    if l.min_value() < 0.0 {
        counters.negative_discarded += 1;
        return None;
    }
    let rgb = XyzWeights::new(wl).rgb(l);
    if rgb.iter().all(|c| c.is_finite()) {
        Some(rgb)
    } else {
        counters.nonfinite_discarded += 1;
        None
    }
}
