//! Parameters as `ros2 param list/describe/get/set` use them, through rclpy's parameter
//! client (`AsyncParameterClient`, what the `ros2 param` verbs call): real descriptions,
//! ranges and `read_only`; a live set that takes effect at once; a refused set that says
//! why and leaves the old value.

use crate::harness::run_rclpy;
use crate::support::common;
use crate::support::node::{f, start_node};
use armcmm::live::config;
use serde_json::{json, Value};

fn by_name<'a>(descriptors: &'a Value, name: &str) -> &'a Value {
    descriptors
        .as_array()
        .unwrap()
        .iter()
        .find(|d| d["name"] == name)
        .unwrap_or_else(|| panic!("no descriptor for {name}: {descriptors}"))
}

#[test]
fn ros2_param_describe_get_set_through_rclpy() {
    let dir = common::temp_dir("ros2-params");
    let cal = dir.join("cal.yaml");
    std::fs::copy(common::nominal_path(), &cal).unwrap();
    let domain = 25;
    let node = start_node(
        &dir,
        domain,
        &["-p", &format!("calibration_file:={}", cal.display())],
    );
    let live = [
        "auto_capture",
        "pairing.window",
        "pairing.speed_limit",
        "pairing.history",
        "calibration.method",
        "calibration.seed",
        "diagnostics_period",
        "warn_throttle_period",
        "max_stamp_lead",
        "joint_timeout",
        "reference_timeout",
    ];
    let all: Vec<&str> = config::declared().iter().map(|(n, _)| *n).collect();
    let res = run_rclpy(
        &dir,
        domain,
        &json!({"steps": [
            {"op": "wait_node", "timeout": 30},
            {"op": "params", "action": "list", "key": "list"},
            {"op": "params", "action": "describe", "names": all, "key": "describe"},
            {"op": "params", "action": "describe", "names": ["use_sim_time"], "key": "describe_sim"},
            {"op": "params", "action": "describe", "names": ["auto_capture", "no_such"],
             "key": "describe_unknown"},
            {"op": "params", "action": "types", "names": ["pairing.window", "joint_names", "no_such"],
             "key": "types"},
            {"op": "params", "action": "get", "names": ["pairing.window", "auto_capture", "no_such"],
             "key": "get_before"},
            {"op": "call", "service": "/armcmm/capture_point", "type": "trigger", "key": "capture"},
            // Refused: out of range, wrong type, read-only; each leaves the old value.
            {"op": "params", "action": "set", "values": {"pairing.window": 5.0}, "key": "set_range"},
            {"op": "params", "action": "set", "values": {"auto_capture": "no"}, "key": "set_type"},
            {"op": "params", "action": "set", "values": {"base_frame": "elsewhere"}, "key": "set_ro"},
            {"op": "params", "action": "set", "values": {"calibration.method": "newton"},
             "key": "set_method"},
            // All or none: the good change is not made either.
            {"op": "params", "action": "set_atomically",
             "values": {"pairing.speed_limit": 0.01, "calibration.seed": -4}, "key": "set_atomic_bad"},
            {"op": "params", "action": "get",
             "names": ["pairing.window", "auto_capture", "base_frame", "calibration.method",
                       "pairing.speed_limit", "calibration.seed"],
             "key": "get_refused"},
            // Accepted: live, at once.
            {"op": "params", "action": "set",
             "values": {"auto_capture": false, "pairing.window": 0.2, "diagnostics_period": 3},
             "key": "set_ok"},
            {"op": "params", "action": "set_atomically",
             "values": {"calibration.method": "lm", "calibration.seed": 9}, "key": "set_atomic_ok"},
            {"op": "params", "action": "get",
             "names": ["auto_capture", "pairing.window", "diagnostics_period",
                       "calibration.method", "calibration.seed"],
             "key": "get_after"},
            {"op": "call", "service": "/armcmm/capture_point", "type": "trigger", "key": "capture"},
        ]}),
    );
    let (_, ok, log) = node.interrupt();
    assert!(ok, "{log}");

    // `ros2 param list`: every declared parameter and use_sim_time.
    let listed: Vec<&str> = res["list"]["names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    for n in all.iter().chain(&["use_sim_time"]) {
        assert!(listed.contains(n), "{n} not listed: {listed:?}");
    }

    // `ros2 param describe`: type, a real description, range, read_only exactly for the
    // parameters that cannot change while running.
    let d = &res["describe"];
    assert_eq!(d.as_array().unwrap().len(), all.len(), "{d}");
    for (name, value) in config::declared() {
        let x = by_name(d, name);
        let text = x["description"].as_str().unwrap();
        assert!(
            text.len() > 20 && !text.contains("not implemented"),
            "{name}: {text}"
        );
        assert_eq!(
            x["type"],
            armcmm::live::descriptors::type_id(&value),
            "{name}"
        );
        assert_eq!(
            x["read_only"],
            !live.contains(&name),
            "{name}: read_only {}",
            x["read_only"]
        );
        if x["read_only"] == true {
            assert!(text.contains("Read-only while running:"), "{name}: {text}");
        }
    }
    let w = by_name(d, "pairing.window");
    assert!(w["description"].as_str().unwrap().contains("(s)"), "{w}");
    assert_eq!(
        w["floating_point_range"],
        json!([{"from_value": 0.001, "to_value": 1.0, "step": 0.0}]),
        "{w}"
    );
    let seed = by_name(d, "calibration.seed");
    assert_eq!(seed["integer_range"][0]["from_value"], 0, "{seed}");
    assert_eq!(
        by_name(d, "pairing.speed_limit")["floating_point_range"][0]["to_value"],
        1.0
    );
    assert_eq!(res["describe_sim"][0]["read_only"], true);
    // As rclcpp: one unknown name, no descriptors.
    assert_eq!(res["describe_unknown"], json!([]));
    assert_eq!(res["types"], json!([3, 9, 0]));
    let g = &res["get_before"];
    assert_eq!(g[0], json!({"type": 3, "value": "0.05"}));
    assert_eq!(g[1], json!({"type": 1, "value": true}));
    assert_eq!(g[2]["type"], 0, "{g}");

    // Refused sets: the reason, and the old values kept.
    let refused = |key: &str, needle: &str| {
        let r = &res[key][0];
        assert_eq!(r["successful"], false, "{key}: {r}");
        let reason = r["reason"].as_str().unwrap();
        assert!(reason.contains(needle), "{key}: {reason}");
    };
    refused("set_range", "outside its range [0.001, 1]");
    refused("set_type", "expected a bool");
    refused("set_ro", "read-only while the node runs");
    refused("set_method", "calibration.method");
    let a = &res["set_atomic_bad"];
    assert_eq!(a["successful"], false, "{a}");
    assert!(
        a["reason"].as_str().unwrap().contains("calibration.seed"),
        "{a}"
    );
    let g = &res["get_refused"];
    assert_eq!(f(&g[0]["value"]), 0.05, "{g}");
    assert_eq!(g[1]["value"], true, "{g}");
    assert_eq!(g[2]["value"], "base_link", "{g}");
    assert_eq!(g[3]["value"], "default", "{g}");
    assert_eq!(f(&g[4]["value"]), 0.002, "{g}");
    assert_eq!(g[5]["value"], 1, "{g}");

    // Accepted sets: one result each, the new values, and in effect at once.
    let ok_all = &res["set_ok"];
    assert_eq!(ok_all.as_array().unwrap().len(), 3, "{ok_all}");
    assert!(
        ok_all
            .as_array()
            .unwrap()
            .iter()
            .all(|r| r["successful"] == true),
        "{ok_all}"
    );
    assert_eq!(res["set_atomic_ok"]["successful"], true);
    let g = &res["get_after"];
    assert_eq!(g[0]["value"], false, "{g}");
    assert_eq!(f(&g[1]["value"]), 0.2, "{g}");
    // An integer for a double parameter is taken as a double, as on the command line.
    assert_eq!(g[2], json!({"type": 3, "value": "3.0"}));
    assert_eq!(g[3]["value"], "lm", "{g}");
    assert_eq!(g[4]["value"], 9, "{g}");
    let c = &res["capture"];
    assert!(
        c[0]["message"]
            .as_str()
            .unwrap()
            .contains("auto_capture is on"),
        "{c}"
    );
    // With auto_capture now off, a capture waits for a reference reading.
    assert!(
        c[1]["message"]
            .as_str()
            .unwrap()
            .contains("no reference reading"),
        "{c}"
    );
    assert!(
        log.contains("parameter `pairing.window` set to 0.2"),
        "{log}"
    );
}

/// The same services on the Cyclone service mapping (rmw_cyclonedds' 16-byte request
/// header), called by the Python Cyclone DDS peer: get, a refused set, an accepted one.
#[test]
fn parameter_services_on_the_cyclone_mapping() {
    let dir = common::temp_dir("ros2-params-cyclone");
    let cal = dir.join("cal.yaml");
    std::fs::copy(common::nominal_path(), &cal).unwrap();
    let domain = 26;
    let node = start_node(
        &dir,
        domain,
        &[
            "-p",
            &format!("calibration_file:={}", cal.display()),
            "-p",
            "service_mapping:=cyclone",
        ],
    );
    let names = ["pairing.window", "service_mapping", "joint_names"];
    let res = crate::support::node::run_peer(
        &dir,
        &json!({"domain": domain, "steps": [
            {"op": "wait_node", "timeout": 30},
            {"op": "call", "service": "get_parameters", "type": "get_parameters", "names": names},
            {"op": "call", "service": "set_parameters", "type": "set_parameters",
             "values": {"pairing.window": 0.0, "service_mapping": "enhanced"}},
            {"op": "call", "service": "set_parameters", "type": "set_parameters",
             "values": {"pairing.window": 0.125}},
            {"op": "call", "service": "get_parameters", "type": "get_parameters", "names": names},
        ]}),
    );
    let (_, ok, log) = node.interrupt();
    assert!(ok, "{log}");
    let calls = res["calls"].as_array().unwrap();
    assert_eq!(calls.len(), 4, "{calls:?}");
    assert_eq!(calls[0]["values"][0], json!({"type": 3, "value": "0.05"}));
    assert_eq!(calls[0]["values"][1]["value"], "cyclone");
    assert_eq!(calls[0]["values"][2]["type"], 9);
    let refused = &calls[1]["results"];
    assert_eq!(refused[0]["successful"], false, "{refused}");
    assert!(
        refused[0]["reason"]
            .as_str()
            .unwrap()
            .contains("outside its range"),
        "{refused}"
    );
    assert_eq!(refused[1]["successful"], false, "{refused}");
    assert!(
        refused[1]["reason"].as_str().unwrap().contains("read-only"),
        "{refused}"
    );
    assert_eq!(calls[2]["results"][0]["successful"], true, "{calls:?}");
    assert_eq!(calls[3]["values"][0], json!({"type": 3, "value": "0.125"}));
    assert_eq!(calls[3]["values"][1]["value"], "cyclone");
}
