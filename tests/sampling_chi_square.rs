//! χ² goodness of fit of every sampling routine against its own density: the Lambertian BSDF
//! (flat and with tilted shading normals, from either side), every BSDF of the shared list
//! (`common::bsdfs`: GGX conductors, rough dielectrics, glossy, at several roughnesses and
//! incident angles), points on emitters against `LightSet::pdf_area`, and emitted directions
//! against the cosine lobe.
//!
//! Our own implementation: samples are binned (directions in cos θ × φ around the geometric
//! normal; points in equal-area sub-triangles of each emitter), expected counts come from
//! integrating the routine's own pdf over each bin, bins expected below 5 are pooled, and the
//! p-value is the regularised upper incomplete gamma function Q(dof/2, χ²/2). A sample in a
//! bin the pdf gives no mass is a failure by itself. The significance level 1 % is shared
//! among all the fits of this file (Šidák), so the file fails by chance once in a hundred runs
//! of different seeds.

mod common;

use common::bsdfs::bsdf_cases;
use imphoton::lights::LightSet;
use imphoton::materials::{Material, ShadingGeometry, TransportMode};
use imphoton::scene::{MaterialDesc, SurfaceDesc};
use imphoton::spectral::{Spectrum, Wavelengths};
use imphoton::util::{Frame, Rng, Vec3};
use std::f64::consts::{PI, TAU};

/// Fits in this file, for the Šidák-corrected significance level.
const FITS: usize = LAMBERTIAN_CASES + LISTED_BSDF_FITS + 2;
const LAMBERTIAN_CASES: usize = 9;
/// Fits of the listed BSDFs: three incident angles each, two more from inside for those that
/// transmit (11 BSDFs, 3 of them transmitting).
const LISTED_BSDF_FITS: usize = 11 * 3 + 3 * 2;

fn significance() -> f64 {
    1.0 - (1.0 - 0.01f64).powf(1.0 / FITS as f64)
}

/// ln Γ(x) for x > 0 (Lanczos approximation, g = 7, 9 terms; relative error ~1e-15).
fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Γ(x)Γ(1 − x) = π / sin(πx).
        return (PI / (PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + G + 0.5;
    for (i, &c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * TAU.ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// The regularised upper incomplete gamma function Q(a, x) = Γ(a, x)/Γ(a): the series of
/// P = 1 − Q below x = a + 1, the continued fraction of Q (modified Lentz) above
/// (Numerical Recipes, §6.2).
fn gamma_q(a: f64, x: f64) -> f64 {
    assert!(a > 0.0 && x >= 0.0);
    if x == 0.0 {
        return 1.0;
    }
    let log_prefactor = -x + a * x.ln() - ln_gamma(a);
    if x < a + 1.0 {
        let (mut term, mut sum, mut ap) = (1.0 / a, 1.0 / a, a);
        for _ in 0..10_000 {
            ap += 1.0;
            term *= x / ap;
            sum += term;
            if term.abs() < sum.abs() * 1e-16 {
                break;
            }
        }
        1.0 - sum * log_prefactor.exp()
    } else {
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let delta = d * c;
            h *= delta;
            if (delta - 1.0).abs() < 1e-16 {
                break;
            }
        }
        log_prefactor.exp() * h
    }
}

/// P(χ²_dof ≥ statistic).
fn chi_square_p_value(statistic: f64, dof: usize) -> f64 {
    gamma_q(dof as f64 / 2.0, statistic / 2.0)
}

/// The outcome of a fit.
#[derive(Debug)]
struct Fit {
    statistic: f64,
    dof: usize,
    p_value: f64,
    /// Samples that fell where the density says there is no mass.
    outside_support: u64,
}

/// Pearson's χ² of `observed` against `expected` counts (which sum to the sample count).
/// Bins expected below 5 are pooled; if the pool is still below 5, the smallest remaining
/// bins join it until it is not.
fn chi_square(observed: &[u64], expected: &[f64]) -> Fit {
    assert_eq!(observed.len(), expected.len());
    let outside_support = observed
        .iter()
        .zip(expected)
        .filter(|&(_, &e)| e <= 0.0)
        .map(|(&o, _)| o)
        .sum();
    let mut bins: Vec<(f64, f64)> = observed
        .iter()
        .zip(expected)
        .filter(|&(_, &e)| e > 0.0)
        .map(|(&o, &e)| (o as f64, e))
        .collect();
    bins.sort_by(|a, b| a.1.total_cmp(&b.1));
    let mut pool = (0.0, 0.0);
    let mut kept = Vec::new();
    for (o, e) in bins {
        if e < 5.0 || (pool.1 > 0.0 && pool.1 < 5.0) {
            pool = (pool.0 + o, pool.1 + e);
        } else {
            kept.push((o, e));
        }
    }
    if pool.1 > 0.0 {
        kept.push(pool);
    }
    let statistic = kept.iter().map(|&(o, e)| (o - e) * (o - e) / e).sum();
    let dof = kept.len().saturating_sub(1).max(1);
    Fit {
        statistic,
        dof,
        p_value: chi_square_p_value(statistic, dof),
        outside_support,
    }
}

fn assert_fits(fit: &Fit, what: &str) {
    eprintln!(
        "{what}: χ² = {:.1}, dof {}, p = {:.4}",
        fit.statistic, fit.dof, fit.p_value
    );
    assert_eq!(
        fit.outside_support, 0,
        "{what}: samples where the pdf is zero"
    );
    assert!(
        fit.p_value >= significance(),
        "{what}: sampling disagrees with its pdf: p = {} < {} ({fit:?})",
        fit.p_value,
        significance()
    );
}

#[test]
fn chi_square_p_values_match_tabulated_quantiles() {
    // 95 % and 99 % quantiles of χ² (Abramowitz & Stegun, table 26.8).
    for (x, dof, p) in [
        (3.841_459, 1, 0.05),
        (5.991_465, 2, 0.05),
        (18.307_04, 10, 0.05),
        (23.209_25, 10, 0.01),
        (124.342_1, 100, 0.05),
        (135.806_7, 100, 0.01),
    ] {
        let got = chi_square_p_value(x, dof);
        assert!((got - p).abs() < 1e-5, "χ²({dof}) at {x}: {got} ≠ {p}");
    }
    // Q(1, x) = e^(−x), and the two branches meet at x = a + 1.
    for x in [0.1, 1.0, 2.0, 7.5, 30.0] {
        assert!((gamma_q(1.0, x) - (-x).exp()).abs() < 1e-12);
    }
    let a = 4.5;
    assert!((gamma_q(a, a + 1.0 - 1e-9) - gamma_q(a, a + 1.0 + 1e-9)).abs() < 1e-8);
    assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-12);
    assert!((ln_gamma(0.5) - PI.sqrt().ln()).abs() < 1e-12);
}

#[test]
fn pooling_keeps_every_bin_expected_at_five_or_more() {
    let expected = [0.5, 1.0, 2.0, 100.0, 200.0, 3.0];
    let observed = [1, 0, 3, 98, 205, 2];
    let fit = chi_square(&observed, &expected);
    // Pool of 0.5+1+2+3 = 6.5 (observed 6) plus the two large bins: 3 bins, 2 dof.
    assert_eq!(fit.dof, 2);
    let manual = (6.0f64 - 6.5).powi(2) / 6.5 + 4.0 / 100.0 + 25.0 / 200.0;
    assert!((fit.statistic - manual).abs() < 1e-12);
    assert_eq!(chi_square(&[3, 1], &[4.0, 0.0]).outside_support, 1);
}

/// Direction bins in (cos θ, φ) around a frame's normal: `nz` uniform in cos θ over [−1, 1]
/// (equal solid angle), `nphi` in φ.
struct DirectionBins {
    frame: Frame,
    nz: usize,
    nphi: usize,
}

impl DirectionBins {
    fn index(&self, w: Vec3) -> usize {
        let l = self.frame.to_local(w);
        let z = (l.z as f64).clamp(-1.0, 1.0);
        let iz = (((z + 1.0) * 0.5 * self.nz as f64) as usize).min(self.nz - 1);
        let phi = (l.y as f64).atan2(l.x as f64).rem_euclid(TAU);
        let ip = ((phi / TAU * self.nphi as f64) as usize).min(self.nphi - 1);
        iz * self.nphi + ip
    }

    /// Expected fraction of samples in each bin: the solid-angle integral of `pdf` by a
    /// midpoint rule on `sub`² points per bin.
    fn expected(&self, pdf: impl Fn(Vec3) -> f64, sub: usize) -> Vec<f64> {
        let mut out = vec![0.0; self.nz * self.nphi];
        let dz = 2.0 / self.nz as f64;
        let dphi = TAU / self.nphi as f64;
        for iz in 0..self.nz {
            for ip in 0..self.nphi {
                let mut sum = 0.0;
                for a in 0..sub {
                    let z = -1.0 + dz * (iz as f64 + (a as f64 + 0.5) / sub as f64);
                    let r = (1.0 - z * z).max(0.0).sqrt();
                    for b in 0..sub {
                        let phi = dphi * (ip as f64 + (b as f64 + 0.5) / sub as f64);
                        let local =
                            Vec3::new((r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32);
                        sum += pdf(self.frame.to_world(local));
                    }
                }
                out[iz * self.nphi + ip] = sum * dz * dphi / (sub * sub) as f64;
            }
        }
        out
    }
}

/// The cases: (label, geometry, outgoing direction).
fn lambertian_cases() -> Vec<(String, ShadingGeometry, Vec3)> {
    let dir = |theta_deg: f32, phi_deg: f32| {
        let (t, p) = (theta_deg.to_radians(), phi_deg.to_radians());
        Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
    };
    let tilted = |deg: f32| ShadingGeometry::new(Vec3::Z, dir(deg, 0.0));
    let flat = tilted(0.0);
    let cases = vec![
        ("flat, normal incidence", flat, dir(0.0, 0.0)),
        ("flat, 60°", flat, dir(60.0, 30.0)),
        ("flat, 89° (grazing)", flat, dir(89.0, 200.0)),
        ("flat, from below", flat, -dir(40.0, 10.0)),
        (
            "shading normal 30° off, wo along ng",
            tilted(30.0),
            dir(0.0, 0.0),
        ),
        (
            "shading normal 30° off, wo 70° away",
            tilted(30.0),
            dir(70.0, 0.0),
        ),
        (
            "shading normal 30° off, from below",
            tilted(30.0),
            -dir(20.0, 90.0),
        ),
        (
            "shading normal 60° off, wo 45°",
            tilted(60.0),
            dir(45.0, 20.0),
        ),
        (
            "shading normal 60° off, wo 80° aside",
            tilted(60.0),
            dir(80.0, 60.0),
        ),
    ];
    assert_eq!(cases.len(), LAMBERTIAN_CASES);
    cases
        .into_iter()
        .map(|(l, g, wo)| (l.to_string(), g, wo))
        .collect()
}

#[test]
fn lambertian_sampling_fits_its_own_pdf() {
    let m = Material::from_desc(
        &MaterialDesc {
            name: "lambertian".into(),
            surface: SurfaceDesc::Diffuse {
                reflectance: Spectrum::Constant(0.5),
            },
            emission: None,
            reflectance_texture: None,
        },
        1.0,
    );
    let n = 400_000u64;
    for (k, (label, g, wo)) in lambertian_cases().into_iter().enumerate() {
        assert!(
            wo.dot(g.ns) * wo.dot(g.ng) > 0.0,
            "{label}: wo must see the lobe"
        );
        let bins = DirectionBins {
            frame: Frame::from_normal(g.ng),
            nz: 16,
            nphi: 32,
        };
        let mut observed = vec![0u64; bins.nz * bins.nphi + 1];
        let mut rng = Rng::new(17, k as u64);
        for _ in 0..n {
            let mut wl = Wavelengths::fixed([550.0; 4]);
            match m.sample(
                wo,
                &g,
                &mut wl,
                rng.next_f32(),
                rng.next_2d(),
                TransportMode::Radiance,
            ) {
                Some(s) => {
                    let pdf = m.pdf(wo, s.wi, &g);
                    // Both recompute cos θ through f32 frames: a few ε apart.
                    assert!(
                        (s.pdf - pdf).abs() <= 1e-5 * pdf + 4.0 * f32::EPSILON,
                        "{label}: sampled pdf {} ≠ pdf() {pdf}",
                        s.pdf
                    );
                    observed[bins.index(s.wi)] += 1;
                }
                // A direction the lobe proposes below the geometric horizon is refused; its
                // share is the mass the pdf does not integrate to.
                None => observed[bins.nz * bins.nphi] += 1,
            }
        }
        let mut expected = bins.expected(|w| m.pdf(wo, w, &g) as f64, 12);
        let mass: f64 = expected.iter().sum();
        assert!(mass <= 1.0 + 1e-3, "{label}: pdf integrates to {mass}");
        expected.push((1.0 - mass).max(0.0));
        let expected: Vec<f64> = expected.iter().map(|p| p * n as f64).collect();
        assert_fits(
            &chi_square(&observed, &expected),
            &format!("Lambertian, {label}"),
        );
    }
}

/// Emitters of different shapes, areas, powers and orientations, one sliver among them, and
/// a triangle that does not emit.
fn emitters() -> (Vec<[Vec3; 3]>, Vec<Vec3>, LightSet) {
    let tris = vec![
        [
            Vec3::ZERO,
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(0.0, 2.0, 0.0),
        ],
        [
            Vec3::new(5.0, 0.0, 0.0),
            Vec3::new(6.0, 0.0, 0.0),
            Vec3::new(5.2, 1.0, 0.0),
        ],
        [
            Vec3::new(0.0, 5.0, 0.0),
            Vec3::new(3.0, 5.0, 0.0),
            Vec3::new(1.5, 5.001, 0.0),
        ],
        [
            Vec3::new(-4.0, 0.0, 1.0),
            Vec3::new(-4.0, 4.0, 3.0),
            Vec3::new(-8.0, 0.0, -2.0),
        ],
        [
            Vec3::new(9.0, 9.0, 9.0),
            Vec3::new(10.0, 9.0, 9.0),
            Vec3::new(9.0, 10.0, 9.0),
        ],
    ];
    let normals: Vec<Vec3> = tris
        .iter()
        .map(|t| (t[1] - t[0]).cross(t[2] - t[0]).normalize())
        .collect();
    let emitting = |radiance: Option<f32>| {
        Material::from_desc(
            &MaterialDesc {
                name: "emitter".into(),
                surface: SurfaceDesc::Black,
                emission: radiance.map(Spectrum::Constant),
                reflectance_texture: None,
            },
            1.0,
        )
    };
    let materials = vec![
        emitting(Some(1.0)),
        emitting(Some(4.0)),
        emitting(Some(100.0)),
        emitting(Some(0.25)),
        emitting(None),
    ];
    let lights = LightSet::build(&tris, &normals, &[0, 1, 2, 3, 4], &materials).unwrap();
    (tris, normals, lights)
}

#[test]
fn light_points_fit_the_area_pdf() {
    let (tris, normals, lights) = emitters();
    let area = |t: &[Vec3; 3]| 0.5 * (t[1] - t[0]).cross(t[2] - t[0]).length() as f64;
    // The density integrates to 1 over the emitters and is zero elsewhere.
    let total: f64 = (0..tris.len())
        .map(|i| lights.pdf_area(i as u32) as f64 * area(&tris[i]))
        .sum();
    assert!((total - 1.0).abs() < 1e-5, "∫ pdf_area dA = {total}");
    assert_eq!(lights.pdf_area(4), 0.0);

    // Each triangle cut into k² equal-area sub-triangles: (i, j, upper) with i + j + upper < k.
    let k = 6usize;
    let per_tri = 2 * k * k;
    let bin_of = |prim: usize, p: Vec3, p_error: Vec3| -> usize {
        // Barycentrics in f64 (the sliver is ill-conditioned in f32).
        let t = tris[prim].map(|v| v.as_dvec3());
        let (e1, e2, d) = (t[1] - t[0], t[2] - t[0], p.as_dvec3() - t[0]);
        let (a, b, c) = (e1.dot(e1), e1.dot(e2), e2.dot(e2));
        let (r1, r2) = (d.dot(e1), d.dot(e2));
        let det = a * c - b * b;
        let b1 = (c * r1 - b * r2) / det;
        let b2 = (a * r2 - b * r1) / det;
        // The sample's own error bound, in barycentric units of the triangle's least height.
        let longest = e1.length().max(e2.length()).max((t[2] - t[1]).length());
        let least_height = e1.cross(e2).length() / longest;
        let slack = 2.0 * p_error.as_dvec3().length() / least_height + 1e-9;
        assert!(
            b1 > -slack && b2 > -slack && b1 + b2 < 1.0 + slack,
            "point {p} is off its triangle {prim} ({b1}, {b2}, slack {slack})"
        );
        let (u, v) = (b1.clamp(0.0, 1.0) * k as f64, b2.clamp(0.0, 1.0) * k as f64);
        let (mut i, mut j) = ((u as usize).min(k - 1), (v as usize).min(k - 1));
        let mut upper = usize::from(u - i as f64 + v - j as f64 > 1.0);
        // Points on the far edge round into a cell that does not exist; the nearest does.
        if i + j + upper >= k {
            upper = 0;
            while i + j >= k {
                if i > j { i -= 1 } else { j -= 1 }
            }
        }
        prim * per_tri + (i * k + j) * 2 + upper
    };
    let mut expected = vec![0.0; tris.len() * per_tri];
    let n = 600_000u64;
    for prim in 0..tris.len() {
        let p = lights.pdf_area(prim as u32) as f64 * area(&tris[prim]) / (k * k) as f64;
        for i in 0..k {
            for j in 0..k - i {
                expected[prim * per_tri + (i * k + j) * 2] = p * n as f64;
                if i + j + 1 < k {
                    expected[prim * per_tri + (i * k + j) * 2 + 1] = p * n as f64;
                }
            }
        }
    }
    let mut observed = vec![0u64; expected.len()];
    let mut rng = Rng::new(23, 1);
    for _ in 0..n {
        let lp = lights.sample_point(rng.next_f32(), rng.next_2d());
        let prim = lp.prim as usize;
        assert_eq!(lp.pdf_area, lights.pdf_area(lp.prim), "pdf of the sample");
        assert!((lp.n - normals[prim]).length() < 1e-6, "emitting side");
        let off_plane = (lp.p - tris[prim][0]).dot(normals[prim]).abs();
        assert!(
            off_plane <= lp.p_error.length() + 1e-6,
            "p_error must bound {off_plane}"
        );
        observed[bin_of(prim, lp.p, lp.p_error)] += 1;
    }
    assert_fits(
        &chi_square(&observed, &expected),
        "light points vs pdf_area",
    );
}

#[test]
fn emitted_directions_fit_the_cosine_lobe() {
    let (_, _, lights) = emitters();
    let n = 400_000u64;
    let (nz, nphi) = (16, 32);
    let mut observed = vec![0u64; nz * nphi];
    let mut rng = Rng::new(29, 2);
    for _ in 0..n {
        let by_power = lights.selection_by_power();
        let (lp, dir, pdf, _) =
            lights.sample_emission(&by_power, rng.next_f32(), rng.next_2d(), rng.next_2d());
        let cos = dir.dot(lp.n);
        assert!(
            (pdf - cos.max(0.0) / std::f32::consts::PI).abs() < 1e-5,
            "pdf of the direction"
        );
        // Bin in the emitter's own frame: the local distribution is the same cosine lobe for
        // every emitter.
        let bins = DirectionBins {
            frame: Frame::from_normal(lp.n),
            nz,
            nphi,
        };
        observed[bins.index(dir)] += 1;
    }
    let bins = DirectionBins {
        frame: Frame::from_normal(Vec3::Z),
        nz,
        nphi,
    };
    let expected: Vec<f64> = bins
        .expected(|w| w.z.max(0.0) as f64 / PI, 12)
        .iter()
        .map(|p| p * n as f64)
        .collect();
    assert_fits(
        &chi_square(&observed, &expected),
        "emitted directions vs cos θ/π",
    );
}

#[test]
fn the_fit_rejects_a_density_ten_percent_off_in_exponent() {
    // Power check: cosine samples judged against cos^1.1 (normalised) must fail clearly, so
    // a pass above means the samplers agree with their pdfs to better than that.
    let n = 400_000u64;
    let bins = DirectionBins {
        frame: Frame::from_normal(Vec3::Z),
        nz: 16,
        nphi: 32,
    };
    let mut observed = vec![0u64; bins.nz * bins.nphi];
    let mut rng = Rng::new(31, 3);
    for _ in 0..n {
        observed[bins.index(imphoton::sampling::cosine_hemisphere(rng.next_2d()))] += 1;
    }
    let exponent = 1.1;
    let expected: Vec<f64> = bins
        .expected(
            |w| (exponent + 1.0) / TAU * (w.z.max(0.0) as f64).powf(exponent),
            12,
        )
        .iter()
        .map(|p| p * n as f64)
        .collect();
    let fit = chi_square(&observed, &expected);
    eprintln!(
        "cosine samples vs cos^1.1: χ² = {:.1}, p = {:.2e}",
        fit.statistic, fit.p_value
    );
    assert!(fit.p_value < 1e-6 * significance(), "{fit:?}");
}

/// Direction bins that resolve narrow lobes about either pole (GGX transmission through a
/// nearly index-matched interface is a few degrees wide): per hemisphere, `nx` bins uniform
/// in `x = √(1 − |cos θ|)` (so about uniform in θ near the pole), `nphi` in φ.
struct PolarBins {
    frame: Frame,
    nx: usize,
    nphi: usize,
}

impl PolarBins {
    fn len(&self) -> usize {
        2 * self.nx * self.nphi
    }

    fn index(&self, w: Vec3) -> usize {
        let l = self.frame.to_local(w);
        let z = (l.z as f64).clamp(-1.0, 1.0);
        let x = (1.0 - z.abs()).max(0.0).sqrt();
        let ix = ((x * self.nx as f64) as usize).min(self.nx - 1);
        let phi = (l.y as f64).atan2(l.x as f64).rem_euclid(TAU);
        let ip = ((phi / TAU * self.nphi as f64) as usize).min(self.nphi - 1);
        (usize::from(z < 0.0) * self.nx + ix) * self.nphi + ip
    }

    /// The solid-angle integral of `pdf` over each bin, `sub`² midpoints per bin, with
    /// dω = 2x dx dφ.
    fn expected(&self, pdf: impl Fn(Vec3) -> f64, sub: usize) -> Vec<f64> {
        let mut out = vec![0.0; self.len()];
        let (dx, dphi) = (1.0 / self.nx as f64, TAU / self.nphi as f64);
        for side in 0..2 {
            for ix in 0..self.nx {
                for ip in 0..self.nphi {
                    let mut sum = 0.0;
                    for a in 0..sub {
                        let x = dx * (ix as f64 + (a as f64 + 0.5) / sub as f64);
                        let z = (1.0 - x * x) * if side == 0 { 1.0 } else { -1.0 };
                        let r = (1.0 - z * z).max(0.0).sqrt();
                        for b in 0..sub {
                            let phi = dphi * (ip as f64 + (b as f64 + 0.5) / sub as f64);
                            let local =
                                Vec3::new((r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32);
                            sum += pdf(self.frame.to_world(local)) * 2.0 * x;
                        }
                    }
                    out[(side * self.nx + ix) * self.nphi + ip] =
                        sum * dx * dphi / (sub * sub) as f64;
                }
            }
        }
        out
    }
}

#[test]
fn every_listed_bsdf_samples_its_own_pdf_at_several_angles() {
    let dir = |theta_deg: f32, phi_deg: f32| {
        let (t, p) = (theta_deg.to_radians(), phi_deg.to_radians());
        Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
    };
    let g = ShadingGeometry::new(Vec3::Z, Vec3::Z);
    let n = 200_000u64;
    let mut fits = 0;
    for (k, case) in bsdf_cases().into_iter().enumerate() {
        let m = &case.material;
        let mut incident = vec![dir(5.0, 10.0), dir(45.0, 100.0), dir(78.0, 250.0)];
        if case.transmits {
            incident.extend([-dir(30.0, 40.0), -dir(60.0, 300.0)]);
        }
        for (a, wo) in incident.into_iter().enumerate() {
            let label = format!("{}, wo θ {:.0}°", case.label, wo.z.acos().to_degrees());
            let bins = PolarBins {
                frame: Frame::from_normal(g.ng),
                nx: 12,
                nphi: 18,
            };
            let mut observed = vec![0u64; bins.len() + 1];
            let mut rng = Rng::new(41, (k * 8 + a) as u64);
            for _ in 0..n {
                let mut wl = Wavelengths::fixed([550.0; 4]);
                match m.sample(
                    wo,
                    &g,
                    &mut wl,
                    rng.next_f32(),
                    rng.next_2d(),
                    TransportMode::Radiance,
                ) {
                    Some(s) => {
                        assert!(!s.delta, "{label}: a listed BSDF sampled a delta lobe");
                        let pdf = m.pdf(wo, s.wi, &g);
                        assert!(
                            (s.pdf - pdf).abs() <= 2e-3 * pdf + 1e-5,
                            "{label}: sampled pdf {} ≠ pdf() {pdf}",
                            s.pdf
                        );
                        observed[bins.index(s.wi)] += 1;
                    }
                    None => observed[bins.len()] += 1,
                }
            }
            // Peaked lobes make the quadrature of the refused share (1 − mass) uncertain by
            // ~1e-3, so it is checked on its own, and the directions given one was sampled
            // are fitted against the pdf normalised over its support.
            let expected = bins.expected(|w| m.pdf(wo, w, &g) as f64, 40);
            let mass: f64 = expected.iter().sum();
            assert!(mass <= 1.0 + 2e-3, "{label}: pdf integrates to {mass}");
            let refused = observed.pop().unwrap_or(0) as f64 / n as f64;
            let sigma = (refused * (1.0 - refused) / n as f64).sqrt();
            assert!(
                (refused - (1.0 - mass).max(0.0)).abs() < 4.0 * sigma + 3e-3,
                "{label}: {refused} of samples refused, the pdf misses {}",
                1.0 - mass
            );
            let kept = n as f64 * (1.0 - refused);
            let expected: Vec<f64> = expected.iter().map(|p| p / mass * kept).collect();
            assert_fits(&chi_square(&observed, &expected), &label);
            fits += 1;
        }
    }
    assert_eq!(
        fits, LISTED_BSDF_FITS,
        "update LISTED_BSDF_FITS with the list"
    );
}
