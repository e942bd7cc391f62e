//! The node's parameters as its `rcl_interfaces` parameter services serve them, without
//! DDS: `list_parameters` (rclcpp's prefix and depth rules), `get_parameters`,
//! `get_parameter_types`, `describe_parameters` (from [`descriptors`] and [`crate::live::qos`]) and
//! `set_parameters` / `set_parameters_atomically` (checked by [`descriptors::set_live`]).
//!
//! A set that is refused leaves every value as it was and says why; a set that succeeds
//! gives the new [`NodeConfig`] for the session ([`crate::live::Session::reconfigure`]) and
//! the changed values (for `/parameter_events`). Besides the declared parameters the table
//! holds read-only ones: the `qos_overrides.*` of every endpoint (fixed when the endpoint is
//! created) and `use_sim_time`.
//!
//! As rclcpp's parameter services: names the node does not have get type `NOT_SET` (0) in
//! `get_parameter_types` and `get_parameters`; `describe_parameters` with any unknown name
//! answers with no descriptors; `set_parameters` sets each parameter on its own (one result
//! each), `set_parameters_atomically` all or none.

use crate::live::config::NodeConfig;
use crate::live::descriptors::{self, Descriptor};
use crate::ros::args::ParamValue;

/// rcl_interfaces/srv/ListParameters `DEPTH_RECURSIVE`.
pub const DEPTH_RECURSIVE: u64 = 0;

/// The node's parameter values and descriptors.
#[derive(Debug, Clone)]
pub struct ParameterTable {
    /// The declared parameters with their values (see [`crate::live::config::declared`]).
    declared: Vec<(&'static str, ParamValue)>,
    /// Read-only parameters beyond the declared ones, with their descriptors.
    fixed: Vec<(String, ParamValue, Descriptor)>,
}

/// One parameter change as the services get it: `None` is rcl's `NOT_SET` (undeclare);
/// `Err` a value of a type no parameter here can have (e.g. a byte array), with its name.
pub type Change = (String, Result<Option<ParamValue>, String>);

impl ParameterTable {
    /// A table of the node's declared parameters with the values it runs with, and the
    /// read-only `fixed` ones (QoS overrides, `use_sim_time`).
    pub fn new(
        declared: Vec<(&'static str, ParamValue)>,
        fixed: Vec<(String, ParamValue, Descriptor)>,
    ) -> Self {
        ParameterTable { declared, fixed }
    }

    /// `use_sim_time` as the node has it: read-only, the node's receive clock is the
    /// system clock.
    pub fn use_sim_time(value: bool) -> (String, ParamValue, Descriptor) {
        let name = "use_sim_time".to_string();
        let v = ParamValue::Bool(value);
        let d = Descriptor {
            name: name.clone(),
            type_id: descriptors::type_id(&v),
            description: "Accepted for launch files; the node judges message ages by the system clock and never follows /clock (with sim time, keep max_stamp_lead at 0). Read-only while running: the receive clock is chosen at start.".into(),
            additional_constraints: String::new(),
            range: None,
            read_only: true,
        };
        (name, v, d)
    }

    /// The declared parameters and their values.
    pub fn declared(&self) -> &[(&'static str, ParamValue)] {
        &self.declared
    }

    /// Every parameter name, sorted (as rclcpp keeps them).
    pub fn names(&self) -> Vec<String> {
        let mut n: Vec<String> = self
            .declared
            .iter()
            .map(|(n, _)| n.to_string())
            .chain(self.fixed.iter().map(|(n, _, _)| n.clone()))
            .collect();
        n.sort();
        n.dedup();
        n
    }

    /// The value of `name`, if the node has it.
    pub fn get(&self, name: &str) -> Option<&ParamValue> {
        self.declared
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, v)| v)
            .or_else(|| {
                self.fixed
                    .iter()
                    .find(|(n, _, _)| n == name)
                    .map(|(_, v, _)| v)
            })
    }

    /// rcl_interfaces ParameterType of `name` (0, `NOT_SET`, if the node has no such
    /// parameter).
    pub fn type_of(&self, name: &str) -> u8 {
        self.get(name).map(descriptors::type_id).unwrap_or(0)
    }

    /// The descriptor of `name`, if the node has it.
    pub fn describe(&self, name: &str) -> Option<Descriptor> {
        if let Some((_, _, d)) = self.fixed.iter().find(|(n, _, _)| n == name) {
            return Some(d.clone());
        }
        let v = self.get(name)?;
        descriptors::describe(name, v)
    }

    /// Descriptors of all of `names`, or none if one is unknown (as rclcpp answers).
    pub fn describe_all(&self, names: &[String]) -> Vec<Descriptor> {
        names
            .iter()
            .map(|n| self.describe(n))
            .collect::<Option<Vec<_>>>()
            .unwrap_or_default()
    }

    /// `list_parameters`: the names under `prefixes` (all if empty) within `depth` levels
    /// of `.` ([`DEPTH_RECURSIVE`]: any), and the distinct prefixes (up to the last `.`) of
    /// the names listed, by rclcpp's rules.
    pub fn list(&self, prefixes: &[String], depth: u64) -> (Vec<String>, Vec<String>) {
        let within = |s: &str| depth == DEPTH_RECURSIVE || (s.matches('.').count() as u64) < depth;
        let mut names = Vec::new();
        let mut found = Vec::<String>::new();
        for name in self.names() {
            let all = prefixes.is_empty() && within(&name);
            let under = prefixes.iter().any(|p| {
                name == *p
                    || name
                        .strip_prefix(p.as_str())
                        .filter(|rest| rest.starts_with('.'))
                        .is_some_and(within)
            });
            if all || under {
                if let Some((prefix, _)) = name.rsplit_once('.') {
                    if !found.iter().any(|f| f == prefix) {
                        found.push(prefix.to_string());
                    }
                }
                names.push(name);
            }
        }
        (names, found)
    }

    /// Sets `changes` all or none. On success the table holds the new values, and the
    /// result is the new configuration and the parameters whose value changed; on refusal
    /// nothing changes and the reason names the parameter.
    pub fn set_atomically(
        &mut self,
        changes: &[Change],
    ) -> Result<(NodeConfig, Vec<(String, ParamValue)>), String> {
        let mut live = Vec::with_capacity(changes.len());
        for (name, value) in changes {
            if self.fixed.iter().any(|(n, _, _)| n == name) {
                let why = if name == "use_sim_time" {
                    "the receive clock is chosen at start".to_string()
                } else {
                    "QoS is fixed when the endpoint is created".to_string()
                };
                return Err(format!(
                    "parameter `{name}` is read-only while the node runs ({why}); restart with -p {name}:=..."
                ));
            }
            match value {
                Err(type_name) => {
                    return Err(format!(
                        "parameter `{name}`: a {type_name} is not a value this node takes"
                    ))
                }
                Ok(None) => {
                    return Err(if self.get(name).is_some() {
                        format!("parameter `{name}` cannot be undeclared")
                    } else {
                        format!("parameter `{name}` is not declared by this node")
                    })
                }
                Ok(Some(v)) => live.push((name.clone(), v.clone())),
            }
        }
        let (next, cfg) = descriptors::set_live(&self.declared, &live)?;
        let changed = next
            .iter()
            .zip(&self.declared)
            .filter(|((_, new), (_, old))| new != old)
            .map(|((n, v), _)| (n.to_string(), v.clone()))
            .collect();
        self.declared = next;
        Ok((cfg, changed))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::live::config;
    use crate::live::qos;
    use std::collections::BTreeMap;

    fn table() -> ParameterTable {
        let given: BTreeMap<String, ParamValue> = [(
            "calibration_file".to_string(),
            ParamValue::String("/x/arm.yaml".into()),
        )]
        .into_iter()
        .collect();
        let e = qos::endpoint("joint_states", qos::Entity::Subscription).unwrap();
        let mut fixed = qos::parameters(e, "/joint_states", &e.default);
        fixed.push(ParameterTable::use_sim_time(false));
        ParameterTable::new(config::merge(&given).unwrap().0, fixed)
    }

    fn s(v: &[&str]) -> Vec<String> {
        v.iter().map(|x| x.to_string()).collect()
    }

    #[test]
    fn list_follows_rclcpp_prefix_and_depth_rules() {
        let t = table();
        let (all, prefixes) = t.list(&[], DEPTH_RECURSIVE);
        assert_eq!(all.len(), config::declared().len() + 5);
        assert!(all.windows(2).all(|w| w[0] < w[1]), "sorted: {all:?}");
        assert!(prefixes.contains(&"pairing".to_string()));
        assert!(prefixes.contains(&"qos_overrides./joint_states.subscription".to_string()));
        // Depth 1: names without a `.`.
        let (top, _) = t.list(&[], 1);
        assert!(top.contains(&"auto_capture".to_string()));
        assert!(!top.iter().any(|n| n.contains('.')), "{top:?}");
        let (pairing, p) = t.list(&s(&["pairing"]), DEPTH_RECURSIVE);
        assert_eq!(
            pairing,
            s(&["pairing.history", "pairing.speed_limit", "pairing.window"])
        );
        assert_eq!(p, s(&["pairing"]));
        // A prefix matches whole components only.
        assert!(t.list(&s(&["pair"]), DEPTH_RECURSIVE).0.is_empty());
        // rclcpp counts the separators after the prefix, its own `.` included.
        let (q, _) = t.list(&s(&["qos_overrides"]), 3);
        assert!(q.is_empty(), "{q:?}");
        let (q, _) = t.list(&s(&["qos_overrides"]), 4);
        assert_eq!(q.len(), 4, "{q:?}");
    }

    #[test]
    fn get_types_and_describe() {
        let t = table();
        assert_eq!(t.type_of("pairing.window"), 3);
        assert_eq!(t.type_of("joint_names"), 9);
        assert_eq!(t.type_of("nope"), 0);
        let d = t.describe("base_frame").unwrap();
        assert!(d.read_only && d.description.contains("Read-only while running"));
        let d = t.describe("pairing.window").unwrap();
        assert!(!d.read_only);
        assert_eq!(
            d.range,
            Some(descriptors::Range::Float {
                from: 0.001,
                to: 1.0
            })
        );
        assert!(t.describe("use_sim_time").unwrap().read_only);
        assert_eq!(t.describe_all(&s(&["auto_capture", "base_frame"])).len(), 2);
        assert!(t.describe_all(&s(&["auto_capture", "nope"])).is_empty());
    }

    #[test]
    fn set_refuses_with_reason_and_keeps_values() {
        let mut t = table();
        let before = t.clone();
        let e = t
            .set_atomically(&[("pairing.window".into(), Ok(Some(ParamValue::Double(5.0))))])
            .unwrap_err();
        assert!(e.contains("outside its range"), "{e}");
        let e = t
            .set_atomically(&[(
                "qos_overrides./joint_states.subscription.depth".into(),
                Ok(Some(ParamValue::Integer(3))),
            )])
            .unwrap_err();
        assert!(e.contains("read-only") && e.contains("QoS"), "{e}");
        let e = t
            .set_atomically(&[("auto_capture".into(), Ok(None))])
            .unwrap_err();
        assert!(e.contains("cannot be undeclared"), "{e}");
        let e = t
            .set_atomically(&[("auto_capture".into(), Err("byte array".into()))])
            .unwrap_err();
        assert!(e.contains("byte array"), "{e}");
        assert_eq!(t.declared(), before.declared());
        let (cfg, changed) = t
            .set_atomically(&[
                ("pairing.window".into(), Ok(Some(ParamValue::Double(0.2)))),
                ("auto_capture".into(), Ok(Some(ParamValue::Bool(true)))),
            ])
            .unwrap();
        assert_eq!(cfg.pairing_window, 0.2);
        // auto_capture was already true: only the window changed.
        assert_eq!(
            changed,
            vec![("pairing.window".to_string(), ParamValue::Double(0.2))]
        );
        assert_eq!(t.get("pairing.window"), Some(&ParamValue::Double(0.2)));
    }
}
