//! Independent readers agree: Python `mcap` + `mcap-ros2-support` open every shipped bag
//! and every bag armcmm writes and decode every message to the values written; a bag
//! written by `mcap_ros2.writer` replays through armcmm.
//!
//! Needs env `ARMCMM_PYTHON` (set by `.ci/test`) with both packages; fails without it.

use crate::support::common;

use armcmm::bag::BagReader;
use armcmm::ros::msgs::{decode_cdr, JointState, PointStamped};
use armcmm::sim::{Session, SimConfig, SimMessage};
use armcmm::{model, CalibrationFile};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn bagcheck(args: &[&Path]) {
    common::run_python("python/bagcheck.py", args);
}

/// Python's decode of every message: (topic, schema, log_time, publish_time, message).
fn python_dump(bag: &Path, dir: &Path) -> Vec<(String, String, u64, u64, Value)> {
    let json = dir.join(format!(
        "{}.json",
        bag.file_name().unwrap().to_string_lossy()
    ));
    bagcheck(&[Path::new("dump"), bag, &json]);
    let v: Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    v["messages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| {
            (
                m[0].as_str().unwrap().to_string(),
                m[1].as_str().unwrap().to_string(),
                m[2].as_u64().unwrap(),
                m[3].as_u64().unwrap(),
                m[4].clone(),
            )
        })
        .collect()
}

fn run_ok(cmd: &mut Command) -> std::process::Output {
    let out = cmd.output().expect("run armcmm");
    assert!(
        out.status.success(),
        "{cmd:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

#[test]
fn bags_armcmm_writes_decode_in_python_to_the_values_written() {
    let dir = common::temp_dir("interop-sim");
    let bag = dir.join("s.mcap");
    run_ok(
        common::armcmm()
            .args(["simulate", "--seed", "5", "--poses", "6", "--nominal"])
            .arg(common::nominal_path())
            .arg("--output")
            .arg(&bag),
    );
    // The same session, regenerated through the library (the CLI's defaults).
    let nominal = CalibrationFile::read(common::nominal_path()).unwrap();
    let session = Session::new(
        &nominal.params,
        SimConfig {
            seed: 5,
            poses: 6,
            ..SimConfig::default()
        },
    )
    .unwrap();
    let want: Vec<_> = session.samples().collect();
    let got = python_dump(&bag, &dir);
    assert_eq!(got.len(), want.len());
    let mut refs = 0;
    for (g, w) in got.iter().zip(&want) {
        assert_eq!(g.0, w.topic());
        assert_eq!(g.2 as i64, w.log_time_ns);
        assert_eq!(g.3 as i64, w.log_time_ns);
        match &w.message {
            SimMessage::Joints(js) => {
                assert_eq!(g.1, "sensor_msgs/msg/JointState");
                let d: JointState = serde_json::from_value(g.4.clone()).unwrap();
                assert_eq!(&d, js);
            }
            SimMessage::Reference(ps) => {
                assert_eq!(g.1, "geometry_msgs/msg/PointStamped");
                let d: PointStamped = serde_json::from_value(g.4.clone()).unwrap();
                assert_eq!(&d, ps);
                refs += 1;
            }
        }
    }
    assert!(refs >= 6);

    // The replay's output bag: every position is the model's, stamps as the input's.
    let probe = dir.join("probe.mcap");
    run_ok(
        common::armcmm()
            .arg("replay")
            .arg(&bag)
            .arg("--params")
            .arg(common::nominal_path())
            .arg("--output")
            .arg(&probe),
    );
    let out = python_dump(&probe, &dir);
    let joints: Vec<&JointState> = want
        .iter()
        .filter_map(|s| match &s.message {
            SimMessage::Joints(j) => Some(j),
            _ => None,
        })
        .collect();
    assert_eq!(out.len(), joints.len());
    for (o, js) in out.iter().zip(joints) {
        assert_eq!(o.0, "/probe/position");
        let p: PointStamped = serde_json::from_value(o.4.clone()).unwrap();
        assert_eq!(p.header.stamp, js.header.stamp);
        assert_eq!(p.header.frame_id, "base_link");
        let q: [f64; 6] = js.position.clone().try_into().unwrap();
        // An independent chain of 4x4 matrices.
        let r = model::position_by_matrices(&nominal.params, &q);
        assert!((nalgebra::Vector3::new(p.point.x, p.point.y, p.point.z) - r).norm() < 1e-12);
    }
}

fn shipped_bags() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(common::repo().join("bags"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    v.sort();
    v
}

#[test]
fn shipped_bags_decode_the_same_in_python_and_in_armcmm() {
    let bags = shipped_bags();
    assert!(
        bags.len() >= 2,
        "bags/ should ship a calibration and a measurement session"
    );
    let dir = common::temp_dir("interop-shipped");
    for bag in bags {
        let py = python_dump(&bag, &dir);
        let reader = BagReader::open(&bag).unwrap();
        let mut i = 0usize;
        let report = reader
            .scan(|m| {
                let g = &py[i];
                i += 1;
                assert_eq!(g.0, m.channel.topic);
                assert_eq!(g.1, m.channel.schema_name);
                assert_eq!((g.2, g.3), (m.log_time_ns, m.publish_time_ns));
                match g.1.as_str() {
                    "sensor_msgs/msg/JointState" => {
                        let d: JointState = serde_json::from_value(g.4.clone()).unwrap();
                        assert_eq!(d, decode_cdr::<JointState>(m.data).unwrap());
                    }
                    "geometry_msgs/msg/PointStamped" => {
                        let d: PointStamped = serde_json::from_value(g.4.clone()).unwrap();
                        assert_eq!(d, decode_cdr::<PointStamped>(m.data).unwrap());
                    }
                    other => panic!("{}: unexpected type {other}", bag.display()),
                }
                Ok(())
            })
            .unwrap();
        assert_eq!(i, py.len(), "{}", bag.display());
        assert!(report.damage.is_empty(), "{:?}", report.damage);
        // The truth beside it describes this session.
        let truth = CalibrationFile::read(bag.with_extension("truth.yaml")).unwrap();
        let n = truth.metadata["session"]["messages"].as_u64().unwrap();
        assert_eq!(n as usize, py.len());
    }
}

#[test]
fn a_bag_written_by_mcap_ros2_replays_through_armcmm() {
    let dir = common::temp_dir("interop-py");
    let bag = dir.join("py.mcap");
    let json = dir.join("py.json");
    bagcheck(&[Path::new("write"), &bag, &json]);
    let written: Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let joints = written["joints"].as_array().unwrap();
    let nominal = CalibrationFile::read(common::nominal_path()).unwrap();

    let probe = dir.join("probe.mcap");
    run_ok(
        common::armcmm()
            .arg("replay")
            .arg(&bag)
            .arg("--params")
            .arg(common::nominal_path())
            .arg("--output")
            .arg(&probe),
    );
    let (out, report) = BagReader::open(&probe)
        .unwrap()
        .read_topic::<PointStamped>("/probe/position")
        .unwrap();
    assert!(report.damage.is_empty());
    assert_eq!(out.len(), joints.len());
    for ((log, p), j) in out.iter().zip(joints) {
        let t = j[0].as_i64().unwrap();
        let q: Vec<f64> = serde_json::from_value(j[1].clone()).unwrap();
        let q: [f64; 6] = q.try_into().unwrap();
        assert_eq!(p.header.stamp.to_nanos(), t);
        assert_eq!(*log as i64, t + 100_000, "log time kept");
        let r = model::position_by_matrices(&nominal.params, &q);
        assert!((nalgebra::Vector3::new(p.point.x, p.point.y, p.point.z) - r).norm() < 1e-12);
    }

    // Pairing the Python bag: the arm moves at up to 0.15 rad/s, so with the default limit
    // every reference is refused, and with a loose limit each pairs to the exact sample.
    let out = common::armcmm()
        .args(["points", "--bag"])
        .arg(&bag)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "nothing to pair is an error");
    assert!(
        stderr.contains("4 reference points, 0 paired, 4 rejected (arm_moving)")
            && stderr.contains("no control points could be paired"),
        "{stderr}"
    );
    let out = run_ok(
        common::armcmm()
            .args(["points", "--speed-limit", "1", "--bag"])
            .arg(&bag),
    );
    let pts = armcmm::csv::read_control_points(&out.stdout[..], "stdout").unwrap();
    let refs = written["references"].as_array().unwrap();
    assert_eq!(pts.len(), refs.len());
    for (p, r) in pts.iter().zip(refs) {
        let t = r[0].as_i64().unwrap();
        let j = joints.iter().find(|j| j[0].as_i64() == Some(t)).unwrap();
        let q: Vec<f64> = serde_json::from_value(j[1].clone()).unwrap();
        assert_eq!(p.joints.to_vec(), q);
        let xyz: Vec<f64> = serde_json::from_value(r[1].clone()).unwrap();
        assert_eq!(vec![p.reference.x, p.reference.y, p.reference.z], xyz);
    }
}

#[test]
fn the_nodes_other_messages_decode_in_python() {
    use armcmm::ros::msgs::{
        DiagnosticArray, DiagnosticStatus, Header, KeyValue, Quaternion, TFMessage, Time,
        Transform, TransformStamped, Vector3,
    };
    let dir = common::temp_dir("interop-node-msgs");
    let path = dir.join("n.mcap");
    let mut w = armcmm::bag::BagWriter::create(&path, &Default::default()).unwrap();
    let q = armcmm::bag::Qos::reliable(10);
    let tf_t = w.add_topic::<TFMessage>("/tf", &q).unwrap();
    let d_t = w.add_topic::<DiagnosticArray>("/diagnostics", &q).unwrap();
    let header = |i: i32| Header {
        stamp: Time {
            sec: 100 + i,
            nanosec: 7,
        },
        frame_id: "base_link".into(),
    };
    let tf = |i: i32| TFMessage {
        transforms: vec![TransformStamped {
            header: header(i),
            child_frame_id: "probe".into(),
            transform: Transform {
                translation: Vector3 {
                    x: 0.1 * i as f64,
                    y: -0.5,
                    z: 1.25,
                },
                rotation: Quaternion {
                    x: 0.0,
                    y: 0.6,
                    z: 0.0,
                    w: 0.8,
                },
            },
        }],
    };
    let diag = |i: i32| DiagnosticArray {
        header: header(i),
        status: vec![DiagnosticStatus {
            level: (i % 4) as u8,
            name: "armcmm: calibration".into(),
            message: "ok".into(),
            hardware_id: "sim-arm-1".into(),
            values: vec![KeyValue {
                key: "rms_m".into(),
                value: format!("{}", 1e-5 * i as f64),
            }],
        }],
    };
    for i in 0..10 {
        w.write(tf_t, 1_000 + i as i64, &tf(i)).unwrap();
        w.write(d_t, 1_000 + i as i64, &diag(i)).unwrap();
    }
    w.finish().unwrap();
    let got = python_dump(&path, &dir);
    assert_eq!(got.len(), 20);
    for (k, g) in got.iter().enumerate() {
        let i = (k / 2) as i32;
        match g.0.as_str() {
            "/tf" => {
                assert_eq!(g.1, "tf2_msgs/msg/TFMessage");
                assert_eq!(
                    serde_json::from_value::<TFMessage>(g.4.clone()).unwrap(),
                    tf(i)
                );
            }
            "/diagnostics" => {
                assert_eq!(g.1, "diagnostic_msgs/msg/DiagnosticArray");
                assert_eq!(
                    serde_json::from_value::<DiagnosticArray>(g.4.clone()).unwrap(),
                    diag(i),
                    "{}",
                    g.4
                );
            }
            t => panic!("{t}"),
        }
    }
}
