//! End-to-end tests of `posebench run` on the smoke suite: the oracle scores perfectly, noise lowers
//! scores monotonically, runs repeat exactly, and bad arguments stop everything with exit 2.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{fresh_dir as tempdir, posebench as run, root, strip_timing};
use serde_json::Value;
use std::path::PathBuf;
use std::process::Command;

fn metrics(dir: &std::path::Path) -> Value {
    common::read_json(&dir.join("metrics.json"))
}

fn smoke(predictor: &str, extra: &[&str], name: &str) -> (PathBuf, Value) {
    let out = tempdir(name);
    let mut args = vec!["run", "suites/smoke.toml", "--predictor", predictor, "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    let (code, stdout, stderr) = run(&args);
    assert_eq!(code, 0, "{stdout}{stderr}");
    let m = metrics(&out);
    (out, m)
}

#[test]
fn the_oracle_scores_perfectly_and_every_output_is_there() {
    // With ideal sensors nothing is missed (the suite's degraded segmenter misses small objects).
    let (out, m) = smoke("oracle", &common::IDEAL_SENSORS, "oracle");
    let s = &m["summary"];
    for key in ["AUC_IoU25", "AUC_IoU50", "AUC_IoU75", "VUS_5d2cm", "VUS_5d5cm"] {
        assert!((s[key].as_f64().unwrap() - 1.0).abs() < 1e-9, "{key} = {}", s[key]);
    }
    assert!(s["deg_mean"].as_f64().unwrap() < 1e-3 && s["sht_mean"].as_f64().unwrap() < 1e-6);
    assert!(s["n_objects"].as_u64().unwrap() >= 20, "{s}");
    assert_eq!(s["n_missing"], 0);
    assert!(s["time_ms_per_object"].is_number());
    assert_eq!(m["predictor"]["oracle"], true);
    assert_eq!(m["per_domain"].as_object().unwrap().len(), 3);
    assert!(m["per_category"].as_object().unwrap().len() >= 5);
    for f in [
        "config.resolved.toml",
        "manifest.json",
        "metrics.json",
        "report.md",
        "objects.json",
        "scenes/household-00/scene.json",
    ] {
        assert!(out.join(f).is_file(), "missing {f}");
    }
    let manifest: Value = serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    assert!(manifest["render_adapter"].as_str().unwrap().contains('('), "{}", manifest["render_adapter"]);
    assert!(manifest["stage_ms"]["render"].is_number());
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(
        html.contains("<svg")
            && html.contains("data:image/png;base64,")
            && !html.contains("http://")
            && !html.contains("https://"),
        "self-contained HTML with charts and thumbnails"
    );
    assert!(out.join("scenes/household-00/table_thumb.png").is_file());
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("ORACLE") && report.contains("AUC@25") && report.contains("Per domain"));
    let resolved: toml::Value =
        toml::from_str(&std::fs::read_to_string(out.join("config.resolved.toml")).unwrap()).unwrap();
    assert_eq!(resolved["run"]["predictor"].as_str(), Some("oracle"));
}

#[test]
fn more_oracle_noise_scores_lower() {
    let mut vus = Vec::new();
    for (k, noise) in ["1,0.002,0.02", "4,0.01,0.05", "12,0.03,0.1"].iter().enumerate() {
        let (_, m) = smoke("oracle", &["--oracle-noise", noise], &format!("noise{k}"));
        vus.push((m["summary"]["VUS_5d5cm"].as_f64().unwrap(), m["summary"]["AUC_IoU50"].as_f64().unwrap()));
    }
    assert!(vus[0].0 > vus[1].0 && vus[1].0 > vus[2].0, "VUS@5°5cm must fall with noise: {vus:?}");
    assert!(vus[0].1 > vus[1].1 && vus[1].1 > vus[2].1, "AUC@50 must fall with noise: {vus:?}");
}

#[test]
fn two_runs_give_identical_metrics_apart_from_timing() {
    let strip = strip_timing;
    let (dir, a) = smoke("geometric", &[], "rep-a");
    // The suite's perception is the default, and the outputs name it.
    let manifest = common::read_json(&dir.join("manifest.json"));
    assert_eq!(
        manifest["perception"],
        serde_json::json!({"depth_model": "learned-stereo", "segmenter": "degraded"})
    );
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(report.contains("Perception: learned-stereo depth, degraded segmenter."), "{report}");
    let (_, b) = smoke("geometric", &[], "rep-b");
    assert_eq!(strip(a.clone()), strip(b));
    // The baseline is a real estimator: far from the oracle, far from nothing (under the suite's
    // learned-stereo depth and degraded masks, whose noise is seeded: the repeat above covers it).
    let auc25 = a["summary"]["AUC_IoU25"].as_f64().unwrap();
    assert!(auc25 > 0.1 && auc25 < 0.95, "geometric AUC@25 = {auc25}");
}

#[test]
fn bad_arguments_exit_2_before_anything_runs() {
    let out = tempdir("bad");
    let (code, _, stderr) =
        run(&["run", "suites/smoke.toml", "--predictor", "psychic", "--out", out.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(
        stderr.contains("psychic") && stderr.contains("geometric") && stderr.contains("oracle"),
        "{stderr}"
    );
    let (code, _, stderr) = run(&[
        "run",
        "suites/smoke.toml",
        "--predictor",
        "oracle",
        "--oracle-noise",
        "1,2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{stderr}");
    assert!(!out.exists(), "nothing may be written");
    let (code, stdout, _) = run(&["predictors"]);
    assert_eq!(code, 0);
    assert!(stdout.contains("geometric") && stdout.contains("ORACLE"));
}

#[test]
fn compare_flags_a_regression_past_its_tolerance_and_outside_the_noise() {
    // The committed baseline is a run folder (metrics, objects, manifest).
    let base_dir = root().join("reports/baseline/smoke-geometric");
    let base = base_dir.join("metrics.json");
    let (code, stdout, stderr) = run(&["compare", base_dir.to_str().unwrap(), base_dir.to_str().unwrap()]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    assert!(stdout.contains("paired by") && stdout.contains("0 regression(s)"), "{stdout}");
    assert!(
        stdout.contains("[+0.0000, +0.0000]"),
        "a run against itself: zero-width intervals at 0\n{stdout}"
    );
    // Worse by 2 points on AUC@50 and 1° on Deg; better elsewhere is not a regression.
    let mut worse: Value = serde_json::from_slice(&std::fs::read(&base).unwrap()).unwrap();
    let s = &mut worse["summary"];
    s["AUC_IoU50"] = (s["AUC_IoU50"].as_f64().unwrap() - 0.02).into();
    s["deg_mean"] = (s["deg_mean"].as_f64().unwrap() + 1.0).into();
    s["AUC_IoU25"] = (s["AUC_IoU25"].as_f64().unwrap() + 0.05).into();
    let dir = tempdir("compare");
    std::fs::create_dir_all(&dir).unwrap();
    // A lone metrics.json cannot be paired; with its intervals, the smoke suite's 26 objects make
    // both moves noise: past the tolerance, not a regression.
    let noisy = dir.join("noisy.json");
    std::fs::write(&noisy, serde_json::to_vec(&worse).unwrap()).unwrap();
    let (code, stdout, _) = run(&["compare", base.to_str().unwrap(), noisy.to_str().unwrap()]);
    assert_eq!(code, 0, "{stdout}");
    assert!(stdout.contains("unpaired: cannot pair the runs") && stdout.contains("within noise"), "{stdout}");
    // Without intervals the tolerance alone decides: two regressions.
    worse["summary"].as_object_mut().unwrap().remove("intervals_95");
    let new = dir.join("new.json");
    std::fs::write(&new, serde_json::to_vec(&worse).unwrap()).unwrap();
    let (code, stdout, _) = run(&["compare", base.to_str().unwrap(), new.to_str().unwrap()]);
    assert_eq!(code, 1, "{stdout}");
    assert!(
        stdout.contains("2 regression(s)")
            && stdout.contains("summary.AUC_IoU50")
            && stdout.contains("REGRESSED"),
        "{stdout}"
    );
    // A looser tolerance file accepts it.
    let tol = dir.join("tol.toml");
    std::fs::write(&tol, "fraction = 0.03\ndeg_mean = 2.0\n").unwrap();
    let (code, _, _) = run(&[
        "compare",
        base.to_str().unwrap(),
        new.to_str().unwrap(),
        "--tolerances",
        tol.to_str().unwrap(),
    ]);
    assert_eq!(code, 0);
    let (code, _, stderr) = run(&["compare", base.to_str().unwrap(), tol.to_str().unwrap()]);
    assert_eq!(code, 2, "not a metrics file: {stderr}");
}

#[test]
fn compare_pairs_two_predictors_on_the_same_scenes_and_flags_the_worse() {
    let (oracle, _) = smoke("oracle", &[], "cmp-oracle");
    let (geometric, _) = smoke("geometric", &["--bootstrap", "200"], "cmp-geometric");
    let (code, stdout, stderr) = run(&[
        "compare",
        oracle.to_str().unwrap(),
        geometric.to_str().unwrap(),
        "--json",
        "--bootstrap",
        "200",
    ]);
    assert_eq!(code, 1, "{stdout}{stderr}");
    let v: Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["pairing"]["paired"], true, "{}", v["pairing"]);
    let auc = v["deltas"].as_array().unwrap().iter().find(|d| d["key"] == "summary.AUC_IoU50").unwrap();
    assert_eq!(auc["regressed"], true, "{auc}");
    let hi = auc["interval_95"][1].as_f64().unwrap();
    assert!(hi < 0.0, "the oracle is far better: the whole interval is below 0: {auc}");
    // The other way round nothing regresses.
    let (code, stdout, _) =
        run(&["compare", geometric.to_str().unwrap(), oracle.to_str().unwrap(), "--bootstrap", "200"]);
    assert_eq!(code, 0, "{stdout}");
}

#[test]
fn a_run_exports_as_a_consistent_bop_dataset() {
    let (run_dir, _) = smoke("oracle", &[], "export-run");
    let out = tempdir("bop");
    let (code, stdout, stderr) =
        run(&["export", run_dir.to_str().unwrap(), "--format", "bop", "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    let read = |p: PathBuf| -> Value { common::read_json(&p) };
    let scene: Value = read(run_dir.join("scenes/household-00/scene.json"));
    let dir = out.join("test/000001");
    let (cams, gts, infos) = (
        read(dir.join("scene_camera.json")),
        read(dir.join("scene_gt.json")),
        read(dir.join("scene_gt_info.json")),
    );
    let ids = read(out.join("obj_ids.json"));
    let cam = &cams["0"];
    let r: Vec<f64> = cam["cam_R_w2c"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    let t: Vec<f64> = cam["cam_t_w2c"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    for (gi, (gt, obj)) in
        gts["0"].as_array().unwrap().iter().zip(scene["objects"].as_array().unwrap()).enumerate()
    {
        // t_m2c (mm) = R_w2c · t_world (m → mm) + t_w2c.
        let tw: Vec<f64> = obj["world_from_object"]["t_m"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap() * 1000.0)
            .collect();
        let got: Vec<f64> = gt["cam_t_m2c"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        for i in 0..3 {
            let want = r[3 * i] * tw[0] + r[3 * i + 1] * tw[1] + r[3 * i + 2] * tw[2] + t[i];
            assert!((got[i] - want).abs() < 1e-6, "object {gi} axis {i}: {} vs {want}", got[i]);
        }
        let id = gt["obj_id"].as_u64().unwrap().to_string();
        assert_eq!(ids[&id]["model_id"], obj["model_id"]);
        let info = &infos["0"][gi];
        let vf = info["visib_fract"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&vf));
        assert!(info["px_count_visib"].as_u64() <= info["px_count_all"].as_u64());
        // The visible mask on disk has exactly px_count_visib pixels.
        let f = std::fs::File::open(dir.join(format!("mask_visib/000000_{gi:06}.png"))).unwrap();
        let mut reader = png::Decoder::new(std::io::BufReader::new(f)).read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        reader.next_frame(&mut buf).unwrap();
        assert_eq!(
            buf.iter().filter(|&&b| b == 255).count() as u64,
            info["px_count_visib"].as_u64().unwrap()
        );
    }
    let ply = std::fs::read_to_string(out.join("models/obj_000001.ply")).unwrap();
    assert!(ply.starts_with("ply\nformat ascii 1.0") && ply.contains("end_header"));
    let info = read(out.join("models/models_info.json"));
    assert!(info["1"]["diameter"].as_f64().unwrap() > 10.0, "diameters in mm");
    assert!(
        info.as_object()
            .unwrap()
            .values()
            .any(|m| m.get("symmetries_continuous").is_some() || m.get("symmetries_discrete").is_some())
    );
}

#[test]
fn three_shards_merge_to_the_unsharded_metrics() {
    let (_, full) = smoke("geometric", &[], "unsharded");
    let mut dirs = Vec::new();
    // Shards listed out of order: merging must not care.
    for i in [2, 0, 1] {
        let (dir, _) = smoke("geometric", &["--shard", &format!("{i}/3")], &format!("shard{i}"));
        dirs.push(dir);
    }
    let out = tempdir("merged");
    let mut args = vec!["merge".to_owned()];
    args.extend(dirs.iter().map(|d| d.display().to_string()));
    args.extend(["--out".to_owned(), out.display().to_string()]);
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let (code, stdout, stderr) = run(&refs);
    assert_eq!(code, 0, "{stdout}{stderr}");
    assert_eq!(strip_timing(metrics(&out)), strip_timing(full));
    // The merged folder is a whole run folder: every view's thumbnails (so the report shows them)
    // and every scene's result, so that it merges again (alone, or with nothing new) to the same
    // numbers and a resume into it has nothing left to do.
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let views = |d: &std::path::Path| {
        std::fs::read_dir(d.join("scenes"))
            .unwrap()
            .flat_map(|s| std::fs::read_dir(s.unwrap().path()).unwrap())
            .filter(|f| f.as_ref().unwrap().file_name().to_string_lossy().ends_with("_mask_thumb.png"))
            .count()
    };
    assert!(views(&out) >= 3, "every scene's thumbnails are copied");
    assert_eq!(html.matches("<figure>").count(), views(&out), "the report shows every view");
    let again = tempdir("merged-again");
    let (code, stdout, stderr) = run(&["merge", out.to_str().unwrap(), "--out", again.to_str().unwrap()]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    assert_eq!(strip_timing(metrics(&again)), strip_timing(metrics(&out)));
    let (code, _, stderr) = run(&[
        "run",
        "suites/smoke.toml",
        "--predictor",
        "geometric",
        "--resume",
        "--out",
        again.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(again.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["resumed_scenes"], 3, "a resume into a merged folder redoes nothing: {manifest}");
    let (code, _, stderr) = run(&[
        "run",
        "suites/smoke.toml",
        "--predictor",
        "geometric",
        "--shard",
        "3/3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{stderr}");
}

#[test]
fn an_interrupted_run_resumes_without_redoing_finished_scenes() {
    let (dir, first) = smoke("geometric", &[], "resume");
    // Simulate an interruption after two scenes: the third scene's result is gone.
    std::fs::remove_file(dir.join("scenes/logistics-00/result.json")).unwrap();
    std::fs::remove_file(dir.join("metrics.json")).unwrap();
    let (code, stdout, stderr) = run(&[
        "run",
        "suites/smoke.toml",
        "--predictor",
        "geometric",
        "--resume",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    let manifest: Value = serde_json::from_slice(&std::fs::read(dir.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["resumed_scenes"], 2);
    assert_eq!(strip_timing(metrics(&dir)), strip_timing(first));
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let one = tempdir("threads1");
    let out = Command::new(env!("CARGO_BIN_EXE_posebench"))
        .args(["run", "suites/smoke.toml", "--predictor", "geometric", "--out", one.to_str().unwrap()])
        .env("RAYON_NUM_THREADS", "1")
        .current_dir(root())
        .output()
        .unwrap();
    assert!(out.status.success());
    let (_, many) = smoke("geometric", &[], "threads-n");
    assert_eq!(strip_timing(metrics(&one)), strip_timing(many));
}

#[test]
fn the_recording_is_real_mcap_that_an_independent_reader_accepts() {
    let (dir, _) = smoke("geometric", &["--record"], "record");
    let views: usize = std::fs::read_dir(dir.join("scenes"))
        .unwrap()
        .map(|e| {
            std::fs::read_dir(e.unwrap().path())
                .unwrap()
                .filter(|f| f.as_ref().unwrap().path().to_string_lossy().ends_with("_mask_thumb.png"))
                .count()
        })
        .sum();
    // The Python `mcap` package (installed by scripts/test) reads the file on its own.
    let script = r#"
import json, sys
from mcap.reader import make_reader
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f)
    s = reader.get_summary()
    counts = {}
    for schema, channel, message in reader.iter_messages():
        counts[schema.name] = counts.get(schema.name, 0) + 1
    print(json.dumps({"schemas": sorted({x.name for x in s.schemas.values()}),
                      "encodings": sorted({x.encoding for x in s.schemas.values()}),
                      "topics": sorted(c.topic for c in s.channels.values()), "counts": counts,
                      "total": s.statistics.message_count}))
"#;
    let out = Command::new("python3")
        .args(["-c", script, dir.join("recording.mcap").to_str().unwrap()])
        .output()
        .expect("python3 runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        v["schemas"],
        serde_json::json!([
            "foxglove.CameraCalibration",
            "foxglove.FrameTransform",
            "foxglove.RawImage",
            "foxglove.SceneUpdate"
        ])
    );
    assert_eq!(v["encodings"], serde_json::json!(["protobuf"]));
    assert_eq!(
        v["counts"]["foxglove.RawImage"].as_u64().unwrap() as usize,
        2 * views,
        "RGB and depth per view"
    );
    assert_eq!(
        v["counts"]["foxglove.SceneUpdate"].as_u64().unwrap() as usize,
        2 * views,
        "ground truth and predictions per view"
    );
    assert_eq!(v["counts"]["foxglove.CameraCalibration"].as_u64().unwrap() as usize, views);
    assert_eq!(v["total"].as_u64().unwrap() as usize, 6 * views);
    let topics: Vec<&str> = v["topics"].as_array().unwrap().iter().map(|t| t.as_str().unwrap()).collect();
    assert!(topics.contains(&"/household-00/table/boxes/geometric") && topics.contains(&"/tf"), "{topics:?}");
}
