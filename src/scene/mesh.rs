//! Triangle meshes for the scene object: the course's UV sphere and Wavefront OBJ files.
//!
//! In: sphere parameters (slices, stacks, radius) or an OBJ path. Out: a [`Mesh`] with one index
//! buffer (`u32`, three per triangle), per-vertex positions and unit normals in object space,
//! counter-clockwise front faces seen from outside (GL's default `glFrontFace(GL_CCW)`).

use std::path::Path;

/// An indexed triangle list in object space, ready to upload as two vertex attributes
/// (location 0 = position, location 1 = normal, as the lecture's shaders declare them).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Mesh {
    pub positions: Vec<[f32; 3]>,
    /// One unit normal per position.
    pub normals: Vec<[f32; 3]>,
    /// One texture coordinate per position (`v = 0` is row 0 of the image, as wgpu addresses
    /// textures); zeros for an OBJ without `vt`.
    pub uvs: Vec<[f32; 2]>,
    /// Three indices per triangle, counter-clockwise seen from the front.
    pub indices: Vec<u32>,
}

impl Mesh {
    /// The course's `Sphere(slices, stacks, radius)`: a standard UV sphere centred at the origin
    /// with its poles on ±Y.
    ///
    /// Vertex `(i, j)` (`i` in `0..=stacks` from the +Y pole down, `j` in `0..=slices` around)
    /// sits at index `i * (slices + 1) + j`, so there are `(stacks + 1) * (slices + 1)` vertices
    /// (the seam column is duplicated, as a UV sphere needs for texture coordinates). With
    /// `phi = PI * i / stacks` and `theta = 2 PI * j / slices`, the normal is
    /// `(sin phi sin theta, cos phi, sin phi cos theta)` (so `theta = 0` faces +Z, the default
    /// camera) and the position is `radius * normal`. Its texture coordinate is
    /// `(u, v) = (j / slices, i / stacks)`: `u` grows from +Z towards +X, `v` from the +Y pole
    /// (the image's top row) to the -Y pole. The degenerate triangle of each quad that
    /// touches a pole is left out: `2 * slices * (stacks - 1)` triangles.
    ///
    /// Callers validate `slices >= 3`, `stacks >= 2`, `radius > 0` (the scene loader does);
    /// smaller values are raised to those minimums here rather than producing an empty mesh.
    pub fn sphere(slices: u32, stacks: u32, radius: f32) -> Mesh {
        let slices = slices.max(3);
        let stacks = stacks.max(2);
        let cols = slices + 1;
        let mut positions = Vec::with_capacity(((stacks + 1) * cols) as usize);
        let mut normals = Vec::with_capacity(positions.capacity());
        let mut uvs = Vec::with_capacity(positions.capacity());
        for i in 0..=stacks {
            let phi = std::f64::consts::PI * f64::from(i) / f64::from(stacks);
            // Exact zeros at the poles, so both pole rings collapse to one point.
            let (ring, y) = match i {
                0 => (0.0, 1.0),
                _ if i == stacks => (0.0, -1.0),
                _ => (phi.sin(), phi.cos()),
            };
            for j in 0..=slices {
                let theta = 2.0 * std::f64::consts::PI * f64::from(j) / f64::from(slices);
                let n = [ring * theta.sin(), y, ring * theta.cos()];
                normals.push(n.map(|c| c as f32));
                uvs.push([j as f32 / slices as f32, i as f32 / stacks as f32]);
                positions.push(n.map(|c| (c * f64::from(radius)) as f32));
            }
        }
        let mut indices = Vec::with_capacity((6 * slices * (stacks - 1)) as usize);
        for i in 0..stacks {
            for j in 0..slices {
                let a = i * cols + j; // upper left (seen from outside)
                let b = (i + 1) * cols + j; // lower left
                let c = (i + 1) * cols + j + 1; // lower right
                let d = i * cols + j + 1; // upper right
                if i != stacks - 1 {
                    indices.extend_from_slice(&[a, b, c]);
                }
                if i != 0 {
                    indices.extend_from_slice(&[a, c, d]);
                }
            }
        }
        Mesh {
            positions,
            normals,
            uvs,
            indices,
        }
    }

    // Only the tests call it.
    #[cfg(test)]
    pub(crate) fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    // Only the tests call it.
    #[cfg(test)]
    pub(crate) fn triangle_count(&self) -> usize {
        self.indices.len() / 3
    }
}

/// The Phong coefficients an `.mtl` gave (`Ka`, `Kd`, `Ks`, `Ns`), each absent when not written.
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct MtlValues {
    pub ka: Option<[f32; 3]>,
    pub kd: Option<[f32; 3]>,
    pub ks: Option<[f32; 3]>,
    pub ns: Option<f32>,
    /// `map_Ka`, `map_Kd`, `map_Ks`, `map_Ns`, `map_Bump`/`bump`: the map each image is and its
    /// path as written (relative to the OBJ's folder).
    pub maps: Vec<(super::texture::MapKind, String)>,
}

#[derive(Debug)]
pub(crate) enum ObjLoadError {
    Obj(tobj::LoadError),
    Mtl(tobj::LoadError),
    Empty,
    /// Refused before loading (see [`MAX_OBJ_BYTES`], [`MAX_TRIANGLES`]).
    Refused(String),
}

/// OBJ and MTL files larger than this are refused unread (the course's models are a few MiB).
pub(crate) const MAX_OBJ_BYTES: u64 = 64 << 20;
/// Triangles an OBJ may have after triangulation (each face of n vertices gives n - 2).
pub(crate) const MAX_TRIANGLES: u64 = 4_000_000;

/// Refuses what is not a regular file of at most [`MAX_OBJ_BYTES`] (`/dev/zero` reports
/// length 0 and never ends).
fn check_file(path: &Path, what: &str) -> Result<(), ObjLoadError> {
    let Ok(meta) = std::fs::metadata(path) else {
        return Ok(()); // tobj reports the missing file
    };
    if !meta.is_file() {
        return Err(ObjLoadError::Refused(format!(
            "{what} {} is not a regular file",
            path.display()
        )));
    }
    if meta.len() > MAX_OBJ_BYTES {
        return Err(ObjLoadError::Refused(format!(
            "{what} {} is {} bytes; files over {MAX_OBJ_BYTES} bytes are refused",
            path.display(),
            meta.len()
        )));
    }
    Ok(())
}

/// The size checks of an OBJ before tobj reads it: the file, its material libraries, and its
/// triangle count, counted from the `f` lines.
fn precheck(path: &Path) -> Result<(), ObjLoadError> {
    check_file(path, "OBJ")?;
    let Ok(bytes) = std::fs::read(path) else {
        return Ok(());
    };
    let mut triangles: u64 = 0;
    for line in bytes.split(|&b| b == b'\n') {
        let line = line.trim_ascii_start();
        if let Some(rest) = line
            .strip_prefix(b"f ")
            .or_else(|| line.strip_prefix(b"f\t"))
        {
            let vertices = rest
                .split(|b| b.is_ascii_whitespace())
                .filter(|w| !w.is_empty());
            triangles += (vertices.count() as u64).saturating_sub(2);
            if triangles > MAX_TRIANGLES {
                return Err(ObjLoadError::Refused(format!(
                    "OBJ {} has more than {MAX_TRIANGLES} triangles; larger meshes are refused",
                    path.display()
                )));
            }
        } else if let Some(rest) = line.strip_prefix(b"mtllib") {
            let name = String::from_utf8_lossy(rest).trim().to_string();
            if !name.is_empty() {
                let mtl = path.parent().unwrap_or(Path::new(".")).join(name);
                check_file(&mtl, "material library")?;
            }
        }
    }
    Ok(())
}

/// Loads an OBJ (all its models merged into one mesh) and the material of the first model
/// that names one. Faces are triangulated as fans and given a single index (tobj's
/// `GPU_LOAD_OPTIONS`: `single_index` duplicates vertices whose position/normal pairs differ;
/// points and lines are dropped); a model
/// without normals gets area-weighted smooth vertex normals.
pub(crate) fn load_obj(path: &Path) -> Result<(Mesh, MtlValues), ObjLoadError> {
    precheck(path)?;
    let (models, materials) =
        tobj::load_obj(path, &tobj::GPU_LOAD_OPTIONS).map_err(ObjLoadError::Obj)?;
    // A missing or broken `mtllib` is an error: silently falling back to grey would grade
    // students against a material the asset did not intend.
    let materials = materials.map_err(ObjLoadError::Mtl)?;

    let mut mesh = Mesh::default();
    for model in &models {
        let m = &model.mesh;
        let base = mesh.positions.len() as u32;
        let positions: Vec<[f32; 3]> = m
            .positions
            .chunks_exact(3)
            .map(|p| [p[0], p[1], p[2]])
            .collect();
        let normals = if m.normals.len() == m.positions.len() {
            m.normals
                .chunks_exact(3)
                .map(|n| normalize_or_up([n[0], n[1], n[2]]))
                .collect()
        } else {
            smooth_normals(&positions, &m.indices)
        };
        // OBJ's `vt` has v = 0 at the image's bottom row (GL's convention); ours is the top.
        let uvs: Vec<[f32; 2]> = if m.texcoords.len() / 2 == positions.len() {
            m.texcoords
                .chunks_exact(2)
                .map(|t| [t[0], 1.0 - t[1]])
                .collect()
        } else {
            vec![[0.0, 0.0]; positions.len()]
        };
        mesh.positions.extend(positions);
        mesh.normals.extend(normals);
        mesh.uvs.extend(uvs);
        mesh.indices.extend(m.indices.iter().map(|&i| base + i));
    }
    if mesh.indices.is_empty() {
        return Err(ObjLoadError::Empty);
    }

    let mtl = models
        .iter()
        .find_map(|model| model.mesh.material_id)
        .and_then(|id| materials.get(id))
        .map(|m| {
            use super::texture::MapKind;
            let maps = [
                (MapKind::Ka, &m.ambient_texture),
                (MapKind::Kd, &m.diffuse_texture),
                (MapKind::Ks, &m.specular_texture),
                (MapKind::Other, &m.shininess_texture),
                (MapKind::Normal, &m.normal_texture),
            ]
            .into_iter()
            .filter_map(|(k, t)| t.as_ref().map(|t| (k, t.trim().to_string())))
            .filter(|(_, t)| !t.is_empty())
            .collect();
            MtlValues {
                ka: m.ambient,
                kd: m.diffuse,
                ks: m.specular,
                ns: m.shininess,
                maps,
            }
        })
        .unwrap_or_default();
    Ok((mesh, mtl))
}

/// Area-weighted vertex normals (the unnormalized cross product of each triangle's edges is
/// proportional to its area), accumulated in f64.
fn smooth_normals(positions: &[[f32; 3]], indices: &[u32]) -> Vec<[f32; 3]> {
    let mut acc = vec![glam::DVec3::ZERO; positions.len()];
    let p = |i: u32| glam::Vec3::from(positions[i as usize]).as_dvec3();
    for tri in indices.chunks_exact(3) {
        let n = (p(tri[1]) - p(tri[0])).cross(p(tri[2]) - p(tri[0]));
        for &i in tri {
            acc[i as usize] += n;
        }
    }
    acc.into_iter()
        .map(|n| normalize_or_up(n.as_vec3().into()))
        .collect()
}

/// A zero normal would make the shader's `normalize` produce NaN; an isolated or degenerate
/// vertex gets +Y instead.
fn normalize_or_up(n: [f32; 3]) -> [f32; 3] {
    glam::Vec3::from(n)
        .try_normalize()
        .unwrap_or(glam::Vec3::Y)
        .into()
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    #[test]
    fn sphere_counts_match_uv_sphere() {
        let m = Mesh::sphere(32, 32, 0.5);
        assert_eq!(m.vertex_count(), 33 * 33);
        assert_eq!(m.normals.len(), m.positions.len());
        assert_eq!(m.triangle_count(), 2 * 32 * 31);
        assert!(m.indices.iter().all(|&i| (i as usize) < m.vertex_count()));
    }

    #[test]
    fn sphere_vertices_on_surface_with_unit_radial_normals() {
        let m = Mesh::sphere(12, 7, 0.5);
        for (p, n) in m.positions.iter().zip(&m.normals) {
            let (p, n) = (Vec3::from(*p), Vec3::from(*n));
            assert!((p.length() - 0.5).abs() < 1e-6);
            assert!((n.length() - 1.0).abs() < 1e-6);
            assert!((p / 0.5 - n).length() < 1e-6);
        }
    }

    #[test]
    fn sphere_triangles_are_ccw_from_outside_and_not_degenerate() {
        let m = Mesh::sphere(16, 9, 2.0);
        for tri in m.indices.chunks_exact(3) {
            let [a, b, c] = [0, 1, 2].map(|k| Vec3::from(m.positions[tri[k] as usize]));
            let n = (b - a).cross(c - a);
            assert!(n.length() > 1e-6, "degenerate triangle {tri:?}");
            let centroid = (a + b + c) / 3.0;
            assert!(n.dot(centroid) > 0.0, "triangle {tri:?} faces inward");
        }
    }

    #[test]
    fn smooth_normals_of_a_flat_quad_point_up() {
        let pos = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 0.0, -1.0],
            [0.0, 0.0, -1.0],
        ];
        let n = smooth_normals(&pos, &[0, 1, 2, 0, 2, 3]);
        for n in n {
            assert!((Vec3::from(n) - Vec3::Y).length() < 1e-6);
        }
    }
}
