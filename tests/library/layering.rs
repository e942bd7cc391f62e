//! The library stands without the node and the CLI: built with `--no-default-features`
//! its dependency tree holds no DDS, ROS client, CLI, logging or progress-bar crate, and
//! the fuzz crate depends on the library alone (without its features).

use crate::support::common;
use std::collections::BTreeSet;
use std::process::Command;

/// What the node and the CLI bring, and the library must not.
const FEATURE_ONLY: [&str; 9] = [
    "rustdds",
    "ros2-client",
    "clap",
    "indicatif",
    "env_logger",
    "ctrlc",
    "futures",
    "async-channel",
    "anyhow",
];

/// The crate names of `cargo tree -e normal` (offline) for the top-level package.
fn tree(extra: &[&str]) -> BTreeSet<String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let o = Command::new(cargo)
        .args([
            "tree",
            "--offline",
            "--locked",
            "-e",
            "normal",
            "--prefix",
            "none",
        ])
        .args(extra)
        .arg("--manifest-path")
        .arg(common::repo().join("Cargo.toml"))
        .output()
        .expect("cargo tree runs");
    assert!(
        o.status.success(),
        "cargo tree failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .map(str::to_string)
        .collect()
}

#[test]
fn without_default_features_the_tree_holds_no_dds_ros_cli_or_progress_crate() {
    let lib = tree(&["--no-default-features"]);
    assert!(lib.contains("armcmm") && lib.contains("nalgebra") && lib.contains("mcap"));
    let found: Vec<_> = FEATURE_ONLY.iter().filter(|c| lib.contains(**c)).collect();
    assert!(found.is_empty(), "the bare library pulls in {found:?}");
    // The features do bring them (so the names above are the crates' real names).
    let full = tree(&[]);
    for c in FEATURE_ONLY {
        assert!(full.contains(c), "{c} not in the default tree: {full:?}");
    }
}

#[test]
fn the_fuzz_crate_depends_on_the_library_alone_without_features() {
    let manifest = std::fs::read_to_string(common::repo().join("fuzz/Cargo.toml")).unwrap();
    let deps: Vec<&str> = manifest
        .split("[dependencies]")
        .nth(1)
        .expect("a [dependencies] table")
        .lines()
        .map(str::trim)
        .take_while(|l| !l.starts_with('['))
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .collect();
    assert_eq!(deps.len(), 2, "{deps:?}");
    assert!(
        deps.iter().any(|l| l.starts_with("libfuzzer-sys")),
        "{deps:?}"
    );
    let lib = deps
        .iter()
        .find(|l| l.starts_with("armcmm"))
        .expect("armcmm");
    assert!(
        lib.contains("path = \"..\"") && lib.contains("default-features = false"),
        "{lib}"
    );
    // Its lock file holds none of the features' crates.
    let lock = std::fs::read_to_string(common::repo().join("fuzz/Cargo.lock")).unwrap();
    let names: BTreeSet<&str> = lock
        .lines()
        .filter_map(|l| l.strip_prefix("name = \""))
        .filter_map(|l| l.strip_suffix('"'))
        .collect();
    assert!(names.contains("armcmm") && names.contains("libfuzzer-sys"));
    let found: Vec<_> = FEATURE_ONLY
        .iter()
        .filter(|c| names.contains(**c))
        .collect();
    assert!(found.is_empty(), "fuzz/Cargo.lock holds {found:?}");
}
