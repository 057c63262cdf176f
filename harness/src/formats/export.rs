//! Dataset export of a run for external tools: the BOP layout (`posebench export RUN_DIR --format bop`)
//! and the Omni6DPose layout (`--format omni6dpose`, see [`export_omni6dpose`]).
//!
//! BOP conventions (bop_toolkit `docs/bop_datasets_format.md`): millimetres; rotations row-major;
//! `scene_camera.json` (`cam_K`, `depth_scale` = 1.0, `cam_R_w2c`, `cam_t_w2c`), `scene_gt.json`
//! (`cam_R_m2c`, `cam_t_m2c`, `obj_id`), `scene_gt_info.json` (`bbox_obj`, `bbox_visib`,
//! `px_count_all`, `px_count_valid`, `px_count_visib`, `visib_fract`); images `rgb/`, `depth/` (16-bit
//! mm), `mask/` (amodal) and `mask_visib/`; models as PLY in mm with `models_info.json` (diameter,
//! extents, `symmetries_discrete`, `symmetries_continuous`). Scenes are re-rendered from their files
//! (deterministic), so a run folder need not keep images.

use crate::images::{depth_to_mm, write_atomic, write_exr_f32, write_mask_png, write_rgb_png, write_u16_png};
use crate::run::render::{SceneAssets, render_scene};
use nalgebra::{Matrix3, Vector3};
use posebench_core::{Pose, Scene, SymmetryGroup, TriMesh};
use posebench_metrics::add::ModelPoints;
use posebench_metrics::symmetry::group_elements;
use posebench_render::sensor::DepthModel;
use posebench_render::{RenderParams, Renderer};
use posebench_scenes::Catalog;
use serde_json::{Map, Value, json};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

fn mm(v: &Vector3<f64>) -> [f64; 3] {
    [v.x * 1000.0, v.y * 1000.0, v.z * 1000.0]
}

fn row_major(r: &Matrix3<f64>) -> [f64; 9] {
    [r[(0, 0)], r[(0, 1)], r[(0, 2)], r[(1, 0)], r[(1, 1)], r[(1, 2)], r[(2, 0)], r[(2, 1)], r[(2, 2)]]
}

/// An ASCII PLY of a mesh in millimetres, with normals.
pub fn ply_mm(mesh: &TriMesh) -> String {
    let mut s = String::new();
    let with_normals = mesh.normals.len() == mesh.positions_m.len();
    let _ = writeln!(
        s,
        "ply\nformat ascii 1.0\ncomment posebench export (mm)\nelement vertex {}",
        mesh.positions_m.len()
    );
    s.push_str("property float x\nproperty float y\nproperty float z\n");
    if with_normals {
        s.push_str("property float nx\nproperty float ny\nproperty float nz\n");
    }
    let _ = writeln!(
        s,
        "element face {}\nproperty list uchar int vertex_indices\nend_header",
        mesh.triangles.len()
    );
    for (i, p) in mesh.positions_m.iter().enumerate() {
        let _ = write!(s, "{} {} {}", p[0] * 1000.0, p[1] * 1000.0, p[2] * 1000.0);
        if with_normals {
            let n = mesh.normals[i];
            let _ = write!(s, " {} {} {}", n[0], n[1], n[2]);
        }
        s.push('\n');
    }
    for t in &mesh.triangles {
        let _ = writeln!(s, "3 {} {} {}", t[0], t[1], t[2]);
    }
    s
}

/// BOP symmetry entries of a group: discrete 4×4 row-major transforms (mm; identity left out) and
/// continuous axes through the origin (the object frame is bbox-centred).
pub fn bop_symmetries(group: SymmetryGroup) -> (Vec<[f64; 16]>, Vec<Value>) {
    let to16 = |r: &Matrix3<f64>| {
        let m = row_major(r);
        [m[0], m[1], m[2], 0.0, m[3], m[4], m[5], 0.0, m[6], m[7], m[8], 0.0, 0.0, 0.0, 0.0, 1.0]
    };
    let axis = |a: posebench_core::Axis| {
        let mut v = [0.0; 3];
        v[a.index()] = 1.0;
        json!({ "axis": v, "offset": [0.0, 0.0, 0.0] })
    };
    match group {
        SymmetryGroup::Cone(a) => (Vec::new(), vec![axis(a)]),
        SymmetryGroup::Cylinder(a) => {
            // The flip part: the 101st element of the cylinder list is the first flipped one.
            let flip = group_elements(group)[posebench_metrics::symmetry::CONTINUOUS_SPLIT];
            (vec![to16(&flip)], vec![axis(a)])
        }
        SymmetryGroup::Any => (
            Vec::new(),
            [posebench_core::Axis::X, posebench_core::Axis::Y, posebench_core::Axis::Z].map(axis).to_vec(),
        ),
        g => (group_elements(g).iter().skip(1).map(to16).collect(), Vec::new()),
    }
}

fn bbox(mask: impl Iterator<Item = bool>, w: usize) -> [i64; 4] {
    let (mut x0, mut y0, mut x1, mut y1) = (i64::MAX, i64::MAX, -1i64, -1i64);
    for (i, m) in mask.enumerate() {
        if m {
            let (x, y) = ((i % w) as i64, (i / w) as i64);
            x0 = x0.min(x);
            y0 = y0.min(y);
            x1 = x1.max(x);
            y1 = y1.max(y);
        }
    }
    if x1 < 0 { [-1, -1, 0, 0] } else { [x0, y0, x1 - x0 + 1, y1 - y0 + 1] }
}

/// BOP object ids: one per model, numbered from 1 in order of first appearance over the scenes (the
/// same numbering `--bop-results` scoring assumes).
pub fn bop_obj_ids(scenes: &[Scene]) -> BTreeMap<String, u32> {
    let mut ids = BTreeMap::new();
    for o in scenes.iter().flat_map(|s| &s.objects) {
        let next = ids.len() as u32 + 1;
        ids.entry(o.model_id.clone()).or_insert(next);
    }
    ids
}

/// Exports scenes in the BOP layout into `out` (`models/`, `test/<scene>/`). Returns the object-id map.
pub fn export_bop(
    scenes: &[Scene],
    catalog: &Catalog,
    renderer: &mut Renderer,
    out: &Path,
) -> anyhow::Result<BTreeMap<String, u32>> {
    let io = |p: &Path| {
        let p = p.to_owned();
        move |e: std::io::Error| anyhow::anyhow!("{}: cannot write: {e}", p.display())
    };
    let obj_ids = bop_obj_ids(scenes);
    let mut models_info = Map::new();
    let mut done = std::collections::BTreeSet::new();
    for scene in scenes {
        for o in &scene.objects {
            if !done.insert(o.model_id.clone()) {
                continue;
            }
            let id = obj_ids[&o.model_id];
            let model = catalog.model_by_id(&o.model_id).map_err(|e| anyhow::anyhow!("{e}"))?;
            let ply = out.join(format!("models/obj_{id:06}.ply"));
            write_atomic(&ply, ply_mm(&model.mesh).as_bytes()).map_err(io(&ply))?;
            let pts: Vec<Vector3<f64>> = model
                .mesh
                .positions_m
                .iter()
                .map(|p| Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])))
                .collect();
            let diameter_mm = ModelPoints::new(pts).map(|m| m.diameter_m() * 1000.0).unwrap_or(0.0);
            let (lo, _) = model.mesh.bounds().unwrap_or(([0.0; 3], [0.0; 3]));
            let size = model.mesh.size_m();
            let (discrete, continuous) = bop_symmetries(model.symmetry.group());
            let mut info = json!({
                "diameter": diameter_mm,
                "min_x": f64::from(lo[0]) * 1000.0, "min_y": f64::from(lo[1]) * 1000.0, "min_z": f64::from(lo[2]) * 1000.0,
                "size_x": f64::from(size[0]) * 1000.0, "size_y": f64::from(size[1]) * 1000.0, "size_z": f64::from(size[2]) * 1000.0,
            });
            if !discrete.is_empty() {
                info["symmetries_discrete"] = json!(discrete);
            }
            if !continuous.is_empty() {
                info["symmetries_continuous"] = json!(continuous);
            }
            models_info.insert(id.to_string(), info);
        }
    }
    let file = out.join("models/models_info.json");
    write_atomic(&file, &serde_json::to_vec_pretty(&models_info)?).map_err(io(&file))?;
    let ids: Map<String, Value> =
        obj_ids.iter().map(|(m, id)| (id.to_string(), json!({ "model_id": m }))).collect();
    let file = out.join("obj_ids.json");
    write_atomic(&file, &serde_json::to_vec_pretty(&ids)?).map_err(io(&file))?;

    for (si, scene) in scenes.iter().enumerate() {
        let dir = out.join(format!("test/{si:06}"));
        let assets = SceneAssets::resolve(scene, catalog).map_err(anyhow::Error::msg)?;
        let views = render_scene(renderer, scene, &assets, &RenderParams::default(), &DepthModel::Perfect)?;
        let (mut cams, mut gts, mut infos) = (Map::new(), Map::new(), Map::new());
        for (im, v) in views.iter().enumerate() {
            let (w, h) = (v.view.width, v.view.height);
            let name = format!("{im:06}");
            let p = dir.join(format!("rgb/{name}.png"));
            write_rgb_png(&p, w, h, &v.view.rgb_hxwx3).map_err(io(&p))?;
            let p = dir.join(format!("depth/{name}.png"));
            write_u16_png(&p, w, h, &depth_to_mm(&v.view.depth_hxw_m)).map_err(io(&p))?;
            let k = &v.camera.intrinsics;
            let camera_from_world: Pose = v.camera.world_from_camera.inverse();
            cams.insert(
                im.to_string(),
                json!({
                    "cam_K": [k.fx_px, 0.0, k.cx_px, 0.0, k.fy_px, k.cy_px, 0.0, 0.0, 1.0],
                    "depth_scale": 1.0,
                    "cam_R_w2c": row_major(camera_from_world.rotation.matrix()),
                    "cam_t_w2c": mm(&camera_from_world.translation_m),
                    "view": v.camera.name,
                }),
            );
            let (mut gt_list, mut info_list) = (Vec::new(), Vec::new());
            for (gi, o) in scene.objects.iter().enumerate() {
                let m2c = camera_from_world.compose(&o.world_from_object);
                gt_list.push(json!({
                    "cam_R_m2c": row_major(m2c.rotation.matrix()),
                    "cam_t_m2c": mm(&m2c.translation_m),
                    "obj_id": obj_ids[&o.model_id],
                }));
                let visible: Vec<bool> = v.view.instance_hxw.iter().map(|&i| i == o.instance_id).collect();
                let amodal = v
                    .view
                    .amodal
                    .get(&o.instance_id)
                    .map(|a| a.full_hxw(w, h))
                    .unwrap_or_else(|| vec![false; visible.len()]);
                let valid = amodal.iter().zip(&v.view.depth_hxw_m).filter(|(m, d)| **m && **d > 0.0).count();
                let (n_all, n_vis) =
                    (amodal.iter().filter(|&&x| x).count(), visible.iter().filter(|&&x| x).count());
                info_list.push(json!({
                    "bbox_obj": bbox(amodal.iter().copied(), w as usize),
                    "bbox_visib": bbox(visible.iter().copied(), w as usize),
                    "px_count_all": n_all,
                    "px_count_valid": valid,
                    "px_count_visib": n_vis,
                    "visib_fract": if n_all > 0 { n_vis as f64 / n_all as f64 } else { 0.0 },
                }));
                let p = dir.join(format!("mask/{name}_{gi:06}.png"));
                write_mask_png(&p, w, h, &amodal).map_err(io(&p))?;
                let p = dir.join(format!("mask_visib/{name}_{gi:06}.png"));
                write_mask_png(&p, w, h, &visible).map_err(io(&p))?;
            }
            gts.insert(im.to_string(), Value::Array(gt_list));
            infos.insert(im.to_string(), Value::Array(info_list));
        }
        for (file, value) in
            [("scene_camera.json", cams), ("scene_gt.json", gts), ("scene_gt_info.json", infos)]
        {
            let p = dir.join(file);
            write_atomic(&p, &serde_json::to_vec_pretty(&value)?).map_err(io(&p))?;
        }
    }
    Ok(obj_ids)
}

/// A file-name-safe form of a model id (`can#3` → `can_3`).
fn safe_name(id: &str) -> String {
    id.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' }).collect()
}

/// An OBJ of a mesh in metres (object frame), with normals.
fn obj_m(mesh: &TriMesh) -> String {
    let mut s = String::from("# posebench export (metres, object frame: bbox-centred)\n");
    for p in &mesh.positions_m {
        let _ = writeln!(s, "v {} {} {}", p[0], p[1], p[2]);
    }
    let with_normals = mesh.normals.len() == mesh.positions_m.len();
    if with_normals {
        for n in &mesh.normals {
            let _ = writeln!(s, "vn {} {} {}", n[0], n[1], n[2]);
        }
    }
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|i| i + 1);
        if with_normals {
            let _ = writeln!(s, "f {a}//{a} {b}//{b} {c}//{c}");
        } else {
            let _ = writeln!(s, "f {a} {b} {c}");
        }
    }
    s
}

/// The float a mask pixel of id `i` stores, so that cutoop's `uint8(value · 255)` (float32, truncated)
/// gives back exactly `i`.
pub fn mask_value(i: u32) -> f32 {
    let target = i as f32;
    let mut x = target / 255.0;
    while x * 255.0 < target {
        x = x.next_up();
    }
    x
}

fn quaternion_wxyz(r: &nalgebra::Rotation3<f64>) -> [f64; 4] {
    let q = nalgebra::UnitQuaternion::from_rotation_matrix(r);
    [q.w, q.i, q.j, q.k]
}

/// Exports scenes in the Omni6DPose layout (read by the `cutoop` toolkit) into `out`:
/// `obj_meta.json` (`ObjectMetaData`: class list, one instance per model with its symmetry label and
/// dimensions in metres), `models/<model>.obj` (metres, object frame), and per scene and view
/// `<scene>/<view:04>_color.png`, `_depth.exr` (z-depth in metres, 32-bit float, channel `Y`),
/// `_mask.exr` (instance id / 255, so cutoop's `load_mask` gives the `mask_id`; 0 = background) and
/// `_meta.json` (`ImageMetaData`: objects keyed `<mask_id>_<model>` with `quaternion_wxyz` and
/// `translation` of `camera_from_object` in metres, `bbox_side_len` in metres, `class_label`,
/// `is_valid` = visible ≥ 10 % and ≥ 100 px; the camera as `world_from_camera`, OpenCV frame, with
/// its intrinsics). Objects not visible in a view are left out of its meta file, as in Omni6DPose.
pub fn export_omni6dpose(
    scenes: &[Scene],
    catalog: &Catalog,
    renderer: &mut Renderer,
    out: &Path,
) -> anyhow::Result<usize> {
    let io = |p: &Path| {
        let p = p.to_owned();
        move |e: std::io::Error| anyhow::anyhow!("{}: cannot write: {e}", p.display())
    };
    // Class labels: 1-based, categories in sorted order.
    let classes: Vec<String> = scenes
        .iter()
        .flat_map(|s| s.objects.iter().map(|o| o.category.clone()))
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    let label = |c: &str| classes.iter().position(|x| x == c).map_or(0, |i| i + 1);
    let mut instances = Map::new();
    for o in scenes.iter().flat_map(|s| &s.objects) {
        if instances.contains_key(&o.model_id) {
            continue;
        }
        let model = catalog.model_by_id(&o.model_id).map_err(|e| anyhow::anyhow!("{e}"))?;
        let rel = format!("models/{}.obj", safe_name(&o.model_id));
        let p = out.join(&rel);
        write_atomic(&p, obj_m(&model.mesh).as_bytes()).map_err(io(&p))?;
        instances.insert(
            o.model_id.clone(),
            json!({
                "object_id": o.model_id,
                "source": "posebench",
                "name": o.model_id,
                "obj_path": rel,
                "tag": {
                    "datatype": match o.split { posebench_core::Split::Train => "train", _ => "test" },
                    "sceneChanger": false,
                    "symmetry": o.symmetry,
                    "materialOptions": [],
                    "upAxis": ["y"],
                },
                "class_label": label(&o.category),
                "class_name": o.category,
                "dimensions": [o.size_m.x, o.size_m.y, o.size_m.z],
            }),
        );
    }
    let class_list: Vec<Value> = classes
        .iter()
        .map(|c| {
            let ids: Vec<&String> =
                instances.iter().filter(|(_, v)| v["class_name"] == json!(c)).map(|(k, _)| k).collect();
            json!({ "name": c, "label": label(c), "instance_ids": ids, "stat": {} })
        })
        .collect();
    let p = out.join("obj_meta.json");
    write_atomic(
        &p,
        &serde_json::to_vec_pretty(&json!({ "class_list": class_list, "instance_dict": instances }))?,
    )
    .map_err(io(&p))?;

    let mut frames = 0;
    for scene in scenes {
        let dir = out.join(safe_name(&scene.scene_id));
        let assets = SceneAssets::resolve(scene, catalog).map_err(anyhow::Error::msg)?;
        let views = render_scene(renderer, scene, &assets, &RenderParams::default(), &DepthModel::Perfect)?;
        for (im, v) in views.iter().enumerate() {
            let (w, h) = (v.view.width, v.view.height);
            let prefix = dir.join(format!("{im:04}_"));
            let file = |suffix: &str| std::path::PathBuf::from(format!("{}{suffix}", prefix.display()));
            let p = file("color.png");
            write_rgb_png(&p, w, h, &v.view.rgb_hxwx3).map_err(io(&p))?;
            let p = file("depth.exr");
            write_exr_f32(&p, w, h, &v.view.depth_hxw_m).map_err(io(&p))?;
            let mask: Vec<f32> = v.view.instance_hxw.iter().map(|&i| mask_value(i)).collect();
            let p = file("mask.exr");
            write_exr_f32(&p, w, h, &mask).map_err(io(&p))?;
            let mut pixels = BTreeMap::<u32, usize>::new();
            for &i in &v.view.instance_hxw {
                *pixels.entry(i).or_default() += 1;
            }
            let camera_from_world = v.camera.world_from_camera.inverse();
            let mut objects = Map::new();
            for (k, o) in scene.objects.iter().enumerate() {
                let px = pixels.get(&o.instance_id).copied().unwrap_or(0);
                if px == 0 {
                    continue;
                }
                let vf = v.view.visib_fract.get(&o.instance_id).copied().unwrap_or(0.0);
                let c = camera_from_world.compose(&o.world_from_object);
                let t = c.translation_m;
                let wt = o.world_from_object.translation_m;
                objects.insert(
                    format!("{}_{}", o.instance_id, safe_name(&o.model_id)),
                    json!({
                        "meta": {
                            "oid": o.model_id,
                            "class_name": o.category,
                            "class_label": label(&o.category),
                            "instance_path": format!("models/{}.obj", safe_name(&o.model_id)),
                            "scale": [1.0, 1.0, 1.0],
                            "is_background": false,
                            "bbox_side_len": [o.size_m.x, o.size_m.y, o.size_m.z],
                        },
                        "quaternion_wxyz": quaternion_wxyz(&c.rotation),
                        "translation": [t.x, t.y, t.z],
                        "is_valid": vf >= crate::run::observe::MIN_VISIB_FRACT && px >= crate::run::observe::MIN_VISIBLE_PIXELS,
                        "id": k + 1,
                        "material": [],
                        "world_quaternion_wxyz": quaternion_wxyz(&o.world_from_object.rotation),
                        "world_translation": [wt.x, wt.y, wt.z],
                    }),
                );
            }
            let k = &v.camera.intrinsics;
            let cam_t = v.camera.world_from_camera.translation_m;
            let meta = json!({
                "objects": objects,
                "camera": {
                    "quaternion": quaternion_wxyz(&v.camera.world_from_camera.rotation),
                    "translation": [cam_t.x, cam_t.y, cam_t.z],
                    "intrinsics": { "fx": k.fx_px, "fy": k.fy_px, "cx": k.cx_px, "cy": k.cy_px, "width": k.width_px, "height": k.height_px },
                    "scene_obj_path": "",
                    "background_image_path": "",
                    "background_depth_path": "",
                    "distances": [],
                    "kind": format!("posebench:{}", v.camera.name),
                },
                "scene_dataset": format!("posebench:{}", scene.scene_id),
                "env_param": {},
                "face_up": true,
                "concentrated": false,
                "comments": "camera = world_from_camera (OpenCV frame); object poses = camera_from_object; metres",
                "runtime_seed": scene.seed,
                "baseline_dis": 0,
                "emitter_dist_l": 0,
            });
            let p = file("meta.json");
            write_atomic(&p, &serde_json::to_vec_pretty(&meta)?).map_err(io(&p))?;
            frames += 1;
        }
    }
    Ok(frames)
}

/// A run folder's suite (re-resolved from `manifest.json`) and its settled scenes, in suite order
/// (failed scenes have no file and are skipped).
pub fn load_run_scenes(run_dir: &Path) -> anyhow::Result<(crate::plan::suite::SuitePlan, Vec<Scene>)> {
    use anyhow::Context;
    let manifest_path = run_dir.join("manifest.json");
    let manifest: serde_json::Value = serde_json::from_slice(
        &std::fs::read(&manifest_path)
            .with_context(|| format!("{}: cannot read (is this a run folder?)", manifest_path.display()))?,
    )
    .with_context(|| format!("{}: malformed JSON", manifest_path.display()))?;
    let suite = manifest["suite_path"]
        .as_str()
        .map(std::path::PathBuf::from)
        .ok_or_else(|| anyhow::anyhow!("{}: field `suite_path` missing", manifest_path.display()))?;
    let plan = crate::plan::suite::resolve_suite(&suite)?;
    let mut scenes = Vec::new();
    for spec in &plan.scenes {
        let p = run_dir.join("scenes").join(&spec.scene_id).join("scene.json");
        if !p.is_file() {
            continue; // a failed scene has no file
        }
        let scene: Scene = serde_json::from_slice(
            &std::fs::read(&p).with_context(|| format!("{}: cannot read", p.display()))?,
        )
        .with_context(|| format!("{}: not a scene file", p.display()))?;
        scenes.push(scene);
    }
    Ok((plan, scenes))
}
