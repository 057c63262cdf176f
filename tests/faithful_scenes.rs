//! zero-shot-20 is a faithful benchmark: computed from the scene files of a real run, at least 40 %
//! of the evaluated objects are not upright, every camera view evaluates at least three objects,
//! settling leaves at least 94 % of the objects at rest, real meshes take part, and no train-split
//! model appears (the pack's `split` is honoured). The suite declares the paper's perception.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{fresh_dir, posebench, read_json, root};
use serde_json::Value;

fn share(counts: &Value, key: &str) -> f64 {
    counts[key].as_f64().unwrap() / counts["n"].as_f64().unwrap()
}

#[test]
fn zero_shot_20_objects_lie_jumbled_and_every_view_sees_three() {
    let out = fresh_dir("zs20-poses");
    // The evaluated set does not depend on the sensors (objects visible ≥ 10 % and ≥ 100 px in the
    // render); ideal ones keep the run short.
    let mut args =
        vec!["run", "suites/zero-shot-20.toml", "--predictor", "oracle", "--out", out.to_str().unwrap()];
    args.extend(common::IDEAL_SENSORS);
    let (code, stdout, stderr) = posebench(&args);
    assert_eq!(code, 0, "{stdout}{stderr}");
    let (code, stdout, stderr) = posebench(&["poses", out.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{stderr}");
    let report: Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(report["scenes"], 20);
    let evaluated = &report["evaluated_objects"]["all"];
    let n = evaluated["n"].as_u64().unwrap();
    assert!(n >= 400, "evaluated objects: {n}");
    let tilted = share(evaluated, "not_upright");
    assert!(tilted >= 0.40, "only {:.1} % of the evaluated objects are not upright", 100.0 * tilted);
    // Every domain contributes: none is the upright layout it used to be.
    for d in ["supermarket", "household", "logistics"] {
        let c = &report["evaluated_objects"]["per_domain"][d];
        assert!(share(c, "not_upright") >= 0.3, "{d}: {c}");
    }
    let views = &report["views"];
    assert!(views["per_view"].as_object().unwrap().len() >= 60, "{views}");
    assert!(views["min"].as_u64().unwrap() >= 3, "views with fewer than 3: {}", views["below_three"]);
    let all = &report["all_objects"]["all"];
    assert!(share(all, "at_rest") >= 0.94, "at rest: {all}");
    assert!(evaluated["real"].as_u64().unwrap() >= 50, "real meshes evaluated: {evaluated}");
    // The split is honoured: every object of every scene is of a zero-shot category.
    for entry in std::fs::read_dir(out.join("scenes")).unwrap() {
        let scene = read_json(&entry.unwrap().path().join("scene.json"));
        for o in scene["objects"].as_array().unwrap() {
            assert_eq!(o["split"], "zero_shot", "{} in {}", o["model_id"], scene["scene_id"]);
        }
    }
    let manifest = read_json(&out.join("manifest.json"));
    assert_eq!(manifest["perception"]["depth_model"], "perfect", "the flags override the suite");
}

#[test]
fn the_zero_shot_suites_declare_the_papers_perception() {
    for (suite, depth, seg) in [
        ("suites/zero-shot-20.toml", "learned-stereo", "degraded"),
        ("suites/smoke.toml", "learned-stereo", "degraded"),
        ("suites/zero-shot-100.toml", "learned-stereo", "degraded"),
        ("suites/zero-shot-20-ideal.toml", "perfect", "perfect"),
    ] {
        let text = std::fs::read_to_string(root().join(suite)).unwrap();
        let v: toml::Value = toml::from_str(&text).unwrap();
        assert_eq!(v["perception"]["depth_model"].as_str(), Some(depth), "{suite}");
        assert_eq!(v["perception"]["segmenter"].as_str(), Some(seg), "{suite}");
    }
    // The ideal copy is zero-shot-20 in everything else.
    let strip = |p: &str| {
        let mut v: toml::Value = toml::from_str(&std::fs::read_to_string(root().join(p)).unwrap()).unwrap();
        let t = v.as_table_mut().unwrap();
        for k in ["perception", "name", "description"] {
            t.remove(k);
        }
        v
    };
    assert_eq!(strip("suites/zero-shot-20.toml"), strip("suites/zero-shot-20-ideal.toml"));
}
