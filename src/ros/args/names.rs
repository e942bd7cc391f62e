//! ROS 2 names: validation of namespaces and node names, and resolution of relative,
//! absolute and private (`~/`) names.

use crate::error::{Error, Result};

pub(super) fn fully_qualified(ns: &str, node: &str) -> String {
    if ns == "/" {
        format!("/{node}")
    } else {
        format!("{ns}/{node}")
    }
}

fn validate_token(t: &str, what: &str, full: &str) -> Result<()> {
    if t.is_empty() {
        return Err(Error::Invalid(format!("{what} `{full}` has an empty part")));
    }
    if t.starts_with(|c: char| c.is_ascii_digit()) {
        return Err(Error::Invalid(format!(
            "{what} `{full}`: `{t}` starts with a digit"
        )));
    }
    if !t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') || t.contains("__") {
        return Err(Error::Invalid(format!(
            "{what} `{full}`: `{t}` may hold only letters, digits and single underscores"
        )));
    }
    Ok(())
}

pub(super) fn validate_namespace(ns: &str) -> Result<()> {
    if ns == "/" {
        return Ok(());
    }
    let Some(rest) = ns.strip_prefix('/') else {
        return Err(Error::Invalid(format!("namespace `{ns}` must be absolute")));
    };
    for t in rest.split('/') {
        validate_token(t, "namespace", ns)?;
    }
    Ok(())
}

pub(super) fn validate_base_name(n: &str) -> Result<()> {
    validate_token(n, "node name", n)
}

/// Expands `name` (relative `a/b`, absolute `/a/b` or private `~/a`) for the node `node` in
/// namespace `ns`, and checks it is a valid ROS 2 name.
pub fn resolve_name(name: &str, ns: &str, node: &str) -> Result<String> {
    validate_namespace(ns)?;
    validate_base_name(node)?;
    let base = |s: &str| {
        if s == "/" {
            String::new()
        } else {
            s.to_string()
        }
    };
    let full = if name == "~" {
        fully_qualified(ns, node)
    } else if let Some(rest) = name.strip_prefix("~/") {
        format!("{}/{rest}", fully_qualified(ns, node))
    } else if name.starts_with('/') {
        name.to_string()
    } else {
        format!("{}/{name}", base(ns))
    };
    let body = full.strip_prefix('/').unwrap_or(&full);
    if body.is_empty() || full.ends_with('/') {
        return Err(Error::Invalid(format!(
            "name `{name}` is empty or ends in `/`"
        )));
    }
    for t in body.split('/') {
        validate_token(t, "name", name)?;
    }
    Ok(full)
}
