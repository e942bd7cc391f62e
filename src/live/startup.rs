//! The node's start: everything resolved from its command line (`--ros-args`) and
//! environment (`ROS_DOMAIN_ID`) before any DDS participant exists, so that a bad argument,
//! parameter or calibration file stops it with one clear error.

use crate::calfile::CalibrationFile;
use crate::error::{Error, Result};
use crate::live::config::{self, NodeConfig, NODE_NAME};
use crate::live::qos::{self, Endpoint, Qos};
use crate::ros::args::{self as ros_args, ParamValue, RosArgs};

/// What the node starts with.
#[derive(Debug, Clone)]
pub struct Startup {
    /// The node's namespace and name (after `__ns` / `__node` remaps).
    pub ns: String,
    pub name: String,
    /// The parsed `--ros-args` (remaps, for resolving topic names).
    pub ros: RosArgs,
    /// Every declared parameter with the value it starts with, in declaration order.
    pub params: Vec<(&'static str, ParamValue)>,
    /// The checked configuration.
    pub cfg: NodeConfig,
    /// The calibration in use, read from `cfg.calibration_file` and checked against
    /// `cfg.arm_id`.
    pub cal: CalibrationFile,
    /// The DDS domain.
    pub domain_id: u16,
    /// `use_sim_time` as given (default false); the node keeps the system clock either way.
    pub use_sim_time: bool,
    /// Every topic endpoint of the node ([`qos::ENDPOINTS`]) with its fully qualified
    /// topic name and its QoS after the `qos_overrides.*` parameters.
    pub endpoints: Vec<EndpointQos>,
}

/// A topic endpoint of the node as it starts.
#[derive(Debug, Clone, PartialEq)]
pub struct EndpointQos {
    pub endpoint: &'static Endpoint,
    /// The fully qualified topic (after namespace and remaps).
    pub topic: String,
    pub qos: Qos,
}

impl Startup {
    /// Resolves `raw` (the arguments after `armcmm node`) and `ros_domain_id` (the
    /// environment's `ROS_DOMAIN_ID`). Applies `--log-level` to the `log` crate at once and
    /// warns about parameters the node does not declare.
    pub fn resolve<S: AsRef<str>>(raw: &[S], ros_domain_id: Option<&str>) -> Result<Startup> {
        let ros = RosArgs::parse(raw)?;
        if !ros.other.is_empty() {
            return Err(Error::Invalid(format!(
                "unexpected arguments {:?}; node options go after --ros-args (e.g. --ros-args -p calibration_file:=cal.yaml)",
                ros.other
            )));
        }
        if let Some(l) = ros.log_level {
            log::set_max_level(l.to_filter());
        }
        let (ns, name) = ros.node_identity("/", NODE_NAME);
        let given = ros.parameters(&ns, &name)?;
        let use_sim_time = match given.get("use_sim_time") {
            None => false,
            Some(ParamValue::Bool(b)) => *b,
            Some(v) => {
                return Err(Error::Invalid(format!(
                    "parameter `use_sim_time`: expected a bool, got a {}",
                    v.type_name()
                )))
            }
        };
        let (params, unknown) = config::merge(&given)?;
        for u in unknown {
            log::warn!("parameter `{u}` is not one of this node's; ignored");
        }
        let cfg = NodeConfig::from_params(&params)?;
        let cal = CalibrationFile::read(&cfg.calibration_file)
            .and_then(|cal| {
                config::check_arm_id(&cfg.arm_id, &cal, &cfg.calibration_file)?;
                Ok(cal)
            })
            .map_err(|e| Error::Startup {
                what: format!(
                    "without the calibration in use (parameter calibration_file = {})",
                    cfg.calibration_file.display()
                ),
                cause: Box::new(e),
            })?;
        let mut endpoints = Vec::with_capacity(qos::ENDPOINTS.len());
        for e in qos::ENDPOINTS {
            let topic = ros.resolve(e.topic, &ns, &name, NODE_NAME)?;
            let q = qos::resolve(e, &topic, &given)?;
            endpoints.push(EndpointQos {
                endpoint: e,
                topic,
                qos: q,
            });
        }
        let resolved: Vec<(String, &Endpoint)> = endpoints
            .iter()
            .map(|e| (e.topic.clone(), e.endpoint))
            .collect();
        for u in qos::unknown_overrides(&resolved, &given) {
            log::warn!(
                "parameter `{u}` names no QoS policy of this node's endpoints; ignored (see `ros2 param list` for qos_overrides.*)"
            );
        }
        let domain_id = ros_args::domain_id(ros_domain_id)?;
        Ok(Startup {
            ns,
            name,
            ros,
            params,
            cfg,
            cal,
            domain_id,
            use_sim_time,
            endpoints,
        })
    }
}
