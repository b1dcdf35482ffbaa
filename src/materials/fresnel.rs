//! Fresnel reflectance of dielectric and conductor interfaces, reflection and refraction
//! directions.

use crate::util::Vec3;

/// Unpolarised Fresnel reflectance for light arriving at `cos_i` (> 0) from the medium of
/// index η_i onto one of index η_t, with `eta = η_t/η_i`. Returns 1 under total internal reflection.
#[inline]
pub fn fresnel_dielectric(cos_i: f32, eta: f32) -> f32 {
    let cos_i = cos_i.clamp(0.0, 1.0);
    let sin2_t = (1.0 - cos_i * cos_i) / (eta * eta);
    if sin2_t >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin2_t).max(0.0).sqrt();
    let r_parallel = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    let r_perpendicular = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    0.5 * (r_parallel * r_parallel + r_perpendicular * r_perpendicular)
}

/// Mirror direction of `wo` about `n` (both unit, `wo` pointing away from the surface).
#[inline]
pub fn reflect(wo: Vec3, n: Vec3) -> Vec3 {
    2.0 * wo.dot(n) * n - wo
}

/// Refracted direction of `wo` (unit, on the side `n` points to) through an interface with
/// relative index `eta = η_t/η_i`; `None` under total internal reflection.
#[inline]
pub fn refract(wo: Vec3, n: Vec3, eta: f32) -> Option<Vec3> {
    let cos_i = wo.dot(n);
    let sin2_i = (1.0 - cos_i * cos_i).max(0.0);
    let sin2_t = sin2_i / (eta * eta);
    if sin2_t >= 1.0 {
        return None;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    Some((-wo / eta + (cos_i / eta - cos_t) * n).normalize())
}

/// A complex number, for the Fresnel equations of conductors.
#[derive(Clone, Copy, Debug)]
struct Complex {
    re: f32,
    im: f32,
}

impl Complex {
    fn new(re: f32, im: f32) -> Self {
        Self { re, im }
    }
    fn plus(self, o: Self) -> Self {
        Self::new(self.re + o.re, self.im + o.im)
    }
    fn minus(self, o: Self) -> Self {
        Self::new(self.re - o.re, self.im - o.im)
    }
    fn times(self, o: Self) -> Self {
        Self::new(
            self.re * o.re - self.im * o.im,
            self.re * o.im + self.im * o.re,
        )
    }
    fn scale(self, s: f32) -> Self {
        Self::new(self.re * s, self.im * s)
    }
    fn norm2(self) -> f32 {
        self.re * self.re + self.im * self.im
    }
    fn over(self, o: Self) -> Self {
        let d = o.norm2();
        Self::new(
            (self.re * o.re + self.im * o.im) / d,
            (self.im * o.re - self.re * o.im) / d,
        )
    }
    /// The principal square root.
    fn sqrt(self) -> Self {
        let r = self.norm2().sqrt();
        let re = (0.5 * (r + self.re)).max(0.0).sqrt();
        let im = (0.5 * (r - self.re)).max(0.0).sqrt();
        Self::new(re, if self.im < 0.0 { -im } else { im })
    }
}

/// Unpolarised Fresnel reflectance of a conductor of complex relative index `eta + i·k`
/// (metal over the outside medium's index) for light arriving at `cos_i` ≥ 0: the exact
/// equations for s and p polarisation, averaged.
#[inline]
pub fn fresnel_conductor(cos_i: f32, eta: f32, k: f32) -> f32 {
    let cos_i = cos_i.clamp(0.0, 1.0);
    let n = Complex::new(eta, k);
    let sin2_i = Complex::new(1.0 - cos_i * cos_i, 0.0);
    let sin2_t = sin2_i.over(n.times(n));
    let cos_t = Complex::new(1.0, 0.0).minus(sin2_t).sqrt();
    let ci = Complex::new(cos_i, 0.0);
    let r_parallel = n.scale(cos_i).minus(cos_t).over(n.scale(cos_i).plus(cos_t));
    let r_perpendicular = ci.minus(n.times(cos_t)).over(ci.plus(n.times(cos_t)));
    0.5 * (r_parallel.norm2() + r_perpendicular.norm2())
}
