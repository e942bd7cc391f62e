//! Faults: the node SIGKILLed at chosen moments while it saves a calibration (writes slowed
//! by the `ARMCMM_TEST_SLOW_WRITE_MS` hook so the kill lands inside them; each moment set
//! by an event the test watches for: the fit under way, the backup's temporary file, the
//! history's intent line, the new file's temporary file, the new file in place) always
//! leaves the file in use byte for byte the previous or the new one, the backup byte for
//! byte the previous one, and a history whose last applied entry is the file in use once
//! the start-up reconciliation has run; a restart resumes with the persisted calibration
//! and the gathered control points. Control points gathered live from `armcmm demo`
//! survive a SIGKILL of the node.

use crate::support::node as node_support;

use armcmm::{model, CalibrationFile, ControlPoint, JOINT_NAMES};
use node_support::*;
use rand::{Rng, SeedableRng};
use std::io::Write;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn points(truth: &armcmm::Params, n: usize, seed: u64) -> Vec<ControlPoint> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let joints: [f64; 6] = std::array::from_fn(|_| rng.gen_range(-2.8..2.8));
            ControlPoint {
                joints,
                reference: model::position(truth, &joints),
            }
        })
        .collect()
}

/// Waits (polling every millisecond) until `event` holds; false after `timeout`.
fn wait_until(timeout: Duration, mut event: impl FnMut() -> bool) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < timeout {
        if event() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    false
}

fn log_has(log: &Path, needle: &str) -> bool {
    std::fs::read_to_string(log)
        .unwrap_or_default()
        .contains(needle)
}

/// The whole lines of the history of `cal` as JSON (a torn last line skipped).
fn history(cal: &Path) -> Vec<serde_json::Value> {
    let mut h = cal.as_os_str().to_owned();
    h.push(".history.jsonl");
    std::fs::read_to_string(h)
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

/// The text of the file the last applied entry of the history says is in use.
fn recorded_in_use(cal: &Path) -> Option<String> {
    history(cal)
        .iter()
        .rev()
        .find(|e| e["applied"] == true)
        .map(|e| {
            e["file"]
                .as_str()
                .expect("an applied entry has the file")
                .to_string()
        })
}

/// The moment of a kill, as an event the test sees.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Moment {
    /// The fit is running (its log line).
    Fitting,
    /// The history has a new line: the intent, before the new file is written.
    IntentRecorded,
    /// The backup's temporary file exists: inside the backup write.
    InsideBackup,
    /// The new file's temporary file exists: inside the new file's write.
    InsideNewFile,
    /// The new file is in place.
    Replaced,
}

const MOMENTS: [Moment; 5] = [
    Moment::Fitting,
    Moment::IntentRecorded,
    Moment::InsideBackup,
    Moment::InsideNewFile,
    Moment::Replaced,
];

#[test]
fn sigkill_while_saving_never_tears_the_calibration_and_restart_resumes() {
    let dir = common::temp_dir("node-faults");
    let cal_path = dir.join("cal.yaml");
    std::fs::copy(common::nominal_path(), &cal_path).unwrap();
    let nominal_bytes = std::fs::read(&cal_path).unwrap();
    let nominal = CalibrationFile::read(&cal_path).unwrap();
    let truth = armcmm::sim::true_geometry(&nominal.params, 7, 1e-3, 0.5f64.to_radians());
    let pts = points(&truth, 40, 3);
    let points_path = dir.join("cal.points.csv");
    armcmm::live::persist::record_points(&points_path, &pts).unwrap();
    let rms_nominal = armcmm::calib::rms(&nominal.params, &pts);

    let domain = 100;
    let scenario = dir.join("call.json");
    std::fs::write(
        &scenario,
        serde_json::to_vec(&serde_json::json!({
            "domain": domain,
            "steps": [
                {"op": "wait_node", "timeout": 20},
                {"op": "call", "service": "calibrate", "type": "calibrate", "method": "lm",
                 "apply": true, "timeout": 30},
            ]
        }))
        .unwrap(),
    )
    .unwrap();
    let args = [
        "-p".to_string(),
        format!("calibration_file:={}", cal_path.display()),
        "-p".into(),
        "service_mapping:=cyclone".into(),
        // The file's arm id matches, and must survive every rewrite.
        "-p".into(),
        "arm_id:=sim-arm-1".into(),
    ];
    let args: Vec<&str> = args.iter().map(|s| s.as_str()).collect();
    let bak = dir.join("cal.yaml.bak");

    let (mut torn_tmp, mut changed, mut unchanged, mut intent_only) = (0, 0, 0, 0);
    // The last cycle kills right after the intent, and leaves the reconciliation to the
    // restarted node.
    let cycles = 12;
    for cycle in 0..cycles {
        let moment = MOMENTS[cycle % MOMENTS.len()];
        // From the nominal file each time, so every cycle's fit passes the gate and is saved
        // (a second fit of the same points would be refused as no better). The node's start
        // records this change in the history.
        if cycle > 0 {
            std::fs::write(&cal_path, &nominal_bytes).unwrap();
        }
        let before = std::fs::read(&cal_path).unwrap();
        // 30 ms per 256 bytes: the backup and the new file take ~0.25 s each.
        let node = start_node_env(&dir, domain, &args, &[("ARMCMM_TEST_SLOW_WRITE_MS", "30")]);
        let pid = node.child.id();
        let tmp_of = |name: &str| dir.join(format!(".{name}.tmp{pid}"));
        // Started (after its reconciliation of the history): its first log line.
        assert!(
            wait_until(Duration::from_secs(30), || log_has(
                &node.log,
                &format!(": domain {domain}, calibration")
            )),
            "cycle {cycle}: the node did not start\n{}",
            node.log_text()
        );
        let lines_before = history(&cal_path).len();
        let mut peer = Command::new(python())
            .arg(common::repo().join("tests/peer/ros_peer.py"))
            .arg(&scenario)
            .arg(dir.join("call-result.json"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let seen = match moment {
            Moment::Fitting => wait_until(Duration::from_secs(30), || {
                log_has(&node.log, "~/calibrate: lm over")
            }),
            Moment::IntentRecorded => wait_until(Duration::from_secs(40), || {
                history(&cal_path).len() > lines_before
            }),
            Moment::InsideBackup => {
                wait_until(Duration::from_secs(40), || tmp_of("cal.yaml.bak").exists())
            }
            Moment::InsideNewFile => {
                wait_until(Duration::from_secs(40), || tmp_of("cal.yaml").exists())
            }
            Moment::Replaced => wait_until(Duration::from_secs(40), || {
                std::fs::read(&cal_path).is_ok_and(|b| b != before)
            }),
        };
        assert!(
            seen,
            "cycle {cycle}: {moment:?} never came\n{}",
            node.log_text()
        );
        // The second round lands later inside the same step.
        if cycle >= MOMENTS.len() && matches!(moment, Moment::InsideBackup | Moment::InsideNewFile)
        {
            std::thread::sleep(Duration::from_millis(100));
        }
        let _ = Command::new("kill")
            .args(["-KILL", &pid.to_string()])
            .status();
        drop(node);
        let _ = peer.kill();
        let _ = peer.wait();

        // The file in use: byte for byte the previous file or the new one the history holds.
        let after = std::fs::read(&cal_path).unwrap();
        let last_cal = history(&cal_path)
            .into_iter()
            .skip(lines_before)
            .find(|e| e["event"] == "calibrate" && e["applied"] == true);
        if after == before {
            unchanged += 1;
            if last_cal.is_some() {
                intent_only += 1;
            }
        } else {
            changed += 1;
            let e = last_cal.clone().unwrap_or_else(|| {
                panic!("cycle {cycle} ({moment:?}): a new file the history does not hold")
            });
            assert_eq!(
                e["file"].as_str().map(str::as_bytes),
                Some(&after[..]),
                "cycle {cycle} ({moment:?}): the file in use is the one recorded"
            );
            let new = CalibrationFile::read(&cal_path).unwrap();
            assert_eq!(
                new.metadata.get("arm_id").and_then(|v| v.as_str()),
                Some("sim-arm-1"),
                "cycle {cycle}: the arm id is kept"
            );
            let rms = armcmm::calib::rms(&new.params, &pts);
            // The fit of exact points: sub-micrometre; the nominal is at the millimetre.
            assert!(
                rms < 1e-3 * rms_nominal,
                "cycle {cycle}: a new file must be the fit ({rms:e} m vs {rms_nominal:e} m)"
            );
        }
        if bak.exists() {
            assert_eq!(
                std::fs::read(&bak).unwrap(),
                nominal_bytes,
                "cycle {cycle} ({moment:?}): the backup is the previous file"
            );
        }
        match moment {
            Moment::Fitting | Moment::InsideBackup => assert_eq!(after, before, "{moment:?}"),
            Moment::IntentRecorded | Moment::InsideNewFile => {
                assert!(last_cal.is_some() || after != before, "{moment:?}")
            }
            Moment::Replaced => assert_ne!(after, before),
        }
        // A temporary file left behind: the kill landed inside a write.
        for e in std::fs::read_dir(&dir).unwrap() {
            let name = e.unwrap().file_name().to_string_lossy().into_owned();
            if name.contains(".tmp") {
                torn_tmp += 1;
                std::fs::remove_file(dir.join(&name)).unwrap();
            }
        }
        // The reconciliation the node runs at start, here for every cycle but the last:
        // afterwards the history's last applied entry is the file in use.
        if cycle + 1 < cycles {
            armcmm::live::persist::reconcile(&cal_path).unwrap();
            // (With no applied entry yet, the file in use is the one the test started with.)
            let explained = recorded_in_use(&cal_path).map(String::into_bytes);
            assert!(
                explained.as_ref().unwrap_or(&nominal_bytes) == &after,
                "cycle {cycle} ({moment:?}): the history explains the file in use"
            );
        }
    }
    eprintln!("{cycles} kills: {torn_tmp} inside a write (temporary file left), {changed} with the new file, {unchanged} with the previous file ({intent_only} after the intent was recorded)");
    assert!(torn_tmp >= 2, "kills inside writes: {torn_tmp}");
    assert!(
        changed >= 2 && unchanged >= 4 && intent_only >= 2,
        "{changed} changed, {unchanged} unchanged, {intent_only} after the intent"
    );

    // Restart: the persisted calibration and the gathered points are resumed, and the
    // node's start makes the history explain the file in use.
    let persisted = CalibrationFile::read(&cal_path).unwrap();
    let msgs = dir.join("msgs.jsonl");
    let mut out = std::io::BufWriter::new(std::fs::File::create(&msgs).unwrap());
    let mut expected = Vec::new();
    let mut rng = rand::rngs::StdRng::seed_from_u64(9);
    for i in 0..50u32 {
        let q: [f64; 6] = std::array::from_fn(|_| rng.gen_range(-3.0..3.0));
        writeln!(
            out,
            "{}",
            js_line(1_700_000_000, i * 1000, &JOINT_NAMES, &q)
        )
        .unwrap();
        expected.push(model::position(&persisted.params, &q));
    }
    drop(out);
    let node = start_node(&dir, domain, &args);
    let res = run_peer(
        &dir,
        &serde_json::json!({
            "domain": domain,
            "steps": [
                {"op": "wait_node", "timeout": 20},
                {"op": "stream", "file": msgs, "rate": 500, "expect": 50, "timeout": 20},
                {"op": "diagnostics", "timeout": 5},
            ]
        }),
    );
    let (_, ok, log) = node.interrupt();
    assert!(ok, "{log}");
    assert!(log.contains("resuming with 40 control points"), "{log}");
    let got = res["positions"].as_array().unwrap();
    assert_eq!(got.len(), 50);
    for (g, p) in got.iter().zip(&expected) {
        assert_eq!(
            f(&g[3]).to_bits(),
            p.x.to_bits(),
            "positions use the persisted file"
        );
    }
    let cal = &res["diagnostics"][0]["armcmm: calibration"]["values"];
    assert_eq!(cal["control_points"], "40", "{cal}");

    // The history: one whole JSON line per finished calibration (a kill may cut the
    // last one short, never an earlier one).
    let hist = std::fs::read_to_string(dir.join("cal.yaml.history.jsonl")).unwrap();
    let lines: Vec<&str> = hist.lines().collect();
    for (i, l) in lines.iter().enumerate() {
        let v: Result<serde_json::Value, _> = serde_json::from_str(l);
        assert!(
            v.is_ok() || i + 1 == lines.len(),
            "history line {i} torn: {l}"
        );
        if let Ok(v) = v {
            if v["event"] == "calibrate" {
                assert_eq!(v["method"], "lm");
                assert_eq!(v["points_total"], 40);
            } else {
                assert_eq!(v["event"], "found_at_start", "{v}");
            }
            assert_eq!(v["previous"].as_array().unwrap().len(), 24);
        }
    }
    // The last cycle was killed after its intent: the restarted node recorded that the
    // previous file is in use.
    assert!(
        recorded_in_use(&cal_path).map(String::into_bytes)
            == Some(std::fs::read(&cal_path).unwrap()),
        "the restarted node's history explains the file in use"
    );
    assert!(
        log.contains("was not written (the process stopped first); the previous file is in use"),
        "{log}"
    );
}

#[test]
fn control_points_gathered_live_survive_a_sigkill_of_the_node() {
    let dir = common::temp_dir("node-faults-live");
    let cal_path = dir.join("cal.yaml");
    std::fs::copy(common::nominal_path(), &cal_path).unwrap();
    let points_path = dir.join("cal.points.csv");
    let truth_path = dir.join("truth.yaml");
    let domain = 101;
    let args = [
        "-p".to_string(),
        format!("calibration_file:={}", cal_path.display()),
    ];
    let args: Vec<&str> = args.iter().map(|s| s.as_str()).collect();
    let node = start_node(&dir, domain, &args);
    assert!(
        wait_until(Duration::from_secs(30), || log_has(
            &node.log,
            &format!(": domain {domain}, calibration")
        )),
        "{}",
        node.log_text()
    );
    let mut demo = common::armcmm()
        .args(["demo", "--nominal"])
        .arg(common::nominal_path())
        .args([
            "--poses", "40", "--rate", "200", "--speed", "10", "--seed", "4",
        ])
        .arg("--truth")
        .arg(&truth_path)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(dir.join("demo.log")).unwrap())
        .spawn()
        .unwrap();
    // Killed once the node has recorded a few points, while the demo still runs.
    let count = || {
        armcmm::live::persist::load_points(&points_path)
            .map(|p| p.len())
            .unwrap_or(0)
    };
    assert!(
        wait_until(Duration::from_secs(60), || count() >= 5),
        "no control points recorded\n{}\n{}",
        node.log_text(),
        std::fs::read_to_string(dir.join("demo.log")).unwrap_or_default()
    );
    let _ = Command::new("kill")
        .args(["-KILL", &node.child.id().to_string()])
        .status();
    drop(node);
    let _ = demo.kill();
    let _ = demo.wait();

    let recorded_bytes = std::fs::read(&points_path).unwrap();
    let recorded = armcmm::live::persist::load_points(&points_path).unwrap();
    assert!(recorded.len() >= 5);
    // They are the demo arm's still readings: within the tracker's noise (15 um per
    // coordinate, so a norm of ~26 um, 150 um beyond 5 sigma) of the true geometry, or a
    // simulated gross outlier (0.5-3 mm); the nominal geometry is off by millimetres.
    let truth = CalibrationFile::read(&truth_path).unwrap();
    let nominal = CalibrationFile::read(&cal_path).unwrap();
    let res: Vec<f64> = recorded
        .iter()
        .map(|p| (model::position(&truth.params, &p.joints) - p.reference).norm())
        .collect();
    assert!(
        res.iter().all(|r| *r < 150e-6 || *r > 400e-6),
        "residuals vs the demo arm: {res:?}"
    );
    let good = res.iter().filter(|r| **r < 150e-6).count();
    assert!(
        good * 2 > recorded.len(),
        "residuals vs the demo arm: {res:?}"
    );
    assert!(armcmm::calib::rms(&nominal.params, &recorded) > 5.0 * 150e-6);

    // A restart resumes with exactly these points.
    let node = start_node(&dir, domain, &args);
    assert!(
        wait_until(Duration::from_secs(30), || log_has(
            &node.log,
            &format!(": domain {domain}, calibration")
        )),
        "{}",
        node.log_text()
    );
    let (_, ok, log) = node.interrupt();
    assert!(ok, "{log}");
    assert!(
        log.contains(&format!("resuming with {} control points", recorded.len())),
        "{log}"
    );
    assert_eq!(std::fs::read(&points_path).unwrap(), recorded_bytes);
}
