use std::time::Instant;
fn main() {
    let p = "/tmp/g2/submissions/correct/high-ns.png";
    let img = image::open(p).unwrap();
    let t = Instant::now();
    for _ in 0..20 { let _ = image::open(p).unwrap().into_rgb8(); }
    println!("decode {:?}", t.elapsed() / 20);
    let t = Instant::now();
    for _ in 0..20 { let _ = image::open("/tmp/g2/reference/high-ns.mask.png").unwrap().into_luma8(); }
    println!("decode mask {:?}", t.elapsed() / 20);
    let t = Instant::now();
    for _ in 0..20 { let mut b = Vec::new(); img.write_to(&mut std::io::Cursor::new(&mut b), image::ImageFormat::Png).unwrap(); }
    println!("encode {:?}", t.elapsed() / 20);
    let t = Instant::now();
    for _ in 0..20 { let _ = std::fs::read(p).unwrap(); }
    println!("read {:?}", t.elapsed() / 20);
}
