//! Where diffuse surfaces end: per triangle, the segments beyond which no diffuse surface
//! with a compatible normal continues, so that a density estimate around a point near one
//! can clip its disc.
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

use crate::accel::Accel;
use crate::util::Vec3;

/// Two surfaces whose facing normals differ by more than this (cosine) are different
/// surfaces: a gather across them would mix irradiances of different orientation.
pub const NORMAL_COMPATIBILITY: f32 = 0.9;

/// Contact tolerance in canonical units (the scene spans 512–1024): an edge this close to
/// another surface's plane rests on it. The Cornell box's light hangs 0.1 below its ceiling.
const CONTACT_TOLERANCE: f32 = 0.5;

/// Where along a boundary edge the contact probes start (an edge may cross several
/// triangles of the surface it rests on).
const PROBE_POINTS: [f32; 3] = [0.25, 0.5, 0.75];

/// The nearest boundary of a point's surface within a radius.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoundaryClip {
    /// Unit vector in the surface's plane from the point towards the boundary.
    pub outward: Vec3,
    /// In-plane distance from the point to the boundary's supporting line.
    pub distance: f32,
}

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

    /// The nearest boundary within `radius` of `p` on triangle `prim` (unit normal `normal`):
    /// the line through the segment point nearest to `p`, perpendicular to the way there.
    /// The surface near `p` lies on `p`'s side of that line: it is the surface's own edge, or
    /// (nearest point at a segment's end) a supporting line of the convex region cut out.
    #[inline]
    pub fn nearest(&self, prim: u32, p: Vec3, normal: Vec3, radius: f32) -> Option<BoundaryClip> {
        let mut best: Option<BoundaryClip> = None;
        for &[a, b] in self.segments(prim) {
            let ab = b - a;
            let len2 = ab.length_squared();
            let s = if len2 > 0.0 {
                ((p - a).dot(ab) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let to = a + ab * s - p;
            let in_plane = to - normal * to.dot(normal);
            let distance = in_plane.length();
            if distance >= radius || best.is_some_and(|c| c.distance <= distance) {
                continue;
            }
            let outward = if distance > radius * 1e-6 {
                in_plane / distance
            } else {
                // On the line: the side away from the segment's triangle is unknown here;
                // any half-disc keeps the estimate consistent.
                normal.cross(ab).normalize_or_zero()
            };
            if outward != Vec3::ZERO {
                best = Some(BoundaryClip { outward, distance });
            }
        }
        best
    }
}
