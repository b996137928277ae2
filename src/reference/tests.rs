use super::*;
use crate::scene::{DirectionalLight, Mesh, PointLight, SpotLight};
use glam::Vec3;

/// Camera on +Z looking at the origin, a sphere of radius 0.5 unscaled, no lights.
fn head_on(size: u32) -> Scene {
    Scene::from_toml_str(&format!(
        "light = []\n[camera]\nposition = [0, 0, 5]\n[object]\nscale = [1, 1, 1]\n\
         [render]\nwidth = {size}\nheight = {size}\n"
    ))
    .unwrap()
}

fn point(position: [f32; 3], intensity: [f32; 3]) -> Light {
    Light::Point(PointLight {
        position: position.into(),
        intensity: intensity.into(),
    })
}

fn directional(direction: [f32; 3], radiance: [f32; 3]) -> Light {
    Light::Directional(DirectionalLight {
        direction: Vec3::from(direction).normalize(),
        radiance: radiance.into(),
    })
}

fn assert_close(a: DVec3, b: DVec3, tol: f64) {
    assert!((a - b).abs().max_element() <= tol, "{a} != {b}");
}

fn all_finite(img: &ReferenceImage) -> bool {
    img.rgb.iter().flatten().all(|v| v.is_finite())
}

#[test]
fn centre_pixel_head_on_equals_the_hand_computed_formula() {
    let mut scene = head_on(63);
    // Behind the camera on the axis: L = V = N at the centre hit (0, 0, 0.5), d = 9.5.
    scene.lights = vec![
        point([0.0, 0.0, 10.0], [2.0, 3.0, 4.0]),
        directional([0.0, 0.0, -1.0], [0.6, 0.6, 0.6]),
    ];
    for model in Model::ALL {
        let img = render_reference(&scene, model).unwrap();
        assert!(img.covered(31, 31));
        let got = DVec3::from_array(img.pixel(31, 31));
        let ambient = 0.5 * 0.2;
        let (kd, ks) = (0.8, 0.6);
        let point_term = DVec3::new(2.0, 3.0, 4.0) / (9.5 * 9.5) * (kd + ks);
        let dir_term = DVec3::splat(0.6 * (kd + ks));
        // The inputs are f32 (0.2, 0.8, ... are not exact), hence 1e-6.
        assert_close(got, DVec3::splat(ambient) + point_term + dir_term, 1e-6);
    }
}

#[test]
fn off_axis_point_light_matches_hand_values() {
    let mut scene = head_on(8);
    // P at the origin facing +Z; light at distance 5 so I / d² = 1; L = (0.6, 0, 0.8).
    scene.lights = vec![point([3.0, 0.0, 4.0], [25.0, 25.0, 25.0])];
    let (p, n) = (DVec3::ZERO, DVec3::Z);
    let ka_ia = 0.5 * 0.2_f32 as f64;
    let (kd, ks) = (0.8_f32 as f64, 0.6_f32 as f64);
    // Phong: R = 2 (0.8) N - L = (-0.6, 0, 0.8), V·R = 0.8.
    let phong = shade(&scene, Model::Phong, p, n);
    assert_close(
        phong,
        DVec3::splat(ka_ia + kd * 0.8 + ks * 0.8_f64.powi(50)),
        1e-12,
    );
    // Blinn-Phong: H = normalize(0.6, 0, 1.8), N·H = 3 / sqrt(10).
    let blinn = shade(&scene, Model::BlinnPhong, p, n);
    let nh = 3.0 / 10.0_f64.sqrt();
    assert_close(
        blinn,
        DVec3::splat(ka_ia + kd * 0.8 + ks * nh.powi(50)),
        1e-12,
    );
}

#[test]
fn spot_falloff_is_pbrt_smoothstep_from_the_axis() {
    let mut scene = head_on(8);
    scene.material.ks = Vec3::ZERO;
    scene.ambient = Vec3::ZERO;
    let (cos_total, cos_start) = (45f64.to_radians().cos(), 30f64.to_radians().cos());
    // The spot sits 2 above P along N (I / d² = 1, N·L = 1); the axis is tilted by `deg`
    // from the direction toward P, so cos_theta = cos(deg).
    for (deg, expected) in [
        (0.0_f64, 1.0),
        (20.0, 1.0),
        (30.0, 1.0),
        (45.0, 0.0),
        (60.0, 0.0),
        (37.5, {
            let t = (37.5f64.to_radians().cos() - cos_total) / (cos_start - cos_total);
            t * t * (3.0 - 2.0 * t)
        }),
    ] {
        let r = deg.to_radians();
        scene.lights = vec![Light::Spot(SpotLight {
            position: Vec3::new(0.0, 0.0, 2.0),
            direction: Vec3::new(r.sin() as f32, 0.0, -r.cos() as f32),
            intensity: Vec3::splat(4.0),
            total_width_deg: 45.0,
            falloff_start_deg: 30.0,
        })];
        let c = shade(&scene, Model::Phong, DVec3::ZERO, DVec3::Z);
        assert_close(c, DVec3::splat(0.8_f32 as f64 * expected), 1e-6);
    }
    // Equal angles: a hard edge.
    assert_eq!(smoothstep(0.5, 0.5, 0.49), 0.0);
    assert_eq!(smoothstep(0.5, 0.5, 0.5), 1.0);
}

#[test]
fn ns_zero_is_finite_and_pow_zero_zero_is_one() {
    let mut scene = head_on(32);
    scene.material.ns = 0.0;
    // Light behind the surface: N·L = -1, V·R = -1, so s = 0 and 0^0 = 1: only ks·I remains.
    scene.lights = vec![point([0.0, 0.0, -5.0], [25.0, 25.0, 25.0])];
    for model in Model::ALL {
        let c = shade(&scene, model, DVec3::ZERO, DVec3::Z);
        assert_close(c, DVec3::splat(0.1 + 0.6_f32 as f64), 1e-7);
        let img = render_reference(&scene, model).unwrap();
        assert!(all_finite(&img));
    }
}

#[test]
fn light_opposite_the_viewer_is_finite_and_defined() {
    let mut scene = head_on(32);
    // V = (0, 0, 1) at P = (0, 0, 0.5); the light travels toward the camera: L = -V.
    scene.lights = vec![directional([0.0, 0.0, 1.0], [1.0, 1.0, 1.0])];
    let p = DVec3::new(0.0, 0.0, 0.5);
    let ambient = DVec3::splat(0.1);
    for ns in [50.0, 0.0] {
        scene.material.ns = ns;
        let spec = if ns == 0.0 { 0.6_f32 as f64 } else { 0.0 };
        let blinn = shade(&scene, Model::BlinnPhong, p, DVec3::Z);
        assert_close(blinn, ambient + DVec3::splat(spec), 1e-7);
        let phong = shade(&scene, Model::Phong, p, DVec3::Z);
        assert_close(phong, ambient + DVec3::splat(spec), 1e-7);
        for model in Model::ALL {
            assert!(all_finite(&render_reference(&scene, model).unwrap()));
        }
    }
}

#[test]
fn light_on_the_surface_is_finite() {
    let mut scene = head_on(33);
    scene.object.scale = Vec3::splat(1.5);
    // Exactly the surface point the centre pixel hits, and a spot there too.
    scene.lights = vec![
        point([0.0, 0.0, 0.75], [1.0, 1.0, 1.0]),
        Light::Spot(SpotLight {
            position: Vec3::new(0.0, 0.0, 0.75),
            direction: Vec3::new(0.0, 0.0, -1.0),
            intensity: Vec3::ONE,
            total_width_deg: 45.0,
            falloff_start_deg: 30.0,
        }),
    ];
    for model in Model::ALL {
        let img = render_reference(&scene, model).unwrap();
        assert!(all_finite(&img));
        assert_eq!(img.to_rgba8().get_pixel(16, 16).0, [255, 255, 255, 255]);
    }
    // d = 0 exactly: d² floored, L = N.
    scene.lights.truncate(1);
    let p = DVec3::new(0.0, 0.0, 0.75);
    let c = shade(&scene, Model::Phong, p, DVec3::Z);
    let expected = 0.1 + (0.8_f32 as f64 + 0.6_f32 as f64) / MIN_DISTANCE_SQUARED;
    assert_close(c, DVec3::splat(expected), expected * 1e-12);
}

#[test]
fn hard_scenes_stay_finite() {
    // Camera inside the sphere: every pixel sees the inside, normals unflipped.
    let mut inside = head_on(16);
    inside.object.scale = Vec3::splat(4.0);
    inside.camera.position = Vec3::new(0.0, 0.0, 0.2);
    inside.lights = vec![point([0.0, 0.0, 0.0], [1.0, 1.0, 1.0])];
    inside.material.ns = 0.0;
    // A spot with a hard edge, a light at the eye, Ns 0.
    let mut spot = head_on(16);
    spot.lights = vec![
        Light::Spot(SpotLight {
            position: Vec3::new(0.0, 0.0, 5.0),
            direction: Vec3::new(0.0, 0.0, -1.0),
            intensity: Vec3::splat(10.0),
            total_width_deg: 3.0,
            falloff_start_deg: 3.0,
        }),
        point([0.0, 0.0, 5.0], [1.0, 1.0, 1.0]),
    ];
    spot.material.ns = 0.0;
    for scene in [&inside, &spot] {
        for model in Model::ALL {
            let img = render_reference(scene, model).unwrap();
            assert!(all_finite(&img));
        }
    }
    assert!(render_reference(&inside, Model::Phong)
        .unwrap()
        .mask
        .iter()
        .all(|&m| m));
}

#[test]
fn non_uniform_scale_normal_is_perpendicular_to_the_surface() {
    let mut scene = head_on(48);
    scene.object.scale = Vec3::new(2.0, 0.5, 1.0);
    scene.object.rotate_deg = Vec3::new(10.0, 20.0, 30.0);
    scene.object.translate = Vec3::new(0.1, -0.2, 0.3);
    let world = scene.world_matrix_f64();
    let inv = world.inverse();
    let mut hits = 0;
    let mut naive_wrong = false;
    for y in 0..48 {
        for x in 0..48 {
            let Some(hit) = trace_pixel(&scene, x, y).unwrap() else {
                continue;
            };
            hits += 1;
            let p_obj = inv.transform_point3(hit.position);
            assert!((p_obj.length() - 0.5).abs() < 1e-9);
            assert!((hit.normal.length() - 1.0).abs() < 1e-12);
            let n_obj = p_obj.normalize();
            let t1 = n_obj.any_orthonormal_vector();
            let t2 = n_obj.cross(t1);
            for t in [t1, t2] {
                let t_world = world.transform_vector3(t).normalize();
                assert!(hit.normal.dot(t_world).abs() < 1e-9);
            }
            // The outward side: the world normal points away from the object's centre.
            assert!(
                hit.normal
                    .dot(hit.position - world.transform_point3(DVec3::ZERO))
                    > 0.0
            );
            let naive = world.transform_vector3(n_obj).normalize();
            naive_wrong |= naive.dot(hit.normal) < 0.99;
        }
    }
    assert!(hits > 100);
    assert!(
        naive_wrong,
        "the world matrix itself would not do for normals here"
    );
}

#[test]
fn symmetric_scene_gives_a_symmetric_image() {
    let mut scene = head_on(64);
    scene.lights = vec![point([0.0, 0.0, 5.0], [20.0, 20.0, 20.0])];
    let img = render_reference(&scene, Model::BlinnPhong).unwrap();
    let mut covered = 0;
    for y in 0..64 {
        for x in 0..64 {
            let here = img.pixel(x, y);
            for (mx, my) in [(63 - x, y), (x, 63 - y), (y, x)] {
                if img.covered(x, y) && img.covered(mx, my) {
                    let there = img.pixel(mx, my);
                    assert_close(DVec3::from(here), DVec3::from(there), 1e-9);
                }
            }
            covered += usize::from(img.covered(x, y));
        }
    }
    assert!(covered > 200);
    let mirrored = (0..64 * 64)
        .filter(|&i| img.mask[i] != img.mask[(i / 64) * 64 + 63 - i % 64])
        .count();
    assert!(
        mirrored <= 4,
        "{mirrored} pixels differ in coverage from their mirror"
    );
}

#[test]
fn pixel_zero_is_top_left_and_ndc_y_is_up() {
    let mut scene = head_on(32);
    scene.object.translate = Vec3::new(1.0, 1.0, 0.0);
    let img = render_reference(&scene, Model::Phong).unwrap();
    let covered: Vec<(u32, u32)> = (0..32)
        .flat_map(|y| (0..32).map(move |x| (x, y)))
        .filter(|&(x, y)| img.covered(x, y))
        .collect();
    assert!(!covered.is_empty());
    // Up and to the right in the world: top-right of the image.
    assert!(
        covered.iter().all(|&(x, y)| x >= 16 && y < 16),
        "{covered:?}"
    );
}

#[test]
fn tessellated_sphere_vertices_land_on_covered_pixels() {
    let scene = Scene::from_toml_str("[render]\nwidth = 96\nheight = 72\n").unwrap();
    let img = render_reference(&scene, Model::Phong).unwrap();
    let world = scene.world_matrix_f64();
    let mesh = Mesh::sphere(32, 32, 0.5);
    let eye = scene.eye_f64();
    let near_covered = |x: f64, y: f64| {
        let (x, y) = (x.floor() as i64, y.floor() as i64);
        (-1..=1).any(|dy| {
            (-1..=1).any(|dx| {
                let (px, py) = (x + dx, y + dy);
                (0..96).contains(&px) && (0..72).contains(&py) && img.covered(px as u32, py as u32)
            })
        })
    };
    for (p, n) in mesh.positions.iter().zip(&mesh.normals) {
        let pw = world.transform_point3(Vec3::from(*p).as_dvec3());
        let nw = world
            .transform_vector3(Vec3::from(*n).as_dvec3())
            .normalize();
        if nw.dot((eye - pw).normalize()) > 0.05 {
            let (x, y) = project_to_pixel(&scene, pw);
            assert!(
                near_covered(x, y),
                "vertex {pw} at pixel ({x}, {y}) not covered"
            );
        }
    }
    // And the reference shades the same point as `shade` with the analytic normal.
    let hit = trace_pixel(&scene, 48, 36).unwrap().unwrap();
    let c = shade(&scene, Model::Phong, hit.position, hit.normal);
    assert_eq!(c.to_array(), img.pixel(48, 36));
}

#[test]
fn default_scene_background_mask_and_8bit_conversion() {
    let scene = Scene::default();
    let img = render_reference(&scene, Model::Phong).unwrap();
    assert_eq!((img.width, img.height), (512, 512));
    assert!(all_finite(&img));
    assert!(img.covered(256, 256));
    assert!(!img.covered(0, 0));
    let bg = scene.render.background.as_dvec3().to_array();
    assert_eq!(img.pixel(0, 0), bg);
    let rgba = img.to_rgba8();
    assert_eq!(rgba.get_pixel(0, 0).0, [112, 145, 191, 255]);
    assert_eq!(rgba.get_pixel(511, 511).0, [112, 145, 191, 255]);
    let f = img.to_rgb32f();
    assert_eq!(f.dimensions(), (512, 512));
    assert_eq!(
        f.get_pixel(256, 256).0,
        img.pixel(256, 256).map(|v| v as f32)
    );
    let interior = img.interior_mask(2);
    let kept = interior.iter().filter(|&&m| m).count();
    let covered = img.mask.iter().filter(|&&m| m).count();
    assert!(kept > covered * 9 / 10 && kept < covered);
}

#[test]
fn unorm8_clamps_and_rounds() {
    assert_eq!(to_unorm8(-1.0), 0);
    assert_eq!(to_unorm8(0.0), 0);
    assert_eq!(to_unorm8(0.5), 128);
    assert_eq!(to_unorm8(1.0), 255);
    assert_eq!(to_unorm8(1e12), 255);
    assert_eq!(to_unorm8(1.0 / 255.0 * 0.49), 0);
}

#[test]
fn obj_scene_is_a_typed_error() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes/cube.toml");
    let scene = Scene::load(path).unwrap();
    assert!(matches!(
        render_reference(&scene, Model::Phong),
        Err(ReferenceError::UnsupportedMesh { .. })
    ));
}

#[test]
fn fixture_scenes_render() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes");
    for name in ["point_only.toml", "spot.toml", "directional_only.toml"] {
        let mut scene = Scene::load(dir.join(name)).unwrap();
        scene.render.width = 64;
        scene.render.height = 64;
        let img = render_reference(&scene, Model::BlinnPhong).unwrap();
        assert!(all_finite(&img), "{name}");
        assert!(img.mask.iter().any(|&m| m), "{name}");
    }
}

#[test]
fn interior_mask_drops_pixels_near_the_silhouette_only() {
    let (w, h) = (9u32, 7u32);
    let mut mask = vec![true; (w * h) as usize];
    mask[(3 * w) as usize] = false; // (0, 3), on the left border
    assert_eq!(interior_mask(&mask, w, h, 0), mask);
    let eroded = interior_mask(&mask, w, h, 1);
    for y in 0..h {
        for x in 0..w {
            let near_hole = x <= 1 && (2..=4).contains(&y);
            assert_eq!(eroded[(y * w + x) as usize], !near_hole, "({x}, {y})");
        }
    }
    // A disk: every kept pixel is more than k from every dropped one (Chebyshev).
    let (w, h, k) = (40u32, 30u32, 3u32);
    let disk: Vec<bool> = (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as f64 - 20.0, (i / w) as f64 - 15.0);
            x * x + y * y < 100.0
        })
        .collect();
    let inner = interior_mask(&disk, w, h, k);
    for i in 0..(w * h) as usize {
        if !inner[i] {
            continue;
        }
        assert!(disk[i]);
        for (j, _) in disk.iter().enumerate().filter(|(_, &d)| !d) {
            let dx = (i % w as usize).abs_diff(j % w as usize);
            let dy = (i / w as usize).abs_diff(j / w as usize);
            assert!(dx.max(dy) > k as usize);
        }
    }
    assert!(inner.iter().any(|&m| m));
}

#[test]
fn terms_at_a_pixel_sample_the_maps_as_the_image_does() {
    let dir =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/roles/textured_minified");
    let mut scene = Scene::load(dir.join("scene.toml")).expect("scene");
    scene.render.width = 96;
    scene.render.height = 96;
    let img = render_reference(&scene, Model::Phong).expect("reference");
    let mut checked = 0;
    for (x, y) in [(48, 48), (40, 52), (55, 44), (47, 37)] {
        let i = (y * img.width + x) as usize;
        if !img.mask[i] {
            continue;
        }
        let t = terms_at_pixel(&scene, Model::Phong, x, y)
            .unwrap()
            .expect("hit");
        assert_close(t.color, DVec3::from_array(img.rgb[i]), 1e-12);
        checked += 1;
    }
    assert!(checked >= 3, "the sphere is in view");
    // At a point + normal, the maps are read at the point's own texture coordinate, level 0.
    let hit = trace_pixel(&scene, 48, 48).unwrap().unwrap();
    let at_point = terms(&scene, Model::Phong, hit.position, hit.normal).color;
    let at_uv = terms_at_uv(&scene, Model::Phong, hit.position, hit.normal, Some(hit.uv));
    assert_close(at_point, at_uv.color, 1e-12);
    // The material's own Kd differs from the map's texels: the terms did read the map.
    let plain = terms_at_uv(&scene, Model::Phong, hit.position, hit.normal, None).color;
    assert!((plain - at_point).length() > 1e-3, "{plain} vs {at_point}");
}

/// `terms` at a point + normal samples the maps at level 0 at the sphere point's (u, v): on a
/// scene without mipmaps (`textured_course`) it is exactly what the pixel seeing that point gets.
#[test]
fn terms_at_a_point_read_the_maps_at_its_texture_coordinate() {
    let dir =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/roles/textured_course");
    let mut scene = Scene::load(dir.join("scene.toml")).expect("scene");
    scene.render.width = 96;
    scene.render.height = 96;
    scene.object.rotate_deg = Vec3::new(10.0, 40.0, 0.0);
    let (mut checked, mut differs) = (0, 0);
    for (x, y) in [(48, 48), (30, 50), (60, 40), (47, 70)] {
        let Some(hit) = trace_pixel(&scene, x, y).unwrap() else {
            continue;
        };
        let uv = sphere_uv(&scene, hit.position).expect("a sphere point");
        assert!((uv[0] - hit.uv[0]).abs() < 1e-9 && (uv[1] - hit.uv[1]).abs() < 1e-9);
        let pixel = terms_at_pixel(&scene, Model::Phong, x, y).unwrap().unwrap();
        let point = terms(&scene, Model::Phong, hit.position, hit.normal);
        assert_close(point.color, pixel.color, 1e-9);
        // Where the light reaches (the map replaces Kd), the material's own Kd differs.
        let plain = terms_at_uv(&scene, Model::Phong, hit.position, hit.normal, None);
        differs += usize::from((plain.color - point.color).length() > 1e-3);
        checked += 1;
    }
    assert!(checked >= 3, "the sphere is in view");
    assert!(
        differs >= 2,
        "the terms read the map at {differs} of {checked} points"
    );
}
