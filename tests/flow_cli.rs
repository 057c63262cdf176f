//! The flow predictor end to end: the committed weights load and run a benchmark deterministically;
//! a short training from generated train-split data lowers its loss and beats chance on rotation.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{fresh_dir, posebench, read_json, tempdir};

#[test]
fn the_committed_flow_model_runs_the_smoke_suite_deterministically() {
    let run = |name: &str| {
        let out = fresh_dir(name);
        let (code, stdout, stderr) =
            posebench(&["run", "suites/smoke.toml", "--predictor", "flow", "--out", out.to_str().unwrap()]);
        assert_eq!(code, 0, "{stdout}\n{stderr}");
        read_json(&out.join("metrics.json"))
    };
    let a = run("flow-a");
    let s = &a["summary"];
    assert!(s["n_objects"].as_u64().unwrap() > 20);
    assert!(s["n_missing"].as_u64().unwrap() * 10 < s["n_objects"].as_u64().unwrap(), "{s}");
    assert!(s["AUC_IoU25"].as_f64().unwrap() > 0.05, "the committed model predicts something sensible: {s}");
    let b = run("flow-b");
    for k in ["AUC_IoU25", "AUC_IoU50", "VUS_5d5cm", "deg_mean", "sht_mean"] {
        assert_eq!(a["summary"][k], b["summary"][k], "{k} differs between two identical runs");
    }
}

#[test]
fn a_short_training_lowers_the_loss_and_beats_chance() {
    let dir = tempdir("flow-train");
    let config = dir.join("tiny.toml");
    let text = std::fs::read_to_string(common::root().join("configs/flow.toml")).unwrap();
    let text = text
        .replace("scenes_per_domain = 60", "scenes_per_domain = 4")
        .replace("validation_scenes = 5", "validation_scenes = 1")
        .replace("objects = 20", "objects = 12");
    std::fs::write(&config, text).unwrap();
    let out = dir.join("model");
    let (code, stdout, stderr) =
        posebench(&["train", config.to_str().unwrap(), "--out", out.to_str().unwrap(), "--steps", "300"]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let meta = read_json(&out.join("flow.json"));
    let curve = meta["curve"].as_array().unwrap();
    let (first, last) = (curve[0]["loss"].as_f64().unwrap(), curve.last().unwrap()["loss"].as_f64().unwrap());
    assert!(last < 0.8 * first, "loss {first} → {last}");
    // The rotation head learns too (its loss is the slow one: on the faithful scenes objects lie in
    // any orientation, and 71 training objects teach it little that transfers).
    let rot = |c: &serde_json::Value| c["rotation_loss"].as_f64().unwrap();
    let (rot_early, rot_last) = (rot(&curve[3]), rot(curve.last().unwrap()));
    assert!(rot_last < 0.9 * rot_early, "rotation loss {rot_early} → {rot_last}");
    let (val, chance) =
        (meta["validation_rot_err_deg"].as_f64().unwrap(), meta["chance_rot_err_deg"].as_f64().unwrap());
    assert!(val < chance, "validation rotation error {val}° vs chance {chance}°");
    // Only train-split categories: every one the catalog has (no holdout in this config).
    let cats: Vec<&str> =
        meta["categories"].as_array().unwrap().iter().map(|c| c.as_str().unwrap()).collect();
    assert!(cats.len() >= 20, "{cats:?}");
    for c in ["fork", "spatula", "hammer", "banana", "book"] {
        assert!(cats.contains(&c), "{c} is a train category: {cats:?}");
    }
    for c in ["screwdriver", "phone", "mug", "can"] {
        assert!(!cats.contains(&c), "{c} is zero-shot: {cats:?}");
    }
    // The trained folder runs as a predictor.
    let run_dir = fresh_dir("flow-trained-run");
    let (code, stdout, stderr) = posebench(&[
        "run",
        "suites/smoke.toml",
        "--predictor",
        "flow",
        "--flow-model",
        out.to_str().unwrap(),
        "--flow-steps",
        "3",
        "--flow-set",
        "min_confidence=0.5",
        "--out",
        run_dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
}

#[test]
fn a_bad_holdout_category_or_flow_setting_is_refused_by_name() {
    let dir = tempdir("flow-holdout");
    let config = dir.join("holdout.toml");
    let text = std::fs::read_to_string(common::root().join("configs/flow.toml")).unwrap();
    // `bottle` is a zero-shot category: it cannot be held out of data it never enters.
    let text =
        text.replace("validation_scenes = 5", "validation_scenes = 5\nholdout_categories = [\"bottle\"]");
    std::fs::write(&config, text).unwrap();
    let out = dir.join("model");
    let (code, _, stderr) = posebench(&["train", config.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("holdout_categories") && stderr.contains("\"bottle\""), "{stderr}");
    let run_dir = fresh_dir("flow-bad-set");
    let (code, _, stderr) = posebench(&[
        "run",
        "suites/smoke.toml",
        "--predictor",
        "flow",
        "--flow-set",
        "box=huge",
        "--out",
        run_dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("box=huge"), "{stderr}");
}

#[test]
fn the_committed_config_is_the_one_the_weights_were_trained_with_and_run_with() {
    // An inference setting re-chosen without retraining must change both files.
    let text = std::fs::read_to_string(common::root().join("configs/flow.toml")).unwrap();
    let file: posebench::train::TrainFile = toml::from_str(&text).unwrap();
    let meta = read_json(&common::root().join("predictor/weights/flow.json"));
    assert_eq!(meta["name"], file.name.as_str());
    assert_eq!(posebench_predictor::flow::config_from_meta(&meta).unwrap(), file.model);
    let data: posebench::train::DataConfig = serde_json::from_value(meta["data"].clone()).unwrap();
    assert_eq!(data, file.data);
    let train: posebench_predictor::flow::train::TrainConfig =
        serde_json::from_value(meta["train"].clone()).unwrap();
    assert_eq!(train, file.train);
}
