//! End-to-end tests of sequence suites (`[sequence]`): the oracle has no jitter, independent
//! per-frame noise of known size has the jitter theory gives, the outputs show the sequence
//! (metrics with intervals, stability.json, report.md, report.html, an MCAP that plays at the
//! sequence's rate), shards merge to the same numbers, and a bad `[sequence]` is exit 2 naming it.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{fresh_dir, posebench, read_json, strip_timing, tempdir};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn run(suite: &str, extra: &[&str], name: &str) -> (PathBuf, Value) {
    let out = fresh_dir(name);
    let mut args = vec!["run", suite, "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    let (code, stdout, stderr) = posebench(&args);
    assert_eq!(code, 0, "{stdout}{stderr}");
    let m = read_json(&out.join("metrics.json"));
    (out, m)
}

fn num(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("{key} in {v}"))
}

#[test]
fn the_oracle_has_no_jitter_and_every_output_shows_the_sequence() {
    let (out, m) =
        run("suites/sequence-smoke.toml", &["--predictor", "oracle", "--record"], "sequence-oracle");
    let st = &m["stability"];
    let s = &st["summary"];
    assert!(num(s, "n_objects") >= 6.0 && num(s, "n_pairs") >= 40.0, "{s}");
    // Rounding only: the estimate is the truth re-expressed in each camera.
    assert!(num(s, "rot_jitter_rms_deg") < 1e-5 && num(s, "rot_jitter_p95_deg") < 1e-5, "{s}");
    assert!(num(s, "trans_jitter_rms_mm") < 1e-9 && num(s, "trans_jitter_p95_mm") < 1e-9, "{s}");
    assert_eq!((num(s, "size_jitter_rms_pct"), num(s, "flip_rate_pct")), (0.0, 0.0));
    for k in ["rot_jitter_rms_deg", "trans_jitter_rms_mm", "flip_rate_pct"] {
        assert!(s["intervals_95"][k].is_array(), "{k}: {s}");
    }
    assert_eq!(st["per_domain"].as_object().unwrap().len(), 3);
    assert!(!st["per_category"].as_object().unwrap().is_empty());
    assert_eq!(st["flip_threshold_deg"], 20.0);
    // Per-frame accuracy as usual: every frame a view of the main camera.
    let objects = read_json(&out.join("objects.json"));
    let views: std::collections::BTreeSet<&str> =
        objects.as_array().unwrap().iter().map(|o| o["view"].as_str().unwrap()).collect();
    for k in 0..12 {
        assert!(views.iter().any(|v| v.ends_with(&format!("@{k:03}"))), "frame {k}: {views:?}");
    }
    assert!((num(&m["summary"], "deg_mean")) < 1e-3);
    let rows = read_json(&out.join("stability.json"));
    let rows = rows.as_array().unwrap();
    assert_eq!(rows.len() as f64, num(s, "n_objects"));
    assert!(rows.iter().all(|r| r["pairs"].as_u64().unwrap() >= 1 && r["symmetry"].is_string()));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("## Temporal stability") && md.contains("12 frames at 15 Hz, orbit 20°"), "{md}");
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("<h2>Temporal stability</h2>") && html.contains("Rotation error per frame"));
    assert!(html.contains(&format!("instance {}", st["plotted"]["instance_id"])));

    // The recording: one camera per scene, its frames 1/15 s apart (the Python `mcap` reader).
    let script = r#"
import json, sys
from mcap.reader import make_reader
with open(sys.argv[1], "rb") as f:
    times = {}
    for schema, channel, message in make_reader(f).iter_messages(topics=None):
        if channel.topic.endswith("/rgb"):
            times.setdefault(channel.topic, []).append(message.log_time)
print(json.dumps(times))
"#;
    let py = Command::new("python3")
        .args(["-c", script, out.join("recording.mcap").to_str().unwrap()])
        .output()
        .expect("python3 runs");
    assert!(py.status.success(), "{}", String::from_utf8_lossy(&py.stderr));
    let times: Value = serde_json::from_slice(&py.stdout).unwrap();
    let times = times.as_object().unwrap();
    assert_eq!(times.len(), 3, "one RGB topic per scene: {:?}", times.keys());
    for (topic, t) in times {
        let t: Vec<u64> = t.as_array().unwrap().iter().map(|x| x.as_u64().unwrap()).collect();
        assert_eq!(t.len(), 12, "{topic}");
        for w in t.windows(2) {
            assert!((w[1] - w[0]).abs_diff(66_666_667) <= 1, "{topic}: {t:?}");
        }
    }
}

/// Pooled RMS of one stability key over rows, weighting each object by its pairs.
fn pooled(rows: &[&Value], key: &str) -> f64 {
    let (s, n) = rows.iter().fold((0.0, 0.0), |(s, n), r| {
        let p = num(r, "pairs");
        (s + num(r, key).powi(2) * p, n + p)
    });
    (s / n).sqrt()
}

#[test]
fn independent_noise_has_the_jitter_theory_gives() {
    // A handheld camera, so that the camera's own motion is taken out too.
    let dir = tempdir("sequence-noise-suite");
    let suite = dir.join("noise.toml");
    let mut text = String::from(
        "name = 'noise'\nseed = 7\nsplit = 'zero_shot'\n[perception]\ndepth_model = 'perfect'\nsegmenter = 'perfect'\n\
         [sequence]\nframes = 24\nrate_hz = 10\ncamera = 'handheld'\nshake_mm = 8\nshake_deg = 2\n",
    );
    for d in ["supermarket", "household", "logistics"] {
        text.push_str(&format!("[[scenes]]\ndomain = '{d}'\ncount = 2\nobjects = 10\n"));
    }
    std::fs::write(&suite, text).unwrap();
    let (sigma_deg, sigma_m, sigma_rel) = (2.0f64, 0.004f64, 0.03f64);
    let (out, _) = run(
        suite.to_str().unwrap(),
        &["--predictor", "oracle", "--oracle-noise", "2,0.004,0.03", "--bootstrap", "0"],
        "sequence-noise",
    );
    let rows = read_json(&out.join("stability.json"));
    let all: Vec<&Value> = rows.as_array().unwrap().iter().collect();
    let pairs: f64 = all.iter().map(|r| num(r, "pairs")).sum();
    assert!(pairs >= 300.0, "{pairs} pairs");
    // Two independent draws differ by: √6·σ in translation (3 axes), √2·σ relative in size, √2·σ in
    // rotation for an object with no continuous symmetry (at σ = 2° no other element of a discrete
    // group is nearer), √(2/3)·√2·σ for a cone or cylinder (only the axis's tilt counts).
    let within = |got: f64, want: f64, tol: f64, what: &str| {
        assert!((got / want - 1.0).abs() < tol, "{what}: {got} vs theory {want}");
    };
    within(pooled(&all, "trans_jitter_rms_mm"), 6f64.sqrt() * sigma_m * 1e3, 0.10, "translation");
    within(pooled(&all, "size_jitter_rms_pct"), 2f64.sqrt() * sigma_rel * 100.0, 0.12, "size");
    let continuous = |r: &&Value| {
        let s = r["symmetry"].as_str().unwrap();
        s.ends_with("cone") || s.ends_with("cylinder")
    };
    let discrete: Vec<&Value> =
        all.iter().copied().filter(|r| !continuous(r) && r["symmetry"] != "any").collect();
    let round: Vec<&Value> = all.iter().copied().filter(continuous).collect();
    assert!(discrete.len() >= 5 && round.len() >= 3, "{} discrete, {} round", discrete.len(), round.len());
    within(pooled(&discrete, "rot_jitter_rms_deg"), 2f64.sqrt() * sigma_deg, 0.12, "rotation");
    within(pooled(&round, "rot_jitter_rms_deg"), (4.0f64 / 3.0).sqrt() * sigma_deg, 0.15, "axis tilt");
    assert_eq!(all.iter().map(|r| num(r, "flip_rate_pct")).sum::<f64>(), 0.0);
}

#[test]
fn the_hybrid_warm_started_from_the_last_frame_jitters_less_at_the_same_accuracy() {
    // The warm start was chosen with flow-v4, now `geometric+flow` (reports/stability.md); the
    // network alone (`flow`, flow-v5) jitters more with it (reports/flow.md).
    let suite = "suites/sequence-smoke.toml";
    let (cold_dir, cold) = run(suite, &["--predictor", "geometric+flow"], "sequence-flow-cold");
    let (dir, warm) =
        run(suite, &["--predictor", "geometric+flow", "--flow-set", "warm_start=true"], "sequence-flow-warm");
    let rot = |m: &Value| num(&m["stability"]["summary"], "rot_jitter_rms_deg");
    assert!(rot(&warm) < 0.7 * rot(&cold), "warm {} vs cold {}", rot(&warm), rot(&cold));
    let deg = |m: &Value| num(&m["summary"], "deg_mean");
    assert!((deg(&warm) - deg(&cold)).abs() < 5.0, "warm {} vs cold {}", deg(&warm), deg(&cold));
    let resolved = std::fs::read_to_string(dir.join("config.resolved.toml")).unwrap();
    assert!(resolved.contains("--flow-set warm_start=true"), "{resolved}");
    // `compare` checks the stability numbers too, paired: going back to the cold start regresses.
    let (c, w) = (cold_dir.to_str().unwrap(), dir.to_str().unwrap());
    let (code, stdout, stderr) = posebench(&["compare", c, w]);
    assert_eq!(code, 0, "cold → warm: {stdout}{stderr}");
    assert!(stdout.contains("stability.per_domain.household.flip_rate_pct"), "{stdout}");
    let (code, stdout, _) = posebench(&["compare", w, c]);
    assert_eq!(code, 1, "warm → cold: {stdout}");
    let line = stdout.lines().find(|l| l.contains("| stability.rot_jitter_rms_deg ")).unwrap();
    assert!(line.contains("REGRESSED"), "{line}");
}

#[test]
fn shards_merge_to_the_unsharded_stability() {
    let suite = "suites/sequence-smoke.toml";
    let (_, whole) = run(suite, &["--predictor", "geometric"], "sequence-whole");
    let shard = |i: u32| {
        run(suite, &["--predictor", "geometric", "--shard", &format!("{i}/2")], &format!("sequence-shard{i}"))
            .0
    };
    let (a, b) = (shard(0), shard(1));
    let merged = fresh_dir("sequence-merged");
    let (code, stdout, stderr) =
        posebench(&["merge", a.to_str().unwrap(), b.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    let m = read_json(&merged.join("metrics.json"));
    assert!(whole["stability"]["summary"]["n_pairs"].as_u64().unwrap() > 0);
    assert_eq!(strip_timing(m)["stability"], strip_timing(whole)["stability"]);
    let md = std::fs::read_to_string(merged.join("report.md")).unwrap();
    assert!(md.contains("12 frames at 15 Hz, orbit 20°"));
}

#[test]
fn an_external_predictor_gets_each_sequence_in_order_with_its_frames() {
    let cmd = "exec:python3 tests/fixtures/sequence_logger.py";
    let (out, m) = run("suites/sequence-smoke.toml", &["--predictor", cmd], "sequence-exec");
    let log = std::fs::read_to_string(out.join("predictor_io/predictor.stderr.log")).unwrap();
    let lines: Vec<Value> = log.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines[0]["hello"]["tracking"], 1, "{log}");
    let mut last: std::collections::BTreeMap<String, i64> = Default::default();
    let mut order: Vec<String> = Vec::new();
    for l in &lines[1..] {
        let s = &l["sequence"];
        let id = s["id"].as_str().unwrap().to_owned();
        let k = s["frame_index"].as_i64().unwrap();
        assert_eq!(s["frames"], 12);
        assert!((s["timestamp_s"].as_f64().unwrap() - k as f64 / 15.0).abs() < 1e-12);
        assert!(l["view"].as_str().unwrap().ends_with(&format!("@{k:03}")), "{l}");
        // In order within a sequence, one sequence after another.
        assert!(last.get(&id).is_none_or(|&p| k > p), "{log}");
        if order.last() != Some(&id) {
            assert!(!order.contains(&id), "sequence {id} resumed after another: {log}");
            order.push(id.clone());
        }
        last.insert(id, k);
    }
    assert_eq!(order.len(), 3);
    // No estimate at all: every evaluated object is missing, and there is no pair to measure.
    assert_eq!(m["summary"]["n_missing"], m["summary"]["n_objects"]);
    assert!(m.get("stability").is_none());
}

#[test]
fn a_bad_sequence_is_exit_2_naming_file_and_key() {
    let dir = tempdir("sequence-bad");
    let suite: &Path = &dir.join("bad.toml");
    std::fs::write(
        suite,
        "name = 'x'\nseed = 1\nsplit = 'zero_shot'\n[sequence]\nframes = 8\nrate_hz = 10\ncamera = 'orbit'\nshake_mm = 3\n\
         [[scenes]]\ndomain = 'household'\ncount = 1\nobjects = 3\n",
    )
    .unwrap();
    let out = dir.join("out");
    let (code, _, stderr) =
        posebench(&["run", suite.to_str().unwrap(), "--predictor", "oracle", "--out", out.to_str().unwrap()]);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains("bad.toml") && stderr.contains("sequence.shake_mm") && stderr.contains("handheld"),
        "{stderr}"
    );
}
