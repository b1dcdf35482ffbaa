//! Reflectance textures: `map_Kd` and `reflectance = { texture = … }` with the mesh's UVs,
//! bilinear, sRGB-decoded and uplifted per texel — a checkerboard's mean over the surface is
//! the mean of its texels' reflectances, OBJ `v` points up the image, PNG and JPEG decode.

use image::{ImageFormat, Rgb, RgbImage};
use imphoton::materials::{Bsdf, Reflectance};
use imphoton::scene::{MemorySource, load_scene_from, srgb_to_linear};
use imphoton::spectral::{Wavelengths, rgb_reflectance_coefficients, sigmoid_spectrum};
use imphoton::util::Vec3;
use imphoton::world::World;
use std::io::Cursor;

const QUAD_OBJ: &str = "mtllib m.mtl
o quad
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
vt 0 0
vt 1 0
vt 1 1
vt 0 1
usemtl textured
f 1/1 2/2 3/3 4/4
o lamp
v 0 0 2
v 0 1 2
v 1 1 2
v 1 0 2
usemtl lamp
f 5 6 7 8
";

fn encoded(image: &RgbImage, format: ImageFormat) -> Vec<u8> {
    let mut bytes = Cursor::new(Vec::new());
    image.write_to(&mut bytes, format).unwrap();
    bytes.into_inner()
}

/// The quad of `QUAD_OBJ` textured with `texture` (a file of that name) through its MTL.
fn textured_quad(texture_name: &str, texture: Vec<u8>) -> World {
    let mtl = format!(
        "newmtl textured\nKd 0.5 0.5 0.5\nmap_Kd {texture_name}\nillum 1\nnewmtl lamp\nKd 0 0 0\nKe 1 1 1\n"
    );
    let source = MemorySource::new()
        .with_file("s/quad.obj", QUAD_OBJ.as_bytes())
        .with_file("s/m.mtl", mtl.into_bytes())
        .with_file(format!("s/{texture_name}"), texture);
    let desc = load_scene_from(&source, "s/quad.obj").expect("the textured quad loads");
    assert!(
        !desc
            .warnings
            .iter()
            .any(|w| w.contains("map_Kd") || w.contains("texture")),
        "{:?}",
        desc.warnings
    );
    World::from_desc(&desc).unwrap()
}

/// The reflectance the quad's material has at scene point (x, y, 0), seen from +z.
fn reflectance_at(world: &World, x: f32, y: f32, wl: &Wavelengths) -> [f32; 4] {
    let o = world.frame.apply([x, y, 1.0]);
    let hit = world
        .intersect(o, Vec3::new(0.0, 0.0, -1.0), f32::INFINITY)
        .expect("the ray hits the quad");
    match &world.material(hit.material).bsdf {
        Bsdf::Lambertian(l) => {
            assert!(matches!(l.reflectance, Reflectance::Texture { .. }));
            l.reflectance.sample(hit.geo.uv, wl).0
        }
        other => panic!("the quad must be Lambertian, is {other:?}"),
    }
}

fn texel_reflectance(c: [u8; 3], lambda: f32) -> f32 {
    let coeffs = rgb_reflectance_coefficients(c.map(srgb_to_linear)).unwrap();
    sigmoid_spectrum(&coeffs, lambda)
}

#[test]
fn a_checkerboard_textures_mean_is_the_mean_of_its_texels_reflectances() {
    let (a, b) = ([200u8, 40, 40], [30u8, 90, 220]);
    let board = RgbImage::from_fn(8, 8, |x, y| Rgb(if (x + y) % 2 == 0 { a } else { b }));
    let world = textured_quad("check.png", encoded(&board, ImageFormat::Png));
    let wl = Wavelengths::fixed([450.0, 550.0, 620.0, 700.0]);
    let n = 128;
    let mut mean = [0.0f64; 4];
    for j in 0..n {
        for i in 0..n {
            let (x, y) = ((i as f32 + 0.5) / n as f32, (j as f32 + 0.5) / n as f32);
            let r = reflectance_at(&world, x, y, &wl);
            for (m, v) in mean.iter_mut().zip(r) {
                *m += v as f64 / (n * n) as f64;
            }
        }
    }
    for (k, &lambda) in wl.lambda.iter().enumerate() {
        let expected = 0.5 * (texel_reflectance(a, lambda) + texel_reflectance(b, lambda)) as f64;
        assert!(
            (mean[k] - expected).abs() < 2e-3,
            "{lambda} nm: mean over the surface {} vs the texels' {expected}",
            mean[k]
        );
    }
    // The two colours differ, so a wrong lookup would show.
    assert!((texel_reflectance(a, 450.0) - texel_reflectance(b, 450.0)).abs() > 0.3);
}

#[test]
fn obj_texture_coordinates_have_v_pointing_up_the_image() {
    // Top row red | green, bottom row blue | white: asymmetric in both axes.
    let (red, green, blue, white) = ([255u8, 0, 0], [0u8, 255, 0], [0u8, 0, 255], [255u8; 3]);
    let image = RgbImage::from_fn(2, 2, |x, y| {
        Rgb(match (x, y) {
            (0, 0) => red,
            (1, 0) => green,
            (0, 1) => blue,
            _ => white,
        })
    });
    let world = textured_quad("corners.png", encoded(&image, ImageFormat::Png));
    let wl = Wavelengths::fixed([450.0, 530.0, 650.0, 700.0]);
    // Texel centres: u = 0.25 / 0.75, v = 0.75 (top row) / 0.25 (bottom row).
    for ((x, y), colour, name) in [
        ((0.25, 0.75), red, "red, top left"),
        ((0.75, 0.75), green, "green, top right"),
        ((0.25, 0.25), blue, "blue, bottom left"),
        ((0.75, 0.25), white, "white, bottom right"),
    ] {
        let r = reflectance_at(&world, x, y, &wl);
        for (k, &lambda) in wl.lambda.iter().enumerate() {
            let expected = texel_reflectance(colour, lambda);
            assert!(
                (r[k] - expected).abs() < 1e-3,
                "{name} at ({x}, {y}), {lambda} nm: {} vs {expected}",
                r[k]
            );
        }
    }
}

#[test]
fn jpeg_textures_decode_and_toml_reflectance_textures_load() {
    let flat = RgbImage::from_pixel(16, 16, Rgb([180, 120, 60]));
    let world = textured_quad("wood.jpg", encoded(&flat, ImageFormat::Jpeg));
    let wl = Wavelengths::fixed([450.0, 550.0, 620.0, 700.0]);
    let r = reflectance_at(&world, 0.5, 0.5, &wl);
    for (k, &lambda) in wl.lambda.iter().enumerate() {
        // JPEG is lossy: a few levels of 255 either way.
        let expected = texel_reflectance([180, 120, 60], lambda);
        assert!(
            (r[k] - expected).abs() < 0.03,
            "{lambda} nm: {} vs {expected}",
            r[k]
        );
    }

    let toml = "[[mesh]]\nobj = \"quad.obj\"\n\n[material.textured]\ntype = \"glossy\"\nreflectance = { texture = \"check.png\" }\nspecular = 0.2\nroughness = 0.3\n";
    let board = RgbImage::from_fn(4, 4, |x, y| {
        Rgb(if (x + y) % 2 == 0 { [200; 3] } else { [10; 3] })
    });
    let source = MemorySource::new()
        .with_file("s/scene.toml", toml.as_bytes())
        .with_file("s/quad.obj", QUAD_OBJ.as_bytes())
        .with_file(
            "s/m.mtl",
            b"newmtl textured\nKd 0.5 0.5 0.5\nnewmtl lamp\nKe 1 1 1\n".as_slice(),
        )
        .with_file("s/check.png", encoded(&board, ImageFormat::Png));
    let desc = load_scene_from(&source, "s/scene.toml").unwrap();
    let m = desc
        .materials
        .iter()
        .find(|m| m.name == "textured")
        .unwrap();
    let t = m.reflectance_texture.as_ref().expect("the table's texture");
    assert_eq!((t.texture.width, t.texture.height, t.scale), (4, 4, 1.0));
    // The glossy energy check sees the texture: 0.58 (linear 200) + specular 0.6 > 1.
    let too_bright = source.clone().with_file(
        "s/scene.toml",
        toml.replace("specular = 0.2", "specular = 0.6")
            .into_bytes(),
    );
    let e = load_scene_from(&too_bright, "s/scene.toml").unwrap_err();
    assert!(e.to_string().contains("> 1"), "{e}");
    let toml_bad = toml.replace(
        "{ texture = \"check.png\" }",
        "{ texture = \"missing.png\" }",
    );
    let source = source.with_file("s/scene.toml", toml_bad.into_bytes());
    let e = load_scene_from(&source, "s/scene.toml").unwrap_err();
    assert_eq!(e.line, Some(6), "{e}");
}
