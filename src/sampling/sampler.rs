//! Where a path's random numbers come from: dimension slots allocated by role and vertex, the
//! [`Sampler`] the integrator draws through, and its two kinds — Owen-scrambled Sobol with
//! independent padding past the first vertices, and independent (PCG) numbers throughout.
//!
//! A path's sample `index` is a global sequence number — the phase number of the imphoton
//! method, the sample number of the path tracer — and its scrambling `key` depends on the
//! render and the pixel (or light path slot) only, so phases split over groups, processes,
//! ranks and resumed runs still form one sequence per pixel. (DESIGN.md §1 speaks of
//! jittered positions inside the pixel; issue 18 replaces the jitter by this sequence.)

use super::sobol::{fraction_to_f32, scrambled_sobol_1d_bits, scrambled_sobol_2d_bits};
use crate::util::Rng;

/// The SplitMix64 finaliser: one key per slot from the path's key.
#[inline]
fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Which sequence a render draws its path samples from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum SamplerKind {
    /// Owen-scrambled Sobol points for the first vertices, independent numbers past them.
    #[default]
    Sobol,
    /// Independent PCG numbers for every draw (the renderer before issue 18).
    Independent,
}

impl SamplerKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::Sobol => "sobol",
            Self::Independent => "independent",
        }
    }
}

/// What a draw is for. Roles of the path's start have one slot each; the others one slot per
/// vertex (surface hit) of the path.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Role {
    /// The camera ray's position inside its pixel (2D).
    PixelPosition,
    /// The path tracer's hero wavelength (1D; the imphoton method's are per phase).
    Wavelength,
    /// A light path's emission group and emitter (1D).
    EmitterChoice,
    /// A light path's point on its emitter (2D).
    EmitterPoint,
    /// A light path's direction leaving its emitter (2D).
    EmitterDirection,
    /// Next-event estimation: which emitter (1D).
    LightChoice,
    /// Next-event estimation: the point on it (2D).
    LightPoint,
    /// BSDF sampling: which lobe, reflection or transmission (1D).
    BsdfComponent,
    /// BSDF sampling: the direction within the lobe (2D).
    BsdfDirection,
    /// Russian roulette (1D).
    Roulette,
}

const START_ROLES: u32 = 5;
const VERTEX_ROLES: u32 = 5;

/// Vertices whose draws come from the Sobol sequence; past them, independent padding (the
/// first bounces are where stratification pays: direct light and the first indirect one).
pub const SOBOL_VERTICES: u32 = 4;

/// The dimension slot of `role` at `vertex` (0 = the path's first surface hit), or `None`
/// where the Sobol sampler pads with independent numbers.
#[inline]
pub fn dimension_slot(role: Role, vertex: u32) -> Option<u32> {
    let start = match role {
        Role::PixelPosition => Some(0),
        Role::Wavelength => Some(1),
        Role::EmitterChoice => Some(2),
        Role::EmitterPoint => Some(3),
        Role::EmitterDirection => Some(4),
        _ => None,
    };
    if let Some(slot) = start {
        return Some(slot);
    }
    if vertex >= SOBOL_VERTICES {
        return None;
    }
    let offset = match role {
        Role::LightChoice => 0,
        Role::LightPoint => 1,
        Role::BsdfComponent => 2,
        Role::BsdfDirection => 3,
        _ => 4,
    };
    Some(START_ROLES + VERTEX_ROLES * vertex + offset)
}

/// The source of a path's random numbers. The integrator names the role of each draw and
/// calls [`Sampler::next_vertex`] when the path moves on to its next surface hit.
pub trait Sampler {
    fn next_vertex(&mut self);
    fn get_1d(&mut self, role: Role) -> f32;
    fn get_2d(&mut self, role: Role) -> [f32; 2];
}

/// A plain stream serves every role with its next numbers (for deterministic probes that
/// need no stratification).
impl Sampler for Rng {
    #[inline]
    fn next_vertex(&mut self) {}

    #[inline]
    fn get_1d(&mut self, _: Role) -> f32 {
        self.next_f32()
    }

    #[inline]
    fn get_2d(&mut self, _: Role) -> [f32; 2] {
        self.next_2d()
    }
}

/// The renderer's sampler: one path, either kind, no allocation.
#[derive(Clone, Debug)]
pub struct PathSampler {
    kind: SamplerKind,
    /// Position in the pixel's sequence (wraps after 2³² samples of one pixel).
    index: u32,
    key: u64,
    vertex: u32,
    padding: Rng,
}

impl PathSampler {
    /// Sample `index` of the sequence scrambled by `key` (render and pixel, or light path
    /// slot); `padding` keys the independent stream (all draws of `Independent`, the vertices
    /// past [`SOBOL_VERTICES`] of `Sobol`).
    #[inline]
    pub fn new(kind: SamplerKind, key: u64, index: u64, padding: Rng) -> Self {
        Self {
            kind,
            index: index as u32,
            key,
            vertex: 0,
            padding,
        }
    }

    /// The scramble key of `role`'s slot at the current vertex, or `None` for padding.
    #[inline]
    fn slot_key(&self, role: Role) -> Option<u64> {
        match self.kind {
            SamplerKind::Sobol => dimension_slot(role, self.vertex).map(|slot| {
                mix64(self.key ^ (slot as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15))
            }),
            SamplerKind::Independent => None,
        }
    }
}

impl Sampler for PathSampler {
    #[inline]
    fn next_vertex(&mut self) {
        self.vertex += 1;
    }

    #[inline]
    fn get_1d(&mut self, role: Role) -> f32 {
        match self.slot_key(role) {
            Some(key) => fraction_to_f32(scrambled_sobol_1d_bits(self.index, key)),
            None => self.padding.next_f32(),
        }
    }

    #[inline]
    fn get_2d(&mut self, role: Role) -> [f32; 2] {
        match self.slot_key(role) {
            Some(key) => scrambled_sobol_2d_bits(self.index, key).map(fraction_to_f32),
            None => self.padding.next_2d(),
        }
    }
}

/// One draw as a [`RecordingSampler`] saw it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Draw {
    pub role: Role,
    pub vertex: u32,
    pub slot: Option<u32>,
    pub dims: u8,
}

/// A sampler that passes draws through to another and records each (role, vertex, slot):
/// a test tool for checking that no dimension serves two roles (it allocates per draw).
#[derive(Clone, Debug)]
pub struct RecordingSampler<S> {
    pub inner: S,
    pub draws: Vec<Draw>,
    vertex: u32,
}

impl<S> RecordingSampler<S> {
    pub fn new(inner: S) -> Self {
        Self {
            inner,
            draws: Vec::new(),
            vertex: 0,
        }
    }
}

impl<S: Sampler> RecordingSampler<S> {
    fn record(&mut self, role: Role, dims: u8) {
        self.draws.push(Draw {
            role,
            vertex: self.vertex,
            slot: dimension_slot(role, self.vertex),
            dims,
        });
    }
}

impl<S: Sampler> Sampler for RecordingSampler<S> {
    fn next_vertex(&mut self) {
        self.vertex += 1;
        self.inner.next_vertex();
    }

    fn get_1d(&mut self, role: Role) -> f32 {
        self.record(role, 1);
        self.inner.get_1d(role)
    }

    fn get_2d(&mut self, role: Role) -> [f32; 2] {
        self.record(role, 2);
        self.inner.get_2d(role)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::util::hash_u64s;

    const ROLES: [Role; 10] = [
        Role::PixelPosition,
        Role::Wavelength,
        Role::EmitterChoice,
        Role::EmitterPoint,
        Role::EmitterDirection,
        Role::LightChoice,
        Role::LightPoint,
        Role::BsdfComponent,
        Role::BsdfDirection,
        Role::Roulette,
    ];

    #[test]
    fn dimension_slots_are_distinct_across_roles_and_vertices() {
        let mut owner = std::collections::HashMap::new();
        for vertex in 0..SOBOL_VERTICES + 3 {
            for role in ROLES {
                let Some(slot) = dimension_slot(role, vertex) else {
                    assert!(vertex >= SOBOL_VERTICES);
                    continue;
                };
                let start_role = (role as u32) < START_ROLES;
                let key = (role, if start_role { 0 } else { vertex });
                let previous = owner.insert(slot, key);
                assert!(previous.is_none() || previous == Some(key), "slot {slot}");
            }
        }
    }

    #[test]
    fn independent_kind_reproduces_the_plain_stream() {
        let mut plain = Rng::keyed(&[4, 5, 6]);
        let mut s = PathSampler::new(SamplerKind::Independent, 99, 3, Rng::keyed(&[4, 5, 6]));
        assert_eq!(s.get_2d(Role::PixelPosition), plain.next_2d());
        s.next_vertex();
        assert_eq!(s.get_1d(Role::Roulette), plain.next_f32());
    }

    #[test]
    fn sobol_pixel_positions_of_one_pixel_stratify_its_area() {
        // 64 consecutive samples from an aligned start: one in each of the 8×8 cells.
        let mut seen = [false; 64];
        for i in 128..192 {
            let mut s = PathSampler::new(SamplerKind::Sobol, 0xC0FFEE, i, Rng::new(1, 1));
            let [x, y] = s.get_2d(Role::PixelPosition);
            let cell = (x * 8.0) as usize * 8 + (y * 8.0) as usize;
            assert!(!std::mem::replace(&mut seen[cell], true));
        }
    }

    #[test]
    fn sobol_means_are_unbiased_over_keys() {
        // Each scrambled point is uniform over the keys: the mean of one draw over 4096 keys
        // has standard error √(1/12/4096); allow 5σ, per role and vertex.
        let n = 4096u64;
        for vertex in [0u32, 2, SOBOL_VERTICES] {
            for role in ROLES {
                let mut sum = 0.0f64;
                for k in 0..n {
                    let mut s =
                        PathSampler::new(SamplerKind::Sobol, hash_u64s(&[k]), 5, Rng::new(k, 3));
                    for _ in 0..vertex {
                        s.next_vertex();
                    }
                    sum += s.get_1d(role) as f64;
                }
                let mean = sum / n as f64;
                let bound = 5.0 * (1.0 / 12.0 / n as f64).sqrt();
                assert!((mean - 0.5).abs() < bound, "{role:?} at {vertex}: {mean}");
            }
        }
    }
}
