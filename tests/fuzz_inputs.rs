//! Structure-aware fuzzing of every parser of outside input, on stable Rust: glTF/GLB, OBJ/MTL, the
//! asset manifest, suite TOML, `score` cases JSON and NOCS results, BOP results CSV (with its sizes
//! sidecar), and external-predictor protocol replies. Each case takes a real file of the corpus (the
//! shared asset pack, the committed suites, the reference vectors; small inline seeds where there is
//! no file) and applies a few mutations that a parser meets in practice: bit flips, interesting
//! bytes, deleted, duplicated or inserted runs, truncation, and numbers swapped for extreme ones
//! (`1e309`, `NaN`, `-1`, 2³²…). Properties: no panic, no hang (10 s a case), and a named error
//! or a valid result (a loaded mesh is finite and indexes its vertices; loaded cases score).
//! Peak resident memory of the whole run stays under 4 GiB.
//!
//! Bounded for CI (a fixed seed, `POSEBENCH_FUZZ_CASES` cases per target, default 48); a longer
//! exploration: `POSEBENCH_FUZZ_CASES=5000 POSEBENCH_FUZZ_SEED=$RANDOM cargo test --release -p
//! posebench --test fuzz_inputs`. A failure is shrunk to its smallest mutation list and kept in
//! `tests/fuzz_inputs.proptest-regressions`; each crash found is also a named regression test below.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use posebench_predictor::exec::reply_predictions;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestRunner};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// One change to a file's bytes.
#[derive(Clone, Debug)]
enum Mutation {
    Flip {
        at: u32,
        bit: u8,
    },
    Set {
        at: u32,
        byte: u8,
    },
    Delete {
        at: u32,
        len: u16,
    },
    Duplicate {
        at: u32,
        len: u16,
    },
    Insert {
        at: u32,
        bytes: Vec<u8>,
    },
    Truncate {
        at: u32,
    },
    /// Replace the number at or after `at` with `token`.
    Number {
        at: u32,
        token: &'static str,
    },
}

const INTERESTING: [u8; 12] = [0, 0xff, 0x7f, 0x80, b'"', b'{', b'}', b'[', b',', b'-', b'9', b'\n'];
const NUMBERS: [&str; 14] = [
    "-1",
    "0",
    "1e309",
    "-1e309",
    "NaN",
    "nan",
    "inf",
    "99999999999999999999",
    "4294967296",
    "4294967295",
    "-0",
    "1.5",
    "2147483648",
    "18446744073709551616",
];

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<u32>(), 0u8..8).prop_map(|(at, bit)| Mutation::Flip { at, bit }),
        (any::<u32>(), proptest::sample::select(INTERESTING.to_vec()))
            .prop_map(|(at, byte)| Mutation::Set { at, byte }),
        (any::<u32>(), 1u16..64).prop_map(|(at, len)| Mutation::Delete { at, len }),
        (any::<u32>(), 1u16..256).prop_map(|(at, len)| Mutation::Duplicate { at, len }),
        (any::<u32>(), proptest::collection::vec(any::<u8>(), 1..16))
            .prop_map(|(at, bytes)| Mutation::Insert { at, bytes }),
        any::<u32>().prop_map(|at| Mutation::Truncate { at }),
        (any::<u32>(), proptest::sample::select(NUMBERS.to_vec()))
            .prop_map(|(at, token)| Mutation::Number { at, token }),
        (any::<u32>(), proptest::sample::select(NUMBERS.to_vec()))
            .prop_map(|(at, token)| Mutation::Number { at, token }),
    ]
}

fn apply(bytes: &mut Vec<u8>, m: &Mutation) {
    let n = bytes.len();
    let pos = |at: u32| if n == 0 { 0 } else { at as usize % n };
    match m {
        Mutation::Flip { at, bit } if n > 0 => bytes[pos(*at)] ^= 1 << bit,
        Mutation::Set { at, byte } if n > 0 => bytes[pos(*at)] = *byte,
        Mutation::Delete { at, len } => {
            let a = pos(*at);
            bytes.drain(a..(a + *len as usize).min(n));
        }
        Mutation::Duplicate { at, len } => {
            let a = pos(*at);
            let run = bytes[a..(a + *len as usize).min(n)].to_vec();
            bytes.splice(a..a, run);
        }
        Mutation::Insert { at, bytes: b } => {
            let a = pos(*at);
            bytes.splice(a..a, b.iter().copied());
        }
        Mutation::Truncate { at } => bytes.truncate(pos(*at)),
        Mutation::Number { at, token } => {
            let Some(start) = (pos(*at)..n).find(|&i| bytes[i].is_ascii_digit()) else { return };
            let end = (start..n).find(|&i| !(bytes[i].is_ascii_digit() || bytes[i] == b'.')).unwrap_or(n);
            bytes.splice(start..end, token.bytes());
        }
        _ => {}
    }
}

/// A folder for one case: links to every file beside `seed` (so relative references such as a
/// glTF's `.bin` or an OBJ's `.mtl` resolve), and the mutated copy under the seed's own name.
fn case_dir(seed: &Path, bytes: &[u8]) -> (PathBuf, PathBuf) {
    static N: AtomicU64 = AtomicU64::new(0);
    let dir = std::env::temp_dir().join(format!(
        "posebench-fuzz-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::create_dir_all(&dir).unwrap();
    if let Some(parent) = seed.parent() {
        for e in std::fs::read_dir(parent).unwrap().flatten() {
            if e.file_name() != seed.file_name().unwrap() {
                let _ = std::os::unix::fs::symlink(e.path(), dir.join(e.file_name()));
            }
        }
    }
    let file = dir.join(seed.file_name().unwrap());
    std::fs::write(&file, bytes).unwrap();
    (dir, file)
}

/// Runs `check` on a thread: a panic or a run past 10 s fails the case with `what` named.
fn guarded(
    what: String,
    check: impl FnOnce() -> Result<(), String> + Send + 'static,
) -> Result<(), TestCaseError> {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(check));
        let _ = tx.send(r);
    });
    match rx.recv_timeout(Duration::from_secs(10)) {
        Ok(Ok(Ok(()))) => Ok(()),
        Ok(Ok(Err(problem))) => Err(TestCaseError::fail(format!("{what}: {problem}"))),
        Ok(Err(_)) => Err(TestCaseError::fail(format!("{what}: panicked"))),
        Err(_) => Err(TestCaseError::fail(format!("{what}: no answer within 10 s (a hang)"))),
    }
}

fn config() -> Config {
    let cases = std::env::var("POSEBENCH_FUZZ_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(48);
    let seed = std::env::var("POSEBENCH_FUZZ_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(20261217);
    Config {
        cases,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: Some(Box::new(proptest::test_runner::FileFailurePersistence::Direct(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../tests/fuzz_inputs.proptest-regressions"
        )))),
        ..Config::default()
    }
}

/// Fuzzes `parse` on mutations of the `seeds`; `parse` gets the mutated file's path.
fn fuzz(target: &str, seeds: Vec<PathBuf>, parse: fn(&Path) -> Result<(), String>) {
    assert!(!seeds.is_empty(), "{target}: no seed files");
    let corpus: Vec<(PathBuf, Vec<u8>)> =
        seeds.into_iter().map(|p| (p.clone(), std::fs::read(&p).unwrap())).collect();
    let mut runner = TestRunner::new(config());
    let strategy = (0..corpus.len(), proptest::collection::vec(mutation(), 1..6));
    let result = runner.run(&strategy, |(k, mutations)| {
        let (seed, original) = &corpus[k];
        let mut bytes = original.clone();
        mutations.iter().for_each(|m| apply(&mut bytes, m));
        let (dir, file) = case_dir(seed, &bytes);
        let what = format!("{target} on {} after {mutations:?}", seed.display());
        let r = guarded(what, move || parse(&file));
        let _ = std::fs::remove_dir_all(&dir);
        r
    });
    if let Err(e) = result {
        panic!("{target}: {e}");
    }
}

fn manifest() -> Vec<serde_json::Value> {
    let m = common::read_json(&common::shared().join("assets/manifest.json"));
    m.as_array().unwrap().clone()
}

/// The corpus of one format: manifest entries' files (up to `max_bytes` each, so a case stays fast).
fn asset_files(format: &[&str], ext: &[&str], max_bytes: u64) -> Vec<PathBuf> {
    let root = common::shared().join("assets");
    let mut out: Vec<PathBuf> = manifest()
        .iter()
        .filter(|e| format.contains(&e["format"].as_str().unwrap_or("")))
        .flat_map(|e| e["files"].as_array().cloned().unwrap_or_default())
        .filter_map(|f| f.as_str().map(|f| root.join(f)))
        .filter(|p| p.extension().is_some_and(|x| ext.contains(&x.to_str().unwrap_or(""))))
        .filter(|p| std::fs::metadata(p).is_ok_and(|m| m.len() <= max_bytes))
        .collect();
    out.sort();
    out.dedup();
    out
}

/// A loaded mesh is a mesh: finite positions, indices inside.
fn valid_mesh(m: &posebench_scenes::assets::LoadedMesh) -> Result<(), String> {
    let n = m.mesh.positions_m.len();
    if m.mesh.positions_m.iter().flatten().any(|v| !v.is_finite()) {
        return Err("a non-finite vertex position was accepted".into());
    }
    if let Some(t) = m.mesh.triangles.iter().find(|t| t.iter().any(|&i| i as usize >= n)) {
        return Err(format!("triangle {t:?} indexes past {n} vertices"));
    }
    Ok(())
}

#[test]
fn fuzz_gltf_and_glb() {
    fuzz("glTF/GLB", asset_files(&["gltf", "glb"], &["gltf", "glb", "bin"], 2 << 20), |p| {
        let Some(target) = loaded_through(p, "bin", "gltf") else { return Ok(()) };
        match posebench_scenes::assets::load_gltf(&target, 1.0) {
            Ok(m) => valid_mesh(&m),
            Err(e) => named(&e.to_string(), &target),
        }
    });
}

#[test]
fn fuzz_obj_and_mtl() {
    fuzz("OBJ/MTL", asset_files(&["obj"], &["obj", "mtl"], 2 << 20), |p| {
        let Some(target) = loaded_through(p, "mtl", "obj") else { return Ok(()) };
        match posebench_scenes::assets::load_obj(&target, 1.0) {
            Ok(m) => valid_mesh(&m),
            Err(e) => named(&e.to_string(), &target),
        }
    });
}

/// The file to load for a mutated `p`: `p` itself, or when it is a `sidecar` (a glTF's `.bin`, an
/// OBJ's `.mtl`, read through the main file) the `main` file beside it.
fn loaded_through(p: &Path, sidecar: &str, main: &str) -> Option<PathBuf> {
    if p.extension().is_none_or(|e| e != sidecar) {
        return Some(p.to_owned());
    }
    std::fs::read_dir(p.parent()?)
        .ok()?
        .flatten()
        .map(|e| e.path())
        .find(|q| q.extension().is_some_and(|e| e == main))
}

/// An error names the file it is about.
fn named(message: &str, path: &Path) -> Result<(), String> {
    let name = path.file_name().unwrap().to_string_lossy();
    if message.contains(name.as_ref()) {
        Ok(())
    } else {
        Err(format!("the error does not name {name}: {message}"))
    }
}

#[test]
fn fuzz_asset_manifest() {
    fuzz("asset manifest", vec![common::shared().join("assets/manifest.json")], |p| {
        match posebench_scenes::assets::read_manifest(p) {
            Ok(_) => Ok(()),
            Err(e) => named(&e.to_string(), p),
        }
    });
}

#[test]
fn fuzz_suite_toml() {
    let mut seeds: Vec<PathBuf> = std::fs::read_dir(common::root().join("suites"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    seeds.sort();
    fuzz("suite TOML", seeds, |p| match posebench::plan::suite::read_suite(p) {
        // Resolved too (the scene specs) when it names no asset manifest (that loads every mesh).
        Ok(s) if s.asset_manifests.is_empty() => match posebench::plan::suite::resolve_suite(p) {
            Ok(_) => Ok(()),
            Err(e) => named(&e.to_string(), p),
        },
        Ok(_) => Ok(()),
        Err(e) => named(&e.to_string(), p),
    });
}

#[test]
fn fuzz_score_cases_and_nocs_results() {
    let vectors = common::shared().join("metrics/vectors/public");
    fuzz("score cases", vec![vectors.join("omni6dpose_cases.json")], |p| {
        match posebench::formats::score::load_cases(p) {
            Ok(cases) => {
                posebench::formats::score::score_cases(&cases, &Default::default());
                Ok(())
            }
            Err(e) => named(&e.to_string(), p),
        }
    });
    fuzz(
        "NOCS results",
        vec![vectors.join("nocs_map.json")],
        |p| match posebench::formats::score::load_nocs(p, posebench_metrics::nocs::NocsIou::OriginalAxis0) {
            Ok((images, config)) => {
                let r = posebench::formats::score::score_nocs(&images, &config);
                posebench::formats::score::nocs_summary(&r, &config);
                Ok(())
            }
            Err(e) => named(&e.to_string(), p),
        },
    );
}

/// A BOP results file and its sizes sidecar, written for the corpus (no such file is committed).
fn bop_seeds() -> (PathBuf, PathBuf) {
    let dir = std::env::temp_dir().join(format!("posebench-fuzz-bop-seed-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = "scene_id,im_id,obj_id,score,R,t,time\n\
               1,0,3,0.9,1 0 0 0 1 0 0 0 1,10.5 -20 800,0.05\n\
               1,0,3,0.4,0 -1 0 1 0 0 0 0 1,12 -21 790.25,0.05\n\
               2,1,7,1,1 0 0 0 0 -1 0 1 0,0 0 1000,-1\n";
    let sizes = r#"{"1/0/3": [[0.1, 0.2, 0.3], [0.11, 0.2, 0.3]], "2/1/7": [[0.05, 0.05, 0.12]]}"#;
    std::fs::write(dir.join("results.csv"), csv).unwrap();
    std::fs::write(dir.join("sizes.json"), sizes).unwrap();
    (dir.join("results.csv"), dir.join("sizes.json"))
}

#[test]
fn fuzz_bop_results_and_sizes() {
    let (csv, sizes) = bop_seeds();
    assert!(posebench::formats::bop_results::load_bop_results(&csv, &sizes).is_ok(), "the seeds are valid");
    fuzz("BOP results CSV", vec![csv.clone()], |p| {
        let sizes = p.parent().unwrap().join("sizes.json");
        match posebench::formats::bop_results::load_bop_results(p, &sizes) {
            Ok(_) => Ok(()),
            Err(e) => named(&e.to_string(), p),
        }
    });
    fuzz("BOP sizes JSON", vec![sizes], |p| {
        let csv = p.parent().unwrap().join("results.csv");
        match posebench::formats::bop_results::load_bop_results(&csv, p) {
            Ok(_) => Ok(()),
            Err(e) => named(&e.to_string(), p),
        }
    });
}

#[test]
fn fuzz_protocol_replies() {
    let dir = std::env::temp_dir().join(format!("posebench-fuzz-reply-seed-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let reply = r#"{"type": "prediction", "id": 1, "objects": [{"instance_id": 3, "R": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "t_m": [0.01, -0.02, 0.8], "size_m": [0.1, 0.2, 0.3], "score": 0.9}, {"instance_id": 5, "R": [[0, -1, 0], [1, 0, 0], [0, 0, 1]], "t_m": [0.1, 0.0, 1.2], "size_m": [0.05, 0.05, 0.12], "score": 1}], "failures": [{"instance_id": 9, "message": "too small"}]}"#;
    std::fs::write(dir.join("reply.json"), reply).unwrap();
    fuzz("protocol reply", vec![dir.join("reply.json")], |p| {
        let line = String::from_utf8_lossy(&std::fs::read(p).unwrap()).into_owned();
        let asked = [3, 5, 9];
        let (predictions, _) = reply_predictions(&line, &asked, 1);
        if predictions.len() != asked.len() {
            return Err(format!("{} answers for {} objects asked", predictions.len(), asked.len()));
        }
        for (p, id) in predictions.iter().zip(asked) {
            match p {
                Ok(e) if e.instance_id != id => {
                    return Err(format!("the answer for instance {id} is about instance {}", e.instance_id));
                }
                Err(e) if !e.to_string().starts_with(&format!("instance {id}:")) => {
                    return Err(format!("the failure of instance {id} says: {e}"));
                }
                _ => {}
            }
        }
        Ok(())
    });
}

#[test]
fn zz_peak_memory_stays_bounded() {
    // Runs with the others (one process): the peak over every target so far. Tests run in
    // parallel, so this sees at least the targets that finished before it.
    let status = std::fs::read_to_string("/proc/self/status").unwrap();
    let hwm_kib: u64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
        .unwrap();
    assert!(hwm_kib < 4 << 20, "peak resident memory {} MiB", hwm_kib >> 10);
}

/// Found by `fuzz_obj_and_mtl`: an MTL colour line with two numbers (`Kd 0.5 0.5`) made tobj 4.0.5
/// panic (`parse_float3`'s `unwrap`); now the OBJ loads with a warning naming the line.
#[test]
fn regression_mtl_colour_line_with_two_numbers() {
    let dir = std::env::temp_dir().join(format!("posebench-fuzz-mtl-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("m.mtl"), "newmtl red\nKd 0.5 0.5\n").unwrap();
    std::fs::write(
        dir.join("box.obj"),
        "mtllib m.mtl\nusemtl red\nv 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 0.1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n",
    )
    .unwrap();
    let m = posebench_scenes::assets::load_obj(&dir.join("box.obj"), 1.0).unwrap();
    assert!(
        m.warnings.iter().any(|w| w.contains("m.mtl: line 2: `Kd` needs three numbers, found 2")),
        "{:?}",
        m.warnings
    );
}

/// Found by `fuzz_gltf_and_glb`: a primitive's POSITION accessor index past the accessors
/// (`4294967295`) made gltf-json 1.4.1's validation panic (an unchecked index); now a named error.
#[test]
fn regression_gltf_attribute_accessor_out_of_range() {
    let dir = std::env::temp_dir().join(format!("posebench-fuzz-gltf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("bad.gltf");
    std::fs::write(
        &file,
        r#"{"asset": {"version": "2.0"}, "accessors": [], "meshes": [{"primitives": [{"attributes": {"POSITION": 4294967295}}]}]}"#,
    )
    .unwrap();
    let e = posebench_scenes::assets::load_gltf(&file, 1.0).unwrap_err().to_string();
    assert!(
        e.contains("bad.gltf")
            && e.contains("meshes[0].primitives[0].attributes.POSITION: accessor 4294967295"),
        "{e}"
    );
}

/// An instance id past 2³² in a reply (or its `failures`) is no instance: before, it wrapped onto
/// one (4294967299 answered for instance 3).
#[test]
fn regression_reply_instance_id_past_u32_does_not_wrap() {
    let r = r#"[[1, 0, 0], [0, 1, 0], [0, 0, 1]]"#;
    let line = format!(
        r#"{{"type": "prediction", "id": 1, "objects": [{{"instance_id": 4294967299, "R": {r}, "t_m": [0, 0, 1], "size_m": [0.1, 0.1, 0.1], "score": 1}}], "failures": [{{"instance_id": 4294967301, "message": "declined"}}]}}"#
    );
    let (predictions, _) = reply_predictions(&line, &[3, 5], 1);
    assert!(predictions[0].is_err(), "{:?}", predictions[0]);
    let e = predictions[1].as_ref().unwrap_err().to_string();
    assert!(!e.contains("the predictor declined") && e.contains("malformed entry of failures"), "{e}");
}
