//! Binding profiles: which uniform name (or leaf path, `material.shininess`,
//! `pointLights[1].position`) means which scene quantity.
//!
//! The default profile is the course's names (`worldMatrix`/`modelMatrix`, `viewMatrix`,
//! `projMatrix`, `MVP`, `normalMatrix`, `Ka Kd Ks Ns`, `ambientLight`, the `dirLight*`,
//! `pointLight*` and `spotLight*` families, `cameraPos`, `fillColor`). A profile file (TOML) adds
//! names or renames them:
//! ```toml
//! [uniforms]
//! uWorld = "world"          # any quantity name from `Quantity::NAME`
//! lightPosition = "point_light_position"
//! [attributes]
//! aPos = "position"
//! ```
//! Uniform names match exactly, as `glGetUniformLocation` does (`ks` is not `Ks`); attribute
//! names match case-insensitively, and unknown attributes fall back to locations 0 (position)
//! and 1 (normal), the lecture's `glEnableVertexAttribArray` slots.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

/// A value the host computes from the scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Quantity {
    World,
    View,
    Proj,
    Mvp,
    /// transpose(inverse(view * world)), as the lecture's main program computes it.
    NormalMatrix,
    /// transpose(inverse(world)), for world-space lighting.
    WorldNormalMatrix,
    Ka,
    Kd,
    Ks,
    Ns,
    Ambient,
    DirLightDir,
    DirLightRadiance,
    PointLightPos,
    PointLightIntensity,
    SpotLightPos,
    SpotLightDir,
    SpotLightIntensity,
    /// Degrees, measured from the axis.
    SpotLightTotalWidth,
    /// Degrees, measured from the axis.
    SpotLightFalloffStart,
    /// The camera position in world space.
    CameraPos,
    /// The lecture's light-marker colour: normalize(point light intensity).
    FillColor,
    /// view * world, for programs that light in view space with one matrix.
    ModelView,
    /// proj * view (with the depth remap), for programs that move vertices to world space first.
    ViewProj,
    /// A light's own ambient colour (LearnOpenGL's `light.ambient`): the scene's ambient light.
    LightAmbient,
    /// A point light's colour with no falloff (LearnOpenGL basic lighting's `lightColor`): the
    /// intensity the lecture's 1/d² delivers at the object's centre, `I / d²`.
    PointLightColour,
    /// A spot light's colour with no falloff: `I / d²` at the object's centre.
    SpotLightColour,
    /// A point light's position in view space (`view * position`).
    PointLightPosView,
    /// The spot light's position, its axis and the directional light's direction in view space,
    /// for programs that light in view space with a model-view matrix alone.
    SpotLightPosView,
    SpotLightDirView,
    DirLightDirView,
    /// The direction towards the directional light (`-direction`), for programs whose names say
    /// so (`u_reverseLightDirection`, `dirToLight`), in world and in view space.
    DirLightToLight,
    DirLightToLightView,
    /// True: the renderer binds every texture a program samples (the scene's image or the
    /// built-in checker), so a `hadMapKd` flag is set.
    TextureBound,
    /// The camera in view space: the origin.
    CameraPosView,
    /// LearnOpenGL's attenuation `1 / (c + l d + q d²)`: c = 0, l = 0, q = 1 is the lecture's 1/d².
    AttenuationConstant,
    AttenuationLinear,
    AttenuationQuadratic,
    /// cos(total width), as LearnOpenGL's `outerCutOff` (or a lone `cutOff`) holds it.
    SpotLightCosTotalWidth,
    /// cos(falloff start), as LearnOpenGL's `cutOff` holds it beside an `outerCutOff`.
    SpotLightCosFalloffStart,
    /// The spot angles in radians.
    SpotLightRadTotalWidth,
    SpotLightRadFalloffStart,
    /// How many lights of a kind (or of all kinds) the scene binds: a loop's count uniform.
    DirLightCount,
    PointLightCount,
    SpotLightCount,
    LightCount,
}

impl Quantity {
    /// Every quantity with its profile-file name.
    pub const NAME: &'static [(Quantity, &'static str)] = &[
        (Quantity::World, "world"),
        (Quantity::View, "view"),
        (Quantity::Proj, "proj"),
        (Quantity::Mvp, "mvp"),
        (Quantity::NormalMatrix, "normal_matrix"),
        (Quantity::WorldNormalMatrix, "world_normal_matrix"),
        (Quantity::Ka, "ka"),
        (Quantity::Kd, "kd"),
        (Quantity::Ks, "ks"),
        (Quantity::Ns, "ns"),
        (Quantity::Ambient, "ambient"),
        (Quantity::DirLightDir, "dir_light_direction"),
        (Quantity::DirLightRadiance, "dir_light_radiance"),
        (Quantity::PointLightPos, "point_light_position"),
        (Quantity::PointLightIntensity, "point_light_intensity"),
        (Quantity::SpotLightPos, "spot_light_position"),
        (Quantity::SpotLightDir, "spot_light_direction"),
        (Quantity::SpotLightIntensity, "spot_light_intensity"),
        (Quantity::SpotLightTotalWidth, "spot_light_total_width"),
        (Quantity::SpotLightFalloffStart, "spot_light_falloff_start"),
        (Quantity::CameraPos, "camera_position"),
        (Quantity::FillColor, "fill_color"),
        (Quantity::ModelView, "model_view"),
        (Quantity::ViewProj, "view_proj"),
        (Quantity::LightAmbient, "light_ambient"),
        (Quantity::PointLightColour, "point_light_colour"),
        (Quantity::SpotLightColour, "spot_light_colour"),
        (Quantity::PointLightPosView, "point_light_position_view"),
        (Quantity::SpotLightPosView, "spot_light_position_view"),
        (Quantity::SpotLightDirView, "spot_light_direction_view"),
        (Quantity::DirLightDirView, "dir_light_direction_view"),
        (Quantity::DirLightToLight, "dir_light_to_light"),
        (Quantity::DirLightToLightView, "dir_light_to_light_view"),
        (Quantity::TextureBound, "texture_bound"),
        (Quantity::CameraPosView, "camera_position_view"),
        (Quantity::AttenuationConstant, "attenuation_constant"),
        (Quantity::AttenuationLinear, "attenuation_linear"),
        (Quantity::AttenuationQuadratic, "attenuation_quadratic"),
        (
            Quantity::SpotLightCosTotalWidth,
            "spot_light_cos_total_width",
        ),
        (
            Quantity::SpotLightCosFalloffStart,
            "spot_light_cos_falloff_start",
        ),
        (
            Quantity::SpotLightRadTotalWidth,
            "spot_light_rad_total_width",
        ),
        (
            Quantity::SpotLightRadFalloffStart,
            "spot_light_rad_falloff_start",
        ),
        (Quantity::DirLightCount, "dir_light_count"),
        (Quantity::PointLightCount, "point_light_count"),
        (Quantity::SpotLightCount, "spot_light_count"),
        (Quantity::LightCount, "light_count"),
    ];

    pub fn name(self) -> &'static str {
        Self::NAME
            .iter()
            .find(|(q, _)| *q == self)
            .map(|(_, n)| *n)
            .unwrap_or("?")
    }

    pub fn from_name(name: &str) -> Option<Self> {
        Self::NAME.iter().find(|(_, n)| *n == name).map(|(q, _)| *q)
    }

    /// The coordinate space the host computes this quantity in, as the lecture's main program
    /// does: light positions and directions and `cameraPos` are world-space vectors; the matrices
    /// map between spaces (`normal_matrix` maps object-space normals to view space). `None` for
    /// what has no space (materials, intensities, angles).
    pub fn space(self) -> Option<SpaceRole> {
        use Quantity as Q;
        let maps = |from, to| SpaceRole::Maps {
            from,
            to,
            normals: false,
        };
        let normals = |from, to| SpaceRole::Maps {
            from,
            to,
            normals: true,
        };
        match self {
            Q::World => Some(maps(Space::Object, Space::World)),
            Q::View => Some(maps(Space::World, Space::View)),
            Q::Proj => Some(maps(Space::View, Space::Clip)),
            Q::Mvp => Some(maps(Space::Object, Space::Clip)),
            Q::ModelView => Some(maps(Space::Object, Space::View)),
            Q::ViewProj => Some(maps(Space::World, Space::Clip)),
            Q::PointLightPosView
            | Q::SpotLightPosView
            | Q::SpotLightDirView
            | Q::DirLightDirView
            | Q::DirLightToLightView
            | Q::CameraPosView => Some(SpaceRole::In(Space::View)),
            Q::NormalMatrix => Some(normals(Space::Object, Space::View)),
            Q::WorldNormalMatrix => Some(normals(Space::Object, Space::World)),
            Q::DirLightDir
            | Q::DirLightToLight
            | Q::PointLightPos
            | Q::SpotLightPos
            | Q::SpotLightDir
            | Q::CameraPos => Some(SpaceRole::In(Space::World)),
            _ => None,
        }
    }

    /// The light this quantity belongs to, if any.
    pub fn light_kind(self) -> Option<&'static str> {
        use Quantity::*;
        match self {
            DirLightDir | DirLightRadiance | DirLightCount | DirLightDirView | DirLightToLight
            | DirLightToLightView => Some("directional"),
            PointLightPos | PointLightIntensity | FillColor | PointLightColour
            | PointLightPosView | PointLightCount => Some("point"),
            SpotLightPos
            | SpotLightDir
            | SpotLightIntensity
            | SpotLightTotalWidth
            | SpotLightFalloffStart
            | SpotLightColour
            | SpotLightCosTotalWidth
            | SpotLightCosFalloffStart
            | SpotLightRadTotalWidth
            | SpotLightRadFalloffStart
            | SpotLightCount
            | SpotLightPosView
            | SpotLightDirView => Some("spot"),
            _ => None,
        }
    }
}

/// A coordinate space of the lecture's pipeline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Space {
    Object,
    World,
    View,
    Clip,
}

impl Space {
    pub fn name(self) -> &'static str {
        match self {
            Space::Object => "object",
            Space::World => "world",
            Space::View => "view",
            Space::Clip => "clip",
        }
    }
}

/// Where a quantity lives: a vector in one space, or a matrix taking vectors of `from` to `to`
/// (`normals`: it is meant for normals, an inverse transpose).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SpaceRole {
    In(Space),
    Maps {
        from: Space,
        to: Space,
        normals: bool,
    },
}

/// A vertex attribute the mesh provides.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Attribute {
    Position,
    Normal,
    /// The mesh's texture coordinate (`vec2`; see `scene::Mesh::uvs`).
    TexCoord,
    /// An input the mesh has no data for (texture coordinates, colours, barycentrics): every
    /// vertex reads zeros, with a warning.
    Neutral,
}

impl Attribute {
    /// The attributes a profile file may name, with their names there (`Neutral` is the
    /// fallback for inputs the mesh lacks, not a profile value).
    pub const NAME: &'static [(Attribute, &'static str)] = &[
        (Attribute::Position, "position"),
        (Attribute::Normal, "normal"),
        (Attribute::TexCoord, "texcoord"),
    ];

    pub fn from_name(name: &str) -> Option<Self> {
        Self::NAME.iter().find(|(_, n)| *n == name).map(|(a, _)| *a)
    }
}

#[derive(Debug, Clone)]
pub struct Profile {
    pub uniforms: BTreeMap<String, Quantity>,
    pub attributes: BTreeMap<String, Attribute>,
    /// Matrices the host uploads transposed (a program that multiplies row vectors, `v * M`);
    /// filled by the roles stage, not by profile files.
    pub transposed: std::collections::BTreeSet<String>,
}

impl Default for Profile {
    fn default() -> Self {
        use Quantity::*;
        let uniforms = [
            ("worldMatrix", World),
            ("modelMatrix", World),
            ("viewMatrix", View),
            ("projMatrix", Proj),
            ("MVP", Mvp),
            ("normalMatrix", NormalMatrix),
            ("Ka", Ka),
            ("Kd", Kd),
            ("Ks", Ks),
            ("Ns", Ns),
            ("ambientLight", Ambient),
            ("dirLightDir", DirLightDir),
            ("dirLightRadiance", DirLightRadiance),
            ("pointLightPos", PointLightPos),
            ("pointLightIntensity", PointLightIntensity),
            ("spotLightPos", SpotLightPos),
            ("spotLightDir", SpotLightDir),
            ("spotLightIntensity", SpotLightIntensity),
            ("spotLightTotalWidth", SpotLightTotalWidth),
            ("spotLightFalloffStart", SpotLightFalloffStart),
            ("cameraPos", CameraPos),
            ("fillColor", FillColor),
            // The texture homework's flags: its host sets each where the material has the map.
            ("hadMapKa", TextureBound),
            ("hadMapKd", TextureBound),
            ("hadMapKs", TextureBound),
        ]
        .into_iter()
        .map(|(n, q)| (n.to_string(), q))
        .collect();
        let attributes = [
            ("Position", Attribute::Position),
            ("position", Attribute::Position),
            ("aPos", Attribute::Position),
            ("Normal", Attribute::Normal),
            ("normal", Attribute::Normal),
            ("aNormal", Attribute::Normal),
            ("TexCoord", Attribute::TexCoord),
            ("texCoord", Attribute::TexCoord),
            ("aTexCoord", Attribute::TexCoord),
        ]
        .into_iter()
        .map(|(n, a)| (n.to_string(), a))
        .collect();
        Profile {
            uniforms,
            attributes,
            transposed: Default::default(),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ProfileError {
    #[error("cannot read profile {path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("profile {path}: {message}")]
    Parse { path: String, message: String },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawProfile {
    #[serde(default)]
    uniforms: BTreeMap<String, String>,
    #[serde(default)]
    attributes: BTreeMap<String, String>,
}

impl Profile {
    /// The default profile extended (and overridden) by a profile file.
    pub fn load(path: &Path) -> Result<Profile, ProfileError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ProfileError::Io {
            path: p.clone(),
            source,
        })?;
        Self::from_toml_str(&text).map_err(|message| ProfileError::Parse { path: p, message })
    }

    pub fn from_toml_str(text: &str) -> Result<Profile, String> {
        let raw: RawProfile = toml::from_str(text).map_err(|e| e.to_string())?;
        let mut profile = Profile::default();
        for (name, q) in raw.uniforms {
            let quantity = Quantity::from_name(&q).ok_or_else(|| {
                let known: Vec<&str> = Quantity::NAME.iter().map(|(_, n)| *n).collect();
                format!(
                    "unknown quantity `{q}` for uniform `{name}` (known: {})",
                    known.join(", ")
                )
            })?;
            profile.uniforms.insert(name, quantity);
        }
        for (name, a) in raw.attributes {
            let attr = Attribute::from_name(&a).ok_or_else(|| {
                let known: Vec<&str> = Attribute::NAME.iter().map(|(_, n)| *n).collect();
                format!(
                    "unknown attribute `{a}` for `{name}` ({})",
                    known.join(", ")
                )
            })?;
            profile.attributes.insert(name, attr);
        }
        Ok(profile)
    }

    pub fn uniform(&self, name: &str) -> Option<Quantity> {
        self.uniforms.get(name).copied()
    }

    pub fn attribute(&self, name: &str) -> Option<Attribute> {
        self.attributes.get(name).copied().or_else(|| {
            self.attributes
                .iter()
                .find(|(n, _)| n.eq_ignore_ascii_case(name))
                .map(|(_, a)| *a)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_and_overrides() {
        let p = Profile::from_toml_str(
            "[uniforms]\nuKd = \"kd\"\n[attributes]\ninPos = \"position\"\n",
        )
        .unwrap();
        assert_eq!(p.uniform("Kd"), Some(Quantity::Kd));
        assert_eq!(p.uniform("uKd"), Some(Quantity::Kd));
        assert_eq!(
            p.uniform("mvp"),
            None,
            "uniform names are case-sensitive, as in GL"
        );
        assert_eq!(p.attribute("inPos"), Some(Attribute::Position));
        assert!(Profile::from_toml_str("[uniforms]\nx = \"nope\"\n").is_err());
    }

    #[test]
    fn spaces_follow_the_lecture() {
        assert_eq!(
            Quantity::PointLightPos.space(),
            Some(SpaceRole::In(Space::World))
        );
        assert_eq!(
            Quantity::NormalMatrix.space(),
            Some(SpaceRole::Maps {
                from: Space::Object,
                to: Space::View,
                normals: true
            })
        );
        assert_eq!(Quantity::Ks.space(), None);
    }
}
