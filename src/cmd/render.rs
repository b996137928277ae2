//! `render`: draw programs on the scene's object offscreen (wgpu; lavapipe without a GPU).

use std::path::PathBuf;

use anyhow::{Context, Result};

use shadecheck::diagnostics::{Class, Diagnostic, SourceDb};
use shadecheck::render::{self, RenderReport, Renderer};
use shadecheck::sweep::{self, BudgetOutcome};
use shadecheck::{reference, roles};

use super::{build_all, load_profile, load_scene, Format, Inputs, ModelArg, Size, Tessellation};
use crate::output::{self, Output};

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    inputs: Inputs,
    /// Scene file (TOML); the lecture's demo scene when absent.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// Binding profile (TOML) that renames or adds uniform names.
    #[arg(long)]
    profile: Option<PathBuf>,
    /// Output PNG (8-bit, as GL's default framebuffer).
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Override the scene's framebuffer size.
    #[arg(long)]
    size: Option<Size>,
    /// Override the sphere's tessellation, SLICESxSTACKS (e.g. 128x64; slices 3..=4096,
    /// stacks 2..=4096, as in a scene file).
    #[arg(long)]
    sphere: Option<Tessellation>,
    /// Pick the coarsest sphere whose render is within this mean FLIP of the exact reference.
    #[arg(long, conflicts_with = "sphere")]
    error_budget: Option<f64>,
    /// Also compare with the exact f64 reference of this model (sphere scenes).
    #[arg(long, value_enum)]
    against: Option<ModelArg>,
    /// Bind by names only, as a fixed host does: a uniform the profile does not name is an
    /// error (without it, roles are inferred and what nothing explains is neutral).
    #[arg(long)]
    strict: bool,
    #[arg(long, value_enum, default_value = "human")]
    format: Format,
}

/// Whether a program's roles read a spot light.
fn reads_spot(r: &roles::Roles) -> bool {
    r.assigned
        .iter()
        .any(|a| a.quantity.and_then(|q| q.light_kind()) == Some("spot"))
}

pub fn run(args: Args, out: Output) -> Result<u8> {
    let out = out.with_format(args.format);
    let mut db = SourceDb::new();
    let (programs, mut diags) = build_all(&mut db, &args.inputs, None);
    if let (Some(o), [_, _, ..]) = (&args.output, programs.as_slice()) {
        // One PNG per program would overwrite `-o` with each in turn.
        let names: Vec<&str> = programs.iter().map(|p| p.name.as_str()).collect();
        anyhow::bail!(
            "-o {} names one PNG, but {} programs were given ({}): render one program per -o",
            o.display(),
            programs.len(),
            names.join(", ")
        );
    }
    let scene = match load_scene(&mut db, args.scene.as_deref(), args.size) {
        Ok(mut s) => {
            if let Some(Tessellation(slices, stacks)) = args.sphere {
                s.set_sphere(slices, stacks);
            }
            Some(s)
        }
        Err(d) => {
            diags.extend(d);
            None
        }
    };
    let profile = load_profile(args.profile.as_deref())?;
    let mut reports = Vec::new();
    if let (Some(scene), false) = (&scene, diags.iter().any(Diagnostic::is_error)) {
        let options = if args.strict {
            roles::Options::NAMES
        } else {
            roles::Options::ROLES
        };
        for program in &programs {
            let inferred = roles::infer(program, &profile, options);
            let mut scene = scene.clone();
            scene.lights_per_kind = inferred.lights_per_kind();
            if args.scene.is_none() && reads_spot(&inferred) {
                scene.lights.push(shadecheck::scene::default_spot());
                diags.push(Diagnostic::note(
                    "default-spot",
                    "the program reads a spot light and no scene was given: the HW2 skeleton's spot light (at (0, 1, 0), aimed down) is added to the lecture's scene",
                ));
            }
            let bound = match render::bind_roles(program, &scene, &inferred, &profile) {
                Ok(b) => b,
                Err(d) => {
                    diags.extend(d);
                    continue;
                }
            };
            diags.extend(bound.notes.iter().cloned());
            let renderer = Renderer::shared()?;
            if let Some(budget) = args.error_budget {
                match sweep::apply_error_budget(program, &mut scene, budget)? {
                    BudgetOutcome::Met(line) => eprintln!("{line}"),
                    BudgetOutcome::Missed(d) => diags.push(d),
                }
            }
            let scene = &scene;
            let frame = match renderer.render(&bound, scene) {
                Ok(f) => f,
                Err(e) => {
                    diags.push(Diagnostic::error("render", e.to_string()));
                    continue;
                }
            };
            if let Some(o) = &args.output {
                frame
                    .to_rgba8()
                    .save(o)
                    .with_context(|| format!("cannot write {}", o.display()))?;
            }
            diags.extend(render::nan::explain(&frame, scene));
            let against_reference = match args.against {
                // The reference samples the textures the binding gave.
                Some(m) => Some(reference::error_stats(
                    &frame,
                    &bound.reference_scene(scene),
                    m.into(),
                )?),
                None => None,
            };
            reports.push(RenderReport::new(
                &program.name,
                &renderer.info,
                &frame,
                args.output.as_ref().map(|p| p.display().to_string()),
                against_reference,
            ));
        }
    }
    match out.format() {
        output::Format::Json | output::Format::Sarif => {
            out.envelope("renders", &reports, &db, &diags)?
        }
        output::Format::Human => {
            for r in &reports {
                print_report(r);
            }
            out.diagnostics_to_stderr(&db, &diags);
        }
    }
    let code = Output::exit_code(&diags);
    Ok(if code == Class::Usage.exit_code() {
        code
    } else {
        u8::from(code > 0 || reports.iter().any(RenderReport::has_non_finite))
    })
}

fn print_report(r: &RenderReport) {
    println!(
        "{}: {}x{} on {} ({}), {} pixels covered, {} NaN, {} Inf, draw {:.1} ms{}",
        r.program,
        r.width,
        r.height,
        r.adapter.name,
        r.adapter.backend,
        r.covered_pixels,
        r.nan_pixels,
        r.inf_pixels,
        r.draw_ms,
        r.output
            .as_ref()
            .map(|o| format!(", wrote {o}"))
            .unwrap_or_default()
    );
    if let Some(e) = &r.against_reference {
        println!(
            "  vs f64 reference ({} interior pixels): mean abs {:.3}/255, p99.9 {:.2}/255, max {:.2}/255, coverage mismatch {} px",
            e.pixels, e.mean_abs * 255.0, e.p999_abs * 255.0, e.max_abs * 255.0, e.coverage_mismatch
        );
    }
}
