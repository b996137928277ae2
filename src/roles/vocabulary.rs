//! The vocabulary: what a uniform's words say it is, in the conventions real courses use (the
//! course's `Ka`/`pointLightPos`, LearnOpenGL's `material.shininess`/`light.position`/`cutOff`,
//! the SuperBible's `mv_matrix`/`diffuse_albedo`, WebGL's `u_`/`uModelViewMatrix`, wgpu
//! tutorials' `uniforms.view_proj`). In: the leaf's words and its context's words (the struct
//! members and types above it). Out: a [`Guess`] that the stage turns into a quantity once the
//! light kinds of the whole program are known.

use super::words::meaningful;

/// What the shader declares, as far as naming rules care.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Shape {
    Matrix,
    Vector,
    Float,
    Int,
    Bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub(crate) enum Kind {
    Directional,
    Point,
    Spot,
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::Directional => "directional",
            Kind::Point => "point",
            Kind::Spot => "spot",
        }
    }
}

/// The unit a spot angle is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum AngleUnit {
    Degrees,
    Radians,
    Cosine,
}

/// A field of a light.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Field {
    Position {
        view_space: bool,
    },
    /// `towards`: the words say it points at the light (`toLight`, `u_reverseLightDirection`),
    /// not the way the light travels (the scene's `direction`, LearnOpenGL's `light.direction`).
    Direction {
        towards: bool,
    },
    /// A colour or intensity that the shader scales itself (`intensity`, `radiance`).
    Intensity,
    /// A colour named as a colour (`color`, `diffuse`, `Ld`): the intensity where the light's
    /// struct or family has attenuation terms, the colour at the object where it has none.
    Colour,
    Ambient,
    Constant,
    Linear,
    Quadratic,
    /// A spot cone angle; `outer`: the edge (total width), else where the falloff starts.
    Cone {
        outer: Option<bool>,
        /// The unit the words name (`Deg`, `cos`, `Dot`), if any.
        unit: Option<AngleUnit>,
        /// The unit its convention uses where no word or use says.
        convention: AngleUnit,
    },
    Count,
    /// A light member nothing explains (`type`, `enabled`).
    Unknown,
}

/// What the words say.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Guess {
    Matrix(Matrix),
    Light {
        kind: Option<Kind>,
        field: Field,
        /// The words naming the light (`spot`, `point light`), for grouping loose uniforms.
        family: String,
    },
    Ka,
    Kd,
    Ks,
    Ns,
    /// The ambient light (the course's `ambientLight`).
    Ambient,
    Camera,
    FillColor,
    /// A flag saying a texture map is there (`hadMapKd`, `useDiffuseMap`, `u_hasTexture`).
    TextureFlag,
    /// Several meanings fit; the first is bound, with a warning naming all.
    Ambiguous(Vec<&'static str>, Box<Guess>),
    Unknown,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Matrix {
    World,
    View,
    Proj,
    Mvp,
    ModelView,
    ViewProj,
    /// A normal matrix; `world`: its words say world/model space.
    Normal {
        world: bool,
    },
}

impl Matrix {
    /// The quantity its name says: a normal matrix whose words do not say world space is the
    /// lecture's view-space one (the stage may still move it to world space by its use).
    pub fn quantity(self) -> crate::roles::Quantity {
        use crate::roles::Quantity as Q;
        match self {
            Matrix::World => Q::World,
            Matrix::View => Q::View,
            Matrix::Proj => Q::Proj,
            Matrix::Mvp => Q::Mvp,
            Matrix::ModelView => Q::ModelView,
            Matrix::ViewProj => Q::ViewProj,
            Matrix::Normal { world: true } => Q::WorldNormalMatrix,
            Matrix::Normal { world: false } => Q::NormalMatrix,
        }
    }
}

fn has(w: &[String], any: &[&str]) -> bool {
    w.iter().any(|x| any.contains(&x.as_str()))
}

fn matrix(w: &[String]) -> Guess {
    let j: String = w.concat();
    // `u_worldInverseTranspose`: the normal matrix by what it is.
    let inverse_transpose = has(w, &["inverse", "inv"])
        && has(w, &["transpose", "transposed", "trans", "t"])
        || j.ends_with("invtrans")
        || j.ends_with("inversetranspose");
    if inverse_transpose {
        let view = has(w, &["view", "modelview", "camera", "eye"]);
        return Guess::Matrix(Matrix::Normal { world: !view });
    }
    if has(w, &["normal", "normals", "norm", "nrm"]) || j == "n" || j == "nmat" {
        return Guess::Matrix(Matrix::Normal {
            world: has(w, &["world", "model"]),
        });
    }
    let model = has(w, &["model", "world", "object", "obj"]);
    let view = has(w, &["view", "camera", "cam", "eye", "lookat"]);
    let proj = has(
        w,
        &[
            "proj",
            "projection",
            "project",
            "perspective",
            "persp",
            "clip",
        ],
    );
    let m = match j.as_str() {
        "mvp" | "pvm" | "wvp" | "modelviewprojection" | "modelviewproj" | "worldviewprojection" => {
            Matrix::Mvp
        }
        "mv" | "modelview" | "worldview" => Matrix::ModelView,
        "vp" | "pv" | "viewprojection" | "viewproj" | "viewproject" | "camera" => Matrix::ViewProj,
        "m" | "w" | "model" | "world" | "object" | "vertexmodel" | "modelworld" | "transform" => {
            Matrix::World
        }
        "v" | "view" | "lookat" | "eye" => Matrix::View,
        "p" | "proj" | "projection" | "perspective" => Matrix::Proj,
        _ if model && view && proj => Matrix::Mvp,
        _ if model && view => Matrix::ModelView,
        _ if view && proj => Matrix::ViewProj,
        _ if model => Matrix::World,
        _ if proj => Matrix::Proj,
        _ if view => Matrix::View,
        _ => return Guess::Unknown,
    };
    Guess::Matrix(m)
}

/// Words that say a direction points at the light, not the way its light travels.
const TOWARDS: &[&str] = &[
    "to", "towards", "toward", "reverse", "reversed", "inverse", "inv", "negated",
];

const LIGHT: &[&str] = &["light", "lights", "lamp", "lamps", "lgt", "lightsource"];

fn kind_of(w: &[String]) -> Option<Kind> {
    if has(w, &["spot", "spotlight", "spotlights", "cone"]) {
        Some(Kind::Spot)
    } else if has(w, &["point", "pointlight", "pointlights", "omni", "bulb"]) {
        Some(Kind::Point)
    } else if has(
        w,
        &[
            "dir",
            "directional",
            "dirlight",
            "sun",
            "distant",
            "directionallight",
        ],
    ) {
        Some(Kind::Directional)
    } else {
        None
    }
}

fn unit_of(w: &[String]) -> Option<AngleUnit> {
    if has(w, &["deg", "degree", "degrees"]) {
        Some(AngleUnit::Degrees)
    } else if has(w, &["rad", "radian", "radians"]) {
        Some(AngleUnit::Radians)
    } else if has(w, &["cos", "cosine", "dot"]) {
        Some(AngleUnit::Cosine)
    } else {
        None
    }
}

/// A light's field from its words (the words after `light`, or a struct member's name).
fn field(w: &[String], shape: Shape) -> Field {
    let j: String = w.concat();
    if shape == Shape::Int
        || has(w, &["num", "count", "number", "nr", "n"]) && shape != Shape::Vector
    {
        return if has(
            w,
            &["num", "count", "number", "nr", "n", "lights", "nlights"],
        ) {
            Field::Count
        } else {
            Field::Unknown
        };
    }
    if shape == Shape::Bool
        || has(
            w,
            &["shininess", "shiny", "shine", "gloss", "glossiness", "ns"],
        )
    {
        return Field::Unknown;
    }
    let unit = unit_of(w);
    if has(
        w,
        &[
            "cutoff", "cut", "inner", "outer", "width", "angle", "cone", "falloff", "spread",
            "umbra", "penumbra", "exponent",
        ],
    ) || j.contains("cutoff")
    {
        let outer = if has(w, &["outer", "width", "total", "umbra"]) {
            Some(true)
        } else if has(w, &["inner", "start", "falloff", "penumbra"]) {
            Some(false)
        } else {
            None
        };
        // The course's names (`TotalWidth`, `FalloffStart`, `cutoffStart`) are degrees;
        // LearnOpenGL's bare `cutOff`/`outerCutOff` hold cosines.
        let convention = if has(w, &["width", "total", "start", "falloff", "angle"]) {
            AngleUnit::Degrees
        } else {
            AngleUnit::Cosine
        };
        return Field::Cone {
            outer,
            unit,
            convention,
        };
    }
    match j.as_str() {
        "constant" | "kc" | "c" | "attconst" | "constantattenuation" => return Field::Constant,
        "linear" | "kl" | "l" | "attlinear" | "linearattenuation" => return Field::Linear,
        "quadratic" | "kq" | "q" | "attquad" | "quadraticattenuation" => return Field::Quadratic,
        "ia" | "la" | "a" => return Field::Ambient,
        "id" | "is" | "ld" | "ls" | "le" | "li" | "e" | "i" | "d" | "s" => return Field::Colour,
        _ => {}
    }
    if has(w, &["ambient", "amb"]) {
        return Field::Ambient;
    }
    if has(
        w,
        &[
            "pos", "position", "location", "loc", "p", "point", "at", "origin",
        ],
    ) {
        return Field::Position {
            view_space: has(w, &["eye", "view", "camera", "es", "vs"]),
        };
    }
    if has(
        w,
        &["dir", "direction", "vector", "vec", "to", "towards", "axis"],
    ) {
        return Field::Direction {
            towards: has(w, TOWARDS),
        };
    }
    if has(
        w,
        &["intensity", "radiance", "power", "strength", "irradiance"],
    ) {
        return Field::Intensity;
    }
    if has(
        w,
        &[
            "color", "colour", "col", "diffuse", "specular", "rgb", "emission", "emit",
        ],
    ) {
        return Field::Colour;
    }
    if shape == Shape::Vector && (w.is_empty() || has(w, &["in", "eye", "space", "world"])) {
        // A light named only by its space (`light_in_eye_space`) is where the light is.
        return Field::Position {
            view_space: has(w, &["eye", "view", "camera"]),
        };
    }
    Field::Unknown
}

fn is_exponent(w: &[String]) -> bool {
    has(
        w,
        &[
            "ns",
            "shininess",
            "shiny",
            "shine",
            "gloss",
            "glossiness",
            "exponent",
            "power",
            "alpha",
            "phong",
        ],
    )
}

/// What a uniform leaf is, from its name and the names above it. `context` holds the member
/// names and struct type names from the root down to the leaf's parent. The rules are tried in
/// order: a light word in the name, a light struct around it, a spot or cone named without
/// `light`, integer and flag uniforms, the textbook's light symbols, then material and scene.
pub(crate) fn guess(leaf: &str, context: &[String], shape: Shape) -> Guess {
    let w = meaningful(leaf);
    let ctx: Vec<String> = context.iter().flat_map(|c| meaningful(c)).collect();
    if shape == Shape::Matrix {
        return matrix(&w);
    }
    let material_ctx = has(&ctx, &["material", "mtl", "materials", "surface", "mat"]);
    light_in_name(&w, &ctx, shape, material_ctx)
        .or_else(|| light_member(&w, &ctx, shape, material_ctx))
        .or_else(|| spot_without_light(&w, shape))
        .or_else(|| integer_or_flag(&w, shape))
        .or_else(|| textbook_light(&w.concat()))
        .unwrap_or_else(|| surface_or_scene(&w, shape, material_ctx))
}

/// A name with a light word (`dirLightDir`, `light_2_color`) or a kind word standing for one
/// (`sunDirection`, `lampColor`): the words before it say the kind, those after the field.
fn light_in_name(w: &[String], ctx: &[String], shape: Shape, material_ctx: bool) -> Option<Guess> {
    // The light word's place in a loose name: `dirLightDir` = `dir` + light + `dir`; without
    // one, a kind word stands for it (`sunDirection`, `lampColor`).
    let at = w
        .iter()
        .position(|x| LIGHT.contains(&x.as_str()))
        .or_else(|| {
            w.iter().position(|x| {
                matches!(
                    x.as_str(),
                    "sun" | "bulb" | "omni" | "spotlight" | "pointlight"
                )
            })
        });
    if let Some(i) = at.filter(|_| !material_ctx) {
        let named_kind = kind_of(&w[i..=i]);
        let (before, after) = (&w[..i], &w[i + 1..]);
        if has(before, &["ambient", "amb"]) {
            return Some(Guess::Ambient);
        }
        let mut kind = kind_of(before).or(named_kind).or_else(|| kind_of(ctx));
        let mut f = field(after, shape);
        // `dirToLight`: the field's words come before `light`.
        if after.is_empty() && has(before, &["dir", "direction"]) {
            f = Field::Direction {
                towards: has(before, TOWARDS),
            };
        }
        if matches!(f, Field::Direction { .. }) && has(before, TOWARDS) {
            f = Field::Direction { towards: true };
        }
        if f == Field::Unknown && after.is_empty() && before.is_empty() {
            f = field(&[], shape);
        }
        if kind.is_none() && matches!(f, Field::Cone { .. }) {
            kind = Some(Kind::Spot);
        }
        if f == Field::Count || has(before, &["num", "n", "count", "nr", "number"]) {
            f = Field::Count;
        }
        return Some(Guess::Light {
            kind,
            field: f,
            family: before.concat(),
        });
    }
    None
}

/// A member of a light struct (`lights[i].position`, `Light.color`), unless it is a float the
/// words call an exponent with no field word (`light.shininess` is the material's).
fn light_member(w: &[String], ctx: &[String], shape: Shape, material_ctx: bool) -> Option<Guess> {
    let light_ctx = has(ctx, LIGHT) || kind_of(ctx).is_some();
    let in_light = light_ctx && !material_ctx && {
        let f = field(w, shape);
        f != Field::Unknown || shape != Shape::Float || !is_exponent(w)
    };
    if !in_light {
        return None;
    }
    let f = field(w, shape);
    let kind = kind_of(ctx).or(if matches!(f, Field::Cone { .. }) {
        Some(Kind::Spot)
    } else {
        None
    });
    Some(Guess::Light {
        kind,
        field: f,
        family: ctx.concat(),
    })
}

/// A spot light or cone angle named without `light`: `spotAngle`, `spotDir`, `spotCutoff`, and
/// the course's students' `cutoffStart`, `totalWidth`.
fn spot_without_light(w: &[String], shape: Shape) -> Option<Guess> {
    if w.first().is_some_and(|x| x == "spot") && w.len() > 1 {
        return Some(Guess::Light {
            kind: Some(Kind::Spot),
            field: field(&w[1..], shape),
            family: "spot".into(),
        });
    }
    if shape == Shape::Float {
        if let f @ Field::Cone { .. } = field(w, shape) {
            return Some(Guess::Light {
                kind: Some(Kind::Spot),
                field: f,
                family: "spot".into(),
            });
        }
    }
    None
}

/// Integer and boolean uniforms: an integer exponent, a "has a texture map" flag, or nothing.
fn integer_or_flag(w: &[String], shape: Shape) -> Option<Guess> {
    if shape == Shape::Int && is_exponent(w) {
        return Some(Guess::Ns);
    }
    // A `uniform bool` reaches here as the `uint` the GL dialect gives it.
    if matches!(shape, Shape::Bool | Shape::Int)
        && has(w, &["map", "maps", "texture", "tex", "textured", "sampler"])
        && has(
            w,
            &[
                "has", "had", "use", "uses", "using", "enable", "enabled", "with", "is",
            ],
        )
    {
        return Some(Guess::TextureFlag);
    }
    if shape == Shape::Int || shape == Shape::Bool {
        return Some(Guess::Unknown);
    }
    None
}

/// Light intensities written the textbook way: Ia/Id/Is, La/Ld/Ls/Le (`j`: the words joined).
fn textbook_light(j: &str) -> Option<Guess> {
    let field = match j {
        "ia" | "la" => Field::Ambient,
        "id" | "is" | "ld" | "ls" | "le" | "li" | "ie" => Field::Colour,
        _ => return None,
    };
    Some(Guess::Light {
        kind: None,
        field,
        family: String::new(),
    })
}

/// The camera, the light marker's colour, the material's coefficients and exponent, the
/// ambient light; an ambient or colour word alone is ambiguous.
fn surface_or_scene(w: &[String], shape: Shape, material_ctx: bool) -> Guess {
    let j: String = w.concat();
    if has(w, &["camera", "eye", "view", "viewer", "cam"])
        && (w.len() == 1
            || has(
                w,
                &["pos", "position", "location", "loc", "point", "world", "ws"],
            ))
        || j == "eyepos"
        || j == "campos"
    {
        return Guess::Camera;
    }
    if j == "fillcolor" || j == "fillcolour" {
        return Guess::FillColor;
    }
    let ambient = has(w, &["ambient", "amb"]);
    if has(w, &["ka"])
        || material_ctx && ambient
        || ambient
            && has(
                w,
                &[
                    "albedo",
                    "reflectance",
                    "coefficient",
                    "material",
                    "color",
                    "colour",
                ],
            )
            && !has(w, &["light"])
    {
        return Guess::Ka;
    }
    if ambient && has(w, &["light", "intensity", "color", "colour"]) {
        return Guess::Ambient;
    }
    if has(w, &["ks"])
        || has(w, &["specular", "spec"]) && !has(w, &["power", "exponent", "shininess"])
    {
        return Guess::Ks;
    }
    if has(w, &["kd"])
        || has(
            w,
            &[
                "diffuse",
                "albedo",
                "basecolor",
                "base",
                "object",
                "obj",
                "surface",
            ],
        ) && !has(w, &["intensity", "power"])
        || material_ctx && has(w, &["color", "colour"])
    {
        return Guess::Kd;
    }
    if is_exponent(w) && shape == Shape::Float {
        return Guess::Ns;
    }
    if ambient {
        return Guess::Ambiguous(vec!["ambient", "ka"], Box::new(Guess::Ambient));
    }
    if has(w, &["color", "colour"]) && shape == Shape::Vector {
        return Guess::Ambiguous(vec!["kd", "light colour"], Box::new(Guess::Kd));
    }
    Guess::Unknown
}

#[cfg(test)]
mod tests {
    use super::*;

    fn g(name: &str, shape: Shape) -> Guess {
        guess(name, &[], shape)
    }

    #[test]
    fn matrices_of_many_courses() {
        use Matrix::*;
        for (n, m) in [
            ("MVP", Mvp),
            ("u_mvp", Mvp),
            ("mvpMatrix", Mvp),
            ("uModelViewMatrix", ModelView),
            ("u_MVMatrix", ModelView),
            ("mv_matrix", ModelView),
            ("model_view_matrix", ModelView),
            ("viewProjectionMatrix", ViewProj),
            ("view_project_mat", ViewProj),
            ("model", World),
            ("M", World),
            ("worldMatrix", World),
            ("vertexModelMatrix", World),
            ("view", View),
            ("V", View),
            ("projection", Proj),
            ("u_PMatrix", Proj),
            ("proj_matrix", Proj),
        ] {
            assert_eq!(g(n, Shape::Matrix), Guess::Matrix(m), "{n}");
        }
        assert_eq!(
            g("normalModelMatrix", Shape::Matrix),
            Guess::Matrix(Normal { world: true })
        );
        assert_eq!(
            g("u_normals", Shape::Matrix),
            Guess::Matrix(Normal { world: false })
        );
        assert_eq!(
            g("u_worldInverseTranspose", Shape::Matrix),
            Guess::Matrix(Normal { world: true })
        );
        assert_eq!(
            g("modelViewInverseTranspose", Shape::Matrix),
            Guess::Matrix(Normal { world: false })
        );
    }

    #[test]
    fn lights_loose_and_in_structs() {
        let light = |kind, field| Guess::Light {
            kind,
            field,
            family: String::new(),
        };
        let p = Field::Position { view_space: false };
        assert!(matches!(
            g("dirLightDir", Shape::Vector),
            Guess::Light {
                kind: Some(Kind::Directional),
                field: Field::Direction { towards: false },
                ..
            }
        ));
        for towards in ["u_reverseLightDirection", "dirToLight", "toLightDir"] {
            assert!(
                matches!(
                    g(towards, Shape::Vector),
                    Guess::Light {
                        field: Field::Direction { towards: true },
                        ..
                    }
                ),
                "{towards}: {:?}",
                g(towards, Shape::Vector)
            );
        }
        assert!(matches!(
            g("spotLightCutoffStartDeg", Shape::Float),
            Guess::Light {
                kind: Some(Kind::Spot),
                field: Field::Cone {
                    outer: Some(false),
                    unit: Some(AngleUnit::Degrees),
                    ..
                },
                ..
            }
        ));
        assert_eq!(g("lightPos", Shape::Vector), light(None, p));
        assert_eq!(
            guess(
                "cutOff",
                &["spotLight".into(), "SpotLight".into()],
                Shape::Float
            ),
            Guess::Light {
                kind: Some(Kind::Spot),
                field: Field::Cone {
                    outer: None,
                    unit: None,
                    convention: AngleUnit::Cosine
                },
                family: "spotlightspotlight".into()
            }
        );
        assert!(matches!(
            guess(
                "quadratic",
                &["pointLights".into(), "PointLight".into()],
                Shape::Float
            ),
            Guess::Light {
                kind: Some(Kind::Point),
                field: Field::Quadratic,
                ..
            }
        ));
        assert!(matches!(
            g("light_in_eye_space", Shape::Vector),
            Guess::Light {
                field: Field::Position { view_space: true },
                ..
            }
        ));
        assert!(matches!(
            g("u_n_lights", Shape::Int),
            Guess::Light {
                field: Field::Count,
                ..
            }
        ));
        assert!(matches!(
            g("numLights", Shape::Int),
            Guess::Light {
                field: Field::Count,
                ..
            }
        ));
    }

    #[test]
    fn materials_and_camera() {
        assert_eq!(g("Kd", Shape::Vector), Guess::Kd);
        assert_eq!(g("u_Ka", Shape::Float), Guess::Ka);
        assert_eq!(g("k_s", Shape::Float), Guess::Ks);
        assert_eq!(g("objectColor", Shape::Vector), Guess::Kd);
        assert_eq!(g("diffuse_albedo", Shape::Vector), Guess::Kd);
        assert_eq!(g("specular_power", Shape::Float), Guess::Ns);
        assert_eq!(
            guess("shininess", &["material".into()], Shape::Float),
            Guess::Ns
        );
        assert_eq!(
            guess("ambient", &["material".into()], Shape::Vector),
            Guess::Ka
        );
        assert_eq!(g("ambientLight", Shape::Vector), Guess::Ambient);
        assert_eq!(g("viewPos", Shape::Vector), Guess::Camera);
        assert_eq!(g("eye", Shape::Vector), Guess::Camera);
        assert_eq!(g("camera_position", Shape::Vector), Guess::Camera);
        assert!(matches!(g("ambient", Shape::Vector), Guess::Ambiguous(..)));
        assert_eq!(g("flag", Shape::Int), Guess::Unknown);
        assert_eq!(g("gloss", Shape::Int), Guess::Ns);
        assert_eq!(g("ambientLight", Shape::Vector), Guess::Ambient);
        assert!(matches!(
            g("cutoffStart", Shape::Float),
            Guess::Light {
                kind: Some(Kind::Spot),
                field: Field::Cone {
                    outer: Some(false),
                    ..
                },
                ..
            }
        ));
        assert_eq!(
            guess(
                "specular_shininess",
                &["light_uniforms".into()],
                Shape::Float
            ),
            Guess::Ns
        );
    }
}
