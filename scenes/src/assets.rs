//! Real assets: the manifest format of `shared/assets/manifest.json`, and glTF 2.0 (`.gltf` with
//! external or data-URI buffers, `.glb`) and OBJ (+MTL) import into validated meshes.
//!
//! glTF is read with `Gltf::from_slice` and buffers are resolved here (GLB blob, data: URIs, files
//! relative to the glTF), never with `gltf::import`, which fails on files that list KTX2 images.
//! Every image's core source (PNG or JPEG) is the texture; a listed KTX2 alternative is ignored.
//! The scene graph of the default scene is walked and node transforms applied.
//!
//! OBJ goes through tobj with triangulation; several `o`/`g` objects are merged. A missing MTL, or a
//! texture path that does not resolve (absolute Windows paths included), falls back to the MTL's
//! `Kd` or a default colour with a warning; backslashes in texture paths are normalised.
//!
//! Validation, for every format: no triangles, out-of-range indices, NaN or infinite vertices,
//! missing buffers, UTF-16 text and absurd scale (a result larger than 5 m or smaller than 2 mm)
//! are errors naming the file and the problem.
//!
//! Frames: files are y-up or z-up (`up_axis`); models are converted to the object frame (y up) by
//! `(x, y, z)_file ↦ (x, z, −y)_object` for z-up files, and centred on their bounding box.

use crate::catalog::{ModelSource, ObjectModel};
use base64::Engine;
use posebench_core::{Axis, AxisSymmetry, Domain, Material, MeshError, Split, SymLabel, TriMesh};
use serde::Serialize;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// A failure to load an asset or a manifest. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum AssetError {
    /// A file could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The manifest is malformed.
    #[error("{path}: entry {entry}: field `{field}`: {problem}")]
    Manifest {
        /// The manifest.
        path: PathBuf,
        /// Entry id or index.
        entry: String,
        /// Field.
        field: String,
        /// What is wrong.
        problem: String,
    },
    /// The glTF could not be parsed.
    #[error("{path}: invalid glTF: {message}")]
    Gltf {
        /// The file.
        path: PathBuf,
        /// What the parser said.
        message: String,
    },
    /// A glTF buffer is missing or short.
    #[error("{path}: buffer {index} ({uri}): {problem}")]
    Buffer {
        /// The glTF.
        path: PathBuf,
        /// Buffer index.
        index: usize,
        /// Its URI (or `BIN chunk`).
        uri: String,
        /// What is wrong.
        problem: String,
    },
    /// The OBJ could not be parsed.
    #[error("{path}: invalid OBJ: {message}")]
    Obj {
        /// The file.
        path: PathBuf,
        /// What the parser said.
        message: String,
    },
    /// The text is UTF-16, which OBJ/MTL readers do not accept.
    #[error("{path}: the file is UTF-16 text; save it as UTF-8 (or ASCII)")]
    Utf16 {
        /// The file.
        path: PathBuf,
    },
    /// The geometry is invalid.
    #[error("{path}: {source}")]
    Mesh {
        /// The file.
        path: PathBuf,
        /// The problem.
        source: MeshError,
    },
    /// The scale makes the object absurdly large or small.
    #[error("{path}: absurd scale: scale_to_m {scale} gives a size of {size_m:?} m (allowed 0.002–5 m)")]
    AbsurdScale {
        /// The file.
        path: PathBuf,
        /// The scale applied.
        scale: f64,
        /// The resulting size.
        size_m: [f32; 3],
    },
    /// Unsupported format.
    #[error("{path}: unsupported format {format:?}; allowed: gltf, glb, obj")]
    Format {
        /// The file.
        path: PathBuf,
        /// The format given.
        format: String,
    },
}

/// A loaded mesh in file axes (scaled to metres), with its material and any recovered problems.
#[derive(Clone, Debug)]
pub struct LoadedMesh {
    /// Geometry in the file's axes, metres.
    pub mesh: TriMesh,
    /// Material (base colour, texture if found).
    pub material: Material,
    /// Problems recovered from (missing texture, missing MTL), for the log.
    pub warnings: Vec<String>,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> AssetError + '_ {
    move |source| AssetError::Io { path: path.to_owned(), source }
}

fn check_size(path: &Path, mesh: &TriMesh, scale: f64) -> Result<(), AssetError> {
    let size_m = mesh.size_m();
    let max = size_m.iter().copied().fold(0.0f32, f32::max);
    if !(0.002..=5.0).contains(&max) {
        return Err(AssetError::AbsurdScale { path: path.to_owned(), scale, size_m });
    }
    Ok(())
}

/// Loads a glTF or GLB file, scaled by `scale_to_m`, in file axes.
pub fn load_gltf(path: &Path, scale_to_m: f64) -> Result<LoadedMesh, AssetError> {
    let bytes = std::fs::read(path).map_err(io(path))?;
    let invalid = |message: String| AssetError::Gltf { path: path.to_owned(), message };
    check_primitive_accessors(&bytes).map_err(invalid)?;
    // A panic inside the reader (a case it does not handle) is this file's error, not the run's end.
    let gltf = std::panic::catch_unwind(|| gltf::Gltf::from_slice(&bytes))
        .map_err(|_| invalid("the glTF reader failed on this file".into()))?
        .map_err(|e| invalid(e.to_string()))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut buffers: Vec<Vec<u8>> = Vec::new();
    for buffer in gltf.buffers() {
        let index = buffer.index();
        let data = match buffer.source() {
            gltf::buffer::Source::Bin => gltf.blob.clone().ok_or_else(|| AssetError::Buffer {
                path: path.to_owned(),
                index,
                uri: "BIN chunk".into(),
                problem: "the GLB has no BIN chunk".into(),
            })?,
            gltf::buffer::Source::Uri(uri) => {
                read_uri(path, dir, uri).map_err(|problem| AssetError::Buffer {
                    path: path.to_owned(),
                    index,
                    uri: uri.chars().take(60).collect(),
                    problem,
                })?
            }
        };
        if data.len() < buffer.length() {
            return Err(AssetError::Buffer {
                path: path.to_owned(),
                index,
                uri: "".into(),
                problem: format!("has {} bytes, the glTF declares {}", data.len(), buffer.length()),
            });
        }
        buffers.push(data);
    }
    let mut mesh = TriMesh::default();
    let mut material = Material::default();
    let mut warnings = Vec::new();
    let mut first_material = true;
    let scene = gltf
        .default_scene()
        .or_else(|| gltf.scenes().next())
        .ok_or_else(|| AssetError::Gltf { path: path.to_owned(), message: "no scene".into() })?;
    let mut stack: Vec<(gltf::Node<'_>, nalgebra::Matrix4<f32>)> =
        scene.nodes().map(|n| (n, nalgebra::Matrix4::identity())).collect();
    while let Some((node, parent)) = stack.pop() {
        let local = nalgebra::Matrix4::from(node.transform().matrix());
        let world = parent * local;
        for child in node.children() {
            stack.push((child, world));
        }
        let Some(m) = node.mesh() else { continue };
        for prim in m.primitives() {
            if prim.mode() != gltf::mesh::Mode::Triangles {
                warnings.push(format!(
                    "mesh {} primitive {}: mode {:?} skipped (only triangles)",
                    m.index(),
                    prim.index(),
                    prim.mode()
                ));
                continue;
            }
            let reader = prim.reader(|b| buffers.get(b.index()).map(Vec::as_slice));
            let Some(positions) = reader.read_positions() else {
                return Err(AssetError::Gltf {
                    path: path.to_owned(),
                    message: format!("mesh {} primitive {} has no POSITION", m.index(), prim.index()),
                });
            };
            let positions: Vec<[f32; 3]> = positions.collect();
            let n = positions.len();
            let indices: Vec<u32> = match reader.read_indices() {
                Some(i) => i.into_u32().collect(),
                None => (0..n as u32).collect(),
            };
            if !indices.len().is_multiple_of(3) {
                return Err(AssetError::Gltf {
                    path: path.to_owned(),
                    message: format!(
                        "mesh {} primitive {}: {} indices is not a multiple of 3",
                        m.index(),
                        prim.index(),
                        indices.len()
                    ),
                });
            }
            if let Some((k, &bad)) = indices.iter().enumerate().find(|&(_, &i)| i as usize >= n) {
                return Err(AssetError::Mesh {
                    path: path.to_owned(),
                    source: MeshError::IndexOutOfRange { triangle: k / 3, index: bad, vertices: n },
                });
            }
            let base = mesh.positions_m.len() as u32;
            for p in positions {
                let v = world * nalgebra::Vector4::new(p[0], p[1], p[2], 1.0);
                let s = scale_to_m as f32;
                mesh.positions_m.push([v.x * s, v.y * s, v.z * s]);
            }
            mesh.triangles.extend(indices.chunks(3).map(|t| [t[0] + base, t[1] + base, t[2] + base]));
            if first_material {
                first_material = false;
                let pbr = prim.material().pbr_metallic_roughness();
                material.base_color_rgba = pbr.base_color_factor();
                // (glTF's metallic factor defaults to 1 when a file leaves it out, so it cannot tell
                // metal apart; the category's finish decides that.)
                if material.base_color_rgba[3] < 0.5 {
                    material.finish = posebench_core::Finish::Transparent;
                }
                if let Some(info) = pbr.base_color_texture() {
                    match info.texture().source().source() {
                        gltf::image::Source::Uri { uri, .. } => {
                            let file = dir.join(percent_decode(uri));
                            if file.is_file() {
                                material.base_color_texture = Some(file);
                            } else {
                                warnings.push(format!(
                                    "texture {} not found: using the base colour",
                                    file.display()
                                ));
                            }
                        }
                        gltf::image::Source::View { .. } => {
                            // Embedded image: the renderer decodes it from the file.
                            material.base_color_texture = Some(path.to_owned());
                        }
                    }
                }
            }
        }
    }
    mesh.validate().map_err(|source| AssetError::Mesh { path: path.to_owned(), source })?;
    check_size(path, &mesh, scale_to_m)?;
    mesh.compute_normals();
    Ok(LoadedMesh { mesh, material, warnings })
}

fn percent_decode(s: &str) -> String {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let hex = (bytes[i] == b'%' && i + 2 < bytes.len()).then(|| s.get(i + 1..i + 3)).flatten();
        if let Some(v) = hex.and_then(|h| u8::from_str_radix(h, 16).ok()) {
            out.push(v);
            i += 3;
            continue;
        }
        out.push(bytes[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

fn read_uri(path: &Path, dir: &Path, uri: &str) -> Result<Vec<u8>, String> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let (meta, data) = rest.split_once(',').ok_or("malformed data: URI (no comma)")?;
        if !meta.ends_with(";base64") {
            return Err("data: URI is not base64".into());
        }
        return base64::engine::general_purpose::STANDARD
            .decode(data)
            .map_err(|e| format!("bad base64 in data: URI: {e}"));
    }
    let file = dir.join(percent_decode(uri));
    std::fs::read(&file).map_err(|e| format!("{} (next to {}): {e}", file.display(), path.display()))
}

fn looks_utf16(bytes: &[u8]) -> bool {
    bytes.starts_with(&[0xFF, 0xFE])
        || bytes.starts_with(&[0xFE, 0xFF])
        || bytes.iter().take(512).filter(|&&b| b == 0).count() > 8
}

/// Resolves an MTL texture path: backslashes to slashes, relative to the OBJ's folder; `None` when it
/// does not exist (absolute Windows paths never do here).
fn resolve_texture(dir: &Path, raw: &str) -> Option<PathBuf> {
    let norm = raw.trim().replace('\\', "/");
    let looks_windows_absolute = norm.len() > 2 && norm.as_bytes()[1] == b':';
    if looks_windows_absolute {
        return None;
    }
    let p = dir.join(norm.trim_start_matches("./"));
    p.is_file().then_some(p)
}

/// Checks what the gltf crate's validation assumes before it checks it (gltf-json 1.4.1 indexes
/// `accessors` with a primitive's attribute index unchecked, and panics when it is out of range):
/// every primitive's attribute and index accessors exist. The problem names the field.
fn check_primitive_accessors(bytes: &[u8]) -> Result<(), String> {
    let json: std::borrow::Cow<'_, [u8]> = if bytes.starts_with(b"glTF") {
        match gltf::Glb::from_slice(bytes) {
            Ok(glb) => glb.json,
            Err(_) => return Ok(()), // the reader names what is wrong with the container
        }
    } else {
        bytes.into()
    };
    let Ok(root) = serde_json::from_slice::<serde_json::Value>(&json) else { return Ok(()) };
    let accessors = root["accessors"].as_array().map_or(0, Vec::len) as u64;
    for (m, mesh) in root["meshes"].as_array().into_iter().flatten().enumerate() {
        for (p, primitive) in mesh["primitives"].as_array().into_iter().flatten().enumerate() {
            let attributes = primitive["attributes"].as_object().into_iter().flatten();
            let named = attributes
                .map(|(k, v)| (format!("attributes.{k}"), v))
                .chain(primitive.get("indices").map(|v| ("indices".to_owned(), v)));
            for (field, v) in named {
                if let Some(i) = v.as_u64().filter(|&i| i >= accessors) {
                    return Err(format!(
                        "meshes[{m}].primitives[{p}].{field}: accessor {i} does not exist ({accessors} accessors)"
                    ));
                }
            }
        }
    }
    Ok(())
}

/// Checks what tobj's MTL reader assumes: every colour line (`Ka`, `Kd`, `Ks`, `Ke`) has three
/// numbers. The problem names the line.
fn check_mtl(text: &[u8]) -> Result<(), String> {
    for (k, line) in String::from_utf8_lossy(text).lines().enumerate() {
        let mut words = line.split_whitespace();
        if let Some(key @ ("Ka" | "Kd" | "Ks" | "Ke")) = words.next() {
            let numbers = words.take(3).take_while(|w| w.parse::<f32>().is_ok()).count();
            if numbers < 3 {
                return Err(format!("line {}: `{key}` needs three numbers, found {numbers}", k + 1));
            }
        }
    }
    Ok(())
}

/// Loads an OBJ (and its MTL), scaled by `scale_to_m`, in file axes; all objects merged.
pub fn load_obj(path: &Path, scale_to_m: f64) -> Result<LoadedMesh, AssetError> {
    let bytes = std::fs::read(path).map_err(io(path))?;
    if looks_utf16(&bytes) {
        return Err(AssetError::Utf16 { path: path.to_owned() });
    }
    let options =
        tobj::LoadOptions { single_index: true, triangulate: true, ignore_points: true, ignore_lines: true };
    let dir = path.parent().unwrap_or(Path::new("."));
    // The material library is checked before tobj reads it (tobj 4.0.5 panics on a colour line of
    // fewer than three numbers); what is wrong with it is kept for the warning.
    let mtl_problem = std::cell::RefCell::new(None::<String>);
    let load_mtl = |name: &Path| -> tobj::MTLLoadResult {
        let mtl = dir.join(name);
        let text = std::fs::read(&mtl).map_err(|_| tobj::LoadError::OpenFileFailed)?;
        if let Err(problem) = check_mtl(&text) {
            *mtl_problem.borrow_mut() = Some(format!("{}: {problem}", mtl.display()));
            return Err(tobj::LoadError::MaterialParseError);
        }
        tobj::load_mtl_buf(&mut std::io::BufReader::new(&text[..]))
    };
    // A panic inside the parser (a case it does not handle) is this file's error, not the run's end.
    let parsed = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        tobj::load_obj_buf(&mut std::io::BufReader::new(&bytes[..]), &options, load_mtl)
    }))
    .map_err(|_| AssetError::Obj {
        path: path.to_owned(),
        message: "the OBJ parser failed on this file".into(),
    })?;
    let (models, materials) =
        parsed.map_err(|e| AssetError::Obj { path: path.to_owned(), message: e.to_string() })?;
    let mut warnings = Vec::new();
    let materials = match materials {
        Ok(m) => m,
        Err(e) => {
            let why = mtl_problem.borrow_mut().take().unwrap_or_else(|| e.to_string());
            warnings.push(format!("material library not loaded ({why}): using the default colour"));
            Vec::new()
        }
    };
    let mut mesh = TriMesh::default();
    let s = scale_to_m as f32;
    let mut material_id = None;
    for model in &models {
        let m = &model.mesh;
        let base = mesh.positions_m.len() as u32;
        let n = m.positions.len() / 3;
        if let Some(&bad) = m.indices.iter().find(|&&i| i as usize >= n) {
            return Err(AssetError::Mesh {
                path: path.to_owned(),
                source: MeshError::IndexOutOfRange { triangle: 0, index: bad, vertices: n },
            });
        }
        mesh.positions_m.extend(m.positions.chunks(3).map(|p| [p[0] * s, p[1] * s, p[2] * s]));
        mesh.triangles.extend(
            m.indices.chunks(3).filter(|t| t.len() == 3).map(|t| [t[0] + base, t[1] + base, t[2] + base]),
        );
        material_id = material_id.or(m.material_id);
    }
    mesh.validate().map_err(|source| AssetError::Mesh { path: path.to_owned(), source })?;
    check_size(path, &mesh, scale_to_m)?;
    mesh.compute_normals();
    let mut material = Material::default();
    if let Some(mat) = material_id.and_then(|i| materials.get(i)).or(materials.first()) {
        if let Some(kd) = mat.diffuse {
            material.base_color_rgba = [kd[0], kd[1], kd[2], 1.0];
        }
        if let Some(tex) = &mat.diffuse_texture {
            let dir = path.parent().unwrap_or(Path::new("."));
            match resolve_texture(dir, tex) {
                Some(p) => material.base_color_texture = Some(p),
                None => warnings.push(format!("texture {tex:?} not found: using Kd")),
            }
        }
    }
    Ok(LoadedMesh { mesh, material, warnings })
}

/// One manifest entry, validated.
#[derive(Clone, Debug, Serialize)]
pub struct AssetEntry {
    /// Id (`P01`…).
    pub id: String,
    /// Category.
    pub category: String,
    /// Main file, resolved.
    pub path: PathBuf,
    /// `gltf`, `glb` or `obj`.
    pub format: String,
    /// `y` or `z`.
    pub up_axis: char,
    /// File units to metres.
    pub scale_to_m: f64,
    /// Expected bounding-box extents in file axes, metres.
    pub approx_size_m: Option<[f64; 3]>,
    /// Symmetry label in the object frame (y up).
    pub symmetry: SymLabel,
    /// Train or zero-shot: the entry's `split`, else the split another entry of its category names,
    /// else zero-shot (a category has one split; entries that name two are an error).
    pub split: Split,
    /// A base-colour image for a mesh file that names none itself (`texture`, resolved).
    pub texture: Option<PathBuf>,
}

/// The result of loading one entry, as `posebench assets` reports it.
#[derive(Clone, Debug, Serialize)]
pub struct AssetReport {
    /// Id.
    pub id: String,
    /// Triangle count.
    pub triangles: usize,
    /// Bounding-box extents in file axes, metres.
    pub size_m: [f32; 3],
}

fn manifest_error(path: &Path, entry: &str, field: &str, problem: impl Into<String>) -> AssetError {
    AssetError::Manifest {
        path: path.to_owned(),
        entry: entry.to_owned(),
        field: field.to_owned(),
        problem: problem.into(),
    }
}

/// Maps a file axis letter to the object axis for the given up axis.
fn object_axis(file_axis: char, up: char) -> Option<Axis> {
    match (file_axis, up) {
        ('x', _) => Some(Axis::X),
        ('y', 'y') | ('z', 'z') => Some(Axis::Y),
        ('z', 'y') | ('y', 'z') => Some(Axis::Z),
        _ => None,
    }
}

/// Parses the manifest's symmetry grammar into a label in the object frame.
pub fn parse_symmetry(s: &str, up: char) -> Result<SymLabel, String> {
    let axis = |c: &str| -> Result<Axis, String> {
        let ch = c.chars().next().ok_or("missing axis")?;
        object_axis(ch, up).ok_or_else(|| format!("unknown axis {c:?}; allowed: x, y, z"))
    };
    let parts: Vec<&str> = s.split(':').collect();
    Ok(match parts.as_slice() {
        ["none"] => SymLabel::NONE,
        ["sphere"] => SymLabel { any: true, ..SymLabel::NONE },
        ["cube"] => SymLabel {
            any: false,
            x: AxisSymmetry::Quarter,
            y: AxisSymmetry::Quarter,
            z: AxisSymmetry::Quarter,
        },
        ["continuous", a] => SymLabel::about(axis(a)?, AxisSymmetry::Any),
        ["discrete", n, a] => match *n {
            "2" => SymLabel::about(axis(a)?, AxisSymmetry::Half),
            "4" => SymLabel::about(axis(a)?, AxisSymmetry::Quarter),
            other => return Err(format!("{other}-fold symmetry has no Omni6DPose label (2 or 4 only)")),
        },
        ["dihedral", ab] if ab.len() == 2 => {
            let mut l = SymLabel::about(axis(&ab[0..1])?, AxisSymmetry::Half);
            let b = axis(&ab[1..2])?;
            match b {
                Axis::X => l.x = AxisSymmetry::Half,
                Axis::Y => l.y = AxisSymmetry::Half,
                Axis::Z => l.z = AxisSymmetry::Half,
            }
            l
        }
        _ => {
            return Err(format!(
                "unknown symmetry {s:?}; allowed: none, sphere, cube, continuous:<axis>, discrete:<2|4>:<axis>, dihedral:<ab>"
            ));
        }
    })
}

/// Reads and validates a manifest (paths resolved against its folder).
pub fn read_manifest(path: &Path) -> Result<Vec<AssetEntry>, AssetError> {
    let text = std::fs::read_to_string(path).map_err(io(path))?;
    let doc: Value = serde_json::from_str(&text).map_err(|e| {
        manifest_error(
            path,
            "-",
            "-",
            format!("malformed JSON at line {}, column {}: {e}", e.line(), e.column()),
        )
    })?;
    let arr =
        doc.as_array().ok_or_else(|| manifest_error(path, "-", "-", "expected a JSON array of entries"))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut out = Vec::new();
    let mut explicit: Vec<(String, Split)> = Vec::new();
    let mut named = Vec::new();
    for (i, e) in arr.iter().enumerate() {
        let id = e.get("id").and_then(Value::as_str).map(str::to_owned).unwrap_or_else(|| format!("[{i}]"));
        let field = |k: &str| e.get(k).ok_or_else(|| manifest_error(path, &id, k, "missing"));
        let string = |k: &str| -> Result<String, AssetError> {
            field(k)?
                .as_str()
                .map(str::to_owned)
                .ok_or_else(|| manifest_error(path, &id, k, "expected a string"))
        };
        let format = string("format")?;
        if !["gltf", "glb", "obj"].contains(&format.as_str()) {
            return Err(manifest_error(path, &id, "format", format!("{format:?}; allowed: gltf, glb, obj")));
        }
        let up = string("up_axis")?;
        let up_axis = match up.as_str() {
            "y" => 'y',
            "z" => 'z',
            other => return Err(manifest_error(path, &id, "up_axis", format!("{other:?}; allowed: y, z"))),
        };
        let scale_to_m = match field("scale_to_m")?.as_f64() {
            Some(s) if s.is_finite() && s > 0.0 => s,
            _ => {
                return Err(manifest_error(
                    path,
                    &id,
                    "scale_to_m",
                    format!("expected a positive number, found {}", field("scale_to_m")?),
                ));
            }
        };
        let approx_size_m = match e.get("approx_size_m") {
            Some(Value::Array(a))
                if a.len() == 3 && a.iter().all(|v| v.as_f64().is_some_and(|x| x > 0.0)) =>
            {
                Some([0, 1, 2].map(|k| a[k].as_f64().unwrap_or(0.0)))
            }
            None => None,
            Some(other) => {
                return Err(manifest_error(
                    path,
                    &id,
                    "approx_size_m",
                    format!("expected 3 positive numbers, found {other}"),
                ));
            }
        };
        let symmetry = match e.get("symmetry").and_then(Value::as_str) {
            Some(s) => parse_symmetry(s, up_axis).map_err(|p| manifest_error(path, &id, "symmetry", p))?,
            None => SymLabel::NONE,
        };
        let category = string("category")?;
        let file = dir.join(string("path")?);
        let split = match e.get("split") {
            None => None,
            Some(Value::String(v)) if v == "train" => Some(Split::Train),
            Some(Value::String(v)) if v == "zero_shot" => Some(Split::ZeroShot),
            Some(other) => {
                return Err(manifest_error(
                    path,
                    &id,
                    "split",
                    format!("{other}; allowed: \"train\", \"zero_shot\""),
                ));
            }
        };
        let texture = match e.get("texture") {
            None => None,
            Some(Value::String(t)) => Some(dir.join(t)),
            Some(other) => {
                return Err(manifest_error(
                    path,
                    &id,
                    "texture",
                    format!("expected a path string, found {other}"),
                ));
            }
        };
        if let Some(split) = split
            && let Some((other, _)) = explicit.iter().find(|(c, s)| *c == category && *s != split)
        {
            return Err(manifest_error(
                path,
                &id,
                "split",
                format!("{split:?} for category {other:?}, which an earlier entry puts in the other split"),
            ));
        }
        if let Some(split) = split {
            explicit.push((category.clone(), split));
        }
        out.push(AssetEntry {
            id: id.clone(),
            category,
            path: file,
            format,
            up_axis,
            scale_to_m,
            approx_size_m,
            symmetry,
            split: split.unwrap_or(Split::ZeroShot),
            texture,
        });
        named.push(split.is_some());
    }
    // An entry without `split` takes its category's (the pack's P… entries predate the field).
    for (entry, named) in out.iter_mut().zip(named) {
        if !named && let Some((_, s)) = explicit.iter().find(|(c, _)| *c == entry.category) {
            entry.split = *s;
        }
    }
    Ok(out)
}

/// Loads one entry's mesh in file axes.
pub fn load_entry(entry: &AssetEntry) -> Result<LoadedMesh, AssetError> {
    match entry.format.as_str() {
        "gltf" | "glb" => load_gltf(&entry.path, entry.scale_to_m),
        "obj" => load_obj(&entry.path, entry.scale_to_m),
        other => Err(AssetError::Format { path: entry.path.clone(), format: other.to_owned() }),
    }
}

/// Largest side (m) of an asset that is placed in scenes as a graspable object; larger ones (shelves,
/// stools, bins) are loadable but not drawn into scenes.
pub const MAX_OBJECT_SIDE_M: f32 = 0.35;

/// Categories whose shape is concave enough to need a convex decomposition as a collider.
const CONCAVE: &[&str] = &["bowl", "mug", "tote_bin", "tray", "shape_sorter", "plate"];

/// The domain an asset category is most at home in (a category that a procedural one shares takes
/// the procedural domain in the catalog).
fn asset_domain(category: &str) -> Domain {
    match category {
        "soda_can" | "milk_carton" | "bread_loaf" | "bread_slice" | "bell_pepper" | "cereal_box"
        | "food_can" | "fruit" | "mushroom" | "condiment_bottle" | "product_box" | "snack_bag"
        | "spray_can" | "cleaning_bottle" | "toilet_roll" | "shopping_bag" | "medicine_bottle"
        | "takeaway_box" | "pizza" => Domain::Supermarket,
        "tote_bin" | "tray" | "traffic_cone" | "domino" | "cardboard_box" | "storage_bin" | "bucket"
        | "waste_bin" | "crate" | "tube" => Domain::Logistics,
        _ => Domain::Household,
    }
}

/// Loads a manifest into scene-ready models (object frame, y up, bbox-centred). Grippers and objects
/// larger than [`MAX_OBJECT_SIDE_M`] are left out; every entry must still load.
pub fn load_manifest(path: &Path) -> Result<(Vec<ObjectModel>, Vec<String>), AssetError> {
    let mut models = Vec::new();
    let mut warnings = Vec::new();
    for entry in read_manifest(path)? {
        let loaded = load_entry(&entry)?;
        warnings.extend(loaded.warnings.iter().map(|w| format!("{}: {w}", entry.id)));
        if entry.category == "gripper" {
            continue;
        }
        let mut mesh = loaded.mesh;
        if entry.up_axis == 'z' {
            for p in &mut mesh.positions_m {
                *p = [p[0], p[2], -p[1]];
            }
            mesh.compute_normals();
        }
        mesh.center_on_bounds();
        let size_m = mesh.size_m();
        if size_m.iter().any(|&s| s > MAX_OBJECT_SIDE_M) {
            continue;
        }
        let mut material = loaded.material;
        material.density_kg_m3 = 500.0;
        if material.base_color_texture.is_none()
            && let Some(t) = &entry.texture
        {
            if t.is_file() {
                material.base_color_texture = Some(t.clone());
            } else {
                warnings.push(format!(
                    "{}: texture {} does not exist: using the base colour",
                    entry.id,
                    t.display()
                ));
            }
        }
        models.push(ObjectModel {
            model_id: entry.id.clone(),
            category: entry.category.clone(),
            domain: asset_domain(&entry.category),
            split: entry.split,
            symmetry: entry.symmetry,
            decompose: CONCAVE.contains(&entry.category.as_str()),
            mesh,
            parts: Vec::new(),
            size_m,
            material,
            source: ModelSource::Asset { id: entry.id.clone(), path: entry.path.display().to_string() },
        });
    }
    Ok((models, warnings))
}

/// The encoded bytes (PNG or JPEG) of the first base-colour image of a glTF/GLB file: from the GLB
/// blob, a data: URI or a file next to it. For the renderer, which does not read glTF itself.
pub fn gltf_base_color_image(path: &Path) -> Result<Vec<u8>, AssetError> {
    let bytes = std::fs::read(path).map_err(io(path))?;
    let gltf = gltf::Gltf::from_slice(&bytes)
        .map_err(|e| AssetError::Gltf { path: path.to_owned(), message: e.to_string() })?;
    let image = gltf
        .materials()
        .find_map(|m| m.pbr_metallic_roughness().base_color_texture())
        .map(|info| info.texture().source())
        .ok_or_else(|| AssetError::Gltf {
            path: path.to_owned(),
            message: "no base-colour texture".into(),
        })?;
    let dir = path.parent().unwrap_or(Path::new("."));
    match image.source() {
        gltf::image::Source::View { view, .. } => {
            let missing = || AssetError::Gltf {
                path: path.to_owned(),
                message: "image buffer view out of range".into(),
            };
            let data = match view.buffer().source() {
                gltf::buffer::Source::Bin => gltf.blob.clone().ok_or_else(missing)?,
                gltf::buffer::Source::Uri(uri) => {
                    read_uri(path, dir, uri).map_err(|problem| AssetError::Buffer {
                        path: path.to_owned(),
                        index: view.buffer().index(),
                        uri: uri.chars().take(60).collect(),
                        problem,
                    })?
                }
            };
            data.get(view.offset()..view.offset() + view.length()).map(<[u8]>::to_vec).ok_or_else(missing)
        }
        gltf::image::Source::Uri { uri, .. } => read_uri(path, dir, uri)
            .map_err(|problem| AssetError::Gltf { path: path.to_owned(), message: problem }),
    }
}
