//! Where diffuse surfaces end: per triangle, the segments beyond which no diffuse surface
//! with a compatible normal continues, and a grid of them by position, so that a density
//! estimate around a point near them can clip its disc to its surface ([`ClipRegion`]).
//!
//! A gather disc that overhangs the edge of its surface (a room's corner, a block's rim, the
//! line where a block stands on the floor) finds no light vertices on the overhanging part
//! and darkens a band of width r along every edge. Two kinds of segment bound a diffuse
//! triangle's surface: its own edges that no compatible neighbour shares (matched by
//! position, so meshes need not share vertex indices; a neighbour is compatible if its normal
//! agrees and it is diffuse too — light paths gather nowhere else), and *contacts*, such edges of other, incompatible
//! triangles that lie on it (a block's bottom edges on the floor). Contacts are found by a
//! short probe ray from just inside each boundary edge across it: what it hits within a
//! tolerance, in whose plane the edge lies, is the surface the edge rests on.
//!
//! A disc reaches beyond its own triangle, so the clip asks the [`BoundaryGrid`] for every
//! segment near the point that bounds a surface of compatible normal, whichever triangle
//! lists it. (Until 2026-12-18 the clip took the nearest segment of the point's own triangle
//! only: on an ink dot of two triangles, smaller than the disc, every estimate read dark.)

use super::clip::{ClipLine, ClipRegion};
use crate::accel::Accel;
use crate::util::{Vec3, grid_cell_hash};

/// Two surfaces whose facing normals differ by more than this (cosine) are different
/// surfaces: a gather across them would mix irradiances of different orientation.
pub const NORMAL_COMPATIBILITY: f32 = 0.9;

/// Contact tolerance in canonical units (the scene spans 512–1024): an edge this close to
/// another surface's plane rests on it. The Cornell box's light hangs 0.1 below its ceiling.
const CONTACT_TOLERANCE: f32 = 0.5;

/// Where along a boundary edge the contact probes start (an edge may cross several
/// triangles of the surface it rests on).
const PROBE_POINTS: [f32; 3] = [0.25, 0.5, 0.75];

/// Boundary segments of every triangle, in compressed rows.
#[derive(Clone, Debug, Default)]
pub struct SurfaceBoundaries {
    /// `starts[t]..starts[t + 1]` index the segments of triangle `t`.
    starts: Vec<u32>,
    segments: Vec<[Vec3; 2]>,
}

/// Position bits of an edge's end points, smaller first, so shared edges sort together.
fn edge_key(a: Vec3, b: Vec3) -> [u32; 6] {
    // +0.0 and −0.0 are the same position.
    let bits = |p: Vec3| [p.x, p.y, p.z].map(|v| if v == 0.0 { 0 } else { v.to_bits() });
    let (ka, kb) = (bits(a), bits(b));
    let (lo, hi) = if ka <= kb { (ka, kb) } else { (kb, ka) };
    [lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]]
}

impl SurfaceBoundaries {
    /// Finds the boundary segments of every diffuse triangle (corners, unit normals and
    /// whether it is diffuse, per triangle; `accel` over the same triangles answers the
    /// contact probes). Edges of any triangle may rest on a diffuse one.
    pub fn build(corners: &[[Vec3; 3]], normals: &[Vec3], diffuse: &[bool], accel: &Accel) -> Self {
        let normals_agree = |a: u32, b: u32| {
            normals[a as usize].dot(normals[b as usize]).abs() >= NORMAL_COMPATIBILITY
        };
        let compatible =
            |a: u32, b: u32| diffuse[a as usize] == diffuse[b as usize] && normals_agree(a, b);
        // Edges sorted by their end points: a run of equal keys is one shared edge.
        let mut edges: Vec<([u32; 6], u32, u8)> = Vec::with_capacity(corners.len() * 3);
        for (t, c) in corners.iter().enumerate() {
            for e in 0..3u8 {
                let (a, b) = (c[e as usize], c[(e as usize + 1) % 3]);
                edges.push((edge_key(a, b), t as u32, e));
            }
        }
        edges.sort_unstable();
        // (triangle, segment) pairs, deduplicated at the end.
        let mut found: Vec<(u32, [Vec3; 2])> = Vec::new();
        let mut run_start = 0;
        while run_start < edges.len() {
            let key = edges[run_start].0;
            let run_end = run_start + edges[run_start..].iter().take_while(|e| e.0 == key).count();
            let run = &edges[run_start..run_end];
            for &(_, t, e) in run {
                if run.iter().any(|&(_, u, _)| u != t && compatible(t, u)) {
                    continue;
                }
                let c = corners[t as usize];
                let (a, b) = (c[e as usize], c[(e as usize + 1) % 3]);
                let segment = [a, b];
                if diffuse[t as usize] {
                    found.push((t, segment));
                }
                let n = normals[t as usize];
                let mut across = (b - a).cross(n).normalize_or_zero();
                if across.dot(c[(e as usize + 2) % 3] - a) > 0.0 {
                    across = -across;
                }
                if across == Vec3::ZERO {
                    continue;
                }
                for (k, s) in PROBE_POINTS.iter().enumerate() {
                    let side = if k % 2 == 0 { 1.0 } else { -1.0 };
                    let on_edge = a + (b - a) * *s;
                    let origin = on_edge - across * CONTACT_TOLERANCE
                        + n * (side * 0.01 * CONTACT_TOLERANCE);
                    let Some(hit) = accel.intersect(origin, across, 2.0 * CONTACT_TOLERANCE) else {
                        continue;
                    };
                    let other = hit.prim;
                    // A contact is an edge resting on a surface of another orientation.
                    if other == t || normals_agree(t, other) {
                        continue;
                    }
                    let plane = normals[other as usize];
                    let base = corners[other as usize][0];
                    if diffuse[other as usize]
                        && (on_edge - base).dot(plane).abs() <= CONTACT_TOLERANCE
                    {
                        found.push((other, segment));
                    }
                }
            }
            run_start = run_end;
        }
        let order = |s: &[Vec3; 2]| edge_key(s[0], s[1]);
        found.sort_unstable_by_key(|x| (x.0, order(&x.1)));
        found.dedup_by(|x, y| x.0 == y.0 && order(&x.1) == order(&y.1));
        let mut starts = vec![0u32; corners.len() + 1];
        for &(t, _) in &found {
            starts[t as usize + 1] += 1;
        }
        for i in 1..starts.len() {
            starts[i] += starts[i - 1];
        }
        Self {
            starts,
            segments: found.into_iter().map(|(_, s)| s).collect(),
        }
    }

    /// The boundary segments of triangle `prim`.
    pub fn segments(&self, prim: u32) -> &[[Vec3; 2]] {
        let (lo, hi) = (
            self.starts[prim as usize] as usize,
            self.starts[prim as usize + 1] as usize,
        );
        &self.segments[lo..hi]
    }

    /// Total segments stored (a segment shared by two triangles counts twice).
    pub fn len(&self) -> usize {
        self.segments.len()
    }

    pub fn is_empty(&self) -> bool {
        self.segments.is_empty()
    }

    pub fn memory_bytes(&self) -> usize {
        self.starts.len() * 4 + self.segments.len() * size_of::<[Vec3; 2]>()
    }
}

/// A piece of a boundary segment, no longer than a grid cell, and the unit normal of the
/// surface it bounds.
#[derive(Clone, Copy, Debug)]
struct BoundaryPiece {
    ends: [Vec3; 2],
    surface_normal: Vec3,
}

/// Every boundary segment, cut into pieces and hashed by the grid cells each piece's bounding
/// box overlaps, so that a point finds the boundaries of its whole surface near it: a gather
/// disc reaches over its triangle's neighbours (the other half of an ink dot's square, the
/// next triangles of a tessellated floor), whose edges its own triangle does not list.
#[derive(Clone, Debug)]
pub struct BoundaryGrid {
    cell: f32,
    pieces: Vec<BoundaryPiece>,
    /// `starts[h]..starts[h + 1]` index `entries` (pieces) of bucket `h`.
    starts: Vec<u32>,
    entries: Vec<u32>,
    bucket_mask: u32,
}

/// At most this many pieces beyond one per segment: past it the cells grow (queries then
/// scan more pieces each).
const MAX_EXTRA_PIECES: usize = 1 << 21;

impl BoundaryGrid {
    /// A grid of cell size `cell` (the largest gather radius makes queries scan ≤ 2³ cells)
    /// over the segments of `boundaries`, whose triangles have the unit `normals`.
    pub fn build(boundaries: &SurfaceBoundaries, normals: &[Vec3], cell: f32) -> Self {
        Self::build_with_limit(boundaries, normals, cell, MAX_EXTRA_PIECES)
    }

    /// [`Self::build`] with at most `max_extra_pieces` pieces beyond one per segment.
    pub(crate) fn build_with_limit(
        boundaries: &SurfaceBoundaries,
        normals: &[Vec3],
        cell: f32,
        max_extra_pieces: usize,
    ) -> Self {
        let triangles = boundaries.starts.len().saturating_sub(1);
        let total_length: f64 = boundaries
            .segments
            .iter()
            .map(|s| (s[1] - s[0]).length() as f64)
            .sum();
        let mut cell = if cell.is_finite() && cell > 0.0 {
            cell
        } else {
            1.0
        };
        // A segment is cut into ⌈length / cell⌉ ≤ length / cell + 1 pieces.
        while total_length / cell as f64 > max_extra_pieces as f64 && (2.0 * cell).is_finite() {
            cell *= 2.0;
        }
        let mut pieces = Vec::new();
        for (t, &surface_normal) in normals.iter().enumerate().take(triangles) {
            for &[a, b] in boundaries.segments(t as u32) {
                let count = ((b - a).length() / cell).ceil().max(1.0) as usize;
                for k in 0..count {
                    let at = |i: usize| a + (b - a) * (i as f32 / count as f32);
                    pieces.push(BoundaryPiece {
                        ends: [at(k), at(k + 1)],
                        surface_normal,
                    });
                }
            }
        }
        let buckets = (pieces.len() * 2).next_power_of_two().max(16);
        let bucket_mask = (buckets - 1) as u32;
        let box_of = |piece: &BoundaryPiece| {
            (
                piece.ends[0].min(piece.ends[1]),
                piece.ends[0].max(piece.ends[1]),
            )
        };
        let mut starts = vec![0u32; buckets + 1];
        for piece in &pieces {
            let (lo, hi) = box_of(piece);
            buckets_of_box(cell, bucket_mask, lo, hi, |b| starts[b as usize + 1] += 1);
        }
        for i in 1..starts.len() {
            starts[i] += starts[i - 1];
        }
        let mut fill = starts.clone();
        let mut entries = vec![0u32; starts[buckets] as usize];
        for (index, piece) in pieces.iter().enumerate() {
            let (lo, hi) = box_of(piece);
            buckets_of_box(cell, bucket_mask, lo, hi, |b| {
                entries[fill[b as usize] as usize] = index as u32;
                fill[b as usize] += 1;
            });
        }
        Self {
            cell,
            pieces,
            starts,
            entries,
            bucket_mask,
        }
    }

    pub fn memory_bytes(&self) -> usize {
        self.pieces.len() * size_of::<BoundaryPiece>()
            + (self.starts.len() + self.entries.len()) * 4
    }

    /// Pieces stored (each once, however many cells it overlaps).
    pub fn piece_count(&self) -> usize {
        self.pieces.len()
    }

    /// Calls `visit` with every piece near `p` bounding a surface whose normal agrees with
    /// `normal` (some pieces more than once, and some farther than `radius`).
    #[inline]
    fn for_each_piece_near(
        &self,
        p: Vec3,
        normal: Vec3,
        radius: f32,
        mut visit: impl FnMut(&BoundaryPiece),
    ) {
        let (lo, hi) = (p - Vec3::splat(radius), p + Vec3::splat(radius));
        buckets_of_box(self.cell, self.bucket_mask, lo, hi, |b| {
            let (lo, hi) = (
                self.starts[b as usize] as usize,
                self.starts[b as usize + 1] as usize,
            );
            for &index in &self.entries[lo..hi] {
                let piece = &self.pieces[index as usize];
                if piece.surface_normal.dot(normal).abs() >= NORMAL_COMPATIBILITY {
                    visit(piece);
                }
            }
        });
    }

    /// The part of the gather disc of `radius` around `p` (on a surface of unit `normal`)
    /// that no boundary of its surface crosses ([`ClipRegion`]): the nearest boundary gives
    /// the first line; the nearest part of any other boundary still inside gives the second;
    /// what reaches inside both lines bounds the radius.
    pub fn clip_region(&self, p: Vec3, normal: Vec3, radius: f32) -> ClipRegion {
        // Pieces that merely touch a line from outside (the next piece of the same straight
        // edge) must not count as inside it: a margin above f32's rounding at p's magnitude.
        let margin = 1e-3 * radius + 8.0 * f32::EPSILON * p.abs().max_element();
        let nearest_inside = |lines: &[ClipLine]| {
            let mut best: Option<(f32, ClipLine)> = None;
            self.for_each_piece_near(p, normal, radius, |piece| {
                if let Some((distance, line)) =
                    nearest_part(piece, p, normal, radius, lines, margin)
                    && best.is_none_or(|(d, _)| distance < d)
                {
                    best = Some((distance, line));
                }
            });
            best
        };
        let Some((_, first)) = nearest_inside(&[]) else {
            return ClipRegion::unclipped(radius);
        };
        let Some((_, second)) = nearest_inside(&[first]) else {
            return ClipRegion::one_line(radius, first);
        };
        let shrunk = nearest_inside(&[first, second]).map_or(radius, |(d, _)| d);
        ClipRegion::two_lines(radius, shrunk, normal, first, second)
    }
}

/// Calls `visit` with the bucket of every grid cell (edge `cell`) the box `lo..hi` overlaps
/// (a bucket may come twice: what it holds is then visited twice).
#[inline]
fn buckets_of_box(cell: f32, bucket_mask: u32, lo: Vec3, hi: Vec3, mut visit: impl FnMut(u32)) {
    let inv = 1.0 / cell;
    let (lo, hi) = ((lo * inv).floor(), (hi * inv).floor());
    for cz in lo.z as i32..=hi.z as i32 {
        for cy in lo.y as i32..=hi.y as i32 {
            for cx in lo.x as i32..=hi.x as i32 {
                visit(grid_cell_hash(cx, cy, cz) & bucket_mask);
            }
        }
    }
}

/// The in-plane distance from `p` to the part of `piece` inside every one of `lines` (by more
/// than `margin`), projected into the plane through `p` of unit `normal`, and the line
/// through that nearest point across the way there — all of the part lies beyond it. `None`
/// when nothing of the piece is inside, the nearest point is `radius` or farther in the
/// plane, or it lies `radius` or more off the plane (beyond the gather's sphere).
fn nearest_part(
    piece: &BoundaryPiece,
    p: Vec3,
    normal: Vec3,
    radius: f32,
    lines: &[ClipLine],
    margin: f32,
) -> Option<(f32, ClipLine)> {
    let off_plane = |v: Vec3| v - normal * v.dot(normal);
    let [a, b] = piece.ends;
    let (a_in, ab_in) = (off_plane(a - p), off_plane(b - a));
    let (mut s0, mut s1) = (0.0f32, 1.0f32);
    for line in lines {
        // Inside where a_in·u + s·(ab_in·u) < d − margin.
        let (start, slope) = (a_in.dot(line.outward), ab_in.dot(line.outward));
        let limit = line.distance - margin;
        if slope.abs() <= f32::MIN_POSITIVE {
            if start >= limit {
                return None;
            }
            continue;
        }
        let cross = (limit - start) / slope;
        if slope > 0.0 {
            s1 = s1.min(cross);
        } else {
            s0 = s0.max(cross);
        }
        if s0 > s1 {
            return None;
        }
    }
    let len2 = ab_in.length_squared();
    let s = if len2 > 0.0 {
        (-a_in.dot(ab_in) / len2).clamp(s0, s1)
    } else {
        s0
    };
    let to = a_in + ab_in * s;
    let distance = to.length();
    let off = (a + (b - a) * s - p).dot(normal).abs();
    if distance >= radius || off >= radius {
        return None;
    }
    let outward = if distance > radius * 1e-6 {
        to / distance
    } else {
        // On the line: the side away from the piece's surface is unknown here; either
        // half-disc keeps the estimate consistent.
        normal.cross(ab_in).normalize_or_zero()
    };
    (outward != Vec3::ZERO).then_some((distance, ClipLine { outward, distance }))
}
