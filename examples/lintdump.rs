use shadecheck::diagnostics::SourceDb;
use shadecheck::source::{self, LoadOptions};
fn main() {
    let paths: Vec<std::path::PathBuf> = std::env::args().skip(1).map(Into::into).collect();
    for p in paths {
        let mut db = SourceDb::new();
        let (programs, diags) =
            source::load_programs(&mut db, &[p.clone()], &LoadOptions::default());
        let mut all = diags;
        for prog in &programs {
            let (built, d) = shadecheck::front::build(&db, prog);
            all.extend(d);
            let Some(built) = built else { continue };
            let t = std::time::Instant::now();
            let f = shadecheck::lint::lint(&db, &built, &Default::default(), &Default::default());
            let el = t.elapsed();
            let codes: Vec<_> = f
                .iter()
                .map(|x| format!("{}:{:?}", x.code(), x.diagnostic.severity))
                .collect();
            println!("=== {} {:?} {:?}", p.display(), el, codes);
            if std::env::var("V").is_ok() {
                print!(
                    "{}",
                    shadecheck::lint::sarif::to_human(&db, &all, &f, false)
                );
            }
        }
    }
}
