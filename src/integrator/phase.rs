//! The imphoton method's phase kernels: the backward (camera) pass that estimates direct
//! light and stores imphotons, and the forward (light) pass whose vertices gather into maps.
//!
//! Two estimators share these kernels ([`Estimator`]):
//! - `seed`, the paper's rule: every full path is counted exactly once — emission seen along
//!   camera delta chains by the backward pass; light arriving straight from an emitter at the
//!   first diffuse camera vertex by next-event estimation with MIS; everything else (indirect
//!   diffuse, caustics) by light vertices after the light path's first bounce, through the
//!   maps;
//! - `mis` (the default): camera paths go on past their imphoton with next-event estimation
//!   at every diffuse vertex, and every full path is weighted over the strategies that can
//!   make it — the camera path hitting the light, next-event estimation, and merging at the
//!   imphoton — by the power heuristic ([`super::mis`] derives the weights). Merging then
//!   carries what only light paths find (caustics, light leaving a guide) and fades where
//!   camera paths do better (diffuse interreflection), more so as the radius shrinks.
//!
//! In both, a pixel that sees a delta surface also traces delta chains ([`DeltaTally`]):
//! more camera rays for the emission its paths meet along delta bounces alone, which no other
//! strategy finds (an addition to DESIGN.md §1, 2026-12-18).

use super::camera_walk::walk_past_imphoton;
use super::mis::LightMis;
use super::path::direct_light;
use super::{Transport, emitter_hit_pdf, next_hit, russian_roulette};
use crate::imphoton::{GlossyRecord, Imphoton, SECONDARY_TERMINATED, Visit};
use crate::lights::EmissionSelection;
use crate::materials::{Bsdf, ShadingGeometry, TransportMode, shading_normal_correction};
use crate::sampling::{PathSampler, Role, Sampler, SamplerKind, power_heuristic};
use crate::spectral::{SampledSpectrum, Wavelengths, XyzWeights, luminance_of_rgb};
use crate::util::{Counters, Rng, Vec3, hash_u64s, offset_ray_origin};
use crate::world::{SurfaceHit, World};

/// Stream tags keeping the random numbers of different uses of one phase independent.
const WAVELENGTH_STREAM: u64 = 0x5741_5645;
const BACKWARD_STREAM: u64 = 0x4241_434B;
const FORWARD_STREAM: u64 = 0x464F_5257;
const DELTA_CHAIN_STREAM: u64 = 0x4445_4C54;

/// How the phase kernels combine camera and light paths (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Estimator {
    /// MIS over camera paths (BSDF and next-event estimation) and merging at the imphotons.
    #[default]
    Mis,
    /// The paper's rule: all indirect light and caustics through the maps.
    Seed,
}

impl Estimator {
    pub fn name(self) -> &'static str {
        match self {
            Self::Mis => "mis",
            Self::Seed => "seed",
        }
    }
}

/// What every kernel of one phase shares: its number, wavelengths and radius, and how its
/// light paths pick emitters.
#[derive(Clone, Copy, Debug)]
pub struct PhaseParams<'a> {
    pub seed: u64,
    /// Which sequence the phase's paths draw from.
    pub sampler: SamplerKind,
    /// Keys the Sobol scrambles of every pixel and light path slot: the same in every group,
    /// process and resumed run of a render, whose phase numbers index one sequence.
    pub sequence_seed: u64,
    /// Phase number, from 1.
    pub phase: u64,
    pub wavelengths: Wavelengths,
    /// Colour weights for paths that kept all four wavelengths, and for hero-only paths.
    pub weights_full: XyzWeights,
    pub weights_hero: XyzWeights,
    pub radius: f32,
    /// Camera paths per pixel in this phase.
    pub camera_paths: u32,
    pub max_depth: u32,
    pub transport: Transport,
    pub estimator: Estimator,
    /// Light paths a map is queried by per phase (`N_L` of the merge density; the MIS
    /// weights use this nominal count, the normalisation the count actually tested).
    pub light_paths: f32,
    /// How light paths pick emission groups in this phase (fixed for the phase, so that its
    /// estimate is unbiased given the past; the MIS weights of both sides read it).
    pub emission: &'a EmissionSelection,
}

impl<'a> PhaseParams<'a> {
    /// The parameters of phase `phase` of a render seeded `seed`: the wavelengths depend on
    /// (seed, phase) only, so all groups of a process sample the same set in the same phase.
    ///
    /// Every pixel of a phase sees the same four wavelengths, so a phase's colour error is
    /// shared by the whole image. The hero wavelengths of successive phases therefore follow
    /// a golden-ratio sequence with a random start per seed (a Cranley–Patterson rotation):
    /// each phase is still uniformly distributed, but together they cover the spectrum
    /// evenly, and the image-wide colour error falls as 1/phases rather than 1/√phases.
    /// Phases go in pairs (1 and 2, 3 and 4, …) with the same wavelengths, so the two halves
    /// of a pixel's estimates (odd- and even-numbered, [`crate::film::FilmData::half_difference_variance_g`])
    /// share their colour error and their difference is noise alone: that is how the error
    /// estimate tells noise from colour stratification (the spread of the estimates counted
    /// both, 1.4–1.5× the true error). On the Cornell box at 256² the true error at equal
    /// phase counts was the same with and without pairing (3.58 % against 3.66 % at ~290).
    pub fn new(
        seed: u64,
        phase: u64,
        radius: f32,
        camera_paths: u32,
        max_depth: u32,
        emission: &'a EmissionSelection,
    ) -> Self {
        let start = Rng::keyed(&[seed, WAVELENGTH_STREAM]).next_f32() as f64;
        let u = (start + phase.div_ceil(2) as f64 * 0.618_033_988_749_894_8).fract() as f32;
        let wavelengths = Wavelengths::sample_visible(u);
        let mut hero = wavelengths;
        hero.terminate_secondary();
        Self {
            seed,
            sampler: SamplerKind::default(),
            sequence_seed: seed,
            phase,
            wavelengths,
            weights_full: XyzWeights::new(&wavelengths),
            weights_hero: XyzWeights::new(&hero),
            radius,
            camera_paths: camera_paths.max(1),
            max_depth,
            transport: Transport::ALL,
            estimator: Estimator::Mis,
            light_paths: 1.0,
            emission,
        }
    }

    /// The sampler of camera path `path` of `pixel` in this phase. Odd and even phases draw
    /// from two independently scrambled sequences of the pixel, each indexed by the phase
    /// pair: sample number `⌊(phase − 1)/2⌋ · camera_paths + path`. The two halves of a
    /// pixel's estimates are then independent randomised-QMC estimates, which is what
    /// [`crate::film::FilmData::half_difference_variance_g`] needs to measure their noise;
    /// within one sequence, successive Sobol points are stratified against each other, and
    /// the halves' difference overstated the error by 1.2× (on the Cornell box at 256²,
    /// against 1.05× with independent numbers).
    #[inline]
    fn camera_sampler(&self, pixel: u32, path: u32) -> PathSampler {
        let phase = self.phase.max(1) - 1;
        PathSampler::new(
            self.sampler,
            hash_u64s(&[self.sequence_seed, pixel as u64, BACKWARD_STREAM, phase & 1]),
            (phase >> 1) * self.camera_paths as u64 + path as u64,
            Rng::keyed(&[
                self.seed,
                self.phase,
                pixel as u64,
                path as u64,
                BACKWARD_STREAM,
            ]),
        )
    }

    /// The sampler of delta chain `chain` of `chains` of `pixel` in this phase
    /// ([`delta_chain_emission`]): as [`Self::camera_sampler`], from sequences of their own.
    #[inline]
    fn delta_chain_sampler(&self, pixel: u32, chain: u32, chains: u32) -> PathSampler {
        let phase = self.phase.max(1) - 1;
        PathSampler::new(
            self.sampler,
            hash_u64s(&[
                self.sequence_seed,
                pixel as u64,
                DELTA_CHAIN_STREAM,
                phase & 1,
            ]),
            (phase >> 1) * chains as u64 + chain as u64,
            Rng::keyed(&[
                self.seed,
                self.phase,
                pixel as u64,
                chain as u64,
                DELTA_CHAIN_STREAM,
            ]),
        )
    }

    /// The sampler of light path `index` of `stream` in this phase. The light paths of one
    /// stream and phase are consecutive points of one sequence keyed by (stream, phase): they
    /// stratify the emitters' points and directions among themselves, which is what a phase's
    /// density estimate averages over. (The alternative, each light path slot's own sequence
    /// indexed by the phase number, stratifies across phases what is a tiny share of any
    /// pixel; the two were not measured apart.)
    #[inline]
    fn light_sampler(&self, stream: u64, index: u64) -> PathSampler {
        PathSampler::new(
            self.sampler,
            hash_u64s(&[self.sequence_seed, stream, self.phase, FORWARD_STREAM]),
            index,
            Rng::keyed(&[self.seed, self.phase, stream, index, FORWARD_STREAM]),
        )
    }

    /// Colour weights for a path (or a merged pair of subpaths) by whether it is hero-only.
    #[inline]
    pub fn weights(&self, hero_only: bool) -> &XyzWeights {
        if hero_only {
            &self.weights_hero
        } else {
            &self.weights_full
        }
    }
}

/// Initial gather radius, in median pixel footprints, for a scene with caustics, unless the
/// user picks another. A larger radius trades bias for noise, and which wins depends on the
/// scene (README, "What accuracy costs"; true error after 120 s / 90 s, gather discs clipped at
/// surface edges): on the diffuse Cornell box 4.0 % at 1.5, 2.9 % at 2, 2.3 % at 3, 2.2 % at 4;
/// on the glass-sphere caustic 3.4 % at 2 and 4.6 % at 3 (α = 0.8: 2.2 % and 6.0 %); with the
/// `mis` estimator 3.78 % at 2 and 5.04 % at 3 there, while on the Cornell box scale 3 needs
/// 0.49–0.50× Mitsuba's time to its 5.67 % where 2 needs 0.75×. A caustic is sharp and wants the
/// small radius; diffuse interreflection is smooth and wants the large one.
pub const DEFAULT_RADIUS_SCALE: f32 = 2.0;
/// The initial radius scale for a scene the effects analysis finds no caustics in.
pub const CAUSTIC_FREE_RADIUS_SCALE: f32 = 3.0;

/// The initial radius scale a scene gets by default: [`DEFAULT_RADIUS_SCALE`] where light
/// reaches diffuse surfaces through mirrors or glass, [`CAUSTIC_FREE_RADIUS_SCALE`] elsewhere.
pub fn default_radius_scale(scene_has_caustics: bool) -> f32 {
    if scene_has_caustics {
        DEFAULT_RADIUS_SCALE
    } else {
        CAUSTIC_FREE_RADIUS_SCALE
    }
}

/// Light paths per phase per pixel that leaves an imphoton, by default: 2 for `mis`, whose
/// merges take the light paths' share of the work where they sample better than camera paths
/// (more light paths lower merging's variance and move weight to it), 1 for `seed`, the
/// paper's workload (`bench scaling`). Measured 2026-12-18 (Intel Xeon, 2 vCPUs; README,
/// "Light paths per phase"): on the Cornell box 256² 2 per pixel lowered the true error at
/// 120 s by 14 / 6 / 2.5 % in three seeds and at 200 s by 6 % (4 per pixel: the same as 2),
/// the glass-sphere caustic at 90 s 3.21 % against 3.35 %, the window room's estimate at 30 s
/// 5.36 % against 5.47 %, and the light-guide booth's seed-to-seed figure stayed within its
/// run-to-run spread; half a path per pixel raised the Cornell box's error by 13 %.
pub fn default_light_paths_per_pixel(estimator: Estimator) -> u64 {
    match estimator {
        Estimator::Mis => 2,
        Estimator::Seed => 1,
    }
}

/// Radius reduction α: Knaus and Zwicker's asymptotically best 2/3 for the mean squared error.
pub const DEFAULT_ALPHA: f32 = 2.0 / 3.0;

/// The probabilistic progressive radius schedule (Knaus & Zwicker 2011):
/// `r²ₖ₊₁ = r²ₖ (k + α)/(k + 1)`, so the estimate is consistent.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RadiusSchedule {
    pub initial: f32,
    pub alpha: f32,
}

impl RadiusSchedule {
    /// Radius of phase `k` (from 1).
    pub fn radius(&self, k: u64) -> f32 {
        let mut log_r2 = 0.0f64;
        for j in 1..k.max(1) {
            log_r2 += ((j as f64 + self.alpha as f64) / (j as f64 + 1.0)).ln();
        }
        self.initial * (0.5 * log_r2).exp() as f32
    }
}

/// Zeroes the secondary wavelengths of a throughput once its path went hero-only.
#[inline]
pub(crate) fn keep_hero_only(beta: &mut SampledSpectrum) {
    for v in &mut beta.0[1..] {
        *v = 0.0;
    }
}

/// What an imphoton at `hit` carries besides β: for a Lambertian material its value ρ/π
/// (direction-free, folded into the weight), for others 1 (the BSDF is evaluated at gather).
#[inline]
fn imphoton_factor(world: &World, hit: &SurfaceHit, wl: &Wavelengths) -> SampledSpectrum {
    match &world.material(hit.material).bsdf {
        Bsdf::Lambertian(b) => b.reflectance.sample(hit.geo.uv, wl) * std::f32::consts::FRAC_1_PI,
        _ => SampledSpectrum::ONE,
    }
}

/// Emission found by sampling the BSDF at a diffuse vertex, MIS-weighted against light
/// sampling (the second half of direct lighting). Returns `f·|cos|·Le·w/pdf` without β.
#[inline]
fn bsdf_sampled_emission<S: Sampler>(
    world: &World,
    hit: &SurfaceHit,
    wo: Vec3,
    wl: &mut Wavelengths,
    sampler: &mut S,
    counters: &mut Counters,
) -> SampledSpectrum {
    let mat = world.material(hit.material);
    let (uc, u) = super::bsdf_numbers(mat, sampler);
    let Some(s) = mat.sample(wo, &hit.geo, wl, uc, u, TransportMode::Radiance) else {
        return SampledSpectrum::ZERO;
    };
    counters.rays += 1;
    let Some(light_hit) = world.trace_from(hit, s.wi) else {
        return SampledSpectrum::ZERO;
    };
    let emitter = world.material(light_hit.material);
    if !emitter.is_emissive() {
        return SampledSpectrum::ZERO;
    }
    let le = emitter.emitted(-s.wi, light_hit.geo.ng, wl);
    if le.is_black() {
        return SampledSpectrum::ZERO;
    }
    let w = if s.delta {
        1.0
    } else {
        power_heuristic(s.pdf, emitter_hit_pdf(world, &light_hit, -s.wi))
    };
    s.f * le * (s.wi.dot(hit.geo.ns).abs() * w / s.pdf)
}

/// The most delta chains a pixel traces per phase ([`DeltaTally::chains`]), which estimate
/// again the light it sees along delta bounces alone.
///
/// Emission a camera path meets before its first non-delta vertex (an emitter seen in a
/// mirror, or through glass and the light guides' total internal reflections) is found by
/// no other strategy: light paths cannot reach a pinhole camera, and next-event estimation
/// needs a non-delta vertex. Where the emitter's image is small and bright — the booth's
/// 5 mm LEDs seen through the wedge plate — the one camera path of a phase finds it by
/// chance, and those pixels' noise was most of the booth's: without this part (a biased
/// probe, 2026-12-18, Intel Xeon, 60 s seeds 1 and 2) the seed-to-seed difference fell from
/// 4.96 % to 3.76 % and the pixels differing by more than 50 % from 98 to 31. A chain is
/// cheap (a ray per delta bounce; no next-event estimation, no imphoton), so such pixels
/// average this part over more of them. The LED images seen through the wedge are mostly
/// seen after two Fresnel reflections of a few per cent each, which a camera path choosing
/// its lobes finds once in hundreds of samples: chains follow both lobes of their first
/// glass vertices (see [`delta_chain_emission`]; 2026-12-18 evening, Intel Xeon, booth seeds
/// 1 and 2, 60 s: 46 pixels differing by more than 50 % against 76 with chains choosing
/// lobes, the same session).
pub const DELTA_CHAIN_SAMPLES: u32 = 16;

/// Delta chains of a pixel that sees a delta surface before its tally knows better.
const DELTA_CHAINS_WARM_UP: u32 = 4;

/// Whether pixel (`px`, `py`) may trace delta chains at all: one of four fixed rays (a 2 × 2
/// grid over the pixel) first meets a delta surface. Fixed rays, so the choice is
/// independent of every phase's random numbers and the pixel's estimate stays unbiased
/// whichever way it goes.
pub fn pixel_sees_delta_surface(world: &World, px: u32, py: u32) -> bool {
    [[0.25, 0.25], [0.75, 0.25], [0.25, 0.75], [0.75, 0.75]]
        .into_iter()
        .any(|u| {
            let (o, d) = world.camera.generate_ray(px, py, u);
            let first = world.intersect(o, d, f32::INFINITY);
            first.is_some_and(|hit| world.material(hit.material).is_delta())
        })
}

/// What the past phases of a block of pixels saw along delta bounces alone: the luminance of
/// each camera path's sample of that part and of each delta chain's (at full weight), and of
/// the rest of its pixels' estimates per phase (camera side and gathered part, less the delta
/// part). It decides the block's delta chains ([`Self::chains`]) from earlier phases only,
/// so every phase's estimate stays unbiased given the past. A block, not a pixel: the
/// emitter images that need chains are found so rarely that one pixel's camera paths alone
/// (the booth's, 150 phases) had seen none of them, and a tally per pixel gave those pixels
/// no chains.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DeltaTally {
    /// Camera paths' samples: a camera path chooses one lobe at each glass vertex.
    pub camera: Moments,
    /// Delta chains' samples: a chain follows both lobes of its first glass vertices.
    pub chain: Moments,
    /// The rest of each pixel's phase estimate.
    pub rest: Moments,
    /// Squared deviations of the chains' samples from their own pixel's and phase's mean,
    /// and their degrees of freedom: the chains' spread within pixels, free of the
    /// differences between the block's pixels.
    pub within_sq: f32,
    pub within_dof: f32,
}

/// Sum, sum of squares and count of a set of samples.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Moments {
    pub sum: f32,
    pub sum_sq: f32,
    pub n: f32,
}

impl Moments {
    #[inline]
    pub fn add(&mut self, y: f32) {
        if y.is_finite() {
            self.sum += y;
            self.sum_sq += y * y;
            self.n += 1.0;
        }
    }

    #[inline]
    fn merge(&mut self, other: &Moments) {
        self.sum += other.sum;
        self.sum_sq += other.sum_sq;
        self.n += other.n;
    }

    /// Sample variance (0 where rounding makes it negative; NaN below 2 samples).
    #[inline]
    fn variance(&self) -> f32 {
        if self.n < 2.0 {
            return f32::NAN;
        }
        ((self.sum_sq - self.sum * self.sum / self.n) / (self.n - 1.0)).max(0.0)
    }
}

/// Degrees of freedom of the within-pixel spread from which it decides over the pooled one.
const WITHIN_MIN_DOF: f32 = 8.0;

impl DeltaTally {
    /// Delta chains for the block's next phase. With K chains carrying the delta part, a
    /// pixel's per-phase variance is σ²/K (σ² a chain's) plus the rest's, V; with a chain
    /// costing about what the rest of a pixel's phase does, variance × time is least near
    /// K = σ/√V (capped at [`DELTA_CHAIN_SAMPLES`]). Where that is below ½ the chains are not
    /// worth their rays and the camera paths carry the part (K = 0) — unless their one-lobe
    /// samples of it vary more than the rest does, when one chain (both lobes) replaces
    /// them. The rest's noise must be measured, not assumed: taken as half the pixels'
    /// mean, it gave the glass-sphere caustic (whose gathered part is far noisier per phase)
    /// chains at every pixel of the ball's light images, and half its phases. σ² is the
    /// chains' spread within pixels once a block has [`WITHIN_MIN_DOF`] of it (spread over
    /// the block's pixels also counts how they differ from each other: an emitter image's
    /// edge made the caustic sphere's light images ask for chains they did not need), else
    /// over the block. A block whose delta part never varied in any camera path traces
    /// none (the camera paths keep sampling it, so a rare emitter image found later starts
    /// chains).
    pub fn chains(&self) -> u32 {
        if self.camera.n < 2.0 || self.rest.n < 2.0 {
            return DELTA_CHAINS_WARM_UP;
        }
        let camera = self.camera.variance();
        if !(camera > 0.0) {
            return 0;
        }
        let rest = self.rest.variance();
        if !(rest > 0.0) {
            return DELTA_CHAIN_SAMPLES;
        }
        let chain = if self.within_dof >= WITHIN_MIN_DOF {
            self.within_sq / self.within_dof
        } else if self.chain.n >= 2.0 {
            self.chain.variance()
        } else {
            camera
        };
        let k = (chain / rest).sqrt();
        if k >= 0.5 {
            k.ceil().min(DELTA_CHAIN_SAMPLES as f32) as u32
        } else {
            u32::from(camera > rest)
        }
    }

    /// Adds `other`'s samples.
    #[inline]
    pub fn merge(&mut self, other: &DeltaTally) {
        self.camera.merge(&other.camera);
        self.chain.merge(&other.chain);
        self.rest.merge(&other.rest);
        self.within_sq += other.within_sq;
        self.within_dof += other.within_dof;
    }
}

/// The backward pass for one pixel: its camera paths of this phase follow delta bounces and
/// lobes too narrow to gather on (with next-event estimation at the latter) to their first
/// vertex that gathers ([`crate::materials::Material::gathers`]) and leave an imphoton in `out`, whose gathers
/// go to accumulator `slot`; the `mis` estimator goes on past it. Where `delta_chains` > 0,
/// that many delta chains ([`delta_chain_emission`]) carry what the pixel sees along delta
/// bounces alone, in place of the camera paths (whose samples of it still go to the tally),
/// and `tally` (for a pixel that sees a delta surface, [`pixel_sees_delta_surface`]) takes
/// in this phase's samples of that part. Returns the camera side's part of the
/// pixel's phase estimate (linear Rec.709) and the luminance of its delta part.
#[allow(clippy::too_many_arguments)]
pub fn backward_pixel(
    world: &World,
    params: &PhaseParams,
    px: u32,
    py: u32,
    slot: u32,
    (delta_chains, mut tally): (u32, Option<&mut DeltaTally>),
    out: &mut Vec<Imphoton>,
    counters: &mut Counters,
) -> ([f32; 3], f32) {
    let pixel = py * world.camera.width + px;
    let mut rgb = [0.0f32; 3];
    let mut delta_luminance = 0.0f32;
    // This pixel's chain samples of the delta part, for the chains' spread within it.
    let mut pixel_chains = Moments::default();
    let share = 1.0 / params.camera_paths as f32;
    // Where the pixel traces chains they carry its delta part alone: a chain follows both
    // lobes of its first glass vertices, a camera path one, so the camera path's sample of
    // the part is the noisier by far (the booth's LED glints: found at a few per cent, then
    // at full weight) and would add its spikes at any share.
    let (camera_delta_share, chain_share) = if delta_chains > 0 {
        (0.0, 1.0 / delta_chains as f32)
    } else {
        (share, 0.0)
    };
    for s in 0..params.camera_paths {
        let mut sampler = params.camera_sampler(pixel, s);
        let (l, delta_part, wl) = camera_path(
            world,
            params,
            px,
            py,
            slot,
            (share, camera_delta_share),
            &mut sampler,
            out,
            counters,
        );
        if let Some(c) = super::guarded_rgb(&l, &wl, counters) {
            add_rgb(&mut rgb, c);
        }
        if let Some(t) = tally.as_deref_mut() {
            let c = super::guarded_rgb(&delta_part, &wl, counters).unwrap_or([0.0; 3]);
            let y = luminance_of_rgb(c);
            t.camera.add(y / share);
            if delta_chains == 0 {
                delta_luminance += y;
            }
        }
    }
    for chain in 0..delta_chains {
        let mut sampler = params.delta_chain_sampler(pixel, chain, delta_chains);
        let c = delta_chain_emission(world, params, px, py, chain_share, &mut sampler, counters);
        add_rgb(&mut rgb, c);
        let y = luminance_of_rgb(c);
        pixel_chains.add(y / chain_share);
        delta_luminance += y;
    }
    if let Some(t) = tally {
        t.chain.merge(&pixel_chains);
        if pixel_chains.n >= 2.0 {
            t.within_sq += pixel_chains.variance() * (pixel_chains.n - 1.0);
            t.within_dof += pixel_chains.n - 1.0;
        }
    }
    (rgb, delta_luminance)
}

#[inline]
fn add_rgb(sum: &mut [f32; 3], c: [f32; 3]) {
    for k in 0..3 {
        sum[k] += c[k];
    }
}

/// Smooth-dielectric vertices at which one delta chain follows both lobes (the first it
/// meets; past them it chooses one lobe by its probability, as camera paths do).
const DELTA_CHAIN_SPLITS: usize = 6;

/// A branch splits only while the lobes it followed weigh at least this much: past two
/// Fresnel reflections of a few per cent each, a branch goes on with one chosen lobe, so the
/// long comb of internal reflections inside a glass ball does not take a chain's rays.
const DELTA_CHAIN_SPLIT_MIN: f32 = 0.01;

/// One open branch of a delta chain's tree: its ray, throughput, refraction scale, the
/// product of the lobe probabilities its splits weighed it by, wavelengths and bounce count.
#[derive(Clone, Copy)]
struct ChainBranch {
    ray: (Vec3, Vec3),
    beta: SampledSpectrum,
    eta_scale: f32,
    split_weight: f32,
    wl: Wavelengths,
    bounce: u32,
}

/// Emission a camera ray through pixel (`px`, `py`) meets before its first non-delta vertex,
/// times `weight`, in linear Rec.709: the part of [`camera_path`] that [`DELTA_CHAIN_SAMPLES`]
/// estimates again. At the first [`DELTA_CHAIN_SPLITS`] smooth-dielectric vertices the chain
/// follows both the reflection and the transmission, each weighted by its Fresnel
/// probability, instead of choosing one: the emitters a pixel sees through glass are mostly
/// seen along a low-probability lobe (an LED inside a light guide, reached after two Fresnel
/// reflections of a few per cent each), which a chosen lobe finds rarely and then at full
/// weight. Following both is the same expectation, found every time at its own weight.
/// Russian roulette (at the bounces that choose a lobe) judges a branch by what it carries
/// relative to its split weight, so the weak branch of a split is not ended for being weak.
pub(crate) fn delta_chain_emission<S: Sampler>(
    world: &World,
    params: &PhaseParams,
    px: u32,
    py: u32,
    weight: f32,
    sampler: &mut S,
    counters: &mut Counters,
) -> [f32; 3] {
    let ray = world
        .camera
        .generate_ray(px, py, sampler.get_2d(Role::PixelPosition));
    let root = ChainBranch {
        ray,
        beta: SampledSpectrum::splat(weight),
        eta_scale: 1.0,
        split_weight: 1.0,
        wl: params.wavelengths,
        bounce: 0,
    };
    let mut open = [root; DELTA_CHAIN_SPLITS + 1];
    let (mut n_open, mut splits) = (1usize, 0usize);
    let mut rgb = [0.0f32; 3];
    while n_open > 0 {
        n_open -= 1;
        let mut b = open[n_open];
        let mut l = SampledSpectrum::ZERO;
        while b.bounce < params.max_depth {
            let Some((hit, mat)) = next_hit(world, b.ray, &mut b.beta, &b.wl, counters) else {
                break;
            };
            let wo = -b.ray.1;
            if mat.is_emissive() {
                l += b.beta * mat.emitted(wo, hit.geo.ng, &b.wl);
            }
            if mat.is_non_delta() || !params.transport.camera_specular {
                break;
            }
            b.bounce += 1;
            let lobes = if splits < DELTA_CHAIN_SPLITS && b.split_weight >= DELTA_CHAIN_SPLIT_MIN {
                fresnel_lobes(mat, &hit, wo, &b.wl, params.transport)
            } else {
                None
            };
            let bs = if let Some(([reflected, transmitted], wl)) = lobes {
                splits += 1;
                b.wl = wl;
                let mut other = b;
                // No roulette at a split: the two branches would draw the same number, and
                // what each carries relative to its split weight has hardly changed.
                if follow_lobe(&mut other, &reflected, &hit) {
                    other.ray = (world.spawn_origin(&hit, reflected.wi), reflected.wi);
                    open[n_open] = other;
                    n_open += 1;
                }
                if !follow_lobe(&mut b, &transmitted, &hit) {
                    break;
                }
                transmitted
            } else {
                let Some(bs) = camera_bounce(
                    mat,
                    &hit,
                    wo,
                    &mut b.wl,
                    (&mut b.beta, &mut b.eta_scale),
                    (b.bounce, weight * b.split_weight),
                    sampler,
                    params.transport,
                ) else {
                    break;
                };
                bs
            };
            b.ray = (world.spawn_origin(&hit, bs.wi), bs.wi);
            sampler.next_vertex();
        }
        if let Some(c) = super::guarded_rgb(&l, &b.wl, counters) {
            add_rgb(&mut rgb, c);
        }
    }
    rgb
}

/// Both lobes of the smooth dielectric at `hit` ([`crate::materials::Material::fresnel_split`])
/// with the wavelengths they leave with (dispersion off: the hero's direction for all).
#[inline]
fn fresnel_lobes(
    mat: &crate::materials::Material,
    hit: &SurfaceHit,
    wo: Vec3,
    wl: &Wavelengths,
    transport: Transport,
) -> Option<([crate::materials::BsdfSample; 2], Wavelengths)> {
    let mut after = *wl;
    let lobes = mat.fresnel_split(wo, &hit.geo, &mut after, TransportMode::Radiance)?;
    Some((lobes, if transport.dispersion { after } else { *wl }))
}

/// Carries branch `b` across lobe `bs` of a split at `hit`, weighted by the lobe's
/// probability; false where nothing is left.
#[inline]
fn follow_lobe(b: &mut ChainBranch, bs: &crate::materials::BsdfSample, hit: &SurfaceHit) -> bool {
    b.beta *= bs.f * bs.wi.dot(hit.geo.ns).abs();
    if b.wl.secondary_terminated() {
        keep_hero_only(&mut b.beta);
    }
    b.eta_scale *= bs.eta * bs.eta;
    b.split_weight *= bs.pdf;
    !b.beta.is_black()
}

/// One camera path of [`backward_pixel`], drawing from `sampler`, carrying `share` of the
/// pixel's weight, and `delta_share` of what it sees along delta bounces alone (emission
/// before its first non-delta vertex; 0 where the pixel's delta chains carry it): its
/// estimate (without the imphoton's later gathers), that delta part of it (at `share`, not
/// `delta_share`), and its wavelengths.
#[allow(clippy::too_many_arguments)]
pub(crate) fn camera_path<S: Sampler>(
    world: &World,
    params: &PhaseParams,
    px: u32,
    py: u32,
    slot: u32,
    (share, delta_share): (f32, f32),
    sampler: &mut S,
    out: &mut Vec<Imphoton>,
    counters: &mut Counters,
) -> (SampledSpectrum, SampledSpectrum, Wavelengths) {
    let mut wl = params.wavelengths;
    let mut delta_part = SampledSpectrum::ZERO;
    let (mut o, mut d) = world
        .camera
        .generate_ray(px, py, sampler.get_2d(Role::PixelPosition));
    counters.camera_paths += 1;
    let mut beta = SampledSpectrum::splat(share);
    let mut l = SampledSpectrum::ZERO;
    let mut chain = 0u32;
    let mut eta_scale = 1.0f32;
    // Non-delta vertices passed before the imphoton vertex, and the density with which
    // the last of them sampled the direction the path arrived along (for the MIS weight of
    // emission found that way against next-event estimation there; 0 after a delta lobe).
    let mut prefix_vertices = 0u32;
    let mut prefix_pdf = 0.0f32;
    for _ in 0..params.max_depth {
        let Some((hit, mat)) = next_hit(world, (o, d), &mut beta, &wl, counters) else {
            break;
        };
        let wo = -d;
        if mat.is_emissive() {
            let w = if prefix_pdf > 0.0 {
                power_heuristic(prefix_pdf, emitter_hit_pdf(world, &hit, wo))
            } else {
                1.0
            };
            let wanted = match prefix_vertices {
                0 => true,
                1 => params.transport.direct,
                _ => params.transport.indirect_diffuse,
            };
            if wanted {
                let found = beta * mat.emitted(wo, hit.geo.ng, &wl) * w;
                if prefix_vertices == 0 {
                    delta_part += found;
                    l += found * (delta_share / share);
                } else {
                    l += found;
                }
            }
        }
        if params.transport.dispersion && mat.is_dispersive() && mat.is_non_delta() {
            wl.terminate_secondary();
            keep_hero_only(&mut beta);
        }
        if mat.gathers() {
            if params.transport.direct && params.estimator == Estimator::Seed {
                l += beta * direct_light(world, &hit, wo, &wl, sampler, counters);
                let mut wl_bsdf = wl;
                l += beta * bsdf_sampled_emission(world, &hit, wo, &mut wl_bsdf, sampler, counters);
            }
            let side = if wo.dot(hit.geo.ng) >= 0.0 { 1.0 } else { -1.0 };
            let (normal, shading_normal) = (hit.geo.ng * side, hit.geo.ns * side);
            // `A · N_L` of the imphoton left here: how densely merges can find this path.
            let mut merge_scale = 0.0;
            if params.transport.needs_light_paths() && wo.dot(shading_normal) > 0.0 {
                let mut weight = beta * imphoton_factor(world, &hit, &wl);
                let hero_only = wl.secondary_terminated();
                if hero_only {
                    keep_hero_only(&mut weight);
                }
                if weight.is_finite() && !weight.is_black() {
                    // Near an edge of its surface the disc is clipped; the weight carries
                    // the lost area back so the clipped estimate is not darker.
                    let clip = world.clip_region(&hit, params.radius);
                    weight *= std::f32::consts::PI * params.radius * params.radius / clip.area;
                    merge_scale = clip.area * params.light_paths;
                    let glossy = (!mat.is_lambertian()).then_some(GlossyRecord {
                        wo,
                        material: hit.material,
                        uv: hit.geo.uv,
                    });
                    out.push(Imphoton {
                        position: hit.p,
                        normal,
                        shading_normal,
                        pixel_and_flags: slot | if hero_only { SECONDARY_TERMINATED } else { 0 },
                        weight: weight.0,
                        clip,
                        glossy,
                    });
                    counters.imphotons += 1;
                }
            }
            if params.estimator == Estimator::Mis {
                l += walk_past_imphoton(
                    world,
                    params,
                    &hit,
                    wo,
                    beta,
                    &mut wl,
                    sampler,
                    merge_scale,
                    prefix_vertices,
                    counters,
                );
            }
            break;
        }
        // A lobe too narrow to gather on: next-event estimation here (weighted against the
        // BSDF sample below finding the emitter), then on to the next vertex.
        let nee_here = mat.is_non_delta()
            && if prefix_vertices == 0 {
                params.transport.direct
            } else {
                params.transport.indirect_diffuse
            };
        if nee_here {
            l += beta * direct_light(world, &hit, wo, &wl, sampler, counters);
        }
        if mat.is_non_delta() {
            prefix_vertices += 1;
        } else if !params.transport.camera_specular {
            break;
        }
        chain += 1;
        let Some(bs) = camera_bounce(
            mat,
            &hit,
            wo,
            &mut wl,
            (&mut beta, &mut eta_scale),
            (chain, share),
            sampler,
            params.transport,
        ) else {
            break;
        };
        prefix_pdf = if bs.delta || !nee_here { 0.0 } else { bs.pdf };
        o = world.spawn_origin(&hit, bs.wi);
        d = bs.wi;
        sampler.next_vertex();
    }
    (l, delta_part, wl)
}

/// One bounce of a camera path before its imphoton (or of a delta chain): samples `mat` at
/// `hit`, carries the throughput `beta` and the refraction scale `eta_scale` across it, and,
/// from the 4th bounce of the `chain`, plays roulette with what the path carries against its
/// `share` of the pixel (a closed mirror box never ends them otherwise). The sample, or
/// `None` where the path ends here.
#[allow(clippy::too_many_arguments)]
#[inline]
fn camera_bounce<S: Sampler>(
    mat: &crate::materials::Material,
    hit: &SurfaceHit,
    wo: Vec3,
    wl: &mut Wavelengths,
    (beta, eta_scale): (&mut SampledSpectrum, &mut f32),
    (chain, share): (u32, f32),
    sampler: &mut S,
    transport: Transport,
) -> Option<crate::materials::BsdfSample> {
    let bs = sample_bsdf(
        mat,
        wo,
        hit,
        wl,
        sampler,
        transport,
        TransportMode::Radiance,
    )?;
    *beta *= bs.f * (bs.wi.dot(hit.geo.ns).abs() / bs.pdf);
    if wl.secondary_terminated() {
        keep_hero_only(beta);
    }
    *eta_scale *= bs.eta * bs.eta;
    let carried = beta.max_value() * *eta_scale / share;
    if chain >= 4 && !russian_roulette(beta, carried, sampler) {
        return None;
    }
    (!beta.is_black()).then_some(bs)
}

/// Samples a scattering direction; with dispersion off, a dispersive interface refracts
/// every wavelength the hero's way instead of dropping the secondaries.
#[inline]
pub(crate) fn sample_bsdf<S: Sampler>(
    mat: &crate::materials::Material,
    wo: Vec3,
    hit: &SurfaceHit,
    wl: &mut Wavelengths,
    sampler: &mut S,
    transport: Transport,
    mode: TransportMode,
) -> Option<crate::materials::BsdfSample> {
    let before = *wl;
    let (uc, u) = super::bsdf_numbers(mat, sampler);
    let s = mat.sample(wo, &hit.geo, wl, uc, u, mode);
    if !transport.dispersion {
        *wl = before;
    }
    s
}

/// A light-path vertex eligible for gathering.
#[derive(Clone, Copy, Debug)]
pub struct GatherPoint {
    pub position: Vec3,
    /// Geometric normal turned towards the side the light arrives from.
    pub normal: Vec3,
    /// Unit direction towards the previous vertex (where the light came from).
    pub wi: Vec3,
    /// Light-path throughput arriving here (flux per path, per wavelength).
    pub beta: SampledSpectrum,
    pub hero_only: bool,
    /// `Q` of the merge weight `A² / (A² + Q)` ([`super::mis::LightMis::merge_q`]) for a
    /// camera-side density of 1 at the imphoton; `Q` scales as that density squared. 0 for the
    /// `seed` estimator, where every merge counts in full.
    pub mis_q_unit: f32,
    /// The camera side's density at a Lambertian imphoton here towards the previous light
    /// vertex, `|cos|/π` (read at the light vertex).
    pub lambertian_pdf: f32,
    /// The light path's wavelengths (the phase's, or its hero alone), for evaluating glossy
    /// imphotons' BSDFs.
    pub wavelengths: Wavelengths,
}

/// Traces light path `index` of stream `stream` (a group) in this phase, calling `gather` at
/// every vertex that gathers ([`crate::materials::Material::gathers`]) after the first bounce. Returns the emission group it started from.
pub fn forward_path(
    world: &World,
    params: &PhaseParams,
    stream: u64,
    index: u64,
    counters: &mut Counters,
    gather: impl FnMut(&GatherPoint, &mut Counters),
) -> u32 {
    let mut sampler = params.light_sampler(stream, index);
    forward_path_with(world, params, &mut sampler, counters, gather)
}

/// [`forward_path`] drawing from `sampler`.
pub(crate) fn forward_path_with<S: Sampler>(
    world: &World,
    params: &PhaseParams,
    sampler: &mut S,
    counters: &mut Counters,
    mut gather: impl FnMut(&GatherPoint, &mut Counters),
) -> u32 {
    let mut wl = params.wavelengths;
    counters.light_paths += 1;
    let (lp, dir, pdf_dir, group) = world.lights.sample_emission(
        params.emission,
        sampler.get_1d(Role::EmitterChoice),
        sampler.get_2d(Role::EmitterPoint),
        sampler.get_2d(Role::EmitterDirection),
    );
    let le = world.material(lp.material).emitted(dir, lp.n, &wl);
    let cos = dir.dot(lp.n);
    if le.is_black() || !(cos > 0.0) || !(pdf_dir > 0.0) || !(lp.pdf_area > 0.0) {
        return group;
    }
    let mut beta = le * (cos / (lp.pdf_area * pdf_dir));
    let start_max = beta.max_value();
    let mut o = offset_ray_origin(lp.p, lp.p_error, lp.n, dir);
    let mut d = dir;
    let transport = params.transport;
    let mis_on = params.estimator == Estimator::Mis;
    let mut mis = LightMis::at_emitter(
        lp.pdf_area,
        world.lights.pdf_area(lp.prim),
        pdf_dir,
        cos,
        params.light_paths,
    );
    // The last sample's forward and reverse densities and leaving cosine, completed by the
    // arrival cosine at the next vertex.
    let mut last_step = (0.0f32, 0.0f32, 0.0f32);
    // Diffuse vertices passed so far: gathering after none (only mirrors and glass since the
    // light) adds caustics, after one or more indirect diffuse light.
    let mut diffuse_vertices = 0u32;
    for depth in 1..=params.max_depth {
        counters.forward_rays += 1;
        let Some((hit, mat)) = next_hit(world, (o, d), &mut beta, &wl, counters) else {
            break;
        };
        let wi = -d;
        if mis_on {
            let cos_in = wi.dot(hit.geo.ng).abs();
            if depth == 1 {
                mis.first_hit(hit.t * hit.t, cos_in, !mat.is_non_delta());
            } else {
                let (pdf_forward, pdf_reverse, cos_out) = last_step;
                mis.step(pdf_forward, pdf_reverse, cos_out, cos_in);
            }
        }
        let wanted = if diffuse_vertices == 0 {
            transport.caustics
        } else {
            transport.indirect_diffuse
        };
        if transport.dispersion && mat.is_dispersive() && mat.is_non_delta() {
            wl.terminate_secondary();
            keep_hero_only(&mut beta);
        }
        if depth >= 2 && mat.gathers() && wanted {
            if beta.is_finite() {
                let normal = if wi.dot(hit.geo.ng) >= 0.0 {
                    hit.geo.ng
                } else {
                    -hit.geo.ng
                };
                // `Q` scales as the square of the camera side's density at the imphoton towards
                // the previous light vertex; each gather supplies it ([`gather_contribution`]).
                let mis_q_unit = if mis_on { mis.merge_q(1.0) } else { 0.0 };
                let point = GatherPoint {
                    position: hit.p,
                    normal,
                    wi,
                    beta,
                    hero_only: wl.secondary_terminated(),
                    mis_q_unit,
                    lambertian_pdf: wi.dot(hit.geo.ns).abs() * std::f32::consts::FRAC_1_PI,
                    wavelengths: wl,
                };
                gather(&point, counters);
            } else {
                counters.nonfinite_discarded += 1;
                break;
            }
        }
        if mat.is_non_delta() {
            diffuse_vertices += 1;
            // Past a diffuse vertex only indirect diffuse light remains to be found.
            if !transport.indirect_diffuse {
                break;
            }
        }
        let Some(s) = sample_bsdf(
            mat,
            wi,
            &hit,
            &mut wl,
            sampler,
            transport,
            TransportMode::Importance,
        ) else {
            break;
        };
        if mis_on {
            // The camera side at this vertex towards the previous one, arriving from `s.wi`.
            let pdf_reverse = if s.delta {
                s.pdf
            } else {
                mat.pdf_at(s.wi, wi, &hit.geo, &wl)
            };
            last_step = (s.pdf, pdf_reverse, s.wi.dot(hit.geo.ng).abs());
        }
        beta *= s.f
            * (s.wi.dot(hit.geo.ns).abs() / s.pdf * shading_normal_correction(wi, s.wi, &hit.geo));
        if wl.secondary_terminated() {
            keep_hero_only(&mut beta);
        }
        let carried = beta.max_value() / start_max;
        if depth >= 3 && !russian_roulette(&mut beta, carried, sampler) {
            break;
        }
        if beta.is_black() {
            break;
        }
        o = world.spawn_origin(&hit, s.wi);
        d = s.wi;
        sampler.next_vertex();
    }
    group
}

/// The colour a gather adds to an imphoton's pixel: the imphoton's weight (`β·f` when
/// Lambertian; `β`, with `f(wo, wi)` evaluated here from its stored outgoing direction,
/// material and normals otherwise) times the light path's throughput, in the colour weights
/// of the merged path (hero-only if either is), times the merge's MIS weight for the
/// imphoton's disc area. The caller divides by `π r² N_L` (the weight carries `π r² / A`).
#[inline]
pub fn gather_contribution(
    world: &World,
    params: &PhaseParams,
    point: &GatherPoint,
    visit: &Visit,
) -> [f32; 3] {
    let hero_only = point.hero_only || visit.pixel_and_flags & SECONDARY_TERMINATED != 0;
    let (f, pdf_camera) = match &visit.glossy {
        None => (SampledSpectrum::ONE, point.lambertian_pdf),
        Some(g) => {
            let mat = world.material(g.material);
            let geo = ShadingGeometry {
                ng: visit.normal,
                ns: visit.shading_normal,
                uv: g.uv,
            };
            let wl = &point.wavelengths;
            (
                mat.eval(g.wo, point.wi, &geo, wl),
                mat.pdf_at(g.wo, point.wi, &geo, wl),
            )
        }
    };
    let q = point.mis_q_unit * pdf_camera * pdf_camera;
    let c =
        SampledSpectrum(visit.weight) * f * point.beta * super::mis::merge_weight(visit.area, q);
    params.weights(hero_only).rgb(&c)
}

/// A pixel's gathered part from its sums (RGB, and the luminance gathered within r/√2) times
/// the map's normalisation `scale`, with a sample of its radius bias: `bias_per_delta`
/// ([`radius_bias_per_delta`]) times δ, the luminance at radius r minus at r/√2 (half the
/// area).
#[inline]
pub fn gathered_estimate(sums: [f32; 4], scale: f32, bias_per_delta: f32) -> ([f32; 3], f32) {
    let gathered = [0, 1, 2].map(|c| sums[c] * scale);
    let delta = crate::spectral::luminance_of_rgb(gathered) - 2.0 * scale * sums[3];
    (gathered, bias_per_delta * delta)
}

/// The radius bias of a gathered estimate per unit δ (its change from radius r to r/√2) when
/// the bias grows as rᵖ: `1 / (1 − 2^(−p/2))`, 3.41 for p = 1 and 2 for p = 2.
pub fn bias_per_delta(exponent: f32) -> f32 {
    1.0 / (1.0 - (-exponent / 2.0).exp2())
}

/// The bias model of a scene's gathered light: p = 2 where the light gathered is smooth, p = 1
/// where caustics reach diffuse surfaces. A disc estimate of a density that is twice
/// differentiable within r errs as r² (the symmetric disc cancels the first-order term); only
/// kinks and steps within r make it r¹, and the steps a diffuse scene has — surface edges — are
/// clipped ([`crate::world`]'s boundary segments), while indirect light is smooth elsewhere. A
/// caustic's borders are such steps. Measured on the Cornell box (256², 40 s, AMD EPYC): with
/// p = 1 the estimated bias was 1.6–1.9 % while the noise part alone was 0.97–0.99 of the whole
/// true error (so the true bias is at most about a quarter of it, ≈ 1 %); on the glass-sphere
/// caustic p = 1 gives estimates of 0.83–1.17 × the true error (`tests/accuracy.rs`). (DESIGN.md
/// §4 takes p = 1 everywhere; this refines it, 2026-12-18.) A ratio of deltas at r/√2 and r/2
/// measured over the image could not tell p there: at 200 phases the noise-corrected Σ δ̄² was
/// 3 % of the raw sum, and the exponent swung between its bounds from one merge to the next.
pub fn radius_bias_per_delta(transport: &super::Transport) -> f32 {
    bias_per_delta(if transport.caustics { 1.0 } else { 2.0 })
}

/// `1 / (π r² N)`: what a map's gathered sums are multiplied by once `tested` light paths of
/// the phase queried it (`None` when none did: the phase's gathered part is then unknown).
#[inline]
pub fn gather_normalisation(radius: f32, tested: u64) -> Option<f32> {
    (tested > 0).then(|| 1.0 / (std::f32::consts::PI * radius * radius * tested as f32))
}

/// An initial gather radius from the pixel footprint: camera rays through a grid of pixel
/// centres follow delta bounces (and lobes too narrow to gather on) to their first vertex that
/// gathers; the footprint there is the
/// distance travelled times the pixel angle, widened by 1/√cos on slanted surfaces. Returns
/// `scale` times the median footprint (or 1/1000 of the scene radius if nothing is diffuse).
pub fn initial_radius(world: &World, scale: f32) -> f32 {
    let cam = &world.camera;
    let mut footprints = Vec::with_capacity(64 * 64);
    let wl = Wavelengths::fixed([550.0; 4]);
    for j in 0..64 {
        for i in 0..64 {
            let px = ((i as f32 + 0.5) / 64.0 * cam.width as f32) as u32;
            let py = ((j as f32 + 0.5) / 64.0 * cam.height as f32) as u32;
            let (mut o, mut d) =
                cam.generate_ray(px.min(cam.width - 1), py.min(cam.height - 1), [0.5, 0.5]);
            let mut travelled = 0.0f32;
            let mut rng = Rng::new(i as u64, j as u64);
            for _ in 0..16 {
                let Some(hit) = world.intersect(o, d, f32::INFINITY) else {
                    break;
                };
                travelled += hit.t;
                let mat = world.material(hit.material);
                if mat.gathers() {
                    let cos = d.dot(hit.geo.ns).abs().max(0.05);
                    footprints.push(cam.footprint(travelled) / cos.sqrt());
                    break;
                }
                let mut w = wl;
                let Some(s) = mat.sample(
                    -d,
                    &hit.geo,
                    &mut w,
                    rng.next_f32(),
                    rng.next_2d(),
                    TransportMode::Radiance,
                ) else {
                    break;
                };
                o = world.spawn_origin(&hit, s.wi);
                d = s.wi;
            }
        }
    }
    if footprints.is_empty() {
        return world.radius() * 1e-3;
    }
    let mid = footprints.len() / 2;
    let (_, median, _) = footprints.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
    scale * *median
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn radius_schedule_shrinks_as_knaus_zwicker() {
        let s = RadiusSchedule {
            initial: 2.0,
            alpha: 2.0 / 3.0,
        };
        assert_eq!(s.radius(1), 2.0);
        let r2 = s.radius(2);
        assert!((r2 * r2 - 4.0 * (1.0 + 2.0 / 3.0) / 2.0).abs() < 1e-5);
        // r²ₖ ∝ k^(α−1) asymptotically: the ratio at 1000 vs 8000 is 8^(−1/3) = 1/2.
        let ratio = (s.radius(8000) / s.radius(1000)).powi(2);
        assert!((ratio - 0.5).abs() < 1e-3, "{ratio}");
    }

    #[test]
    fn phases_share_wavelengths_by_seed_and_phase_pair_only() {
        let emission = EmissionSelection::from_weights(&[1.0]).unwrap();
        let a = PhaseParams::new(7, 3, 1.0, 1, 64, &emission);
        let b = PhaseParams::new(7, 3, 2.0, 4, 8, &emission);
        let pair = PhaseParams::new(7, 4, 1.0, 1, 64, &emission);
        let c = PhaseParams::new(7, 5, 1.0, 1, 64, &emission);
        assert_eq!(a.wavelengths, b.wavelengths);
        assert_eq!(a.wavelengths, pair.wavelengths, "phases 3 and 4 are a pair");
        assert_ne!(a.wavelengths, c.wavelengths);
    }

    #[test]
    fn delta_chains_follow_how_much_more_the_delta_part_varies_than_the_rest() {
        let moments = |ys: &[f32]| {
            let mut m = Moments::default();
            for &y in ys {
                m.add(y);
            }
            m
        };
        // A block's tally: camera paths' samples of the delta part, chains' samples, rests.
        let tally = |camera: &[f32], chain: &[f32], rests: &[f32]| DeltaTally {
            camera: moments(camera),
            chain: moments(chain),
            rest: moments(rests),
            ..Default::default()
        };
        assert_eq!(DeltaTally::default().chains(), DELTA_CHAINS_WARM_UP);
        // Never varied in any camera path (no emitter image, or a steady one): no chains.
        let rest = [1.0, 2.0, 3.0];
        assert_eq!(tally(&[0.0; 50], &[], &rest).chains(), 0);
        assert_eq!(tally(&[5.0; 50], &[3.0, 7.0], &rest).chains(), 0);
        // Rest variance 1 (values 1, 2, 3); chains' samples with σ ≈ 2.5: K = ⌈σ/√V⌉ = 3.
        let ys: Vec<f32> = (0..200)
            .map(|i| if i % 2 == 0 { 0.0 } else { 5.0 })
            .collect();
        let t = tally(&ys, &ys, &rest);
        assert!((t.chain.variance().sqrt() - 2.5).abs() < 0.02);
        assert_eq!(t.chains(), 3);
        // No chain has run yet: the camera paths' spread stands in for a chain's.
        assert_eq!(tally(&ys, &[], &rest).chains(), 3);
        // A rare bright image (1 sample in 100 at 1000) against a quiet rest: the cap.
        let rare: Vec<f32> = (0..400)
            .map(|i| if i % 100 == 7 { 1000.0 } else { 0.0 })
            .collect();
        assert_eq!(
            tally(&rare, &rare, &[1.0, 1.1, 0.9]).chains(),
            DELTA_CHAIN_SAMPLES
        );
        // A noisy rest asks for fewer.
        let noisy = [0.0, 300.0, 0.0, 300.0];
        assert!(tally(&rare, &rare, &noisy).chains() < DELTA_CHAIN_SAMPLES);
        // Chains that hardly vary within their pixels (they follow both lobes) are not worth
        // their rays against the rest's noise unless the camera paths' one-lobe samples vary
        // more than the rest does: then one chain carries the part instead.
        let mut steady = tally(&ys, &ys, &rest);
        steady.within_sq = 0.01 * 100.0;
        steady.within_dof = 100.0;
        assert_eq!(steady.chains(), 1);
        steady.camera = moments(&[0.0, 0.5, 1.0, 0.5]);
        assert_eq!(steady.chains(), 0);
        steady.camera = moments(&ys);
        steady.within_dof = WITHIN_MIN_DOF / 2.0;
        assert_eq!(steady.chains(), 3, "too little spread within pixels yet");
        // A merged tally is the tally of all samples.
        let mut a = tally(&ys[..100], &ys[..50], &rest[..1]);
        a.merge(&tally(&ys[100..], &ys[50..], &rest[1..]));
        assert_eq!(a, tally(&ys, &ys, &rest));
    }
}
