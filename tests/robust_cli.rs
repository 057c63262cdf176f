//! End-to-end tests of runs meeting the world: Ctrl-C, a second run into a folder in use, and
//! output folders that are read-only or full.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{fresh_dir, posebench as run, read_json, root, strip_timing, tempdir};
use std::io::BufRead;
use std::path::Path;
use std::process::{Command, Stdio};

/// The smoke run with `geometric` into `out`, with `extra` flags: (exit code, stdout, stderr).
fn smoke_into(out: &Path, extra: &[&str]) -> (i32, String, String) {
    let mut args =
        vec!["run", "suites/smoke.toml", "--predictor", "geometric", "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    run(&args)
}

/// Starts the smoke run with JSON progress, sends `signals` SIGINTs once the first scene is
/// scored, and returns the exit code and stderr.
fn interrupted_smoke(out: &Path, signals: usize) -> (i32, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_posebench"))
        .args(["run", "suites/smoke.toml", "--predictor", "geometric", "--progress", "json"])
        .arg("--out")
        .arg(out)
        .current_dir(root())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stderr = String::new();
    let mut sent = false;
    for line in std::io::BufReader::new(child.stderr.take().unwrap()).lines() {
        let line = line.unwrap();
        if !sent && line.contains(r#""progress":"scored""#) {
            for _ in 0..signals {
                let kill = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
                assert!(kill.success());
                std::thread::sleep(std::time::Duration::from_millis(50));
            }
            sent = true;
        }
        stderr.push_str(&line);
        stderr.push('\n');
    }
    assert!(sent, "no scene was scored: {stderr}");
    (child.wait().unwrap().code().unwrap_or(-1), stderr)
}

#[test]
fn ctrl_c_keeps_the_finished_scenes_and_resume_completes_the_run() {
    let full_dir = tempdir("sigint-full");
    let (code, stdout, stderr) = smoke_into(&full_dir, &[]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    let out = fresh_dir("sigint");
    let (code, stderr) = interrupted_smoke(&out, 1);
    assert_eq!(code, 130, "Ctrl-C: 128 + SIGINT\n{stderr}");
    assert!(stderr.contains("--resume completes the run"), "{stderr}");
    let manifest = read_json(&out.join("manifest.json"));
    let stop = &manifest["interrupted"];
    assert_eq!(stop["cause"], "SIGINT", "{manifest}");
    let done = stop["scenes_done"].as_u64().unwrap();
    assert!((1..3).contains(&done), "the scene in flight finishes, the next does not start: {stop}");
    assert_eq!(stop["scenes_total"], 3);
    assert!(!out.join(".posebench.lock").exists(), "the lock is released");
    let (code, stdout, stderr) = smoke_into(&out, &["--resume"]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    let manifest = read_json(&out.join("manifest.json"));
    assert_eq!(manifest["resumed_scenes"].as_u64(), Some(done));
    assert!(manifest.get("interrupted").is_none());
    assert_eq!(
        strip_timing(read_json(&out.join("metrics.json"))),
        strip_timing(read_json(&full_dir.join("metrics.json")))
    );
}

#[test]
fn a_second_ctrl_c_ends_the_run_at_once() {
    let out = fresh_dir("sigint-twice");
    let (code, stderr) = interrupted_smoke(&out, 2);
    assert_eq!(code, 130, "{stderr}");
    assert!(!out.join("metrics.json").exists(), "nothing written after the second signal");
    assert!(out.join("scenes/supermarket-00/result.json").is_file(), "the first scene is kept");
}

#[test]
fn a_second_run_into_a_folder_in_use_is_refused_naming_the_holder() {
    let out = tempdir("locked");
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap().trim().to_owned();
    // This test process stands in for a live run.
    let holder = serde_json::json!({
        "pid": std::process::id(), "host": host, "command": "posebench run (the other one)", "since_unix_s": 1
    });
    std::fs::write(out.join(".posebench.lock"), holder.to_string()).unwrap();
    let (code, stdout, stderr) = smoke_into(&out, &[]);
    assert_eq!(code, 2, "{stdout}{stderr}");
    assert!(stderr.contains(&format!("in use by another run (process {}", std::process::id())), "{stderr}");
    assert!(stderr.contains("the other one"), "{stderr}");
    assert!(!out.join("scenes").exists(), "nothing ran");
}

#[test]
fn a_merge_into_a_folder_in_use_or_into_its_own_input_is_refused() {
    let shard = tempdir("merge-input");
    let (code, stdout, stderr) = smoke_into(&shard, &["--shard", "0/3"]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    let merge = |out: &std::path::Path| {
        let o = Command::new(env!("CARGO_BIN_EXE_posebench"))
            .args(["merge"])
            .arg(&shard)
            .arg("--out")
            .arg(out)
            .current_dir(root())
            .output()
            .unwrap();
        (o.status.code(), String::from_utf8_lossy(&o.stderr).into_owned())
    };
    let (code, stderr) = merge(&shard);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("is one of the folders merged"), "{stderr}");
    let out = tempdir("merge-locked");
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap().trim().to_owned();
    let holder = serde_json::json!({
        "pid": std::process::id(), "host": host, "command": "posebench run (busy)", "since_unix_s": 1
    });
    std::fs::write(out.join(".posebench.lock"), holder.to_string()).unwrap();
    let (code, stderr) = merge(&out);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("busy") && !out.join("metrics.json").exists(), "{stderr}");
    std::fs::remove_file(out.join(".posebench.lock")).unwrap();
    let (code, stderr) = merge(&out);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(
        out.join("metrics.json").is_file() && !out.join(".posebench.lock").exists(),
        "the lock is released"
    );
}

/// A tmpfs of `size` at a fresh folder, or `None` where this machine does not allow mounting.
struct Mount(std::path::PathBuf);

impl Mount {
    fn tmpfs(name: &str, size: &str) -> Option<Mount> {
        let d = tempdir(name);
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(&d)
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        if !ok {
            eprintln!("skipped: cannot mount a tmpfs here (not root, or no mount permission)");
        }
        ok.then_some(Mount(d))
    }
}

impl Drop for Mount {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

#[test]
fn a_read_only_or_full_folder_is_an_error_before_any_work() {
    let Some(m) = Mount::tmpfs("ro-full", "256k") else { return };
    // Full: fill it up, then ask for a run there.
    let filler = m.0.join("filler");
    let _ = std::fs::write(&filler, vec![0u8; 512 * 1024]);
    let out = m.0.join("run");
    let (code, stdout, stderr) = smoke_into(&out, &[]);
    assert_eq!(code, 2, "{stdout}{stderr}");
    assert!(stderr.contains("cannot write there") && stderr.contains("No space left"), "{stderr}");
    // Read-only.
    std::fs::remove_file(&filler).unwrap();
    let remount = Command::new("mount").args(["-o", "remount,ro"]).arg(&m.0).status().unwrap();
    assert!(remount.success());
    let (code, stdout, stderr) = smoke_into(&out, &[]);
    assert_eq!(code, 2, "{stdout}{stderr}");
    assert!(stderr.contains("Read-only file system"), "{stderr}");
    assert!(stderr.contains(out.to_str().unwrap()), "the message names the folder: {stderr}");
}

#[test]
fn a_folder_that_fills_up_during_the_run_keeps_what_was_written_and_says_what_was_not() {
    // Room for the probe and a scene or two, not for the whole run.
    let Some(m) = Mount::tmpfs("fills-up", "250k") else { return };
    let out = m.0.join("run");
    let (code, stdout, stderr) = smoke_into(&out, &[]);
    assert_ne!(code, 0, "{stdout}{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(stderr.contains("No space left"), "the failed write is named: {stderr}");
    assert!(out.join("scenes/supermarket-00/result.json").is_file(), "the first scene's result was kept");
    assert!(stderr.contains("--resume"), "the way on is named: {stderr}");
    // Room made: the resumed run reuses what was kept and completes.
    // Kept: the scenes whose result and scene file were both written whole (a scene whose scene
    // file did not fit, or whose result records the failed write, is run again).
    let whole = |p: std::path::PathBuf| {
        std::fs::read(p).ok().and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
    };
    let kept = ["supermarket-00", "household-00", "logistics-00"]
        .iter()
        .filter(|s| {
            let dir = out.join("scenes").join(s);
            whole(dir.join("result.json")).is_some_and(|r| r["error"].is_null())
                && whole(dir.join("scene.json")).is_some()
        })
        .count();
    let grown = Command::new("mount").args(["-o", "remount,size=64m"]).arg(&m.0).status().unwrap();
    assert!(grown.success());
    let (code, stdout, stderr) = smoke_into(&out, &["--resume"]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    assert_eq!(read_json(&out.join("manifest.json"))["resumed_scenes"].as_u64(), Some(kept as u64));
}

#[test]
fn a_healthy_run_prints_no_error_line_even_without_a_runtime_folder() {
    // Mesa's drivers print `error: XDG_RUNTIME_DIR is invalid or not set` four times when the
    // variable is missing; the binary gives itself a private runtime folder first.
    let smoke = |flags: &[&str], name: &str| {
        let out = fresh_dir(name);
        let o = Command::new(env!("CARGO_BIN_EXE_posebench"))
            .args(flags)
            .args(["run", "suites/smoke.toml", "--predictor", "geometric", "--out"])
            .arg(&out)
            .env_remove("XDG_RUNTIME_DIR")
            .env_remove("RUST_LOG")
            .current_dir(root())
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(0));
        (String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
    };
    let (stdout, stderr) = smoke(&[], "healthy");
    assert!(stdout.contains("AUC@50"), "{stdout}");
    assert!(!stderr.to_ascii_lowercase().contains("error"), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "the header line only: {stderr}");
    // -q: the table and nothing else.
    let (stdout, stderr) = smoke(&["-q"], "healthy-quiet");
    assert!(stdout.contains("AUC@50"), "{stdout}");
    assert_eq!(stderr, "", "-q prints nothing on a healthy run");
    // -v: a line per scene.
    let (_, stderr) = smoke(&["-v"], "healthy-verbose");
    // Inside the run's and the scene's spans (which name the scene and the predictor).
    let done = stderr
        .lines()
        .filter(|l| l.contains("scene_id=") && l.contains("predictor_id=geometric") && l.contains(" done"));
    assert_eq!(done.count(), 3, "{stderr}");
    assert!(!stderr.to_ascii_lowercase().contains("error"), "{stderr}");
}
