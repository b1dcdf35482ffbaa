//! Spectra as plain data (what scenes describe) and baked 1 nm tables (what renderers evaluate).

use super::sampled::{LAMBDA_MAX, LAMBDA_MIN, N_WAVELENGTHS, SampledSpectrum, Wavelengths};
use super::tables::{CIE_D65, CIE_F_SERIES, D65_START_NM, F_START_NM};
use serde::{Deserialize, Serialize};
use std::fmt;

/// CIE standard illuminants available by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum NamedIlluminant {
    /// Equal energy: 1 at every wavelength.
    E,
    /// Incandescent (Planckian, 2856 K), 100 at 560 nm.
    A,
    /// Noon daylight, 100 at 560 nm.
    D65,
    /// Fluorescent F1…F12 (index 1–12); F11 is the TL84 lamp of viewing booths.
    F(u8),
}

impl NamedIlluminant {
    /// Parses "E", "A", "D65", "F1"…"F12" and the lamp name "TL84" (= F11), case-insensitively.
    pub fn parse(name: &str) -> Option<Self> {
        let n = name.trim().to_ascii_uppercase();
        match n.as_str() {
            "E" => Some(Self::E),
            "A" => Some(Self::A),
            "D65" => Some(Self::D65),
            "TL84" => Some(Self::F(11)),
            _ => {
                let k: u8 = n.strip_prefix('F')?.parse().ok()?;
                (1..=12).contains(&k).then_some(Self::F(k))
            }
        }
    }

    fn eval(self, lambda: f32) -> f32 {
        match self {
            Self::E => 1.0,
            Self::A => {
                // CIE 15:2004 eq. (1): relative power of a Planckian radiator at 2848 K with
                // c₂ = 1.435e-2 m·K (this defines illuminant A, equivalent to 2856 K today).
                let c = 1.435e7f64 / 2848.0;
                let l = lambda as f64;
                (100.0 * (560.0 / l).powi(5) * ((c / 560.0).exp() - 1.0) / ((c / l).exp() - 1.0))
                    as f32
            }
            Self::D65 => table_5nm(&CIE_D65, D65_START_NM, lambda),
            Self::F(k) => table_5nm(CIE_F_SERIES[(k - 1) as usize], F_START_NM, lambda),
        }
    }
}

impl fmt::Display for NamedIlluminant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::E => write!(f, "E"),
            Self::A => write!(f, "A"),
            Self::D65 => write!(f, "D65"),
            Self::F(k) => write!(f, "F{k}"),
        }
    }
}

fn table_5nm(table: &[f32], start: f32, lambda: f32) -> f32 {
    let x = (lambda - start) / 5.0;
    if x < 0.0 || x > (table.len() - 1) as f32 {
        return 0.0;
    }
    let i = (x as usize).min(table.len() - 2);
    let t = x - i as f32;
    table[i] + t * (table[i + 1] - table[i])
}

/// A spectral function of wavelength, as a scene describes it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Spectrum {
    Constant(f32),
    /// Piecewise linear through `(lambda_nm[i], values[i])`, zero outside the first–last knot.
    Tabulated {
        lambda_nm: Vec<f32>,
        values: Vec<f32>,
    },
    /// Planck's law at `kelvin`, normalised to 1 at its peak.
    Blackbody {
        kelvin: f32,
    },
    Illuminant(NamedIlluminant),
    /// `s(x) = ½ + z/(2√(1+z²))`, `z = c₀x² + c₁x + c₂`, `x = (λ−360)/470`: Jakob & Hanika's
    /// smooth, bounded reflectance, produced by RGB uplift.
    Sigmoid {
        coeffs: [f32; 3],
    },
    Scaled {
        scale: f32,
        base: Box<Spectrum>,
    },
    Product(Box<Spectrum>, Box<Spectrum>),
}

impl Spectrum {
    /// Evaluates at `lambda` nm. Meant for baking, not hot paths.
    pub fn eval(&self, lambda: f32) -> f32 {
        match self {
            Self::Constant(v) => *v,
            Self::Tabulated { lambda_nm, values } => {
                let n = lambda_nm.len();
                if n == 0 || lambda < lambda_nm[0] || lambda > lambda_nm[n - 1] {
                    return 0.0;
                }
                if n == 1 {
                    return values[0];
                }
                let i = lambda_nm.partition_point(|&l| l <= lambda).clamp(1, n - 1);
                let (l0, l1) = (lambda_nm[i - 1], lambda_nm[i]);
                let t = if l1 > l0 {
                    (lambda - l0) / (l1 - l0)
                } else {
                    0.0
                };
                values[i - 1] + t * (values[i] - values[i - 1])
            }
            Self::Blackbody { kelvin } => {
                let peak = 2.897_771_9e6 / *kelvin as f64;
                (planck(lambda as f64, *kelvin as f64) / planck(peak, *kelvin as f64)) as f32
            }
            Self::Illuminant(i) => i.eval(lambda),
            Self::Sigmoid { coeffs } => sigmoid_spectrum(coeffs, lambda),
            Self::Scaled { scale, base } => scale * base.eval(lambda),
            Self::Product(a, b) => a.eval(lambda) * b.eval(lambda),
        }
    }

    /// The same spectrum multiplied by `scale` (folding constants).
    pub fn scaled(self, scale: f32) -> Self {
        match self {
            Self::Constant(v) => Self::Constant(v * scale),
            Self::Scaled { scale: s, base } => Self::Scaled {
                scale: s * scale,
                base,
            },
            other if scale == 1.0 => other,
            other => Self::Scaled {
                scale,
                base: Box::new(other),
            },
        }
    }

    /// Largest value on 360–830 nm (sampled at 1 nm).
    pub fn max_value(&self) -> f32 {
        (0..=470)
            .map(|i| self.eval(LAMBDA_MIN + i as f32))
            .fold(f32::MIN, f32::max)
    }

    /// Smallest value on 360–830 nm (sampled at 1 nm).
    pub fn min_value(&self) -> f32 {
        (0..=470)
            .map(|i| self.eval(LAMBDA_MIN + i as f32))
            .fold(f32::MAX, f32::min)
    }
}

/// Spectral radiance of a blackbody, W·m⁻²·sr⁻¹·m⁻¹, at `lambda_nm`.
fn planck(lambda_nm: f64, kelvin: f64) -> f64 {
    const C: f64 = 299_792_458.0;
    const H: f64 = 6.626_070_15e-34;
    const KB: f64 = 1.380_649e-23;
    let l = lambda_nm * 1e-9;
    2.0 * H * C * C / (l.powi(5) * ((H * C / (l * KB * kelvin)).exp() - 1.0))
}

#[inline]
pub fn sigmoid_spectrum(c: &[f32; 3], lambda: f32) -> f32 {
    let x = (lambda - LAMBDA_MIN) / (LAMBDA_MAX - LAMBDA_MIN);
    let z = (c[0] * x + c[1]) * x + c[2];
    if z.is_infinite() {
        return if z > 0.0 { 1.0 } else { 0.0 };
    }
    0.5 + z / (2.0 * (1.0 + z * z).sqrt())
}

const DENSE_SAMPLES: usize = (LAMBDA_MAX - LAMBDA_MIN) as usize + 1;

/// A spectrum sampled every 1 nm on 360–830 nm, with an exact support interval outside which it
/// is zero (tabulated data ends sharply, and a 1 nm ramp would leak light).
#[derive(Clone, Debug)]
pub struct DenseSpectrum {
    values: Box<[f32; DENSE_SAMPLES]>,
    support: (f32, f32),
    max: f32,
}

impl DenseSpectrum {
    pub fn bake(spectrum: &Spectrum) -> Self {
        let mut values = Box::new([0.0; DENSE_SAMPLES]);
        for (i, v) in values.iter_mut().enumerate() {
            *v = spectrum.eval(LAMBDA_MIN + i as f32);
        }
        let support = support_of(spectrum);
        let max = values.iter().copied().fold(0.0, f32::max);
        Self {
            values,
            support,
            max,
        }
    }

    pub fn constant(v: f32) -> Self {
        Self::bake(&Spectrum::Constant(v))
    }

    #[inline]
    pub fn eval(&self, lambda: f32) -> f32 {
        if lambda < self.support.0 || lambda > self.support.1 {
            return 0.0;
        }
        let x = (lambda - LAMBDA_MIN).clamp(0.0, (DENSE_SAMPLES - 1) as f32);
        let i = (x as usize).min(DENSE_SAMPLES - 2);
        let t = x - i as f32;
        self.values[i] + t * (self.values[i + 1] - self.values[i])
    }

    #[inline]
    pub fn sample(&self, w: &Wavelengths) -> SampledSpectrum {
        let mut s = [0.0; N_WAVELENGTHS];
        for (i, v) in s.iter_mut().enumerate() {
            *v = self.eval(w.lambda[i]);
        }
        SampledSpectrum(s)
    }

    /// Largest value anywhere on 360–830 nm.
    pub fn max_value(&self) -> f32 {
        self.max
    }

    /// Mean over 360–830 nm weighted by ȳ: the luminance this spectrum has as radiance.
    pub fn luminance(&self) -> f32 {
        super::cie::spectrum_to_xyz(|l| self.eval(l))[1]
    }
}

/// The interval outside which `s` is exactly zero, as far as cheaply known.
fn support_of(s: &Spectrum) -> (f32, f32) {
    match s {
        Spectrum::Tabulated { lambda_nm, .. } if !lambda_nm.is_empty() => {
            (lambda_nm[0], lambda_nm[lambda_nm.len() - 1])
        }
        Spectrum::Illuminant(NamedIlluminant::F(_)) => (F_START_NM, 780.0),
        Spectrum::Scaled { base, .. } => support_of(base),
        Spectrum::Product(a, b) => {
            let (a, b) = (support_of(a), support_of(b));
            (a.0.max(b.0), a.1.min(b.1))
        }
        _ => (f32::MIN, f32::MAX),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tabulated_spectra_interpolate_and_vanish_outside() {
        let s = Spectrum::Tabulated {
            lambda_nm: vec![400.0, 500.0, 700.0],
            values: vec![0.0, 8.0, 18.0],
        };
        assert_eq!(s.eval(450.0), 4.0);
        assert_eq!(s.eval(600.0), 13.0);
        assert_eq!(s.eval(399.0), 0.0);
        assert_eq!(s.eval(700.5), 0.0);
        let d = DenseSpectrum::bake(&s);
        assert!((d.eval(450.5) - 4.04).abs() < 1e-4);
        assert_eq!(d.eval(700.5), 0.0);
        assert_eq!(d.eval(700.0), 18.0);
    }

    #[test]
    fn named_illuminants_parse_and_are_normalised_at_560nm() {
        assert_eq!(NamedIlluminant::parse("tl84"), Some(NamedIlluminant::F(11)));
        assert_eq!(NamedIlluminant::parse("F13"), None);
        assert_eq!(NamedIlluminant::parse("d65"), Some(NamedIlluminant::D65));
        assert!((NamedIlluminant::A.eval(560.0) - 100.0).abs() < 1e-3);
        assert!((NamedIlluminant::D65.eval(560.0) - 100.0).abs() < 1e-3);
        // F11 (TL84) has its strong terbium line at 545 nm.
        let f11 = Spectrum::Illuminant(NamedIlluminant::F(11));
        assert!(f11.eval(545.0) > 5.0 * f11.eval(520.0));
    }

    #[test]
    fn blackbody_peaks_at_wiens_wavelength() {
        let s = Spectrum::Blackbody { kelvin: 5000.0 };
        let peak_nm = 2.897_772e6 / 5000.0;
        assert!((s.eval(peak_nm) - 1.0).abs() < 1e-5);
        assert!(s.eval(peak_nm - 20.0) < 1.0 && s.eval(peak_nm + 20.0) < 1.0);
    }
}
