//! Dataset export and import end to end: an Omni6DPose export that the Omni6DPose toolkit (`cutoop`,
//! a real separate Python process) reads back consistently, and BOP19 results scored against the run
//! they were made on (perfect results score perfectly; bad rows are named).

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{fresh_dir, posebench, read_json, tempdir};
use nalgebra::{Matrix3, Matrix4, Quaternion, UnitQuaternion, Vector3};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn smoke_oracle(name: &str) -> PathBuf {
    let out = fresh_dir(name);
    // Ideal sensors: the degraded segmenter would miss objects, and these tests check the exports.
    let mut args = vec!["run", "suites/smoke.toml", "--predictor", "oracle", "--out", out.to_str().unwrap()];
    args.extend(common::IDEAL_SENSORS);
    let (code, stdout, stderr) = posebench(&args);
    assert_eq!(code, 0, "{stdout}{stderr}");
    out
}

fn export(run: &Path, format: &str, name: &str) -> PathBuf {
    let out = tempdir(name);
    let (code, stdout, stderr) =
        posebench(&["export", run.to_str().unwrap(), "--format", format, "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    out
}

fn nums(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

fn pose_from(q_wxyz: &Value, t: &Value) -> Matrix4<f64> {
    let q = nums(q_wxyz);
    let t = nums(t);
    let r = UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3])).to_rotation_matrix();
    let mut m = Matrix4::identity();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(r.matrix());
    m.fixed_view_mut::<3, 1>(0, 3).copy_from(&Vector3::new(t[0], t[1], t[2]));
    m
}

#[test]
fn the_omni6dpose_toolkit_reads_an_export_consistently() {
    let run = smoke_oracle("o6-run");
    let out = export(&run, "omni6dpose", "o6");
    let script = common::root().join("tests/fixtures/read_omni6dpose.py");
    let py = Command::new("python3").arg(&script).arg(&out).output().expect("python3 runs");
    assert!(
        py.status.success(),
        "cutoop could not read the export (scripts/test installs cutoop and opencv-python-headless<5):\n{}",
        String::from_utf8_lossy(&py.stderr)
    );
    let seen: Value = serde_json::from_slice(&py.stdout).unwrap();
    let frames = seen["frames"].as_array().unwrap();
    // One frame per camera view the run rendered (each view left a mask thumbnail).
    let views = std::fs::read_dir(run.join("scenes"))
        .unwrap()
        .flat_map(|d| std::fs::read_dir(d.unwrap().path()).unwrap())
        .filter(|f| f.as_ref().unwrap().file_name().to_string_lossy().ends_with("_mask_thumb.png"))
        .count();
    assert!(views >= 3, "3 smoke scenes, at least a view each");
    assert_eq!(frames.len(), views, "one frame per view");
    let mut checked = 0;
    for f in frames {
        let prefix = f["prefix"].as_str().unwrap();
        let (scene_dir, _) = prefix.split_once('/').unwrap();
        let scene = read_json(&run.join("scenes").join(scene_dir).join("scene.json"));
        let meta = read_json(&out.join(format!("{prefix}meta.json")));
        let world_from_camera = pose_from(&meta["camera"]["quaternion"], &meta["camera"]["translation"]);
        // The D435 colour intrinsics at 640×480 (`posebench_render::camera::Resolution`).
        assert_eq!(f["fx"].as_f64().unwrap(), 615.0);
        for o in f["objects"].as_array().unwrap() {
            // What cutoop decodes: the mask id selects pixels, the pose composes back to the scene's.
            assert!(o["mask_pixels"].as_u64().unwrap() > 0, "{o}");
            let inst = scene["objects"]
                .as_array()
                .unwrap()
                .iter()
                .find(|x| x["instance_id"].as_u64() == o["mask_id"].as_u64())
                .unwrap();
            assert_eq!(inst["model_id"], o["oid"]);
            assert_eq!(inst["category"], o["class_name"]);
            let c: Vec<Vec<f64>> = o["camera_from_object"].as_array().unwrap().iter().map(nums).collect();
            let camera_from_object = Matrix4::from_fn(|i, j| c[i][j]);
            let world = world_from_camera * camera_from_object;
            let r = Matrix3::from_fn(|i, j| inst["world_from_object"]["R"][i][j].as_f64().unwrap());
            let t = nums(&inst["world_from_object"]["t_m"]);
            assert!((world.fixed_view::<3, 3>(0, 0) - r).abs().max() < 1e-6, "rotation of {o}");
            for k in 0..3 {
                assert!((world[(k, 3)] - t[k]).abs() < 1e-6, "translation of {o}");
            }
            assert_eq!(nums(&o["bbox_side_len"]), nums(&inst["size_m"]));
            // Depth in metres: the median over the mask lies within the box's reach of its centre.
            if o["mask_pixels"].as_u64().unwrap() >= 100 {
                let z = o["median_depth_m"].as_f64().unwrap();
                let reach = nums(&inst["size_m"]).iter().cloned().fold(0.0, f64::max);
                assert!(
                    (z - camera_from_object[(2, 3)]).abs() < reach,
                    "depth {z} vs {}",
                    camera_from_object[(2, 3)]
                );
                checked += 1;
            }
        }
    }
    assert!(checked >= 20, "only {checked} objects checked");
    // Symmetry labels come through obj_meta.json: cans are symmetric about y.
    let can = seen["symmetry"].as_object().unwrap().iter().find(|(k, _)| k.starts_with("can#"));
    if let Some((_, label)) = can {
        assert_eq!(label["y"], "any");
    }
    assert!(seen["symmetry"].as_object().unwrap().values().any(|l| l["y"] == "any"));
}

/// BOP19 rows and sizes from the BOP export's own ground truth, optionally perturbed.
fn results_from_gt(bop: &Path, shift_mm: f64) -> (String, Value) {
    let info = read_json(&bop.join("models/models_info.json"));
    let mut csv = String::from("scene_id,im_id,obj_id,score,R,t,time\n");
    let mut sizes = serde_json::Map::new();
    let mut scenes: Vec<PathBuf> =
        std::fs::read_dir(bop.join("test")).unwrap().map(|e| e.unwrap().path()).collect();
    scenes.sort();
    for dir in scenes {
        let sid: u64 = dir.file_name().unwrap().to_str().unwrap().parse().unwrap();
        let gt = read_json(&dir.join("scene_gt.json"));
        for (im, list) in gt.as_object().unwrap() {
            for g in list.as_array().unwrap() {
                let r: Vec<String> = nums(&g["cam_R_m2c"]).iter().map(|x| format!("{x:.9}")).collect();
                let t = nums(&g["cam_t_m2c"]);
                let obj = g["obj_id"].as_u64().unwrap();
                csv.push_str(&format!(
                    "{sid},{im},{obj},1.0,{},{} {} {},0.01\n",
                    r.join(" "),
                    t[0] + shift_mm,
                    t[1],
                    t[2]
                ));
                let m = &info[obj.to_string()];
                let s = [
                    m["size_x"].as_f64().unwrap(),
                    m["size_y"].as_f64().unwrap(),
                    m["size_z"].as_f64().unwrap(),
                ];
                sizes
                    .entry(format!("{sid}/{im}/{obj}"))
                    .or_insert_with(|| Value::Array(Vec::new()))
                    .as_array_mut()
                    .unwrap()
                    .push(serde_json::json!([s[0] / 1000.0, s[1] / 1000.0, s[2] / 1000.0]));
            }
        }
    }
    (csv, Value::Object(sizes))
}

#[test]
fn bop_results_of_the_ground_truth_score_perfectly_and_bad_rows_are_named() {
    let run = smoke_oracle("bopres-run");
    let bop = export(&run, "bop", "bopres");
    let dir = tempdir("bopres-files");
    let score = |csv: &str, sizes: &Value, name: &str| {
        let (c, s) = (dir.join(format!("{name}.csv")), dir.join(format!("{name}.json")));
        std::fs::write(&c, csv).unwrap();
        std::fs::write(&s, serde_json::to_vec(sizes).unwrap()).unwrap();
        let out = dir.join(format!("{name}-metrics.json"));
        let r = posebench(&[
            "score",
            "--bop-results",
            c.to_str().unwrap(),
            "--sizes",
            s.to_str().unwrap(),
            run.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        (r, out, c, s)
    };
    let (csv, sizes) = results_from_gt(&bop, 0.0);
    let ((code, stdout, stderr), out, _, _) = score(&csv, &sizes, "perfect");
    assert_eq!(code, 0, "{stdout}{stderr}");
    let m = read_json(&out)["summary"].clone();
    let run_m = read_json(&run.join("metrics.json"))["summary"].clone();
    assert_eq!(m["n_objects"], run_m["n_objects"], "every evaluated instance is matched");
    assert_eq!(m["n_missing"], 0);
    for k in ["AUC_IoU50", "AUC_IoU75", "VUS_5d2cm"] {
        assert!((m[k].as_f64().unwrap() - run_m[k].as_f64().unwrap()).abs() < 1e-3, "{k}: {m} vs {run_m}");
    }
    assert!(m["sht_mean"].as_f64().unwrap() < 1e-3);

    // 3 cm off along x: Sht ≈ 3 cm for every object.
    let (csv, sizes) = results_from_gt(&bop, 30.0);
    let ((code, _, stderr), out, _, _) = score(&csv, &sizes, "shifted");
    assert_eq!(code, 0, "{stderr}");
    let sht = read_json(&out)["summary"]["sht_mean"].as_f64().unwrap();
    assert!((sht - 3.0).abs() < 0.05, "{sht}");

    // A malformed rotation: exit 2, naming the file, the line and the field.
    let mut lines: Vec<String> = results_from_gt(&bop, 0.0).0.lines().map(String::from).collect();
    let mut cols: Vec<String> = lines[3].split(',').map(String::from).collect();
    cols[4] = "1 0 0 0 1 0 0 0 2".into();
    lines[3] = cols.join(",");
    let ((code, _, stderr), _, c, _) = score(&(lines.join("\n") + "\n"), &sizes, "bad-r");
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains(&c.display().to_string()) && stderr.contains("line 4") && stderr.contains("`R`"),
        "{stderr}"
    );
    // A row without a size: the sidecar and the key are named.
    let ((code, _, stderr), _, _, s) = score(&csv, &serde_json::json!({}), "no-sizes");
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains(&s.display().to_string()) && stderr.contains("missing"), "{stderr}");
}
