//! The isotropic GGX (Trowbridge–Reitz) microfacet distribution in a local shading frame
//! (z = normal): normal density `D`, height-correlated Smith masking `G`, and sampling of the
//! normals visible from a direction (Heitz 2018, "Sampling the GGX distribution of visible
//! normals", JCGT 7(4)).

use crate::util::Vec3;
use std::f32::consts::{FRAC_1_PI, TAU};

/// Below this roughness α a microfacet lobe is treated as perfectly smooth (a delta lobe):
/// f32 densities of narrower lobes overflow, and no image can tell them apart.
pub const SMOOTH_ALPHA: f32 = 1e-3;

/// GGX with roughness α (the slope spread; α = 1 is very rough, α → 0 a mirror).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ggx {
    alpha: f32,
}

impl Ggx {
    pub fn new(alpha: f32) -> Self {
        Self {
            alpha: alpha.max(SMOOTH_ALPHA),
        }
    }

    #[inline]
    pub fn alpha(&self) -> f32 {
        self.alpha
    }

    /// Density of microfacet normals `wm` (upper hemisphere) per projected area:
    /// `α² / (π ((α² − 1) cos²θ + 1)²)`.
    #[inline]
    pub fn d(&self, wm: Vec3) -> f32 {
        if wm.z <= 0.0 {
            return 0.0;
        }
        let a2 = self.alpha * self.alpha;
        let t = wm.z * wm.z * (a2 - 1.0) + 1.0;
        a2 * FRAC_1_PI / (t * t)
    }

    /// Smith's Λ for direction `w`: `(√(1 + α² tan²θ) − 1) / 2`.
    #[inline]
    pub fn lambda(&self, w: Vec3) -> f32 {
        let cos2 = w.z * w.z;
        if cos2 <= 0.0 {
            return f32::INFINITY;
        }
        let tan2 = ((1.0 - cos2) / cos2).max(0.0);
        0.5 * ((1.0 + self.alpha * self.alpha * tan2).sqrt() - 1.0)
    }

    /// Masking of one direction, `1 / (1 + Λ)`.
    #[inline]
    pub fn g1(&self, w: Vec3) -> f32 {
        1.0 / (1.0 + self.lambda(w))
    }

    /// Height-correlated masking–shadowing, `1 / (1 + Λ(wo) + Λ(wi))` (symmetric).
    #[inline]
    pub fn g(&self, wo: Vec3, wi: Vec3) -> f32 {
        1.0 / (1.0 + self.lambda(wo) + self.lambda(wi))
    }

    /// Density of the normals visible from `w` (solid angle of `wm`):
    /// `G1(w) / |cos θ| · D(wm) · |w·wm|`.
    #[inline]
    pub fn visible_pdf(&self, w: Vec3, wm: Vec3) -> f32 {
        let cos = w.z.abs();
        if cos == 0.0 {
            return 0.0;
        }
        self.g1(w) / cos * self.d(wm) * w.dot(wm).abs()
    }

    /// Samples a normal visible from `w` (either hemisphere; the normal is in the upper one)
    /// by the visible-normal method: stretch to α = 1, sample the projected hemisphere,
    /// unstretch.
    #[inline]
    pub fn sample_visible(&self, w: Vec3, u: [f32; 2]) -> Vec3 {
        let a = self.alpha;
        let mut wh = Vec3::new(a * w.x, a * w.y, w.z).normalize();
        if wh.z < 0.0 {
            wh = -wh;
        }
        let t1 = if wh.z < 0.99999 {
            Vec3::Z.cross(wh).normalize()
        } else {
            Vec3::X
        };
        let t2 = wh.cross(t1);
        // A uniform point on the unit disc, its upper half squeezed towards the horizon the
        // projected hemisphere of `wh` has.
        let r = u[0].sqrt();
        let (sin_phi, cos_phi) = (TAU * u[1]).sin_cos();
        let px = r * cos_phi;
        let mut py = r * sin_phi;
        let h = (1.0 - px * px).max(0.0).sqrt();
        let s = 0.5 * (1.0 + wh.z);
        py = (1.0 - s) * h + s * py;
        let pz = (1.0 - px * px - py * py).max(0.0).sqrt();
        let nh = px * t1 + py * t2 + pz * wh;
        Vec3::new(a * nh.x, a * nh.y, nh.z.max(1e-6)).normalize()
    }

    /// Directional albedo of a white conductor lobe (`F` = 1) seen from `wo`:
    /// `∫ D G / (4 cos θo) dωᵢ`, estimated with `n`×`n` stratified visible-normal samples.
    /// For tests and the furnace check; not for hot paths.
    pub fn single_scattering_albedo(&self, wo: Vec3, n: usize) -> f64 {
        let mut sum = 0.0f64;
        for i in 0..n {
            for j in 0..n {
                let u = [(i as f32 + 0.5) / n as f32, (j as f32 + 0.5) / n as f32];
                let wm = self.sample_visible(wo, u);
                let wi = super::reflect(wo, wm);
                if wi.z > 0.0 {
                    sum += (self.g(wo, wi) / self.g1(wo)) as f64;
                }
            }
        }
        sum / (n * n) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ggx_normals_integrate_to_one_in_projected_area() {
        // ∫ D(wm) cos θm dωm = 1, by a midpoint rule in (cos θ, φ).
        for alpha in [0.05f32, 0.2, 0.5, 1.0] {
            let g = Ggx::new(alpha);
            let n = 4000;
            let mut sum = 0.0f64;
            for i in 0..n {
                // Substitute cos θ = x² to resolve the narrow peak near cos θ = 1.
                let x = (i as f64 + 0.5) / n as f64;
                let c = 1.0 - x * x;
                let s = (1.0 - c * c).max(0.0).sqrt();
                let wm = Vec3::new(s as f32, 0.0, c as f32);
                sum += g.d(wm) as f64 * c * 2.0 * x / n as f64;
            }
            let total = sum * std::f64::consts::TAU;
            assert!((total - 1.0).abs() < 2e-3, "α {alpha}: ∫D cos = {total}");
        }
    }

    #[test]
    fn visible_normals_face_the_viewer_and_lie_above() {
        let g = Ggx::new(0.4);
        let wo = Vec3::new(0.8, 0.1, 0.2).normalize();
        let mut rng = crate::util::Rng::new(5, 5);
        for _ in 0..10_000 {
            let wm = g.sample_visible(wo, rng.next_2d());
            assert!(wm.z > 0.0 && (wm.length() - 1.0).abs() < 1e-4);
            assert!(wm.dot(wo) >= -1e-4, "a back-facing normal was sampled");
        }
    }
}
