//! The error budget when the program itself is the truth (`grade --error-budget`): the coarsest
//! sphere tessellation whose render is within a mean-FLIP budget of the same program drawn on the
//! finest one.
//!
//! In: a reference program, a prepared scene and a budget. Out: the [`Trial`] chosen and those
//! tried, or `None` for a scene whose object is not a sphere.

use serde::Serialize;

use crate::compare::{self, CompareOptions};
use crate::front::Program;
use crate::render::{self, RenderError, Renderer};
use crate::roles::Profile;
use crate::scene::{MeshSource, Scene, TESSELLATIONS};

/// Why a tessellation could not be drawn or compared.
#[derive(Debug, thiserror::Error)]
pub enum BudgetError {
    #[error("{program}: {message}")]
    Bind { program: String, message: String },
    #[error(transparent)]
    Render(#[from] RenderError),
    #[error(transparent)]
    Compare(#[from] compare::CompareError),
}

fn to_rgb(img: image::RgbaImage) -> image::RgbImage {
    image::DynamicImage::ImageRgba8(img).into_rgb8()
}

/// One tessellation tried by [`choose_converged`]: its mean FLIP against the finest.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Trial {
    pub slices: u32,
    pub stacks: u32,
    pub mean_flip: f64,
}

/// The error-budget question when the program itself is the truth (grading: the reference
/// program defines what is right, whatever its model or light kinds): the coarsest of
/// [`TESSELLATIONS`] whose render is within `budget` mean FLIP of the same program drawn on the
/// finest one. The finest is returned when nothing coarser meets the budget; a scene whose
/// object is not a sphere keeps its mesh (`None`).
pub fn choose_converged(
    renderer: &Renderer,
    name: &str,
    program: &Program,
    scene: &Scene,
    budget: f64,
) -> Result<Option<(Trial, Vec<Trial>)>, BudgetError> {
    if !matches!(scene.object.mesh, MeshSource::Sphere { .. }) {
        return Ok(None);
    }
    let draw = |slices: u32, stacks: u32| -> Result<image::RgbImage, BudgetError> {
        let mut s = scene.clone();
        s.set_sphere(slices, stacks);
        let bound =
            render::bind(program, &s, &Profile::default()).map_err(|d| BudgetError::Bind {
                program: name.to_string(),
                message: render::bind::messages(&d),
            })?;
        Ok(to_rgb(renderer.render(&bound, &s)?.to_rgba8()))
    };
    let &(fs, fk) = TESSELLATIONS.last().expect("a tessellation");
    let finest = draw(fs, fk)?;
    let mut tried = Vec::new();
    for &(slices, stacks) in &TESSELLATIONS[..TESSELLATIONS.len() - 1] {
        let c = compare::compare(&finest, &draw(slices, stacks)?, &CompareOptions::default())?;
        let t = Trial {
            slices,
            stacks,
            mean_flip: c.metrics.mean_flip,
        };
        tried.push(t);
        if t.mean_flip <= budget {
            return Ok(Some((t, tried)));
        }
    }
    let t = Trial {
        slices: fs,
        stacks: fk,
        mean_flip: 0.0,
    };
    tried.push(t);
    Ok(Some((t, tried)))
}
