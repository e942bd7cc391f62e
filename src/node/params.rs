//! The node's own `rcl_interfaces` parameter services (`~/list_parameters`,
//! `~/describe_parameters`, `~/get_parameters`, `~/get_parameter_types`, `~/set_parameters`,
//! `~/set_parameters_atomically`), on the node's `service_mapping`, answered from the
//! library's [`ParameterTable`]. A successful set reconfigures the session at once (the
//! requests are handled on the message loop, between messages) and is announced on
//! `/parameter_events` through ros2-client's parameter store.

use super::wire::to_ros;
use anyhow::anyhow;
use armcmm::live::descriptors::{Descriptor, Range};
use armcmm::live::parameters::{Change, ParameterTable};
use armcmm::live::Session;
use armcmm::ros::args::ParamValue;
use armcmm::ros::msgs::Time;
use futures::stream::{BoxStream, StreamExt};
use ros2_client::parameters::raw;
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::rcl_interfaces as rcl;
use ros2_client::{Name, Node, QosProfile, RmwRequestId, Server, ServiceMapping, ServiceTypeName};

/// rmw_qos_profile_parameters: reliable, volatile, keep last 1000.
fn parameter_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability(Reliability::Reliable {
            when_full: WhenFull::DEFAULT,
        })
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 1000 })
}

/// The six servers.
pub struct ParamServers {
    list: Server<rcl::ListParametersRequest, rcl::ListParametersResponse>,
    describe: Server<rcl::DescribeParametersRequest, rcl::DescribeParametersResponse>,
    get: Server<rcl::GetParametersRequest, rcl::GetParametersResponse>,
    types: Server<rcl::GetParameterTypesRequest, rcl::GetParameterTypesResponse>,
    set: Server<rcl::SetParametersRequest, rcl::SetParametersResponse>,
    set_atomically: Server<rcl::SetParametersRequest, rcl::SetParametersAtomicallyResponse>,
}

/// A request to one of them.
pub enum Request {
    List(RmwRequestId, rcl::ListParametersRequest),
    Describe(RmwRequestId, rcl::DescribeParametersRequest),
    Get(RmwRequestId, rcl::GetParametersRequest),
    Types(RmwRequestId, rcl::GetParameterTypesRequest),
    Set(RmwRequestId, rcl::SetParametersRequest),
    SetAtomically(RmwRequestId, rcl::SetParametersRequest),
}

impl ParamServers {
    /// Creates the servers under the node's private names (`~/...`, resolved by `resolve`).
    pub fn create(
        node: &mut Node,
        mapping: ServiceMapping,
        resolve: &dyn Fn(&str) -> anyhow::Result<Name>,
    ) -> anyhow::Result<Self> {
        let q = parameter_qos();
        macro_rules! server {
            ($name:literal, $ty:literal) => {
                node.create_server(
                    mapping,
                    &resolve(concat!("~/", $name))?,
                    &ServiceTypeName::new("rcl_interfaces", $ty),
                    q.clone(),
                    q.clone(),
                )
                .map_err(|e| anyhow!("service ~/{}: {e:?}", $name))?
            };
        }
        Ok(ParamServers {
            list: server!("list_parameters", "ListParameters"),
            describe: server!("describe_parameters", "DescribeParameters"),
            get: server!("get_parameters", "GetParameters"),
            types: server!("get_parameter_types", "GetParameterTypes"),
            set: server!("set_parameters", "SetParameters"),
            set_atomically: server!("set_parameters_atomically", "SetParametersAtomically"),
        })
    }

    /// Every request to the six, as one stream (bad requests are logged and skipped).
    pub fn requests(&self) -> BoxStream<'_, Request> {
        fn ok<T>(service: &'static str, r: ros2_client::ReadResult<T>) -> Option<T> {
            match r {
                Ok(x) => Some(x),
                Err(e) => {
                    log::warn!("~/{service}: bad request: {e:?}");
                    None
                }
            }
        }
        futures::stream::select_all([
            self.list
                .receive_request_stream()
                .filter_map(|r| async move {
                    ok("list_parameters", r).map(|(i, q)| Request::List(i, q))
                })
                .boxed(),
            self.describe
                .receive_request_stream()
                .filter_map(|r| async move {
                    ok("describe_parameters", r).map(|(i, q)| Request::Describe(i, q))
                })
                .boxed(),
            self.get
                .receive_request_stream()
                .filter_map(
                    |r| async move { ok("get_parameters", r).map(|(i, q)| Request::Get(i, q)) },
                )
                .boxed(),
            self.types
                .receive_request_stream()
                .filter_map(|r| async move {
                    ok("get_parameter_types", r).map(|(i, q)| Request::Types(i, q))
                })
                .boxed(),
            self.set
                .receive_request_stream()
                .filter_map(
                    |r| async move { ok("set_parameters", r).map(|(i, q)| Request::Set(i, q)) },
                )
                .boxed(),
            self.set_atomically
                .receive_request_stream()
                .filter_map(|r| async move {
                    ok("set_parameters_atomically", r).map(|(i, q)| Request::SetAtomically(i, q))
                })
                .boxed(),
        ])
        .boxed()
    }

    /// Answers `request` from `table`; a successful set reconfigures `session` and is
    /// published on `/parameter_events` by `node`.
    pub fn handle(
        &self,
        request: Request,
        table: &mut ParameterTable,
        session: &mut Session,
        node: &Node,
        now: Time,
    ) {
        let sent = match request {
            Request::List(id, q) => {
                let (names, prefixes) = table.list(&q.prefixes, q.depth);
                let result = rcl::ListParametersResult { names, prefixes };
                self.list
                    .send_response(id, rcl::ListParametersResponse { result })
            }
            Request::Describe(id, q) => {
                let values = table
                    .describe_all(&q.names)
                    .into_iter()
                    .map(descriptor)
                    .collect();
                self.describe
                    .send_response(id, rcl::DescribeParametersResponse { values })
            }
            Request::Get(id, q) => {
                let values = q
                    .names
                    .iter()
                    .map(|n| match table.get(n) {
                        Some(v) => to_ros(v).into(),
                        None => ros2_client::ParameterValue::NotSet.into(),
                    })
                    .collect();
                self.get
                    .send_response(id, rcl::GetParametersResponse { values })
            }
            Request::Types(id, q) => {
                let values = q.names.iter().map(|n| table.type_of(n)).collect();
                self.types
                    .send_response(id, rcl::GetParameterTypesResponse { values })
            }
            Request::Set(id, q) => {
                // As rclcpp: each parameter on its own, one result each.
                let results = q
                    .parameter
                    .iter()
                    .map(|p| set(table, session, node, now, &[change(p)]))
                    .collect();
                self.set
                    .send_response(id, rcl::SetParametersResponse { results })
            }
            Request::SetAtomically(id, q) => {
                let changes: Vec<Change> = q.parameter.iter().map(change).collect();
                let result = set(table, session, node, now, &changes);
                self.set_atomically
                    .send_response(id, rcl::SetParametersAtomicallyResponse { result })
            }
        };
        if let Err(e) = sent {
            log::warn!("parameter services: cannot send the reply: {e:?}");
        }
    }
}

/// Sets `changes` all or none and reconfigures the session; the result as rcl sends it.
fn set(
    table: &mut ParameterTable,
    session: &mut Session,
    node: &Node,
    now: Time,
    changes: &[Change],
) -> raw::SetParametersResult {
    let before = table.clone();
    let outcome = table.set_atomically(changes).and_then(|(cfg, changed)| {
        session
            .reconfigure(now, cfg)
            .map_err(|e| e.to_string())
            .map(|()| changed)
    });
    match outcome {
        Ok(changed) => {
            for (name, value) in &changed {
                log::info!("parameter `{name}` set to {}", show(value));
                if let Err(e) = node.set_parameter(name, to_ros(value)) {
                    log::warn!("/parameter_events: {name}: {e}");
                }
            }
            raw::SetParametersResult {
                successful: true,
                reason: String::new(),
            }
        }
        Err(reason) => {
            *table = before;
            log::warn!("parameter set refused: {reason}");
            raw::SetParametersResult {
                successful: false,
                reason,
            }
        }
    }
}

fn show(v: &ParamValue) -> String {
    match v {
        ParamValue::Bool(b) => b.to_string(),
        ParamValue::Integer(i) => i.to_string(),
        ParamValue::Double(d) => d.to_string(),
        ParamValue::String(s) => format!("`{s}`"),
        other => format!("{other:?}"),
    }
}

/// A requested change as the library takes it.
fn change(p: &raw::Parameter) -> Change {
    let v = &p.value;
    let value = match v.ptype {
        raw::ParameterType::NOT_SET => Ok(None),
        raw::ParameterType::BOOL => Ok(Some(ParamValue::Bool(v.boolean_value))),
        raw::ParameterType::INTEGER => Ok(Some(ParamValue::Integer(v.int_value))),
        raw::ParameterType::DOUBLE => Ok(Some(ParamValue::Double(v.double_value))),
        raw::ParameterType::STRING => Ok(Some(ParamValue::String(v.string_value.clone()))),
        raw::ParameterType::BOOL_ARRAY => Ok(Some(ParamValue::BoolArray(v.bool_array.clone()))),
        raw::ParameterType::INTEGER_ARRAY => {
            Ok(Some(ParamValue::IntegerArray(v.int_array.clone())))
        }
        raw::ParameterType::DOUBLE_ARRAY => {
            Ok(Some(ParamValue::DoubleArray(v.double_array.clone())))
        }
        raw::ParameterType::STRING_ARRAY => {
            Ok(Some(ParamValue::StringArray(v.string_array.clone())))
        }
        raw::ParameterType::BYTE_ARRAY => Err("byte array".to_string()),
        t => Err(format!("value of unknown type {t}")),
    };
    (p.name.clone(), value)
}

/// A library descriptor as rcl_interfaces/msg/ParameterDescriptor.
fn descriptor(d: Descriptor) -> raw::ParameterDescriptor {
    let (floating_point_range, integer_range) = match d.range {
        Some(Range::Float { from, to }) => (
            vec![raw::FloatingPointRange {
                from_value: from,
                to_value: to,
                step: 0.0,
            }],
            vec![],
        ),
        Some(Range::Integer { from, to }) => (
            vec![],
            vec![raw::IntegerRange {
                from_value: from,
                to_value: to,
                step: 0,
            }],
        ),
        None => (vec![], vec![]),
    };
    raw::ParameterDescriptor {
        name: d.name,
        r#type: d.type_id,
        description: d.description,
        additional_constraints: d.additional_constraints,
        read_only: d.read_only,
        dynamic_typing: false,
        floating_point_range,
        integer_range,
    }
}
