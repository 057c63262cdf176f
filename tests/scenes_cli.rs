//! End-to-end tests of `posebench scenes` and `posebench assets`: byte-identical scene files for the
//! same suite, the zero-shot-20 suite's shape, strict suite files, and the asset report.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{posebench, root, tempdir};
use serde_json::Value;
use std::collections::BTreeSet;
use std::path::Path;

fn scene_files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir.join("scenes"))
        .unwrap()
        .map(|e| {
            let p = e.unwrap().path().join("scene.json");
            (p.display().to_string().replace(&dir.display().to_string(), ""), std::fs::read(&p).unwrap())
        })
        .collect();
    out.sort();
    out
}

#[test]
fn smoke_scenes_are_byte_identical_across_runs() {
    let (a, b) = (tempdir("a"), tempdir("b"));
    for d in [&a, &b] {
        let (code, stdout, stderr) =
            posebench(&["scenes", "suites/smoke.toml", "--out", d.to_str().unwrap()]);
        assert_eq!(code, 0, "{stdout}{stderr}");
    }
    let (fa, fb) = (scene_files(&a), scene_files(&b));
    assert_eq!(fa.len(), 3);
    assert!(fa == fb, "scene files differ between two runs of the same suite");
    for (name, bytes) in &fa {
        let s: Value = serde_json::from_slice(bytes).unwrap();
        assert!(s["domain"].is_string(), "{name}");
        let obj = &s["objects"][0];
        for key in ["category", "instance_id", "world_from_object", "size_m", "symmetry", "settle"] {
            assert!(!obj[key].is_null(), "{name}: objects[0].{key}");
        }
        assert!(s["fixtures"].as_array().unwrap().len() > 3 && s["lights"].as_array().unwrap().len() == 3);
    }
    let summary: Value = serde_json::from_slice(&std::fs::read(a.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["n_failed"], 0);
}

#[test]
fn zero_shot_20_has_the_benchmark_shape() {
    let out = tempdir("zs20");
    let (code, stdout, stderr) =
        posebench(&["scenes", "suites/zero-shot-20.toml", "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    let files = scene_files(&out);
    assert_eq!(files.len(), 20);
    let mut domains = std::collections::BTreeMap::<String, usize>::new();
    let mut categories = BTreeSet::new();
    for (name, bytes) in &files {
        let s: Value = serde_json::from_slice(bytes).unwrap();
        *domains.entry(s["domain"].as_str().unwrap().to_owned()).or_default() += 1;
        for o in s["objects"].as_array().unwrap() {
            assert_eq!(o["split"], "zero_shot", "{name}: {} is not zero-shot", o["category"]);
            categories.insert(o["category"].as_str().unwrap().to_owned());
        }
    }
    assert_eq!(domains["supermarket"], 7);
    assert_eq!(domains["household"], 7);
    assert_eq!(domains["logistics"], 6);
    assert!(categories.len() >= 30, "only {} categories: {categories:?}", categories.len());
}

#[test]
fn bad_suite_files_name_the_key_and_allowed_values() {
    let d = tempdir("bad");
    let cases: [(&str, &str, &[&str]); 9] = [
        (
            "unknown_key",
            "name='x'\nseed=1\nsplit='zero_shot'\ncolour='red'\n[[scenes]]\ndomain='household'\ncount=1\nobjects=3\n",
            &["colour", "unknown field"],
        ),
        (
            "bad_domain",
            "name='x'\nseed=1\nsplit='zero_shot'\n[[scenes]]\ndomain='garage'\ncount=1\nobjects=3\n",
            &["garage", "supermarket"],
        ),
        (
            "bad_split",
            "name='x'\nseed=1\nsplit='some'\n[[scenes]]\ndomain='household'\ncount=1\nobjects=3\n",
            &["some", "zero_shot"],
        ),
        (
            "bad_count",
            "name='x'\nseed=1\nsplit='all'\n[[scenes]]\ndomain='household'\ncount=0\nobjects=3\n",
            &["scenes[0].count", "1..=1000"],
        ),
        (
            "bad_category",
            "name='x'\nseed=1\nsplit='all'\ncategories=['unicorn']\n[[scenes]]\ndomain='household'\ncount=1\nobjects=3\n",
            &["categories[0]", "unicorn", "known:"],
        ),
        (
            "missing_split",
            "name='x'\nseed=1\n[[scenes]]\ndomain='household'\ncount=1\nobjects=3\n",
            &["`split`", "missing", "zero_shot"],
        ),
        (
            "split_mismatch",
            "name='x'\nseed=1\nsplit='zero_shot'\ncategories=['mug', 'banana']\n[[scenes]]\ndomain='household'\ncount=1\nobjects=3\n",
            &["categories[1]", "banana", "train category", "zero_shot"],
        ),
        (
            "bad_depth_model",
            "name='x'\nseed=1\nsplit='all'\n[perception]\ndepth_model='lidar'\n[[scenes]]\ndomain='household'\ncount=1\nobjects=3\n",
            &["lidar", "stereo", "perfect"],
        ),
        (
            "bad_perception_key",
            "name='x'\nseed=1\nsplit='all'\n[perception]\nnoise=3\n[[scenes]]\ndomain='household'\ncount=1\nobjects=3\n",
            &["noise", "depth_model", "segmenter"],
        ),
    ];
    for (name, text, needles) in cases {
        let path = d.join(format!("{name}.toml"));
        std::fs::write(&path, text).unwrap();
        let out = d.join(format!("{name}-out"));
        let (code, _, stderr) =
            posebench(&["scenes", path.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert_eq!(code, 2, "{name}: {stderr}");
        assert!(stderr.contains(&format!("{name}.toml")), "{name}: must name the file: {stderr}");
        for n in needles {
            assert!(stderr.contains(n), "{name}: must contain {n:?}: {stderr}");
        }
        assert!(!out.exists(), "{name}: nothing may be written");
    }
}

#[test]
fn assets_reports_every_entry_and_fails_on_a_bad_one() {
    let manifest = root().join("../shared/assets/manifest.json");
    let (code, stdout, stderr) = posebench(&["assets", manifest.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{stderr}");
    let report: Value = serde_json::from_str(&stdout).unwrap();
    let arr = report.as_array().unwrap();
    let entries: Vec<Value> =
        serde_json::from_str::<Vec<Value>>(&std::fs::read_to_string(&manifest).unwrap()).unwrap();
    assert_eq!(arr.len(), entries.len(), "one report per manifest entry");
    let ids: Vec<&str> = arr.iter().map(|r| r["id"].as_str().unwrap()).collect();
    let want: Vec<&str> = entries.iter().map(|e| e["id"].as_str().unwrap()).collect();
    assert_eq!(ids, want, "in manifest order");
    for r in arr {
        assert!(
            r["id"].is_string()
                && r["triangles"].as_u64().unwrap() > 0
                && r["size_m"].as_array().unwrap().len() == 3
        );
    }
    // A manifest whose second entry points at a missing file: exit 2, naming that entry.
    let d = tempdir("assets");
    let bad = d.join("manifest.json");
    let mut two = vec![entries[0].clone(), entries[1].clone()];
    two[0]["path"] = Value::String(format!(
        "{}/{}",
        root().join("../shared/assets").display(),
        two[0]["path"].as_str().unwrap()
    ));
    two[1]["path"] = Value::String("nowhere/missing.gltf".into());
    std::fs::write(&bad, serde_json::to_vec(&two).unwrap()).unwrap();
    let (code, _, stderr) = posebench(&["assets", bad.to_str().unwrap()]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("P02") && stderr.contains("missing.gltf"), "{stderr}");
}

#[test]
fn render_writes_every_image_with_consistent_depth() {
    let out = tempdir("render");
    let (code, stdout, stderr) = posebench(&[
        "scenes",
        "suites/smoke.toml",
        "--out",
        out.to_str().unwrap(),
        "--render",
        "--depth-model",
        "kinect",
    ]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    assert!(stdout.contains("render adapter:"), "{stdout}");
    let dir = out.join("scenes/household-00");
    let cameras: Value = serde_json::from_slice(&std::fs::read(dir.join("cameras.json")).unwrap()).unwrap();
    let name = cameras[0]["name"].as_str().unwrap().to_owned();
    for suffix in
        ["rgb.png", "depth.png", "depth.npy", "mask.png", "nocs.png", "depth_kinect.png", "depth_kinect.npy"]
    {
        assert!(dir.join(format!("{name}_{suffix}")).is_file(), "missing {name}_{suffix}");
    }
    // The .npy is a (480, 640) little-endian f32 array; the 16-bit PNG holds the same depth in mm.
    let npy = std::fs::read(dir.join(format!("{name}_depth.npy"))).unwrap();
    assert_eq!(&npy[..6], b"\x93NUMPY");
    let header_len = u16::from_le_bytes([npy[8], npy[9]]) as usize;
    let header = std::str::from_utf8(&npy[10..10 + header_len]).unwrap();
    assert!(header.contains("'descr': '<f4'") && header.contains("(480, 640)"), "{header}");
    let depth: Vec<f32> =
        npy[10 + header_len..].chunks(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
    assert_eq!(depth.len(), 480 * 640);
    let png = std::fs::File::open(dir.join(format!("{name}_depth.png"))).unwrap();
    let mut reader = png::Decoder::new(std::io::BufReader::new(png)).read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    reader.next_frame(&mut buf).unwrap();
    let mm: Vec<u16> = buf.chunks(2).map(|b| u16::from_be_bytes([b[0], b[1]])).collect();
    let worst = depth
        .iter()
        .zip(&mm)
        .map(|(d, m)| (f64::from(*d) * 1000.0 - f64::from(*m)).abs())
        .fold(0.0, f64::max);
    assert!(worst <= 0.5 + 1e-6, "depth PNG (mm) and NPY (m) disagree by {worst} mm");
    let valid = depth.iter().filter(|&&d| d > 0.3 && d < 5.0).count();
    assert!(valid > 480 * 640 / 2, "the camera sees the scene");
}
