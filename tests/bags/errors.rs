//! Damaged and unexpected bags: truncated, a corrupted chunk, missing topics, another type
//! or schema on a topic, undecodable messages, not an MCAP at all. Each gives a clear error
//! or a damage report, and what could be read is still used.

use crate::support::common;

use armcmm::bag::{pair_bag, BagReader, BagWriteOptions, BagWriter, PairingTopics, Qos};
use armcmm::ingest::AdmitOptions;
use armcmm::pairing::{control_points, Outcome, PairingConfig};
use armcmm::ros::msgs::{JointState, PointStamped, RosMessage};
use std::path::Path;

fn calibration_bag() -> std::path::PathBuf {
    common::repo().join("bags").join("calibration.mcap")
}

fn paired(path: &Path) -> (Vec<Outcome>, armcmm::bag::BagPairing) {
    let r = BagReader::open(path).unwrap();
    let p = pair_bag(
        &r,
        &PairingTopics::default(),
        &PairingConfig::default(),
        &AdmitOptions::offline(),
    )
    .unwrap();
    (p.outcomes.clone(), p)
}

fn stamp(o: &Outcome) -> i64 {
    match o {
        Outcome::Paired(p) => p.stamp_ns,
        Outcome::Rejected { reference, .. } => reference.stamp_ns,
    }
}

#[test]
fn a_truncated_bag_yields_its_intact_part_and_says_so() {
    let dir = common::temp_dir("trunc");
    let bytes = std::fs::read(calibration_bag()).unwrap();
    let (full, full_p) = paired(&calibration_bag());
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 6 / 10]).unwrap();
    let (part, p) = paired(&cut);
    assert!(!p.scan.damage.is_empty());
    let text = p
        .scan
        .damage
        .iter()
        .map(|d| d.0.clone())
        .collect::<Vec<_>>()
        .join("\n");
    assert!(text.contains("truncated"), "{text}");
    assert!(p.scan.messages > 0 && p.scan.messages < full_p.scan.messages);
    // Roughly the first 60 % of the references, each judged as in the full bag, except
    // near the cut, where joint data after the stamp is missing.
    assert!(
        part.len() > full.len() / 3 && part.len() < full.len(),
        "{}",
        part.len()
    );
    let last_joint = p.report.joint_samples;
    assert!(last_joint > 0);
    for o in &part[..part.len() - 1] {
        let f = full.iter().find(|f| stamp(f) == stamp(o)).unwrap();
        assert_eq!(f, o);
    }
    // Through the CLI: points are written, the damage is on stderr.
    let out = common::armcmm()
        .args(["points", "--bag"])
        .arg(&cut)
        .output()
        .unwrap();
    assert!(out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("damage:") && stderr.contains("truncated"),
        "{stderr}"
    );

    // Cut inside the header: nothing to read, a clear error.
    let tiny = dir.join("tiny.mcap");
    std::fs::write(&tiny, &bytes[..12]).unwrap();
    let out = common::armcmm()
        .args(["points", "--bag"])
        .arg(&tiny)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("tiny.mcap"), "{stderr}");
}

#[test]
fn a_corrupted_chunk_costs_only_its_own_messages() {
    let dir = common::temp_dir("corrupt");
    let mut bytes = std::fs::read(calibration_bag()).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut chunks = summary.chunk_indexes.clone();
    chunks.sort_by_key(|c| c.chunk_start_offset);
    assert!(chunks.len() >= 3);
    let victim = &chunks[1];
    let mid = (victim.chunk_start_offset + victim.chunk_length / 2) as usize;
    for b in &mut bytes[mid..mid + 64] {
        *b ^= 0x5a;
    }
    let bad = dir.join("bad.mcap");
    std::fs::write(&bad, &bytes).unwrap();
    let (full, full_p) = paired(&calibration_bag());
    let (part, p) = paired(&bad);
    assert_eq!(p.scan.damage.len(), 2, "{:?}", p.scan.damage); // the chunk + the count
    assert!(p.scan.damage[0].0.contains("chunk"), "{}", p.scan.damage[0]);
    let lost = full_p.scan.messages - p.scan.messages;
    assert!(
        lost > 1000 && lost < full_p.scan.messages / 2,
        "lost {lost}"
    );
    // References outside the damaged chunk's time span are judged as in the full bag;
    // those inside it lack joint data (or were in the chunk themselves).
    let (t0, t1) = (
        victim.message_start_time as i64,
        victim.message_end_time as i64,
    );
    let mut inside = 0;
    for f in &full {
        let t = stamp(f);
        match part.iter().find(|o| stamp(o) == t) {
            Some(o) if t < t0 - 100_000_000 || t > t1 + 100_000_000 => assert_eq!(o, f),
            Some(Outcome::Paired(_)) => panic!("paired inside the damaged span"),
            _ => inside += 1,
        }
    }
    assert!(control_points(&part).len() >= control_points(&full).len() - inside);
}

#[test]
fn missing_topics_and_other_types_are_clear_errors() {
    let bag = calibration_bag();
    let out = common::armcmm()
        .args(["points", "--reference-topic", "/tracker/point", "--bag"])
        .arg(&bag)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("no messages on topic /tracker/point (expected geometry_msgs/msg/PointStamped)")
            && e.contains("/reference_point (geometry_msgs/msg/PointStamped)")
            && e.contains("/joint_states (sensor_msgs/msg/JointState)"),
        "{e}"
    );
    let out = common::armcmm()
        .args([
            "points",
            "--joint-topic",
            "/reference_point",
            "--reference-topic",
            "/none",
            "--bag",
        ])
        .arg(&bag)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("topic /reference_point has type `geometry_msgs/msg/PointStamped`, expected `sensor_msgs/msg/JointState`"),
        "{e}"
    );
    // The same through calibrate --bag.
    let dir = common::temp_dir("types");
    let out = common::armcmm()
        .args([
            "calibrate",
            "--reference-topic",
            "/joint_states",
            "--joint-topic",
            "/reference_point",
            "--nominal",
        ])
        .arg(common::nominal_path())
        .arg("--bag")
        .arg(&bag)
        .arg("--output")
        .arg(dir.join("x.yaml"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("expected `geometry_msgs/msg/PointStamped`"),
        "{e}"
    );
    assert!(!dir.join("x.yaml").exists());
}

fn joint_state(i: i64) -> JointState {
    JointState {
        header: armcmm::ros::msgs::Header {
            stamp: armcmm::ros::msgs::Time::from_nanos(1_000_000_000 + i * 2_000_000).unwrap(),
            frame_id: String::new(),
        },
        name: armcmm::JOINT_NAMES.iter().map(|s| s.to_string()).collect(),
        position: vec![0.1; 6],
        ..Default::default()
    }
}

#[test]
fn a_topic_with_another_schema_is_refused_naming_the_fields() {
    let dir = common::temp_dir("schema");
    let path = dir.join("f32.mcap");
    let mut w = BagWriter::create(&path, &BagWriteOptions::default()).unwrap();
    // Same type name, but positions as float32: a different message.
    let def = JointState::definition().replace("float64[] position", "float32[] position");
    let t = w
        .add_topic_raw(
            "/joint_states",
            JointState::TYPE_NAME,
            &def,
            &Qos::best_effort(10),
        )
        .unwrap();
    w.write_cdr(
        t,
        1,
        1,
        &armcmm::ros::msgs::encode_cdr(&joint_state(0)).unwrap(),
    )
    .unwrap();
    w.finish().unwrap();
    let r = BagReader::open(&path).unwrap();
    let e = r
        .read_topic::<JointState>("/joint_states")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("f32.mcap")
            && e.contains("topic /joint_states")
            && e.contains("float32[] position")
            && e.contains("expected [Header header; string[] name; float64[] position"),
        "{e}"
    );
}

#[test]
fn undecodable_messages_are_skipped_and_counted() {
    let dir = common::temp_dir("garbage");
    let path = dir.join("g.mcap");
    let mut w = BagWriter::create(&path, &BagWriteOptions::default()).unwrap();
    let t = w
        .add_topic::<JointState>("/joint_states", &Qos::best_effort(10))
        .unwrap();
    for i in 0..100 {
        if i % 10 == 3 {
            w.write_cdr(t, 5 + i, 5 + i, &[0, 1, 0, 0, 7]).unwrap();
        } else {
            w.write(t, 5 + i, &joint_state(i)).unwrap();
        }
    }
    w.finish().unwrap();
    let (msgs, report) = BagReader::open(&path)
        .unwrap()
        .read_topic::<JointState>("/joint_states")
        .unwrap();
    assert_eq!(msgs.len(), 90);
    assert_eq!(msgs[3].1, joint_state(4));
    assert_eq!(report.damage.len(), 1);
    let d = &report.damage[0].0;
    assert!(
        d.contains("10 messages could not be decoded as sensor_msgs/msg/JointState"),
        "{d}"
    );
}

#[test]
fn not_an_mcap_file_is_refused() {
    let dir = common::temp_dir("notmcap");
    let p = dir.join("x.mcap");
    std::fs::write(&p, "theta0,theta1\n").unwrap();
    let e = BagReader::open(&p).err().unwrap().to_string();
    assert!(
        e.contains("x.mcap") && e.contains("not an MCAP file"),
        "{e}"
    );
    let out = common::armcmm().arg("bag-info").arg(&p).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("not an MCAP file"));
}

#[test]
fn an_unfinished_writer_leaves_the_target_untouched() {
    let dir = common::temp_dir("atomic");
    let p = dir.join("b.mcap");
    std::fs::write(&p, b"old").unwrap();
    {
        let mut w = BagWriter::create(&p, &BagWriteOptions::default()).unwrap();
        let t = w
            .add_topic::<PointStamped>("/p", &Qos::reliable(10))
            .unwrap();
        w.write(t, 1, &PointStamped::default()).unwrap();
        // A message of the wrong type for the topic is refused.
        assert!(w.write(t, 2, &joint_state(0)).is_err());
        assert!(w
            .add_topic::<PointStamped>("/p", &Qos::reliable(10))
            .is_err());
        assert!(w.write(t, -1, &PointStamped::default()).is_err());
    }
    assert_eq!(std::fs::read(&p).unwrap(), b"old");
    let leftovers: Vec<_> = std::fs::read_dir(&dir).unwrap().collect();
    assert_eq!(leftovers.len(), 1, "temporary file removed");
}

#[test]
fn unstamped_messages_pair_on_their_log_times() {
    let dir = common::temp_dir("unstamped");
    let path = dir.join("u.mcap");
    let mut w = BagWriter::create(&path, &BagWriteOptions::default()).unwrap();
    let jt = w
        .add_topic::<JointState>("/joint_states", &Qos::best_effort(10))
        .unwrap();
    let rt = w
        .add_topic::<PointStamped>("/reference_point", &Qos::reliable(10))
        .unwrap();
    let t0 = 2_000_000_000i64;
    for i in 0..200 {
        let mut m = joint_state(0);
        m.header.stamp = Default::default();
        w.write(jt, t0 + i * 2_000_000, &m).unwrap();
        if i == 100 {
            let mut p = PointStamped::default();
            p.header.frame_id = "base_link".into();
            p.point.x = 0.25;
            w.write(rt, t0 + i * 2_000_000 + 1_000_000, &p).unwrap();
        }
    }
    w.finish().unwrap();
    let (out, p) = paired(&path);
    assert_eq!(p.report.paired, 1, "{}", p.report);
    let Outcome::Paired(pp) = &out[0] else {
        panic!("{out:?}")
    };
    assert_eq!(pp.stamp_ns, t0 + 201_000_000);
    assert_eq!(pp.point.joints, [0.1; 6]);
    assert!(
        p.scan.damage[0]
            .0
            .contains("201 messages have a zero header stamp"),
        "{:?}",
        p.scan.damage
    );
}

#[test]
fn random_damage_never_panics() {
    use rand::{Rng, SeedableRng};
    let dir = common::temp_dir("fuzz");
    let path = dir.join("small.mcap");
    let out = common::armcmm()
        .args(["simulate", "--poses", "3", "--nominal"])
        .arg(common::nominal_path())
        .arg("--output")
        .arg(&path)
        .output()
        .unwrap();
    assert!(out.status.success());
    let good = std::fs::read(&path).unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(3);
    let cfg = PairingConfig::default();
    for case in 0..400 {
        let mut b = good.clone();
        match case % 4 {
            0 => b.truncate(rng.gen_range(0..good.len())),
            1 => {
                for _ in 0..rng.gen_range(1..8) {
                    let i = rng.gen_range(0..b.len());
                    b[i] ^= 1 << rng.gen_range(0..8);
                }
            }
            2 => {
                let i = rng.gen_range(0..b.len() - 16);
                for x in &mut b[i..i + 16] {
                    *x = rng.gen();
                }
            }
            _ => {
                // Damage near the end: summary and footer.
                let i = rng.gen_range(b.len().saturating_sub(2000)..b.len());
                b[i] = rng.gen();
            }
        }
        if let Ok(r) = BagReader::from_bytes(format!("case{case}.mcap"), b) {
            let _ = pair_bag(
                &r,
                &PairingTopics::default(),
                &cfg,
                &AdmitOptions::offline(),
            );
            let _ = r.channels();
        }
    }
}
