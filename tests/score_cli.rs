//! End-to-end tests of `posebench score`: the real binary, real files, exit codes, and that bad
//! input names the file, the case and the field, and writes nothing.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{posebench, shared, tempdir};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

fn vectors(name: &str) -> PathBuf {
    shared().join("metrics/vectors/public").join(name)
}

fn read(path: &Path) -> Value {
    common::read_json(path)
}

fn close(a: &Value, b: &Value, tol: f64) -> bool {
    match (a, b) {
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(p, q)| close(p, q, tol))
        }
        (Value::Null, Value::Null) => true,
        _ => match (a.as_f64(), b.as_f64()) {
            (Some(x), Some(y)) => (x - y).abs() <= tol,
            _ => false,
        },
    }
}

#[test]
fn score_reproduces_the_benchmark_summary_with_exact_keys() {
    let dir = tempdir("summary");
    let out = dir.join("scores.json");
    let cases = vectors("omni6dpose_cases.json");
    let (code, stdout, stderr) =
        posebench(&["score", cases.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    // The headline table in the paper's order, ×100.
    let header = stdout.lines().next().expect("table");
    let cols: Vec<&str> = header.split('|').map(str::trim).filter(|s| !s.is_empty()).collect();
    assert_eq!(cols, ["AUC@25", "AUC@50", "AUC@75", "VUS@5°2cm", "VUS@5°5cm", "Deg", "Sht"]);
    assert!(stdout.contains("47.75") && stdout.contains("27.80") && stdout.contains("15.97"), "{stdout}");

    let got = read(&out);
    let want = read(&vectors("omni6dpose_aggregate.json"));
    let want = &want["omni6dpose"]["benchmark"]["summary"];
    let mut got_keys: Vec<_> = got["summary"].as_object().unwrap().keys().cloned().collect();
    let mut want_keys: Vec<_> = want.as_object().unwrap().keys().cloned().collect();
    got_keys.sort();
    want_keys.sort();
    assert_eq!(got_keys, want_keys);
    for k in want_keys {
        let tol = if k == "deg_mean" { 1e-7 } else { 1e-9 };
        assert!(close(&got["summary"][&k], &want[&k], tol), "{k}: {} vs {}", got["summary"][&k], want[&k]);
    }
    assert_eq!(got["n_missing"], 0);
}

#[test]
fn score_nocs_reproduces_the_original_summary() {
    let dir = tempdir("nocs");
    let out = dir.join("nocs.json");
    let file = vectors("nocs_map.json");
    let (code, stdout, stderr) =
        posebench(&["score", "--nocs", file.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("original NOCS IoU"));
    let got = read(&out);
    let want = read(&file);
    let want = want["aggregate_original"]["summary"].as_object().unwrap().clone();
    assert_eq!(got["summary"].as_object().unwrap().len(), want.len());
    for (k, v) in want {
        assert!(close(&got["summary"][&k], &v, 1e-6), "{k}");
    }
}

fn write_cases(dir: &Path, name: &str, cases: Value) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, serde_json::to_vec(&json!({ "cases": cases })).unwrap()).unwrap();
    path
}

fn good_case(id: i64) -> Value {
    json!({
        "id": id, "class_label": 0, "sym_label": {"any": false, "x": "none", "y": "none", "z": "none"},
        "gt": {"R": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], "t": [0.0, 0.0, 1.0], "size": [0.1, 0.1, 0.1]},
        "pred": {"R": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], "t": [0.01, 0.0, 1.0], "size": [0.1, 0.1, 0.1]}
    })
}

/// Each bad input: exit 2, a message naming the file, the case and the field, nothing written.
#[test]
fn bad_input_is_a_clear_error_and_writes_nothing() {
    let dir = tempdir("bad");
    let mut bad: Vec<(&str, Value, &[&str])> = Vec::new();
    let mut not_rotation = good_case(7);
    not_rotation["pred"]["R"] = json!([[1.2, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
    bad.push(("not_rotation", not_rotation, &["case 7", "pred.R", "not a rotation"]));
    let mut reflection = good_case(8);
    reflection["gt"]["R"] = json!([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]]);
    bad.push(("reflection", reflection, &["case 8", "gt.R", "determinant"]));
    let mut zero_size = good_case(9);
    zero_size["gt"]["size"] = json!([0.1, 0.0, 0.1]);
    bad.push(("zero_size", zero_size, &["case 9", "gt.size[1]", "positive"]));
    let mut negative = good_case(10);
    negative["pred"]["size"] = json!([0.1, 0.1, -0.2]);
    bad.push(("negative_size", negative, &["case 10", "pred.size[2]", "-0.2"]));
    let mut tag = good_case(11);
    tag["sym_label"]["y"] = json!("sometimes");
    bad.push(("unknown_tag", tag, &["case 11", "sym_label.y", "sometimes", "none, any, half, quarter"]));
    let mut name = good_case(12);
    name.as_object_mut().unwrap().remove("sym_label");
    name["sym"] = json!("y-sphere");
    bad.push(("unknown_name", name, &["case 12", "sym", "y-sphere"]));
    let mut missing_t = good_case(13);
    missing_t["gt"].as_object_mut().unwrap().remove("t");
    bad.push(("missing_t", missing_t, &["case 13", "gt.t", "missing"]));
    let mut string_number = good_case(14);
    string_number["gt"]["t"] = json!([0.0, "1", 1.0]);
    bad.push(("string_number", string_number, &["case 14", "gt.t[1]", "finite number"]));

    for (label, case, needles) in bad {
        let file = write_cases(&dir, &format!("{label}.json"), json!([good_case(1), case]));
        let out = dir.join(format!("{label}-out.json"));
        let (code, _stdout, stderr) =
            posebench(&["score", file.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert_eq!(code, 2, "{label}: {stderr}");
        assert!(stderr.contains(&format!("{label}.json")), "{label}: message must name the file: {stderr}");
        for n in needles {
            assert!(stderr.contains(n), "{label}: message must contain {n:?}: {stderr}");
        }
        assert!(!out.exists(), "{label}: nothing may be written");
    }

    // Not JSON at all, and JSON with a NaN (Python's json.dump writes one).
    let nan = dir.join("nan.json");
    std::fs::write(&nan, r#"{"cases": [{"id": 0, "gt": {"t": [NaN, 0, 1]}}]}"#).unwrap();
    let (code, _, stderr) = posebench(&["score", nan.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(stderr.contains("nan.json") && stderr.contains("line 1") && stderr.contains("NaN"), "{stderr}");
    let (code, _, stderr) = posebench(&["score", dir.join("absent.json").to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(stderr.contains("absent.json"), "{stderr}");
    // Bad arguments are fatal too.
    let (code, _, _) = posebench(&["score"]);
    assert_eq!(code, 2);
}

#[test]
fn a_missing_prediction_fails_by_default_and_exits_1() {
    let dir = tempdir("missing");
    let mut missing = good_case(2);
    missing["pred"] = Value::Null;
    let file = write_cases(&dir, "cases.json", json!([good_case(1), missing]));
    let out = dir.join("fail.json");
    let (code, stdout, _) = posebench(&["score", file.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 1, "finished with a failure recorded");
    assert!(stdout.contains("1 missing"));
    let fail = read(&out);
    assert_eq!(fail["n_missing"], 1);
    assert_eq!(fail["summary"]["iou_acc_25_50_75"][0], 0.5);
    let out = dir.join("drop.json");
    let (code, _, _) =
        posebench(&["score", file.to_str().unwrap(), "--missing", "drop", "--out", out.to_str().unwrap()]);
    assert_eq!(code, 1);
    let drop = read(&out);
    assert_eq!(drop["summary"]["iou_acc_25_50_75"][0], 1.0);
}
