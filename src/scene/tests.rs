use super::*;
use glam::{DVec4, Vec4};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures/scenes")
        .join(name)
}

fn invalid_at(text: &str) -> (String, String) {
    match Scene::from_toml_str(text) {
        Err(e @ SceneError::Invalid { .. }) | Err(e @ SceneError::Toml { .. }) => {
            let span = e.span().expect("error has a span");
            (e.to_string(), text[span].to_string())
        }
        other => panic!("expected a spanned error, got {other:?}"),
    }
}

#[test]
fn empty_file_is_the_default_scene() {
    let s = Scene::from_toml_str("").unwrap();
    assert_eq!(s, Scene::default());
    assert_eq!(s.material.ka, Vec3::splat(0.5));
    assert_eq!(s.material.kd, Vec3::splat(0.8));
    assert_eq!(s.material.ks, Vec3::splat(0.6));
    assert_eq!(s.material.ns, 50.0);
    assert_eq!(s.object.scale, Vec3::splat(1.5));
    assert_eq!(s.lights.len(), 2);
    assert!(s.render.depth_test);
    assert_eq!(s.mesh, Mesh::sphere(32, 32, 0.5));
}

#[test]
fn fixtures_parse() {
    let default = Scene::load(fixture("default.toml")).unwrap();
    assert_eq!(default, Scene::default());

    let point = Scene::load(fixture("point_only.toml")).unwrap();
    assert_eq!(
        point.lights,
        vec![Light::Point(PointLight {
            position: Vec3::new(1.0, 1.0, 2.0),
            intensity: Vec3::splat(3.0),
        })]
    );

    let spot = Scene::load(fixture("spot.toml")).unwrap();
    assert!(matches!(
        spot.lights[0],
        Light::Spot(SpotLight {
            total_width_deg: 12.0,
            falloff_start_deg: 6.0,
            ..
        })
    ));

    let dir = Scene::load(fixture("directional_only.toml")).unwrap();
    match dir.lights.as_slice() {
        [Light::Directional(d)] => {
            assert!((d.direction - Vec3::splat(-1.0).normalize()).length() < 1e-6)
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(dir.material.kd, Vec3::new(0.2, 0.7, 0.2));
    assert_eq!(dir.material.ka, Vec3::splat(0.5));
}

#[test]
fn obj_fixture_loads_mesh_and_mtl_with_overrides() {
    let s = Scene::load(fixture("cube.toml")).unwrap();
    assert_eq!(
        s.object.mesh,
        MeshSource::Obj {
            path: fixture("cube.obj")
        }
    );
    assert_eq!(s.mesh.triangle_count(), 12);
    // Ka, Kd, Ns from the .mtl; Ks from [material].
    assert_eq!(s.material.ka, Vec3::splat(0.1));
    assert_eq!(s.material.kd, Vec3::new(0.7, 0.2, 0.2));
    assert_eq!(s.material.ks, Vec3::splat(0.3));
    assert_eq!(s.material.ns, 32.0);
    // Winding and normals agree: CCW from outside.
    for tri in s.mesh.indices.chunks_exact(3) {
        let [a, b, c] = [0, 1, 2].map(|k| Vec3::from(s.mesh.positions[tri[k] as usize]));
        let n = Vec3::from(s.mesh.normals[tri[0] as usize]);
        assert!((b - a).cross(c - a).dot(n) > 0.0);
    }
}

#[test]
fn obj_without_normals_gets_computed_ones_and_relative_path_uses_base_dir() {
    let dir = std::env::temp_dir().join(format!("shadecheck-scene-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("tri.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 4 3\n",
    )
    .unwrap();
    let s = Scene::from_toml_str_in("[object]\nmesh = \"tri.obj\"\n", &dir).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    assert_eq!(s.mesh.triangle_count(), 2);
    for n in &s.mesh.normals {
        assert!((Vec3::from(*n) - Vec3::Z).length() < 1e-6);
    }
    // No .mtl: the lecture's defaults.
    assert_eq!(s.material, Scene::default().material);
}

#[test]
fn missing_obj_is_a_typed_error_pointing_at_the_mesh_value() {
    let text = "[object]\nmesh = \"nope/missing.obj\"\n";
    let e = Scene::from_toml_str_in(text, Path::new("/nonexistent")).unwrap_err();
    assert!(matches!(e, SceneError::Obj { .. }), "{e:?}");
    assert_eq!(&text[e.span().unwrap()], "\"nope/missing.obj\"");
    assert_eq!(e.line_col(text), Some((2, 8)));
}

#[test]
fn unknown_field_is_an_error_with_its_location() {
    let text = "ambient = [0.2, 0.2, 0.2]\n[camera]\nfov = 45.0\n";
    let e = Scene::from_toml_str(text).unwrap_err();
    assert!(matches!(e, SceneError::Toml { .. }), "{e:?}");
    assert!(e.to_string().contains("unknown field `fov`"), "{e}");
    assert_eq!(e.line_col(text).map(|(l, _)| l), Some(3));

    let text = "[[light]]\nkind = \"point\"\ncolour = [1, 1, 1]\n";
    let e = Scene::from_toml_str(text).unwrap_err();
    assert!(e.to_string().contains("unknown field `colour`"), "{e}");
    assert_eq!(e.line_col(text).map(|(l, _)| l), Some(3));

    let e = Scene::from_toml_str("shininess = 3.0\n").unwrap_err();
    assert!(e.to_string().contains("unknown field `shininess`"), "{e}");
}

#[test]
fn integers_are_accepted_for_floats() {
    let s = Scene::from_toml_str("[camera]\nposition = [0, 2, 6]\nfovy = 45\n").unwrap();
    assert_eq!(s.camera.position, Vec3::new(0.0, 2.0, 6.0));
    assert_eq!(s.camera.fovy_deg, 45.0);
}

#[test]
fn empty_light_list_means_no_lights() {
    let s = Scene::from_toml_str("light = []\n").unwrap();
    assert!(s.lights.is_empty());
}

#[test]
fn light_defaults_per_kind() {
    let s = Scene::from_toml_str(
        "[[light]]\nkind = \"spot\"\n[[light]]\nkind = \"point\"\n[[light]]\nkind = \"directional\"\n",
    )
    .unwrap();
    assert_eq!(
        s.lights[0],
        Light::Spot(SpotLight {
            position: Vec3::new(0.0, 1.0, 0.0),
            direction: Vec3::new(0.0, -1.0, 0.0),
            intensity: Vec3::new(0.5, 0.5, 0.1),
            total_width_deg: 45.0,
            falloff_start_deg: 30.0,
        })
    );
    // Point and directional defaults are the default light set's two lights.
    let defaults = default_lights();
    assert_eq!(s.lights[1], defaults[1]);
    assert_eq!(s.lights[2], defaults[0]);
}

#[test]
fn rule_violations_point_at_the_value() {
    let (msg, at) = invalid_at("[[light]]\nkind = \"point\"\nradiance = [1, 1, 1]\n");
    assert!(
        msg.contains("`radiance` does not apply to a point light"),
        "{msg}"
    );
    assert_eq!(at, "[1, 1, 1]");

    let (msg, at) =
        invalid_at("[[light]]\nkind = \"spot\"\ntotal_width = 20\nfalloff_start = 30\n");
    assert!(msg.contains("falloff_start"), "{msg}");
    assert_eq!(at, "30");

    let (msg, at) = invalid_at("[[light]]\nkind = \"area\"\n");
    assert!(msg.contains("unknown light kind `area`"), "{msg}");
    assert_eq!(at, "\"area\"");

    let (msg, _) = invalid_at("[[light]]\nposition = [0, 0, 0]\n");
    assert!(msg.contains("kind"), "{msg}");

    let (_, at) = invalid_at("[object]\nscale = [1, 0, 1]\n");
    assert_eq!(at, "[1, 0, 1]");
    let (_, at) = invalid_at("[material]\nns = -1.0\n");
    assert_eq!(at, "-1.0");
    let (_, at) = invalid_at("[material]\nkd = [nan, 0, 0]\n");
    assert_eq!(at, "[nan, 0, 0]");
    let (_, at) = invalid_at("[camera]\nfovy = 180\n");
    assert_eq!(at, "180");
    let (_, at) = invalid_at("[camera]\nnear = 2.0\nfar = 1.0\n");
    assert_eq!(at, "1.0");
    let (_, at) = invalid_at("[camera]\nup = [0, 0, 1]\nposition = [0, 0, 5]\n");
    assert_eq!(at, "[0, 0, 1]");
    let (_, at) = invalid_at("[render]\nwidth = 0\n");
    assert_eq!(at, "0");
    let (msg, _) = invalid_at("[render]\nwidth = -3\n");
    assert!(!msg.is_empty());
    let (_, at) = invalid_at("[object]\nslices = 2\n");
    assert_eq!(at, "2");
    let (msg, at) = invalid_at("[object]\nmesh = \"a.obj\"\nslices = 8\n");
    assert!(msg.contains("only applies to mesh = \"sphere\""), "{msg}");
    assert_eq!(at, "8");
    let (_, at) = invalid_at("[[light]]\nkind = \"directional\"\ndirection = [0, 0, 0]\n");
    assert_eq!(at, "[0, 0, 0]");
    let (_, at) = invalid_at("ambient = [1e30, 0, 0]\n");
    assert_eq!(at, "[1e30, 0, 0]");
}

#[test]
fn world_matrix_is_translate_rotate_xyz_scale() {
    let s = Scene::from_toml_str(
        "[object]\nscale = [2, 1, 1]\nrotate = [90, 90, 0]\ntranslate = [0, 0, 10]\n",
    )
    .unwrap();
    let m = s.world_matrix_f64();
    // +X: scaled to (2,0,0); about X: unchanged; about Y by 90°: (0,0,-2); then translate.
    let p = m.transform_point3(DVec3::X);
    assert!((p - DVec3::new(0.0, 0.0, 8.0)).length() < 1e-12, "{p}");
    // +Y: about X by 90° -> +Z; about Y by 90° -> +X.
    let p = m.transform_vector3(DVec3::Y);
    assert!((p - DVec3::X).length() < 1e-12, "{p}");
    assert!((s.world_matrix().as_dmat4() - m)
        .to_cols_array()
        .iter()
        .all(|d| d.abs() < 1e-5));
}

#[test]
fn matrices_follow_the_lecture() {
    let s =
        Scene::from_toml_str("[object]\nscale = [1.5, 0.5, 1.0]\nrotate = [10, 20, 30]\n").unwrap();
    let (v, w, p) = (
        s.view_matrix_f64(),
        s.world_matrix_f64(),
        s.proj_matrix_f64(),
    );
    let close =
        |a: DMat4, b: DMat4, tol: f64| (a - b).to_cols_array().iter().all(|d| d.abs() < tol);
    assert!(close(s.mvp_f64(), p * v * w, 1e-12));
    assert!(close(
        s.normal_matrix_f64(),
        (v * w).inverse().transpose(),
        1e-12
    ));
    assert!(close(
        s.world_normal_matrix_f64(),
        w.inverse().transpose(),
        1e-12
    ));
    assert!(close(
        s.normal_matrix().as_dmat4(),
        s.normal_matrix_f64(),
        1e-4
    ));
    assert!(close(s.mvp().as_dmat4(), s.mvp_f64(), 1e-4));

    // The eye maps to the view-space origin and the target onto -Z.
    let eye = v.transform_point3(s.eye_f64());
    assert!(eye.length() < 1e-12);
    let t = v.transform_point3(s.camera.target.as_dvec3());
    assert!(t.x.abs() < 1e-12 && t.y.abs() < 1e-12 && t.z < 0.0);

    // glm::perspective: a point on the near plane has NDC z = -1, on the far plane +1.
    let near = p * DVec4::new(0.0, 0.0, -f64::from(s.camera.near), 1.0);
    let far = p * DVec4::new(0.0, 0.0, -f64::from(s.camera.far), 1.0);
    assert!((near.z / near.w + 1.0).abs() < 1e-9);
    assert!((far.z / far.w - 1.0).abs() < 1e-9);
    // fovy is vertical: the top of the frustum at distance 1 is at tan(fovy / 2).
    let top = (s.camera.fovy_deg as f64 / 2.0).to_radians().tan();
    let clip = p * DVec4::new(0.0, top, -1.0, 1.0);
    assert!((clip.y / clip.w - 1.0).abs() < 1e-9);

    // The lecture's normal matrix keeps view-space normals perpendicular to tangents.
    let n_obj = DVec3::new(1.0, 2.0, 3.0).normalize();
    let t_obj = n_obj.any_orthonormal_vector();
    let n = s.normal_matrix_f64().transform_vector3(n_obj);
    let t = (v * w).transform_vector3(t_obj);
    assert!(n.dot(t).abs() < 1e-12);

    let f = s.mvp() * Vec4::new(0.0, 0.0, 0.0, 1.0);
    assert!(f.w > 0.0);
}

#[test]
fn aspect_uses_width_over_height() {
    let s = Scene::from_toml_str("[render]\nwidth = 200\nheight = 100\n").unwrap();
    assert_eq!(s.aspect(), 2.0);
    let p = s.proj_matrix_f64();
    assert!((p.y_axis.y / p.x_axis.x - 2.0).abs() < 1e-12);
}

#[test]
fn textures_from_the_scene_and_the_mtl() {
    use texture::{Filter, MapKind, Wrap};
    // The .mtl's map_Kd, with the OBJ's vt (v flipped to the image's top row).
    let s = Scene::load(fixture("textured_cube.toml")).unwrap();
    assert_eq!(s.textures.len(), 1);
    let t = &s.textures[0];
    assert_eq!((t.map, t.uniform.as_str()), (MapKind::Kd, ""));
    assert_eq!((t.image.width, t.image.height), (32, 32));
    assert_eq!(s.mesh.uvs.len(), s.mesh.positions.len());
    assert!(s.mesh.uvs.contains(&[1.0, 0.0]));

    // A [[texture]] with every key, relative to the scene's folder.
    let text = "[[texture]]\nuniform = \"material.diffuse\"\nfile = \"bricks.png\"\nfilter = \"nearest\"\nwrap = \"clamp\"\nmipmaps = false\n";
    let s = Scene::from_toml_str_in(text, &fixture("")).unwrap();
    let t = &s.textures[0];
    assert_eq!(t.map, MapKind::Kd);
    assert_eq!(
        (t.sampling.filter, t.sampling.wrap, t.sampling.mipmaps),
        (Filter::Nearest, Wrap::Clamp, false)
    );
    assert_eq!(MapKind::from_name("mapKs"), MapKind::Ks);
    assert_eq!(MapKind::from_name("u_normalMap"), MapKind::Normal);
    assert_eq!(MapKind::from_name("texture_diffuse1"), MapKind::Kd);

    // Bad values point at themselves; a missing file is an I/O error (exit 2).
    let (msg, at) =
        invalid_at("[[texture]]\nuniform = \"mapKd\"\nfile = \"bricks.png\"\nfilter = \"cubic\"\n");
    assert!(msg.contains("`filter`"), "{msg}");
    assert_eq!(at, "\"cubic\"");
    let text = "[[texture]]\nuniform = \"mapKd\"\nfile = \"nope.png\"\n";
    let e = Scene::from_toml_str_in(text, &fixture("")).unwrap_err();
    assert!(e.is_missing_file(), "{e:?}");
    assert_eq!(&text[e.span().unwrap()], "\"nope.png\"");
    let text = "[[texture]]\nuniform = \"mapKd\"\nfile = \"cube.mtl\"\n";
    let e = Scene::from_toml_str_in(text, &fixture("")).unwrap_err();
    assert!(!e.is_missing_file(), "{e:?}");
    assert!(e.to_string().contains("not a PNG"), "{e}");

    // A cube map: six faces stacked in GL order; five faces, or two of different sizes, are
    // errors pointing at the list; `file` and `faces` together too.
    let cube = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/render/cube_map");
    let s = Scene::load(cube.join("scene.toml")).unwrap();
    let t = &s.textures[0];
    assert!(t.cube);
    assert_eq!((t.image.width, t.image.height), (16, 96));
    let nz = texture::TextureImage::load(&cube.join("nz.png")).unwrap();
    assert_eq!(t.image.rgba[5 * 16 * 16 * 4..], nz.rgba[..]);
    let five = "[[texture]]\nuniform = \"env\"\nfaces = [\"px.png\", \"nx.png\", \"py.png\", \"ny.png\", \"pz.png\"]\n";
    let e = Scene::from_toml_str_in(five, &cube).unwrap_err();
    assert!(e.to_string().contains("six"), "{e}");
    assert!(five[e.span().unwrap()].starts_with("[\"px.png\""));
    let mixed = "[[texture]]\nuniform = \"env\"\nfaces = [\"px.png\", \"nx.png\", \"py.png\", \"ny.png\", \"pz.png\", \"bricks.png\"]\n";
    let tmp = std::env::temp_dir().join(format!("shadecheck-cube-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    std::fs::copy(fixture("bricks.png"), tmp.join("bricks.png")).unwrap();
    for f in ["px", "nx", "py", "ny", "pz"] {
        let name = format!("{f}.png");
        std::fs::copy(cube.join(&name), tmp.join(&name)).unwrap();
    }
    let e = Scene::from_toml_str_in(mixed, &tmp).unwrap_err();
    let _ = std::fs::remove_dir_all(&tmp);
    assert!(e.to_string().contains("square and of one size"), "{e}");
    let both = "[[texture]]\nuniform = \"env\"\nfile = \"px.png\"\nfaces = []\n";
    let e = Scene::from_toml_str_in(both, &cube).unwrap_err();
    assert!(e.to_string().contains("not both"), "{e}");

    // JPEG, colour and grey, decode to the PNG's picture (within JPEG's loss).
    let png = texture::TextureImage::load(&fixture("bricks.png")).unwrap();
    for (file, grey) in [("bricks.jpg", false), ("bricks_grey.jpg", true)] {
        let jpg = texture::TextureImage::load(&fixture(file)).unwrap();
        assert_eq!((jpg.width, jpg.height), (png.width, png.height), "{file}");
        let (mut sum, mut n) = (0.0, 0.0);
        for (a, b) in png.rgba.chunks_exact(4).zip(jpg.rgba.chunks_exact(4)) {
            let want = if grey {
                (0.299 * f64::from(a[0]) + 0.587 * f64::from(a[1]) + 0.114 * f64::from(a[2]))
                    .round()
            } else {
                f64::from(a[0])
            };
            sum += (want - f64::from(b[0])).abs();
            n += 1.0;
            assert_eq!(b[3], 255);
        }
        // 4:2:0 chroma on a 32x32 brick pattern costs ~13/255; a wrong decode costs ~100.
        assert!(sum / n < 25.0, "{file}: mean error {} of 255", sum / n);
    }
}
