//! World tests: canonical frame, spawning robustness, normals.

use super::*;
use crate::scene::{CameraDesc, MaterialDesc, MeshDesc, RenderDefaults, SurfaceDesc};
use crate::spectral::Spectrum;

/// A unit quad light above a floor quad, scaled and translated.
pub(crate) fn two_quads(scale: f32, offset: [f32; 3]) -> SceneDesc {
    let tf = |p: [f32; 3]| {
        [
            p[0] * scale + offset[0],
            p[1] * scale + offset[1],
            p[2] * scale + offset[2],
        ]
    };
    let quad = |y: f32, flip: bool| {
        let mut tris = vec![[0, 1, 2], [0, 2, 3]];
        if flip {
            tris = vec![[0, 2, 1], [0, 3, 2]];
        }
        (
            vec![
                tf([-1.0, y, -1.0]),
                tf([-1.0, y, 1.0]),
                tf([1.0, y, 1.0]),
                tf([1.0, y, -1.0]),
            ],
            tris,
        )
    };
    let (fp, ft) = quad(0.0, false);
    let (lp, lt) = quad(1.0, true);
    SceneDesc {
        name: "two-quads".into(),
        source: "test".into(),
        meshes: vec![
            MeshDesc {
                name: "floor".into(),
                positions: fp,
                normals: vec![],
                triangles: ft,
                material: 0,
                uvs: vec![],
            },
            MeshDesc {
                name: "light".into(),
                positions: lp,
                normals: vec![],
                triangles: lt,
                material: 1,
                uvs: vec![],
            },
        ],
        materials: vec![
            MaterialDesc {
                name: "white".into(),
                surface: SurfaceDesc::Diffuse {
                    reflectance: Spectrum::Constant(0.5),
                },
                emission: None,
                reflectance_texture: None,
            },
            MaterialDesc {
                name: "light".into(),
                surface: SurfaceDesc::Black,
                emission: Some(Spectrum::Constant(1.0)),
                reflectance_texture: None,
            },
        ],
        camera: CameraDesc {
            position: tf([0.0, 0.5, -3.0]),
            look_at: tf([0.0, 0.5, 0.0]),
            up: [0.0, 1.0, 0.0],
            fov_deg: 40.0,
            resolution: [16, 16],
        },
        framing: None,
        render: RenderDefaults::default(),
        warnings: vec![],
    }
}

#[test]
fn canonical_frame_spans_512_to_1024_units_at_any_scale() {
    for (scale, offset) in [
        (1.0, [0.0; 3]),
        (1e3, [1e5, 0.0, -1e5]),
        (1e-3, [0.0; 3]),
        (7.3, [3.0, 2.0, 1.0]),
    ] {
        let w = World::from_desc(&two_quads(scale, offset)).unwrap();
        let (lo, hi) = w.bounds();
        let extent = (hi - lo).max_element();
        assert!(
            (512.0..=1024.0).contains(&extent),
            "scale {scale}: extent {extent}"
        );
        assert!((lo + hi).abs().max_element() < 1e-2 * extent, "centred");
    }
}

#[test]
fn geometric_normals_follow_the_winding() {
    let w = World::from_desc(&two_quads(1.0, [0.0; 3])).unwrap();
    // Floor wound (−1,0,−1),(−1,0,1),(1,0,1): normal +y. Light wound the other way: −y.
    let between = w.frame.apply([0.1, 0.5, 0.2]);
    let floor = w.intersect(between, -Vec3::Y, f32::INFINITY).unwrap();
    let light = w.intersect(between, Vec3::Y, f32::INFINITY).unwrap();
    assert!(floor.geo.ng.y > 0.99, "floor normal {:?}", floor.geo.ng);
    assert!(light.geo.ng.y < -0.99, "light normal {:?}", light.geo.ng);
    assert!(!w.material(floor.material).is_emissive());
    assert!(w.material(light.material).is_emissive());
}

#[test]
fn a_scene_without_light_is_rejected() {
    let mut d = two_quads(1.0, [0.0; 3]);
    d.materials[1].emission = None;
    assert_eq!(World::from_desc(&d).err(), Some(WorldError::NoLight));
}

#[test]
fn cornell_floor_is_bounded_by_its_walls_and_the_blocks_standing_on_it() {
    let world = World::from_desc(&crate::scene::builtin_cornell_box()).unwrap();
    let floor_y = world.bounds().0.y;
    let mut checked = 0;
    for prim in 0..world.triangle_count() as u32 {
        let n = world.triangle_normal(prim);
        if n.y.abs() > 0.1 {
            continue;
        }
        let c = world.triangle(prim);
        for e in 0..3 {
            let (a, b) = (c[e], c[(e + 1) % 3]);
            if (a.y - floor_y).abs() > 1.0 || (b.y - floor_y).abs() > 1.0 {
                continue;
            }
            // A point on the floor 2 units in front of this bottom edge's midpoint: its
            // nearest surface edge is this one, 2 units away, and lies behind the face.
            let front = Vec3::new(n.x, 0.0, n.z).normalize();
            let q = (a + b) * 0.5 + front * 2.0;
            let down = Vec3::new(q.x, floor_y + 20.0, q.z);
            let hit = world.intersect(down, -Vec3::Y, 100.0).expect("floor below");
            assert!(world.triangle_normal(hit.prim).y.abs() > 0.99);
            let region = world.clip_region(&hit, 10.0);
            let clip = region.lines[0];
            assert!(
                clip.distance < 10.0,
                "no boundary near the edge of triangle {prim}"
            );
            assert!((clip.distance - 2.0).abs() < 0.1, "{clip:?} at {prim}");
            assert!(clip.outward.dot(-front) > 0.99, "{clip:?} at {prim}");
            checked += 1;
        }
    }
    // Three walls and eight block faces stand on the floor, with two triangles each of which
    // one has its bottom edge there.
    assert_eq!(checked, 11, "bottom edges found");
    // Between the floor's open front edge (30 units away) and the short block (35) the floor
    // is unclipped within 25 units.
    let centre = (world.bounds().0 + world.bounds().1) * 0.5;
    let hit = world
        .intersect(
            Vec3::new(centre.x, floor_y + 20.0, centre.z - 249.5),
            -Vec3::Y,
            100.0,
        )
        .unwrap();
    assert_eq!(world.clip_region(&hit, 25.0), ClipRegion::unclipped(25.0));
    let clip = world.clip_region(&hit, 32.0).lines[0];
    assert!(
        (clip.distance - 30.0).abs() < 2.0,
        "the front edge: {clip:?}"
    );
    // The diagonal the floor's two triangles share (≈ 790 units; the sides are ≈ 556) is
    // no edge of the surface.
    let segments = world.boundaries().segments(hit.prim);
    assert!(!segments.is_empty());
    assert!(
        segments.iter().all(|s| (s[1] - s[0]).length() < 600.0),
        "{segments:?}"
    );
}
