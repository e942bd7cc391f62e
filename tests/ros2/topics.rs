//! Joint states in from rclpy publishers (reliable and best effort), probe positions and
//! TF out, equal to the model's to the last bit and none lost over thousands of messages;
//! `/diagnostics` counting them. The probe TF's orientation is the model's frame 3, by the
//! model's 4x4 matrices computed here.

use crate::harness::run_rclpy;
use crate::support::common;
use crate::support::node::{f, js_line, start_node};
use armcmm::{model, CalibrationFile, JOINT_NAMES};
use rand::{Rng, SeedableRng};
use serde_json::json;
use std::io::Write;

#[test]
fn joint_states_from_reliable_and_best_effort_publishers() {
    let dir = common::temp_dir("ros2-topics");
    let cal_path = dir.join("cal.yaml");
    std::fs::copy(common::nominal_path(), &cal_path).unwrap();
    let cal = CalibrationFile::read(&cal_path).unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(20);
    // Message joint order reversed, with a joint the model does not use.
    let mut names: Vec<&str> = JOINT_NAMES.to_vec();
    names.reverse();
    names.push("gripper");
    let per_stream = 2500;
    let mut expected = Vec::new();
    let mut files = Vec::new();
    for (s, kind) in ["reliable", "best_effort"].iter().enumerate() {
        let path = dir.join(format!("{kind}.jsonl"));
        let mut out = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
        for i in 0..per_stream {
            let ns = (s * per_stream + i) as i64 * 1_000_000 + 3;
            let (sec, nanosec) = (
                1_766_000_000 + (ns / 1_000_000_000) as i32,
                (ns % 1_000_000_000) as u32,
            );
            let q: [f64; 6] = std::array::from_fn(|_| rng.gen_range(-3.1..3.1));
            let mut pos: Vec<f64> = q.iter().rev().copied().collect();
            pos.push(0.01);
            writeln!(out, "{}", js_line(sec, nanosec, &names, &pos)).unwrap();
            expected.push((sec, nanosec, model::position(&cal.params, &q), q));
        }
        files.push(path);
    }
    let domain = 21;
    let node = start_node(
        &dir,
        domain,
        &[
            "-p",
            &format!("calibration_file:={}", cal_path.display()),
            "-p",
            "diagnostics_period:=0.5",
        ],
    );
    let n = expected.len();
    let res = run_rclpy(
        &dir,
        domain,
        &json!({"steps": [
            {"op": "wait_node", "timeout": 30},
            {"op": "subscribe", "key": "positions", "topic": "/probe/position", "type": "point",
             "reliability": "reliable", "depth": 100000},
            {"op": "subscribe", "key": "tf", "topic": "/tf", "type": "tf",
             "reliability": "reliable", "depth": 100000},
            {"op": "stream", "file": files[0], "reliability": "reliable", "depth": 5000,
             "rate": 1000, "wait_key": "positions", "expect": per_stream, "timeout": 60},
            {"op": "stream", "file": files[1], "reliability": "best_effort", "depth": 5000,
             "rate": 1000, "wait_key": "positions", "expect": n, "timeout": 60},
            {"op": "wait_count", "key": "tf", "expect": n, "timeout": 20},
            {"op": "sleep", "s": 0.6},
            {"op": "diagnostics", "timeout": 5},
        ]}),
    );
    let (_, ok, log) = node.interrupt();
    assert!(ok, "node did not exit cleanly:\n{log}");
    assert!(!log.contains("WARN"), "warnings in the node's log:\n{log}");

    let got = res["positions"].as_array().unwrap();
    assert_eq!(got.len(), n, "probe positions lost or extra");
    for (k, (g, (sec, nanosec, p, _))) in got.iter().zip(&expected).enumerate() {
        assert_eq!(g[0].as_i64().unwrap(), *sec as i64, "message {k} stamp");
        assert_eq!(g[1].as_u64().unwrap(), *nanosec as u64, "message {k} stamp");
        assert_eq!(g[2], "base_link", "frame");
        for (a, b) in [f(&g[3]), f(&g[4]), f(&g[5])].iter().zip([p.x, p.y, p.z]) {
            assert_eq!(a.to_bits(), b.to_bits(), "message {k}: {a} vs model {b}");
        }
    }
    let tf = res["tf"].as_array().unwrap();
    assert_eq!(tf.len(), n, "TF messages");
    let mut worst_rot = 0.0f64;
    for (k, (t, (sec, nanosec, p, q))) in tf.iter().zip(&expected).enumerate() {
        assert_eq!(t[0].as_i64().unwrap(), *sec as i64, "tf {k} stamp");
        assert_eq!(t[1].as_u64().unwrap(), *nanosec as u64, "tf {k} stamp");
        assert_eq!(
            (t[2].as_str(), t[3].as_str()),
            (Some("base_link"), Some("probe"))
        );
        for (a, b) in [f(&t[4]), f(&t[5]), f(&t[6])].iter().zip([p.x, p.y, p.z]) {
            assert_eq!(a.to_bits(), b.to_bits(), "tf {k}: {a} vs model {b}");
        }
        let (x, y, z, w) = (f(&t[7]), f(&t[8]), f(&t[9]), f(&t[10]));
        let r = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z))
            .to_rotation_matrix();
        let m = frame3(&cal.params, q);
        for i in 0..3 {
            for j in 0..3 {
                worst_rot = worst_rot.max((r[(i, j)] - m[(i, j)]).abs());
            }
        }
    }
    // Both are products of O(1) rotations: rounding gives ~1e-15.
    assert!(
        worst_rot < 1e-12,
        "probe TF orientation vs frame 3: {worst_rot:e}"
    );
    let d = &res["diagnostics"][0];
    let js = &d["armcmm: joint_states"];
    assert_eq!(js["values"]["accepted"], n.to_string(), "{js}");
    assert_eq!(js["hardware_id"], "/armcmm", "{js}");
    for name in ["armcmm: reference_point", "armcmm: calibration"] {
        assert!(d.get(name).is_some(), "{name} missing in /diagnostics: {d}");
    }
}

/// The model's frame 3 (the probe frame) in the base frame by the 4x4 matrices of the
/// pair-unit chain (`unit` per pair, the base's axis swap), as the model's reference
/// writes them.
#[rustfmt::skip]
fn frame3(p: &armcmm::Params, q: &[f64; 6]) -> nalgebra::Matrix4<f64> {
    use nalgebra::Matrix4;
    let unit = |r: f64, d: f64, th: f64, a: f64, s: f64, al: f64| {
        let (st, ct) = th.sin_cos();
        let (sa, ca) = al.sin_cos();
        Matrix4::new(
            ct, -st * ca, st * sa, a * ct + s * st,
            st, ct * ca, -ct * sa, a * st - s * ct - r,
            0.0, sa, ca, d,
            0.0, 0.0, 0.0, 1.0,
        )
    };
    let v = &p.0;
    let (d, r, s, a, to, ao) = (&v[0..4], &v[4..8], &v[8..12], &v[12..16], &v[16..20], &v[20..24]);
    let (s0, c0) = (q[0] + to[0]).sin_cos();
    let base = Matrix4::new(
        0.0, s0, c0, -r[0] * c0,
        0.0, -c0, s0, -r[0] * s0,
        1.0, 0.0, 0.0, a[0],
        0.0, 0.0, 0.0, 1.0,
    );
    base * unit(r[1], d[1], q[1] + to[1], a[1], s[1], q[2] + ao[1])
        * unit(r[2], d[2], q[3] + to[2], a[2], s[2], q[4] + ao[2])
        * unit(r[3], d[3], q[5] + to[3], a[3], s[3], 0.0)
}
