//! Hero-wavelength sets and the per-wavelength values paths carry.

use std::ops::{Add, AddAssign, Div, Index, IndexMut, Mul, MulAssign, Sub};

/// Wavelengths carried by one path (Wilkie et al. 2014: one hero plus three rotations).
pub const N_WAVELENGTHS: usize = 4;
/// Shortest wavelength simulated, nm.
pub const LAMBDA_MIN: f32 = 360.0;
/// Longest wavelength simulated, nm.
pub const LAMBDA_MAX: f32 = 830.0;

/// Values of a spectral quantity at the wavelengths of a [`Wavelengths`] set.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SampledSpectrum(pub [f32; N_WAVELENGTHS]);

impl SampledSpectrum {
    pub const ZERO: Self = Self([0.0; N_WAVELENGTHS]);
    pub const ONE: Self = Self([1.0; N_WAVELENGTHS]);

    #[inline]
    pub fn splat(v: f32) -> Self {
        Self([v; N_WAVELENGTHS])
    }

    #[inline]
    pub fn max_value(&self) -> f32 {
        self.0.iter().copied().fold(f32::MIN, f32::max)
    }

    #[inline]
    pub fn min_value(&self) -> f32 {
        self.0.iter().copied().fold(f32::MAX, f32::min)
    }

    #[inline]
    pub fn average(&self) -> f32 {
        self.0.iter().sum::<f32>() / N_WAVELENGTHS as f32
    }

    #[inline]
    pub fn is_black(&self) -> bool {
        self.0.iter().all(|&v| v == 0.0)
    }

    #[inline]
    pub fn is_finite(&self) -> bool {
        self.0.iter().all(|v| v.is_finite())
    }

    #[inline]
    pub fn map(self, f: impl Fn(f32) -> f32) -> Self {
        Self(self.0.map(f))
    }

    /// Per-wavelength `exp(-x)`, for Beer–Lambert attenuation.
    #[inline]
    pub fn exp_neg(self) -> Self {
        self.map(|v| (-v).exp())
    }
}

macro_rules! elementwise {
    ($trait:ident, $fn:ident, $op:tt) => {
        impl $trait for SampledSpectrum {
            type Output = Self;
            #[inline]
            fn $fn(self, o: Self) -> Self {
                Self([self.0[0] $op o.0[0], self.0[1] $op o.0[1], self.0[2] $op o.0[2], self.0[3] $op o.0[3]])
            }
        }
        impl $trait<f32> for SampledSpectrum {
            type Output = Self;
            #[inline]
            fn $fn(self, o: f32) -> Self {
                Self([self.0[0] $op o, self.0[1] $op o, self.0[2] $op o, self.0[3] $op o])
            }
        }
    };
}
elementwise!(Add, add, +);
elementwise!(Sub, sub, -);
elementwise!(Mul, mul, *);
elementwise!(Div, div, /);

impl AddAssign for SampledSpectrum {
    #[inline]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

impl MulAssign for SampledSpectrum {
    #[inline]
    fn mul_assign(&mut self, o: Self) {
        *self = *self * o;
    }
}

impl MulAssign<f32> for SampledSpectrum {
    #[inline]
    fn mul_assign(&mut self, o: f32) {
        *self = *self * o;
    }
}

impl Index<usize> for SampledSpectrum {
    type Output = f32;
    #[inline]
    fn index(&self, i: usize) -> &f32 {
        &self.0[i]
    }
}

impl IndexMut<usize> for SampledSpectrum {
    #[inline]
    fn index_mut(&mut self, i: usize) -> &mut f32 {
        &mut self.0[i]
    }
}

/// A hero-wavelength set: `lambda[0]` is the hero, the others are its rotations in sample space.
/// `pdf[i]` is the density of `lambda[i]`; a terminated secondary has `pdf = 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wavelengths {
    pub lambda: [f32; N_WAVELENGTHS],
    pub pdf: [f32; N_WAVELENGTHS],
}

impl Wavelengths {
    /// Samples four wavelengths from the visible-importance density of pbrt-v4
    /// (∝ 1/cosh²(0.0072(λ − 538)) on 360–830 nm), stratified by rotating `u` by 1/4.
    pub fn sample_visible(u: f32) -> Self {
        let mut lambda = [0.0; N_WAVELENGTHS];
        let mut pdf = [0.0; N_WAVELENGTHS];
        for i in 0..N_WAVELENGTHS {
            let mut up = u + i as f32 / N_WAVELENGTHS as f32;
            if up >= 1.0 {
                up -= 1.0;
            }
            (lambda[i], pdf[i]) = sample_visible_wavelength_with_pdf(up);
        }
        Self { lambda, pdf }
    }

    /// Fixed wavelengths with unit density (tests and analytic checks).
    pub fn fixed(lambda: [f32; N_WAVELENGTHS]) -> Self {
        Self {
            lambda,
            pdf: [1.0; N_WAVELENGTHS],
        }
    }

    /// True once a dispersive event has made the secondaries' paths invalid.
    #[inline]
    pub fn secondary_terminated(&self) -> bool {
        self.pdf[1..].iter().all(|&p| p == 0.0)
    }

    /// Drops the secondary wavelengths after a wavelength-dependent direction choice: the hero
    /// alone now represents the set, so its density is divided by the set size (pbrt-v4).
    pub fn terminate_secondary(&mut self) {
        if self.secondary_terminated() {
            return;
        }
        for p in &mut self.pdf[1..] {
            *p = 0.0;
        }
        self.pdf[0] /= N_WAVELENGTHS as f32;
    }
}

/// The inverse CDF of the visible-importance density and the density at the point it gives,
/// without a `cosh`: the density's argument 0.0072·(λ − 538) is −atanh(x) of the inverse CDF's
/// x, and cosh²(atanh x) = 1/(1 − x²).
/// Wavelength sampling was about 5 % of a path tracer's sample (`perf`, Cornell box) with a
/// `log1p` and a `cosh` per wavelength; this takes one `ln`.
#[inline]
pub fn sample_visible_wavelength_with_pdf(u: f32) -> (f32, f32) {
    let x = 0.856_910_6 - 1.827_502 * u;
    let atanh = 0.5 * ((1.0 + x) / (1.0 - x)).ln();
    let l = 538.0 - 138.888_89 * atanh;
    if (LAMBDA_MIN..=LAMBDA_MAX).contains(&l) {
        (l, VISIBLE_PDF_PEAK * (1.0 - x * x))
    } else {
        let l = l.clamp(LAMBDA_MIN, LAMBDA_MAX);
        (l, visible_wavelength_pdf(l))
    }
}

/// The visible-importance density at 538 nm, its peak.
const VISIBLE_PDF_PEAK: f32 = 0.003_939_804;

/// The visible-importance density on 360–830 nm (integrates to 1 there).
#[inline]
pub fn visible_wavelength_pdf(lambda: f32) -> f32 {
    if !(LAMBDA_MIN..=LAMBDA_MAX).contains(&lambda) {
        return 0.0;
    }
    let c = (0.0072 * (lambda - 538.0)).cosh();
    VISIBLE_PDF_PEAK / (c * c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn visible_wavelength_pdf_integrates_to_one() {
        let mut integral = 0.0f64;
        let steps = 47_000;
        let h = (LAMBDA_MAX - LAMBDA_MIN) as f64 / steps as f64;
        for i in 0..steps {
            let l = LAMBDA_MIN as f64 + (i as f64 + 0.5) * h;
            integral += visible_wavelength_pdf(l as f32) as f64 * h;
        }
        assert!((integral - 1.0).abs() < 1e-3, "{integral}");
    }

    #[test]
    fn visible_sampling_matches_its_pdf() {
        // Histogram of sampled wavelengths against the pdf, 47 bins of 10 nm.
        let n = 400_000;
        let mut bins = [0u32; 47];
        for k in 0..n {
            let u = (k as f32 + 0.5) / n as f32;
            let l = sample_visible_wavelength_with_pdf(u).0;
            bins[(((l - LAMBDA_MIN) / 10.0) as usize).min(46)] += 1;
        }
        for (b, &count) in bins.iter().enumerate() {
            let lo = LAMBDA_MIN + 10.0 * b as f32;
            let mut p = 0.0f64;
            for s in 0..100 {
                p += visible_wavelength_pdf(lo + (s as f32 + 0.5) * 0.1) as f64 * 0.1;
            }
            let expected = p * n as f64;
            assert!(
                (count as f64 - expected).abs() < 0.01 * expected + 3.0,
                "bin {b}: {count} vs {expected}"
            );
        }
    }

    #[test]
    fn sampled_wavelengths_carry_the_density_of_their_wavelength() {
        for k in 0..10_000 {
            let u = (k as f32 + 0.5) / 10_000.0;
            let w = Wavelengths::sample_visible(u);
            for (&l, &p) in w.lambda.iter().zip(&w.pdf) {
                let expected = visible_wavelength_pdf(l);
                assert!(
                    (p - expected).abs() <= 1e-4 * expected,
                    "u {u}: λ {l} carries {p}, its density is {expected}"
                );
            }
        }
    }

    #[test]
    fn terminating_secondaries_keeps_the_estimate_unbiased() {
        let mut w = Wavelengths::sample_visible(0.3);
        let hero_pdf = w.pdf[0];
        w.terminate_secondary();
        assert!(w.secondary_terminated());
        assert_eq!(w.pdf[0], hero_pdf / 4.0);
        w.terminate_secondary();
        assert_eq!(
            w.pdf[0],
            hero_pdf / 4.0,
            "terminating twice must not divide twice"
        );
    }
}
