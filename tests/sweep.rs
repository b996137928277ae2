//! The speed/error sweep and the error budget (on lavapipe in CI).

mod common;

use std::path::Path;

use shadecheck::diagnostics::SourceDb;
use shadecheck::front;
use shadecheck::scene::Scene;
use shadecheck::source::{self, LoadOptions};
use shadecheck::sweep::{self, Shading};

fn program(path: &str) -> front::Program {
    let mut db = SourceDb::new();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let (programs, _) = source::load_programs(&mut db, &[root.join(path)], &LoadOptions::default());
    front::build(&db, &programs[0]).0.expect("builds")
}

#[test]
fn sweep_measures_every_configuration_and_finds_the_front() {
    let gouraud = program("shaders/glsl/gouraud_phong");
    let phong = program("shaders/wgsl/phong.wgsl");
    assert_eq!(sweep::shading_of(&gouraud), Shading::Gouraud);
    assert_eq!(sweep::shading_of(&phong), Shading::PerFragment);
    let programs = vec![
        ("gouraud_phong".to_string(), &gouraud),
        ("phong".to_string(), &phong),
    ];
    let tess = [(8, 4), (32, 16), (128, 64)];
    let samples = sweep::sweep(&programs, &Scene::default(), &tess, &[(128, 128)], 1).unwrap();
    assert_eq!(samples.len(), 6);
    for name in ["gouraud_phong", "phong"] {
        let errs: Vec<f64> = samples
            .iter()
            .filter(|s| s.program == name)
            .map(|s| s.mean_flip)
            .collect();
        assert!(
            errs.windows(2).all(|w| w[1] < w[0]),
            "{name}: error should fall with tessellation: {errs:?}"
        );
    }
    // Per-fragment shading beats Gouraud at equal tessellation, most of all in the highlight.
    for (g, p) in samples[..3].iter().zip(&samples[3..]) {
        assert!(p.highlight_abs < g.highlight_abs, "{g:?} vs {p:?}");
    }
    let front = sweep::pareto_front(&samples);
    assert!(!front.is_empty());
    for w in front.windows(2) {
        assert!(
            samples[w[1]].frame_ms >= samples[w[0]].frame_ms
                && samples[w[1]].mean_flip < samples[w[0]].mean_flip
        );
    }
    let dir = common::scratch_dir("sweep");
    sweep::write_csv(&samples, &dir.join("s.csv")).unwrap();
    sweep::plot(&samples, &dir.join("s.png"), "test").unwrap();
    sweep::plot(&samples, &dir.join("s.svg"), "test").unwrap();
    let csv = std::fs::read_to_string(dir.join("s.csv")).unwrap();
    assert_eq!(csv.lines().count(), 7);
    assert!(image::open(dir.join("s.png")).is_ok());
    assert!(std::fs::read_to_string(dir.join("s.svg"))
        .unwrap()
        .contains("<svg"));
}

#[test]
fn error_budget_picks_the_coarsest_sphere_that_meets_it() {
    let phong = program("shaders/glsl/phong");
    let mut scene = Scene::default();
    scene.render.width = 256;
    scene.render.height = 256;
    let budget = 0.01;
    let (chosen, tried) = sweep::choose_tessellation("phong", &phong, &scene, budget).unwrap();
    let chosen = chosen.expect("some tessellation meets 0.01");
    assert!(chosen.mean_flip <= budget);
    // Every coarser one tried missed the budget.
    assert!(
        tried[..tried.len() - 1]
            .iter()
            .all(|s| s.mean_flip > budget),
        "{tried:?}"
    );
    assert!(
        tried.len() >= 2,
        "the coarsest sphere should not already meet {budget}"
    );
    // An impossible budget says so and stops at the finest.
    let (none, tried) = sweep::choose_tessellation("phong", &phong, &scene, 0.0).unwrap();
    assert!(none.is_none());
    assert_eq!(tried.len(), sweep::TESSELLATIONS.len());
}
