//! Tests of gather regions: their areas, and that the regions found near surface edges stay
//! on their surface.

use super::*;
use crate::util::Rng;

/// Two triangles making the square `[x0, x0 + side] × [z0, z0 + side]` at height 0, normal +y.
pub(crate) fn square(x0: f32, z0: f32, side: f32) -> [[Vec3; 3]; 2] {
    let p = |x: f32, z: f32| Vec3::new(x0 + x * side, 0.0, z0 + z * side);
    [
        [p(0.0, 0.0), p(0.0, 1.0), p(1.0, 1.0)],
        [p(0.0, 0.0), p(1.0, 1.0), p(1.0, 0.0)],
    ]
}

/// The boundary grid of diffuse triangles facing +y.
pub(crate) fn grid_of(corners: &[[Vec3; 3]], cell: f32) -> BoundaryGrid {
    let normals = vec![Vec3::Y; corners.len()];
    let diffuse = vec![true; corners.len()];
    let accel = Accel::build(corners);
    let boundaries = SurfaceBoundaries::build(corners, &normals, &diffuse, &accel);
    BoundaryGrid::build(&boundaries, &normals, cell)
}

/// The region's area by counting a `cells`² grid over the disc's bounding square, and the
/// count's error bound: cells cut by the region's border (its perimeter, at most the
/// circle's plus two chords, over the cell size) times a cell's area.
fn counted_area(region: &ClipRegion, cells: usize) -> (f64, f64) {
    let r = region.radius as f64;
    let h = 2.0 * r / cells as f64;
    let mut inside = 0usize;
    for i in 0..cells {
        for j in 0..cells {
            let x = -r + (i as f64 + 0.5) * h;
            let z = -r + (j as f64 + 0.5) * h;
            inside += region.contains(Vec3::new(x as f32, 0.0, z as f32)) as usize;
        }
    }
    let perimeter = 2.0 * std::f64::consts::PI * r + 4.0 * r;
    (inside as f64 * h * h, 2.0 * perimeter * h)
}

#[test]
fn disc_area_within_lines_agrees_with_the_one_line_formula_and_the_quarter_disc() {
    let pi = std::f64::consts::PI;
    assert!((disc_area_within_lines(2.0, &[]) - 4.0 * pi).abs() < 1e-12);
    for d in [0.0, 0.3, 0.9, 1.5, 1.99] {
        let one = disc_area_within_lines(2.0, &[[0.6, 0.8, d]]);
        let formula = clipped_disc_area(2.0, d as f32) as f64;
        assert!((one - formula).abs() < 1e-5, "d {d}: {one} vs {formula}");
    }
    // Both lines through the centre at right angles: a quarter disc; parallel on opposite
    // sides at ±d: a band.
    let quarter = disc_area_within_lines(1.0, &[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]);
    assert!((quarter - pi / 4.0).abs() < 1e-12, "{quarter}");
    let d = 0.5f64;
    let band = disc_area_within_lines(1.0, &[[1.0, 0.0, d], [-1.0, 0.0, d]]);
    let cap = d.acos() - d * (1.0 - d * d).sqrt();
    assert!((band - (pi - 2.0 * cap)).abs() < 1e-12, "{band}");
}

#[test]
fn a_two_line_region_has_the_area_of_the_points_it_contains() {
    let mut rng = Rng::new(5, 8);
    for _ in 0..20 {
        let angle = |rng: &mut Rng| 2.0 * std::f32::consts::PI * rng.next_f32();
        let line = |a: f32, d: f32| ClipLine {
            outward: Vec3::new(a.cos(), 0.0, a.sin()),
            distance: d,
        };
        let radius = 0.5 + rng.next_f32();
        let first = line(angle(&mut rng), rng.next_f32() * 0.8);
        let second = line(angle(&mut rng), 0.8 + rng.next_f32() * 0.5);
        let region = ClipRegion::two_lines(2.0, radius, Vec3::Y, first, second);
        let (counted, bound) = counted_area(&region, 1000);
        assert!(
            (region.area as f64 - counted).abs() < bound,
            "{region:?}: counted {counted} ± {bound}"
        );
        let inner = ClipRegion {
            radius: region.radius * std::f32::consts::FRAC_1_SQRT_2,
            ..region
        };
        let (counted, bound) = counted_area(&inner, 1000);
        assert!((region.inner_area as f64 - counted).abs() < bound);
    }
}

#[test]
fn a_long_edge_cut_into_pieces_clips_once_and_a_corner_twice() {
    // A 100-unit square floor; the grid's pieces are no longer than its cells (2 units).
    let grid = grid_of(&square(0.0, 0.0, 100.0), 2.0);
    let region = grid.clip_region(Vec3::new(50.0, 0.0, 0.7), Vec3::Y, 2.0);
    assert_eq!(region.radius, 2.0, "{region:?}");
    assert_eq!(region.line_count(), 1, "{region:?}");
    assert!((region.lines[0].distance - 0.7).abs() < 1e-4);
    assert!(region.lines[0].outward.dot(-Vec3::Z) > 0.9999);
    // Near the corner (0, 0): one line per edge, the region a disc cut to the quadrant.
    let region = grid.clip_region(Vec3::new(0.4, 0.0, 1.1), Vec3::Y, 2.0);
    assert_eq!(region.radius, 2.0, "{region:?}");
    assert_eq!(region.line_count(), 2, "{region:?}");
    let exact = disc_area_within_lines(2.0, &[[-1.0, 0.0, 0.4], [0.0, -1.0, 1.1]]);
    assert!(
        (region.area as f64 - exact).abs() < 1e-3 * exact,
        "{region:?} vs {exact}"
    );
}

#[test]
fn regions_on_a_dot_smaller_than_the_disc_stay_on_the_dot() {
    // A 1-unit square dot gathered with radius 3: every point of it is near four edges.
    let (x0, z0, side) = (10.0f32, -4.0f32, 1.0f32);
    let grid = grid_of(&square(x0, z0, side), 3.0);
    let on_dot = |q: Vec3| (x0..=x0 + side).contains(&q.x) && (z0..=z0 + side).contains(&q.z);
    let mut rng = Rng::new(2, 2);
    let mut coverage = 0.0f64;
    let points = 200;
    for _ in 0..points {
        let p = Vec3::new(x0 + side * rng.next_f32(), 0.0, z0 + side * rng.next_f32());
        let region = grid.clip_region(p, Vec3::Y, 3.0);
        assert!(region.radius > 0.0 && region.area > 0.0, "{p}: {region:?}");
        for _ in 0..2000 {
            let offset = Vec3::new(rng.next_f32() - 0.5, 0.0, rng.next_f32() - 0.5) * 6.0;
            if region.contains(offset) {
                assert!(
                    on_dot(p + offset),
                    "{p} + {offset} is off the dot: {region:?}"
                );
            }
        }
        coverage += region.area as f64 / (side * side) as f64;
    }
    eprintln!("mean region / dot area: {:.3}", coverage / points as f64);
}

#[test]
fn a_grid_over_more_pieces_than_its_limit_grows_its_cells_and_still_clips() {
    // 200 separate unit dots: 800 segments, each cut into 10 000 pieces at cell 1e-4.
    let corners: Vec<[Vec3; 3]> = (0..200)
        .flat_map(|i| square(3.0 * (i % 20) as f32, 3.0 * (i / 20) as f32, 1.0))
        .collect();
    let normals = vec![Vec3::Y; corners.len()];
    let diffuse = vec![true; corners.len()];
    let accel = Accel::build(&corners);
    let boundaries = SurfaceBoundaries::build(&corners, &normals, &diffuse, &accel);
    assert_eq!(boundaries.len(), 800);
    let grid = BoundaryGrid::build_with_limit(&boundaries, &normals, 1e-4, 1000);
    assert!(grid.piece_count() <= 800 + 1000, "{}", grid.piece_count());
    let region = grid.clip_region(Vec3::new(3.2, 0.0, 3.5), Vec3::Y, 0.5);
    assert_eq!(region.line_count(), 1, "{region:?}");
    assert!((region.lines[0].distance - 0.2).abs() < 1e-4, "{region:?}");
}
