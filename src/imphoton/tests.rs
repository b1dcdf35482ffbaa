//! Tests of the imphoton map: queries agree with brute force, build is order-independent.

use super::*;
use crate::util::Rng;

fn random_imphotons(rng: &mut Rng, n: usize) -> Vec<Imphoton> {
    (0..n)
        .map(|i| {
            let up = rng.next_f32() < 0.7;
            let n = if up {
                Vec3::Y
            } else {
                Vec3::new(0.0, 0.0, 1.0)
            };
            Imphoton {
                position: Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 100.0 - 50.0,
                normal: n,
                shading_normal: n,
                pixel_and_flags: i as u32,
                weight: [1.0, 2.0, 3.0, i as f32],
                clip: ClipRegion::unclipped(3.0),
                glossy: None,
            }
        })
        .collect()
}

fn build(map: &ImphotonMap, radius: f32, parts: &[&[Imphoton]]) {
    map.clear_part(0, 1);
    map.set_radius(radius);
    for p in parts {
        map.count(p);
    }
    map.prefix_sum().unwrap();
    for p in parts {
        map.scatter(p);
    }
}

#[test]
fn gathers_agree_with_brute_force_and_never_count_twice() {
    let mut rng = Rng::new(9, 9);
    let imps = random_imphotons(&mut rng, 20_000);
    // Split across "threads" to exercise the parallel build path.
    let (a, b) = imps.split_at(7_000);
    // A tiny table forces bucket collisions between the cells of one query.
    for capacity in [20_000usize, 20_000 * 4] {
        let map = ImphotonMap::new(capacity);
        let radius = 3.0;
        build(&map, radius, &[a, b]);
        assert_eq!(map.len(), imps.len());
        for _ in 0..500 {
            let y = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 100.0 - 50.0;
            let wi = Vec3::new(0.2, 0.9, 0.3).normalize();
            let mut got: Vec<u32> = Vec::new();
            map.gather(
                y,
                Vec3::Y,
                wi,
                |Visit {
                     pixel_and_flags: px,
                     weight: w,
                     ..
                 }| {
                    assert_eq!(w[3], px as f32);
                    got.push(px)
                },
            );
            got.sort();
            let mut want: Vec<u32> = imps
                .iter()
                .filter(|i| {
                    (i.position - y).length_squared() < radius * radius
                        && i.normal.dot(Vec3::Y) >= NORMAL_COMPATIBILITY
                })
                .map(|i| i.pixel_and_flags)
                .collect();
            want.sort();
            assert_eq!(got, want);
        }
    }
}

/// A map of radius 1 holding one upward-facing imphoton at the origin, clipped as given.
fn single_imphoton_map(outward: Vec3, distance: f32) -> ImphotonMap {
    let imp = Imphoton {
        position: Vec3::ZERO,
        normal: Vec3::Y,
        shading_normal: Vec3::Y,
        pixel_and_flags: 3,
        weight: [1.0; 4],
        clip: ClipRegion::one_line(1.0, ClipLine { outward, distance }),
        glossy: None,
    };
    let map = ImphotonMap::new(4);
    build(&map, 1.0, &[&[imp]]);
    map
}

#[test]
fn light_from_behind_a_surface_does_not_gather() {
    let map = single_imphoton_map(Vec3::Z, f32::INFINITY);
    assert_eq!(
        map.gather(Vec3::new(0.1, 0.0, 0.0), Vec3::Y, Vec3::Y, |_| {}),
        1
    );
    // The querying surface faces the other way (the far side of a thin wall).
    assert_eq!(
        map.gather(Vec3::new(0.1, 0.0, 0.0), -Vec3::Y, -Vec3::Y, |_| {}),
        0
    );
    // Out of range.
    assert_eq!(
        map.gather(Vec3::new(1.1, 0.0, 0.0), Vec3::Y, Vec3::Y, |_| {}),
        0
    );
}

#[test]
fn octahedral_normals_round_trip_closely() {
    let mut rng = Rng::new(4, 4);
    for _ in 0..10_000 {
        let v = crate::sampling::uniform_sphere(rng.next_2d());
        let back = oct_decode(oct_encode(v));
        assert!(back.dot(v) > 0.999_999 - 1e-6, "{v} -> {back}");
    }
    for v in [Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z] {
        assert!(oct_decode(oct_encode(v)).dot(v) > 0.999_99);
    }
}

#[test]
fn map_memory_stays_within_72_bytes_per_imphoton() {
    // 16 + 32 bytes read by every gather, 16 of clip side, ≤ 2 buckets of 4 bytes.
    for n in [1000usize, 65_536, 100_000] {
        let map = ImphotonMap::new(n);
        assert!(
            map.bytes_per_imphoton() <= 72.0,
            "{n}: {}",
            map.bytes_per_imphoton()
        );
    }
}

#[test]
fn a_clipped_disc_ignores_light_beyond_its_edge_and_reports_its_inner_area() {
    let map = single_imphoton_map(Vec3::X, 0.5);
    let hits = |x: f32, z: f32| {
        let mut inner = -1.0;
        let n = map.gather(Vec3::new(x, 0.0, z), Vec3::Y, Vec3::Y, |v| inner = v.inner);
        (n, inner)
    };
    // Beyond the clip line (x > 0.5) nothing gathers, even within the radius.
    assert_eq!(hits(0.6, 0.0).0, 0);
    assert_eq!(hits(0.4, 0.0).0, 1);
    assert_eq!(hits(-0.9, 0.0).0, 1);
    // Inside r/√2 the inner factor is the area ratio of the clipped discs over 2.
    let (n, inner) = hits(-0.1, 0.1);
    assert_eq!(n, 1);
    let want = clipped_disc_area(1.0, 0.5) / (2.0 * clipped_disc_area(0.5f32.sqrt(), 0.5));
    assert!((inner - want).abs() < 1e-6, "{inner} vs {want}");
    // Between r/√2 and r it is 0.
    assert_eq!(hits(-0.8, 0.0), (1, 0.0));
}

#[test]
fn clipped_disc_area_runs_from_half_to_the_whole_disc() {
    let pi = std::f32::consts::PI;
    assert!((clipped_disc_area(2.0, 0.0) - 2.0 * pi).abs() < 1e-5);
    assert_eq!(clipped_disc_area(2.0, 2.0), 4.0 * pi);
    assert_eq!(clipped_disc_area(2.0, f32::INFINITY), 4.0 * pi);
    // Monotone in the distance, and against a Monte Carlo count of the disc's points.
    let mut rng = Rng::new(3, 3);
    let (mut inside, mut kept) = (0u32, 0u32);
    while inside < 200_000 {
        let (x, y) = (rng.next_f32() * 2.0 - 1.0, rng.next_f32() * 2.0 - 1.0);
        if x * x + y * y < 1.0 {
            inside += 1;
            kept += (x <= 0.3) as u32;
        }
    }
    let mc = pi * kept as f32 / inside as f32;
    // Binomial standard error of the fraction, times π, at 4 sigma.
    let p = kept as f32 / inside as f32;
    let bound = 4.0 * pi * (p * (1.0 - p) / inside as f32).sqrt();
    assert!((clipped_disc_area(1.0, 0.3) - mc).abs() < bound);
    let mut last = 0.0;
    for k in 0..=20 {
        let a = clipped_disc_area(1.0, k as f32 / 20.0);
        assert!(a >= last);
        last = a;
    }
}

#[test]
fn clipped_estimates_near_a_surface_edge_are_not_darkened() {
    // A surface x ≥ 0 (the square [0, 4]², normal +y) lit uniformly: light vertices spread
    // evenly over it, so every imphoton's density estimate has expectation 1. Imphotons lie
    // between the edge x = 0 and 2 radii from it, away from the square's other sides.
    let radius = 1.0f32;
    let mut rng = Rng::new(17, 1);
    let place = |rng: &mut Rng, clipped: bool| -> Vec<Imphoton> {
        (0..2000)
            .map(|i| {
                let x = 2.0 * rng.next_f32();
                let (clip_distance, gain) = if clipped && x < radius {
                    let full = std::f32::consts::PI * radius * radius;
                    (x, full / clipped_disc_area(radius, x))
                } else {
                    (f32::INFINITY, 1.0)
                };
                Imphoton {
                    position: Vec3::new(x, 0.0, 1.5 + rng.next_f32()),
                    normal: Vec3::Y,
                    shading_normal: Vec3::Y,
                    pixel_and_flags: i,
                    weight: [gain; 4],
                    clip: ClipRegion::one_line(
                        radius,
                        ClipLine {
                            outward: -Vec3::X,
                            distance: clip_distance,
                        },
                    ),
                    glossy: None,
                }
            })
            .collect()
    };
    let light_vertices = 400_000u32;
    let density = light_vertices as f32 / 16.0;
    let near_edge_mean = |imps: &[Imphoton], rng: &mut Rng| {
        let map = ImphotonMap::new(imps.len());
        build(&map, radius, &[imps]);
        let mut sums = vec![0.0f64; imps.len()];
        for _ in 0..light_vertices {
            let y = Vec3::new(4.0 * rng.next_f32(), 0.0, 4.0 * rng.next_f32());
            map.gather(
                y,
                Vec3::Y,
                Vec3::Y,
                |Visit {
                     pixel_and_flags: px,
                     weight: w,
                     ..
                 }| { sums[px as usize] += w[0] as f64 },
            );
        }
        let norm = (std::f32::consts::PI * radius * radius * density) as f64;
        let near: Vec<f64> = imps
            .iter()
            .zip(&sums)
            .filter(|(imp, _)| imp.position.x < 0.5 * radius)
            .map(|(_, s)| s / norm)
            .collect();
        near.iter().sum::<f64>() / near.len() as f64
    };
    // One estimate counts the light vertices in its (clipped) disc, a Poisson number of mean
    // density·A, so its standard deviation is 1/√(density·A) ≤ 1/√(density·πr²/2); the mean
    // over many imphotons, however correlated, is no noisier than one of them.
    let sd = 1.0 / (density as f64 * std::f64::consts::PI * 0.5).sqrt();
    let clipped = near_edge_mean(&place(&mut rng, true), &mut rng);
    assert!(
        (clipped - 1.0).abs() < 5.0 * sd,
        "clipped: {clipped} (sd ≤ {sd})"
    );
    // Unclipped, the discs overhang the edge and lose a third of their light on average.
    let unclipped = near_edge_mean(&place(&mut rng, false), &mut rng);
    eprintln!(
        "near-edge mean estimate: clipped {clipped:.4}, unclipped {unclipped:.4} (sd ≤ {sd:.4})"
    );
    assert!(unclipped < 1.0 - 20.0 * sd, "unclipped: {unclipped}");
}

#[test]
fn glossy_records_round_trip_and_cost_twelve_bytes_more_only_where_asked() {
    let glossy = GlossyRecord {
        wo: Vec3::new(0.3, 0.8, -0.2).normalize(),
        material: 7,
        uv: [0.25, 3.75],
    };
    let imp = |g: Option<GlossyRecord>, pixel: u32| Imphoton {
        position: Vec3::new(0.01 * pixel as f32, 0.0, 0.0),
        normal: Vec3::Y,
        shading_normal: Vec3::Y,
        pixel_and_flags: pixel | if pixel == 2 { SECONDARY_TERMINATED } else { 0 },
        weight: [0.5; 4],
        clip: ClipRegion::unclipped(1.0),
        glossy: g,
    };
    let map = ImphotonMap::with_glossy(4);
    build(&map, 1.0, &[&[imp(Some(glossy), 2), imp(None, 1)]]);
    let mut seen = Vec::new();
    map.gather(Vec3::ZERO, Vec3::Y, Vec3::Y, |v| {
        seen.push((v.pixel_and_flags, v.glossy));
    });
    seen.sort_by_key(|s| s.0 & !SECONDARY_TERMINATED);
    assert_eq!(seen.len(), 2);
    assert_eq!(seen[0], (1, None));
    assert_eq!(
        seen[1].0,
        2 | SECONDARY_TERMINATED,
        "flags survive the glossy bit"
    );
    let back = seen[1].1.expect("the glossy record");
    assert_eq!(back.material, 7);
    assert!(back.wo.dot(glossy.wo) > 0.999_99);
    // Texture coordinates keep their fraction (textures repeat) to 2⁻¹⁶.
    assert!((back.uv[0] - 0.25).abs() < 1e-4 && (back.uv[1] - 0.75).abs() < 1e-4);
    for n in [1000usize, 65_536] {
        let extra = ImphotonMap::with_glossy(n).bytes_per_imphoton()
            - ImphotonMap::new(n).bytes_per_imphoton();
        // Two quotients of integers differ by 12 up to f64 rounding of each.
        assert!((extra - 12.0).abs() < 1e-9, "{n}: {extra}");
    }
    // A map without glossy storage keeps Lambertian records only (the glossy one weighs 0).
    let plain = ImphotonMap::new(4);
    build(&plain, 1.0, &[&[imp(Some(glossy), 2)]]);
    plain.gather(Vec3::ZERO, Vec3::Y, Vec3::Y, |v| {
        assert!(v.glossy.is_none() && v.weight == [0.0; 4]);
    });
}

#[test]
fn a_twice_clipped_record_gathers_exactly_its_region_and_reports_its_areas() {
    let radius = 1.0;
    let line = |a: f32, distance: f32| ClipLine {
        outward: Vec3::new(a.cos(), 0.0, a.sin()),
        distance,
    };
    let clip = ClipRegion::two_lines(radius, 0.8, Vec3::Y, line(0.3, 0.2), line(2.0, 0.5));
    let imp = Imphoton {
        position: Vec3::new(3.0, 0.0, 3.0),
        normal: Vec3::Y,
        shading_normal: Vec3::Y,
        pixel_and_flags: 5 | SECONDARY_TERMINATED,
        weight: [1.0; 4],
        clip,
        glossy: None,
    };
    let map = ImphotonMap::new(4);
    build(&map, radius, &[&[imp]]);
    let mut rng = Rng::new(6, 1);
    let (mut inside, mut inner_hits) = (0, 0);
    for _ in 0..20_000 {
        let offset = Vec3::new(rng.next_f32() - 0.5, 0.0, rng.next_f32() - 0.5) * 2.2;
        let mut seen = None;
        map.gather(imp.position + offset, Vec3::Y, Vec3::Y, |v| seen = Some(v));
        // Points within 1e-4 of the region's border may fall either way (octahedral lines).
        let near_border = [clip.lines[0], clip.lines[1]]
            .iter()
            .any(|l| (offset.dot(l.outward) - l.distance).abs() < 1e-4)
            || (offset.length() - clip.radius).abs() < 1e-4;
        if near_border {
            continue;
        }
        assert_eq!(seen.is_some(), clip.contains(offset), "{offset}");
        if let Some(v) = seen {
            inside += 1;
            assert_eq!(v.pixel_and_flags, 5 | SECONDARY_TERMINATED);
            assert_eq!(v.area, clip.area);
            if 2.0 * offset.length_squared() < clip.radius * clip.radius {
                inner_hits += 1;
                assert!((v.inner - clip.area / (2.0 * clip.inner_area)).abs() < 1e-6);
            } else {
                assert_eq!(v.inner, 0.0);
            }
        }
    }
    assert!(inside > 1000 && inner_hits > 100, "{inside} {inner_hits}");
}

#[test]
fn estimates_on_a_dot_smaller_than_the_disc_are_not_darkened() {
    // A 1×1 dot lit uniformly, gathered with radius 2.5: every disc overhangs it on all four
    // sides. Light vertices spread evenly over the dot, so every imphoton's density estimate
    // has expectation 1 when its region is the part of its disc on the dot.
    let radius = 2.5f32;
    let grid =
        crate::world::clip_tests::grid_of(&crate::world::clip_tests::square(0.0, 0.0, 1.0), radius);
    let mut rng = Rng::new(23, 4);
    let place = |rng: &mut Rng, nearest_only: bool| -> Vec<Imphoton> {
        (0..2000)
            .map(|i| {
                let position = Vec3::new(rng.next_f32(), 0.0, rng.next_f32());
                let mut clip = grid.clip_region(position, Vec3::Y, radius);
                if nearest_only {
                    clip = ClipRegion::one_line(radius, clip.lines[0]);
                }
                let gain = std::f32::consts::PI * radius * radius / clip.area;
                Imphoton {
                    position,
                    normal: Vec3::Y,
                    shading_normal: Vec3::Y,
                    pixel_and_flags: i,
                    weight: [gain; 4],
                    clip,
                    glossy: None,
                }
            })
            .collect()
    };
    let light_vertices = 200_000u32;
    let density = light_vertices as f64;
    let mean_estimate = |imps: &[Imphoton], rng: &mut Rng| {
        let map = ImphotonMap::new(imps.len());
        build(&map, radius, &[imps]);
        let mut sums = vec![0.0f64; imps.len()];
        for _ in 0..light_vertices {
            let y = Vec3::new(rng.next_f32(), 0.0, rng.next_f32());
            map.gather(y, Vec3::Y, Vec3::Y, |v| {
                sums[v.pixel_and_flags as usize] += v.weight[0] as f64
            });
        }
        let norm = std::f64::consts::PI * (radius * radius) as f64 * density;
        let (mut sum, mut sd_sum) = (0.0, 0.0);
        for (imp, s) in imps.iter().zip(&sums) {
            sum += s / norm;
            sd_sum += 1.0 / (density * imp.clip.area as f64).sqrt();
        }
        (sum / imps.len() as f64, sd_sum / imps.len() as f64)
    };
    // One estimate is a Poisson count of mean density·A over density·A: its standard
    // deviation is 1/√(density·A); the mean of correlated estimates has at most the mean of
    // their standard deviations.
    let (estimate, sd) = mean_estimate(&place(&mut rng, false), &mut rng);
    assert!(
        (estimate - 1.0).abs() < 5.0 * sd,
        "clipped to the dot: {estimate} (sd ≤ {sd})"
    );
    // Clipped at the nearest edge only, the regions keep most of their overhang.
    let (nearest_only, _) = mean_estimate(&place(&mut rng, true), &mut rng);
    eprintln!("dot mean estimate: regions {estimate:.4}, nearest edge only {nearest_only:.4}");
    assert!(nearest_only < 0.5, "nearest edge only: {nearest_only}");
}
