//! RGB → spectrum uplift: fits Jakob & Hanika's (2019) sigmoid-polynomial spectra to colours.
//!
//! Instead of a precomputed 3-D coefficient table, each colour a scene names is fitted once at
//! load time by Gauss–Newton (Levenberg–Marquardt damped) with continuation from grey. The fit
//! matches the colour the reflectance has under D65, the white of Rec.709, so a reflectance
//! lit by D65 and an emitter built on D65 both reproduce the requested RGB.

use super::cie::{CIE_Y_INTEGRAL, cie_xyz, xyz_to_rgb};
use super::sampled::{LAMBDA_MAX, LAMBDA_MIN};
use super::spectrum::{NamedIlluminant, Spectrum};
use std::fmt;
use std::sync::OnceLock;

#[derive(Debug, Clone, PartialEq)]
pub enum UpliftError {
    NotFinite([f32; 3]),
    Negative([f32; 3]),
}

impl fmt::Display for UpliftError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotFinite(c) => write!(f, "colour {c:?} has a non-finite component"),
            Self::Negative(c) => write!(f, "colour {c:?} has a negative component"),
        }
    }
}

impl std::error::Error for UpliftError {}

const SAMPLES: usize = 471;

struct FitTables {
    /// Normalised wavelength x ∈ [0,1] per 1 nm sample.
    x: [f32; SAMPLES],
    /// RGB weight of each 1 nm sample under D65, normalised so a reflectance of 1 gives RGB ≈ 1.
    w: [[f32; 3]; SAMPLES],
    /// Factor turning the D65 table into a spectrum with luminance Y = 1.
    d65_to_unit_y: f32,
}

fn tables() -> &'static FitTables {
    static T: OnceLock<FitTables> = OnceLock::new();
    T.get_or_init(|| {
        let d65 = Spectrum::Illuminant(NamedIlluminant::D65);
        let mut x = [0.0; SAMPLES];
        let mut w = [[0.0; 3]; SAMPLES];
        let mut y_sum = 0.0f64;
        for i in 0..SAMPLES {
            let l = LAMBDA_MIN + i as f32;
            y_sum += (d65.eval(l) * cie_xyz(l)[1]) as f64;
        }
        for i in 0..SAMPLES {
            let l = LAMBDA_MIN + i as f32;
            x[i] = (l - LAMBDA_MIN) / (LAMBDA_MAX - LAMBDA_MIN);
            let e = d65.eval(l) / y_sum as f32;
            w[i] = xyz_to_rgb(cie_xyz(l).map(|c| c * e));
        }
        FitTables {
            x,
            w,
            d65_to_unit_y: (CIE_Y_INTEGRAL as f64 / y_sum) as f32,
        }
    })
}

/// RGB of the sigmoid spectrum `c` under D65, and its Jacobian ∂rgb/∂c.
fn eval_with_jacobian(c: &[f64; 3]) -> ([f64; 3], [[f64; 3]; 3]) {
    let t = tables();
    let mut rgb = [0.0; 3];
    let mut jac = [[0.0; 3]; 3];
    for i in 0..SAMPLES {
        let x = t.x[i] as f64;
        let z = (c[0] * x + c[1]) * x + c[2];
        let root = (1.0 + z * z).sqrt();
        let s = 0.5 + z / (2.0 * root);
        let ds = 1.0 / (2.0 * root * root * root);
        let dz = [x * x, x, 1.0];
        for k in 0..3 {
            let wk = t.w[i][k] as f64;
            rgb[k] += s * wk;
            for j in 0..3 {
                jac[k][j] += ds * dz[j] * wk;
            }
        }
    }
    (rgb, jac)
}

fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(&a);
    if d.abs() < 1e-300 || !d.is_finite() {
        return None;
    }
    let mut out = [0.0; 3];
    for (col, o) in out.iter_mut().enumerate() {
        let mut m = a;
        for row in 0..3 {
            m[row][col] = b[row];
        }
        *o = det(&m) / d;
    }
    Some(out)
}

fn residual_norm(rgb: &[f64; 3], target: &[f64; 3]) -> f64 {
    (0..3)
        .map(|k| (rgb[k] - target[k]).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// Levenberg–Marquardt from `c` towards `target`; returns the refined coefficients.
fn refine(mut c: [f64; 3], target: &[f64; 3], iterations: usize) -> [f64; 3] {
    let mut mu = 1e-3;
    let (mut rgb, mut jac) = eval_with_jacobian(&c);
    let mut err = residual_norm(&rgb, target);
    for _ in 0..iterations {
        if err < 1e-7 {
            break;
        }
        let r = [rgb[0] - target[0], rgb[1] - target[1], rgb[2] - target[2]];
        let mut jtj = [[0.0; 3]; 3];
        let mut jtr = [0.0; 3];
        for i in 0..3 {
            for j in 0..3 {
                jtj[i][j] = (0..3).map(|k| jac[k][i] * jac[k][j]).sum();
            }
            jtr[i] = -(0..3).map(|k| jac[k][i] * r[k]).sum::<f64>();
        }
        let mut improved = false;
        for _ in 0..20 {
            let mut damped = jtj;
            for (i, row) in damped.iter_mut().enumerate() {
                row[i] += mu * (jtj[i][i] + 1e-12);
            }
            let Some(step) = solve3(damped, jtr) else {
                mu *= 10.0;
                continue;
            };
            let trial = [c[0] + step[0], c[1] + step[1], c[2] + step[2]];
            let (trgb, tjac) = eval_with_jacobian(&trial);
            let terr = residual_norm(&trgb, target);
            if terr < err {
                c = trial;
                rgb = trgb;
                jac = tjac;
                err = terr;
                mu = (mu * 0.3).max(1e-9);
                improved = true;
                break;
            }
            mu *= 10.0;
        }
        if !improved {
            break;
        }
    }
    c
}

/// Fits sigmoid coefficients whose spectrum has (under D65) the linear Rec.709 colour `rgb`.
fn fit_sigmoid(rgb: [f32; 3]) -> [f32; 3] {
    let target = rgb.map(|v| (v as f64).clamp(1e-4, 1.0 - 1e-4));
    let grey = 0.5;
    let steps = 16;
    let mut c = [0.0f64; 3];
    for k in 1..=steps {
        let t = k as f64 / steps as f64;
        let sub = target.map(|v| grey + t * (v - grey));
        c = refine(c, &sub, if k == steps { 200 } else { 30 });
    }
    c.map(|v| v as f32)
}

/// A reflectance spectrum in [0, 1] whose colour under D65 is `rgb` (components clamped to [0, 1]).
pub fn rgb_reflectance_spectrum(rgb: [f32; 3]) -> Result<Spectrum, UpliftError> {
    if rgb.iter().any(|v| !v.is_finite()) {
        return Err(UpliftError::NotFinite(rgb));
    }
    if rgb.iter().any(|&v| v < 0.0) {
        return Err(UpliftError::Negative(rgb));
    }
    let rgb = rgb.map(|v| v.min(1.0));
    if rgb[0] == rgb[1] && rgb[1] == rgb[2] {
        return Ok(Spectrum::Constant(rgb[0]));
    }
    Ok(Spectrum::Sigmoid {
        coeffs: fit_sigmoid(rgb),
    })
}

/// The coefficients of the sigmoid spectrum [`rgb_reflectance_spectrum`] gives `rgb`; a grey
/// `v` is the constant sigmoid `z = (2v − 1)/√(1 − (2v − 1)²)` (±∞ for black and white).
pub fn rgb_reflectance_coefficients(rgb: [f32; 3]) -> Result<[f32; 3], UpliftError> {
    Ok(match rgb_reflectance_spectrum(rgb)? {
        Spectrum::Sigmoid { coeffs } => coeffs,
        other => {
            let t = (2.0 * other.eval(550.0) as f64 - 1.0).clamp(-1.0, 1.0);
            let z = if t.abs() >= 1.0 {
                f64::INFINITY.copysign(t)
            } else {
                t / (1.0 - t * t).sqrt()
            };
            [0.0, 0.0, z as f32]
        }
    })
}

/// An emission spectrum of colour `rgb` (any magnitude): a sigmoid at half the peak component
/// times D65 normalised to unit luminance, scaled back up (pbrt-v4's RGBIlluminantSpectrum).
pub fn rgb_illuminant_spectrum(rgb: [f32; 3]) -> Result<Spectrum, UpliftError> {
    if rgb.iter().any(|v| !v.is_finite()) {
        return Err(UpliftError::NotFinite(rgb));
    }
    if rgb.iter().any(|&v| v < 0.0) {
        return Err(UpliftError::Negative(rgb));
    }
    let m = rgb.iter().copied().fold(0.0, f32::max);
    if m == 0.0 {
        return Ok(Spectrum::Constant(0.0));
    }
    let scale = 2.0 * m;
    let base = rgb_reflectance_spectrum(rgb.map(|v| v / scale))?;
    let d65 = Spectrum::Illuminant(NamedIlluminant::D65).scaled(tables().d65_to_unit_y);
    Ok(Spectrum::Product(Box::new(base), Box::new(d65)).scaled(scale))
}

/// Evaluates coefficients as [`Spectrum::Sigmoid`] does (kept for tests of the fit).
#[cfg(test)]
fn sigmoid_rgb(c: [f32; 3]) -> [f32; 3] {
    use super::spectrum::sigmoid_spectrum;
    let t = tables();
    let mut rgb = [0.0f32; 3];
    for i in 0..SAMPLES {
        let s = sigmoid_spectrum(&c, LAMBDA_MIN + i as f32);
        for (c, w) in rgb.iter_mut().zip(t.w[i]) {
            *c += s * w;
        }
    }
    rgb
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spectral::{spectrum_to_xyz, xyz_to_rgb};

    #[test]
    fn uplifted_reflectances_round_trip_and_stay_within_0_1() {
        let mut worst = 0.0f32;
        let grid = [0.02f32, 0.2, 0.5, 0.8, 0.98];
        for &r in &grid {
            for &g in &grid {
                for &b in &grid {
                    let rgb = [r, g, b];
                    let s = rgb_reflectance_spectrum(rgb).unwrap();
                    assert!(s.max_value() <= 1.0 && s.min_value() >= 0.0);
                    let back = match &s {
                        Spectrum::Sigmoid { coeffs } => sigmoid_rgb(*coeffs),
                        Spectrum::Constant(v) => [*v; 3],
                        _ => unreachable!(),
                    };
                    for k in 0..3 {
                        worst = worst.max((back[k] - rgb[k]).abs());
                    }
                }
            }
        }
        assert!(worst < 2e-3, "worst round-trip error {worst}");
    }

    #[test]
    fn cornell_mtl_colours_round_trip() {
        for rgb in [
            [0.738598, 0.735424, 0.750545],
            [0.450722, 0.036271, 0.011461],
            [0.118723, 0.382633, 0.024238],
        ] {
            let Spectrum::Sigmoid { coeffs } = rgb_reflectance_spectrum(rgb).unwrap() else {
                panic!()
            };
            let back = sigmoid_rgb(coeffs);
            for k in 0..3 {
                assert!((back[k] - rgb[k]).abs() < 1e-3, "{rgb:?} -> {back:?}");
            }
        }
    }

    #[test]
    fn uplifted_emitters_reproduce_their_colour() {
        let rgb = [20.734_82, 10.865_177, 2.773_89];
        let s = rgb_illuminant_spectrum(rgb).unwrap();
        let back = xyz_to_rgb(spectrum_to_xyz(|l| s.eval(l)));
        for k in 0..3 {
            assert!(
                (back[k] - rgb[k]).abs() < 0.01 * rgb[k] + 1e-3,
                "{back:?} vs {rgb:?}"
            );
        }
    }

    #[test]
    fn bad_colours_are_rejected() {
        assert!(rgb_reflectance_spectrum([f32::NAN, 0.0, 0.0]).is_err());
        assert!(rgb_illuminant_spectrum([-1.0, 0.0, 0.0]).is_err());
    }
}
