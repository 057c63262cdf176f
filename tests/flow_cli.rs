//! The flow predictors end to end: the committed weights (`flow`, the network alone, and the
//! `geometric+flow` hybrid) load and run a benchmark deterministically; a short training from
//! generated train-split data lowers its loss (the committed models beat chance on rotation), and a training resumed
//! from its checkpoint ends with the weights of an uninterrupted one.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{fresh_dir, posebench, read_json, tempdir};
use std::path::PathBuf;

/// configs/flow.toml with its asset manifest as an absolute path (the copies live in temp folders).
fn flow_config_text() -> String {
    let text = std::fs::read_to_string(common::root().join("configs/flow.toml")).unwrap();
    let manifest = common::root().join("../shared/assets/manifest.json");
    text.replace("../../shared/assets/manifest.json", manifest.to_str().unwrap())
}

/// `posebench run suites/smoke.toml --predictor ID ARGS… --out DIR` into a fresh folder `name`.
fn run_smoke(id: &str, args: &[&str], name: &str) -> (i32, String, String, PathBuf) {
    let out = fresh_dir(name);
    let mut a = vec!["run", "suites/smoke.toml", "--predictor", id];
    a.extend(args);
    a.extend(["--out", out.to_str().unwrap()]);
    let (code, stdout, stderr) = posebench(&a);
    (code, stdout, stderr, out)
}

#[test]
fn the_committed_flow_model_runs_the_smoke_suite_deterministically() {
    let run = |name: &str| {
        let (code, stdout, stderr, out) = run_smoke("flow", &[], name);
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
fn a_short_training_lowers_the_loss_and_resumes_to_the_same_weights() {
    let dir = tempdir("flow-train");
    let config = dir.join("tiny.toml");
    let text = flow_config_text()
        .replace("scenes_per_domain = 1160", "scenes_per_domain = 4")
        .replace("validation_scenes = 20", "validation_scenes = 1")
        .replace("objects = 20", "objects = 12")
        // The SO(3) flow head (the committed model regresses its rotation): its training, its
        // integration settings and its resume are the ones with the most state.
        .replace("rotation = \"regression6d\"", "rotation = \"flow\"");
    assert!(text.contains("scenes_per_domain = 4"), "configs/flow.toml changed: update this test");
    assert!(text.contains("rotation = \"flow\""), "configs/flow.toml changed: update this test");
    std::fs::write(&config, text).unwrap();
    let out = dir.join("model");
    let (code, stdout, stderr) =
        posebench(&["train", config.to_str().unwrap(), "--out", out.to_str().unwrap(), "--steps", "300"]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let meta = read_json(&out.join("flow.json"));
    let command = meta["command"].as_str().unwrap();
    assert!(command.starts_with("posebench train ") && command.ends_with("--steps 300"), "{command}");
    let curve = meta["curve"].as_array().unwrap();
    let (first, last) = (curve[0]["loss"].as_f64().unwrap(), curve.last().unwrap()["loss"].as_f64().unwrap());
    assert!(last < 0.8 * first, "loss {first} → {last}");
    // The rotation head learns too (its loss is the slow one: on the faithful scenes objects lie in
    // any orientation, and 71 training objects teach it little that transfers).
    let rot = |c: &serde_json::Value| c["rotation_loss"].as_f64().unwrap();
    let (rot_early, rot_last) = (rot(&curve[3]), rot(curve.last().unwrap()));
    assert!(rot_last < 0.9 * rot_early, "rotation loss {rot_early} → {rot_last}");
    // (Beating chance on held-out scenes takes more than 300 steps on 140 objects in the gravity
    // frame: the committed model's is checked in
    // `the_committed_configs_are_the_ones_the_weights_were_trained_with_and_run_with`.)
    let (val, chance) =
        (meta["validation_rot_err_deg"].as_f64().unwrap(), meta["chance_rot_err_deg"].as_f64().unwrap());
    assert!(val.is_finite() && (60.0..140.0).contains(&chance), "validation {val}°, chance {chance}°");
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
    let model = ["--flow-model", out.to_str().unwrap(), "--flow-steps", "3", "--flow-set", "hypotheses=4"];
    let (code, stdout, stderr, _) = run_smoke("flow", &model, "flow-trained-run");
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    // The committed model regresses its rotation: the flow's integration settings are refused.
    let (code, _, stderr, _) = run_smoke("flow", &["--flow-steps", "3"], "flow-regressed-steps");
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("regression6d") && stderr.contains("`steps`"), "{stderr}");
    // A model of the network alone is not the hybrid.
    let (code, _, stderr, _) =
        run_smoke("geometric+flow", &["--flow-model", out.to_str().unwrap()], "flow-not-hybrid");
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("does not use it: run it as --predictor flow"), "{stderr}");
    // Resumable: 60 steps in one sitting, and in two (stopped at step 30, resumed from the
    // checkpoint), end with byte-identical weights; the cached samples are shared, not regenerated.
    // The one sitting runs its kernels on two threads, the other on one: the same weights.
    let data = out.join("data");
    let train = |dir: &std::path::Path, extra: &[&str]| {
        let mut a = vec!["train", config.to_str().unwrap(), "--out", dir.to_str().unwrap(), "--steps", "60"];
        a.extend(["--data", data.to_str().unwrap(), "--validate-every", "20", "--checkpoint-every", "7"]);
        a.extend(extra);
        let (code, stdout, stderr) = posebench(&a);
        assert_eq!(code, 0, "{stdout}\n{stderr}");
        (stdout, stderr)
    };
    let (whole, split) = (dir.join("whole"), dir.join("split"));
    let (_, stderr) = train(&whole, &["--threads", "2"]);
    assert!(stderr.contains("read from"), "the cache is reused: {stderr}");
    let (stdout, _) = train(&split, &["--stop-at", "30", "--threads", "1"]);
    assert!(stdout.contains("--resume"), "{stdout}");
    assert!(!split.join("flow.safetensors").exists(), "a sitting that ends early writes no model");
    let (code, stdout, stderr) =
        posebench(&["train", config.to_str().unwrap(), "--out", split.to_str().unwrap()]);
    assert_eq!(code, 2, "a second --out over a training is refused: {stdout}{stderr}");
    assert!(stderr.contains("--resume"), "{stderr}");
    let (code, stdout, stderr) =
        posebench(&["train", "--resume", split.to_str().unwrap(), "--data", data.to_str().unwrap()]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let bytes = |d: &std::path::Path| std::fs::read(d.join("flow.safetensors")).unwrap();
    assert!(bytes(&whole) == bytes(&split), "a resumed training must end with the same weights");
    let (a, b) = (read_json(&whole.join("flow.json")), read_json(&split.join("flow.json")));
    assert_eq!(a["curve"], b["curve"]);
    assert_eq!(a["validation_curve"], b["validation_curve"]);
    assert_eq!(a["validation_curve"].as_array().unwrap().len(), 3, "steps 20, 40 and the end");
    assert_eq!(b["sittings"].as_array().unwrap().len(), 2);
    assert!(b["command"].as_str().unwrap().contains("--stop-at 30"), "the command that started it");
    assert!(b["sittings"][0]["steps_per_s"].as_f64().unwrap() > 0.0);
    assert_eq!(a["sittings"][0]["threads"], 2, "--threads 2");
    assert_eq!(b["sittings"][0]["threads"], 1, "--threads 1");
    // A sitting killed mid-way (no --stop-at: the process is killed) leaves the record of its
    // steps and seconds up to its last checkpoint, marked interrupted; the resumed training ends
    // with the same weights, and its steps/s are the logged steps over the logged seconds.
    let killed = dir.join("killed");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_posebench"))
        .args(["train", config.to_str().unwrap(), "--out", killed.to_str().unwrap(), "--steps", "60"])
        .args(["--data", data.to_str().unwrap(), "--validate-every", "20", "--checkpoint-every", "7"])
        .args(["--threads", "1"])
        .current_dir(common::root())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let log = killed.join("sittings.json");
    loop {
        let at = std::fs::read(&log)
            .ok()
            .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
            .and_then(|v| v[0]["to_step"].as_u64());
        if at.is_some_and(|s| s >= 14) {
            break;
        }
        assert!(child.try_wait().unwrap().is_none(), "the training ended before step 14 was logged");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let k = read_json(&log);
    assert_eq!(k[0]["finished"], false, "{k}");
    assert!(!killed.join("flow.safetensors").exists());
    let (code, stdout, stderr) =
        posebench(&["train", "--resume", killed.to_str().unwrap(), "--data", data.to_str().unwrap()]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    assert!(bytes(&whole) == bytes(&killed), "a training resumed after a kill ends with the same weights");
    let m = read_json(&killed.join("flow.json"));
    let s = m["sittings"].as_array().unwrap();
    assert_eq!(s.len(), 2, "{s:?}");
    assert_eq!((&s[0]["interrupted"], &s[1]["finished"]), (&true.into(), &true.into()), "{s:?}");
    assert!(s[1]["interrupted"].is_null(), "{s:?}");
    let step = |i: usize, k: &str| s[i][k].as_u64().unwrap();
    assert_eq!(step(1, "to_step"), 60);
    // Killed after its record of the last checkpoint, or (rarely) between a checkpoint and its
    // record: then the resumed sitting starts one checkpoint after the record ends.
    let gap = step(1, "from_step") - step(0, "to_step");
    assert!(gap == 0 || gap == 7, "{s:?}");
    assert!(step(0, "to_step") >= 14 && step(0, "to_step").is_multiple_of(7), "{s:?}");
    let seconds: f64 = s.iter().map(|x| x["train_s"].as_f64().unwrap()).sum();
    let rate = (60 - gap) as f64 / seconds;
    assert!((m["train_s"].as_f64().unwrap() - seconds).abs() < 1e-9, "{m}");
    assert!((m["steps_per_s"].as_f64().unwrap() - rate).abs() < 1e-9 * rate, "{m}");
    // The same cache narrowed by [train] (the data-scale ablation and category folds): a category
    // left out leaves the objects and the model's category list, then half the rest is trained on.
    let n_train = |m: &serde_json::Value| m["n_train"].as_u64().unwrap();
    let narrowed = dir.join("narrowed.toml");
    let select = |extra: &str| {
        std::fs::write(&narrowed, format!("{}\n{extra}\n", std::fs::read_to_string(&config).unwrap()))
            .unwrap()
    };
    // `steps` steps of a config into `out`, on the cached data.
    let train_cached = |config: &std::path::Path, out: &std::path::Path, steps: &str| {
        posebench(&[
            "train",
            config.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--steps",
            steps,
            "--data",
            data.to_str().unwrap(),
        ])
    };
    let train_narrowed = |out: &std::path::Path| train_cached(&narrowed, out, "2");
    select("data_fraction = 0.5\nleave_out_categories = [\"banana\"]");
    let half = dir.join("half");
    let (code, stdout, stderr) = train_narrowed(&half);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let h = read_json(&half.join("flow.json"));
    let cats = |m: &serde_json::Value| m["categories"].as_array().unwrap().len();
    assert!(!h["categories"].as_array().unwrap().contains(&"banana".into()));
    assert_eq!(cats(&h) + 1, cats(&a));
    assert!(
        n_train(&h) * 2 < n_train(&a) && n_train(&h) * 3 > n_train(&a),
        "{} of {}",
        n_train(&h),
        n_train(&a)
    );
    assert_eq!(h["train"]["data_fraction"], 0.5);
    // Bad selections are refused by file, field and value; a bad share before any data is read.
    for (extra, want) in [
        ("leave_out_categories = [\"mug\"]", "\"mug\""),
        ("data_fraction = 0.0", "data_fraction = 0"),
        ("data_fraction = 2.5", "data_fraction = 2.5"),
    ] {
        select(extra);
        let bad = dir.join("bad");
        let _ = std::fs::remove_dir_all(&bad);
        let (code, _, stderr) = train_narrowed(&bad);
        assert_eq!(code, 2, "{extra}: {stderr}");
        assert!(stderr.contains("narrowed.toml") && stderr.contains(want), "{extra}: {stderr}");
        assert_eq!(stderr.contains("read from"), extra.starts_with("leave_out"), "{stderr}");
    }
    // A refiner (`[model] stage = "refine"`), trained on the cached objects seen from simulated
    // estimates (`[train] perturb_deg`), runs inside the folder of the model it refines.
    let refiner_config = dir.join("refiner.toml");
    let text = std::fs::read_to_string(&config)
        .unwrap()
        .replace("rotation = \"flow\"", "rotation = \"regression6d\"\nstage = \"refine\"");
    std::fs::write(&refiner_config, format!("{text}\nperturb_deg = 40.0\n")).unwrap();
    let refiner = dir.join("refiner");
    let (code, stdout, stderr) = train_cached(&refiner_config, &refiner, "30");
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let r = read_json(&refiner.join("flow.json"));
    assert_eq!((&r["model"]["stage"], &r["train"]["perturb_deg"]), (&"refine".into(), &40.0.into()));
    // Its validation objects are seen from estimates up to 40° off (a uniform angle: 20° on average,
    // less where a symmetry brings the truth nearer).
    let input_err = r["validation_input_rot_err_deg"].as_f64().unwrap();
    assert!((8.0..=20.5).contains(&input_err), "{input_err}");
    assert!(r["validation_rot_err_deg"].as_f64().unwrap().is_finite());
    let combined = dir.join("combined");
    std::fs::create_dir_all(combined.join("refiner")).unwrap();
    for f in ["flow.json", "flow.safetensors"] {
        std::fs::copy(out.join(f), combined.join(f)).unwrap();
        std::fs::copy(refiner.join(f), combined.join("refiner").join(f)).unwrap();
    }
    let summary = |model: &std::path::Path, set: &[&str], name: &str| {
        let mut a = vec!["--flow-model", model.to_str().unwrap(), "--flow-set", "hypotheses=4"];
        a.extend(set);
        let (code, stdout, stderr, run) = run_smoke("flow", &a, name);
        assert_eq!(code, 0, "{stdout}\n{stderr}");
        read_json(&run.join("metrics.json"))["summary"].clone()
    };
    let alone = summary(&out, &[], "flow-base-alone");
    let none = summary(&combined, &["--flow-set", "refine_passes=0"], "flow-refine-0");
    let refined = summary(&combined, &[], "flow-refine-1");
    assert_eq!(alone["deg_mean"], none["deg_mean"], "0 passes: the estimating network alone");
    assert_eq!(alone["sht_mean"], none["sht_mean"]);
    assert_ne!(alone["deg_mean"], refined["deg_mean"], "a pass of the refiner changes the rotations");
    // A cascade: the refiner's folder holds the refiner after it (here the same network again),
    // which runs the first refiner's `refine_passes` times, set as `refiner.refine_passes`.
    let cascade = dir.join("cascade");
    std::fs::create_dir_all(cascade.join("refiner/refiner")).unwrap();
    for f in ["flow.json", "flow.safetensors"] {
        std::fs::copy(out.join(f), cascade.join(f)).unwrap();
        for sub in ["refiner", "refiner/refiner"] {
            std::fs::copy(refiner.join(f), cascade.join(sub).join(f)).unwrap();
        }
    }
    let first_only = summary(&cascade, &["--flow-set", "refiner.refine_passes=0"], "flow-cascade-0");
    let both = summary(&cascade, &[], "flow-cascade-1");
    for k in ["deg_mean", "sht_mean", "AUC_IoU50", "VUS_5d5cm"] {
        assert_eq!(
            first_only[k], refined[k],
            "{k}: 0 passes of the second refiner: the first one's estimates"
        );
    }
    assert_ne!(both["deg_mean"], refined["deg_mean"], "the second refiner changes the rotations");
    for (model, set) in
        [(&combined, "refiner.refine_passes=1"), (&cascade, "refiner.refiner.refine_passes=1")]
    {
        let (code, _, stderr, _) =
            run_smoke("flow", &["--flow-model", model.to_str().unwrap(), "--flow-set", set], "flow-no-stage");
        assert_eq!(code, 2, "{set}: {stderr}");
        assert!(stderr.contains(set) && stderr.contains("no refiner"), "{set}: {stderr}");
    }
    // A refiner is not a model of its own, and a model without one has no passes to set.
    let (code, _, stderr, _) =
        run_smoke("flow", &["--flow-model", refiner.to_str().unwrap()], "flow-refiner-alone");
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("stage = \"refine\"") && stderr.contains("refiner/"), "{stderr}");
    let (code, _, stderr, _) = run_smoke(
        "flow",
        &["--flow-model", out.to_str().unwrap(), "--flow-set", "refine_passes=2"],
        "flow-no-refiner",
    );
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("refine_passes=2") && stderr.contains("no refiner"), "{stderr}");
    // A refiner's simulated error is refused outside (0, 180] by file, field and value.
    std::fs::write(&refiner_config, format!("{text}\nperturb_deg = 0.0\n")).unwrap();
    let bad = dir.join("bad-refiner");
    let (code, _, stderr) =
        posebench(&["train", refiner_config.to_str().unwrap(), "--out", bad.to_str().unwrap()]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("refiner.toml") && stderr.contains("perturb_deg = 0"), "{stderr}");
}

#[test]
fn flow_is_the_network_alone_and_the_hybrid_has_its_own_id() {
    // A setting that brings the geometric fit in is refused under `flow`, and the hybrid's
    // committed model is refused without it.
    // (A gravity-frame model refused as the hybrid: `a_short_training_lowers_the_loss_and_resumes_to_the_same_weights`.)
    for set in ["box=fitted", "refine=snap"] {
        let (code, _, stderr, run_dir) = run_smoke("flow", &["--flow-set", set], &format!("flow-id-{set}"));
        assert_eq!(code, 2, "{set}: {stderr}");
        assert!(stderr.contains("run it as --predictor geometric+flow"), "{stderr}");
        assert!(!run_dir.exists(), "nothing may be written");
    }
    let (code, stdout, stderr, out) = run_smoke("geometric+flow", &[], "flow-hybrid");
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let m = read_json(&out.join("metrics.json"));
    assert_eq!(m["predictor"]["id"], "geometric+flow", "{}", m["predictor"]);
    // A working predictor, not chance: 0.197 at this commit (0.2 and more before the smoke suite's
    // kitchen got its drawer front and door, thin panels the fit sizes worst).
    assert!(m["summary"]["AUC_IoU25"].as_f64().unwrap() > 0.15, "{}", m["summary"]);
}

#[test]
fn a_bad_holdout_category_or_flow_setting_is_refused_by_name() {
    let dir = tempdir("flow-holdout");
    let config = dir.join("holdout.toml");
    let text = flow_config_text();
    // `bottle` is a zero-shot category: it cannot be held out of data it never enters.
    let text =
        text.replace("validation_scenes = 20", "validation_scenes = 20\nholdout_categories = [\"bottle\"]");
    std::fs::write(&config, text).unwrap();
    let out = dir.join("model");
    let (code, _, stderr) = posebench(&["train", config.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("holdout_categories") && stderr.contains("\"bottle\""), "{stderr}");
    // Bad settings are refused by name, a refiner's setting on a stage no refiner follows too (the
    // committed refiner is the last stage).
    for (set, want) in [
        ("box=huge", "box=huge"),
        ("refine_views=0", "at least 1"),
        ("refine_view_deg=120", "(0, 90]"),
        ("refiner.refine_views=4", "no refiner"),
        ("refiner.refiner.steps=3", "no refiner at that stage"),
    ] {
        let (code, _, stderr, _) = run_smoke("flow", &["--flow-set", set], "flow-bad-set");
        assert_eq!(code, 2, "{set}: {stderr}");
        assert!(stderr.contains(set) && stderr.contains(want), "{set}: {stderr}");
    }
}

#[test]
fn the_committed_configs_are_the_ones_the_weights_were_trained_with_and_run_with() {
    // An inference setting re-chosen without retraining must change both files.
    for (config, weights) in
        [("flow", "flow"), ("flow-refiner", "flow-refiner"), ("geometric-flow", "geometric-flow")]
    {
        let text = std::fs::read_to_string(common::root().join(format!("configs/{config}.toml"))).unwrap();
        let file: posebench::train::TrainFile = toml::from_str(&text).unwrap();
        let meta = read_json(&common::root().join(format!("predictor/weights/{weights}.json")));
        assert_eq!(meta["name"], file.name.as_str());
        assert_eq!(posebench_predictor::flow::config_from_meta(&meta).unwrap(), file.model);
        let data: posebench::train::DataConfig = serde_json::from_value(meta["data"].clone()).unwrap();
        assert_eq!(data, file.data);
        let train: posebench_predictor::flow::train::TrainConfig =
            serde_json::from_value(meta["train"].clone()).unwrap();
        assert_eq!(train, file.train);
        let (val, chance) =
            (meta["validation_rot_err_deg"].as_f64().unwrap(), meta["chance_rot_err_deg"].as_f64().unwrap());
        assert!(val < chance, "{weights}: validation rotation error {val}° vs chance {chance}°");
    }
}
