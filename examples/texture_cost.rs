//! What a textured render pays for its map: a 512 x 512 map's upload with its mip chain
//! (`Renderer::upload_texture`: built, written and waited for, as the first render reading it
//! pays) against a warm 512 x 512 textured draw. The columns are interleaved round by round, so
//! load from other work on the machine falls on all of them alike; medians of `ROUNDS`.
//! Run in release: `cargo run --release --example texture_cost`.

use std::sync::Arc;
use std::time::{Duration, Instant};

use shadecheck::diagnostics::SourceDb;
use shadecheck::render::{self, Profile, Renderer};
use shadecheck::scene::texture::{MapKind, Sampling, SceneTexture, TextureImage};
use shadecheck::scene::Scene;
use shadecheck::source::{self, LoadOptions};

const ROUNDS: usize = 61;

/// A `size`² map whose first texel holds `first`, so maps of different rounds differ.
fn map(size: u32, first: u32) -> Arc<TextureImage> {
    let mut rgba: Vec<u8> = (0..size * size)
        .flat_map(|i| [(i % 251) as u8, (i / size % 241) as u8, 128, 255])
        .collect();
    rgba[..4].copy_from_slice(&first.to_le_bytes());
    Arc::new(TextureImage {
        width: size,
        height: size,
        rgba,
    })
}

fn median(mut v: Vec<Duration>) -> f64 {
    v.sort();
    v[v.len() / 2].as_secs_f64() * 1e3
}

fn main() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut db = SourceDb::new();
    let (programs, _) = source::load_programs(
        &mut db,
        &[root.join("fixtures/roles/textured_course")],
        &LoadOptions::default(),
    );
    let program = shadecheck::front::build(&db, &programs[0])
        .0
        .expect("the fixture builds");
    let profile = Profile::default();
    let roles = shadecheck::roles::infer(&program, &profile, shadecheck::roles::Options::ROLES);
    let renderer = Renderer::new().expect("a renderer");
    let mut scene = Scene::default();
    scene.textures.push(SceneTexture {
        uniform: "mapKd".into(),
        image: map(512, 0),
        sampling: Sampling::default(),
        map: MapKind::Kd,
        origin: "texture_cost".into(),
        cube: false,
    });
    let bound = render::bind_roles(&program, &scene, &roles, &profile).unwrap();
    let warm = renderer.prepare(&bound, &scene).unwrap();
    renderer.draw(&warm, &scene).unwrap();
    let image = scene.textures[0].image.clone();
    let time = |f: &mut dyn FnMut()| {
        let t = Instant::now();
        f();
        t.elapsed()
    };
    let mut cols: [Vec<Duration>; 6] = Default::default();
    let mut n = 1;
    let mut last = map(512, n);
    renderer.upload_texture(&last, true).unwrap();
    for _ in 0..ROUNDS {
        n += 1;
        let (fresh, flat, tiny) = (map(512, n), map(512, n + 1_000_000), map(1, n));
        cols[0].push(time(&mut || renderer.upload_texture(&fresh, true).unwrap()));
        cols[1].push(time(&mut || renderer.upload_texture(&flat, false).unwrap()));
        cols[2].push(time(&mut || renderer.upload_texture(&tiny, true).unwrap()));
        cols[3].push(time(&mut || renderer.upload_texture(&last, true).unwrap()));
        cols[4].push(time(&mut || {
            renderer.draw(&warm, &scene).unwrap();
        }));
        cols[5].push(time(&mut || {
            std::hint::black_box(image.mip_chain());
        }));
        last = fresh;
    }
    let [up, flat, tiny, again, draw, chain] = cols.map(median);
    println!(
        "{} ({}), medians of {ROUNDS} interleaved rounds",
        renderer.info.name, renderer.info.backend
    );
    let pct = |x: f64| 100.0 * x / draw;
    println!("warm 512x512 textured draw (draw + readback)   {draw:6.2} ms");
    println!(
        "upload a new 512x512 map + mip chain          {up:6.2} ms  {:5.1}% of the draw",
        pct(up)
    );
    println!(
        "upload a new 512x512 map, level 0 only        {flat:6.2} ms  {:5.1}%",
        pct(flat)
    );
    println!(
        "upload a new 1x1 map                          {tiny:6.2} ms  {:5.1}%",
        pct(tiny)
    );
    println!(
        "upload the 512x512 map of the round before    {again:6.2} ms  {:5.1}%",
        pct(again)
    );
    println!(
        "mip chain of a 512x512 map alone (CPU)        {chain:6.2} ms  {:5.1}%",
        pct(chain)
    );
}
