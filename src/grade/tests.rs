//! Unit tests of grading: scores, penalties, shards, scene preparation, the diagnosis on
//! synthetic images, atomic writes, fingerprints, Gradescope's document and the report.

use std::collections::BTreeMap;
use std::path::Path;

use image::{Rgb, RgbImage};

use super::batch::{Shard, Submission};
use super::diagnose::{self, Shot};
use super::scenes::{self, LightKind, Role, Term};
use super::*;
use crate::scene::{Light, Scene};

fn scene_result(name: &str, passed: bool) -> SceneResult {
    SceneResult {
        scene: name.into(),
        passed,
        flip_mean: if passed { 0.0 } else { 0.2 },
        flip_p50: 0.0,
        flip_p90: 0.0,
        flip_p99: 0.0,
        flip_p999: 0.0,
        flip_max: 0.0,
        pixels: 100,
        coverage_mismatch: 0,
        nan_pixels: 0,
        inf_pixels: 0,
        image: format!("submissions/x/{name}.png"),
        diff: Some(format!("submissions/x/{name}.diff.png")),
        render_ms: 1.0,
    }
}

fn result(name: &str, status: Status, scenes: Vec<SceneResult>) -> SubmissionResult {
    SubmissionResult {
        score: score(status, &scenes, 0.0),
        scenes,
        elapsed_s: 0.5,
        fingerprint: "0".into(),
        ..SubmissionResult::new(name, status, "0")
    }
}

#[test]
fn score_is_the_share_of_scenes_passed_less_the_penalty() {
    let s = vec![
        scene_result("a", true),
        scene_result("b", true),
        scene_result("c", false),
        scene_result("d", true),
    ];
    assert_eq!(score(Status::Fail, &s, 0.0), 0.75);
    assert_eq!(score(Status::Fail, &s, 0.2), 0.6);
    assert_eq!(score(Status::Fail, &s, 5.0), 0.0);
    for st in [Status::Error, Status::Timeout, Status::Crash] {
        assert_eq!(score(st, &s, 0.0), 0.0);
    }
    assert_eq!(score(Status::Pass, &[], 0.0), 0.0);
}

#[test]
fn penalty_counts_each_code_once_and_caps_at_one() {
    let table: BTreeMap<String, f64> = [
        ("unclamped-pow".to_string(), 0.1),
        ("missing-specular".to_string(), 0.7),
        ("normal-matrix".to_string(), 0.5),
    ]
    .into();
    assert_eq!(penalty(&table, ["unclamped-pow", "unclamped-pow"]), 0.1);
    assert_eq!(penalty(&table, ["unclamped-pow", "zero-normalize"]), 0.1);
    assert_eq!(penalty(&table, ["missing-specular", "normal-matrix"]), 1.0);
    assert_eq!(penalty(&BTreeMap::new(), ["unclamped-pow"]), 0.0);
}

#[test]
fn shards_are_disjoint_and_cover_the_class() {
    let subs: Vec<Submission> = (0..11)
        .map(|i| Submission {
            name: format!("s{i:02}"),
            dir: format!("class/s{i:02}").into(),
        })
        .collect();
    let mut seen = Vec::new();
    for k in 1..=3 {
        let shard: Shard = format!("{k}/3").parse().unwrap();
        let part = shard.select(subs.clone());
        assert!((3..=4).contains(&part.len()));
        seen.extend(part.into_iter().map(|s| s.name));
    }
    seen.sort();
    assert_eq!(
        seen,
        subs.iter().map(|s| s.name.clone()).collect::<Vec<_>>()
    );
    for bad in ["0/3", "4/3", "1/0", "x/2", "3"] {
        assert!(bad.parse::<Shard>().is_err(), "{bad}");
    }
}

#[test]
fn roles_come_from_the_scene_names() {
    assert_eq!(Role::of_name("term-specular"), Role::Specular);
    assert_eq!(
        Role::of_name("term-attenuation-far").term(),
        Some(Term::Attenuation)
    );
    assert_eq!(Role::of_name("high-ns"), Role::General);
    assert_eq!(Role::of_name("term-whatever"), Role::General);
}

#[test]
fn the_default_set_parses_and_covers_what_the_issue_asks() {
    let set = scenes::default_set();
    let all = LightKind::ALL;
    let prepared: Vec<(String, Scene)> = set
        .iter()
        .map(|s| {
            (
                s.name.clone(),
                scenes::prepare(s, &all, None).unwrap().unwrap(),
            )
        })
        .collect();
    let get = |n: &str| &prepared.iter().find(|(m, _)| m == n).unwrap().1;
    // Off-axis camera with rotation, non-uniform scale.
    let off = get("offaxis-rotated");
    assert!(off.camera.position.x.abs() > 1.0 && off.object.rotate_deg.length() > 0.0);
    let s = get("nonuniform-scale").object.scale;
    assert!(s.x != s.y && s.y != s.z);
    // Point lights at two distances other than 1.
    let dist = |n: &str| match get(n).lights[0] {
        Light::Point(p) => p.position.length(),
        _ => panic!("{n}: the first light is a point light"),
    };
    let (near, far) = (dist("term-attenuation-near"), dist("term-attenuation-far"));
    assert!((near - 2.0).abs() < 1e-3 && (far - 4.0).abs() < 1e-3);
    // Ambient with Ka != Kd; a high and a low Ns.
    let c = get("colored-material");
    assert!(c.ambient.length() > 0.0 && c.material.ka != c.material.kd);
    assert!(get("high-ns").material.ns >= 100.0 && get("low-ns").material.ns <= 5.0);
    // Every term is isolated.
    let roles: Vec<Role> = set.iter().map(|s| s.role).collect();
    for r in [
        Role::Ambient,
        Role::Diffuse,
        Role::Specular,
        Role::AttenuationNear,
        Role::AttenuationFar,
        Role::Spot,
    ] {
        assert!(roles.contains(&r), "{r:?}");
    }
    let spec = get("term-specular");
    assert_eq!(
        (spec.material.kd.length(), spec.material.ka.length()),
        (0.0, 0.0)
    );
    assert_eq!(get("term-diffuse").material.ks.length(), 0.0);
}

/// The generator of the shipped map (`fixtures/grade-scenes/textured.png`), integers only: red
/// along u, green along v, blue falling along both, and a dark dot of radius 8 in each
/// 32-texel square (detail the mip levels average away).
fn shipped_map_texel(x: u32, y: u32) -> [u8; 3] {
    let (dx, dy) = (2 * (x % 32) as i32 - 31, 2 * (y % 32) as i32 - 31);
    let base = [x as u8, y as u8, (255 - (x + y) / 2) as u8];
    if dx * dx + dy * dy < 16 * 16 {
        base.map(|c| c / 4)
    } else {
        base
    }
}

/// The shipped map is what its generator makes (`SHADECHECK_UPDATE_IMAGES=1` rewrites it), small,
/// and the `textured` scene gives it to the diffuse, ambient and specular maps only.
#[test]
fn the_shipped_map_is_its_generators_and_reaches_the_maps() {
    let made = RgbImage::from_fn(256, 256, |x, y| Rgb(shipped_map_texel(x, y)));
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/grade-scenes/textured.png");
    if std::env::var_os("SHADECHECK_UPDATE_IMAGES").is_some() {
        made.save(&path).unwrap();
    }
    assert!(scenes::SHIPPED_MAP_PNG.len() < 100_000);
    let shipped = scenes::shipped_map();
    assert_eq!((shipped.width, shipped.height), (256, 256));
    let want: Vec<u8> = made
        .pixels()
        .flat_map(|p| [p[0], p[1], p[2], 255])
        .collect();
    assert!(
        shipped.rgba == want,
        "textured.png differs from its generator"
    );
    // Only a textured reference gets the scene; its maps are the shipped image.
    let plain = scenes::default_set_for(false);
    assert!(plain.iter().all(|s| !s.shipped_map && s.name != "textured"));
    assert_eq!(plain, scenes::default_set());
    let set = scenes::default_set_for(true);
    assert_eq!(set.len(), plain.len() + 1);
    let spec = set.iter().find(|s| s.name == "textured").unwrap();
    let scene = scenes::prepare(spec, &LightKind::ALL, None)
        .unwrap()
        .unwrap();
    let maps: Vec<_> = scene.textures.iter().map(|t| t.map).collect();
    use crate::scene::texture::MapKind;
    assert_eq!(maps, [MapKind::Kd, MapKind::Ka, MapKind::Ks]);
    assert!(scene
        .textures
        .iter()
        .all(|t| t.uniform.is_empty() && std::sync::Arc::ptr_eq(&t.image, &shipped)));
    // Without the flag, the same text has no texture.
    let bare = scenes::SceneSpec::new("textured", &spec.toml, Path::new(""));
    assert!(scenes::prepare(&bare, &LightKind::ALL, None)
        .unwrap()
        .unwrap()
        .textures
        .is_empty());
}

fn intensity(l: &Light) -> f32 {
    match l {
        Light::Directional(d) => d.radiance.length(),
        Light::Point(p) => p.intensity.length(),
        Light::Spot(s) => s.intensity.length(),
    }
}

#[test]
fn only_lights_the_reference_reads_are_on() {
    let set = scenes::default_set();
    let by = |n: &str| set.iter().find(|s| s.name == n).unwrap();
    let kinds = [LightKind::Directional, LightKind::Point];
    // A general scene: the spot is off; every kind is present.
    let s = scenes::prepare(by("offaxis-rotated"), &kinds, Some([64, 32]))
        .unwrap()
        .unwrap();
    assert_eq!((s.render.width, s.render.height), (64, 32));
    for l in &s.lights {
        let on = intensity(l) > 0.0;
        assert_eq!(on, LightKind::of(l) != LightKind::Spot, "{l:?}");
    }
    // A term scene keeps only its first light the reference reads.
    let s = scenes::prepare(by("term-specular"), &[LightKind::Point], None)
        .unwrap()
        .unwrap();
    let on: Vec<LightKind> = s
        .lights
        .iter()
        .filter(|l| intensity(l) > 0.0)
        .map(LightKind::of)
        .collect();
    assert_eq!(on, vec![LightKind::Point]);
    assert_eq!(
        s.lights.len(),
        3,
        "the missing kinds are added, switched off"
    );
    // The spot scene does not apply to a reference without a spot light.
    let why = scenes::prepare(by("term-spot"), &kinds, None)
        .unwrap()
        .unwrap_err();
    assert!(why.contains("spot"), "{why}");
    // Ambient only: every light off, all kinds there (a correct normalize() never sees 0).
    let s = scenes::prepare(by("term-ambient"), &kinds, None)
        .unwrap()
        .unwrap();
    assert_eq!(s.lights.len(), 3);
    assert!(s.lights.iter().all(|l| intensity(l) == 0.0));
    let (keep, skipped) = scenes::applicable(set.clone(), &kinds, None).unwrap();
    assert_eq!(keep.len(), set.len() - 1);
    assert_eq!(skipped[0].scene, "term-spot");
}

#[test]
fn config_files_are_checked() {
    let dir = std::env::temp_dir().join(format!("shadecheck-grade-config-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("c.toml");
    std::fs::write(
        &p,
        "[thresholds]\nmean_flip = 0.02\npercentile = \"p999\"\n[penalties]\nunclamped-pow = 0.25\n",
    )
    .unwrap();
    let c = Config::load(&p).unwrap();
    assert_eq!(c.thresholds.mean_flip, 0.02);
    assert_eq!(c.thresholds.percentile, Percentile::P999);
    assert_eq!(
        c.thresholds.percentile_flip,
        Thresholds::default().percentile_flip
    );
    assert_eq!(c.penalties["unclamped-pow"], 0.25);
    for bad in [
        "[penalties]\nnot-a-lint = 0.1\n",
        "[penalties]\nunclamped-pow = 2.0\n",
        "[thresholds]\nmean = 0.1\n",
        "[thresholds]\npercentile = \"p42\"\n",
    ] {
        std::fs::write(&p, bad).unwrap();
        assert!(Config::load(&p).is_err(), "{bad}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn atomic_writes_leave_no_temporary_and_fingerprints_follow_the_files() {
    let dir = std::env::temp_dir().join(format!("shadecheck-grade-atomic-{}", std::process::id()));
    let sub = dir.join("sub");
    std::fs::create_dir_all(&sub).unwrap();
    let r = result("x", Status::Pass, vec![scene_result("a", true)]);
    let p = dir.join("deep/result.json");
    write_json_atomic(&p, &r).unwrap();
    assert_eq!(read_result(&p).unwrap(), r);
    let names: Vec<String> = std::fs::read_dir(p.parent().unwrap())
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, vec!["result.json".to_string()]);

    std::fs::write(sub.join("a.fs"), "void main() {}").unwrap();
    let f1 = fingerprint(b"job", &sub);
    assert_eq!(f1, fingerprint(b"job", &sub));
    assert_ne!(f1, fingerprint(b"job2", &sub));
    std::fs::write(sub.join("a.fs"), "void main() { }").unwrap();
    assert_ne!(f1, fingerprint(b"job", &sub));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A disc of radius `r` at `c` in a `w`x`w` image, brightness from `f(dx, dy)` (0..1).
fn disc(w: u32, c: (f64, f64), r: f64, f: impl Fn(f64, f64) -> f64) -> (RgbImage, Vec<bool>) {
    let mut mask = Vec::new();
    let img = RgbImage::from_fn(w, w, |x, y| {
        let (dx, dy) = (x as f64 - c.0, y as f64 - c.1);
        let inside = dx * dx + dy * dy <= r * r;
        mask.push(inside);
        if inside {
            let v = (f(dx, dy).clamp(0.0, 1.0) * 255.0).round() as u8;
            Rgb([v, v, v])
        } else {
            Rgb([112, 145, 191])
        }
    });
    (img, mask)
}

fn diagnose_one(
    role: Role,
    scene: &Scene,
    reference: &RgbImage,
    sub: &RgbImage,
    mask: &[bool],
) -> TermResult {
    let shot = Shot {
        scene_name: "s",
        scene,
        reference,
        submission: sub,
        mask,
        reference_mask: mask,
        passed: false,
        flip_mean: 0.1,
        nan: false,
    };
    let shots: BTreeMap<Role, Shot> = [(role, shot)].into_iter().collect();
    let t = role.term().unwrap();
    diagnose::diagnose(&shots, &BTreeMap::new())
        .into_iter()
        .find(|r| r.term == t)
        .unwrap()
}

#[test]
fn diagnosis_names_the_classic_mistakes() {
    let scene = Scene::default();
    let highlight = |cx: f64, cy: f64, s: f64| {
        move |dx: f64, dy: f64| (-((dx - cx).powi(2) + (dy - cy).powi(2)) / (2.0 * s * s)).exp()
    };
    let (r, mask) = disc(64, (32.0, 32.0), 24.0, highlight(5.0, -5.0, 3.0));
    let (black, _) = disc(64, (32.0, 32.0), 24.0, |_, _| 0.0);
    let (moved, _) = disc(64, (32.0, 32.0), 24.0, highlight(-8.0, 6.0, 3.0));
    let (wide, _) = disc(64, (32.0, 32.0), 24.0, highlight(5.0, -5.0, 5.0));
    let msg = |sub: &RgbImage| diagnose_one(Role::Specular, &scene, &r, sub, &mask).message;
    assert_eq!(msg(&black), "no specular highlight");
    assert!(
        msg(&moved).starts_with("specular highlight in the wrong place"),
        "{}",
        msg(&moved)
    );
    assert!(
        msg(&wide).starts_with("specular highlight too large"),
        "{}",
        msg(&wide)
    );

    // Diffuse: a light from the other side is L with the wrong sign; a narrow lobe is R·V.
    let lambert = |lx: f64, ly: f64| {
        move |dx: f64, dy: f64| {
            let (nx, ny) = (dx / 24.0, dy / 24.0);
            let nz = (1.0 - nx * nx - ny * ny).max(0.0).sqrt();
            let (lz, k) = (0.6f64, (lx * lx + ly * ly + 0.36f64).sqrt());
            ((nx * lx + ny * ly + nz * lz) / k).max(0.0)
        }
    };
    let (lit, _) = disc(64, (32.0, 32.0), 24.0, lambert(0.6, -0.5));
    let (opposite, _) = disc(64, (32.0, 32.0), 24.0, lambert(-0.6, 0.5));
    let (lobe, _) = disc(64, (32.0, 32.0), 24.0, highlight(8.0, -7.0, 5.0));
    let dif = |sub: &RgbImage| diagnose_one(Role::Diffuse, &scene, &lit, sub, &mask).message;
    assert!(
        dif(&opposite).contains("opposite side"),
        "{}",
        dif(&opposite)
    );
    assert!(dif(&lobe).contains("R·V"), "{}", dif(&lobe));

    // Ambient only: the flat colour says which constant was used.
    let mut s = Scene {
        ambient: glam::Vec3::splat(0.5),
        ..Scene::default()
    };
    s.material.ka = glam::Vec3::new(0.2, 0.5, 0.9);
    s.material.kd = glam::Vec3::new(0.9, 0.4, 0.1);
    let flat = |c: glam::Vec3| {
        let v = (c * 255.0).round();
        RgbImage::from_pixel(8, 8, Rgb([v.x as u8, v.y as u8, v.z as u8]))
    };
    let all = vec![true; 64];
    let reference = flat(s.material.ka * s.ambient);
    let amb = |sub: &RgbImage| diagnose_one(Role::Ambient, &s, &reference, sub, &all).message;
    assert_eq!(
        amb(&flat(s.material.kd * s.ambient)),
        "ambient term uses Kd instead of Ka"
    );
    assert_eq!(amb(&flat(glam::Vec3::ZERO)), "no ambient term");
    assert!(amb(&flat(glam::Vec3::new(0.3, 0.3, 0.3))).starts_with("ambient term is wrong"));
}

#[test]
fn attenuation_is_read_from_the_near_far_ratio() {
    let scene = Scene::default();
    let flat = |v: u8| RgbImage::from_pixel(8, 8, Rgb([v, v, v]));
    let all = vec![true; 64];
    let (rn, rf) = (flat(200), flat(50)); // the reference: 4x
    let check = |sn: u8, sf: u8| {
        let (a, b) = (flat(sn), flat(sf));
        let shot = |name, reference, submission| Shot {
            scene_name: name,
            scene: &scene,
            reference,
            submission,
            mask: &all,
            reference_mask: &all,
            passed: false,
            flip_mean: 0.1,
            nan: false,
        };
        let shots: BTreeMap<Role, Shot> = [
            (Role::AttenuationNear, shot("near", &rn, &a)),
            (Role::AttenuationFar, shot("far", &rf, &b)),
        ]
        .into_iter()
        .collect();
        diagnose::diagnose(&shots, &BTreeMap::new())
            .into_iter()
            .find(|t| t.term == Term::Attenuation)
            .unwrap()
    };
    assert!(check(120, 120).message.starts_with("no attenuation"));
    assert!(check(200, 100).message.starts_with("attenuation too weak"));
    assert_eq!(check(200, 52).verdict, Verdict::Ok);
    // Nothing rendered for a term: untested, with the reason.
    let why: BTreeMap<Term, String> = [(Term::Spot, "no spot light".to_string())].into();
    let t = diagnose::diagnose(&BTreeMap::new(), &why);
    assert_eq!(t.len(), Term::ALL.len());
    assert!(t.iter().all(|t| t.verdict == Verdict::Untested));
    assert_eq!(t[4].message, "no spot light");
}

fn job() -> Job {
    Job {
        format: FORMAT,
        version: "0".into(),
        reference: "ref".into(),
        reference_kind: ReferenceKind::Program,
        light_kinds: LightKind::ALL.to_vec(),
        scenes: vec![
            SceneSpec::new("a", "", Path::new("")),
            SceneSpec::new("b", "", Path::new("")),
        ],
        skipped: Vec::new(),
        size: None,
        config: Config::default(),
        timeout_s: 10.0,
        reference_hash: "0".into(),
        reference_sources: String::new(),
        bind: crate::roles::Binding::Names,
        profile: None,
    }
}

#[test]
fn gradescope_has_a_test_per_scene_and_the_penalty() {
    let mut r = result(
        "x",
        Status::Fail,
        vec![scene_result("a", true), scene_result("b", false)],
    );
    r.penalty = 0.5;
    r.score = score(r.status, &r.scenes, r.penalty);
    let g = gradescope::results(&r, &job());
    let tests = g["tests"].as_array().unwrap();
    assert_eq!(tests.len(), 3);
    assert_eq!(tests[0]["score"], 1.0);
    assert_eq!(tests[1]["score"], 0.0);
    assert_eq!(tests[2]["score"], -0.5);
    assert_eq!(g["score"], 0.5);
    let e = result("y", Status::Error, Vec::new());
    let g = gradescope::results(&e, &job());
    assert_eq!(g["score"], 0.0);
    assert!(g["tests"][0]["output"]
        .as_str()
        .unwrap()
        .starts_with("not rendered"));
}

#[test]
fn the_report_escapes_names_and_notes_missing_images() {
    let mut r = result("<b>x&y</b>", Status::Fail, vec![scene_result("a", false)]);
    r.message = "a <script> in a message".into();
    let job = job();
    let summary = Summary::of(std::slice::from_ref(&r), &job);
    let dir = std::env::temp_dir().join("shadecheck-grade-report-none");
    let html = report::html(
        &job,
        &summary,
        &[(OutDir::new(dir), r)],
        &report::Images::Embed,
    );
    assert!(html.contains("&lt;b&gt;x&amp;y&lt;/b&gt;"));
    assert!(!html.contains("<script> in"));
    assert!(html.contains("class=\"missing\""));
    assert!(html.starts_with("<!DOCTYPE html>"));
}

#[test]
fn frame_rgb8_rounds_exactly_as_to_rgba8() {
    let mut values: Vec<f32> = (0..=2_000_000).map(|i| i as f32 / 2_000_000.0).collect();
    // Every half step and its neighbours, where rounding decides.
    for k in 0..=255 {
        let h = (k as f32 + 0.5) / 255.0;
        let mut x = h;
        for _ in 0..8 {
            values.push(x);
            x = f32::from_bits(x.to_bits() - 1);
        }
        let mut x = h;
        for _ in 0..8 {
            values.push(x);
            x = f32::from_bits(x.to_bits() + 1);
        }
    }
    values.extend([
        -1.0,
        -0.0,
        1.0,
        1.5,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::NAN,
        1e-45,
    ]);
    let frame = crate::render::Frame {
        width: values.len() as u32,
        height: 1,
        rgba: values.iter().map(|&v| [v, v, v, 1.0]).collect(),
        depth: vec![1.0; values.len()],
        draw_time: std::time::Duration::ZERO,
    };
    let (a, nan, inf) = frame_rgb8(&frame);
    assert_eq!((nan, inf), frame.nan_inf());
    let b = frame.to_rgba8();
    for (i, (p, q)) in a.pixels().zip(b.pixels()).enumerate() {
        assert_eq!(p.0, [q.0[0], q.0[1], q.0[2]], "value {}", values[i]);
    }
    // Both share `render::gpu::unorm8`: hold it to the rule it stands for, f32::round of the
    // clamped value, NaN as 0.
    for (v, p) in values.iter().zip(a.pixels()) {
        let want = if v.is_nan() {
            0
        } else {
            (v.clamp(0.0, 1.0) * 255.0).round() as u8
        };
        assert_eq!(p.0[0], want, "value {v}");
    }
}
