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

/// The module of each `.rs` file under `src`: `lib.rs`/`main.rs` → `[]`, `a/mod.rs` → `[a]`,
/// `a/b.rs` → `[a, b]`.
fn module_files(src: &std::path::Path) -> BTreeMap<Vec<String>, std::path::PathBuf> {
    let mut out = BTreeMap::new();
    let mut stack = vec![src.to_owned()];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
                continue;
            }
            if p.extension().is_none_or(|x| x != "rs") {
                continue;
            }
            let rel = p.strip_prefix(src).unwrap();
            let mut parts: Vec<String> = rel.iter().map(|c| c.to_string_lossy().into_owned()).collect();
            let last = parts.pop().unwrap();
            let stem = last.trim_end_matches(".rs").to_owned();
            if !matches!(stem.as_str(), "mod" | "lib" | "main") {
                parts.push(stem);
            }
            // A binary's root (main.rs beside lib.rs) is its own crate: give it a distinct name.
            if last == "main.rs" && src.join("lib.rs").exists() {
                parts = vec!["<main>".into()];
            }
            out.insert(parts, p);
        }
    }
    out
}

/// Paths a file names, with brace groups of `use` statements expanded: `use a::{b, c::d};` →
/// `a::b`, `a::c::d`. Comments are dropped first.
fn named_paths(text: &str) -> Vec<String> {
    let (uses, in_code) = use_statements(text);
    uses.into_iter()
        .map(|(p, _)| p.split(" as ").next().unwrap_or(&p).trim().to_owned())
        .chain(in_code)
        .collect()
}

/// What a file re-exports (`pub use` and `pub(crate) use`): `(path, name)`, the name being the
/// alias, the path's last segment, or `*` for a glob.
fn reexports(text: &str) -> Vec<(String, String)> {
    use_statements(text)
        .0
        .into_iter()
        .filter(|(_, public)| *public)
        .map(|(p, _)| match p.split_once(" as ") {
            Some((path, alias)) => (path.trim().to_owned(), alias.trim().to_owned()),
            None => {
                let name = p.rsplit("::").next().unwrap_or(&p).trim().to_owned();
                (p.trim().to_owned(), name)
            }
        })
        .collect()
}

/// The `use` statements of a file, expanded (each path with its alias, and whether it is a `pub`
/// use), and the other paths its code names.
fn use_statements(text: &str) -> (Vec<(String, bool)>, Vec<String>) {
    let code: String = text
        .lines()
        .map(|l| match l.find("//") {
            Some(i) => &l[..i],
            None => l,
        })
        .collect::<Vec<_>>()
        .join("\n");
    fn expand(prefix: &str, body: &str, out: &mut Vec<String>) {
        // Split body at top-level commas.
        let mut depth = 0;
        let mut start = 0;
        let bytes = body.as_bytes();
        let mut parts = Vec::new();
        for (i, &b) in bytes.iter().enumerate() {
            match b {
                b'{' => depth += 1,
                b'}' => depth -= 1,
                b',' if depth == 0 => {
                    parts.push(&body[start..i]);
                    start = i + 1;
                }
                _ => {}
            }
        }
        parts.push(&body[start..]);
        for p in parts {
            let p = p.trim();
            if p.is_empty() {
                continue;
            }
            if let Some(i) = p.find('{') {
                let head = p[..i].trim_end_matches("::");
                let close = p.rfind('}').filter(|&j| j > i).unwrap_or(p.len());
                let inner = &p[i + 1..close];
                expand(&join(prefix, head), inner, out);
            } else {
                out.push(join(prefix, p));
            }
        }
    }
    fn join(a: &str, b: &str) -> String {
        match (a.is_empty(), b.is_empty()) {
            (true, _) => b.to_owned(),
            (_, true) => a.to_owned(),
            _ => format!("{a}::{b}"),
        }
    }
    let mut out = Vec::new();
    // `use` statements (a line starting `use`, `pub use` or `pub(…) use`, up to its `;`), expanded,
    // then cut out of the code scanned below.
    let mut code_only = String::new();
    let mut statement: Option<String> = None;
    let mut public = false;
    let mut uses = Vec::new();
    for line in code.lines() {
        let t = line.trim_start();
        let stripped = t.strip_prefix("pub ").or_else(|| t.strip_prefix("pub(crate) "));
        let t = stripped.unwrap_or(t);
        if statement.is_none()
            && let Some(rest) = t.strip_prefix("use ")
        {
            public = stripped.is_some();
            statement = Some(String::new());
            statement.as_mut().unwrap().push_str(rest);
        } else if let Some(st) = statement.as_mut() {
            st.push(' ');
            st.push_str(line);
        } else {
            code_only.push_str(line);
            code_only.push('\n');
            continue;
        }
        if let Some(st) = statement.take_if(|st| st.contains(';')) {
            let body = &st[..st.find(';').unwrap()];
            let mut paths = Vec::new();
            expand("", body, &mut paths);
            uses.extend(paths.into_iter().map(|p| (p, public)));
        }
    }
    // Paths in code: `crate::a::b`, `super::a`.
    let s = code_only;
    for key in ["crate::", "super::"] {
        let mut from = 0;
        while let Some(i) = s[from..].find(key) {
            let at = from + i;
            let prev = s[..at].chars().last();
            let path: String =
                s[at..].chars().take_while(|c| c.is_alphanumeric() || *c == '_' || *c == ':').collect();
            if prev.is_none_or(|c| !(c.is_alphanumeric() || c == '_' || c == ':')) {
                out.push(path.trim_end_matches(':').to_owned());
            }
            from = at + key.len();
        }
    }
    (uses, out)
}

/// Whether a file defines an item `name` (struct, enum, fn, trait, type, const, static, mod).
fn defines(text: &str, name: &str) -> bool {
    ["struct", "enum", "fn", "trait", "type", "const", "static", "mod"].iter().any(|kw| {
        let needle = format!("{kw} {name}");
        text.match_indices(&needle).any(|(i, _)| {
            let after = text[i + needle.len()..].chars().next();
            let line_start = text[..i].rfind('\n').map_or(0, |j| j + 1);
            let before = text[line_start..i].trim();
            after.is_none_or(|c| !(c.is_alphanumeric() || c == '_'))
                && (before == "pub" || before.starts_with("pub("))
        })
    })
}

/// Turns a path named in a module (its text given) into an absolute module path.
type Absolutize<'a> = dyn Fn(&Vec<String>, &str, &str) -> Option<Vec<String>> + 'a;

#[test]
fn no_source_file_imports_one_that_imports_it_back() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut cycles = Vec::new();
    for krate in ["core", "metrics", "scenes", "render", "predictor", "harness"] {
        let src = root.join(krate).join("src");
        let files = module_files(&src);
        assert!(files.len() > 1 || krate == "core", "{}: no modules found", src.display());
        // Each file's text up to its unit tests (a `#[cfg(test)]` module sits at the end of a file;
        // its `super` is the file itself, and tests are not part of the module graph).
        let texts: BTreeMap<&Vec<String>, String> = files
            .iter()
            .map(|(m, p)| {
                let text = std::fs::read_to_string(p).unwrap();
                let end = text.find("#[cfg(test)]").unwrap_or(text.len());
                (m, text[..end].to_owned())
            })
            .collect();
        // Children declared in each file, so that `child::x` resolves below its module.
        let children_of = |text: &str| -> BTreeSet<String> {
            text.lines()
                .filter_map(|l| {
                    let l = l.trim().trim_start_matches("pub ").trim_start_matches("pub(crate) ");
                    l.strip_prefix("mod ").and_then(|m| m.strip_suffix(';')).map(str::to_owned)
                })
                .collect()
        };
        // A path named in `module` as an absolute module path, or `None` when it is outside the crate.
        let absolutize = |module: &Vec<String>, text: &str, p: &str| -> Option<Vec<String>> {
            let segs: Vec<&str> = p.split("::").map(str::trim).filter(|s| !s.is_empty()).collect();
            let parent: Vec<String> = module[..module.len().saturating_sub(1)].to_vec();
            match segs.first() {
                Some(&"crate") => Some(segs[1..].iter().map(|s| s.to_string()).collect()),
                Some(&"super") => {
                    let mut base = parent;
                    let mut rest = &segs[1..];
                    while rest.first() == Some(&"super") {
                        base.pop();
                        rest = &rest[1..];
                    }
                    base.extend(rest.iter().map(|s| s.to_string()));
                    Some(base)
                }
                Some(&"self") => {
                    Some(module.iter().cloned().chain(segs[1..].iter().map(|s| s.to_string())).collect())
                }
                Some(first) if children_of(text).contains(*first) => {
                    Some(module.iter().cloned().chain(segs.iter().map(|s| s.to_string())).collect())
                }
                _ => None,
            }
        };
        // The file a path leads to: its longest prefix that is a file, followed through that file's
        // re-exports (`pub use x::Name`, `pub use x::*` when x defines Name) to the defining file.
        fn resolve(
            abs: &[String],
            files: &BTreeMap<Vec<String>, std::path::PathBuf>,
            texts: &BTreeMap<&Vec<String>, String>,
            absolutize: &Absolutize<'_>,
            depth: usize,
        ) -> Option<Vec<String>> {
            let file = (0..=abs.len()).rev().map(|n| abs[..n].to_vec()).find(|m| files.contains_key(m))?;
            let (Some(name), true) = (abs.get(file.len()), depth < 8) else { return Some(file) };
            let text = &texts[&file];
            for (path, exported) in reexports(text) {
                let Some(target) = absolutize(&file, text, &path) else { continue };
                if exported == *name {
                    let mut t = target;
                    t.extend(abs[file.len() + 1..].iter().cloned());
                    return resolve(&t, files, texts, absolutize, depth + 1);
                }
                if exported == "*" {
                    let module = target[..target.len() - 1].to_vec();
                    let defined = texts
                        .get(&module)
                        .is_some_and(|t| defines(t, name) || reexports(t).iter().any(|(_, n)| n == name));
                    if defined {
                        let mut t = module;
                        t.extend(abs[file.len()..].iter().cloned());
                        return resolve(&t, files, texts, absolutize, depth + 1);
                    }
                }
            }
            Some(file)
        }
        // File → files it names.
        let mut edges: BTreeMap<Vec<String>, BTreeSet<Vec<String>>> = BTreeMap::new();
        for (module, text) in &texts {
            // Its own re-exports are not dependencies of the file (they are its children's items).
            let own: BTreeSet<String> = reexports(text).into_iter().map(|(p, _)| p).collect();
            // Paths in code through a child module (`tools::categories()`), besides `use`s.
            let mut through_children = Vec::new();
            for child in children_of(text) {
                let key = format!("{child}::");
                for (i, _) in text.match_indices(&key) {
                    let prev = text[..i].chars().last();
                    let line = &text[text[..i].rfind('\n').map_or(0, |j| j + 1)..i];
                    let in_use_or_comment = line.trim_start().starts_with("use ")
                        || line.trim_start().starts_with("pub use ")
                        || line.contains("//");
                    if prev.is_none_or(|c| !(c.is_alphanumeric() || c == '_' || c == ':'))
                        && !in_use_or_comment
                    {
                        through_children.push(format!("{child}::x"));
                    }
                }
            }
            for p in named_paths(text).into_iter().chain(through_children) {
                if own.contains(&p) || own.iter().any(|o| o.trim_end_matches("::*") == p) {
                    continue;
                }
                let Some(abs) = absolutize(module, text, &p) else { continue };
                if let Some(t) = resolve(&abs, &files, &texts, &absolutize, 0)
                    && &t != *module
                {
                    edges.entry((*module).clone()).or_default().insert(t);
                }
            }
        }
        assert!(krate == "core" || !edges.is_empty(), "{krate}: no imports found: the parser is broken");
        // Every pair that reaches each other is a circle.
        let reach = |from: &Vec<String>| {
            let mut seen = BTreeSet::new();
            let mut todo = vec![from.clone()];
            while let Some(m) = todo.pop() {
                for n in edges.get(&m).into_iter().flatten() {
                    if seen.insert(n.clone()) {
                        todo.push(n.clone());
                    }
                }
            }
            seen
        };
        let reachable: BTreeMap<&Vec<String>, BTreeSet<Vec<String>>> =
            files.keys().map(|m| (m, reach(m))).collect();
        for (a, ra) in &reachable {
            for b in ra {
                if b > *a && reachable.get(b).is_some_and(|rb| rb.contains(*a)) {
                    cycles.push(format!("{krate}: {} ⇄ {}", files[*a].display(), files[b].display()));
                }
            }
        }
    }
    assert!(
        cycles.is_empty(),
        "files that import each other (directly or through others):\n{}",
        cycles.join("\n")
    );
}

#[test]
fn the_import_parser_sees_groups_paths_and_parents() {
    let text = "use crate::run::{options::{A, B as C}, result::D};\n\
                // use crate::commented::Out;\n\
                pub use super::sibling::E;\n\
                fn f() { let x = crate::report::metrics::metrics_json(); }\n";
    let mut got = named_paths(text);
    got.sort();
    assert_eq!(
        got,
        [
            "crate::report::metrics::metrics_json",
            "crate::run::options::A",
            "crate::run::options::B",
            "crate::run::result::D",
            "super::sibling::E",
        ]
    );
}
