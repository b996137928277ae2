//! The scenes a class is graded under: the shipped default set (`fixtures/grade-scenes/`,
//! compiled into the binary) or a folder of scene files, and how each is fitted to the reference.
//!
//! In: scene TOML texts with names, the light kinds the reference reads. Out: [`SceneSpec`]s
//! (name, role, text) and, per spec, the [`Scene`] both the reference and every submission are
//! drawn with ([`prepare`]).
//!
//! Rules:
//! - A scene's role comes from its file name: `term-ambient`, `term-diffuse`, `term-specular`,
//!   `term-attenuation-near` + `term-attenuation-far`, `term-spot` isolate one term of the
//!   lecture's formula for the per-term diagnosis ([`crate::grade::diagnose`]); every other name
//!   is a general scene. Every scene, term scenes included, is compared and counts for the score.
//! - Only lights the reference reads light a scene: a light of another kind is switched off
//!   (intensity 0). A scene whose lights are all switched off that way does not apply to this
//!   reference and is skipped (`term-spot` for a reference without a spot light).
//! - A term scene other than `term-ambient` keeps only its first light that the reference reads
//!   switched on (the files list them in order of preference).
//! - Every scene gets a switched-off light of each kind it lacks, at the skeleton's default
//!   place: a host that does not use a light sets it to black, not to a zero direction, so a
//!   correct `normalize(dirLightDir)` never sees the zero vector.
//! - The `textured` scene ([`TEXTURED_SCENE`]) joins the default set only for a reference that
//!   samples a texture ([`default_set_for`]): its spec carries `shipped_map`, and [`prepare`]
//!   gives the shipped map ([`shipped_map`]) to every Ka, Kd and Ks map the scene does not give
//!   itself, so the reference and every submission sample that image.

use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

use glam::Vec3;
use serde::{Deserialize, Serialize};

use super::{GradeError, Skipped};
use crate::scene::texture::{MapKind, Sampling, SceneTexture, TextureImage};
use crate::scene::{self, Light, Scene, SceneError};

/// The default scene set, as shipped in `fixtures/grade-scenes/`.
pub(crate) const DEFAULT_SET: &[(&str, &str)] = &[
    (
        "offaxis-rotated",
        include_str!("../../fixtures/grade-scenes/offaxis-rotated.toml"),
    ),
    (
        "nonuniform-scale",
        include_str!("../../fixtures/grade-scenes/nonuniform-scale.toml"),
    ),
    (
        "directional",
        include_str!("../../fixtures/grade-scenes/directional.toml"),
    ),
    (
        "colored-material",
        include_str!("../../fixtures/grade-scenes/colored-material.toml"),
    ),
    (
        "high-ns",
        include_str!("../../fixtures/grade-scenes/high-ns.toml"),
    ),
    (
        "low-ns",
        include_str!("../../fixtures/grade-scenes/low-ns.toml"),
    ),
    (
        "grazing",
        include_str!("../../fixtures/grade-scenes/grazing.toml"),
    ),
    (
        "term-ambient",
        include_str!("../../fixtures/grade-scenes/term-ambient.toml"),
    ),
    (
        "term-diffuse",
        include_str!("../../fixtures/grade-scenes/term-diffuse.toml"),
    ),
    (
        "term-specular",
        include_str!("../../fixtures/grade-scenes/term-specular.toml"),
    ),
    (
        "term-attenuation-near",
        include_str!("../../fixtures/grade-scenes/term-attenuation-near.toml"),
    ),
    (
        "term-attenuation-far",
        include_str!("../../fixtures/grade-scenes/term-attenuation-far.toml"),
    ),
    (
        "term-spot",
        include_str!("../../fixtures/grade-scenes/term-spot.toml"),
    ),
];

/// The scene graded only when the reference samples a texture.
pub(crate) const TEXTURED_SCENE: (&str, &str) = (
    "textured",
    include_str!("../../fixtures/grade-scenes/textured.toml"),
);

/// The image the `textured` scene's maps sample (a 256 x 256 PNG, made by the generator in
/// `src/grade/tests.rs`).
pub(crate) const SHIPPED_MAP_PNG: &[u8] =
    include_bytes!("../../fixtures/grade-scenes/textured.png");

/// The shipped map, decoded once (one `Arc`, so a batch of scenes uploads it once).
pub(crate) fn shipped_map() -> Arc<TextureImage> {
    static MAP: OnceLock<Arc<TextureImage>> = OnceLock::new();
    MAP.get_or_init(|| {
        let img = image::load_from_memory_with_format(SHIPPED_MAP_PNG, image::ImageFormat::Png)
            .expect("the shipped map is a PNG this build decodes (tested)")
            .to_rgba8();
        Arc::new(TextureImage {
            width: img.width(),
            height: img.height(),
            rgba: img.into_raw(),
        })
    })
    .clone()
}

/// A term of the lecture's formula that a scene isolates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Term {
    Ambient,
    Diffuse,
    Specular,
    Attenuation,
    Spot,
}

impl Term {
    pub(crate) const ALL: [Term; 5] = [
        Term::Ambient,
        Term::Diffuse,
        Term::Specular,
        Term::Attenuation,
        Term::Spot,
    ];
    pub fn word(self) -> &'static str {
        match self {
            Term::Ambient => "ambient",
            Term::Diffuse => "diffuse",
            Term::Specular => "specular",
            Term::Attenuation => "attenuation",
            Term::Spot => "spot",
        }
    }
}

/// What a scene is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Role {
    General,
    Ambient,
    Diffuse,
    Specular,
    AttenuationNear,
    AttenuationFar,
    Spot,
}

impl Role {
    /// From a scene's name (see the module documentation).
    pub(crate) fn of_name(name: &str) -> Role {
        match name {
            "term-ambient" => Role::Ambient,
            "term-diffuse" => Role::Diffuse,
            "term-specular" => Role::Specular,
            "term-attenuation-near" => Role::AttenuationNear,
            "term-attenuation-far" => Role::AttenuationFar,
            "term-spot" => Role::Spot,
            _ => Role::General,
        }
    }
    pub fn term(self) -> Option<Term> {
        match self {
            Role::General => None,
            Role::Ambient => Some(Term::Ambient),
            Role::Diffuse => Some(Term::Diffuse),
            Role::Specular => Some(Term::Specular),
            Role::AttenuationNear | Role::AttenuationFar => Some(Term::Attenuation),
            Role::Spot => Some(Term::Spot),
        }
    }
}

/// The kinds of light the course's uniforms have.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LightKind {
    Directional,
    Point,
    Spot,
}

impl LightKind {
    pub(crate) const ALL: [LightKind; 3] =
        [LightKind::Directional, LightKind::Point, LightKind::Spot];
    pub fn of(light: &Light) -> LightKind {
        match light {
            Light::Directional(_) => LightKind::Directional,
            Light::Point(_) => LightKind::Point,
            Light::Spot(_) => LightKind::Spot,
        }
    }
    /// As [`crate::roles::Quantity::light_kind`] names it.
    pub(crate) fn from_word(w: &str) -> Option<LightKind> {
        match w {
            "directional" => Some(LightKind::Directional),
            "point" => Some(LightKind::Point),
            "spot" => Some(LightKind::Spot),
            _ => None,
        }
    }
    pub fn word(self) -> &'static str {
        match self {
            LightKind::Directional => "directional",
            LightKind::Point => "point",
            LightKind::Spot => "spot",
        }
    }
}

/// One scene of the set, as the job carries it (the text, so a job is self-contained).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneSpec {
    pub name: String,
    pub role: Role,
    /// The scene file's TOML.
    pub toml: String,
    /// Where a relative OBJ path resolves (the scene file's folder; empty for the built-in set).
    pub base_dir: PathBuf,
    /// Sphere tessellation (slices, stacks) chosen by `--error-budget`; the scene's own when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sphere: Option<[u32; 2]>,
    /// The shipped map goes to the Ka, Kd and Ks maps the scene does not give (the built-in
    /// `textured` scene; absent from the job's JSON when false, so untextured jobs are as before).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub shipped_map: bool,
}

impl SceneSpec {
    pub fn new(name: &str, toml: &str, base_dir: &Path) -> SceneSpec {
        SceneSpec {
            name: name.to_string(),
            role: Role::of_name(name),
            toml: toml.to_string(),
            base_dir: base_dir.to_path_buf(),
            sphere: None,
            shipped_map: false,
        }
    }
}

/// The shipped default set.
pub fn default_set() -> Vec<SceneSpec> {
    DEFAULT_SET
        .iter()
        .map(|(name, text)| SceneSpec::new(name, text, Path::new("")))
        .collect()
}

/// The shipped default set for a reference that does (`textured`) or does not sample a
/// texture: the `textured` scene is added only for the first.
pub(crate) fn default_set_for(textured: bool) -> Vec<SceneSpec> {
    let mut set = default_set();
    if textured {
        let (name, text) = TEXTURED_SCENE;
        let mut spec = SceneSpec::new(name, text, Path::new(""));
        spec.shipped_map = true;
        set.push(spec);
    }
    set
}

/// Every `*.toml` in `dir`, by name; a file that does not parse is an error naming it.
pub(crate) fn load_dir(dir: &Path) -> Result<Vec<SceneSpec>, GradeError> {
    let read_err = |source| GradeError::Read {
        path: dir.to_path_buf(),
        source,
    };
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(read_err)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    let mut out = Vec::new();
    for f in files {
        let text = std::fs::read_to_string(&f).map_err(|source| GradeError::Read {
            path: f.clone(),
            source,
        })?;
        let name = f
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let spec = SceneSpec::new(&name, &text, dir);
        // Parse now, so a typo is reported before any child starts.
        parse(&spec).map_err(|e| GradeError::Parse {
            path: f.clone(),
            message: e.to_string(),
        })?;
        out.push(spec);
    }
    if out.is_empty() {
        return Err(GradeError::Usage(format!(
            "no scene files (*.toml) in {}",
            dir.display()
        )));
    }
    Ok(out)
}

fn parse(spec: &SceneSpec) -> Result<Scene, SceneError> {
    let mut scene = if spec.base_dir.as_os_str().is_empty() {
        Scene::from_toml_str(&spec.toml)
    } else {
        Scene::from_toml_str_in(&spec.toml, &spec.base_dir)
    }?;
    if spec.shipped_map {
        let image = shipped_map();
        for map in [MapKind::Kd, MapKind::Ka, MapKind::Ks] {
            if !scene.textures.iter().any(|t| t.map == map) {
                // No uniform: it goes to the sampler whose name means `map`, as an .mtl map.
                scene.textures.push(SceneTexture {
                    uniform: String::new(),
                    image: image.clone(),
                    sampling: Sampling::default(),
                    map,
                    origin: "the shipped map (fixtures/grade-scenes/textured.png)".into(),
                    cube: false,
                });
            }
        }
    }
    Ok(scene)
}

fn switch_off(light: &mut Light) {
    match light {
        Light::Directional(d) => d.radiance = Vec3::ZERO,
        Light::Point(p) => p.intensity = Vec3::ZERO,
        Light::Spot(s) => s.intensity = Vec3::ZERO,
    }
}

/// A switched-off light of `kind` at the skeleton's default place.
fn off_light(kind: LightKind) -> Light {
    let mut l = match kind {
        LightKind::Directional => scene::default_lights()[0],
        LightKind::Point => scene::default_lights()[1],
        LightKind::Spot => Light::Spot(scene::SpotLight {
            position: scene::defaults::SPOT_LIGHT_POSITION.into(),
            direction: scene::defaults::SPOT_LIGHT_DIRECTION.into(),
            intensity: Vec3::ZERO,
            total_width_deg: scene::defaults::SPOT_TOTAL_WIDTH_DEG,
            falloff_start_deg: scene::defaults::SPOT_FALLOFF_START_DEG,
        }),
    };
    switch_off(&mut l);
    l
}

/// The scene a spec is drawn with for a reference that reads `kinds` (see the module rules);
/// `Ok(Err(reason))` when the scene does not apply to such a reference.
pub fn prepare(
    spec: &SceneSpec,
    kinds: &[LightKind],
    size: Option<[u32; 2]>,
) -> Result<Result<Scene, String>, SceneError> {
    let mut scene = parse(spec)?;
    if let Some([w, h]) = size {
        scene.render.width = w;
        scene.render.height = h;
    }
    if let Some([slices, stacks]) = spec.sphere {
        scene.set_sphere(slices, stacks);
    }
    let had_lights = !scene.lights.is_empty();
    let mut on = 0;
    let keep_one = !matches!(spec.role, Role::General | Role::Ambient);
    for l in &mut scene.lights {
        let read = kinds.contains(&LightKind::of(l));
        if read && !(keep_one && on > 0) {
            on += 1;
        } else {
            switch_off(l);
        }
    }
    if had_lights && on == 0 {
        let mut present: Vec<LightKind> = scene.lights.iter().map(LightKind::of).collect();
        present.sort();
        present.dedup();
        let present: Vec<&str> = present.iter().map(|k| k.word()).collect();
        return Ok(Err(format!(
            "its lights ({}) are of kinds the reference does not read",
            present.join(", ")
        )));
    }
    for kind in LightKind::ALL {
        if !scene.lights.iter().any(|l| LightKind::of(l) == kind) {
            scene.lights.push(off_light(kind));
        }
    }
    Ok(Ok(scene))
}

/// Splits a set into the specs that apply to a reference reading `kinds` and those skipped.
pub fn applicable(
    specs: Vec<SceneSpec>,
    kinds: &[LightKind],
    size: Option<[u32; 2]>,
) -> Result<(Vec<SceneSpec>, Vec<Skipped>), GradeError> {
    let mut keep = Vec::new();
    let mut skipped = Vec::new();
    for spec in specs {
        match prepare(&spec, kinds, size) {
            Ok(Ok(_)) => keep.push(spec),
            Ok(Err(reason)) => skipped.push(Skipped {
                scene: spec.name.clone(),
                reason,
            }),
            Err(e) => {
                return Err(GradeError::Parse {
                    path: PathBuf::from(format!("scene {}", spec.name)),
                    message: e.to_string(),
                })
            }
        }
    }
    // An attenuation pair needs both halves.
    let has = |r: Role| keep.iter().any(|s: &SceneSpec| s.role == r);
    if has(Role::AttenuationNear) != has(Role::AttenuationFar) {
        let lone = if has(Role::AttenuationNear) {
            Role::AttenuationNear
        } else {
            Role::AttenuationFar
        };
        for s in keep.iter_mut().filter(|s| s.role == lone) {
            s.role = Role::General;
        }
    }
    if keep.is_empty() {
        return Err(GradeError::Usage(
            "no scene of the set applies to this reference".into(),
        ));
    }
    Ok((keep, skipped))
}
