use shadecheck::grade::diagnose::stats;
fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let r = image::open(&a[0]).unwrap().into_rgb8();
    let m: Vec<bool> = image::open(&a[1]).unwrap().into_luma8().pixels().map(|p| p.0[0] > 127).collect();
    for s in &a[2..] {
        let i = image::open(s).unwrap().into_rgb8();
        println!("{s}: {:?}", stats(&i, &m));
    }
    println!("ref: {:?}", stats(&r, &m));
}
