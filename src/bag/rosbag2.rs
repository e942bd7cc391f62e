//! rosbag2 recordings as `ros2 bag record -s mcap` makes them: a directory with a
//! `metadata.yaml` (format version 9, as `rosbag2_storage` writes it) and one or more split
//! files (`name_0.mcap`, `name_1.mcap`, ...) listed in `relative_file_paths`, read in that
//! order as one session.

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
