//! The bag writer's MCAP against the `mcap` crate's `mcap::Writer` given the same input:
//! byte for byte without compression; with zstd and lz4, and for the split files of a
//! rosbag2 directory, the same header, schemas, channels, metadata, statistics and messages,
//! checked with the Python `mcap` reader (CRCs validated, indexed read against a stream
//! read) and by hand from the bytes (tests/python/mcapcheck.py).
//!
//! Needs env `ARMCMM_PYTHON` (set by `.ci/test`) with `mcap`, `zstandard` and `lz4`.

use crate::support::common;

use armcmm::bag::{directory_files, type_hash, BagWriteOptions, BagWriter, Qos, TopicId};
use armcmm::ros::msgs::{encode_cdr, Header, JointState, Point, PointStamped, RosMessage, Time};
use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::Path;

/// A topic: name, type, definition, QoS.
struct Topic {
    name: &'static str,
    type_name: &'static str,
    definition: String,
    qos: Qos,
}

fn topics() -> Vec<Topic> {
    vec![
        Topic {
            name: "/joint_states",
            type_name: JointState::TYPE_NAME,
            definition: JointState::definition(),
            qos: Qos::reliable(10),
        },
        Topic {
            name: "/probe",
            type_name: PointStamped::TYPE_NAME,
            definition: PointStamped::definition(),
            qos: Qos::best_effort(5),
        },
        // Same type as /probe (one schema), never written to (a channel without messages).
        Topic {
            name: "/unused",
            type_name: PointStamped::TYPE_NAME,
            definition: PointStamped::definition(),
            qos: Qos::reliable(1),
        },
        Topic {
            name: "/reference",
            type_name: PointStamped::TYPE_NAME,
            definition: PointStamped::definition(),
            qos: Qos::reliable(100),
        },
    ]
}

/// (topic index, log time, publish time, CDR payload): `n` joint states at 1 kHz, a probe
/// point every third, a reference every 50th stamped (and logged) 3 ms in the past, so log
/// times are not monotonic; payloads of varying length.
fn messages(n: usize) -> Vec<(usize, u64, u64, Vec<u8>)> {
    let t0 = 1_767_225_600_000_000_000u64;
    let header = |t: u64, frame: String| Header {
        stamp: Time {
            sec: (t / 1_000_000_000) as i32,
            nanosec: (t % 1_000_000_000) as u32,
        },
        frame_id: frame,
    };
    let mut out = Vec::new();
    for i in 0..n {
        let t = t0 + i as u64 * 1_000_000;
        let q: Vec<f64> = (0..6).map(|j| (i * 7 + j) as f64 * 1e-3).collect();
        let js = JointState {
            header: header(t, String::new()),
            name: ["theta0", "theta1", "alpha1", "theta2", "alpha2", "theta3"]
                .map(String::from)
                .to_vec(),
            position: q,
            velocity: Vec::new(),
            effort: Vec::new(),
        };
        out.push((0, t, t, encode_cdr(&js).unwrap()));
        if i % 3 == 0 {
            let p = PointStamped {
                header: header(t, "base".repeat(1 + i % 4)),
                point: Point {
                    x: i as f64,
                    y: -(i as f64),
                    z: 0.5,
                },
            };
            out.push((1, t + 250_000, t + 200_000, encode_cdr(&p).unwrap()));
        }
        if i % 50 == 7 {
            let r = PointStamped {
                header: header(t - 3_000_000, "tracker".into()),
                point: Point {
                    x: 1.0,
                    y: 2.0,
                    z: i as f64,
                },
            };
            out.push((3, t - 3_000_000, t, encode_cdr(&r).unwrap()));
        }
    }
    out
}

/// Writes with [`BagWriter`] to a file (`max_file_bytes` None) or a directory.
fn write_new(
    path: &Path,
    opts: &BagWriteOptions,
    dir: Option<u64>,
    msgs: &[(usize, u64, u64, Vec<u8>)],
) {
    let mut w = match dir {
        None => BagWriter::create(path, opts).unwrap(),
        Some(max) => BagWriter::create_dir(path, opts, Some(max)).unwrap(),
    };
    let ids: Vec<TopicId> = topics()
        .iter()
        .map(|t| {
            w.add_topic_raw(t.name, t.type_name, &t.definition, &t.qos)
                .unwrap()
        })
        .collect();
    for (k, log, publish, data) in msgs {
        w.write_cdr(ids[*k], *log as i64, *publish as i64, data)
            .unwrap();
    }
    assert_eq!(w.finish().unwrap(), msgs.len() as u64);
}

/// The same through `mcap::Writer` as the bag writer used it before it had its own
/// chunking: options, schema and channel records, metadata, sequences per topic.
/// `sequences[k]`: the sequence of topic k's next message (counted on across files).
fn write_reference(
    path: &Path,
    opts: &BagWriteOptions,
    msgs: &[(usize, u64, u64, Vec<u8>)],
    sequences: &mut [u32],
) {
    let file = std::fs::File::create(path).unwrap();
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .library(concat!("armcmm ", env!("CARGO_PKG_VERSION")))
        .compression(opts.compression)
        .compression_level(opts.compression_level)
        .compression_threads(0)
        .chunk_size(Some(opts.chunk_size))
        .create(BufWriter::new(file))
        .unwrap();
    let mut schemas: BTreeMap<&str, u16> = BTreeMap::new();
    let mut channels = Vec::new();
    for t in topics() {
        let sid = match schemas.get(t.type_name) {
            Some(id) => *id,
            None => {
                let id = w
                    .add_schema(t.type_name, "ros2msg", t.definition.as_bytes())
                    .unwrap();
                schemas.insert(t.type_name, id);
                id
            }
        };
        let mut meta = BTreeMap::new();
        meta.insert(
            "offered_qos_profiles".to_string(),
            t.qos.offered_profiles_yaml(),
        );
        meta.insert(
            "topic_type_hash".to_string(),
            type_hash(t.type_name).to_string(),
        );
        channels.push(w.add_channel(sid, t.name, "cdr", &meta).unwrap());
    }
    for (k, log, publish, data) in msgs {
        let header = mcap::records::MessageHeader {
            channel_id: channels[*k],
            sequence: sequences[*k],
            log_time: *log,
            publish_time: *publish,
        };
        sequences[*k] += 1;
        w.write_to_known_channel(&header, data).unwrap();
    }
    w.finish().unwrap();
}

/// tests/python/mcapcheck.py NEW REFERENCE: the JSON it prints.
fn mcapcheck(new: &Path, reference: &Path) -> serde_json::Value {
    common::python_json("python/mcapcheck.py", [new, reference])
}

fn opts(compression: Option<mcap::Compression>, level: u32, chunk_size: u64) -> BagWriteOptions {
    BagWriteOptions {
        compression,
        compression_level: level,
        chunk_size,
    }
}

#[test]
fn uncompressed_bags_are_byte_for_byte_what_mcap_writer_writes() {
    let dir = common::temp_dir("writer-bytes");
    let msgs = messages(3000);
    for chunk_size in [4096, 1 << 20] {
        let o = opts(None, 0, chunk_size);
        let (new, reference) = (dir.join("new.mcap"), dir.join("ref.mcap"));
        write_new(&new, &o, None, &msgs);
        write_reference(&reference, &o, &msgs, &mut [0; 4]);
        let (a, b) = (
            std::fs::read(&new).unwrap(),
            std::fs::read(&reference).unwrap(),
        );
        assert!(a.len() > 200_000, "{} bytes", a.len());
        assert!(
            a == b,
            "chunk size {chunk_size}: {} bytes against {}",
            a.len(),
            b.len()
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn compressed_bags_read_in_python_as_what_mcap_writer_writes() {
    let dir = common::temp_dir("writer-python");
    let msgs = messages(6000);
    let cases = [
        ("zstd default", BagWriteOptions::default(), 1, "zstd"),
        (
            "zstd 1, small chunks",
            opts(Some(mcap::Compression::Zstd), 1, 16 << 10),
            20,
            "zstd",
        ),
        (
            "lz4, small chunks",
            opts(Some(mcap::Compression::Lz4), 0, 16 << 10),
            20,
            "lz4",
        ),
        ("none, small chunks", opts(None, 0, 16 << 10), 20, ""),
    ];
    for (what, o, min_chunks, compression) in cases {
        let (new, reference) = (dir.join("new.mcap"), dir.join("ref.mcap"));
        write_new(&new, &o, None, &msgs);
        write_reference(&reference, &o, &msgs, &mut [0; 4]);
        let r = mcapcheck(&new, &reference);
        assert_eq!(r["messages"], msgs.len(), "{what}: {r}");
        assert!(r["chunks"].as_u64().unwrap() >= min_chunks, "{what}: {r}");
        // Three channels with messages in (nearly) every chunk.
        assert!(
            r["message_indexes"].as_u64().unwrap() >= 2 * r["chunks"].as_u64().unwrap(),
            "{what}: {r}"
        );
        assert_eq!(
            r["compression"],
            serde_json::json!([compression]),
            "{what}: {r}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn split_files_read_in_python_as_what_mcap_writer_writes_of_their_messages() {
    let dir = common::temp_dir("writer-split");
    let msgs = messages(20000);
    let o = opts(Some(mcap::Compression::Zstd), 1, 32 << 10);
    let bag = dir.join("session");
    write_new(&bag, &o, Some(60_000), &msgs);
    let files = directory_files(&bag).unwrap();
    assert!(files.len() >= 3, "{} files", files.len());
    let (mut from, mut sequences) = (0, [0u32; 4]);
    for (i, f) in files.iter().enumerate() {
        // The file's own statistics say how many of the messages it holds; the check
        // compares them with the reference's, written from `msgs` alone.
        let bytes = std::fs::read(f).unwrap();
        let n = mcap::Summary::read(&bytes)
            .unwrap()
            .and_then(|s| s.stats)
            .unwrap()
            .message_count as usize;
        let reference = dir.join(format!("ref_{i}.mcap"));
        write_reference(&reference, &o, &msgs[from..from + n], &mut sequences);
        let r = mcapcheck(f, &reference);
        assert_eq!(r["messages"], n, "{}: {r}", f.display());
        if i + 1 < files.len() {
            assert!(r["chunks"].as_u64().unwrap() >= 2, "{}: {r}", f.display());
        }
        from += n;
    }
    assert_eq!(from, msgs.len());
    std::fs::remove_dir_all(&dir).unwrap();
}
