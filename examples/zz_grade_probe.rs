use std::time::Instant;
use shadecheck::{source, front, render, scene::Scene, compare, diagnostics::SourceDb};
fn main() {
    let mut db = SourceDb::new();
    let (progs, _) = source::load_programs(&mut db, &["shaders/glsl/phong".into()], &Default::default());
    let t = Instant::now();
    let (p, _) = front::build(&db, &progs[0]);
    let p = p.unwrap();
    println!("build {:?}", t.elapsed());
    let t = Instant::now();
    let r = render::Renderer::shared().unwrap();
    println!("device {:?}", t.elapsed());
    for size in [256u32, 512] {
        let mut s = Scene::default();
        s.render.width = size; s.render.height = size;
        let b = render::bind(&p, &s, &render::Profile::default()).unwrap();
        for _ in 0..3 {
            let t = Instant::now();
            let pr = r.prepare(&b, &s).unwrap();
            let tp = t.elapsed();
            let t = Instant::now();
            let f = r.draw(&pr, &s).unwrap();
            let td = t.elapsed();
            let img = image::DynamicImage::ImageRgba8(f.to_rgba8()).into_rgb8();
            let t = Instant::now();
            let c = compare::compare(&img, &img, &Default::default()).unwrap();
            let tc = t.elapsed();
            let t = Instant::now();
            let _ = shadecheck::reference::render_reference(&s, shadecheck::reference::Model::Phong).unwrap();
            let tr = t.elapsed();
            println!("{size}: prepare {tp:?} draw {td:?} compare {tc:?} ref {tr:?} {}", c.metrics.mean_flip);
        }
    }
}
