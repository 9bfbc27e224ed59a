//! Tidy checks, in the rust-analyzer manner: every Rust file opens with a `//!` line, every
//! module is named in ARCHITECTURE.md's codemap, the crates' raig dependencies are the ones
//! ARCHITECTURE.md lists, each crate depends only on what its layer allows (raig-core stays
//! light, the product crate raig-fuse has no CLI or lab dependency even transitively), and no
//! file of a crate imports one that imports it back.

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

/// The workspace's crates, by name and folder (relative to the root).
const CRATES: &[(&str, &str)] = &[
    ("raig-core", "raig-core"),
    ("raig-models", "raig-models"),
    ("raig-filters", "raig-filters"),
    ("raig-io", "raig-io"),
    ("raig-sim", "raig-sim"),
    ("raig-fuse", "raig-fuse"),
    ("raig-bench", "raig-bench"),
    ("raig-cli", "raig-cli"),
    ("raig-py", "raig-py"),
    ("raig-fuzz", "xtask/fuzz"),
    ("raig-peer", "xtask/peer"),
    ("xtask", "xtask"),
];

fn folder(krate: &str) -> PathBuf {
    let (_, dir) = CRATES
        .iter()
        .find(|(name, _)| *name == krate)
        .unwrap_or_else(|| panic!("{krate} is not in CRATES"));
    root().join(dir)
}

fn sources() -> Vec<PathBuf> {
    let mut files = Vec::new();
    for (krate, _) in CRATES {
        if *krate != "xtask" {
            rust_files(&folder(krate), &mut files);
        }
    }
    rust_files(&root().join("xtask"), &mut files);
    files.sort();
    files.dedup();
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
fn every_module_is_in_the_codemap() {
    let codemap = std::fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    let mut missing = Vec::new();
    for path in sources() {
        let text = std::fs::read_to_string(&path).unwrap();
        for line in text.lines() {
            let line = line.trim();
            let Some(name) = line
                .strip_prefix("pub mod ")
                .or_else(|| line.strip_prefix("pub(crate) mod "))
                .or_else(|| line.strip_prefix("mod "))
                .and_then(|l| l.strip_suffix(';'))
            else {
                continue;
            };
            // Test-only helper modules of integration tests are not part of the codemap.
            if path
                .components()
                .any(|c| c.as_os_str() == "tests" || c.as_os_str() == "benches")
            {
                continue;
            }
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
    let text = std::fs::read_to_string(folder(krate).join("Cargo.toml")).unwrap();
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
                "flate2",
                "glob",
                // ROS 2 bags: the MCAP container and its chunk codecs.
                "lz4",
                "mcap",
                "memchr",
                "npyz",
                "rayon",
                "ryu",
                "serde",
                "serde_json",
                "tempfile",
                "thiserror",
                "toml",
                "zstd",
            ],
        ),
        (
            "raig-sim",
            &[
                "raig-core",
                "raig-io",
                "rand",
                "rand_distr",
                "rayon",
                "serde",
                "thiserror",
                "toml",
            ],
        ),
        (
            "raig-fuse",
            &[
                "raig-core",
                "raig-models",
                "raig-filters",
                "raig-io",
                "serde",
                "thiserror",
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

/// The raig crates each crate's Cargo.toml depends on (normal dependencies, optional ones too).
fn raig_dependencies(krate: &str) -> BTreeSet<String> {
    dependencies(krate)
        .into_iter()
        .filter(|d| d.starts_with("raig-"))
        .collect()
}

#[test]
fn crate_dependencies_are_the_ones_architecture_md_lists() {
    let text = std::fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    let section = text
        .split("## Crate dependencies")
        .nth(1)
        .expect("ARCHITECTURE.md has a `## Crate dependencies` section")
        .split("\n## ")
        .next()
        .unwrap();
    let mut listed = std::collections::BTreeMap::new();
    for line in section.lines() {
        let Some(rest) = line.strip_prefix("- `") else {
            continue;
        };
        let (krate, deps) = rest.split_once("` -> ").expect("- `crate` -> deps");
        let deps: BTreeSet<String> = if deps.trim() == "(none)" {
            BTreeSet::new()
        } else {
            deps.split(',').map(|d| d.trim().to_string()).collect()
        };
        listed.insert(krate.to_string(), deps);
    }
    for (krate, _) in CRATES.iter().filter(|(k, _)| *k != "xtask") {
        let stated = listed
            .get(*krate)
            .unwrap_or_else(|| panic!("ARCHITECTURE.md does not list {krate}'s dependencies"));
        assert_eq!(
            &raig_dependencies(krate),
            stated,
            "{krate}: Cargo.toml's raig dependencies against ARCHITECTURE.md's"
        );
    }
    assert!(
        !dependencies("xtask").iter().any(|d| d.starts_with("raig-")),
        "xtask stays light: it runs raig's binaries, it does not link raig"
    );
}

/// The packages `cargo tree` lists for `args` (normal dependencies, from the lock file).
fn tree(args: &[&str]) -> BTreeSet<String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_string());
    let out = std::process::Command::new(cargo)
        .current_dir(root())
        .args([
            "tree",
            "--offline",
            "--locked",
            "-e",
            "normal",
            "--prefix",
            "none",
        ])
        .args(["--format", "{p}"])
        .args(args)
        .output()
        .expect("cargo tree runs");
    assert!(
        out.status.success(),
        "cargo tree {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .map(str::to_string)
        .collect()
}

#[test]
fn the_product_path_links_no_cli_or_lab() {
    const NEVER: &[&str] = &[
        "clap",
        "plotters",
        "argmin",
        "indicatif",
        "rerun",
        "raig-bench",
        "raig-cli",
    ];
    for args in [
        &["-p", "raig-fuse"][..],
        &["-p", "raig-py", "--no-default-features"][..],
    ] {
        let packages = tree(args);
        assert!(packages.contains("raig-filters"), "{args:?}: {packages:?}");
        let found: Vec<&&str> = NEVER.iter().filter(|n| packages.contains(**n)).collect();
        assert!(found.is_empty(), "cargo tree {args:?} has {found:?}");
    }
    // The lab part of the Python package is what brings raig-bench in.
    assert!(tree(&["-p", "raig-py"]).contains("raig-bench"));
}

/// The module file that `path` (the segments after `crate::`) names in the crate at `src`,
/// the longest prefix that is a file: `a::b::C` is `a/b.rs`, `a/b/mod.rs` or else `a.rs`.
fn module_file(src: &Path, path: &[&str]) -> Option<PathBuf> {
    for len in (1..=path.len()).rev() {
        let rel: PathBuf = path[..len].iter().collect();
        for candidate in [rel.with_extension("rs"), rel.join("mod.rs")] {
            if src.join(&candidate).is_file() {
                return Some(candidate);
            }
        }
    }
    None
}

/// The module path of a file relative to `src` (`a/b.rs` and `a/b/mod.rs` are `a::b`; the
/// crate root is empty).
fn module_path(file: &Path) -> Vec<String> {
    let mut parts: Vec<String> = file
        .iter()
        .map(|c| c.to_string_lossy().into_owned())
        .collect();
    let last = parts.pop().unwrap();
    let stem = last.trim_end_matches(".rs");
    if !["mod", "lib", "main"].contains(&stem) {
        parts.push(stem.to_string());
    }
    parts
}

/// Every `crate::` and `super::` path a file uses (outside comments), as segments from the
/// crate root.
fn imported_paths(text: &str, own: &[String]) -> Vec<Vec<String>> {
    let mut paths = Vec::new();
    for line in text.lines() {
        let code = line.split("//").next().unwrap_or("");
        for (marker, base) in [("crate::", 0usize), ("super::", 1)] {
            let mut rest = code;
            while let Some(at) = rest.find(marker) {
                let before = rest[..at].chars().last();
                rest = &rest[at + marker.len()..];
                if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
                    continue;
                }
                let mut prefix: Vec<String> = if base == 0 {
                    Vec::new()
                } else {
                    own[..own.len().saturating_sub(1)].to_vec()
                };
                let mut tail = rest;
                // super::super::...
                while let Some(t) = tail.strip_prefix("super::") {
                    prefix.pop();
                    tail = t;
                }
                let segments: Vec<String> = tail
                    .split("::")
                    .map(|s| {
                        s.chars()
                            .take_while(|c| c.is_alphanumeric() || *c == '_')
                            .collect::<String>()
                    })
                    .take_while(|s| !s.is_empty())
                    .collect();
                prefix.extend(segments);
                paths.push(prefix);
            }
        }
    }
    paths
}

#[test]
fn no_file_imports_one_that_imports_it_back() {
    let mut cycles = Vec::new();
    for (krate, _) in CRATES {
        let src = folder(krate).join("src");
        let mut files = Vec::new();
        rust_files(&src, &mut files);
        // file -> the files it imports (test modules inside a file are part of it).
        let mut edges: std::collections::BTreeMap<PathBuf, BTreeSet<PathBuf>> =
            std::collections::BTreeMap::new();
        for file in &files {
            let rel = file.strip_prefix(&src).unwrap().to_path_buf();
            let own = module_path(&rel);
            let text = std::fs::read_to_string(file).unwrap();
            // `#[cfg(test)] mod tests` blocks import their parent by design; leave them out.
            let code = text.split("#[cfg(test)]\nmod tests").next().unwrap();
            let targets = edges.entry(rel.clone()).or_default();
            for path in imported_paths(code, &own) {
                let segments: Vec<&str> = path.iter().map(String::as_str).collect();
                let target = if segments.is_empty() {
                    None
                } else {
                    module_file(&src, &segments)
                };
                // A path of the crate root's own items (`crate::Thing`) names lib.rs.
                let target = target.unwrap_or_else(|| {
                    if src.join("lib.rs").is_file() {
                        PathBuf::from("lib.rs")
                    } else {
                        PathBuf::from("main.rs")
                    }
                });
                if target != rel {
                    targets.insert(target);
                }
            }
        }
        // A cycle: a path from a file back to itself.
        for start in edges.keys() {
            let mut stack: Vec<(PathBuf, Vec<PathBuf>)> =
                vec![(start.clone(), vec![start.clone()])];
            let mut seen = BTreeSet::new();
            while let Some((at, trail)) = stack.pop() {
                for next in edges.get(&at).into_iter().flatten() {
                    if next == start {
                        let names: Vec<String> =
                            trail.iter().map(|p| p.display().to_string()).collect();
                        cycles.push(format!(
                            "{krate}: {} -> {}",
                            names.join(" -> "),
                            start.display()
                        ));
                    } else if seen.insert(next.clone()) {
                        let mut longer = trail.clone();
                        longer.push(next.clone());
                        stack.push((next.clone(), longer));
                    }
                }
            }
        }
    }
    cycles.sort();
    cycles.dedup();
    assert!(
        cycles.is_empty(),
        "file-level import cycles:\n{}",
        cycles.join("\n")
    );
}
