//! The Kubernetes template, validated offline: its YAML (read by PyYAML, the tools environment's)
//! has the fields a `batch/v1` Indexed Job needs, with the types and relations the API server
//! checks (completions and parallelism positive, the shard count in the command equal to
//! `completions`, a restart policy a Job accepts); and its container command, run through `sh -c`
//! with `JOB_COMPLETION_INDEX` set to each index as the pods would, gives shards that merge to the
//! unsharded run: the template's indexing is the `--shard` flag's code path. (The Slurm template
//! runs on a real cluster in `.ci/run`: `scripts/slurm-check.sh`.)

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{posebench, read_json, root, strip_timing, tempdir};
use serde_json::Value;
use std::process::Command;

fn template() -> Value {
    let out = Command::new("python3")
        .args(["-c", "import json, sys, yaml; json.dump(yaml.safe_load(open(sys.argv[1])), sys.stdout)"])
        .arg(root().join("deploy/k8s-indexed-job.yaml"))
        .output()
        .expect("python3 runs");
    assert!(out.status.success(), "PyYAML: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn the_kubernetes_template_is_a_valid_indexed_job_whose_pods_shard_like_the_flag() {
    let job = template();
    assert_eq!(job["apiVersion"], "batch/v1");
    assert_eq!(job["kind"], "Job");
    let name = job["metadata"]["name"].as_str().unwrap();
    assert!(
        name.len() <= 63 && name.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-'),
        "metadata.name {name:?}: a DNS label"
    );
    let spec = &job["spec"];
    assert_eq!(spec["completionMode"], "Indexed");
    let n = spec["completions"].as_u64().expect("spec.completions: an integer");
    let parallelism = spec["parallelism"].as_u64().expect("spec.parallelism: an integer");
    assert!(n >= 1 && (1..=n).contains(&parallelism), "completions {n}, parallelism {parallelism}");
    assert!(spec["backoffLimitPerIndex"].as_u64().is_some(), "backoffLimitPerIndex: an integer");
    let pod = &spec["template"]["spec"];
    assert!(["Never", "OnFailure"].contains(&pod["restartPolicy"].as_str().unwrap()), "{pod}");
    let containers = pod["containers"].as_array().unwrap();
    assert_eq!(containers.len(), 1);
    let c = &containers[0];
    assert!(c["name"].is_string() && c["image"].is_string());
    let mounts: Vec<&str> =
        c["volumeMounts"].as_array().unwrap().iter().map(|m| m["name"].as_str().unwrap()).collect();
    let volumes: Vec<&str> =
        pod["volumes"].as_array().unwrap().iter().map(|v| v["name"].as_str().unwrap()).collect();
    assert!(mounts.iter().all(|m| volumes.contains(m)), "every mount names a volume: {mounts:?} {volumes:?}");
    assert_eq!(c["command"], serde_json::json!(["/bin/sh", "-c"]));
    let script = c["args"].as_array().unwrap()[0].as_str().unwrap().to_owned();
    assert!(
        script.contains(&format!("--shard ${{JOB_COMPLETION_INDEX}}/{n}")),
        "the shard count is completions: {script}"
    );

    // The pods' command on the smoke suite, a folder of this test's, the binary under test.
    let runs = tempdir("k8s");
    let script = script
        .replace("suites/zero-shot-20.toml", "suites/smoke.toml")
        .replace("/runs/zs20", runs.to_str().unwrap())
        .replace("posebench run", &format!("{} -q run", env!("CARGO_BIN_EXE_posebench")));
    for index in 0..n {
        let status = Command::new("/bin/sh")
            .args(["-c", &script])
            .env("JOB_COMPLETION_INDEX", index.to_string())
            .current_dir(root())
            .stdout(std::process::Stdio::null())
            .status()
            .unwrap();
        assert!(status.success(), "pod {index}: {status}");
    }
    let shards: Vec<String> = (0..n).map(|i| runs.join(format!("shard-{i}")).display().to_string()).collect();
    let merged = runs.join("merged");
    let mut args = vec!["merge"];
    args.extend(shards.iter().map(String::as_str));
    args.extend(["--out", merged.to_str().unwrap()]);
    let (code, stdout, stderr) = posebench(&args);
    assert_eq!(code, 0, "{stdout}{stderr}");
    let full = runs.join("unsharded");
    let (code, stdout, stderr) = posebench(&[
        "-q",
        "run",
        "suites/smoke.toml",
        "--predictor",
        "geometric",
        "--out",
        full.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    assert_eq!(
        strip_timing(read_json(&merged.join("metrics.json"))),
        strip_timing(read_json(&full.join("metrics.json")))
    );
}
