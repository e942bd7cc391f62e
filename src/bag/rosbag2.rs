//! rosbag2 recordings as `ros2 bag record -s mcap` makes them: a directory with a
//! `metadata.yaml` (format version 9, as `rosbag2_storage` writes it) and one or more split
//! files (`name_0.mcap`, `name_1.mcap`, ...) listed in `relative_file_paths`, read in that
//! order as one session; and the `metadata.yaml` of a directory being written.

use super::qos::Qos;
use super::schema::type_hash;
use super::MESSAGE_ENCODING;
use crate::error::{Error, Result};
use serde::Deserialize;
use std::path::{Component, Path, PathBuf};

/// The metadata file of a rosbag2 directory.
pub const METADATA_FILE: &str = "metadata.yaml";

#[derive(Deserialize)]
struct MetadataFile {
    rosbag2_bagfile_information: Info,
}

#[derive(Deserialize)]
struct Info {
    version: u32,
    storage_identifier: String,
    relative_file_paths: Vec<String>,
    #[serde(default)]
    compression_mode: Option<String>,
}

fn bag_err(path: &Path, message: String) -> Error {
    Error::Bag {
        path: path.to_path_buf(),
        message,
    }
}

/// The bag files of the rosbag2 directory `dir`, in recording order.
pub fn directory_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let meta = dir.join(METADATA_FILE);
    if !meta.is_file() {
        return Err(bag_err(
            dir,
            format!("a directory without {METADATA_FILE}: not a rosbag2 recording"),
        ));
    }
    let text = std::fs::read_to_string(&meta).map_err(|e| Error::io(&meta, e))?;
    let m: MetadataFile = serde_norway::from_str(&text).map_err(|e| {
        bag_err(
            &meta,
            format!("not rosbag2 metadata ({e}); expected rosbag2_bagfile_information with version, storage_identifier and relative_file_paths"),
        )
    })?;
    let info = m.rosbag2_bagfile_information;
    if info.storage_identifier != "mcap" {
        return Err(bag_err(
            &meta,
            format!(
                "storage `{}` (version {}): only mcap recordings are read; convert with `ros2 bag convert`",
                info.storage_identifier, info.version
            ),
        ));
    }
    if info.compression_mode.as_deref() == Some("file") {
        return Err(bag_err(
            &meta,
            "files compressed whole (compression_mode file) are not read; record with the \
             mcap storage's own chunk compression"
                .into(),
        ));
    }
    if info.relative_file_paths.is_empty() {
        return Err(bag_err(&meta, "relative_file_paths lists no files".into()));
    }
    info.relative_file_paths
        .iter()
        .map(|p| {
            let rel = Path::new(p);
            if !rel.components().all(|c| matches!(c, Component::Normal(_))) {
                return Err(bag_err(
                    &meta,
                    format!("relative_file_paths entry `{p}` leaves the directory"),
                ));
            }
            let f = dir.join(rel);
            // Older rosbag2 versions listed `name/name_0.mcap` (relative to the parent).
            if !f.exists() {
                if let (Some(first), Some(name)) = (rel.components().next(), dir.file_name()) {
                    if first.as_os_str() == name && rel.components().count() > 1 {
                        let inner: PathBuf = rel.components().skip(1).collect();
                        if dir.join(&inner).exists() {
                            return Ok(dir.join(inner));
                        }
                    }
                }
                return Err(bag_err(
                    &f,
                    format!("listed in {} but missing", meta.display()),
                ));
            }
            Ok(f)
        })
        .collect()
}

/// One file of a rosbag2 directory being written: its name in the directory, log-time span
/// (ns since the epoch) and message count.
pub(super) struct FileEntry {
    pub name: String,
    pub first_ns: u64,
    pub last_ns: u64,
    pub messages: u64,
}

/// One topic of a rosbag2 directory being written.
pub(super) struct TopicEntry<'a> {
    pub name: &'a str,
    pub type_name: &'a str,
    pub qos: Qos,
    pub messages: u64,
}

/// A YAML string scalar, double-quoted.
fn yaml_str(s: &str) -> String {
    let mut o = String::with_capacity(s.len() + 2);
    o.push('"');
    for c in s.chars() {
        match c {
            '"' => o.push_str("\\\""),
            '\\' => o.push_str("\\\\"),
            c if (c as u32) < 0x20 => o.push_str(&format!("\\x{:02x}", c as u32)),
            c => o.push(c),
        }
    }
    o.push('"');
    o
}

/// A QoS profile as rosbag2 writes it from metadata version 9 on (`rclcpp::QoS` encoded by
/// `rosbag2_storage/qos.cpp`: policies by their rmw names, durations as `sec`/`nsec`), as a
/// list item indented by `indent` spaces.
fn qos_yaml(q: &Qos, indent: usize) -> String {
    // rmw_qos_*_policy_to_str, with 0 the system default and 3 unknown.
    let name = |v: u8, one: &'static str, two: &'static str| match v {
        0 => "system_default",
        1 => one,
        2 => two,
        _ => "unknown",
    };
    let history = name(q.history, "keep_last", "keep_all");
    let reliability = name(q.reliability, "reliable", "best_effort");
    let durability = name(q.durability, "transient_local", "volatile");
    let p = " ".repeat(indent);
    // RMW_DURATION_INFINITE.
    let inf = format!("\n{p}    sec: 9223372036\n{p}    nsec: 854775807");
    format!(
        "{p}- history: {history}\n{p}  depth: {}\n{p}  reliability: {reliability}\n\
         {p}  durability: {durability}\n{p}  deadline:{inf}\n{p}  lifespan:{inf}\n\
         {p}  liveliness: automatic\n{p}  liveliness_lease_duration:{inf}\n\
         {p}  avoid_ros_namespace_conventions: false\n",
        q.depth
    )
}

/// The `metadata.yaml` of a rosbag2 directory of mcap files, format version 9, with the
/// keys `rosbag2_storage` writes (`convert<BagMetadata>::encode` in its `yaml.hpp`): the
/// session's span and count, the topics with their types, offered QoS profiles, type
/// hashes and counts, no file compression (the mcap chunks are compressed), the files in
/// order with their spans and counts.
pub(super) fn metadata_yaml(files: &[FileEntry], topics: &[TopicEntry<'_>]) -> String {
    use std::fmt::Write as _;
    let written = || files.iter().filter(|f| f.messages > 0);
    let first = written().map(|f| f.first_ns).min();
    let last = written().map(|f| f.last_ns).max().unwrap_or(0);
    let start = first.unwrap_or(0);
    let duration = last.saturating_sub(start);
    let count: u64 = files.iter().map(|f| f.messages).sum();
    let mut o = String::new();
    let _ = writeln!(o, "rosbag2_bagfile_information:");
    let _ = writeln!(o, "  version: 9");
    let _ = writeln!(o, "  storage_identifier: mcap");
    let _ = writeln!(o, "  duration:\n    nanoseconds: {duration}");
    let _ = writeln!(o, "  starting_time:\n    nanoseconds_since_epoch: {start}");
    let _ = writeln!(o, "  message_count: {count}");
    let _ = writeln!(o, "  topics_with_message_count:");
    for t in topics {
        let _ = writeln!(o, "    - topic_metadata:");
        let _ = writeln!(o, "        name: {}", yaml_str(t.name));
        let _ = writeln!(o, "        type: {}", yaml_str(t.type_name));
        let _ = writeln!(o, "        serialization_format: {MESSAGE_ENCODING}");
        let _ = writeln!(o, "        offered_qos_profiles:");
        o.push_str(&qos_yaml(&t.qos, 10));
        let _ = writeln!(
            o,
            "        type_description_hash: {}",
            yaml_str(type_hash(t.type_name))
        );
        let _ = writeln!(o, "      message_count: {}", t.messages);
    }
    let _ = writeln!(o, "  compression_format: \"\"");
    let _ = writeln!(o, "  compression_mode: \"\"");
    let _ = writeln!(o, "  relative_file_paths:");
    for f in files {
        let _ = writeln!(o, "    - {}", yaml_str(&f.name));
    }
    let _ = writeln!(o, "  files:");
    for f in files {
        let (s, d) = if f.messages == 0 {
            (start, 0)
        } else {
            (f.first_ns, f.last_ns.saturating_sub(f.first_ns))
        };
        let _ = writeln!(o, "    - path: {}", yaml_str(&f.name));
        let _ = writeln!(
            o,
            "      starting_time:\n        nanoseconds_since_epoch: {s}"
        );
        let _ = writeln!(o, "      duration:\n        nanoseconds: {d}");
        let _ = writeln!(o, "      message_count: {}", f.messages);
    }
    let _ = writeln!(o, "  custom_data: {{}}");
    let _ = writeln!(o, "  ros_distro: jazzy");
    o
}
