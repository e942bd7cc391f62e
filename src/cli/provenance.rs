//! What a written calibration file says about where it came from: every input file's path
//! and SHA-256, the armcmm version, the options that change the result, and any damage
//! found in the inputs.

use anyhow::Context as _;
use serde_norway::{Mapping, Value};
use sha2::{Digest, Sha256};
use std::io::Read as _;
use std::path::Path;

/// The SHA-256 of a file's bytes, lower-case hex.
pub fn sha256_file(path: &Path) -> anyhow::Result<String> {
    let mut f =
        std::fs::File::open(path).with_context(|| format!("{}: cannot open", path.display()))?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = f
            .read(&mut buf)
            .with_context(|| format!("{}: cannot read", path.display()))?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// The record of one input: its role (`nominal`, `points`, `bag`), its path as given and
/// absolute, and its SHA-256.
pub fn input(role: &str, path: &Path) -> anyhow::Result<Value> {
    let mut m = Mapping::new();
    m.insert("role".into(), role.into());
    m.insert("path".into(), path.display().to_string().into());
    if let Ok(abs) = std::fs::canonicalize(path) {
        m.insert("absolute_path".into(), abs.display().to_string().into());
    }
    m.insert("sha256".into(), sha256_file(path)?.into());
    Ok(Value::Mapping(m))
}

/// Adds the provenance to the `calibration:` entry of `cal`'s metadata and gives the file a
/// description of its own.
pub fn record(
    cal: &mut armcmm::CalibrationFile,
    inputs: Vec<Value>,
    options: Mapping,
    damage: Vec<String>,
    description: String,
) {
    let entry = cal
        .metadata
        .entry("calibration".into())
        .or_insert_with(|| Value::Mapping(Mapping::new()));
    if let Value::Mapping(m) = entry {
        m.insert("armcmm_version".into(), env!("CARGO_PKG_VERSION").into());
        m.insert("inputs".into(), Value::Sequence(inputs));
        m.insert("options".into(), Value::Mapping(options));
        m.insert(
            "input_damage".into(),
            Value::Sequence(damage.into_iter().map(Value::from).collect()),
        );
    }
    cal.metadata
        .insert("description".into(), Value::String(description));
}
