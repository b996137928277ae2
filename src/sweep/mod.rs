//! Speed against error: programs and a scene in, one [`Sample`] per configuration out, plus the
//! Pareto front, a CSV and a plot.
//!
//! For every program, sphere tessellation and resolution: the warm time per frame (median of
//! repeated draws of a prepared pipeline, readback included) and the error against the exact f64
//! reference of the program's model (mean FLIP over the whole image, max and mean absolute
//! error over the sphere's interior, mean absolute error inside the highlight, where the
//! reference's specular term is over 0.05). The model (Phong or Blinn-Phong) and the shading
//! stage come from the program: its name says `blinn`, and a fragment stage that reads no
//! uniform only interpolates (Gouraud). The Pareto front
//! ([`pareto_front`]) is the trade-off; [`choose_tessellation`] answers the error-budget question.

use std::path::Path;
use std::time::{Duration, Instant};

use serde::Serialize;

use crate::compare::{self, CompareOptions};
use crate::diagnostics::Diagnostic;
use crate::front::Program;
use crate::reference::{self, Model};
use crate::render::{self, RenderError, Renderer};
use crate::roles::Profile;
use crate::scene::Scene;
use crate::source::Stage;

pub use crate::scene::TESSELLATIONS;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Shading {
    Gouraud,
    PerFragment,
}

#[derive(Debug, Clone, Serialize)]
pub struct Sample {
    pub program: String,
    pub model: Model,
    pub shading: Shading,
    pub slices: u32,
    pub stacks: u32,
    pub triangles: usize,
    pub width: u32,
    pub height: u32,
    /// Median warm draw + readback.
    pub frame_ms: f64,
    pub mean_flip: f64,
    /// Over the sphere's interior (2 px from the silhouette), 0..1.
    pub mean_abs: f64,
    pub max_abs: f64,
    /// Mean absolute error where the reference's specular term exceeds 0.05.
    pub highlight_abs: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    #[error("{program}: {message}")]
    Bind { program: String, message: String },
    #[error(transparent)]
    Render(#[from] RenderError),
    #[error(transparent)]
    Reference(#[from] reference::ReferenceError),
    #[error(transparent)]
    Compare(#[from] compare::CompareError),
    #[error("cannot write {path}: {message}")]
    Write { path: String, message: String },
}

/// Gouraud when the fragment stage reads no uniform (it only interpolates a colour).
pub fn shading_of(program: &Program) -> Shading {
    let Some(fs) = program.entry(Stage::Fragment) else {
        return Shading::Gouraud;
    };
    let unit = &program.units[fs.unit];
    let info = unit.info.get_entry_point(fs.index);
    let reads_uniform = unit
        .module
        .global_variables
        .iter()
        .any(|(h, g)| g.space == naga::AddressSpace::Uniform && !info[h].is_empty());
    if reads_uniform {
        Shading::PerFragment
    } else {
        Shading::Gouraud
    }
}

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v[v.len() / 2]
}

fn to_rgb(img: image::RgbaImage) -> image::RgbImage {
    image::DynamicImage::ImageRgba8(img).into_rgb8()
}

/// What the reference says for one scene and model, computed once per (size, model).
struct Truth {
    rgba8: image::RgbImage,
    rgb: Vec<[f64; 3]>,
    interior: Vec<bool>,
    highlight: Vec<bool>,
}

fn truth(scene: &Scene, model: Model) -> Result<Truth, SweepError> {
    let full = reference::render_reference(scene, model)?;
    let mut matte = scene.clone();
    matte.material.ks = glam::Vec3::ZERO;
    let diffuse = reference::render_reference(&matte, model)?;
    let highlight = full
        .rgb
        .iter()
        .zip(&diffuse.rgb)
        .map(|(a, b)| (0..3).map(|c| a[c] - b[c]).fold(0.0, f64::max) > 0.05)
        .collect();
    Ok(Truth {
        rgba8: to_rgb(full.to_rgba8()),
        interior: full.interior_mask(reference::INTERIOR_MARGIN),
        rgb: full.rgb,
        highlight,
    })
}

/// Renders and measures one program in one configuration.
fn measure(
    renderer: &Renderer,
    name: &str,
    program: &Program,
    scene: &Scene,
    truth: &Truth,
    runs: usize,
) -> Result<Sample, SweepError> {
    let bound =
        render::bind(program, scene, &Profile::default()).map_err(|d| SweepError::Bind {
            program: name.to_string(),
            message: render::bind::messages(&d),
        })?;
    let prepared = renderer.prepare(&bound, scene)?;
    let mut frame = renderer.draw(&prepared, scene)?; // warm-up
    let mut times = Vec::with_capacity(runs);
    for _ in 0..runs {
        let t = Instant::now();
        frame = renderer.draw(&prepared, scene)?;
        times.push(t.elapsed());
    }
    let c = compare::compare(
        &truth.rgba8,
        &to_rgb(frame.to_rgba8()),
        &CompareOptions::default(),
    )?;
    let covered = frame.coverage_mask();
    let (mut sum, mut max, mut n, mut hsum, mut hn) = (0.0, 0.0f64, 0usize, 0.0, 0usize);
    for (i, px) in frame.rgba.iter().enumerate() {
        if !(truth.interior[i] && covered[i]) {
            continue;
        }
        let err = (0..3)
            .map(|ch| ((px[ch] as f64).clamp(0.0, 1.0) - truth.rgb[i][ch].clamp(0.0, 1.0)).abs())
            .fold(0.0, f64::max);
        let err = if err.is_nan() { 1.0 } else { err };
        sum += err;
        max = max.max(err);
        n += 1;
        if truth.highlight[i] {
            hsum += err;
            hn += 1;
        }
    }
    let (slices, stacks) = match scene.object.mesh {
        crate::scene::MeshSource::Sphere { slices, stacks, .. } => (slices, stacks),
        _ => (0, 0),
    };
    Ok(Sample {
        program: name.to_string(),
        model: Model::of_program(name),
        shading: shading_of(program),
        slices,
        stacks,
        triangles: scene.mesh.indices.len() / 3,
        width: scene.render.width,
        height: scene.render.height,
        frame_ms: median(times).as_secs_f64() * 1e3,
        mean_flip: c.metrics.mean_flip,
        mean_abs: if n == 0 { 0.0 } else { sum / n as f64 },
        max_abs: max,
        highlight_abs: if hn == 0 { 0.0 } else { hsum / hn as f64 },
    })
}

/// Every program x tessellation x resolution. `runs` draws per configuration.
pub fn sweep(
    programs: &[(String, &Program)],
    scene: &Scene,
    tessellations: &[(u32, u32)],
    resolutions: &[(u32, u32)],
    runs: usize,
) -> Result<Vec<Sample>, SweepError> {
    let renderer = Renderer::shared()?;
    let mut out = Vec::new();
    for &(w, h) in resolutions {
        let mut sized = scene.clone();
        sized.render.width = w;
        sized.render.height = h;
        let mut truths: Vec<(Model, Truth)> = Vec::new();
        for (name, program) in programs {
            let model = Model::of_program(name);
            if !truths.iter().any(|(m, _)| *m == model) {
                truths.push((model, truth(&sized, model)?));
            }
            let t = &truths
                .iter()
                .find(|(m, _)| *m == model)
                .expect("just added")
                .1;
            for &(slices, stacks) in tessellations {
                let mut s = sized.clone();
                s.set_sphere(slices, stacks);
                out.push(measure(renderer, name, program, &s, t, runs)?);
            }
        }
    }
    Ok(out)
}

/// The error-budget question for one program and scene: the coarsest tessellation of
/// [`TESSELLATIONS`] whose render is within `budget` mean FLIP of the exact reference, measured
/// coarse to fine (stopping at the first that meets it). `None` when even the finest misses it.
pub fn choose_tessellation(
    name: &str,
    program: &Program,
    scene: &Scene,
    budget: f64,
) -> Result<(Option<Sample>, Vec<Sample>), SweepError> {
    let renderer = Renderer::shared()?;
    let truth = truth(scene, Model::of_program(name))?;
    let mut tried = Vec::new();
    for &(slices, stacks) in TESSELLATIONS {
        let mut s = scene.clone();
        s.set_sphere(slices, stacks);
        let sample = measure(renderer, name, program, &s, &truth, 1)?;
        let ok = sample.mean_flip <= budget;
        tried.push(sample);
        if ok {
            return Ok((tried.last().cloned(), tried));
        }
    }
    Ok((None, tried))
}

/// What `--error-budget` drew for one program ([`apply_error_budget`]).
#[derive(Debug, Clone)]
pub enum BudgetOutcome {
    /// A tessellation met the budget; the line says which and what was tried.
    Met(String),
    /// None did: the finest is drawn, and the warning says so.
    Missed(Diagnostic),
}

/// `render --error-budget`: sets `scene`'s sphere to the coarsest tessellation whose render is
/// within `budget` mean FLIP of the exact reference ([`choose_tessellation`]), or the finest
/// when none is.
pub fn apply_error_budget(
    program: &Program,
    scene: &mut Scene,
    budget: f64,
) -> Result<BudgetOutcome, SweepError> {
    let (chosen, tried) = choose_tessellation(&program.name, program, scene, budget)?;
    let trail: Vec<String> = tried
        .iter()
        .map(|s| format!("{}x{}: {:.5}", s.slices, s.stacks, s.mean_flip))
        .collect();
    Ok(match chosen {
        Some(c) => {
            scene.set_sphere(c.slices, c.stacks);
            BudgetOutcome::Met(format!(
                "error budget {budget}: sphere {}x{} ({})",
                c.slices,
                c.stacks,
                trail.join(", ")
            ))
        }
        None => {
            if let Some(finest) = tried.last() {
                scene.set_sphere(finest.slices, finest.stacks);
            }
            BudgetOutcome::Missed(Diagnostic::warning(
                "error-budget",
                format!(
                    "no tessellation meets mean FLIP {budget} ({}); drawing the finest",
                    trail.join(", ")
                ),
            ))
        }
    })
}

/// Indices of the samples no other sample beats in both time and mean FLIP.
pub fn pareto_front(samples: &[Sample]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..samples.len()).collect();
    idx.sort_by(|&a, &b| {
        samples[a]
            .frame_ms
            .total_cmp(&samples[b].frame_ms)
            .then(samples[a].mean_flip.total_cmp(&samples[b].mean_flip))
    });
    let mut front = Vec::new();
    let mut best = f64::INFINITY;
    for i in idx {
        if samples[i].mean_flip < best {
            best = samples[i].mean_flip;
            front.push(i);
        }
    }
    front
}

pub fn write_csv(samples: &[Sample], path: &Path) -> Result<(), SweepError> {
    let front = pareto_front(samples);
    let mut text = String::from(
        "program,model,shading,slices,stacks,triangles,width,height,frame_ms,mean_flip,mean_abs,max_abs,highlight_abs,pareto\n",
    );
    for (i, s) in samples.iter().enumerate() {
        text.push_str(&format!(
            "{},{:?},{:?},{},{},{},{},{},{:.4},{:.6},{:.6},{:.6},{:.6},{}\n",
            s.program,
            s.model,
            s.shading,
            s.slices,
            s.stacks,
            s.triangles,
            s.width,
            s.height,
            s.frame_ms,
            s.mean_flip,
            s.mean_abs,
            s.max_abs,
            s.highlight_abs,
            front.contains(&i)
        ));
    }
    std::fs::write(path, text).map_err(|e| SweepError::Write {
        path: path.display().to_string(),
        message: e.to_string(),
    })
}

static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// Mean FLIP against frame time, one series per program, the Pareto front as a line.
/// Writes `.png` or `.svg` by the path's extension.
pub fn plot(samples: &[Sample], path: &Path, title: &str) -> Result<(), SweepError> {
    use plotters::prelude::*;
    let err = |e: &dyn std::fmt::Display| SweepError::Write {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    let svg = path.extension().is_some_and(|e| e == "svg");
    let size = (960, 640);
    if svg {
        draw_chart(
            SVGBackend::new(path, size).into_drawing_area(),
            samples,
            title,
        )
        .map_err(|e| err(&e))
    } else {
        draw_chart(
            BitMapBackend::new(path, size).into_drawing_area(),
            samples,
            title,
        )
        .map_err(|e| err(&e))
    }
}

fn draw_chart<DB: plotters::prelude::DrawingBackend>(
    root: plotters::prelude::DrawingArea<DB, plotters::coord::Shift>,
    samples: &[Sample],
    title: &str,
) -> Result<(), Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    use plotters::prelude::*;
    root.fill(&WHITE)?;
    let t_min = samples
        .iter()
        .map(|s| s.frame_ms)
        .fold(f64::INFINITY, f64::min)
        .max(1e-3);
    let t_max = samples
        .iter()
        .map(|s| s.frame_ms)
        .fold(0.0, f64::max)
        .max(t_min * 1.01);
    let e_min = samples
        .iter()
        .map(|s| s.mean_flip)
        .fold(f64::INFINITY, f64::min)
        .max(1e-5);
    let e_max = samples
        .iter()
        .map(|s| s.mean_flip)
        .fold(0.0, f64::max)
        .max(e_min * 1.01);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(
            (t_min * 0.8..t_max * 1.25).log_scale(),
            (e_min * 0.8..e_max * 1.25).log_scale(),
        )?;
    chart
        .configure_mesh()
        .x_desc("warm frame time, ms (median, lavapipe)")
        .y_desc("mean FLIP vs exact f64 reference")
        .label_style(("sans-serif", 14))
        .draw()?;
    let mut names: Vec<&str> = samples.iter().map(|s| s.program.as_str()).collect();
    names.dedup();
    let palette = [&RED, &BLUE, &GREEN, &MAGENTA, &CYAN, &BLACK];
    for (k, name) in names.iter().enumerate() {
        let color = palette[k % palette.len()];
        let pts: Vec<(f64, f64)> = samples
            .iter()
            .filter(|s| s.program == *name)
            .map(|s| (s.frame_ms, s.mean_flip))
            .collect();
        chart
            .draw_series(LineSeries::new(pts.clone(), color.mix(0.4)))?
            .label(*name)
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, color.filled()));
        chart.draw_series(pts.iter().map(|p| Circle::new(*p, 4, color.filled())))?;
        chart.draw_series(samples.iter().filter(|s| s.program == *name).map(|s| {
            Text::new(
                format!("{}x{}", s.slices, s.stacks),
                (s.frame_ms, s.mean_flip),
                ("sans-serif", 11).into_font(),
            )
        }))?;
    }
    let front: Vec<(f64, f64)> = pareto_front(samples)
        .into_iter()
        .map(|i| (samples[i].frame_ms, samples[i].mean_flip))
        .collect();
    chart
        .draw_series(LineSeries::new(front, BLACK.stroke_width(2)))?
        .label("Pareto front")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()?;
    root.present()?;
    Ok(())
}
