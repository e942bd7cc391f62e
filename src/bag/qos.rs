//! The QoS of a recorded topic, as rosbag2 keeps it.

/// A publisher's QoS as rosbag2 records it in `offered_qos_profiles` (integer enums).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// 1 keep last, 2 keep all, 3 unknown.
    pub history: u8,
    /// History depth (0 with history unknown).
    pub depth: u32,
    /// 1 reliable, 2 best effort.
    pub reliability: u8,
    /// 1 transient local, 2 volatile.
    pub durability: u8,
}

impl Qos {
    /// Reliable, volatile, keep last `depth` (the ROS 2 default profile).
    pub fn reliable(depth: u32) -> Qos {
        Qos {
            history: 1,
            depth,
            reliability: 1,
            durability: 2,
        }
    }
    /// Best effort, volatile, keep last `depth` (the sensor-data profile).
    pub fn best_effort(depth: u32) -> Qos {
        Qos {
            history: 1,
            depth,
            reliability: 2,
            durability: 2,
        }
    }
    /// The `offered_qos_profiles` YAML: a list with this one profile, infinite deadline,
    /// lifespan and lease, automatic liveliness.
    pub fn offered_profiles_yaml(&self) -> String {
        const INF: &str = "\n    sec: 9223372036\n    nsec: 854775807";
        format!(
            "- history: {}\n  depth: {}\n  reliability: {}\n  durability: {}\n  deadline:{INF}\n  \
             lifespan:{INF}\n  liveliness: 1\n  liveliness_lease_duration:{INF}\n  \
             avoid_ros_namespace_conventions: false\n",
            self.history, self.depth, self.reliability, self.durability
        )
    }
}
