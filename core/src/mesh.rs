//! Triangle meshes and surface materials, in the object frame, metres.

use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// A triangle mesh. Positions are in metres in the object frame; `normals` and `uvs` are either empty
/// or one per position.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TriMesh {
    /// Vertex positions, metres.
    pub positions_m: Vec<[f32; 3]>,
    /// Unit vertex normals (may be empty).
    pub normals: Vec<[f32; 3]>,
    /// Texture coordinates (may be empty).
    pub uvs: Vec<[f32; 2]>,
    /// Triangles as vertex indices, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

/// Why a mesh is not usable.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum MeshError {
    /// No triangles.
    #[error("mesh is empty ({vertices} vertices, 0 triangles)")]
    Empty {
        /// Vertex count.
        vertices: usize,
    },
    /// A vertex coordinate is NaN or infinite.
    #[error("vertex {index} is not finite: {value:?}")]
    NotFinite {
        /// Vertex index.
        index: usize,
        /// Its coordinates.
        value: [f32; 3],
    },
    /// A triangle refers to a vertex that does not exist.
    #[error("triangle {triangle} refers to vertex {index}, but there are only {vertices}")]
    IndexOutOfRange {
        /// Triangle index.
        triangle: usize,
        /// The bad vertex index.
        index: u32,
        /// Vertex count.
        vertices: usize,
    },
    /// Normals or UVs do not match the positions.
    #[error("{what} has {found} entries for {vertices} vertices")]
    AttributeCount {
        /// Which attribute.
        what: &'static str,
        /// Its length.
        found: usize,
        /// Vertex count.
        vertices: usize,
    },
}

impl TriMesh {
    /// Checks finiteness, index ranges and attribute counts.
    pub fn validate(&self) -> Result<(), MeshError> {
        let n = self.positions_m.len();
        if self.triangles.is_empty() {
            return Err(MeshError::Empty { vertices: n });
        }
        if let Some((index, p)) =
            self.positions_m.iter().enumerate().find(|(_, p)| p.iter().any(|c| !c.is_finite()))
        {
            return Err(MeshError::NotFinite { index, value: *p });
        }
        for (t, tri) in self.triangles.iter().enumerate() {
            if let Some(&i) = tri.iter().find(|&&i| i as usize >= n) {
                return Err(MeshError::IndexOutOfRange { triangle: t, index: i, vertices: n });
            }
        }
        for (what, len) in [("normals", self.normals.len()), ("uvs", self.uvs.len())] {
            if len != 0 && len != n {
                return Err(MeshError::AttributeCount { what, found: len, vertices: n });
            }
        }
        Ok(())
    }

    /// Axis-aligned bounds `(min, max)` of the vertices that triangles use; `None` if empty.
    pub fn bounds(&self) -> Option<([f32; 3], [f32; 3])> {
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for p in &self.positions_m {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        (!self.positions_m.is_empty()).then_some((lo, hi))
    }

    /// Full extents of the bounds, metres.
    pub fn size_m(&self) -> [f32; 3] {
        self.bounds().map_or([0.0; 3], |(lo, hi)| [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]])
    }

    /// Appends another mesh.
    pub fn append(&mut self, other: &TriMesh) {
        let base = self.positions_m.len() as u32;
        let keep_normals =
            self.normals.len() == self.positions_m.len() && other.normals.len() == other.positions_m.len();
        let keep_uvs = self.uvs.len() == self.positions_m.len() && other.uvs.len() == other.positions_m.len();
        self.positions_m.extend_from_slice(&other.positions_m);
        if keep_normals {
            self.normals.extend_from_slice(&other.normals);
        } else {
            self.normals.clear();
        }
        if keep_uvs {
            self.uvs.extend_from_slice(&other.uvs);
        } else {
            self.uvs.clear();
        }
        self.triangles.extend(other.triangles.iter().map(|t| [t[0] + base, t[1] + base, t[2] + base]));
    }

    /// Moves every vertex by `offset_m`.
    pub fn translate(&mut self, offset_m: [f32; 3]) {
        for p in &mut self.positions_m {
            for k in 0..3 {
                p[k] += offset_m[k];
            }
        }
    }

    /// Moves the mesh so that its bounding-box centre is the origin; returns the offset applied.
    pub fn center_on_bounds(&mut self) -> [f32; 3] {
        let Some((lo, hi)) = self.bounds() else { return [0.0; 3] };
        let offset = [-(lo[0] + hi[0]) / 2.0, -(lo[1] + hi[1]) / 2.0, -(lo[2] + hi[2]) / 2.0];
        self.translate(offset);
        offset
    }

    /// Recomputes smooth vertex normals from the triangles (area weighted).
    pub fn compute_normals(&mut self) {
        let mut n = vec![[0.0f32; 3]; self.positions_m.len()];
        for t in &self.triangles {
            let [a, b, c] = t.map(|i| self.positions_m[i as usize]);
            let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
            let f = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
            for &i in t {
                for k in 0..3 {
                    n[i as usize][k] += f[k];
                }
            }
        }
        for v in &mut n {
            let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            if len > 0.0 {
                for c in v.iter_mut() {
                    *c /= len;
                }
            }
        }
        self.normals = n;
    }
}

/// The surface and bulk material of an object.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// Linear RGBA base colour in [0, 1].
    pub base_color_rgba: [f32; 4],
    /// Base-colour texture file, if any (resolved, existing).
    pub base_color_texture: Option<PathBuf>,
    /// Density, kg/m³.
    pub density_kg_m3: f32,
    /// Coulomb friction coefficient.
    pub friction: f32,
    /// Restitution in [0, 1].
    pub restitution: f32,
    /// Surface finish: what a depth sensor sees of it (matte unless said otherwise).
    #[serde(default, skip_serializing_if = "Finish::is_matte")]
    pub finish: Finish,
}

/// How a surface returns light, coarsely: what decides whether an active or learned depth sensor
/// gets a reading from it (Intel's D400 tuning guide: dark, shiny and transparent surfaces are the
/// ones that leave holes).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Finish {
    /// Diffuse: paper, cardboard, wood, fabric, matte plastic, produce.
    #[default]
    Matte,
    /// Glazed or glossy: ceramic, glossy plastic, painted surfaces (a specular lobe on a diffuse base).
    Glossy,
    /// Bare metal: little diffuse return, mirror-like highlights.
    Metal,
    /// Glass or clear plastic: most light passes through.
    Transparent,
}

impl Finish {
    /// Whether this is [`Finish::Matte`] (the default, left out of serialised scenes).
    pub fn is_matte(&self) -> bool {
        *self == Finish::Matte
    }

    /// Every finish, in order.
    pub const ALL: [Finish; 4] = [Finish::Matte, Finish::Glossy, Finish::Metal, Finish::Transparent];

    /// Its position in [`Finish::ALL`] (for per-finish parameter tables).
    pub fn index(self) -> usize {
        self as usize
    }

    /// The lowercase name.
    pub fn name(self) -> &'static str {
        match self {
            Finish::Matte => "matte",
            Finish::Glossy => "glossy",
            Finish::Metal => "metal",
            Finish::Transparent => "transparent",
        }
    }
}

impl Default for Material {
    /// Mid-grey plastic: 600 kg/m³, friction 0.6, restitution 0.1.
    fn default() -> Self {
        Material {
            base_color_rgba: [0.6, 0.6, 0.6, 1.0],
            base_color_texture: None,
            density_kg_m3: 600.0,
            friction: 0.6,
            restitution: 0.1,
            finish: Finish::Matte,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validation_names_the_problem() {
        let mut m = TriMesh {
            positions_m: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            triangles: vec![[0, 1, 2]],
            ..Default::default()
        };
        assert!(m.validate().is_ok());
        m.triangles.push([0, 1, 7]);
        assert_eq!(m.validate(), Err(MeshError::IndexOutOfRange { triangle: 1, index: 7, vertices: 3 }));
        m.triangles.pop();
        m.positions_m[1][2] = f32::NAN;
        assert!(matches!(m.validate(), Err(MeshError::NotFinite { index: 1, .. })));
        assert!(matches!(TriMesh::default().validate(), Err(MeshError::Empty { .. })));
    }
}
