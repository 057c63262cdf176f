//! Real assets: every entry of the shared pack loads within 1 % of its stated size; the three
//! encodings of one box agree; malformed files (made here) fail with the file and the problem.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use posebench_scenes::assets::{AssetError, load_entry, load_gltf, load_manifest, load_obj, read_manifest};
use std::path::{Path, PathBuf};

fn assets_dir() -> PathBuf {
    let dir = std::env::var_os("POSEBENCH_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared"))
        .join("assets");
    assert!(
        dir.join("manifest.json").is_file(),
        "the shared asset pack is missing: {} (CI always has it)",
        dir.display()
    );
    dir
}

#[test]
fn all_shared_entries_load_within_one_percent() {
    let manifest = assets_dir().join("manifest.json");
    let entries = read_manifest(&manifest).unwrap();
    // Every entry of the manifest, however many the pack holds.
    let raw: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(&manifest).unwrap()).unwrap();
    assert_eq!(entries.len(), raw.len());
    assert!(entries.len() >= 24);
    let mut failures = Vec::new();
    for e in &entries {
        let loaded = load_entry(e).unwrap_or_else(|err| panic!("{}: {err}", e.id));
        let got = loaded.mesh.size_m();
        let want = e.approx_size_m.expect("size");
        for k in 0..3 {
            let rel = (f64::from(got[k]) - want[k]).abs() / want[k];
            if rel > 0.01 {
                failures.push(format!(
                    "{} axis {k}: {} m vs {} m ({:.2} %)",
                    e.id,
                    got[k],
                    want[k],
                    rel * 100.0
                ));
            }
        }
        eprintln!(
            "{}: {} triangles, {:?} m, warnings {:?}",
            e.id,
            loaded.mesh.triangles.len(),
            got,
            loaded.warnings
        );
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    let (models, _) = load_manifest(&manifest).unwrap();
    assert!(models.len() >= 14, "scene-ready models: {}", models.len());
    for m in &models {
        let (lo, hi) = m.mesh.bounds().unwrap();
        for k in 0..3 {
            assert!((lo[k] + hi[k]).abs() < 1e-4, "{} not centred", m.model_id);
        }
    }
}

#[test]
fn three_encodings_of_one_box_agree() {
    let dir = assets_dir().join("assimp-testmodels/glTF2");
    let glb = load_gltf(&dir.join("BoxTextured-glTF-Binary/BoxTextured.glb"), 0.1).unwrap();
    let sep = load_gltf(&dir.join("BoxTextured-glTF/BoxTextured.gltf"), 0.1).unwrap();
    let emb = load_gltf(&dir.join("BoxTextured-glTF-Embedded/BoxTextured.gltf"), 0.1).unwrap();
    assert_eq!(glb.mesh.positions_m, sep.mesh.positions_m);
    assert_eq!(glb.mesh.positions_m, emb.mesh.positions_m);
    assert_eq!(glb.mesh.triangles, emb.mesh.triangles);
    assert!(sep.material.base_color_texture.is_some(), "the PNG texture is found");
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("posebench-assets-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn expect_err(result: Result<impl std::fmt::Debug, AssetError>, file: &Path, needles: &[&str]) {
    let err = result.expect_err("must fail").to_string();
    assert!(err.contains(&file.display().to_string()), "message must name the file: {err}");
    for n in needles {
        assert!(err.contains(n), "message must contain {n:?}: {err}");
    }
}

const CUBE_OBJ: &str = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\nf 1 2 3 4\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n";

#[test]
fn malformed_obj_files_fail_clearly() {
    let d = temp("obj");
    let nan = d.join("nan.obj");
    std::fs::write(&nan, CUBE_OBJ.replace("v 1 1 1", "v nan nan nan")).unwrap();
    expect_err(load_obj(&nan, 0.1), &nan, &["not finite"]);
    let empty = d.join("empty.obj");
    std::fs::write(&empty, "v 0 0 0\nv 1 0 0\nv 0 1 0\n").unwrap();
    expect_err(load_obj(&empty, 0.1), &empty, &["empty"]);
    let huge = d.join("huge.obj");
    std::fs::write(&huge, CUBE_OBJ).unwrap();
    expect_err(load_obj(&huge, 1000.0), &huge, &["absurd scale", "1000"]);
    let utf16 = d.join("utf16.obj");
    let mut bytes = vec![0xFF, 0xFE];
    for u in CUBE_OBJ.encode_utf16() {
        bytes.extend(u.to_le_bytes());
    }
    std::fs::write(&utf16, bytes).unwrap();
    expect_err(load_obj(&utf16, 0.1), &utf16, &["UTF-16"]);
    let out_of_range = d.join("range.obj");
    std::fs::write(&out_of_range, format!("{CUBE_OBJ}f 1 2 99\n")).unwrap();
    assert!(load_obj(&out_of_range, 0.1).is_err(), "a face on vertex 99 of 8 must fail");
    // A missing texture falls back to Kd with a warning.
    let tex = d.join("tex.obj");
    std::fs::write(d.join("tex.mtl"), "newmtl m\nKd 0.2 0.4 0.6\nmap_Kd ..\\textures\\missing.png\n")
        .unwrap();
    std::fs::write(&tex, format!("mtllib tex.mtl\nusemtl m\n{CUBE_OBJ}")).unwrap();
    let loaded = load_obj(&tex, 0.1).unwrap();
    assert_eq!(loaded.material.base_color_rgba, [0.2, 0.4, 0.6, 1.0]);
    assert!(loaded.material.base_color_texture.is_none());
    assert!(loaded.warnings.iter().any(|w| w.contains("missing.png")), "{:?}", loaded.warnings);
}

fn gltf_triangle(indices: &[u16], uri: &str) -> String {
    let _ = indices;
    format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1}}]}}],
        "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},
                     {{"bufferView":1,"componentType":5123,"count":3,"type":"SCALAR"}}],
        "bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":36}},{{"buffer":0,"byteOffset":36,"byteLength":6}}],
        "buffers":[{{"byteLength":42,"uri":"{uri}"}}]}}"#
    )
}

fn triangle_bin(indices: &[u16]) -> Vec<u8> {
    let mut b = Vec::new();
    for v in [0f32, 0., 0., 1., 0., 0., 0., 1., 0.] {
        b.extend(v.to_le_bytes());
    }
    for i in indices {
        b.extend(i.to_le_bytes());
    }
    b
}

#[test]
fn malformed_gltf_files_fail_clearly() {
    let d = temp("gltf");
    // Good one first, so the bad ones differ by one thing.
    std::fs::write(d.join("good.bin"), triangle_bin(&[0, 1, 2])).unwrap();
    let good = d.join("good.gltf");
    std::fs::write(&good, gltf_triangle(&[0, 1, 2], "good.bin")).unwrap();
    let loaded = load_gltf(&good, 0.1).unwrap();
    assert_eq!(loaded.mesh.triangles, vec![[0, 1, 2]]);

    std::fs::write(d.join("range.bin"), triangle_bin(&[0, 1, 7])).unwrap();
    let range = d.join("range.gltf");
    std::fs::write(&range, gltf_triangle(&[0, 1, 7], "range.bin")).unwrap();
    expect_err(load_gltf(&range, 0.1), &range, &["vertex 7", "only 3"]);

    let missing = d.join("missing.gltf");
    std::fs::write(&missing, gltf_triangle(&[0, 1, 2], "nowhere.bin")).unwrap();
    expect_err(load_gltf(&missing, 0.1), &missing, &["buffer 0", "nowhere.bin"]);

    std::fs::write(d.join("short.bin"), &triangle_bin(&[0, 1, 2])[..20]).unwrap();
    let short = d.join("short.gltf");
    std::fs::write(&short, gltf_triangle(&[0, 1, 2], "short.bin")).unwrap();
    expect_err(load_gltf(&short, 0.1), &short, &["20 bytes", "42"]);

    let garbage = d.join("garbage.gltf");
    std::fs::write(&garbage, "{ this is not json").unwrap();
    expect_err(load_gltf(&garbage, 0.1), &garbage, &["invalid glTF"]);
}

#[test]
fn embedded_textures_are_extracted_from_glb_and_data_uris() {
    use posebench_scenes::assets::gltf_base_color_image;
    let dir = assets_dir().join("assimp-testmodels/glTF2");
    let glb = gltf_base_color_image(&dir.join("BoxTextured-glTF-Binary/BoxTextured.glb")).unwrap();
    let embedded = gltf_base_color_image(&dir.join("BoxTextured-glTF-Embedded/BoxTextured.gltf")).unwrap();
    let file = std::fs::read(dir.join("BoxTextured-glTF/CesiumLogoFlat.png")).unwrap();
    assert!(glb.starts_with(b"\x89PNG"));
    assert_eq!(glb, file, "the GLB's image is the same PNG as the separate file");
    assert_eq!(embedded, file, "so is the data: URI's");
}

#[test]
fn the_pack_split_is_honoured_per_category() {
    let manifest = assets_dir().join("manifest.json");
    let raw: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(&manifest).unwrap()).unwrap();
    let entries = read_manifest(&manifest).unwrap();
    for (e, r) in entries.iter().zip(&raw) {
        match r.get("split").and_then(|v| v.as_str()) {
            Some("train") => assert_eq!(e.split, posebench_core::Split::Train, "{}", e.id),
            Some("zero_shot") => assert_eq!(e.split, posebench_core::Split::ZeroShot, "{}", e.id),
            // No split: the category's, so that every category has one.
            _ => {}
        }
    }
    for e in &entries {
        assert!(
            entries.iter().filter(|o| o.category == e.category).all(|o| o.split == e.split),
            "category {} has two splits",
            e.category
        );
    }
    let train = entries.iter().filter(|e| e.split == posebench_core::Split::Train).count();
    assert!(train >= 90, "train entries: {train}");
    // P06 (cutting board) names no split; its category is train in the extension.
    assert_eq!(entries.iter().find(|e| e.id == "P06").unwrap().split, posebench_core::Split::Train);
    // The BiGym OBJs name their texture only in the manifest.
    let (models, _) = load_manifest(&manifest).unwrap();
    let y14 = models.iter().find(|m| m.model_id == "Y14").expect("Y14 is scene-ready");
    assert!(y14.material.base_color_texture.as_ref().is_some_and(|t| t.ends_with("fork.png")));
}

#[test]
fn a_bad_split_names_the_entry_field_and_value() {
    let d = temp("split");
    let entry = |id: &str, cat: &str, split: Option<&str>| {
        let mut e = serde_json::json!({
            "id": id, "category": cat, "path": "box.obj", "format": "obj", "up_axis": "y", "scale_to_m": 1.0
        });
        if let Some(s) = split {
            e["split"] = serde_json::Value::String(s.into());
        }
        e
    };
    let path = d.join("manifest.json");
    let write = |entries: Vec<serde_json::Value>| {
        std::fs::write(&path, serde_json::to_vec(&entries).unwrap()).unwrap()
    };
    write(vec![entry("A1", "mug", Some("holdout"))]);
    let err = read_manifest(&path).unwrap_err().to_string();
    assert!(
        err.contains("manifest.json")
            && err.contains("A1")
            && err.contains("split")
            && err.contains("holdout"),
        "{err}"
    );
    write(vec![entry("A1", "mug", Some("train")), entry("A2", "mug", Some("zero_shot"))]);
    let err = read_manifest(&path).unwrap_err().to_string();
    assert!(err.contains("A2") && err.contains("split") && err.contains("mug"), "{err}");
    write(vec![entry("A1", "mug", None), entry("A2", "mug", Some("train")), entry("A3", "cup", None)]);
    let e = read_manifest(&path).unwrap();
    assert_eq!(
        e.iter().map(|e| e.split).collect::<Vec<_>>(),
        [posebench_core::Split::Train, posebench_core::Split::Train, posebench_core::Split::ZeroShot]
    );
}
