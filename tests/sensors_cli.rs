//! `posebench sensors`: the sensor models measured on real renders of a suite's views.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{fresh_dir, posebench, read_json};

#[test]
fn sensors_measures_fill_error_and_mask_iou_on_rendered_views() {
    let dir = fresh_dir("sensors-smoke");
    let json = dir.join("sensors.json");
    let (code, stdout, stderr) = posebench(&[
        "sensors",
        "suites/smoke.toml",
        "--scenes",
        "3",
        "--depth-model",
        "stereo",
        "--depth-model",
        "learned-stereo",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("### Depth on object pixels, by distance"), "{stdout}");
    assert!(stdout.contains("### Segmenter `degraded` against the visible masks"), "{stdout}");
    let v = read_json(&json);
    assert!(v["views"].as_u64().unwrap() >= 1);
    let model = |name: &str| {
        v["depth"].as_array().unwrap().iter().find(|m| m["depth_model"] == name).unwrap().clone()
    };
    // The calibrated D435 fills matte objects in range and errs by about its quoted 0.08 px.
    let stereo = model("stereo");
    let matte = &stereo["by_surface"]["matte"];
    assert!(matte["fill"].as_f64().unwrap() >= 0.9, "stereo matte fill {matte}");
    let near = stereo["by_distance"].as_array().unwrap().iter().find(|b| b["from_m"] == 0.8).unwrap();
    let sigma = near["figures"]["robust_disparity_px"].as_f64().unwrap();
    assert!((0.04..0.2).contains(&sigma), "stereo robust σ_d at 0.8–1.2 m: {sigma}");
    // Learned stereo is dense.
    let learned = model("learned-stereo");
    assert_eq!(learned["all_pixels"]["fill"].as_f64().unwrap(), 1.0);
    // The degraded segmenter: masks close to the truth where found, some objects missed.
    let seg = &v["segmenter"];
    let found = seg["mean_iou_found"].as_f64().unwrap();
    assert!((0.7..0.97).contains(&found), "mean IoU over found objects {found}");
    assert!(seg["mean_iou"].as_f64().unwrap() <= found);
    assert!(seg["objects"].as_u64().unwrap() > 10, "{seg}");
}

#[test]
fn sensors_rejects_an_unknown_depth_model_by_name() {
    let (code, _, stderr) = posebench(&["sensors", "suites/smoke.toml", "--depth-model", "lidar"]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("lidar") && stderr.contains("learned-stereo"), "{stderr}");
}
