//! Dataset export of a run for external tools: the BOP layout (`posebench export RUN_DIR --format bop`).
//!
//! BOP conventions (bop_toolkit `docs/bop_datasets_format.md`): millimetres; rotations row-major;
//! `scene_camera.json` (`cam_K`, `depth_scale` = 1.0, `cam_R_w2c`, `cam_t_w2c`), `scene_gt.json`
//! (`cam_R_m2c`, `cam_t_m2c`, `obj_id`), `scene_gt_info.json` (`bbox_obj`, `bbox_visib`,
//! `px_count_all`, `px_count_valid`, `px_count_visib`, `visib_fract`); images `rgb/`, `depth/` (16-bit
//! mm), `mask/` (amodal) and `mask_visib/`; models as PLY in mm with `models_info.json` (diameter,
//! extents, `symmetries_discrete`, `symmetries_continuous`). Scenes are re-rendered from their files
//! (deterministic), so a run folder need not keep images.

use crate::images::{depth_to_mm, write_atomic, write_mask_png, write_rgb_png, write_u16_png};
use crate::render_scene::{SceneAssets, render_scene};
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
    // Object ids: one per model, in order of first appearance.
    let mut obj_ids: BTreeMap<String, u32> = BTreeMap::new();
    let mut models_info = Map::new();
    for scene in scenes {
        for o in &scene.objects {
            if obj_ids.contains_key(&o.model_id) {
                continue;
            }
            let id = obj_ids.len() as u32 + 1;
            obj_ids.insert(o.model_id.clone(), id);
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
                    .map(|a| a.mask_hxw.clone())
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
