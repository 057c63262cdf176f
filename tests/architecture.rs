//! The crate graph obeys the layering of ARCHITECTURE.md: each workspace crate depends only on the
//! crates it may, and each heavy dependency lives in exactly one crate.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::process::Command;

/// Workspace crate → the workspace crates it may depend on (normal dependencies).
const LAYERS: &[(&str, &[&str])] = &[
    ("posebench-core", &[]),
    ("posebench-metrics", &["posebench-core"]),
    ("posebench-scenes", &["posebench-core"]),
    ("posebench-render", &["posebench-core"]),
    ("posebench-predictor", &["posebench-core"]),
    (
        "posebench",
        &[
            "posebench-core",
            "posebench-metrics",
            "posebench-scenes",
            "posebench-render",
            "posebench-predictor",
        ],
    ),
];

/// Heavy external dependency → the only workspace crate allowed to name it.
const OWNERS: &[(&str, &str)] = &[
    ("rapier3d", "posebench-scenes"),
    ("parry3d", "posebench-scenes"),
    ("gltf", "posebench-scenes"),
    ("tobj", "posebench-scenes"),
    ("wgpu", "posebench-render"),
    ("burn", "posebench-predictor"),
    ("candle-core", "posebench-predictor"),
    ("candle-nn", "posebench-predictor"),
    ("mcap", "posebench"),
    ("foxglove", "posebench"),
    ("clap", "posebench"),
    ("indicatif", "posebench"),
];

#[test]
fn crate_graph_follows_the_layering() {
    let out = Command::new(env!("CARGO"))
        .args(["metadata", "--format-version", "1", "--no-deps", "--offline"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo metadata runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let meta: Value = serde_json::from_slice(&out.stdout).expect("metadata JSON");
    let layers: BTreeMap<&str, &[&str]> = LAYERS.iter().copied().collect();
    let owners: BTreeMap<&str, &str> = OWNERS.iter().copied().collect();
    let mut seen = BTreeSet::new();
    let mut problems = Vec::new();
    for pkg in meta["packages"].as_array().expect("packages") {
        let name = pkg["name"].as_str().expect("name");
        seen.insert(name.to_owned());
        let Some(allowed) = layers.get(name) else {
            problems.push(format!("{name}: not in the layering table of ARCHITECTURE.md"));
            continue;
        };
        for dep in pkg["dependencies"].as_array().expect("deps") {
            let dep_name = dep["name"].as_str().expect("dep name");
            let normal = dep["kind"].is_null();
            if dep_name.starts_with("posebench") && normal && !allowed.contains(&dep_name) {
                problems.push(format!("{name} must not depend on {dep_name}"));
            }
            if let Some(owner) = owners.get(dep_name).filter(|&&owner| owner != name) {
                problems.push(format!("{name} depends on {dep_name}, which only {owner} may use"));
            }
        }
    }
    for required in ["posebench-core", "posebench-metrics", "posebench"] {
        assert!(seen.contains(required), "{required} missing from the workspace");
    }
    assert!(problems.is_empty(), "layering violations:\n{}", problems.join("\n"));
}
