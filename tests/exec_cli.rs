//! External predictors through the process protocol, tested against real separate processes: the
//! numpy reference client (over stdin/stdout and over TCP), an unruly predictor that misbehaves in
//! every documented way, and one that never starts.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{fresh_dir as tempdir, posebench as run, root};
use serde_json::Value;
use std::io::BufRead;
use std::path::PathBuf;
use std::process::{Command, Stdio};

fn json(path: PathBuf) -> Value {
    common::read_json(&path)
}

#[test]
fn the_numpy_reference_client_runs_the_smoke_benchmark() {
    let out = tempdir("numpy");
    let (code, stdout, stderr) = run(&[
        "run",
        "suites/smoke.toml",
        "--predictor",
        "exec:python3 examples/python/posebench_client.py",
        "--out",
        out.to_str().unwrap(),
        "--name",
        "numpy-baseline",
        "--progress",
        "json",
    ]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    let m = json(out.join("metrics.json"));
    assert_eq!(m["predictor"]["id"], "numpy-baseline", "--name names the results");
    assert!(stdout.contains("| numpy-baseline "), "{stdout}");
    let scored: Vec<Value> = stderr
        .lines()
        .filter_map(|l| serde_json::from_str::<Value>(l).ok())
        .filter(|v| v["progress"] == "scored")
        .collect();
    assert_eq!(scored.len(), 3, "one progress line per scored scene: {stderr}");
    assert_eq!(scored[2]["done"], 3);
    assert_eq!(scored[2]["total"], 3);
    let auc = m["summary"]["AUC_IoU25"].as_f64().unwrap();
    assert!(auc > 0.1, "a real baseline: AUC@25 = {auc}");
    assert!(m["summary"]["n_objects"].as_u64().unwrap() > 20);
    assert!(
        out.join("predictor_io/frame_000001/depth.npy").is_file(),
        "frame files are written for the client"
    );
}

#[test]
fn the_same_client_as_a_tcp_server_gives_the_same_numbers() {
    let mut server = Command::new("python3")
        .args(["examples/python/posebench_client.py", "--tcp", "0"])
        .current_dir(root())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut port = String::new();
    std::io::BufReader::new(server.stdout.as_mut().unwrap()).read_line(&mut port).unwrap();
    let (a, b) = (tempdir("tcp"), tempdir("tcp-exec"));
    let id = format!("tcp:127.0.0.1:{}", port.trim());
    let (code, stdout, stderr) =
        run(&["run", "suites/smoke.toml", "--predictor", &id, "--out", a.to_str().unwrap()]);
    let _ = server.kill();
    let _ = server.wait();
    assert_eq!(code, 0, "{stdout}{stderr}");
    let (code, _, stderr) = run(&[
        "run",
        "suites/smoke.toml",
        "--predictor",
        "exec:python3 examples/python/posebench_client.py",
        "--out",
        b.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let (ma, mb) = (json(a.join("metrics.json")), json(b.join("metrics.json")));
    assert_eq!(ma["summary"]["AUC_IoU50"], mb["summary"]["AUC_IoU50"]);
    assert_eq!(ma["summary"]["deg_mean"], mb["summary"]["deg_mean"]);
}

#[test]
fn an_unruly_predictor_is_recorded_restarted_and_the_run_goes_on() {
    let out = tempdir("unruly");
    std::fs::create_dir_all(&out).unwrap();
    let counter = out.join("calls.txt");
    let cmd = format!("exec:python3 tests/fixtures/unruly_predictor.py {}", counter.display());
    let (code, stdout, stderr) = run(&[
        "run",
        "suites/smoke.toml",
        "--predictor",
        &cmd,
        "--predictor-timeout-s",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "finished, with failures recorded: {stdout}{stderr}");
    let objects = json(out.join("objects.json"));
    let reasons: Vec<String> =
        objects.as_array().unwrap().iter().filter_map(|o| o["failure"].as_str().map(str::to_owned)).collect();
    for needle in
        ["garbage reply", "NaN", "not a rotation", "no prediction for this instance", "no reply within 2.0 s"]
    {
        assert!(reasons.iter().any(|r| r.contains(needle)), "no failure mentions {needle:?}: {reasons:?}");
    }
    let manifest = json(out.join("manifest.json"));
    let events = manifest["predictor_events"].as_array().unwrap();
    assert!(events.iter().any(|e| e.as_str().unwrap().contains("closed its output")), "{events:?}");
    assert!(events.iter().any(|e| e.as_str().unwrap().contains("unknown instance ids")), "{events:?}");
    assert_eq!(manifest["failed_scenes"].as_array().unwrap().len(), 0, "every scene ran");
    let log = std::fs::read_to_string(out.join("predictor_io/predictor.stderr.log")).unwrap();
    assert!(log.contains("call 1"), "stderr goes to the run log");
}

#[test]
fn a_predictor_that_never_starts_gives_up_after_bounded_restarts() {
    let out = tempdir("dead");
    // A timeout far above the run's own length: a start that waited for it instead of seeing the
    // process exit would show as a timeout event (and a run of minutes), whatever the machine's speed.
    let (code, stdout, stderr) = run(&[
        "run",
        "suites/smoke.toml",
        "--predictor",
        "exec:exit 7",
        "--predictor-timeout-s",
        "600",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{stdout}{stderr}");
    let objects = json(out.join("objects.json"));
    let objects = objects.as_array().unwrap();
    assert!(!objects.is_empty());
    assert!(objects.iter().all(|o| o["failure"].is_string()));
    assert!(
        objects.iter().any(|o| o["failure"].as_str().unwrap().contains("gave up after 3 restarts")),
        "{objects:?}"
    );
    let manifest = json(out.join("manifest.json"));
    let events = manifest["predictor_events"].as_array().unwrap();
    assert!(!events.is_empty() && events.len() <= 8, "restarts are bounded: {events:?}");
    assert!(
        events.iter().all(|e| !e.as_str().unwrap().contains("no reply within")),
        "the exit is seen, not waited out: {events:?}"
    );
    // Frames are written only for calls while restarts remain (at most 4), then the log.
    let files = std::fs::read_dir(out.join("predictor_io")).unwrap().count();
    assert!(files <= 5, "{files} files in predictor_io: the calls after giving up wrote frames");
}
