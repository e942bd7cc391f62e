//! rosbag2-compatible MCAP: a [`BagWriter`] that writes what `ros2 bag record` writes (one
//! MCAP file, or a rosbag2 directory of split files with its `metadata.yaml`)
//! (profile `ros2`, `ros2msg` schemas with their dependencies, `cdr` messages with the
//! encapsulation header, `offered_qos_profiles` channel metadata, log times in ns, zstd
//! chunks with message indexes and a summary), and a [`BagReader`] that streams a bag's
//! messages in log-time order in bounded memory (a few chunks, decompressed on a second
//! thread), decodes topics to typed messages with clear errors, reads what is intact in a
//! damaged file and reports the damage.
//!
//! Layers: `file` (the API: open, scan, reports), `walk` (the record walk: chunks,
//! decompression, the log-time merge), `topic` (typed topics), `points` (pairing);
//! writing: `writer` (the API, split files, rosbag2 directories), `mcap_out` (chunks,
//! message indexes, summary), `mcap_records` (the records as bytes).
//!
//! No DDS here: the messages are the serde structs of [`crate::ros::msgs`].

mod file;
mod mcap_out;
mod mcap_records;
mod points;
mod qos;
mod rosbag2;
mod schema;
mod topic;
mod walk;
mod writer;

pub use file::{
    inside_mcap_guard, BagMessage, BagReader, ChannelInfo, Damage, ScanReport, TopicStats,
};
pub use points::{pair_bag, BagPairing, PairingTopics, REPLAY_HISTORY_S};
pub use qos::Qos;
pub use rosbag2::{directory_files, METADATA_FILE};
pub use schema::{root_fields, type_hash};
pub use topic::{check_channel, TopicCheck};
pub use writer::{BagWriteOptions, BagWriter, TopicId};

/// The MCAP header profile of rosbag2.
pub const PROFILE: &str = "ros2";
/// Schema encoding of ROS 2 message definitions.
pub const SCHEMA_ENCODING: &str = "ros2msg";
/// Message encoding of CDR payloads.
pub const MESSAGE_ENCODING: &str = "cdr";
