//! The part of a gather disc that lies on its own surface: the disc, shrunk where need be, on
//! its centre's side of up to two lines, and that region's area.
//!
//! A density estimate around a point near where its surface ends must count light only over
//! surface: light vertices land nowhere else, so a disc that overhangs the edge reads dark by
//! the overhang's share. The region kept is convex and contains its centre; every boundary
//! segment within the gather radius lies outside it (beyond one of its lines, or beyond its
//! shrunk radius), so it cannot cross out of the surface: a point near one edge keeps a
//! clipped disc, one near a corner a disc cut by both edges, one on a feature smaller than
//! the disc (an ink dot, a narrow strip) a disc shrunk to clear the third edge. The estimate
//! over such a region, weighted by `π r² / area`, stays unbiased for locally uniform
//! irradiance. Two lines and the radius fit the imphoton map's record. (Until 2026-12-18 the
//! disc was cut at the nearest edge only.)

use crate::util::Vec3;

/// Lengths that the imphoton map keeps in 16 bits (the second line's distance and a shrunk
/// radius) lie on a lattice of this many steps per gather radius, rounded towards the
/// centre, so the region the map tests is the region whose area was computed.
pub const CLIP_LATTICE: f32 = 65535.0;

/// One side of a clipped disc: the surface continues on the centre's side of the line
/// `distance` away along `outward` (a unit vector in the surface's plane).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClipLine {
    pub outward: Vec3,
    pub distance: f32,
}

impl ClipLine {
    /// No line: nothing is cut.
    pub const NONE: ClipLine = ClipLine {
        outward: Vec3::Z,
        distance: f32::INFINITY,
    };

    /// Whether an offset from the centre lies on the centre's side (or on the line).
    #[inline]
    pub fn keeps(&self, offset: Vec3) -> bool {
        !(offset.dot(self.outward) > self.distance)
    }
}

/// A gather region: the disc of `radius` on its centre's side of `lines` (nearest first;
/// unused lines are [`ClipLine::NONE`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClipRegion {
    /// The gather radius, or less where a third boundary comes nearer.
    pub radius: f32,
    pub lines: [ClipLine; 2],
    /// Area of the region, and of the region with the disc's radius divided by √2.
    pub area: f32,
    pub inner_area: f32,
}

impl ClipRegion {
    /// The whole disc.
    pub fn unclipped(radius: f32) -> Self {
        let area = std::f32::consts::PI * radius * radius;
        Self {
            radius,
            lines: [ClipLine::NONE; 2],
            area,
            inner_area: 0.5 * area,
        }
    }

    /// The disc of `radius` cut by one line.
    pub fn one_line(radius: f32, line: ClipLine) -> Self {
        Self {
            radius,
            lines: [line, ClipLine::NONE],
            area: clipped_disc_area(radius, line.distance),
            inner_area: clipped_disc_area(radius * std::f32::consts::FRAC_1_SQRT_2, line.distance),
        }
    }

    /// The disc of `radius` (≤ `gather_radius`) cut by two lines (`normal`: the plane's unit
    /// normal). The second line's distance and the radius are first rounded towards the
    /// centre onto [`CLIP_LATTICE`].
    pub fn two_lines(
        gather_radius: f32,
        radius: f32,
        normal: Vec3,
        first: ClipLine,
        second: ClipLine,
    ) -> Self {
        let step = gather_radius / CLIP_LATTICE;
        let on_lattice = |v: f32| ((v / step).floor() * step).min(gather_radius).max(0.0);
        let radius = on_lattice(radius);
        let second = ClipLine {
            distance: on_lattice(second.distance.min(gather_radius)),
            ..second
        };
        let (t, b) = normal.any_orthonormal_pair();
        let in_plane = |l: ClipLine| {
            let u = [l.outward.dot(t) as f64, l.outward.dot(b) as f64];
            let norm = (u[0] * u[0] + u[1] * u[1]).sqrt().max(f64::MIN_POSITIVE);
            [u[0] / norm, u[1] / norm, l.distance as f64]
        };
        let lines = [in_plane(first), in_plane(second)];
        let r = radius as f64;
        Self {
            radius,
            lines: [first, second],
            area: disc_area_within_lines(r, &lines) as f32,
            inner_area: disc_area_within_lines(r * std::f64::consts::FRAC_1_SQRT_2, &lines) as f32,
        }
    }

    /// How many lines cut the disc.
    pub fn line_count(&self) -> usize {
        self.lines
            .iter()
            .filter(|l| l.distance < self.radius)
            .count()
    }

    /// Whether an offset from the centre lies in the region (strictly inside the disc).
    #[inline]
    pub fn contains(&self, offset: Vec3) -> bool {
        offset.length_squared() < self.radius * self.radius
            && self.lines.iter().all(|l| l.keeps(offset))
    }
}

/// Area of the part of a disc of `radius` on its centre's side of a line `distance` away.
#[inline]
pub fn clipped_disc_area(radius: f32, distance: f32) -> f32 {
    let full = std::f32::consts::PI * radius * radius;
    if !(distance < radius) {
        return full;
    }
    let d = distance.max(0.0);
    let cap = radius * radius * (d / radius).acos() - d * (radius * radius - d * d).sqrt();
    full - cap
}

/// Area of the disc of radius `r` around the origin within every half-plane
/// `x·(u₀, u₁) ≤ d` given as `[u₀, u₁, d]` (unit `u`, d ≥ 0): the square around the disc is
/// cut by each half-plane, and the disc's intersection with the resulting convex polygon is
/// summed over the polygon's edges.
pub fn disc_area_within_lines(r: f64, lines: &[[f64; 3]]) -> f64 {
    const MAX_VERTICES: usize = 4 + 8;
    let mut polygon = [[0.0f64; 2]; MAX_VERTICES];
    polygon[..4].copy_from_slice(&[[-r, -r], [r, -r], [r, r], [-r, r]]);
    let mut n = 4;
    for &[u0, u1, d] in lines.iter().take(MAX_VERTICES - 4) {
        if !(d < r) {
            continue;
        }
        let side = |p: [f64; 2]| p[0] * u0 + p[1] * u1 - d;
        let mut clipped = [[0.0f64; 2]; MAX_VERTICES];
        let mut m = 0;
        for i in 0..n {
            let (p, q) = (polygon[i], polygon[(i + 1) % n]);
            let (sp, sq) = (side(p), side(q));
            if sp <= 0.0 {
                clipped[m] = p;
                m += 1;
            }
            if (sp < 0.0 && sq > 0.0) || (sp > 0.0 && sq < 0.0) {
                let t = sp / (sp - sq);
                clipped[m] = [p[0] + (q[0] - p[0]) * t, p[1] + (q[1] - p[1]) * t];
                m += 1;
            }
        }
        polygon = clipped;
        n = m;
    }
    let sum: f64 = (0..n)
        .map(|i| triangle_disc_area(polygon[i], polygon[(i + 1) % n], r))
        .sum();
    sum.abs()
}

/// Signed area of the triangle (origin, a, b) within the disc of radius `r` around the
/// origin: the chord's part inside counts as a triangle, the parts outside as sectors.
fn triangle_disc_area(a: [f64; 2], b: [f64; 2], r: f64) -> f64 {
    let cross = |p: [f64; 2], q: [f64; 2]| p[0] * q[1] - p[1] * q[0];
    let dot = |p: [f64; 2], q: [f64; 2]| p[0] * q[0] + p[1] * q[1];
    let sector = |p: [f64; 2], q: [f64; 2]| 0.5 * r * r * cross(p, q).atan2(dot(p, q));
    let d = [b[0] - a[0], b[1] - a[1]];
    let dd = dot(d, d);
    if dd == 0.0 {
        return 0.0;
    }
    let half_b = dot(a, d);
    let c = dot(a, a) - r * r;
    let discriminant = half_b * half_b - dd * c;
    if discriminant <= 0.0 {
        return sector(a, b);
    }
    let s = discriminant.sqrt();
    let t1 = ((-half_b - s) / dd).clamp(0.0, 1.0);
    let t2 = ((-half_b + s) / dd).clamp(0.0, 1.0);
    let p1 = [a[0] + d[0] * t1, a[1] + d[1] * t1];
    let p2 = [a[0] + d[0] * t2, a[1] + d[1] * t2];
    sector(a, p1) + 0.5 * cross(p1, p2) + sector(p2, b)
}
