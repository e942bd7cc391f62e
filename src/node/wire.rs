//! Glue between the library's serde types and ros2-client: the `Message` marker (needed
//! for services) on a transparent newtype, QoS profiles, and ROS parameter values.

use anyhow::anyhow;
use armcmm::live::qos::{self, Entity, Qos};
use armcmm::ros::args::ParamValue;
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::{
    Message, MessageTypeName, Name, Node, ParameterValue, Publisher, QosProfile, Subscription,
};
use serde::{de::DeserializeOwned, Deserialize, Serialize};

/// A library message type as a ros2-client [`Message`]; serialises exactly as `T`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Wire<T>(pub T);

impl<T: Serialize + DeserializeOwned> Message for Wire<T> {}

/// A topic and a publisher on it, both with `qos`; errors name the topic by `label`.
pub fn publisher<T: Serialize>(
    node: &mut Node,
    name: &Name,
    type_name: MessageTypeName,
    qos: QosProfile,
    label: &str,
) -> anyhow::Result<Publisher<T>> {
    let topic = node
        .create_topic(name, type_name, &qos)
        .map_err(|e| anyhow!("topic {label}: {e:?}"))?;
    node.create_publisher::<T>(&topic, Some(qos))
        .map_err(|e| anyhow!("publisher {label}: {e:?}"))
}

/// A topic (with `topic_qos`) and a subscription on it (with `qos`); errors name the topic
/// by `label`.
pub fn subscription<T: DeserializeOwned + 'static>(
    node: &mut Node,
    name: &Name,
    type_name: MessageTypeName,
    topic_qos: QosProfile,
    qos: QosProfile,
    label: &str,
) -> anyhow::Result<Subscription<T>> {
    let topic = node
        .create_topic(name, type_name, &topic_qos)
        .map_err(|e| anyhow!("topic {label}: {e:?}"))?;
    node.create_subscription::<T>(&topic, Some(qos))
        .map_err(|e| anyhow!("subscription {label}: {e:?}"))
}

/// The ros2-client profile of an endpoint's QoS. A reliable publisher never blocks the
/// message path: a full send window is a counted failure, not a stall.
pub fn profile(q: &Qos, entity: Entity) -> QosProfile {
    let base = match entity {
        Entity::Publisher => QosProfile::publisher_default(),
        Entity::Subscription => QosProfile::subscription_default(),
    };
    let when_full = match entity {
        Entity::Publisher => WhenFull::Fail,
        Entity::Subscription => WhenFull::DEFAULT,
    };
    base.reliability(match q.reliability {
        qos::Reliability::Reliable => Reliability::Reliable { when_full },
        qos::Reliability::BestEffort => Reliability::BestEffort,
    })
    .durability(match q.durability {
        qos::Durability::Volatile => Durability::Volatile,
        qos::Durability::TransientLocal => Durability::TransientLocal,
    })
    .history(match q.history {
        qos::History::KeepLast(depth) => History::KeepLast { depth },
        qos::History::KeepAll => History::KeepAll,
    })
}

/// Reliable publication that never blocks the message path: a full send window is a
/// counted failure, not a stall.
pub fn reliable_publisher(depth: usize) -> QosProfile {
    QosProfile::publisher_default()
        .reliability(Reliability::Reliable {
            when_full: WhenFull::Fail,
        })
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
}

/// Service request and reply QoS: ROS 2's services default (reliable, volatile, keep last 10).
pub fn service_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability(Reliability::Reliable {
            when_full: WhenFull::DEFAULT,
        })
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 10 })
}

/// A library parameter value as ros2-client's.
pub fn to_ros(v: &ParamValue) -> ParameterValue {
    match v {
        ParamValue::Bool(b) => ParameterValue::Boolean(*b),
        ParamValue::Integer(i) => ParameterValue::Integer(*i),
        ParamValue::Double(d) => ParameterValue::Double(*d),
        ParamValue::String(s) => ParameterValue::String(s.clone()),
        ParamValue::BoolArray(a) => ParameterValue::BooleanArray(a.clone()),
        ParamValue::IntegerArray(a) => ParameterValue::IntegerArray(a.clone()),
        ParamValue::DoubleArray(a) => ParameterValue::DoubleArray(a.clone()),
        ParamValue::StringArray(a) => ParameterValue::StringArray(a.clone()),
    }
}
