//! Links the `shadecheck` binary as a position-dependent executable where that is supported
//! (x86-64 GNU/Linux): a PIE's 20k relative relocations are applied at every start, each
//! dirtying a page of `.data.rel.ro`, which costs `check` about a tenth of its run (measured
//! with `scripts/bench-front.sh`). The library, tests and other crates are left as they are.

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let var = |k: &str| std::env::var(k).unwrap_or_default();
    if var("CARGO_CFG_TARGET_OS") == "linux"
        && var("CARGO_CFG_TARGET_ARCH") == "x86_64"
        && var("CARGO_CFG_TARGET_ENV") == "gnu"
    {
        println!("cargo:rustc-link-arg-bins=-no-pie");
    }
}
