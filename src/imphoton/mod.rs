//! The imphoton map as a data structure: camera-path end points ("imphotons") stored in a
//! uniform hash grid that light paths query by radius. It traces nothing.
//!
//! An imphoton is where a camera path first reached a surface that gathers (diffuse, or glossy
//! and rough enough). On a Lambertian surface it keeps the camera-side weight `β·f`
//! (throughput times ρ/π per wavelength: `f` does not depend on the light's direction), the
//! geometric and shading normals turned towards the camera, and its pixel. On any other
//! surface (glossy, rough metal) it keeps `β` and what evaluating the BSDF at gather time
//! needs, as pbrt-v4's `VisiblePoint` keeps {p, wo, bsdf, β}: the outgoing direction, the
//! material and the texture coordinates (the frame is its two normals; the lobes are
//! isotropic). A light path vertex `y` with throughput `β_L` arriving from `wi` adds
//! `β·f(wo, wi)·β_L` to the pixel of every compatible imphoton within radius `r`; the caller
//! divides by `π r² N_L` later.
//!
//! Near the edges of its surface an imphoton's disc is clipped to the part on its surface
//! (`world::ClipRegion`: up to two lines, and a shrunk radius where a third edge comes
//! nearer): light vertices beyond do not count, and the imphoton's weight carries `π r² / A`,
//! A the region's area, so the estimate stays unbiased for locally uniform irradiance
//! instead of darkening a band of width r along every edge.
//!
//! Building is a parallel counting sort the threads of a group run together between
//! barriers: [`ImphotonMap::count`] (each thread its own imphotons), one
//! [`ImphotonMap::prefix_sum`], then [`ImphotonMap::scatter`]. Records live in atomics so
//! threads can write disjoint slots without locks or `unsafe`; relaxed loads and stores are
//! plain moves. Memory: 64 bytes per record (16 of them read only for an imphoton clipped
//! twice) plus 4 bytes per hash bucket (≤ 2 per record),
//! and 12 bytes more per record in a map built for glossy imphotons
//! ([`ImphotonMap::with_glossy`]; a scene without them does not pay for it).

use crate::util::{Vec3, grid_cell_hash};
pub use crate::world::clipped_disc_area;
use crate::world::{CLIP_LATTICE, ClipLine, ClipRegion};
use std::sync::atomic::{AtomicU32, Ordering::Relaxed};

/// Imphotons whose facing geometric normals differ by more than this (cosine) from the
/// querying surface's do not gather: they lie on another surface (a corner, the far side of a
/// thin wall) whose irradiance differs. The same test decides where surfaces end.
pub use crate::world::NORMAL_COMPATIBILITY;

/// Flag bit (in the pixel word) of an imphoton whose camera path dropped its secondary
/// wavelengths at a dispersive interface.
pub const SECONDARY_TERMINATED: u32 = 1 << 31;

/// One stored camera-path end point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Imphoton {
    pub position: Vec3,
    /// Unit geometric normal on the camera's side of the surface.
    pub normal: Vec3,
    /// Unit shading normal on the camera's side.
    pub shading_normal: Vec3,
    /// Pixel index, possibly or-ed with [`SECONDARY_TERMINATED`].
    pub pixel_and_flags: u32,
    /// Camera throughput times BSDF value, per wavelength of the phase (times the clipped
    /// disc's area gain `π r² / A` when clipped).
    pub weight: [f32; 4],
    /// The part of its disc on its surface (radius ≤ the map's).
    pub clip: ClipRegion,
    /// For an imphoton on a non-Lambertian surface (its weight is `β` alone): what evaluating
    /// its BSDF at gather time needs.
    pub glossy: Option<GlossyRecord>,
}

/// What an imphoton on a glossy surface keeps to evaluate `f(wo, wi)` at gather time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GlossyRecord {
    /// Unit direction towards the camera side (the path's outgoing direction).
    pub wo: Vec3,
    /// Index of the material in the world.
    pub material: u32,
    /// Texture coordinates of the point.
    pub uv: [f32; 2],
}

/// Flag bit (in the pixel word) of an imphoton whose BSDF is evaluated at gather time.
const GLOSSY: u32 = 1 << 30;
const PIXEL_MASK: u32 = !(SECONDARY_TERMINATED | GLOSSY | CLIPPED_TWICE);

/// Texture coordinates into 2×16 bits: the fraction in [0, 1) (textures repeat), ≈ 1.5e-5.
#[inline]
fn uv_encode(uv: [f32; 2]) -> u32 {
    let q = |v: f32| {
        let f = if v.is_finite() { v - v.floor() } else { 0.0 };
        ((f * 65536.0) as u32).min(65535)
    };
    q(uv[0]) | (q(uv[1]) << 16)
}

#[inline]
fn uv_decode(bits: u32) -> [f32; 2] {
    [
        ((bits & 0xFFFF) as f32 + 0.5) / 65536.0,
        ((bits >> 16) as f32 + 0.5) / 65536.0,
    ]
}

/// Flag bit (in the pixel word) of an imphoton whose region has two lines: its second line,
/// radius and areas are in its [`ClipRecord`].
const CLIPPED_TWICE: u32 = 1 << 29;

impl Imphoton {
    #[inline]
    pub fn pixel(&self) -> u32 {
        self.pixel_and_flags & PIXEL_MASK
    }
}

/// Packs a unit vector into 2×16 bits (octahedral mapping; ≈ 1e-4 rad error).
#[inline]
pub fn oct_encode(n: Vec3) -> u32 {
    let l1 = n.x.abs() + n.y.abs() + n.z.abs();
    let (mut x, mut y) = (n.x / l1, n.y / l1);
    if n.z < 0.0 {
        let (ox, oy) = (x, y);
        x = (1.0 - oy.abs()) * ox.signum();
        y = (1.0 - ox.abs()) * oy.signum();
    }
    let q = |v: f32| (((v.clamp(-1.0, 1.0) * 0.5 + 0.5) * 65535.0).round() as u32) & 0xFFFF;
    q(x) | (q(y) << 16)
}

#[inline]
pub fn oct_decode(bits: u32) -> Vec3 {
    let x = (bits & 0xFFFF) as f32 / 65535.0 * 2.0 - 1.0;
    let y = (bits >> 16) as f32 / 65535.0 * 2.0 - 1.0;
    let z = 1.0 - x.abs() - y.abs();
    let t = (-z).max(0.0);
    let x = x + if x >= 0.0 { -t } else { t };
    let y = y + if y >= 0.0 { -t } else { t };
    Vec3::new(x, y, z).normalize()
}

/// What a query scans for every candidate in its buckets: position and geometric normal
/// (octahedral), so the distance and surface tests touch 16 bytes, four records to a cache
/// line, and the rest is read only for the few that pass.
#[repr(C, align(16))]
struct ScanRecord([AtomicU32; 4]);

/// The rest of a record: shading normal (octahedral), pixel, weight 4, the first clip line's
/// direction (octahedral) and distance; aligned so that one record is one half of a cache line.
#[repr(C, align(32))]
struct PayloadRecord([AtomicU32; 8]);

/// The clip side of a record, for an imphoton clipped twice: second line's direction
/// (octahedral), its distance and the region's radius as 16-bit fractions of the map's
/// radius ([`CLIP_LATTICE`]), the region's area and its inner share (area over twice the
/// area at radius/√2).
#[repr(C, align(16))]
struct ClipRecord([AtomicU32; 4]);

/// The glossy side of a record: outgoing direction (octahedral), material, texture
/// coordinates ([`uv_encode`]).
struct GlossyPayload([AtomicU32; 3]);

/// What a query finds in one compatible imphoton within the radius.
#[derive(Clone, Copy, Debug)]
pub struct Visit {
    /// Pixel index, possibly or-ed with [`SECONDARY_TERMINATED`].
    pub pixel_and_flags: u32,
    /// The imphoton's weight (`β·f`, or `β` for a glossy one; times its clipped disc's area
    /// gain).
    pub weight: [f32; 4],
    /// The imphoton's geometric and shading normals (on the camera's side).
    pub normal: Vec3,
    pub shading_normal: Vec3,
    /// For a glossy imphoton, what evaluating its BSDF needs.
    pub glossy: Option<GlossyRecord>,
    /// Share of the gather at the inner radius r/√2 (0 outside it; the clipped discs' area
    /// ratio inside), for the radius-bias estimate.
    pub inner: f32,
    /// Area of the imphoton's (clipped) disc.
    pub area: f32,
}

/// A hash grid of imphotons with a fixed capacity, rebuilt every phase.
pub struct ImphotonMap {
    positions: Vec<ScanRecord>,
    payload: Vec<PayloadRecord>,
    clips: Vec<ClipRecord>,
    /// One per record in a map built for glossy imphotons, else empty.
    glossy: Vec<GlossyPayload>,
    /// `starts[h]..starts[h+1]` are the records of bucket `h` once built.
    starts: Vec<AtomicU32>,
    bucket_mask: u32,
    len: AtomicU32,
    /// Grid cell edge (2r) and squared radius of the current build, as f32 bits.
    cell_bits: AtomicU32,
    radius2_bits: AtomicU32,
}

impl ImphotonMap {
    /// A map for up to `capacity` Lambertian imphotons per phase (glossy ones are dropped).
    pub fn new(capacity: usize) -> Self {
        Self::build(capacity, false)
    }

    /// A map for up to `capacity` imphotons per phase, glossy ones among them.
    pub fn with_glossy(capacity: usize) -> Self {
        Self::build(capacity, true)
    }

    fn build(capacity: usize, glossy: bool) -> Self {
        let capacity = capacity.max(1);
        let buckets = capacity.next_power_of_two().max(16);
        Self {
            positions: (0..capacity)
                .map(|_| ScanRecord(std::array::from_fn(|_| AtomicU32::new(0))))
                .collect(),
            payload: (0..capacity)
                .map(|_| PayloadRecord(std::array::from_fn(|_| AtomicU32::new(0))))
                .collect(),
            clips: (0..capacity)
                .map(|_| ClipRecord(std::array::from_fn(|_| AtomicU32::new(0))))
                .collect(),
            glossy: (0..if glossy { capacity } else { 0 })
                .map(|_| GlossyPayload(std::array::from_fn(|_| AtomicU32::new(0))))
                .collect(),
            starts: (0..=buckets).map(|_| AtomicU32::new(0)).collect(),
            bucket_mask: (buckets - 1) as u32,
            len: AtomicU32::new(0),
            cell_bits: AtomicU32::new(1.0f32.to_bits()),
            radius2_bits: AtomicU32::new(0),
        }
    }

    pub fn capacity(&self) -> usize {
        self.positions.len()
    }

    pub fn len(&self) -> usize {
        self.len.load(Relaxed) as usize
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn radius(&self) -> f32 {
        f32::from_bits(self.radius2_bits.load(Relaxed)).sqrt()
    }

    /// Bytes of storage per record at full capacity.
    pub fn bytes_per_imphoton(&self) -> f64 {
        let records = self.positions.len();
        let record = size_of::<ScanRecord>() + size_of::<PayloadRecord>() + size_of::<ClipRecord>();
        (records * record + self.glossy.len() * size_of::<GlossyPayload>() + self.starts.len() * 4)
            as f64
            / records as f64
    }

    /// Bucket-table slice `part` of `parts`, for threads clearing it in parallel.
    pub fn clear_part(&self, part: usize, parts: usize) {
        let n = self.starts.len();
        let (lo, hi) = (n * part / parts, n * (part + 1) / parts);
        for s in &self.starts[lo..hi] {
            s.store(0, Relaxed);
        }
    }

    /// Sets the query radius of the next build. Call once (one thread) before [`Self::count`].
    pub fn set_radius(&self, radius: f32) {
        self.cell_bits.store((2.0 * radius).to_bits(), Relaxed);
        self.radius2_bits
            .store((radius * radius).to_bits(), Relaxed);
    }

    #[inline]
    fn cell_size(&self) -> f32 {
        f32::from_bits(self.cell_bits.load(Relaxed))
    }

    #[inline]
    fn bucket(&self, cx: i32, cy: i32, cz: i32) -> u32 {
        grid_cell_hash(cx, cy, cz) & self.bucket_mask
    }

    #[inline]
    fn bucket_of(&self, p: Vec3, inv_cell: f32) -> u32 {
        let c = (p * inv_cell).floor();
        self.bucket(c.x as i32, c.y as i32, c.z as i32)
    }

    /// Build step 1, run by every thread for its own imphotons (after the table is cleared).
    pub fn count(&self, local: &[Imphoton]) {
        let inv = 1.0 / self.cell_size();
        for imp in local {
            self.starts[self.bucket_of(imp.position, inv) as usize + 1].fetch_add(1, Relaxed);
        }
    }

    /// Build step 2, run by one thread: exclusive prefix sum over bucket counts. Returns the
    /// number of records; fails if they exceed the capacity.
    pub fn prefix_sum(&self) -> Result<usize, usize> {
        let mut total = 0u32;
        for s in &self.starts {
            total += s.load(Relaxed);
            s.store(total, Relaxed);
        }
        // starts[h] now holds the end of bucket h-1 = the start of bucket h.
        self.len
            .store(total.min(self.positions.len() as u32), Relaxed);
        if total as usize > self.positions.len() {
            Err(total as usize)
        } else {
            Ok(total as usize)
        }
    }

    /// Build step 3, run by every thread for its own imphotons: writes them into their slots.
    /// Afterwards `starts[h]` is the end of bucket h (the start of h + 1).
    pub fn scatter(&self, local: &[Imphoton]) {
        let inv = 1.0 / self.cell_size();
        let radius = self.radius();
        for imp in local {
            let b = self.bucket_of(imp.position, inv) as usize;
            let slot = self.starts[b].fetch_add(1, Relaxed) as usize;
            let (Some(pos), Some(rec), Some(side)) = (
                self.positions.get(slot),
                self.payload.get(slot),
                self.clips.get(slot),
            ) else {
                continue;
            };
            let scanned = [
                imp.position.x.to_bits(),
                imp.position.y.to_bits(),
                imp.position.z.to_bits(),
                oct_encode(imp.normal),
            ];
            for (w, v) in pos.0.iter().zip(scanned) {
                w.store(v, Relaxed);
            }
            let mut pixel_and_flags = imp.pixel_and_flags & !GLOSSY;
            if let Some(g) = &imp.glossy {
                let Some(side) = self.glossy.get(slot) else {
                    // A map without glossy storage cannot hold this imphoton; an empty weight
                    // keeps the slot harmless.
                    for w in &rec.0 {
                        w.store(0, Relaxed);
                    }
                    rec.0[1].store(imp.pixel_and_flags & !GLOSSY, Relaxed);
                    continue;
                };
                pixel_and_flags |= GLOSSY;
                for (w, v) in side
                    .0
                    .iter()
                    .zip([oct_encode(g.wo), g.material, uv_encode(g.uv)])
                {
                    w.store(v, Relaxed);
                }
            }
            let [first, second] = imp.clip.lines;
            if second != ClipLine::NONE {
                pixel_and_flags |= CLIPPED_TWICE;
                let lattice =
                    |v: f32| ((v / radius * CLIP_LATTICE).round() as u32).min(CLIP_LATTICE as u32);
                let clip = &imp.clip;
                for (w, v) in side.0.iter().zip([
                    oct_encode(second.outward),
                    lattice(second.distance) | (lattice(clip.radius) << 16),
                    clip.area.to_bits(),
                    (clip.area / (2.0 * clip.inner_area)).to_bits(),
                ]) {
                    w.store(v, Relaxed);
                }
            }
            let words = [
                oct_encode(imp.shading_normal),
                pixel_and_flags,
                imp.weight[0].to_bits(),
                imp.weight[1].to_bits(),
                imp.weight[2].to_bits(),
                imp.weight[3].to_bits(),
                oct_encode(first.outward),
                first.distance.to_bits(),
            ];
            for (w, v) in rec.0.iter().zip(words) {
                w.store(v, Relaxed);
            }
        }
    }

    #[inline]
    fn bucket_range(&self, b: u32) -> (usize, usize) {
        let end = self.starts[b as usize].load(Relaxed) as usize;
        let start = if b == 0 {
            0
        } else {
            self.starts[b as usize - 1].load(Relaxed) as usize
        };
        (start, end.min(self.positions.len()))
    }

    /// Visits every imphoton within the radius of `y` whose surface agrees with the querying
    /// one (`normal`: the geometric normal at `y` turned towards the incoming light `wi`) and
    /// which the light can reach (`wi` above its shading hemisphere), on the imphoton's side of
    /// its clip region. Calls `visit` with each ([`Visit`]). Returns how many it visited.
    #[inline]
    pub fn gather(&self, y: Vec3, normal: Vec3, wi: Vec3, mut visit: impl FnMut(Visit)) -> u32 {
        let r2 = f32::from_bits(self.radius2_bits.load(Relaxed));
        let cell = self.cell_size();
        let r = r2.sqrt();
        let inv = 1.0 / cell;
        let lo = ((y - Vec3::splat(r)) * inv).floor();
        let hi = ((y + Vec3::splat(r)) * inv).floor();
        // The cells the query's cube overlaps: two per axis (a cell is 2r), three where
        // rounding puts an end on a boundary. Two cells may share a bucket; visiting it twice
        // would count twice.
        let mut buckets = [u32::MAX; 27];
        let mut n_buckets = 0;
        for cz in lo.z as i32..=hi.z as i32 {
            for cy in lo.y as i32..=hi.y as i32 {
                for cx in lo.x as i32..=hi.x as i32 {
                    let b = self.bucket(cx, cy, cz);
                    if n_buckets < buckets.len() && !buckets[..n_buckets].contains(&b) {
                        buckets[n_buckets] = b;
                        n_buckets += 1;
                    }
                }
            }
        }
        let mut found = 0;
        for &b in &buckets[..n_buckets] {
            let (start, end) = self.bucket_range(b);
            for (k, scan) in self.positions[start..end].iter().enumerate() {
                let pos = &scan.0;
                let p = Vec3::new(
                    f32::from_bits(pos[0].load(Relaxed)),
                    f32::from_bits(pos[1].load(Relaxed)),
                    f32::from_bits(pos[2].load(Relaxed)),
                );
                let d2 = (p - y).length_squared();
                if d2 >= r2 {
                    continue;
                }
                let n = oct_decode(pos[3].load(Relaxed));
                if n.dot(normal) < NORMAL_COMPATIBILITY || wi.dot(n) <= 0.0 {
                    continue;
                }
                let rec = &self.payload[start + k].0;
                let shading_normal = oct_decode(rec[0].load(Relaxed));
                if wi.dot(shading_normal) <= 0.0 {
                    continue;
                }
                let word = rec[1].load(Relaxed);
                let offset = y - p;
                // Decoded only where it cuts: most imphotons are far from edges.
                let first_distance = f32::from_bits(rec[7].load(Relaxed));
                let first = || ClipLine {
                    outward: oct_decode(rec[6].load(Relaxed)),
                    distance: first_distance,
                };
                let (area, inner) = if word & CLIPPED_TWICE == 0 {
                    let clipped = first_distance < r;
                    if clipped && !first().keeps(offset) {
                        continue;
                    }
                    let area = if clipped {
                        clipped_disc_area(r, first_distance)
                    } else {
                        std::f32::consts::PI * r2
                    };
                    let inner = if 2.0 * d2 >= r2 {
                        0.0
                    } else if clipped {
                        area / (2.0
                            * clipped_disc_area(
                                r * std::f32::consts::FRAC_1_SQRT_2,
                                first_distance,
                            ))
                    } else {
                        1.0
                    };
                    (area, inner)
                } else {
                    let side = &self.clips[start + k].0;
                    let lengths = side[1].load(Relaxed);
                    let step = r / CLIP_LATTICE;
                    let radius = (lengths >> 16) as f32 * step;
                    let second = ClipLine {
                        outward: oct_decode(side[0].load(Relaxed)),
                        distance: (lengths & 0xFFFF) as f32 * step,
                    };
                    if d2 >= radius * radius || !first().keeps(offset) || !second.keeps(offset) {
                        continue;
                    }
                    let inner = if 2.0 * d2 >= radius * radius {
                        0.0
                    } else {
                        f32::from_bits(side[3].load(Relaxed))
                    };
                    (f32::from_bits(side[2].load(Relaxed)), inner)
                };
                let weight = [2, 3, 4, 5].map(|k| f32::from_bits(rec[k].load(Relaxed)));
                let glossy = if word & GLOSSY != 0 {
                    self.glossy.get(start + k).map(|side| GlossyRecord {
                        wo: oct_decode(side.0[0].load(Relaxed)),
                        material: side.0[1].load(Relaxed),
                        uv: uv_decode(side.0[2].load(Relaxed)),
                    })
                } else {
                    None
                };
                visit(Visit {
                    pixel_and_flags: word & !(GLOSSY | CLIPPED_TWICE),
                    weight,
                    normal: n,
                    shading_normal,
                    glossy,
                    inner,
                    area,
                });
                found += 1;
            }
        }
        found
    }
}

#[cfg(test)]
mod tests;
