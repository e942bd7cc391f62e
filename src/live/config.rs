//! The node's ROS parameters: names, defaults, types, and the checked configuration they
//! make. DDS-free, so the rules are tested without a network.

use crate::error::{Error, Result};
use crate::ros::args::ParamValue;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Default node name.
pub const NODE_NAME: &str = "armcmm";

/// How services map onto DDS topics.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ServiceMappingChoice {
    /// rmw_fastrtps (the ROS 2 default): request id in the related_sample_identity parameter.
    Enhanced,
    /// rmw_cyclonedds: a 16-byte request header in the payload.
    Cyclone,
}

/// The checked node configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeConfig {
    /// The calibration in use; read at start, rewritten atomically by `~/calibrate`.
    pub calibration_file: PathBuf,
    /// Frame of `probe/position` and parent frame of the TF.
    pub base_frame: String,
    /// Child frame of the probe TF.
    pub probe_frame: String,
    /// Message joint names for theta0, theta1, alpha1, theta2, alpha2, theta3.
    pub joint_names: Vec<String>,
    pub service_mapping: ServiceMappingChoice,
    /// Frame reference points must be in (default: `base_frame`).
    pub reference_frame: String,
    /// Every reference point becomes a control point (else only on `~/capture_point`).
    pub auto_capture: bool,
    /// Where gathered control points are recorded (CSV).
    pub points_file: PathBuf,
    /// Publish the probe on `/tf`.
    pub publish_tf: bool,
    /// Period of `/diagnostics` (s).
    pub diagnostics_period: f64,
    /// At most one warning per reason per this period (s).
    pub warn_period: f64,
    /// Pairing: half-width of the time window around a reference stamp (s).
    pub pairing_window: f64,
    /// Pairing: fastest joint motion still counted as still (rad/s).
    pub pairing_speed_limit: f64,
    /// Pairing: joint history kept for pairing (s).
    pub pairing_history: f64,
    /// Default calibration method (`default`, `lm`, `gn`, `ga`).
    pub calibration_method: String,
    /// Seed for the calibration's random parts.
    pub calibration_seed: u64,
    /// If non-empty, the calibration file's `arm_id` must equal it (at start and in every
    /// file the node writes), so one arm's calibration cannot drive another.
    pub arm_id: String,
    /// Largest lead of a message stamp over the receive clock (s); beyond it the message
    /// is rejected as `future_stamp`. Infinite when the parameter is 0 (the default: sim
    /// time and fast replays run ahead of the wall clock).
    pub max_stamp_lead: f64,
    /// Joint states older than this (s) make their diagnostic STALE.
    pub joint_timeout: f64,
    /// Reference points older than this (s) make their diagnostic STALE.
    pub reference_timeout: f64,
}

/// Checks that `cal` (read from `path`) belongs to the arm `arm_id`: nothing to check when
/// `arm_id` is empty; otherwise the file's `arm_id` metadata must be present and equal.
pub fn check_arm_id(
    arm_id: &str,
    cal: &crate::CalibrationFile,
    path: &std::path::Path,
) -> Result<()> {
    if arm_id.is_empty() {
        return Ok(());
    }
    let found = cal.metadata.get("arm_id").map(|v| match v {
        serde_norway::Value::String(s) => s.clone(),
        serde_norway::Value::Number(n) => n.to_string(),
        other => serde_norway::to_string(other)
            .map(|s| s.trim().to_string())
            .unwrap_or_default(),
    });
    match found {
        Some(f) if f == arm_id => Ok(()),
        Some(f) => Err(Error::CalibrationFile {
            path: path.to_path_buf(),
            message: format!("arm_id is `{f}` but this node is arm `{arm_id}` (parameter arm_id)"),
        }),
        None => Err(Error::CalibrationFile {
            path: path.to_path_buf(),
            message: format!(
                "no arm_id in the file, and parameter arm_id is `{arm_id}`: cannot confirm it is this arm's"
            ),
        }),
    }
}

/// Every declared parameter with its default ([`crate::defaults`]), in declaration order.
pub fn declared() -> Vec<(&'static str, ParamValue)> {
    use crate::defaults as d;
    use ParamValue::*;
    vec![
        ("calibration_file", String("".into())),
        ("base_frame", String(d::BASE_FRAME.into())),
        ("probe_frame", String(d::PROBE_FRAME.into())),
        (
            "joint_names",
            StringArray(d::JOINT_NAMES.iter().map(|s| s.to_string()).collect()),
        ),
        ("service_mapping", String("enhanced".into())),
        ("reference_frame", String("".into())),
        ("auto_capture", Bool(true)),
        ("points_file", String("".into())),
        ("publish_tf", Bool(true)),
        ("diagnostics_period", Double(d::DIAGNOSTICS_PERIOD)),
        ("warn_throttle_period", Double(d::WARN_THROTTLE_PERIOD)),
        ("pairing.window", Double(d::PAIRING_WINDOW)),
        ("pairing.speed_limit", Double(d::PAIRING_SPEED_LIMIT)),
        ("pairing.history", Double(d::PAIRING_HISTORY)),
        ("calibration.method", String(d::CALIBRATION_METHOD.into())),
        ("calibration.seed", Integer(1)),
        ("arm_id", String("".into())),
        ("max_stamp_lead", Double(0.0)), // 0: off (d::MAX_STAMP_LEAD)
        ("joint_timeout", Double(d::JOINT_TIMEOUT)),
        ("reference_timeout", Double(d::REFERENCE_TIMEOUT)),
    ]
}

/// The parameters the node runs with: the defaults overridden by `given`; names the node
/// does not declare are returned in the second list (to be warned about).
pub fn merge(
    given: &BTreeMap<String, ParamValue>,
) -> Result<(Vec<(&'static str, ParamValue)>, Vec<String>)> {
    let mut out = declared();
    for (name, value) in out.iter_mut() {
        if let Some(v) = given.get(*name) {
            *value = coerce(name, value, v)?;
            crate::live::descriptors::check_range(name, value).map_err(Error::Invalid)?;
        }
    }
    let unknown = given
        .keys()
        .filter(|k| {
            !out.iter().any(|(n, _)| n == k)
                && k.as_str() != "use_sim_time"
                && !crate::live::qos::is_override(k)
        })
        .cloned()
        .collect();
    Ok((out, unknown))
}

/// `v` as the type of `default` (an integer where a double is expected converts), or an
/// error naming the parameter.
pub fn coerce(name: &str, default: &ParamValue, v: &ParamValue) -> Result<ParamValue> {
    use ParamValue::*;
    Ok(match (default, v) {
        (Double(_), Integer(i)) => Double(*i as f64),
        (DoubleArray(_), IntegerArray(a)) => DoubleArray(a.iter().map(|i| *i as f64).collect()),
        (a, b) if std::mem::discriminant(a) == std::mem::discriminant(b) => b.clone(),
        _ => {
            return Err(Error::Invalid(format!(
                "parameter `{name}`: expected a {}, got a {} ({})",
                default.type_name(),
                v.type_name(),
                shown(Some(v))
            )))
        }
    })
}

/// A parameter value as it is written on a command line (`-p name:=value`), or
/// `nothing`.
fn shown(v: Option<&ParamValue>) -> std::string::String {
    use ParamValue::*;
    fn list<T: std::fmt::Display>(a: &[T]) -> std::string::String {
        let items: Vec<std::string::String> = a.iter().map(|x| x.to_string()).collect();
        format!("[{}]", items.join(", "))
    }
    match v {
        None => "nothing".into(),
        Some(Bool(b)) => b.to_string(),
        Some(Integer(i)) => i.to_string(),
        Some(Double(d)) => d.to_string(),
        Some(String(s)) => format!("`{s}`"),
        Some(BoolArray(a)) => list(a),
        Some(IntegerArray(a)) => list(a),
        Some(DoubleArray(a)) => list(a),
        Some(StringArray(a)) => list(a),
    }
}

fn get<'a>(params: &'a [(&'static str, ParamValue)], name: &str) -> Option<&'a ParamValue> {
    params.iter().find(|(n, _)| *n == name).map(|(_, v)| v)
}

fn string(params: &[(&'static str, ParamValue)], name: &str) -> Result<String> {
    match get(params, name) {
        Some(ParamValue::String(s)) => Ok(s.clone()),
        other => Err(Error::Invalid(format!(
            "parameter `{name}`: expected a string, got {}",
            shown(other)
        ))),
    }
}

fn boolean(params: &[(&'static str, ParamValue)], name: &str) -> Result<bool> {
    match get(params, name) {
        Some(ParamValue::Bool(b)) => Ok(*b),
        other => Err(Error::Invalid(format!(
            "parameter `{name}`: expected a bool, got {}",
            shown(other)
        ))),
    }
}

fn positive(params: &[(&'static str, ParamValue)], name: &str) -> Result<f64> {
    match get(params, name).and_then(ParamValue::as_f64) {
        Some(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(Error::Invalid(format!(
            "parameter `{name}`: expected a positive number, got {}",
            shown(get(params, name))
        ))),
    }
}

impl NodeConfig {
    /// Checks merged parameters (see [`merge`]).
    pub fn from_params(params: &[(&'static str, ParamValue)]) -> Result<NodeConfig> {
        let calibration_file = string(params, "calibration_file")?;
        if calibration_file.is_empty() {
            return Err(Error::Invalid(
                "parameter `calibration_file` is required (the calibration in use, YAML); \
                 e.g. --ros-args -p calibration_file:=bags/nominal.yaml"
                    .into(),
            ));
        }
        let calibration_file = PathBuf::from(calibration_file);
        let joint_names = match get(params, "joint_names") {
            Some(ParamValue::StringArray(a)) => a.clone(),
            other => {
                return Err(Error::Invalid(format!(
                    "parameter `joint_names`: expected a string array, got {}",
                    shown(other)
                )))
            }
        };
        crate::ingest::JointMatcher::new(&joint_names)?;
        let service_mapping = match string(params, "service_mapping")?.as_str() {
            "enhanced" => ServiceMappingChoice::Enhanced,
            "cyclone" => ServiceMappingChoice::Cyclone,
            other => {
                return Err(Error::Invalid(format!(
                    "parameter `service_mapping`: `{other}` is neither `enhanced` (rmw_fastrtps) nor `cyclone` (rmw_cyclonedds)"
                )))
            }
        };
        let base_frame = string(params, "base_frame")?;
        if base_frame.is_empty() {
            return Err(Error::Invalid("parameter `base_frame` is empty".into()));
        }
        let reference_frame = match string(params, "reference_frame")? {
            s if s.is_empty() => base_frame.clone(),
            s => s,
        };
        let points_file = match string(params, "points_file")? {
            s if s.is_empty() => {
                let stem = calibration_file
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_else(|| "calibration".into());
                calibration_file.with_file_name(format!("{stem}.points.csv"))
            }
            s => PathBuf::from(s),
        };
        let calibration_method = string(params, "calibration.method")?;
        calibration_method
            .parse::<crate::calib::Method>()
            .map_err(|e| Error::Invalid(format!("parameter `calibration.method`: {e}")))?;
        let calibration_seed = match get(params, "calibration.seed") {
            Some(ParamValue::Integer(i)) if *i >= 0 => *i as u64,
            other => {
                return Err(Error::Invalid(format!(
                    "parameter `calibration.seed`: expected a non-negative integer, got {}",
                    shown(other)
                )))
            }
        };
        Ok(NodeConfig {
            calibration_file,
            base_frame,
            probe_frame: string(params, "probe_frame")?,
            joint_names,
            service_mapping,
            reference_frame,
            auto_capture: boolean(params, "auto_capture")?,
            points_file,
            publish_tf: boolean(params, "publish_tf")?,
            diagnostics_period: positive(params, "diagnostics_period")?,
            warn_period: positive(params, "warn_throttle_period")?,
            pairing_window: positive(params, "pairing.window")?,
            pairing_speed_limit: positive(params, "pairing.speed_limit")?,
            pairing_history: positive(params, "pairing.history")?,
            calibration_method,
            calibration_seed,
            arm_id: string(params, "arm_id")?,
            max_stamp_lead: match get(params, "max_stamp_lead").and_then(ParamValue::as_f64) {
                Some(v) if v == 0.0 => f64::INFINITY,
                Some(v) if v.is_finite() && v > 0.0 => v,
                other => {
                    return Err(Error::Invalid(format!(
                        "parameter `max_stamp_lead`: expected 0 (off) or a positive number of seconds, got {}",
                        other.map_or("nothing".into(), |v| v.to_string())
                    )))
                }
            },
            joint_timeout: positive(params, "joint_timeout")?,
            reference_timeout: positive(params, "reference_timeout")?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn given(pairs: &[(&str, ParamValue)]) -> BTreeMap<String, ParamValue> {
        pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.clone()))
            .collect()
    }

    #[test]
    fn calibration_file_is_required() {
        let (p, _) = merge(&BTreeMap::new()).unwrap();
        let e = NodeConfig::from_params(&p).unwrap_err().to_string();
        assert!(e.contains("calibration_file"), "{e}");
    }

    #[test]
    fn defaults_and_overrides() {
        let (p, unknown) = merge(&given(&[
            ("calibration_file", ParamValue::String("/x/cal.yaml".into())),
            ("diagnostics_period", ParamValue::Integer(2)),
            ("service_mapping", ParamValue::String("cyclone".into())),
            ("bogus", ParamValue::Bool(true)),
        ]))
        .unwrap();
        assert_eq!(unknown, vec!["bogus".to_string()]);
        let c = NodeConfig::from_params(&p).unwrap();
        assert_eq!(c.diagnostics_period, 2.0);
        assert_eq!(c.service_mapping, ServiceMappingChoice::Cyclone);
        assert_eq!(c.reference_frame, "base_link");
        assert_eq!(c.points_file, PathBuf::from("/x/cal.points.csv"));
        assert_eq!(c.joint_names.len(), 6);
    }

    #[test]
    fn wrong_types_and_values_are_errors() {
        assert!(merge(&given(&[("base_frame", ParamValue::Integer(1))])).is_err());
        let (p, _) = merge(&given(&[
            ("calibration_file", ParamValue::String("c.yaml".into())),
            ("service_mapping", ParamValue::String("zenoh".into())),
        ]))
        .unwrap();
        assert!(NodeConfig::from_params(&p).is_err());
        let (p, _) = merge(&given(&[
            ("calibration_file", ParamValue::String("c.yaml".into())),
            (
                "joint_names",
                ParamValue::StringArray(vec!["a".into(), "b".into()]),
            ),
        ]))
        .unwrap();
        assert!(NodeConfig::from_params(&p).is_err());
    }
}
