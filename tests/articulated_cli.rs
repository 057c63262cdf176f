//! The articulated tasks end to end on the validation kitchens (`suites/articulated-validation.toml`,
//! not the benchmark's draw): from oracle poses with ideal sensors the drawer opens and the door
//! closes in at least 90 % of at least 20 trials each, and open-then-pick (from above) succeeds in
//! at least 90 % of at least 15;
//! poses 30° and 3 cm off fail far more often (the door's compliant push a little more often); metrics.json, articulated.json and the report carry every task
//! with its error bins; the drawer fronts and doors are evaluated objects with errors of their own.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{fresh_dir, posebench, read_json};
use serde_json::Value;

fn run(noise: Option<&str>, name: &str) -> (std::path::PathBuf, Value) {
    let out = fresh_dir(name);
    let mut args = vec![
        "run",
        "suites/articulated-validation.toml",
        "--predictor",
        "oracle",
        "--grasp",
        "--gripper",
        "auto",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(common::IDEAL_SENSORS);
    if let Some(n) = noise {
        args.extend(["--oracle-noise", n]);
    }
    let (code, stdout, stderr) = posebench(&args);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    assert!(stdout.contains("Articulated tasks:"), "{stdout}");
    (out.clone(), read_json(&out.join("metrics.json")))
}

#[test]
fn oracle_poses_open_drawers_and_close_doors_and_wrong_ones_do_not() {
    let (dir, m) = run(None, "articulated-oracle");
    let tasks = &m["articulated"]["tasks"];
    let stat = |t: &str, k: &str| tasks[t][k].as_f64().unwrap();
    eprintln!("oracle: {tasks}");
    for (task, floor, least) in
        [("open_drawer", 0.9, 20.0), ("close_door", 0.9, 20.0), ("drawer_then_pick", 0.9, 15.0)]
    {
        assert!(stat(task, "n_trials") >= least, "{task}: {} trials", stat(task, "n_trials"));
        assert!(
            stat(task, "rate") >= floor,
            "{task}: {} < {floor}: {}",
            stat(task, "rate"),
            tasks[task]["failures"]
        );
        let ci = &tasks[task]["ci95"];
        assert!(
            ci[0].as_f64().unwrap() <= stat(task, "rate") && stat(task, "rate") <= ci[1].as_f64().unwrap()
        );
        // Every bin of the part's pose error, all trials in them (oracle: all in the first).
        let bins = tasks[task]["by_rot_err_deg"].as_array().unwrap();
        assert_eq!(bins.len(), 6);
        let binned: f64 = bins.iter().map(|b| b["n_trials"].as_f64().unwrap()).sum();
        assert_eq!(binned, stat(task, "n_trials"), "{task}");
    }
    // The parts are evaluated objects.
    let objects = read_json(&dir.join("objects.json"));
    for cat in ["drawer_front", "cabinet_door"] {
        let n = objects.as_array().unwrap().iter().filter(|o| o["category"] == cat).count();
        assert!(n >= 20, "{cat}: {n} evaluated");
        assert!(m["per_category"][cat].is_object(), "{cat} has no row");
    }
    let trials = read_json(&dir.join("articulated.json"));
    assert!(
        trials
            .as_array()
            .unwrap()
            .iter()
            .all(|t| t["not_applicable"].is_string() || t["outcome"].is_object() || t["failure"].is_string())
    );
    // Into the open drawer the hand comes from above.
    let picks: Vec<&Value> = trials
        .as_array()
        .unwrap()
        .iter()
        .filter(|t| t["task"] == "drawer_then_pick" && t["grasp"].is_object())
        .collect();
    assert!(picks.len() >= 15);
    for t in picks {
        let a = t["grasp"]["approach"].as_str().unwrap();
        assert!(a == "top_down" || a == "suction_top", "{}: a {a} pick in the drawer", t["scene_id"]);
    }
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    assert!(html.contains("Articulated tasks against the part"), "no articulated plots");
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(md.contains("## Articulated tasks") && md.contains("drawer_then_pick"));

    // Poses 30° and 3 cm off: the hinge, the face and the handle are where the pose says, not
    // where they are.
    // The pull needs the handle where the pose puts it; the compliant push forgives more.
    let (_, bad) = run(Some("30,0.03,0.05"), "articulated-noise");
    let b = &bad["articulated"]["tasks"];
    for (task, drop) in [("open_drawer", 0.5), ("drawer_then_pick", 0.5), ("close_door", 0.05)] {
        let r = b[task]["rate"].as_f64().unwrap();
        eprintln!("noise 30°/3 cm: {task} {r:.3} ({})", b[task]["failures"]);
        assert!(r + drop < stat(task, "rate"), "{task}: {r:.3} with 30° errors");
    }
}
