use shadecheck::diagnostics::SourceDb;
use shadecheck::source::{self, LoadOptions};
fn main() {
    let paths: Vec<std::path::PathBuf> = std::env::args().skip(1).map(Into::into).collect();
    let mut db = SourceDb::new();
    let (programs, diags) = source::load_programs(&mut db, &paths, &LoadOptions::default());
    eprintln!("{diags:?}");
    for p in &programs {
        let (prog, d) = shadecheck::front::build(&db, p);
        eprintln!("{d:?}");
        let Some(prog) = prog else { continue };
        for u in &prog.units {
            println!("==== unit text\n{}", u.text);
            for (h, g) in u.module.global_variables.iter() {
                println!(
                    "global {h:?} {:?} {:?} {:?}",
                    g.name, g.space, u.module.types[g.ty].name
                );
            }
            for (h, f) in u.module.functions.iter() {
                println!("---- fn {h:?} {:?}", f.name);
                dump(u, f);
            }
            for ep in &u.module.entry_points {
                println!("---- ep {:?}", ep.name);
                dump(u, &ep.function);
            }
        }
    }
}
fn dump(u: &shadecheck::front::Unit, f: &naga::Function) {
    println!("args {:?}", f.arguments);
    println!("result {:?}", f.result);
    for (h, l) in f.local_variables.iter() {
        println!("local {h:?} {:?} init {:?}", l.name, l.init);
    }
    for (h, e) in f.expressions.iter() {
        let sp = f.expressions.get_span(h);
        let txt = sp
            .to_range()
            .map(|r| u.text.get(r).unwrap_or("?").to_string())
            .unwrap_or_default();
        println!(
            "  {h:?} = {e:?}    // {:?} {:?}",
            txt.replace("\n", " "),
            sp
        );
    }
    println!("body {:#?}", f.body);
}
