//! Unit tests of the BSDFs: reciprocity, energy balance, Snell's law, TIR, dispersion.

use super::*;
use crate::scene::IorDesc;
use crate::util::Rng;

fn material(surface: SurfaceDesc) -> Material {
    Material::from_desc(
        &MaterialDesc {
            name: "test".into(),
            surface,
            emission: None,
            reflectance_texture: None,
        },
        1.0,
    )
}

fn flat() -> ShadingGeometry {
    ShadingGeometry::new(Vec3::Z, Vec3::Z)
}

/// Clear glass of index 1.5 in air.
fn glass() -> Material {
    material(SurfaceDesc::Dielectric {
        ior: IorDesc::Constant(1.5),
        ior_outside: 1.0,
        absorption: None,
    })
}

fn wl() -> Wavelengths {
    Wavelengths::fixed([450.0, 520.0, 600.0, 680.0])
}

#[test]
fn lambertian_is_reciprocal_and_its_albedo_equals_its_reflectance() {
    let m = material(SurfaceDesc::Diffuse {
        reflectance: Spectrum::Constant(0.6),
    });
    let g = flat();
    let mut rng = Rng::new(1, 1);
    let wo = Vec3::new(0.3, -0.2, 0.8).normalize();
    let wi = Vec3::new(-0.5, 0.1, 0.4).normalize();
    assert_eq!(m.eval(wo, wi, &g, &wl()), m.eval(wi, wo, &g, &wl()));
    let n = 50_000;
    let mut albedo = 0.0f64;
    for _ in 0..n {
        let mut w = wl();
        let s = m
            .sample(
                wo,
                &g,
                &mut w,
                rng.next_f32(),
                rng.next_2d(),
                TransportMode::Radiance,
            )
            .unwrap();
        assert!((s.pdf - m.pdf(wo, s.wi, &g)).abs() < 1e-5);
        albedo += (s.f[0] * s.wi.z.abs() / s.pdf) as f64 / n as f64;
    }
    assert!((albedo - 0.6).abs() < 1e-4, "{albedo}");
}

#[test]
fn lambertian_is_two_sided_but_never_transmits() {
    let m = material(SurfaceDesc::Diffuse {
        reflectance: Spectrum::Constant(0.5),
    });
    let g = flat();
    let below = Vec3::new(0.1, 0.2, -0.9).normalize();
    let above = Vec3::new(0.1, -0.2, 0.9).normalize();
    assert!(m.eval(below, Vec3::new(0.0, 0.6, -0.8), &g, &wl())[0] > 0.0);
    assert_eq!(m.eval(below, above, &g, &wl()), SampledSpectrum::ZERO);
}

#[test]
fn dielectric_reflection_plus_transmission_conserves_energy() {
    let m = glass();
    let g = flat();
    for &cos in &[1.0f32, 0.7, 0.3, 0.05] {
        let wo = Vec3::new((1.0 - cos * cos).sqrt(), 0.0, cos);
        let fr = fresnel_dielectric(cos, 1.5);
        // Deterministic lobe choice: uc just below and above F.
        let mut w = wl();
        let r = m
            .sample(
                wo,
                &g,
                &mut w,
                fr * 0.5,
                [0.5, 0.5],
                TransportMode::Importance,
            )
            .unwrap();
        let t = m
            .sample(
                wo,
                &g,
                &mut w,
                fr + (1.0 - fr) * 0.5,
                [0.5, 0.5],
                TransportMode::Importance,
            )
            .unwrap();
        let weight = |s: &BsdfSample| s.f[0] * s.wi.dot(g.ns).abs() / s.pdf;
        // Each lobe's estimator weight is 1: E = F·1 + (1−F)·1 = 1.
        assert!((weight(&r) - 1.0).abs() < 1e-5 && (weight(&t) - 1.0).abs() < 1e-5);
        // Snell: sin θt = sin θi / η.
        let sin_t = (1.0 - t.wi.z * t.wi.z).sqrt();
        assert!((sin_t - (1.0 - cos * cos).sqrt() / 1.5).abs() < 1e-5);
        assert!(t.wi.z < 0.0 && r.wi.z > 0.0);
        // In radiance mode transmission carries 1/η².
        let tr = m
            .sample(
                wo,
                &g,
                &mut w,
                fr + (1.0 - fr) * 0.5,
                [0.5, 0.5],
                TransportMode::Radiance,
            )
            .unwrap();
        assert!((weight(&tr) - 1.0 / 2.25).abs() < 1e-5);
    }
}

#[test]
fn fresnel_split_weighs_both_lobes_by_their_probabilities_and_never_splits_total_reflection() {
    let m = glass();
    let g = flat();
    for &cos in &[1.0f32, 0.7, 0.3, 0.05] {
        let wo = Vec3::new((1.0 - cos * cos).sqrt(), 0.0, cos);
        let fr = fresnel_dielectric(cos, 1.5);
        let [r, t] = m
            .fresnel_split(wo, &g, &mut wl(), TransportMode::Radiance)
            .expect("both lobes outside the critical angle");
        assert!(r.lobe.contains(LobeFlags::REFLECTION) && t.lobe.contains(LobeFlags::TRANSMISSION));
        assert!((r.pdf - fr).abs() < 1e-6 && (r.pdf + t.pdf - 1.0).abs() < 1e-6);
        // f·|cos| is each lobe's share of the throughput: F, and (1 − F)/η² for radiance.
        let share = |s: &BsdfSample| s.f[0] * s.wi.dot(g.ns).abs();
        assert!((share(&r) - fr).abs() < 1e-5, "{} {fr}", share(&r));
        assert!((share(&t) - (1.0 - fr) / 2.25).abs() < 1e-5);
    }
    let theta = 50f32.to_radians();
    let inside = Vec3::new(theta.sin(), 0.0, -theta.cos());
    assert!(
        m.fresnel_split(inside, &g, &mut wl(), TransportMode::Radiance)
            .is_none()
    );
    let mirror = material(SurfaceDesc::Mirror {
        reflectance: Spectrum::Constant(1.0),
    });
    assert!(
        mirror
            .fresnel_split(Vec3::Z, &g, &mut wl(), TransportMode::Radiance)
            .is_none()
    );
}

#[test]
fn dielectric_totally_reflects_beyond_the_critical_angle() {
    let m = glass();
    let g = flat();
    // Inside the glass (below the outward normal), 50° from the normal; critical angle 41.8°.
    let theta = 50f32.to_radians();
    let wo = Vec3::new(theta.sin(), 0.0, -theta.cos());
    for k in 0..10 {
        let mut w = wl();
        let s = m
            .sample(
                wo,
                &g,
                &mut w,
                k as f32 / 10.0,
                [0.5, 0.5],
                TransportMode::Radiance,
            )
            .unwrap();
        assert!(s.wi.z < 0.0, "must stay inside");
        assert!((s.f[0] * s.wi.z.abs() / s.pdf - 1.0).abs() < 1e-5);
    }
}

#[test]
fn dispersive_dielectric_terminates_secondary_wavelengths() {
    let m = material(SurfaceDesc::Dielectric {
        ior: IorDesc::Cauchy {
            a: 1.5,
            b_um2: 0.01,
        },
        ior_outside: 1.0,
        absorption: None,
    });
    let mut w = wl();
    let _ = m.sample(
        Vec3::new(0.0, 0.6, 0.8),
        &flat(),
        &mut w,
        0.9,
        [0.5, 0.5],
        TransportMode::Radiance,
    );
    assert!(w.secondary_terminated());
    let plain = material(SurfaceDesc::Dielectric {
        ior: IorDesc::Constant(1.5),
        ior_outside: 1.0,
        absorption: None,
    });
    let mut w2 = wl();
    let _ = plain.sample(
        Vec3::new(0.0, 0.6, 0.8),
        &flat(),
        &mut w2,
        0.9,
        [0.5, 0.5],
        TransportMode::Radiance,
    );
    assert!(!w2.secondary_terminated());
}

#[test]
fn mirror_reflects_about_the_normal_with_its_reflectance() {
    let m = material(SurfaceDesc::Mirror {
        reflectance: Spectrum::Constant(0.9),
    });
    let wo = Vec3::new(0.6, 0.0, 0.8);
    let mut w = wl();
    let s = m
        .sample(
            wo,
            &flat(),
            &mut w,
            0.5,
            [0.5, 0.5],
            TransportMode::Radiance,
        )
        .unwrap();
    assert!((s.wi - Vec3::new(-0.6, 0.0, 0.8)).length() < 1e-6);
    assert!((s.f[0] * s.wi.z / s.pdf - 0.9).abs() < 1e-6);
}
