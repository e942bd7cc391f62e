//! The calibration file: YAML with a `parameters:` mapping of the 24 named values
//! (metres, radians), an optional `search_range:` mapping of half-widths, an optional
//! `joint_limits:` mapping of encoder ranges (`theta2: [-2.4, 2.4]`, rad; see
//! [`JointLimits`]), and free metadata under any other top-level key. The same format
//! holds an arm's nominal geometry.
//!
//! Files are written atomically (temporary file in the same directory, fsync, rename), so a
//! reader sees the old file or the new one, never a torn one.

use crate::error::{Error, Result};
use crate::params::{JointLimits, ParamKind, Params, JOINT_NAMES, N_PARAMS, PARAM_NAMES};
use serde_norway::{Mapping, Value};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// Default search half-width for lengths (m).
pub const DEFAULT_LENGTH_RANGE: f64 = 0.002;
/// Default search half-width for angles (rad): 1 degree.
pub const DEFAULT_ANGLE_RANGE: f64 = std::f64::consts::PI / 180.0;

/// A calibration or nominal-geometry file.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationFile {
    /// The model parameters.
    pub params: Params,
    /// Search half-widths around `params` for search-based methods (m, rad).
    pub search_range: [f64; N_PARAMS],
    /// The encoder ranges from `joint_limits:`, if the file gives them; see
    /// [`CalibrationFile::limits`].
    pub joint_limits: Option<JointLimits>,
    /// Every other top-level key, kept as it was (arm id, method, residuals, ...).
    pub metadata: BTreeMap<String, Value>,
}

/// The default search half-widths: 2 mm for lengths, 1 degree for angles.
pub fn default_search_range() -> [f64; N_PARAMS] {
    std::array::from_fn(|i| match ParamKind::of(i) {
        ParamKind::Length => DEFAULT_LENGTH_RANGE,
        ParamKind::Angle => DEFAULT_ANGLE_RANGE,
    })
}

/// Largest length (m) a parameter of an arm CMM may plausibly have.
pub const PLAUSIBLE_LENGTH: f64 = 5.0;

/// Why a geometry is implausible for an arm CMM (a length over [`PLAUSIBLE_LENGTH`], an
/// angle over 2π: typically a file in millimetres or degrees), or None.
pub fn implausible(p: &Params) -> Option<String> {
    for (i, (&v, name)) in p.0.iter().zip(PARAM_NAMES.iter()).enumerate() {
        match ParamKind::of(i) {
            ParamKind::Length if v.abs() > PLAUSIBLE_LENGTH => {
                return Some(format!(
                    "`{name}` is {v} m, more than {PLAUSIBLE_LENGTH} m: lengths are in metres (millimetres?)"
                ))
            }
            ParamKind::Angle if v.abs() > std::f64::consts::TAU => {
                return Some(format!(
                    "`{name}` is {v} rad, more than 2π: angles are in radians (degrees?)"
                ))
            }
            _ => {}
        }
    }
    None
}

impl CalibrationFile {
    /// A file holding `params` with default search ranges and no metadata.
    pub fn new(params: Params) -> Self {
        CalibrationFile {
            params,
            search_range: default_search_range(),
            joint_limits: None,
            metadata: BTreeMap::new(),
        }
    }

    /// The arm's joint limits: the file's `joint_limits:`, or [`JointLimits::DEFAULT`]
    /// when it has none.
    pub fn limits(&self) -> JointLimits {
        self.joint_limits.unwrap_or_default()
    }

    /// Reads and validates a file.
    pub fn read(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        let text = String::from_utf8(bytes).map_err(|_| Error::CalibrationFile {
            path: path.to_path_buf(),
            message: "not a text file (not UTF-8): expected a calibration file (YAML)".into(),
        })?;
        Self::parse(&text, path)
    }

    /// Parses file contents; `path` only names the source in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let err = |message: String| Error::CalibrationFile {
            path: path.to_path_buf(),
            message,
        };
        let root: Value =
            serde_norway::from_str(text).map_err(|e| err(format!("not valid YAML: {e}")))?;
        let Value::Mapping(root) = root else {
            return Err(err(
                "top level must be a mapping with a `parameters:` key".into()
            ));
        };
        let mut params = None;
        let mut search = None;
        let mut joint_limits = None;
        let mut metadata = BTreeMap::new();
        for (k, v) in root {
            let Value::String(key) = k else {
                return Err(err(format!(
                    "top-level key {} is not a string",
                    yaml_text(&k)
                )));
            };
            match key.as_str() {
                "parameters" => params = Some(named_values(&v, "parameters", &err)?),
                "search_range" => search = Some(named_values(&v, "search_range", &err)?),
                "joint_limits" => joint_limits = Some(parse_joint_limits(&v, &err)?),
                _ => {
                    metadata.insert(key, v);
                }
            }
        }
        let params = params.ok_or_else(|| err("no `parameters:` mapping".into()))?;
        let mut values = [0.0; N_PARAMS];
        for (i, name) in PARAM_NAMES.iter().enumerate() {
            values[i] = *params
                .get(*name)
                .ok_or_else(|| err(format!("parameters: missing parameter `{name}`")))?;
        }
        let mut search_range = default_search_range();
        if let Some(search) = search {
            for (i, name) in PARAM_NAMES.iter().enumerate() {
                if let Some(v) = search.get(*name) {
                    if *v < 0.0 {
                        return Err(err(format!(
                            "search_range: `{name}` is negative ({v}); it is a half-width"
                        )));
                    }
                    search_range[i] = *v;
                }
            }
        }
        Ok(CalibrationFile {
            params: Params(values),
            search_range,
            joint_limits,
            metadata,
        })
    }

    /// The file's YAML text: parameters in paper order, shortest round-trip floats.
    pub fn to_yaml(&self) -> String {
        let mut out = String::new();
        if !self.metadata.is_empty() {
            let mut m = Mapping::new();
            for (k, v) in &self.metadata {
                m.insert(Value::String(k.clone()), v.clone());
            }
            // Serialising a mapping of plain values cannot fail.
            out.push_str(&serde_norway::to_string(&m).unwrap_or_default());
        }
        out.push_str("parameters:\n");
        for (name, v) in PARAM_NAMES.iter().zip(self.params.0.iter()) {
            let _ = writeln!(out, "  {name}: {}", yaml_float(*v));
        }
        if self.search_range != default_search_range() {
            out.push_str("search_range:\n");
            for (name, v) in PARAM_NAMES.iter().zip(self.search_range.iter()) {
                let _ = writeln!(out, "  {name}: {}", yaml_float(*v));
            }
        }
        if let Some(limits) = &self.joint_limits {
            out.push_str("joint_limits:\n");
            for (name, (lo, hi)) in JOINT_NAMES.iter().zip(limits.0.iter()) {
                let _ = writeln!(out, "  {name}: [{}, {}]", yaml_float(*lo), yaml_float(*hi));
            }
        }
        out
    }

    /// Writes the file atomically; an existing file at `path` is replaced only once the new
    /// one is complete on disk.
    pub fn write_atomic(&self, path: impl AsRef<Path>) -> Result<()> {
        write_atomic(path.as_ref(), self.to_yaml().as_bytes())
    }
}

/// Shortest round-trip decimal for a finite float, in a form YAML reads back as a float.
fn yaml_float(v: f64) -> String {
    let s = format!("{v:?}");
    if s.contains(['.', 'e', 'E', 'n', 'N']) {
        s
    } else {
        format!("{s}.0")
    }
}

/// Reads a mapping of parameter names to finite numbers; rejects unknown, duplicated,
/// non-numeric and non-finite entries, naming them.
fn named_values(
    v: &Value,
    section: &str,
    err: &dyn Fn(String) -> Error,
) -> Result<BTreeMap<String, f64>> {
    let Value::Mapping(m) = v else {
        return Err(err(format!(
            "`{section}:` must be a mapping of parameter names to numbers"
        )));
    };
    let mut out = BTreeMap::new();
    for (k, v) in m {
        let Value::String(name) = k else {
            return Err(err(format!(
                "{section}: key {} is not a parameter name",
                yaml_text(k)
            )));
        };
        if !PARAM_NAMES.contains(&name.as_str()) {
            return Err(err(format!(
                "{section}: unknown parameter `{name}` (expected one of {})",
                PARAM_NAMES.join(", ")
            )));
        }
        let x = match v {
            Value::Number(n) => n.as_f64(),
            _ => None,
        }
        .ok_or_else(|| {
            err(format!(
                "{section}: `{name}` is not a number ({})",
                yaml_text(v)
            ))
        })?;
        if !x.is_finite() {
            return Err(err(format!("{section}: `{name}` is not finite ({x})")));
        }
        if out.insert(name.clone(), x).is_some() {
            return Err(err(format!("{section}: parameter `{name}` is given twice")));
        }
    }
    Ok(out)
}

/// Reads `joint_limits:`: a mapping of joint names to `[min, max]` (rad); joints it does
/// not name keep [`JointLimits::DEFAULT`]'s range.
fn parse_joint_limits(v: &Value, err: &dyn Fn(String) -> Error) -> Result<JointLimits> {
    let Value::Mapping(m) = v else {
        return Err(err(
            "`joint_limits:` must be a mapping of joint names to [min, max] (rad)".into(),
        ));
    };
    let mut limits = JointLimits::DEFAULT;
    let mut seen = [false; JOINT_NAMES.len()];
    for (k, v) in m {
        let Value::String(name) = k else {
            return Err(err(format!(
                "joint_limits: key {} is not a joint name",
                yaml_text(k)
            )));
        };
        let i = JOINT_NAMES.iter().position(|n| n == name).ok_or_else(|| {
            err(format!(
                "joint_limits: unknown joint `{name}` (expected one of {})",
                JOINT_NAMES.join(", ")
            ))
        })?;
        if std::mem::replace(&mut seen[i], true) {
            return Err(err(format!("joint_limits: joint `{name}` is given twice")));
        }
        let pair = match v {
            Value::Sequence(s) if s.len() == 2 => match (&s[0], &s[1]) {
                (Value::Number(a), Value::Number(b)) => a.as_f64().zip(b.as_f64()),
                _ => None,
            },
            _ => None,
        };
        let (lo, hi) = pair.ok_or_else(|| {
            err(format!(
                "joint_limits: `{name}` must be [min, max], two numbers in radians (is {})",
                yaml_text(v)
            ))
        })?;
        JointLimits::check_range(name, lo, hi).map_err(|m| err(format!("joint_limits: {m}")))?;
        limits.0[i] = (lo, hi);
    }
    Ok(limits)
}

/// A YAML value as the user wrote it (for error messages), on one line.
fn yaml_text(v: &Value) -> String {
    serde_norway::to_string(v)
        .map(|s| s.trim().replace('\n', " "))
        .unwrap_or_else(|_| "?".into())
}

/// Test hook: `ARMCMM_TEST_SLOW_WRITE_MS` = pause (ms) after every 256 bytes written by
/// [`write_atomic`] (and before a history line is appended), so a test can kill the
/// process in the middle of a write or between two.
pub(crate) fn slow_write_delay() -> Option<std::time::Duration> {
    std::env::var("ARMCMM_TEST_SLOW_WRITE_MS")
        .ok()
        .and_then(|v| v.parse::<u64>().ok())
        .filter(|ms| *ms > 0)
        .map(std::time::Duration::from_millis)
}

/// The directory of `path` and a temporary file name beside it (`.NAME.tmpPID`), for
/// writing a file completely before renaming it into place.
pub fn temp_path_beside(path: &Path) -> Result<(PathBuf, PathBuf)> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .ok_or_else(|| Error::Invalid(format!("{} is not a file path", path.display())))?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".tmp{}", std::process::id()));
    let tmp = dir.join(tmp_name);
    Ok((dir, tmp))
}

/// Writes `bytes` to `path` atomically: a temporary file beside it, fsync, rename, fsync
/// of the directory.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let (dir, tmp) = temp_path_beside(path)?;
    let result = (|| -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        match slow_write_delay() {
            // Fault-injection hook for the crash tests: write in chunks, pausing between.
            Some(pause) => {
                for chunk in bytes.chunks(256) {
                    f.write_all(chunk)?;
                    f.flush()?;
                    std::thread::sleep(pause);
                }
            }
            None => f.write_all(bytes)?,
        }
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)?;
        if let Ok(d) = std::fs::File::open(&dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::io(path, e));
    }
    Ok(())
}
