//! Energy conservation and reciprocity of every BSDF: Lambertian (with and without shading
//! normals, in both transport modes), mirror, and smooth dielectric in radiance and importance
//! mode, whose sampled lobe weights must sum to what an independent Fresnel computation says;
//! and every BSDF of the shared list (`common::bsdfs`: GGX conductors, rough dielectrics,
//! glossy): reciprocity, albedo bounds, the white furnace against GGX's single-scattering
//! albedo, rough dielectric reflection + transmission ≤ 1, and the smooth limit α → 0.

mod common;

use common::bsdfs::bsdf_cases;

use imphoton::materials::{
    BsdfSample, Ggx, Material, ShadingGeometry, TransportMode, fresnel_dielectric,
    shading_normal_correction,
};
use imphoton::sampling::uniform_sphere;
use imphoton::scene::{ConductorFresnel, IorDesc, MaterialDesc, SurfaceDesc};
use imphoton::spectral::{Spectrum, Wavelengths};
use imphoton::util::{Rng, Vec3};

fn material(surface: SurfaceDesc) -> Material {
    Material::from_desc(
        &MaterialDesc {
            name: "under test".into(),
            surface,
            emission: None,
            reflectance_texture: None,
        },
        1.0,
    )
}

fn lambertian(albedo: f32) -> Material {
    material(SurfaceDesc::Diffuse {
        reflectance: Spectrum::Constant(albedo),
    })
}

fn wavelengths(lambda: f32) -> Wavelengths {
    Wavelengths::fixed([lambda; 4])
}

/// Geometries the tests run on: flat, and with the shading normal tilted 30° and 60° away
/// from the geometric one (as interpolated normals on a coarse mesh are).
fn geometries() -> Vec<ShadingGeometry> {
    let tilt = |deg: f32| {
        let a = deg.to_radians();
        ShadingGeometry::new(Vec3::Z, Vec3::new(a.sin(), 0.0, a.cos()))
    };
    vec![tilt(0.0), tilt(30.0), tilt(60.0)]
}

/// Throughput factor `f·|cos θᵢ|/pdf` of a sample (shading cosine, as the integrators use).
fn weight(s: &BsdfSample, g: &ShadingGeometry) -> f32 {
    s.f[0] * s.wi.dot(g.ns).abs() / s.pdf
}

#[test]
fn lambertian_is_reciprocal_for_every_pair_of_directions() {
    let m = lambertian(0.7);
    let wl = wavelengths(550.0);
    let mut rng = Rng::new(1, 1);
    let mut nonzero = 0;
    for g in geometries() {
        for _ in 0..100_000 {
            let wo = uniform_sphere(rng.next_2d());
            let wi = uniform_sphere(rng.next_2d());
            let (a, b) = (m.eval(wo, wi, &g, &wl), m.eval(wi, wo, &g, &wl));
            assert_eq!(a, b, "f({wo}, {wi}) ≠ f({wi}, {wo}) for {g:?}");
            nonzero += usize::from(!a.is_black());
        }
    }
    assert!(
        nonzero > 50_000,
        "the pairs must exercise the lobe ({nonzero})"
    );
}

/// ∫ f(wo, wi) |wi·ns| dωᵢ over the sphere by a midpoint rule in (cos θ, φ) around `ng`.
fn albedo_by_quadrature(m: &Material, wo: Vec3, g: &ShadingGeometry) -> f64 {
    let wl = wavelengths(550.0);
    let (nz, nphi) = (1024, 1024);
    let frame = imphoton::util::Frame::from_normal(g.ng);
    let mut sum = 0.0f64;
    for i in 0..nz {
        let z = -1.0 + (i as f64 + 0.5) * 2.0 / nz as f64;
        let r = (1.0 - z * z).sqrt();
        for j in 0..nphi {
            let phi = (j as f64 + 0.5) * std::f64::consts::TAU / nphi as f64;
            let local = Vec3::new((r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32);
            let wi = frame.to_world(local);
            sum += m.eval(wo, wi, g, &wl)[0] as f64 * wi.dot(g.ns).abs() as f64;
        }
    }
    sum * 2.0 * std::f64::consts::TAU / (nz * nphi) as f64
}

#[test]
fn lambertian_never_reflects_more_than_its_albedo_and_exactly_it_when_flat() {
    let albedo = 0.8;
    let m = lambertian(albedo);
    for (k, g) in geometries().into_iter().enumerate() {
        for theta_deg in [0.0f32, 30.0, 60.0, 85.0, 89.9] {
            for side in [1.0f32, -1.0] {
                let t = theta_deg.to_radians();
                let wo = Vec3::new(-t.sin(), 0.0, side * t.cos());
                if (wo.dot(g.ns) * side) <= 0.0 {
                    continue;
                }
                let a = albedo_by_quadrature(&m, wo, &g);
                // The midpoint rule's error here is below 1e-5; the lobe's cut at the
                // geometric horizon only removes energy.
                assert!(
                    a <= albedo as f64 + 1e-4,
                    "geometry {k}, θo {theta_deg}°, side {side}: albedo {a} > {albedo}"
                );
                if k == 0 {
                    assert!(
                        (a - albedo as f64).abs() < 1e-4,
                        "flat, θo {theta_deg}°: albedo {a} ≠ {albedo}"
                    );
                }
            }
        }
    }
}

#[test]
fn lambertian_sampling_weights_average_to_at_most_the_albedo() {
    // E[f·cos/pdf] over the sampled directions (failed samples weigh 0) is the albedo the
    // integrators actually see; it must equal the reflectance when flat and never exceed it.
    let albedo = 0.6f32;
    let m = lambertian(albedo);
    let mut rng = Rng::new(2, 2);
    let n = 200_000;
    for (k, g) in geometries().into_iter().enumerate() {
        let wo = Vec3::new(0.3, 0.2, 0.9).normalize();
        let mut sum = 0.0f64;
        let mut sum2 = 0.0f64;
        for _ in 0..n {
            let mut wl = wavelengths(550.0);
            let w = m
                .sample(
                    wo,
                    &g,
                    &mut wl,
                    rng.next_f32(),
                    rng.next_2d(),
                    TransportMode::Radiance,
                )
                .map_or(0.0, |s| weight(&s, &g) as f64);
            assert!(
                w <= albedo as f64 * (1.0 + 1e-5),
                "one weight {w} exceeds ρ"
            );
            sum += w;
            sum2 += w * w;
        }
        let mean = sum / n as f64;
        let se = ((sum2 / n as f64 - mean * mean).max(0.0) / n as f64).sqrt();
        eprintln!("lambertian geometry {k}: mean weight {mean:.6} ± {se:.2e}");
        if k == 0 {
            // Every weight is exactly ρ when flat.
            assert!((mean - albedo as f64).abs() < 1e-5, "{mean}");
        } else {
            assert!(mean <= albedo as f64 + 4.5 * se, "{mean} ± {se}");
        }
    }
}

#[test]
fn lambertian_with_shading_normals_transports_the_same_in_both_modes() {
    // A light path that scatters at x from wl (towards the light) into wc (towards the
    // camera) must carry what the camera path carries the other way, once each side's
    // geometric cosine at x is accounted for (Veach 1997, §5.3):
    //   radiance:   f(wc, wl)·|wl·ns|                    · |wc·ng|
    //   importance: f(wl, wc)·|wc·ns|·correction(wl, wc) · |wl·ng|
    let m = lambertian(0.5);
    let wl_set = wavelengths(550.0);
    let mut rng = Rng::new(3, 3);
    let mut checked = 0;
    for g in geometries() {
        for _ in 0..50_000 {
            let (w_light, w_cam) = (uniform_sphere(rng.next_2d()), uniform_sphere(rng.next_2d()));
            let f_rad = m.eval(w_cam, w_light, &g, &wl_set)[0];
            let f_imp = m.eval(w_light, w_cam, &g, &wl_set)[0];
            if f_rad == 0.0 {
                assert_eq!(f_imp, 0.0);
                continue;
            }
            let radiance = f_rad * w_light.dot(g.ns).abs() * w_cam.dot(g.ng).abs();
            let importance = f_imp
                * w_cam.dot(g.ns).abs()
                * shading_normal_correction(w_light, w_cam, &g)
                * w_light.dot(g.ng).abs();
            assert!(
                (radiance - importance).abs() <= 1e-5 * radiance.max(1e-6),
                "{radiance} vs {importance} for {w_light}, {w_cam}, {g:?}"
            );
            checked += 1;
        }
    }
    assert!(checked > 20_000);
    // Without shading normals the correction is exactly 1.
    let flat = geometries()[0];
    let (a, b) = (
        Vec3::new(0.3, 0.1, 0.9).normalize(),
        Vec3::new(-0.5, 0.2, 0.4).normalize(),
    );
    assert_eq!(shading_normal_correction(a, b, &flat), 1.0);
}

#[test]
fn mirror_reflects_its_reflectance_and_retraces_its_own_path() {
    let rho = 0.9f32;
    let m = material(SurfaceDesc::Mirror {
        reflectance: Spectrum::Constant(rho),
    });
    let g = geometries()[0];
    let mut rng = Rng::new(4, 4);
    for _ in 0..100_000 {
        let wo = uniform_sphere(rng.next_2d());
        if wo.z.abs() < 1e-3 {
            continue;
        }
        for mode in [TransportMode::Radiance, TransportMode::Importance] {
            let mut wl = wavelengths(550.0);
            let s = m
                .sample(wo, &g, &mut wl, rng.next_f32(), rng.next_2d(), mode)
                .expect("a mirror reflects every direction off the horizon");
            assert!(s.delta);
            assert!(
                (weight(&s, &g) - rho).abs() < 1e-5 * rho,
                "{}",
                weight(&s, &g)
            );
            assert!(s.wi.z * wo.z > 0.0, "stays on its side");
            // Reciprocity of a delta lobe: reflecting the result gives the start back, with
            // the same weight.
            let back = m
                .sample(s.wi, &g, &mut wl, rng.next_f32(), rng.next_2d(), mode)
                .unwrap();
            assert!((back.wi - wo).length() < 1e-5, "{} vs {wo}", back.wi);
            assert!((weight(&back, &g) - weight(&s, &g)).abs() < 1e-6);
        }
        // A delta lobe has no value or density for any pair of directions.
        assert!(m.eval(wo, -wo, &g, &wavelengths(550.0)).is_black());
        assert_eq!(m.pdf(wo, -wo, &g), 0.0);
    }
}

/// Fresnel reflectance and transmittance from the amplitude coefficients of the s and p
/// polarisations, for light from index `n_i` at incidence cos θᵢ onto index `n_t`:
/// (R, T, cos θₜ), with T the transmitted power fraction (n_t cos θₜ)/(n_i cos θᵢ)·|t|²,
/// and `None` for cos θₜ under total internal reflection.
fn fresnel_from_amplitudes(cos_i: f64, n_i: f64, n_t: f64) -> (f64, f64, Option<f64>) {
    let sin_t = n_i / n_t * (1.0 - cos_i * cos_i).sqrt();
    if sin_t >= 1.0 {
        return (1.0, 0.0, None);
    }
    let cos_t = (1.0 - sin_t * sin_t).sqrt();
    let r_s = (n_i * cos_i - n_t * cos_t) / (n_i * cos_i + n_t * cos_t);
    let r_p = (n_t * cos_i - n_i * cos_t) / (n_t * cos_i + n_i * cos_t);
    let t_s = 2.0 * n_i * cos_i / (n_i * cos_i + n_t * cos_t);
    let t_p = 2.0 * n_i * cos_i / (n_t * cos_i + n_i * cos_t);
    let power = n_t * cos_t / (n_i * cos_i);
    let r = 0.5 * (r_s * r_s + r_p * r_p);
    let t = 0.5 * power * (t_s * t_s + t_p * t_p);
    (r, t, Some(cos_t))
}

/// How much f32 arithmetic may move Fresnel's R at cos θᵢ = `cos_i`: its rounding of
/// sin²θ = 1 − cos²θ (a few ε absolute) is a perturbation of cos θᵢ by about 4ε/cos θᵢ, which
/// near the critical angle, where R's slope is unbounded, moves R by far more than ε.
fn f32_sensitivity(cos_i: f64, n_i: f64, n_t: f64) -> f64 {
    let delta = 4.0 * f32::EPSILON as f64 / cos_i;
    let r = |c: f64| fresnel_from_amplitudes(c.clamp(0.0, 1.0), n_i, n_t).0;
    (r(cos_i + delta) - r(cos_i - delta)).abs()
}

/// Interfaces under test: (label, IOR model inside, index outside, wavelength).
fn interfaces() -> Vec<(&'static str, IorDesc, f32, f32)> {
    vec![
        ("glass in air", IorDesc::Constant(1.5), 1.0, 550.0),
        ("water in glass", IorDesc::Constant(1.33), 1.5, 550.0),
        (
            "PMMA (Sellmeier) at 450 nm",
            IorDesc::Sellmeier {
                b: [1.1819, 0.0, 0.0],
                c_um2: [0.011313, 0.0, 0.0],
            },
            1.0,
            450.0,
        ),
        (
            "SF11 (Sellmeier) at 700 nm",
            IorDesc::Sellmeier {
                b: [1.737_597, 0.313_747_35, 1.898_781],
                c_um2: [0.013_188_707, 0.062_306_814, 155.236_3],
            },
            1.0,
            700.0,
        ),
    ]
}

#[test]
fn dielectric_lobe_weights_sum_to_what_fresnel_predicts_in_both_modes() {
    let g = geometries()[0];
    let mut checked_tir = 0;
    for (label, ior, outside, lambda) in interfaces() {
        let n_inside = ior.eval(lambda) as f64;
        let m = material(SurfaceDesc::Dielectric {
            ior: ior.clone(),
            ior_outside: outside,
            absorption: None,
        });
        for k in 0..200 {
            let cos_i = (k as f64 + 0.5) / 200.0;
            for entering in [true, false] {
                let (n_i, n_t) = if entering {
                    (outside as f64, n_inside)
                } else {
                    (n_inside, outside as f64)
                };
                let sin_i = (1.0 - cos_i * cos_i).sqrt();
                let side = if entering { 1.0 } else { -1.0 };
                let wo = Vec3::new(sin_i as f32, 0.0, (side * cos_i) as f32);
                let (r, t, cos_t) = fresnel_from_amplitudes(cos_i, n_i, n_t);
                let what = format!("{label}, cos θᵢ {cos_i:.4}, entering {entering}");
                assert!((r + t - 1.0).abs() < 1e-9, "{what}: R + T = {}", r + t);
                let fr = fresnel_dielectric(cos_i as f32, (n_t / n_i) as f32) as f64;
                let slack = 2e-5 + f32_sensitivity(cos_i, n_i, n_t);
                assert!((fr - r).abs() < slack, "{what}: F {fr} vs {r}");

                let sample = |uc: f32, mode| {
                    let mut wl = wavelengths(lambda);
                    m.sample(wo, &g, &mut wl, uc, [0.5, 0.5], mode)
                };
                // uc just above 0 picks reflection whenever F > 0.
                let refl = sample(1e-7, TransportMode::Radiance).expect("reflection");
                assert!((refl.pdf as f64 - r).abs() < slack, "{what}");
                assert!((weight(&refl, &g) - 1.0).abs() < 1e-4, "{what}");
                assert!((refl.wi - Vec3::new(-wo.x, 0.0, wo.z)).length() < 1e-5);
                match cos_t {
                    None => {
                        // Total internal reflection: every lobe choice reflects.
                        let s = sample(0.999_999, TransportMode::Importance).unwrap();
                        assert!(s.wi.z * wo.z > 0.0 && (s.pdf - 1.0).abs() < 1e-6, "{what}");
                        checked_tir += 1;
                    }
                    Some(cos_t) => {
                        if r > 1.0 - 1e-4 {
                            continue;
                        }
                        let imp = sample(0.999_999, TransportMode::Importance).unwrap();
                        let rad = sample(0.999_999, TransportMode::Radiance).unwrap();
                        assert!((imp.pdf as f64 - t).abs() < slack, "{what}");
                        // Snell: nᵢ sin θᵢ = nₜ sin θₜ, on the other side.
                        assert!(imp.wi.z * wo.z < 0.0, "{what}: must cross");
                        assert!(((imp.wi.z.abs() as f64) - cos_t).abs() < 1e-4, "{what}");
                        assert!(imp.wi.y.abs() < 1e-6 && imp.wi.x < 0.0, "{what}: plane");
                        // Importance: R·1 + T·1 = 1. Radiance: transmission carries
                        // (nᵢ/nₜ)², as radiance/n² is what is conserved.
                        let (w_r, w_imp, w_rad) = (
                            weight(&refl, &g) as f64,
                            weight(&imp, &g) as f64,
                            weight(&rad, &g) as f64,
                        );
                        let expected_sum = r * w_r + t * w_imp;
                        assert!((expected_sum - 1.0).abs() < 1e-4, "{what}: {expected_sum}");
                        assert!((w_imp - 1.0).abs() < 1e-4, "{what}: {w_imp}");
                        let eta2 = (n_t / n_i).powi(2);
                        assert!((w_rad * eta2 - 1.0).abs() < 1e-4, "{what}: {w_rad}");
                        assert!((rad.eta as f64 - n_t / n_i).abs() < 1e-5, "{what}");

                        // Reciprocity: going back along the refracted ray retraces wo with the
                        // same Fresnel transmittance (importance weights equal both ways, and
                        // radiance weights differ exactly by the two media's n²).
                        let mut wl = wavelengths(lambda);
                        let back = m
                            .sample(
                                imp.wi,
                                &g,
                                &mut wl,
                                0.999_999,
                                [0.5, 0.5],
                                TransportMode::Importance,
                            )
                            .expect("the reverse of a refraction refracts");
                        // Reversal is ill-conditioned near grazing incidence: an error δ in
                        // cos θₜ returns as (nₜ² cos θₜ)/(nᵢ² cos θᵢ)·δ in cos θᵢ, and Fresnel's
                        // slope is unbounded at the critical angle, so the reverse lobe is
                        // checked against Fresnel at the direction it actually started from.
                        let condition = (n_t * n_t * cos_t) / (n_i * n_i * cos_i);
                        assert!(
                            (back.wi - wo).length() < 1e-5 * condition.max(1.0) as f32,
                            "{what}: {} vs {wo}",
                            back.wi
                        );
                        let cos_back = imp.wi.z.abs() as f64;
                        let (_, t_back, _) = fresnel_from_amplitudes(cos_back, n_t, n_i);
                        let slack = 2e-5 + f32_sensitivity(cos_back, n_t, n_i);
                        assert!((back.pdf as f64 - t_back).abs() < slack, "{what}");
                        let back_rad = m
                            .sample(
                                imp.wi,
                                &g,
                                &mut wl,
                                0.999_999,
                                [0.5, 0.5],
                                TransportMode::Radiance,
                            )
                            .unwrap();
                        let product = w_rad * weight(&back_rad, &g) as f64;
                        assert!((product - 1.0).abs() < 1e-3, "{what}: {product}");
                    }
                }
            }
        }
    }
    assert!(
        checked_tir > 100,
        "total internal reflection must be exercised"
    );
}

/// ∫ f(wo, wi) |wi·ns| dωᵢ in importance mode (what a light path carries on), by the midpoint
/// rule of [`albedo_by_quadrature`] with `cos θ = ±(1 − x²)` steps that resolve peaked lobes.
fn importance_albedo(m: &Material, wo: Vec3, g: &ShadingGeometry) -> f64 {
    let wl = wavelengths(550.0);
    let (nx, nphi) = (1200, 720);
    let frame = imphoton::util::Frame::from_normal(g.ng);
    let mut sum = 0.0f64;
    for side in [1.0f64, -1.0] {
        for i in 0..nx {
            let x = (i as f64 + 0.5) / nx as f64;
            let z = side * (1.0 - x * x);
            let dz = 2.0 * x / nx as f64;
            let r = (1.0 - z * z).max(0.0).sqrt();
            for j in 0..nphi {
                let phi = (j as f64 + 0.5) * std::f64::consts::TAU / nphi as f64;
                let local = Vec3::new((r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32);
                let wi = frame.to_world(local);
                let f = m.eval_mode(wo, wi, g, &wl, TransportMode::Importance)[0] as f64;
                sum += f * wi.dot(g.ns).abs() as f64 * dz;
            }
        }
    }
    sum * std::f64::consts::TAU / nphi as f64
}

/// Mean and standard error of the importance-mode throughput weights of `n` samples (a
/// refused sample weighs 0), and the largest single weight.
fn sampled_albedo(
    m: &Material,
    wo: Vec3,
    g: &ShadingGeometry,
    n: usize,
    seed: u64,
) -> (f64, f64, f64) {
    let mut rng = Rng::new(seed, 9);
    let (mut sum, mut sum2, mut largest) = (0.0f64, 0.0f64, 0.0f64);
    for _ in 0..n {
        let mut wl = wavelengths(550.0);
        let w = m
            .sample(
                wo,
                g,
                &mut wl,
                rng.next_f32(),
                rng.next_2d(),
                TransportMode::Importance,
            )
            .map_or(0.0, |s| weight(&s, g) as f64);
        sum += w;
        sum2 += w * w;
        largest = largest.max(w);
    }
    let mean = sum / n as f64;
    (
        mean,
        ((sum2 / n as f64 - mean * mean).max(0.0) / n as f64).sqrt(),
        largest,
    )
}

fn incident(theta_deg: f32, below: bool) -> Vec3 {
    let t = theta_deg.to_radians();
    Vec3::new(
        t.sin(),
        0.2 * t.sin(),
        if below { -t.cos() } else { t.cos() },
    )
    .normalize()
}

#[test]
fn every_listed_bsdf_is_reciprocal_in_the_adjoint_sense() {
    // f*(wo, wi) = f(wi, wo): the importance-mode value equals the radiance-mode value with
    // the directions swapped (for reflection both modes agree and f is symmetric).
    let wl = wavelengths(550.0);
    for case in bsdf_cases() {
        let m = &case.material;
        let mut rng = Rng::new(7, 7);
        let mut nonzero = 0;
        for g in geometries().into_iter().take(2) {
            for _ in 0..40_000 {
                let (wo, wi) = (uniform_sphere(rng.next_2d()), uniform_sphere(rng.next_2d()));
                let adjoint = m.eval_mode(wo, wi, &g, &wl, TransportMode::Importance)[0];
                let swapped = m.eval_mode(wi, wo, &g, &wl, TransportMode::Radiance)[0];
                assert!(
                    (adjoint - swapped).abs() <= 2e-3 * adjoint.max(swapped) + 2e-5,
                    "{}: f*({wo}, {wi}) = {adjoint} but f({wi}, {wo}) = {swapped}",
                    case.label
                );
                if !case.transmits {
                    let forward = m.eval(wo, wi, &g, &wl)[0];
                    assert!((forward - swapped).abs() <= 2e-3 * forward.max(swapped) + 1e-6);
                }
                nonzero += usize::from(adjoint > 0.0);
            }
        }
        assert!(
            nonzero > 1_000,
            "{}: the pairs must exercise the lobe ({nonzero})",
            case.label
        );
    }
}

#[test]
fn every_listed_bsdf_reflects_at_most_its_albedo_bound() {
    let g = geometries()[0];
    for (k, case) in bsdf_cases().into_iter().enumerate() {
        let m = &case.material;
        for theta in [0.0f32, 40.0, 70.0, 85.0] {
            for below in [false, true] {
                if below && !case.transmits {
                    continue;
                }
                let wo = incident(theta, below);
                let a = importance_albedo(m, wo, &g);
                let (mean, se, largest) = sampled_albedo(m, wo, &g, 100_000, k as u64);
                let what = format!(
                    "{}, θo {theta}°{}",
                    case.label,
                    if below { " inside" } else { "" }
                );
                eprintln!("{what}: albedo {a:.5} by quadrature, {mean:.5} ± {se:.1e} sampled");
                assert!(
                    a <= case.max_albedo + 5e-3,
                    "{what}: albedo {a} > {}",
                    case.max_albedo
                );
                assert!(
                    mean <= case.max_albedo + 4.5 * se + 1e-4,
                    "{what}: sampled {mean}"
                );
                // The estimator and the integral agree (sampling is unbiased for the albedo).
                assert!(
                    (mean - a).abs() < 4.5 * se + 5e-3,
                    "{what}: {mean} ± {se} vs {a}"
                );
                if case.white_conductor || case.transmits {
                    // F·G/G1 (and for glass, importance weights G/G1): no sample gains energy.
                    assert!(largest <= 1.0 + 1e-4, "{what}: a sample weighs {largest}");
                }
            }
        }
    }
}

/// GGX's single-scattering albedo of a white conductor at `wo`, integrated over microfacet
/// normals: `∫ D(m) G(wo, wi(m)) (wo·m) / cos θo dωm` over normals whose mirror direction
/// stays above the surface (dωᵢ = 4 (wo·m) dωm), independent of the BSDF's own assembly.
fn ggx_albedo_over_normals(alpha: f32, wo: Vec3) -> f64 {
    let ggx = Ggx::new(alpha);
    let (nx, nphi) = (3000, 720);
    let mut sum = 0.0f64;
    for i in 0..nx {
        let x = (i as f64 + 0.5) / nx as f64;
        let c = 1.0 - x * x;
        let s = (1.0 - c * c).max(0.0).sqrt();
        for j in 0..nphi {
            let phi = (j as f64 + 0.5) * std::f64::consts::TAU / nphi as f64;
            let m = Vec3::new((s * phi.cos()) as f32, (s * phi.sin()) as f32, c as f32);
            let cos_om = wo.dot(m) as f64;
            if cos_om <= 0.0 {
                continue;
            }
            let wi = 2.0 * wo.dot(m) * m - wo;
            if wi.z <= 0.0 {
                continue;
            }
            sum +=
                ggx.d(m) as f64 * ggx.g(wo, wi) as f64 * cos_om / wo.z as f64 * 2.0 * x / nx as f64;
        }
    }
    sum * std::f64::consts::TAU / nphi as f64
}

#[test]
fn white_furnace_conductor_keeps_at_most_one_and_matches_ggx_single_scattering() {
    let g = geometries()[0];
    for case in bsdf_cases().into_iter().filter(|c| c.white_conductor) {
        let alpha = case.material.roughness().expect("a rough conductor");
        for theta in [0.0f32, 30.0, 60.0, 80.0] {
            let wo = incident(theta, false);
            let reference = ggx_albedo_over_normals(alpha, wo);
            let a = importance_albedo(&case.material, wo, &g);
            let (mean, se, _) = sampled_albedo(&case.material, wo, &g, 200_000, 3);
            eprintln!(
                "{}, θo {theta}°: GGX albedo {reference:.5}, BSDF quadrature {a:.5}, sampled {mean:.5} ± {se:.1e}",
                case.label
            );
            assert!(
                reference <= 1.0 + 1e-3 && a <= 1.0 + 5e-3,
                "{}: gains energy",
                case.label
            );
            assert!(
                (a - reference).abs() < 5e-3,
                "{}, θo {theta}°: {a} vs {reference}",
                case.label
            );
            assert!(
                (mean - reference).abs() < 4.5 * se + 2e-3,
                "{}: {mean} ± {se}",
                case.label
            );
        }
    }
    // Rougher loses more to the missing multiple scattering, and smooth loses nothing.
    let wo = incident(60.0, false);
    assert!(ggx_albedo_over_normals(0.7, wo) < ggx_albedo_over_normals(0.1, wo));
    assert!(ggx_albedo_over_normals(0.01, wo) > 0.995);
}

#[test]
fn rough_dielectric_reflection_plus_transmission_is_at_most_one_from_either_side() {
    let g = geometries()[0];
    for case in bsdf_cases().into_iter().filter(|c| c.transmits) {
        for theta in [0.0f32, 30.0, 50.0, 75.0, 88.0] {
            for below in [false, true] {
                let wo = incident(theta, below);
                let a = importance_albedo(&case.material, wo, &g);
                let (mean, se, largest) = sampled_albedo(&case.material, wo, &g, 100_000, 5);
                assert!(
                    a <= 1.0 + 5e-3,
                    "{}, θ {theta}° below {below}: R + T = {a}",
                    case.label
                );
                assert!(
                    mean <= 1.0 + 4.5 * se,
                    "{}: sampled R + T = {mean}",
                    case.label
                );
                assert!(
                    largest <= 1.0 + 1e-4,
                    "{}: a sample weighs {largest}",
                    case.label
                );
            }
        }
    }
}

#[test]
fn vanishing_roughness_reaches_the_mirror_and_smooth_glass() {
    let g = geometries()[0];
    let conductor = |alpha: f32| {
        material(SurfaceDesc::RoughConductor {
            roughness: alpha,
            fresnel: ConductorFresnel::Reflectance(Spectrum::Constant(0.9)),
        })
    };
    let glass = |alpha: f32| {
        material(SurfaceDesc::RoughDielectric {
            roughness: alpha,
            ior: IorDesc::Constant(1.5),
            ior_outside: 1.0,
            absorption: None,
        })
    };
    let smooth_glass = material(SurfaceDesc::Dielectric {
        ior: IorDesc::Constant(1.5),
        ior_outside: 1.0,
        absorption: None,
    });
    let mirror = material(SurfaceDesc::Mirror {
        reflectance: Spectrum::Constant(0.9),
    });
    let mut rng = Rng::new(11, 11);
    for theta in [10.0f32, 45.0, 70.0] {
        let wo = incident(theta, false);
        // Below the smooth limit the lobes are the delta lobes themselves.
        for uc in [0.01f32, 0.5, 0.99] {
            let mut wl = wavelengths(550.0);
            let (a, b) = (
                conductor(1e-4).sample(wo, &g, &mut wl, uc, [0.3, 0.6], TransportMode::Radiance),
                mirror.sample(wo, &g, &mut wl, uc, [0.3, 0.6], TransportMode::Radiance),
            );
            let (a, b) = (a.unwrap(), b.unwrap());
            assert!(
                a.delta
                    && (a.wi - b.wi).length() < 1e-6
                    && (weight(&a, &g) - weight(&b, &g)).abs() < 1e-6
            );
            let (a, b) = (
                glass(1e-4).sample(wo, &g, &mut wl, uc, [0.3, 0.6], TransportMode::Radiance),
                smooth_glass.sample(wo, &g, &mut wl, uc, [0.3, 0.6], TransportMode::Radiance),
            );
            let (a, b) = (a.unwrap(), b.unwrap());
            assert!(
                a.delta
                    && (a.wi - b.wi).length() < 1e-6
                    && (weight(&a, &g) - weight(&b, &g)).abs() < 1e-6
            );
        }
        // Just above it, the GGX lobes converge to them: directions within a degree, the
        // mirror's weight, Fresnel's split between reflection and transmission.
        let mirror_dir = Vec3::new(-wo.x, -wo.y, wo.z);
        let fresnel = fresnel_dielectric(wo.z, 1.5) as f64;
        let (n, mut w_conductor, mut reflected, mut w_glass) = (20_000, 0.0f64, 0.0f64, 0.0f64);
        let mut near_mirror = 0.0f64;
        let mut refused = 0usize;
        for _ in 0..n {
            let mut wl = wavelengths(550.0);
            let s = conductor(0.003).sample(
                wo,
                &g,
                &mut wl,
                rng.next_f32(),
                rng.next_2d(),
                TransportMode::Radiance,
            );
            let Some(s) = s else {
                refused += 1;
                continue;
            };
            assert!(!s.delta);
            // GGX has long tails (P(θm > t) = α²/(α² + tan²t)): 99 % within 5°.
            near_mirror +=
                f64::from(u8::from(s.wi.dot(mirror_dir) > 5f32.to_radians().cos())) / n as f64;
            w_conductor += weight(&s, &g) as f64 / n as f64;
            let s = glass(0.003).sample(
                wo,
                &g,
                &mut wl,
                rng.next_f32(),
                rng.next_2d(),
                TransportMode::Importance,
            );
            let Some(s) = s else {
                refused += 1;
                continue;
            };
            if s.wi.z > 0.0 {
                reflected += 1.0 / n as f64;
            }
            w_glass += weight(&s, &g) as f64 / n as f64;
        }
        assert!(
            refused < n / 1000,
            "θ {theta}°: {refused} of {n} samples refused"
        );
        assert!(
            near_mirror > 0.99,
            "θ {theta}°: {near_mirror} within 5° of the mirror"
        );
        assert!(
            (w_conductor - 0.9).abs() < 2e-3,
            "θ {theta}°: {w_conductor}"
        );
        assert!(
            (w_glass - 1.0).abs() < 3e-3,
            "θ {theta}°: R + T = {w_glass}"
        );
        let se = (fresnel * (1.0 - fresnel) / n as f64).sqrt();
        assert!(
            (reflected - fresnel).abs() < 4.5 * se + 1e-3,
            "θ {theta}°: R {reflected} vs {fresnel}"
        );
    }
}
