//! ROS 2 parameter files (`--params-file`): node keys with wildcards, nested namespaces,
//! `ros__parameters:` flattened to dotted names.

use super::ParamValue;
use crate::error::{Error, Result};
use serde_norway::Value;
use std::path::Path;

/// Matches a parameter-file node key (`/**`, `/ns/node`, `node`, `/**/node`, `/ns/*`)
/// against the fully qualified node name.
fn key_matches(key: &str, fq: &str) -> bool {
    let key = if key.starts_with('/') {
        key.to_string()
    } else {
        format!("/{key}")
    };
    fn glob(p: &[&str], n: &[&str]) -> bool {
        match (p.first(), n.first()) {
            (None, None) => true,
            (Some(&"**"), _) => glob(&p[1..], n) || (!n.is_empty() && glob(p, &n[1..])),
            (Some(&"*"), Some(_)) => glob(&p[1..], &n[1..]),
            (Some(a), Some(b)) if a == b => glob(&p[1..], &n[1..]),
            _ => false,
        }
    }
    let p: Vec<&str> = key[1..].split('/').collect();
    let n: Vec<&str> = fq[1..].split('/').collect();
    glob(&p, &n)
}

fn flatten(
    prefix: &str,
    v: &Value,
    path: &Path,
    out: &mut Vec<(String, ParamValue)>,
) -> Result<()> {
    match v {
        Value::Mapping(m) => {
            for (k, v) in m {
                let key = match k {
                    Value::String(s) => s.clone(),
                    other => {
                        return Err(Error::Invalid(format!(
                            "{}: parameter key {other:?} is not a string",
                            path.display()
                        )))
                    }
                };
                let name = if prefix.is_empty() {
                    key
                } else {
                    format!("{prefix}.{key}")
                };
                flatten(&name, v, path, out)?;
            }
            Ok(())
        }
        _ => {
            let pv = ParamValue::from_yaml(v).ok_or_else(|| {
                Error::Invalid(format!(
                    "{}: parameter `{prefix}`: {v:?} is not a bool, integer, double, string or a flat list of one of those",
                    path.display()
                ))
            })?;
            out.push((prefix.to_string(), pv));
            Ok(())
        }
    }
}

/// Reads a ROS 2 parameter file (`node_key: {ros__parameters: {...}}`, node keys possibly
/// nested as namespaces) and returns, in file order, the parameters of every section that
/// applies to the node `fq` (e.g. `/arm1/armcmm`).
pub fn parse_params_file(text: &str, path: &Path, fq: &str) -> Result<Vec<(String, ParamValue)>> {
    let bad = |m: String| Error::Invalid(format!("{}: {m}", path.display()));
    let root: Value =
        serde_norway::from_str(text).map_err(|e| bad(format!("not valid YAML: {e}")))?;
    let Value::Mapping(root) = root else {
        return Err(bad(
            "expected a mapping of node names to `ros__parameters:`".into(),
        ));
    };
    let mut out = Vec::new();
    fn walk(
        prefix: &str,
        m: &serde_norway::Mapping,
        path: &Path,
        fq: &str,
        out: &mut Vec<(String, ParamValue)>,
    ) -> Result<()> {
        for (k, v) in m {
            let Value::String(key) = k else {
                return Err(Error::Invalid(format!(
                    "{}: node key {k:?} is not a string",
                    path.display()
                )));
            };
            if key == "ros__parameters" {
                if key_matches(if prefix.is_empty() { "/" } else { prefix }, fq) {
                    if !matches!(v, Value::Mapping(_)) {
                        return Err(Error::Invalid(format!(
                            "{}: `{prefix}: ros__parameters:` must be a mapping",
                            path.display()
                        )));
                    }
                    flatten("", v, path, out)?;
                }
                continue;
            }
            let Value::Mapping(inner) = v else {
                return Err(Error::Invalid(format!(
                    "{}: `{key}` must hold `ros__parameters:` (a mapping)",
                    path.display()
                )));
            };
            let trimmed = key.trim_matches('/');
            let next = format!("{prefix}/{trimmed}");
            walk(&next, inner, path, fq, out)?;
        }
        Ok(())
    }
    walk("", &root, path, fq, &mut out)?;
    Ok(out)
}
