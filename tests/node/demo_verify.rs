//! `armcmm demo --verification` publishes a verification session over DDS; an independent
//! recorder (Python `cyclonedds` + `mcap-ros2-support`, tests/peer/touch_recorder.py) writes
//! it to a bag as `ros2 bag record` would, and `armcmm verify --bag` gives the figures the
//! shipped session gives (the same seeds make the same touches).

use crate::support::node as node_support;

use node_support::*;
use std::io::BufRead;
use std::process::Stdio;
use std::time::Duration;

#[test]
fn the_demo_publishes_a_verification_session_a_recorder_bags_for_verify() {
    let dir = common::temp_dir("node-demo-verify");
    let domain = 121;
    let bag = dir.join("recorded.mcap");
    let want: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(common::repo().join("bags/verification.figures.json")).unwrap(),
    )
    .unwrap();
    let mut recorder = std::process::Command::new(python())
        .arg(common::repo().join("tests/peer/touch_recorder.py"))
        .arg(domain.to_string())
        .arg(&bag)
        .args(["81", "60"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run the recorder");
    // Start the demo once the recorder subscribes; the demo's start delay covers discovery.
    let mut out = std::io::BufReader::new(recorder.stdout.take().expect("stdout"));
    let mut first = String::new();
    out.read_line(&mut first).expect("recorder output");
    assert_eq!(first.trim(), "ready", "the recorder did not start");
    let truth = dir.join("truth.yaml");
    let log = run_demo(&dir, domain, Duration::from_secs(60), |c| {
        c.args(["--verification", "--nominal"])
            .arg(common::nominal_path())
            .args([
                "--seed",
                "7",
                "--geometry-seed",
                "1",
                "--speed",
                "40",
                "--start-delay",
                "3",
                "--truth",
            ])
            .arg(&truth)
    });
    assert!(log.contains("touch 81 (sphere/A5)"), "{log}");
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut out, &mut rest).expect("recorder output");
    let rec = recorder.wait_with_output().unwrap();
    assert!(
        rec.status.success(),
        "recorder: {rest}\n{}\ndemo: {log}",
        String::from_utf8_lossy(&rec.stderr)
    );

    let o = common::armcmm()
        .args(["verify", "--params"])
        .arg(&truth)
        .arg("--bag")
        .arg(&bag)
        .args([
            "--sphere-diameter",
            "0.025",
            "--probe-diameter",
            "0.006",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let w = &want["truth"];
    for (name, ours, theirs) in [
        ("spat.max", &j["spat"]["max"], &w["spat"]["max"]),
        ("spat.two_rms", &j["spat"]["two_rms"], &w["spat"]["two_rms"]),
        (
            "e_uni.max_abs",
            &j["e_uni"]["max_abs"],
            &w["e_uni"]["max_abs"],
        ),
        ("p_size", &j["p_size"], &w["p_size"]),
        ("p_form", &j["p_form"], &w["p_form"]),
        ("l_dia", &j["l_dia"], &w["l_dia"]),
    ] {
        let (a, b) = (ours.as_f64().unwrap(), theirs.as_f64().unwrap());
        assert!((a - b).abs() <= 1e-12, "{name}: {a:e} m, shipped {b:e} m");
    }
}
