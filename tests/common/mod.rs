//! Helpers shared by the end-to-end tests: the repository root, the shared folder, running the real
//! `posebench` binary, and fresh temporary folders.

#![allow(dead_code)]

use std::path::PathBuf;
use std::process::Command;

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The `shared/` folder beside the repository (or `POSEBENCH_SHARED`).
pub fn shared() -> PathBuf {
    std::env::var_os("POSEBENCH_SHARED").map(PathBuf::from).unwrap_or_else(|| root().join("../shared"))
}

/// Runs the binary from the repository root: `(exit code, stdout, stderr)`.
pub fn posebench(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_posebench"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `posebench run` flags for ideal sensors (rendered depth and visible masks), for tests of the
/// stages after perception: the suites' degraded segmenter misses objects and their depth errs.
pub const IDEAL_SENSORS: [&str; 4] = ["--depth-model", "perfect", "--segmenter", "perfect"];

/// Reads a JSON file, panicking with its path when it is missing or malformed.
pub fn read_json(path: &std::path::Path) -> serde_json::Value {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_slice(&bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A fresh (removed, not created) temporary folder unique to this test process.
pub fn fresh_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("posebench-e2e-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A fresh temporary folder, created.
pub fn tempdir(name: &str) -> PathBuf {
    let d = fresh_dir(name);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// A metrics file without its timing fields (`time_ms_per_object` at every level), for comparing
/// runs that must agree in everything else.
pub fn strip_timing(mut m: serde_json::Value) -> serde_json::Value {
    fn walk(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(o) => {
                o.remove("time_ms_per_object");
                o.values_mut().for_each(walk);
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(walk),
            _ => {}
        }
    }
    walk(&mut m);
    m
}
