//! armcmm's chunk reader (its own zstd/uncompressed fast path, the mcap crate for lz4)
//! reads exactly what the mcap crate's own streaming reader reads.

use crate::support::common;

use armcmm::bag::{BagReader, BagWriteOptions, BagWriter, Qos};
use armcmm::ros::msgs::{JointState, PointStamped};
use armcmm::sim::{Session, SimConfig, SimMessage};
use armcmm::CalibrationFile;
use std::path::Path;

type Msg = (String, u32, u64, u64, Vec<u8>);

fn ours(path: &Path) -> Vec<Msg> {
    let mut v = Vec::new();
    let r = BagReader::open(path).unwrap();
    let rep = r
        .scan(|m| {
            v.push((
                m.channel.topic.clone(),
                m.sequence,
                m.log_time_ns,
                m.publish_time_ns,
                m.data.to_vec(),
            ));
            Ok(())
        })
        .unwrap();
    assert!(rep.indexed && rep.damage.is_empty(), "{rep:?}");
    v
}

fn theirs(path: &Path) -> Vec<Msg> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (
                m.channel.topic.clone(),
                m.sequence,
                m.log_time,
                m.publish_time,
                m.data.to_vec(),
            )
        })
        .collect()
}

#[test]
fn every_compression_reads_as_the_mcap_crate_reads() {
    let dir = common::temp_dir("reader");
    let nominal = CalibrationFile::read(common::nominal_path()).unwrap();
    let session = Session::new(
        &nominal.params,
        SimConfig {
            poses: 4,
            ..SimConfig::default()
        },
    )
    .unwrap();
    for (name, compression) in [
        ("zstd", Some(mcap::Compression::Zstd)),
        ("lz4", Some(mcap::Compression::Lz4)),
        ("none", None),
    ] {
        let path = dir.join(format!("{name}.mcap"));
        let mut w = BagWriter::create(
            &path,
            &BagWriteOptions {
                compression,
                chunk_size: 64 * 1024,
                ..BagWriteOptions::default()
            },
        )
        .unwrap();
        let jt = w
            .add_topic::<JointState>("/joint_states", &Qos::best_effort(10))
            .unwrap();
        let rt = w
            .add_topic::<PointStamped>("/reference_point", &Qos::reliable(10))
            .unwrap();
        for s in session.samples() {
            match &s.message {
                SimMessage::Joints(m) => w.write(jt, s.log_time_ns, m).unwrap(),
                SimMessage::Reference(m) => w.write(rt, s.log_time_ns, m).unwrap(),
            }
        }
        w.finish().unwrap();
        let a = ours(&path);
        let b = theirs(&path);
        assert!(a.len() > 5000);
        assert_eq!(a, b, "{name}");
    }
    for bag in ["calibration.mcap", "measurement.mcap"] {
        let p = common::repo().join("bags").join(bag);
        assert_eq!(ours(&p), theirs(&p), "{bag}");
    }
}

/// Writes `n` JointStates whose log times jitter by up to ±`jitter` steps of 1 ms around
/// their place, in small chunks: neighbouring chunks overlap in time.
fn jittered_bag(path: &Path, n: i64, jitter: i64) {
    let mut w = BagWriter::create(
        path,
        &BagWriteOptions {
            chunk_size: 4 * 1024,
            ..BagWriteOptions::default()
        },
    )
    .unwrap();
    let jt = w
        .add_topic::<JointState>("/joint_states", &Qos::best_effort(10))
        .unwrap();
    for i in 0..n {
        // A deterministic shuffle within the jitter.
        let d = (i * 7919) % (2 * jitter + 1) - jitter;
        let t = 1_000_000_000 + (i + d).max(0) * 1_000_000;
        let mut m = JointState::default();
        m.position = vec![i as f64];
        w.write(jt, t, &m).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn overlapping_chunks_are_merged_in_log_time_order() {
    let dir = common::temp_dir("overlap");
    let path = dir.join("jitter.mcap");
    jittered_bag(&path, 5000, 60);
    let summary = mcap::Summary::read(&std::fs::read(&path).unwrap())
        .unwrap()
        .unwrap();
    let mut chunks = summary.chunk_indexes.clone();
    chunks.sort_by_key(|c| c.chunk_start_offset);
    let overlapping = chunks
        .windows(2)
        .filter(|w| w[1].message_start_time < w[0].message_end_time)
        .count();
    assert!(
        overlapping > 10,
        "{overlapping} of {} chunks overlap",
        chunks.len()
    );
    // The mcap crate reads in file order; a stable sort by log time is what we must give.
    let mut want = theirs(&path);
    assert!(
        want.windows(2).any(|w| w[1].2 < w[0].2),
        "file order is not log order"
    );
    want.sort_by_key(|m| m.2);
    let r = BagReader::open(&path).unwrap();
    let mut got = Vec::new();
    let rep = r
        .scan(|m| {
            got.push((
                m.channel.topic.clone(),
                m.sequence,
                m.log_time_ns,
                m.publish_time_ns,
                m.data.to_vec(),
            ));
            Ok(())
        })
        .unwrap();
    assert!(rep.damage.is_empty() && rep.unordered == 0, "{rep:?}");
    assert_eq!(got, want);
}

/// Offset of the body of the `k`-th record with opcode `op` in the summary section.
fn summary_record(bytes: &[u8], op: u8, k: usize) -> usize {
    let footer = bytes.len() - 8 - 29;
    let mut at = u64::from_le_bytes(bytes[footer + 9..footer + 17].try_into().unwrap()) as usize;
    let mut seen = 0;
    while at < footer {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        if bytes[at] == op {
            if seen == k {
                return at + 9;
            }
            seen += 1;
        }
        at += 9 + len;
    }
    panic!("no record {op:#x} number {k}");
}

#[test]
fn an_index_that_disagrees_with_the_data_is_not_trusted() {
    let dir = common::temp_dir("lying");
    let good = dir.join("good.mcap");
    jittered_bag(&good, 3000, 0);
    let bytes = std::fs::read(&good).unwrap();
    let all = theirs(&good).len() as u64;
    for (case, field, value) in [
        // chunk_length: far past the end of the file, then one byte short.
        ("length", 24, 1u64 << 50),
        ("short", 24, 0),
        // chunk_start_offset: into the middle of another record.
        ("offset", 16, 40),
        // message_start_time: earlier than the chunk's own.
        ("start", 0, 5),
    ] {
        let mut b = bytes.clone();
        let body = summary_record(&b, 0x08, 1);
        let at = body + field;
        let v = if case == "short" {
            u64::from_le_bytes(b[at..at + 8].try_into().unwrap()) - 1
        } else {
            value
        };
        b[at..at + 8].copy_from_slice(&v.to_le_bytes());
        let path = dir.join(format!("{case}.mcap"));
        std::fs::write(&path, &b).unwrap();
        let r = BagReader::open(&path).unwrap();
        let mut n = 0u64;
        let mut last = 0;
        let rep = r
            .scan(|m| {
                assert!(m.log_time_ns >= last, "{case}: out of order");
                last = m.log_time_ns;
                n += 1;
                Ok(())
            })
            .unwrap();
        // The second chunk is lost and said so; the others are read.
        assert!(rep.indexed, "{case}");
        assert!(
            rep.damage[0].0.contains("chunk at byte") && n < all && n > all / 2,
            "{case}: {n} of {all}: {:?}",
            rep.damage
        );
        assert_eq!(rep.messages, n);
    }
}

#[test]
fn a_rosbag2_directory_of_split_files_reads_as_the_one_file() {
    use armcmm::bag::{pair_bag, PairingTopics};
    use armcmm::pairing::PairingConfig;
    let dir = common::temp_dir("rosbag2dir");
    let one = common::repo().join("bags").join("calibration.mcap");
    let all = theirs(&one);
    // Split the messages in two files, as `ros2 bag record --max-bag-size` does.
    let bag = dir.join("session");
    std::fs::create_dir_all(&bag).unwrap();
    let half = all.len() / 2;
    for (k, part) in [&all[..half], &all[half..]].iter().enumerate() {
        let mut w = BagWriter::create(
            bag.join(format!("session_{k}.mcap")),
            &BagWriteOptions::default(),
        )
        .unwrap();
        let jt = w
            .add_topic::<JointState>("/joint_states", &Qos::best_effort(10))
            .unwrap();
        let rt = w
            .add_topic::<PointStamped>("/reference_point", &Qos::reliable(10))
            .unwrap();
        for (topic, _, log, publish, data) in part.iter() {
            let t = if topic == "/joint_states" { jt } else { rt };
            w.write_cdr(t, *log as i64, *publish as i64, data).unwrap();
        }
        w.finish().unwrap();
    }
    std::fs::write(
        bag.join("metadata.yaml"),
        "rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n  \
         relative_file_paths:\n    - session_0.mcap\n    - session_1.mcap\n  \
         compression_format: ''\n  compression_mode: ''\n",
    )
    .unwrap();
    let cfg = PairingConfig::default();
    let admit = armcmm::ingest::AdmitOptions::offline();
    let a = pair_bag(
        &BagReader::open(&one).unwrap(),
        &PairingTopics::default(),
        &cfg,
        &admit,
    )
    .unwrap();
    let b = pair_bag(
        &BagReader::open(&bag).unwrap(),
        &PairingTopics::default(),
        &cfg,
        &admit,
    )
    .unwrap();
    assert!(b.scan.damage.is_empty(), "{:?}", b.scan.damage);
    assert_eq!(a.outcomes, b.outcomes);
    assert_eq!(a.report, b.report);
    assert_eq!(a.scan.messages, b.scan.messages);
    // The two files given as two bags read the same.
    let c = BagReader::open_all(&[bag.join("session_0.mcap"), bag.join("session_1.mcap")]).unwrap();
    let c = pair_bag(&c, &PairingTopics::default(), &cfg, &admit).unwrap();
    assert_eq!(a.outcomes, c.outcomes);
    // A listed file that is missing, or one outside the directory, is a clear error.
    std::fs::write(
        bag.join("metadata.yaml"),
        "rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n  \
         relative_file_paths:\n    - ../x.mcap\n",
    )
    .unwrap();
    let e = BagReader::open(&bag).err().unwrap().to_string();
    assert!(e.contains("leaves the directory"), "{e}");
}
