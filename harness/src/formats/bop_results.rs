//! Scoring BOP19-format results against a run (`posebench score --bop-results RESULTS.csv --sizes
//! SIZES.json RUN_DIR`): for models evaluated elsewhere on a `posebench export --format bop` dataset.
//!
//! - `RESULTS.csv` is the BOP19 format (bop_toolkit `docs/bop_challenge_2019.md`): a header
//!   `scene_id,im_id,obj_id,score,R,t,time`, then one row per estimate; `R` is 9 numbers (row-major
//!   `cam_R_m2c`) and `t` 3 numbers (`cam_t_m2c`, **millimetres**), each separated by spaces; `time`
//!   is seconds per image (−1 when unknown). `scene_id` and `im_id` are the export's folder and image
//!   numbers, `obj_id` the export's model id (`obj_ids.json`).
//! - `SIZES.json` is the sidecar BOP lacks: the full box side lengths of each estimate, in
//!   **metres**, keyed `"scene_id/im_id/obj_id"`, one `[x, y, z]` per row of that key in file order:
//!   `{"0/0/3": [[0.066, 0.122, 0.066]], "0/1/3": [[0.065, 0.12, 0.066], [0.07, 0.1, 0.07]]}`.
//!
//! Matching: per image and model, estimates by descending score each take the nearest (centre
//! distance) unmatched instance of that model in the scene; the instances evaluated in that view of
//! the run (`objects.json`) are scored, and one left without an estimate is a missing prediction.
//! Then the run's own metrics.

use crate::formats::input::{InputError, read_json};
use crate::run::combine;
use crate::run::result::{ObjectResult, RunResult};
use nalgebra::{Matrix3, Vector3};
use posebench_core::{OrientedBox, Pose, Scene, check_rotation};
use posebench_metrics::{RotErrorKind, instance_errors};
use std::collections::BTreeMap;
use std::path::Path;

/// One row of a BOP19 results file, with its size from the sidecar.
#[derive(Clone, Debug, PartialEq)]
pub struct BopEstimate {
    /// 1-based line in the CSV.
    pub line: usize,
    /// Export scene number.
    pub scene_id: u64,
    /// Export image number (the view index).
    pub im_id: u64,
    /// Export model id.
    pub obj_id: u32,
    /// Confidence.
    pub score: f64,
    /// The estimate (metres).
    pub camera_from_object: Pose,
    /// Box side lengths, m.
    pub size_m: Vector3<f64>,
    /// Seconds for the image (−1 when unknown).
    pub time_s: f64,
}

fn field_err(path: &Path, line: usize, field: &str, problem: String) -> InputError {
    InputError::Field { path: path.to_owned(), record: format!("line {line}"), field: field.into(), problem }
}

/// Reads and validates a BOP19 results file and its size sidecar; every error names the file, the line
/// (or key) and the field.
pub fn load_bop_results(csv: &Path, sizes: &Path) -> Result<Vec<BopEstimate>, InputError> {
    let text =
        std::fs::read_to_string(csv).map_err(|source| InputError::Io { path: csv.to_owned(), source })?;
    let sizes_json = read_json(sizes)?;
    let Some(size_map) = sizes_json.as_object() else {
        return Err(InputError::Field {
            path: sizes.to_owned(),
            record: "top level".into(),
            field: "".into(),
            problem: "expected an object keyed \"scene_id/im_id/obj_id\"".into(),
        });
    };
    let mut used: BTreeMap<String, usize> = BTreeMap::new();
    let mut out = Vec::new();
    let mut lines = text.lines().enumerate();
    let header: Vec<&str> =
        lines.next().map(|(_, l)| l.split(',').map(str::trim).collect()).unwrap_or_default();
    let expected = ["scene_id", "im_id", "obj_id", "score", "R", "t", "time"];
    if header != expected {
        return Err(field_err(csv, 1, "header", format!("{header:?}: expected {}", expected.join(","))));
    }
    for (i, l) in lines {
        let line = i + 1;
        if l.trim().is_empty() {
            continue;
        }
        let cols: Vec<&str> = l.split(',').map(str::trim).collect();
        if cols.len() != 7 {
            return Err(field_err(csv, line, "row", format!("{} columns, expected 7: {l:?}", cols.len())));
        }
        let int = |k: usize| -> Result<u64, InputError> {
            cols[k].parse::<u64>().map_err(|_| {
                field_err(csv, line, expected[k], format!("{:?} is not a non-negative integer", cols[k]))
            })
        };
        let nums = |k: usize, n: usize| -> Result<Vec<f64>, InputError> {
            let v: Result<Vec<f64>, _> = cols[k].split_whitespace().map(str::parse::<f64>).collect();
            match v {
                Ok(v) if v.len() == n && v.iter().all(|x| x.is_finite()) => Ok(v),
                _ => Err(field_err(
                    csv,
                    line,
                    expected[k],
                    format!("{:?}: expected {n} finite numbers separated by spaces", cols[k]),
                )),
            }
        };
        let (scene_id, im_id) = (int(0)?, int(1)?);
        let obj_id = u32::try_from(int(2)?)
            .map_err(|_| field_err(csv, line, "obj_id", format!("{} is too large", cols[2])))?;
        let score = nums(3, 1)?[0];
        let r = nums(4, 9)?;
        let t = nums(5, 3)?;
        let time_s = nums(6, 1)?[0];
        let m = Matrix3::from_row_slice(&r);
        let rotation =
            check_rotation(&m).map_err(|e| field_err(csv, line, "R", format!("{:?}: {e}", cols[4])))?;
        let key = format!("{scene_id}/{im_id}/{obj_id}");
        let k = used.entry(key.clone()).or_default();
        let size =
            size_map.get(&key).and_then(|v| v.as_array()).and_then(|a| a.get(*k)).ok_or_else(|| {
                InputError::Field {
                    path: sizes.to_owned(),
                    record: format!("key {key:?}"),
                    field: format!("[{k}]"),
                    problem: format!("missing: {} has a row for it at line {line}", csv.display()),
                }
            })?;
        let s: Option<Vec<f64>> = size.as_array().map(|a| a.iter().filter_map(|x| x.as_f64()).collect());
        let s = match s {
            Some(s) if s.len() == 3 && s.iter().all(|x| x.is_finite() && *x > 0.0) => s,
            _ => {
                return Err(InputError::Field {
                    path: sizes.to_owned(),
                    record: format!("key {key:?}"),
                    field: format!("[{k}]"),
                    problem: format!("{size}: expected [x, y, z], three positive sizes in metres"),
                });
            }
        };
        *k += 1;
        out.push(BopEstimate {
            line,
            scene_id,
            im_id,
            obj_id,
            score,
            camera_from_object: Pose::new(rotation, Vector3::new(t[0], t[1], t[2]) / 1000.0),
            size_m: Vector3::new(s[0], s[1], s[2]),
            time_s,
        });
    }
    Ok(out)
}

/// Matches estimates to the run's evaluated instances and scores them, as a [`RunResult`] for the
/// run's own `metrics_json`. `evaluated` is the run's `objects.json`; estimates naming a scene, image
/// or model the export does not have are an error naming the line.
pub fn score_bop_results(
    csv: &Path,
    estimates: &[BopEstimate],
    scenes: &[Scene],
    evaluated: &[ObjectResult],
) -> Result<RunResult, InputError> {
    let obj_ids = crate::formats::export::bop_obj_ids(scenes);
    let model_of: BTreeMap<u32, &str> = obj_ids.iter().map(|(m, id)| (*id, m.as_str())).collect();
    let views: Vec<Vec<posebench_render::views::CameraView>> =
        scenes.iter().map(posebench_render::views::views_for).collect();
    for e in estimates {
        let bad = |field: &str, what: String| Err(field_err(csv, e.line, field, what));
        if e.scene_id as usize >= scenes.len() {
            return bad("scene_id", format!("{}: the run has scenes 0..{}", e.scene_id, scenes.len()));
        }
        if e.im_id as usize >= views[e.scene_id as usize].len() {
            return bad(
                "im_id",
                format!(
                    "{}: scene {} has images 0..{}",
                    e.im_id,
                    e.scene_id,
                    views[e.scene_id as usize].len()
                ),
            );
        }
        if !model_of.contains_key(&e.obj_id) {
            return bad("obj_id", format!("{}: the export has models 1..={}", e.obj_id, obj_ids.len()));
        }
    }
    let mut rows = Vec::new();
    let mut seconds = BTreeMap::<(u64, u64), f64>::new();
    for (si, scene) in scenes.iter().enumerate() {
        for (vi, view) in views[si].iter().enumerate() {
            let camera_from_world = view.world_from_camera.inverse();
            let gts: Vec<&ObjectResult> =
                evaluated.iter().filter(|r| r.scene_id == scene.scene_id && r.view_index == vi).collect();
            let mut mine: Vec<&BopEstimate> =
                estimates.iter().filter(|e| e.scene_id as usize == si && e.im_id as usize == vi).collect();
            if let Some(e) = mine.iter().find(|e| e.time_s >= 0.0) {
                seconds.insert((si as u64, vi as u64), e.time_s);
            }
            mine.sort_by(|a, b| b.score.total_cmp(&a.score).then(a.line.cmp(&b.line)));
            let mut taken: BTreeMap<u32, &BopEstimate> = BTreeMap::new();
            for e in mine {
                let model = model_of[&e.obj_id];
                // Every instance of the model in the scene competes (not only the evaluated ones), so
                // an estimate of a hidden object cannot take a visible one's place.
                let nearest = scene
                    .objects
                    .iter()
                    .filter(|o| o.model_id == model && !taken.contains_key(&o.instance_id))
                    .map(|o| {
                        let t = camera_from_world.compose(&o.world_from_object).translation_m;
                        ((t - e.camera_from_object.translation_m).norm(), o.instance_id)
                    })
                    .min_by(|a, b| a.0.total_cmp(&b.0));
                if let Some((_, id)) = nearest {
                    taken.insert(id, e);
                }
            }
            for r in gts {
                let Some(o) = scene.objects.iter().find(|o| o.instance_id == r.instance_id) else { continue };
                let gt =
                    OrientedBox { pose: camera_from_world.compose(&o.world_from_object), size_m: o.size_m };
                let mut row = r.clone();
                match taken.get(&r.instance_id) {
                    Some(e) => {
                        let pred = OrientedBox { pose: e.camera_from_object, size_m: e.size_m };
                        let err = instance_errors(&gt, &pred, o.symmetry, RotErrorKind::Benchmark);
                        row.rot_err_deg = Some(err.rot_err_deg);
                        row.trans_err_cm = Some(err.trans_err_cm);
                        row.iou = Some(err.iou);
                        row.failure = None;
                    }
                    None => {
                        row.rot_err_deg = None;
                        row.trans_err_cm = None;
                        row.iou = None;
                        row.failure = Some("no estimate in the BOP results".into());
                    }
                }
                rows.push(row);
            }
        }
    }
    let n = rows.len();
    let per_scene = crate::run::result::SceneResult {
        n_queries: n,
        predict_ms: seconds.values().sum::<f64>() * 1e3,
        objects: rows,
        ..crate::run::result::SceneResult::new("bop-results", 0)
    };
    let mut result = combine(vec![per_scene], "none (scored from files)".into());
    result.scene_ids = scenes.iter().map(|s| s.scene_id.clone()).collect();
    Ok(result)
}
