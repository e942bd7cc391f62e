//! `qos_overrides.<topic>.<publisher|subscription>.<policy>` as rclcpp nodes take them:
//! read at start, seen by rclpy on the graph (`get_subscriptions_info_by_topic`,
//! `get_publishers_info_by_topic`, what `ros2 topic info -v` prints), listed as read-only
//! parameters; a bad one stops the node with a clear error.

use crate::harness::run_rclpy;
use crate::support::common;
use crate::support::node::start_node;
use serde_json::json;

#[test]
fn qos_overrides_seen_on_the_graph() {
    let dir = common::temp_dir("ros2-qos");
    let cal = dir.join("cal.yaml");
    std::fs::copy(common::nominal_path(), &cal).unwrap();
    let domain = 27;
    let node = start_node(
        &dir,
        domain,
        &[
            "-p",
            &format!("calibration_file:={}", cal.display()),
            "-r",
            "__ns:=/arm1",
            "-p",
            "qos_overrides./arm1/joint_states.subscription.reliability:=reliable",
            "-p",
            "qos_overrides./arm1/probe/position.publisher.durability:=transient_local",
            "-p",
            "qos_overrides./arm1/probe/position.publisher.depth:=5",
            "-p",
            "qos_overrides./arm1/reference_point.subscription.reliability:=best_effort",
        ],
    );
    let names = [
        "qos_overrides./arm1/joint_states.subscription.reliability",
        "qos_overrides./arm1/probe/position.publisher.durability",
        "qos_overrides./arm1/probe/position.publisher.depth",
        "qos_overrides./tf.publisher.reliability",
    ];
    let res = run_rclpy(
        &dir,
        domain,
        &json!({"ns": "/arm1", "steps": [
            {"op": "wait_node", "timeout": 30},
            {"op": "qos", "topic": "/arm1/joint_states", "key": "js", "timeout": 20},
            {"op": "qos", "topic": "/arm1/probe/position", "key": "pos", "timeout": 20},
            {"op": "qos", "topic": "/arm1/reference_point", "key": "ref", "timeout": 20},
            {"op": "qos", "topic": "/tf", "key": "tf", "timeout": 20},
            {"op": "qos", "topic": "/arm1/robot_description", "key": "desc", "timeout": 20},
            {"op": "params", "action": "get", "names": names, "key": "get"},
            {"op": "params", "action": "describe", "names": names, "key": "describe"},
            {"op": "params", "action": "set",
             "values": {"qos_overrides./tf.publisher.reliability": "best_effort"}, "key": "set"},
        ]}),
    );
    let (_, ok, log) = node.interrupt();
    assert!(ok, "{log}");
    let one = |key: &str, side: &str| {
        let v = &res[key][side];
        assert_eq!(v.as_array().map(Vec::len), Some(1), "{key} {side}: {v}");
        v[0].clone()
    };
    // Overridden: the defaults are best effort (joint_states), volatile (probe/position)
    // and reliable (reference_point).
    assert_eq!(one("js", "subscriptions")["reliability"], "reliable");
    let pos = one("pos", "publishers");
    assert_eq!(pos["durability"], "transient_local", "{pos}");
    assert_eq!(pos["reliability"], "reliable", "{pos}");
    assert_eq!(one("ref", "subscriptions")["reliability"], "best_effort");
    // Not overridden: the defaults.
    let tf = one("tf", "publishers");
    assert_eq!(
        (tf["reliability"].as_str(), tf["durability"].as_str()),
        (Some("reliable"), Some("volatile"))
    );
    let desc = one("desc", "publishers");
    assert_eq!(
        (desc["reliability"].as_str(), desc["durability"].as_str()),
        (Some("reliable"), Some("transient_local")),
        "{desc}"
    );
    assert_eq!(
        res["get"],
        json!([{"type": 4, "value": "reliable"}, {"type": 4, "value": "transient_local"},
               {"type": 2, "value": 5}, {"type": 4, "value": "reliable"}])
    );
    for d in res["describe"].as_array().unwrap() {
        assert_eq!(d["read_only"], true, "{d}");
        assert!(
            d["description"].as_str().unwrap().contains("default"),
            "{d}"
        );
    }
    let s = &res["set"][0];
    assert_eq!(s["successful"], false, "{s}");
    assert!(s["reason"].as_str().unwrap().contains("read-only"), "{s}");
}

#[test]
fn a_bad_qos_override_stops_the_node_with_a_clear_error() {
    let dir = common::temp_dir("ros2-qos-bad");
    let cal = dir.join("cal.yaml");
    std::fs::copy(common::nominal_path(), &cal).unwrap();
    let out = common::armcmm()
        .args(["node", "--ros-args", "-p"])
        .arg(format!("calibration_file:={}", cal.display()))
        .args([
            "-p",
            "qos_overrides./joint_states.subscription.reliability:=sometimes",
        ])
        .env("ROS_DOMAIN_ID", "28")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("qos_overrides./joint_states.subscription.reliability")
            && err.contains("expected reliable or best_effort, got `sometimes`"),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
}
