//! Sessions of several bags (`--bag A --bag B`, read in order as one session) through the
//! binary, and rosbag2 directories: written by the independent Python `rosbags` writer and
//! read by armcmm, written by `simulate`/`replay --output-dir` and read by `rosbags`.
//!
//! Needs env `ARMCMM_PYTHON` (set by `.ci/test`) with `rosbags`, `mcap` and
//! `mcap-ros2-support`; fails without it.

use crate::support::common;

use armcmm::bag::{BagReader, BagWriteOptions, BagWriter, Qos};
use armcmm::ros::msgs::{JointState, PointStamped};
use armcmm::CalibrationFile;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn run(cmd: &mut Command) -> Output {
    let out = cmd.output().expect("run armcmm");
    assert!(
        out.status.success(),
        "{cmd:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn calibration_bag() -> PathBuf {
    common::repo().join("bags").join("calibration.mcap")
}

/// Every message of a bag: (topic, log time, publish time, payload), in the order read.
type Msg = (String, u64, u64, Vec<u8>);

fn messages(paths: &[&Path]) -> Vec<Msg> {
    let mut v = Vec::new();
    BagReader::open_all(paths)
        .unwrap()
        .scan(|m| {
            v.push((
                m.channel.topic.clone(),
                m.log_time_ns,
                m.publish_time_ns,
                m.data.to_vec(),
            ));
            Ok(())
        })
        .unwrap();
    v
}

/// Writes `msgs` (the calibration bag's two topics) into a new MCAP file.
fn write_bag(path: &Path, msgs: &[Msg]) {
    let mut w = BagWriter::create(path, &BagWriteOptions::default()).unwrap();
    let jt = w
        .add_topic::<JointState>("/joint_states", &Qos::best_effort(10))
        .unwrap();
    let rt = w
        .add_topic::<PointStamped>("/reference_point", &Qos::reliable(10))
        .unwrap();
    for (topic, log, publish, data) in msgs {
        let t = if topic == "/joint_states" { jt } else { rt };
        w.write_cdr(t, *log as i64, *publish as i64, data).unwrap();
    }
    w.finish().unwrap();
}

/// `calibrate --bag ...` into `out`: the geometry and the pairing report (stderr).
fn calibrate(bags: &[&Path], out: &Path) -> (CalibrationFile, String) {
    let mut cmd = common::armcmm();
    cmd.arg("calibrate");
    for b in bags {
        cmd.arg("--bag").arg(b);
    }
    let o = run(cmd
        .arg("--nominal")
        .arg(common::nominal_path())
        .arg("--output")
        .arg(out));
    let report = text(&o.stderr)
        .lines()
        .find(|l| l.contains("reference points"))
        .map(|l| l.split_once(": ").map_or(l, |(_, r)| r).to_string())
        .unwrap_or_default();
    (CalibrationFile::read(out).unwrap(), report)
}

fn rosbags_dirs(args: &[&std::ffi::OsStr]) -> Output {
    common::run_python("python/rosbags_dirs.py", args)
}

/// What the independent readers find in a bag (`rosbags` for a directory, `mcap` for a
/// file): see tests/python/rosbags_dirs.py.
fn independent_read(bag: &Path) -> Value {
    let out = rosbags_dirs(&["read".as_ref(), bag.as_os_str()]);
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn several_bags_read_in_order_as_one_session_through_every_bag_command() {
    let dir = common::temp_dir("sessions-several");
    let one = calibration_bag();
    let all = messages(&[&one]);
    // The session cut in two recordings (mid-move, as a recorder restarted would cut it).
    let (a, b) = (dir.join("a.mcap"), dir.join("b.mcap"));
    let half = all.len() / 2;
    write_bag(&a, &all[..half]);
    write_bag(&b, &all[half..]);
    assert_eq!(messages(&[&a, &b]), all);

    // calibrate: exactly the same geometry and pairing.
    let (c1, r1) = calibrate(&[&one], &dir.join("c1.yaml"));
    let (c2, r2) = calibrate(&[&a, &b], &dir.join("c2.yaml"));
    assert!(r1.contains("52 reference points, 50 paired"), "{r1}");
    assert_eq!(r1, r2);
    assert_eq!(c1.params, c2.params);
    // Provenance names every file read (the nominal geometry, then both bags).
    let inputs = serde_json::to_value(&c2.metadata["calibration"]["inputs"]).unwrap();
    let inputs = inputs.as_array().unwrap();
    assert_eq!(inputs.len(), 3, "{inputs:?}");
    for (input, bag) in inputs[1..].iter().zip([&a, &b]) {
        assert_eq!(input["role"], "bag");
        assert_eq!(input["path"], bag.display().to_string());
    }

    // points: the same CSV.
    let points = |bags: &[&Path]| {
        let mut cmd = common::armcmm();
        cmd.arg("points");
        for b in bags {
            cmd.arg("--bag").arg(b);
        }
        text(&run(&mut cmd).stdout)
    };
    let p1 = points(&[&one]);
    assert!(p1.lines().count() > 50, "{p1}");
    assert_eq!(p1, points(&[&a, &b]));

    // evaluate: the same figures.
    let evaluate = |bags: &[&Path]| {
        let mut cmd = common::armcmm();
        cmd.args(["evaluate", "--json", "--params"])
            .arg(dir.join("c1.yaml"));
        for b in bags {
            cmd.arg("--bag").arg(b);
        }
        let mut v: Value = serde_json::from_slice(&run(&mut cmd).stdout).unwrap();
        v.as_object_mut().unwrap().remove("bag");
        v
    };
    assert_eq!(evaluate(&[&one]), evaluate(&[&a, &b]));

    // bag-info: the same topics and counts; both files listed.
    let info = |args: &[&Path], flag: bool| {
        let mut cmd = common::armcmm();
        cmd.arg("bag-info");
        for b in args {
            if flag {
                cmd.arg("--bag");
            }
            cmd.arg(b);
        }
        text(&run(&mut cmd).stdout)
    };
    let i1 = info(&[&one], false);
    let i2 = info(&[&a, &b], true);
    let body = |s: &str| {
        s.lines()
            .filter(|l| {
                l.contains("msgs") || l.starts_with("messages:") || l.starts_with("damage:")
            })
            .map(str::to_string)
            .collect::<Vec<_>>()
    };
    assert_eq!(body(&i1), body(&i2), "{i1}\n{i2}");
    assert!(body(&i1).len() >= 4, "{i1}");
    assert!(i2.contains("files:     2"), "{i2}");
    assert_eq!(
        i2,
        info(&[&a, &b], false),
        "positional and --bag read alike"
    );

    // replay: the same probe positions, message for message.
    let replay = |bags: &[&Path], out: &Path| {
        let mut cmd = common::armcmm();
        cmd.arg("replay");
        for b in bags {
            cmd.arg("--bag").arg(b);
        }
        run(cmd
            .arg("--params")
            .arg(common::nominal_path())
            .arg("--output")
            .arg(out));
        messages(&[out])
    };
    let out1 = replay(&[&one], &dir.join("r1.mcap"));
    assert_eq!(out1.len(), 55337);
    assert_eq!(out1, replay(&[&a, &b], &dir.join("r2.mcap")));

    // Given out of order, the session is refused with what to do.
    let o = common::armcmm()
        .args(["points", "--bag"])
        .arg(&b)
        .arg("--bag")
        .arg(&a)
        .output()
        .unwrap();
    let e = text(&o.stderr);
    assert!(!o.status.success());
    assert!(e.contains("give them in recording order"), "{e}");
    assert!(
        !e.contains("Error {") && !e.contains("Bag {"),
        "debug text: {e}"
    );
    // Bags both as arguments and with --bag: one clear error.
    let o = common::armcmm()
        .arg("bag-info")
        .arg(&a)
        .arg("--bag")
        .arg(&b)
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(text(&o.stderr).contains("not both"), "{}", text(&o.stderr));
}

#[test]
fn rosbags_directories_one_file_and_split_calibrate_as_the_one_mcap() {
    let dir = common::temp_dir("sessions-rosbags");
    let one = calibration_bag();
    rosbags_dirs(&[one.as_os_str(), dir.as_os_str()]);
    let (c0, r0) = calibrate(&[&one], &dir.join("c0.yaml"));
    for name in ["one", "split"] {
        let (c, r) = calibrate(&[&dir.join(name)], &dir.join(format!("c-{name}.yaml")));
        assert_eq!(r, r0, "{name}");
        assert_eq!(c.params, c0.params, "{name}");
    }
    let info = text(&run(common::armcmm().arg("bag-info").arg(dir.join("split"))).stdout);
    assert!(info.contains("files:     2"), "{info}");
    assert!(
        info.contains("split_0.mcap") && info.contains("split_1.mcap"),
        "{info}"
    );
}

/// `simulate` and `replay` write rosbag2 directories, split by size, that `rosbags` reads:
/// the same messages as the one-file output, in order, with metadata that agrees.
#[test]
fn simulate_and_replay_write_rosbag2_directories_that_rosbags_reads() {
    let dir = common::temp_dir("sessions-write");
    let sim = |out: &[&str], path: &Path| {
        run(common::armcmm()
            .args(["simulate", "--poses", "12", "--seed", "5", "--nominal"])
            .arg(common::nominal_path())
            .args(out)
            .arg(path))
    };
    let file = dir.join("sim.mcap");
    let session = dir.join("sim");
    sim(&["--output"], &file);
    sim(&["--max-bag-size", "150000", "--output-dir"], &session);
    // The truth lands beside the directory and names it.
    let truth = CalibrationFile::read(dir.join("sim.truth.yaml")).unwrap();
    assert_eq!(truth.metadata["session"]["bag"].as_str(), Some("sim"));
    let total = truth.metadata["session"]["messages"].as_u64().unwrap();
    let joints = truth.metadata["session"]["joint_messages"]
        .as_u64()
        .unwrap();

    let theirs = independent_read(&session);
    let reference = independent_read(&file);
    let files = theirs["files"].as_array().unwrap();
    assert!(files.len() >= 3, "split by size: {theirs}");
    for (k, f) in files.iter().enumerate() {
        assert_eq!(f.as_str().unwrap(), format!("sim_{k}.mcap"));
        assert!(session.join(f.as_str().unwrap()).is_file());
    }
    assert_eq!(theirs["relative_file_paths"], theirs["files"]);
    assert_eq!(theirs["version"], 9);
    assert_eq!(theirs["storage_identifier"], "mcap");
    assert_eq!(theirs["messages"], total);
    assert_eq!(theirs["reader"]["message_count"], total);
    let per_file: u64 = theirs["file_counts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_u64().unwrap())
        .sum();
    assert_eq!(per_file, total);
    assert_eq!(theirs["in_order"], true);
    assert_eq!(theirs["counts"]["/joint_states"], joints);
    assert_eq!(theirs["digest"], reference["digest"]);
    assert_eq!(theirs["counts"], reference["counts"]);
    assert_eq!(theirs["sums"], reference["sums"]);
    let js = &theirs["topics"]["/joint_states"];
    assert_eq!(js["type"], "sensor_msgs/msg/JointState");
    assert_eq!(js["metadata_count"], joints);
    assert_eq!(js["qos"][0]["reliability"], "best_effort");
    assert_eq!(js["qos"][0]["history"], "keep_last");
    assert_eq!(js["qos"][0]["depth"], 10);
    assert!(
        js["type_description_hash"]
            .as_str()
            .unwrap()
            .starts_with("RIHS01_"),
        "{js}"
    );
    let rp = &theirs["topics"]["/reference_point"];
    assert_eq!(rp["type"], "geometry_msgs/msg/PointStamped");
    assert_eq!(rp["qos"][0]["reliability"], "reliable");
    // armcmm reads its own directory as the file.
    assert_eq!(messages(&[&session]), messages(&[&file]));

    // replay: directory (split) and file hold the same probe positions.
    let replay = |input: &Path, out: &[&str], path: &Path| {
        run(common::armcmm()
            .arg("replay")
            .arg(input)
            .arg("--params")
            .arg(common::nominal_path())
            .args(out)
            .arg(path))
    };
    let probe_file = dir.join("probe.mcap");
    let probe_dir = dir.join("probe");
    replay(&file, &["--output"], &probe_file);
    let o = replay(
        &session,
        &["--max-bag-size", "100000", "--output-dir"],
        &probe_dir,
    );
    assert!(text(&o.stdout).contains(&format!("{joints} messages on /probe/position")));
    let theirs = independent_read(&probe_dir);
    let reference = independent_read(&probe_file);
    assert!(theirs["files"].as_array().unwrap().len() >= 2, "{theirs}");
    assert_eq!(theirs["messages"], joints);
    assert_eq!(theirs["digest"], reference["digest"]);
    assert_eq!(theirs["sums"], reference["sums"]);
    assert_eq!(
        theirs["topics"]["/probe/position"]["type"],
        "geometry_msgs/msg/PointStamped"
    );

    // An existing target is refused, and left as it was.
    let o = common::armcmm()
        .args(["simulate", "--poses", "2", "--nominal"])
        .arg(common::nominal_path())
        .arg("--output-dir")
        .arg(&session)
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(
        text(&o.stderr).contains("already exists"),
        "{}",
        text(&o.stderr)
    );
    assert_eq!(messages(&[&session]), messages(&[&file]));
    // Nothing temporary is left beside the outputs.
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}
