//! Tidy checks, in the rust-analyzer manner: every Rust file opens with a `//!` line, every
//! `pub mod` is named in ARCHITECTURE.md's codemap, and each crate depends only on the crates
//! its layer allows (raig-core stays light; raig-filters never reaches the I/O or plotting).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// Every `.rs` file under `dir`, skipping build output and Python environments.
fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if path.is_dir() {
            if !["target", ".venv", "node_modules"].contains(&name.as_str())
                && !name.starts_with('.')
            {
                rust_files(&path, out);
            }
        } else if name.ends_with(".rs") {
            out.push(path);
        }
    }
}

fn sources() -> Vec<PathBuf> {
    let mut files = Vec::new();
    rust_files(&root().join("crates"), &mut files);
    rust_files(&root().join("xtask"), &mut files);
    files.sort();
    assert!(files.len() > 40, "found only {} Rust files", files.len());
    files
}

#[test]
fn every_rust_file_opens_with_a_module_doc_line() {
    let missing: Vec<String> = sources()
        .iter()
        .filter(|p| {
            let text = std::fs::read_to_string(p).unwrap();
            !text.trim_start().starts_with("//!")
        })
        .map(|p| p.strip_prefix(root()).unwrap().display().to_string())
        .collect();
    assert!(
        missing.is_empty(),
        "files without a `//!` line: {missing:?}"
    );
}

#[test]
fn every_pub_mod_is_in_the_codemap() {
    let codemap = std::fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    let mut missing = Vec::new();
    for path in sources() {
        let text = std::fs::read_to_string(&path).unwrap();
        for line in text.lines() {
            let Some(name) = line
                .trim()
                .strip_prefix("pub mod ")
                .and_then(|l| l.strip_suffix(';'))
            else {
                continue;
            };
            if !codemap.contains(&format!("{name}.rs")) && !codemap.contains(&format!("{name}/")) {
                missing.push(format!(
                    "{} (in {})",
                    name,
                    path.strip_prefix(root()).unwrap().display()
                ));
            }
        }
    }
    assert!(
        missing.is_empty(),
        "modules missing from ARCHITECTURE.md's codemap (name them as `name.rs` or `name/`): {missing:?}"
    );
}

/// The `[dependencies]` of a crate's Cargo.toml (normal dependencies only).
fn dependencies(krate: &str) -> BTreeSet<String> {
    let text =
        std::fs::read_to_string(root().join("crates").join(krate).join("Cargo.toml")).unwrap();
    let mut in_deps = false;
    let mut deps = BTreeSet::new();
    for line in text.lines() {
        let line = line.trim();
        if line.starts_with('[') {
            in_deps = line == "[dependencies]";
            continue;
        }
        if in_deps && !line.is_empty() && !line.starts_with('#') {
            let name: String = line
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '-' || *c == '_')
                .collect();
            deps.insert(name);
        }
    }
    deps
}

#[test]
fn crates_depend_only_on_what_their_layer_allows() {
    let allowed: &[(&str, &[&str])] = &[
        (
            "raig-core",
            &[
                "humantime",
                "serde",
                "serde_json",
                "thiserror",
                "toml",
                "typetag",
            ],
        ),
        (
            "raig-models",
            &[
                "raig-core",
                "faer",
                "pulp",
                "rand",
                "rayon",
                "statrs",
                "serde",
                "serde_json",
                "thiserror",
                "typetag",
            ],
        ),
        (
            "raig-filters",
            &[
                "raig-core",
                "raig-models",
                "faer",
                "pulp",
                "statrs",
                "serde",
                "thiserror",
                "typetag",
            ],
        ),
        (
            "raig-io",
            &[
                "raig-core",
                "crc32fast",
                "csv",
                "fast-float2",
                "glob",
                "memchr",
                "npyz",
                "rand",
                "rand_distr",
                "rayon",
                "ryu",
                "serde",
                "serde_json",
                "tempfile",
                "thiserror",
                "toml",
            ],
        ),
    ];
    for (krate, allowed) in allowed {
        let extra: Vec<String> = dependencies(krate)
            .into_iter()
            .filter(|d| !allowed.contains(&d.as_str()))
            .collect();
        assert!(
            extra.is_empty(),
            "{krate} depends on {extra:?}, outside its allowed list {allowed:?} (see ARCHITECTURE.md)"
        );
    }
    // The layering, explicitly: the light core and the embeddable filters.
    for (krate, never) in [
        (
            "raig-core",
            &["faer", "csv", "plotters", "rerun", "raig-models"][..],
        ),
        (
            "raig-filters",
            &["raig-io", "raig-bench", "csv", "plotters", "rerun"][..],
        ),
        (
            "raig-models",
            &["raig-filters", "raig-io", "raig-bench"][..],
        ),
    ] {
        let deps = dependencies(krate);
        for n in never {
            assert!(!deps.contains(*n), "{krate} must not depend on {n}");
        }
    }
}
