//! Writing rosbag2-compatible MCAP files, atomically (a temporary file beside the target,
//! renamed over it only once complete), or rosbag2 directories as `ros2 bag record -s mcap`
//! makes them (see [`BagWriter::create_dir`]).

use super::mcap_out::McapOut;
use super::qos::Qos;
use super::rosbag2::{metadata_yaml, FileEntry, TopicEntry};
use super::schema::type_hash;
use super::{MESSAGE_ENCODING, PROFILE, SCHEMA_ENCODING};
use crate::error::{Error, Result};
use crate::ros::msgs::{encode_cdr_into, RosMessage};
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::path::{Path, PathBuf};

/// How a bag is written.
#[derive(Debug, Clone)]
pub struct BagWriteOptions {
    /// Chunk compression (default zstd).
    pub compression: Option<mcap::Compression>,
    /// zstd level (0 = the library default, 3).
    pub compression_level: u32,
    /// Target uncompressed chunk size (bytes).
    pub chunk_size: u64,
}

impl Default for BagWriteOptions {
    fn default() -> Self {
        BagWriteOptions {
            compression: Some(mcap::Compression::Zstd),
            compression_level: 0,
            chunk_size: mcap::WriteOptions::DEFAULT_CHUNK_SIZE,
        }
    }
}

/// A topic added to a [`BagWriter`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicId(usize);

struct Topic {
    channel_id: u16,
    type_name: String,
    sequence: u32,
    /// For the split files of a directory and its metadata.
    definition: String,
    qos: Qos,
    messages: u64,
}

/// A rosbag2 directory being written: built in a temporary directory beside the target,
/// renamed into place once its `metadata.yaml` is written.
struct DirState {
    dir: PathBuf,
    tmp_dir: PathBuf,
    stem: String,
    opts: BagWriteOptions,
    max_file_bytes: Option<u64>,
    files: Vec<FileEntry>,
}

/// Writes a rosbag2-compatible MCAP file. Nothing appears at the target path until
/// [`BagWriter::finish`] succeeds; a writer dropped unfinished removes its temporary file.
pub struct BagWriter {
    path: PathBuf,
    tmp: PathBuf,
    inner: Option<McapOut>,
    topics: Vec<Topic>,
    /// Topic names, parallel to `topics`.
    names: Vec<String>,
    schemas: HashMap<String, u16>,
    buf: Vec<u8>,
    messages: u64,
    dir: Option<DirState>,
}

/// Messages between two looks at the size of a split file.
const SPLIT_CHECK: u64 = 1024;

fn open_mcap(path: &Path, tmp: &Path, opts: &BagWriteOptions) -> Result<McapOut> {
    let file = File::create(tmp).map_err(|e| Error::io(tmp, e))?;
    McapOut::new(
        file,
        PROFILE,
        concat!("armcmm ", env!("CARGO_PKG_VERSION")),
        opts.compression,
        opts.compression_level,
        opts.chunk_size,
    )
    .map_err(|e| {
        let _ = std::fs::remove_file(tmp);
        bag_err(path, format!("cannot start MCAP: {e}"))
    })
}

/// Completes an MCAP file (summary, indexes, footer), syncs it and renames it into place.
fn finish_mcap(w: McapOut, path: &Path, tmp: &Path) -> Result<()> {
    let result = (|| -> Result<()> {
        let file = w.finish().map_err(|e| Error::io(tmp, e))?;
        file.sync_all().map_err(|e| Error::io(tmp, e))?;
        drop(file);
        std::fs::rename(tmp, path).map_err(|e| Error::io(path, e))?;
        sync_parent(path);
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(tmp);
    }
    result
}

fn sync_parent(path: &Path) {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        if let Ok(d) = File::open(dir) {
            let _ = d.sync_all();
        }
    }
}

impl BagWriter {
    /// Starts a bag at `path` (written to a temporary file beside it until finished).
    pub fn create(path: impl AsRef<Path>, opts: &BagWriteOptions) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        let (_, tmp) = crate::calfile::temp_path_beside(&path)?;
        let inner = open_mcap(&path, &tmp, opts)?;
        Ok(BagWriter {
            path,
            tmp,
            inner: Some(inner),
            topics: Vec::new(),
            names: Vec::new(),
            schemas: HashMap::new(),
            buf: Vec::with_capacity(256),
            messages: 0,
            dir: None,
        })
    }

    /// Starts a rosbag2 directory at `dir`, as `ros2 bag record -s mcap -o DIR` writes
    /// one: `DIR/DIR_0.mcap` (then `DIR_1.mcap`, ... once a file reaches
    /// `max_file_bytes`, like `--max-bag-size`; every file has all the topics) and a
    /// `metadata.yaml` of format version 9 (files with their message counts, start times
    /// and durations; topics with their types, message counts, offered QoS profiles and
    /// type description hashes). Built in a temporary directory beside `dir` and renamed
    /// into place by [`BagWriter::finish`]; `dir` must not exist yet.
    ///
    /// The size (bytes) is what has been written of the file (its closed chunks), looked at
    /// every 1,024 messages: a file can exceed `max_file_bytes` by about one chunk and the
    /// messages up to the next look.
    pub fn create_dir(
        dir: impl AsRef<Path>,
        opts: &BagWriteOptions,
        max_file_bytes: Option<u64>,
    ) -> Result<Self> {
        let dir = dir.as_ref().to_path_buf();
        if dir.exists() {
            return Err(bag_err(
                &dir,
                "already exists; a rosbag2 directory is written as a new directory".into(),
            ));
        }
        let stem = dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .filter(|n| !n.is_empty() && n != ".." && n != ".")
            .ok_or_else(|| Error::Invalid(format!("{} is not a directory name", dir.display())))?;
        let (_, tmp_dir) = crate::calfile::temp_path_beside(&dir)?;
        let _ = std::fs::remove_dir_all(&tmp_dir);
        std::fs::create_dir(&tmp_dir).map_err(|e| Error::io(&tmp_dir, e))?;
        let name = format!("{stem}_0.mcap");
        let path = tmp_dir.join(&name);
        let tmp = tmp_dir.join(format!(".{name}.tmp"));
        let inner = match open_mcap(&path, &tmp, opts) {
            Ok(w) => w,
            Err(e) => {
                let _ = std::fs::remove_dir_all(&tmp_dir);
                return Err(e);
            }
        };
        Ok(BagWriter {
            path,
            tmp,
            inner: Some(inner),
            topics: Vec::new(),
            names: Vec::new(),
            schemas: HashMap::new(),
            buf: Vec::with_capacity(256),
            messages: 0,
            dir: Some(DirState {
                dir,
                tmp_dir,
                stem,
                opts: opts.clone(),
                max_file_bytes: max_file_bytes.filter(|&b| b > 0),
                files: vec![FileEntry {
                    name,
                    first_ns: u64::MAX,
                    last_ns: 0,
                    messages: 0,
                }],
            }),
        })
    }

    /// Adds the topic `k` (schema and channel) to the current file.
    fn register(&mut self, k: usize) -> Result<()> {
        let path = self.path.clone();
        let (type_name, definition, qos) = {
            let t = &self.topics[k];
            (t.type_name.clone(), t.definition.clone(), t.qos)
        };
        let schema_id = match self.schemas.get(&type_name) {
            Some(id) => *id,
            None => {
                let id = self
                    .writer()?
                    .add_schema(&type_name, SCHEMA_ENCODING, definition.as_bytes())
                    .map_err(|e| bag_err(&path, format!("cannot add schema {type_name}: {e}")))?;
                self.schemas.insert(type_name.clone(), id);
                id
            }
        };
        let mut meta = BTreeMap::new();
        meta.insert(
            "offered_qos_profiles".to_string(),
            qos.offered_profiles_yaml(),
        );
        meta.insert(
            "topic_type_hash".to_string(),
            type_hash(&type_name).to_string(),
        );
        let topic = self.names[k].clone();
        let channel_id = self
            .writer()?
            .add_channel(schema_id, &topic, MESSAGE_ENCODING, meta)
            .map_err(|e| bag_err(&path, format!("cannot add topic {topic}: {e}")))?;
        self.topics[k].channel_id = channel_id;
        Ok(())
    }

    /// In a directory whose current file has reached its size: finishes it and starts the
    /// next, with every topic.
    fn maybe_split(&mut self) -> Result<()> {
        let Some(d) = self.dir.as_ref() else {
            return Ok(());
        };
        let Some(max) = d.max_file_bytes else {
            return Ok(());
        };
        let cur = d.files.last().map_or(0, |f| f.messages);
        if cur == 0 || cur % SPLIT_CHECK != 0 {
            return Ok(());
        }
        let size = self.inner.as_ref().map_or(0, McapOut::written);
        if size < max {
            return Ok(());
        }
        let Some(w) = self.inner.take() else {
            return Ok(());
        };
        finish_mcap(w, &self.path, &self.tmp)?;
        let Some(d) = self.dir.as_mut() else {
            return Ok(());
        };
        let name = format!("{}_{}.mcap", d.stem, d.files.len());
        self.path = d.tmp_dir.join(&name);
        self.tmp = d.tmp_dir.join(format!(".{name}.tmp"));
        d.files.push(FileEntry {
            name,
            first_ns: u64::MAX,
            last_ns: 0,
            messages: 0,
        });
        let opts = d.opts.clone();
        self.inner = Some(open_mcap(&self.path, &self.tmp, &opts)?);
        self.schemas.clear();
        for k in 0..self.topics.len() {
            self.register(k)?;
        }
        Ok(())
    }

    fn writer(&mut self) -> Result<&mut McapOut> {
        let path = self.path.clone();
        self.inner
            .as_mut()
            .ok_or_else(|| bag_err(&path, "writer already finished".into()))
    }

    /// Adds a topic of message type `T` with the publisher's QoS.
    pub fn add_topic<T: RosMessage>(&mut self, topic: &str, qos: &Qos) -> Result<TopicId> {
        self.add_topic_raw(topic, T::TYPE_NAME, &T::definition(), qos)
    }

    /// Adds a topic by type name and `ros2msg` definition text.
    pub fn add_topic_raw(
        &mut self,
        topic: &str,
        type_name: &str,
        definition: &str,
        qos: &Qos,
    ) -> Result<TopicId> {
        if self.names.iter().any(|n| n == topic) {
            return Err(Error::Invalid(format!("topic {topic} added twice")));
        }
        self.topics.push(Topic {
            channel_id: 0,
            type_name: type_name.to_string(),
            sequence: 0,
            definition: definition.to_string(),
            qos: *qos,
            messages: 0,
        });
        self.names.push(topic.to_string());
        let k = self.topics.len() - 1;
        if let Err(e) = self.register(k) {
            self.topics.pop();
            self.names.pop();
            return Err(e);
        }
        Ok(TopicId(k))
    }

    /// Writes `msg` on `topic`, CDR-encoded, received at `log_time_ns` (ns since the epoch;
    /// also its publish time).
    pub fn write<T: RosMessage>(
        &mut self,
        topic: TopicId,
        log_time_ns: i64,
        msg: &T,
    ) -> Result<()> {
        let t = self
            .topics
            .get(topic.0)
            .ok_or_else(|| Error::Invalid("unknown topic id".into()))?;
        if t.type_name != T::TYPE_NAME {
            return Err(Error::Invalid(format!(
                "topic {} has type {}, not {}",
                self.names[topic.0],
                t.type_name,
                T::TYPE_NAME
            )));
        }
        let mut buf = std::mem::take(&mut self.buf);
        buf.clear();
        let r = encode_cdr_into(&mut buf, msg)
            .and_then(|()| self.write_cdr(topic, log_time_ns, log_time_ns, &buf));
        self.buf = buf;
        r
    }

    /// Writes an already encoded CDR payload (with its encapsulation header) on `topic`.
    pub fn write_cdr(
        &mut self,
        topic: TopicId,
        log_time_ns: i64,
        publish_time_ns: i64,
        payload: &[u8],
    ) -> Result<()> {
        let (Ok(log_time), Ok(publish_time)) =
            (u64::try_from(log_time_ns), u64::try_from(publish_time_ns))
        else {
            return Err(Error::Invalid(format!(
                "negative time {log_time_ns} ns cannot be written to a bag"
            )));
        };
        let t = self
            .topics
            .get_mut(topic.0)
            .ok_or_else(|| Error::Invalid("unknown topic id".into()))?;
        let sequence = t.sequence;
        t.sequence = t.sequence.wrapping_add(1);
        t.messages += 1;
        let channel_id = t.channel_id;
        let (path, tmp) = (&self.path, &self.tmp);
        self.inner
            .as_mut()
            .ok_or_else(|| bag_err(path, "writer already finished".into()))?
            .message(channel_id, sequence, log_time, publish_time, payload)
            .map_err(|e| Error::io(tmp, e))?;
        self.messages += 1;
        if let Some(f) = self.dir.as_mut().and_then(|d| d.files.last_mut()) {
            f.first_ns = f.first_ns.min(log_time);
            f.last_ns = f.last_ns.max(log_time);
            f.messages += 1;
            self.maybe_split()?;
        }
        Ok(())
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Completes the file (summary, indexes, footer), syncs it and renames it into place;
    /// for a directory, also its `metadata.yaml`, and renames the directory into place.
    /// Returns the number of messages written.
    pub fn finish(mut self) -> Result<u64> {
        let path = self.path.clone();
        let Some(w) = self.inner.take() else {
            return Err(bag_err(&path, "writer already finished".into()));
        };
        finish_mcap(w, &path, &self.tmp)?;
        let Some(d) = self.dir.take() else {
            return Ok(self.messages);
        };
        let result = (|| -> Result<()> {
            let meta = d.tmp_dir.join(super::METADATA_FILE);
            let topics: Vec<TopicEntry<'_>> = self
                .topics
                .iter()
                .zip(&self.names)
                .map(|(t, name)| TopicEntry {
                    name,
                    type_name: &t.type_name,
                    qos: t.qos,
                    messages: t.messages,
                })
                .collect();
            let text = metadata_yaml(&d.files, &topics);
            crate::calfile::write_atomic(&meta, text.as_bytes())?;
            std::fs::rename(&d.tmp_dir, &d.dir).map_err(|e| Error::io(&d.dir, e))?;
            sync_parent(&d.dir);
            Ok(())
        })();
        if result.is_err() {
            let _ = std::fs::remove_dir_all(&d.tmp_dir);
        }
        result.map(|()| self.messages)
    }
}

impl Drop for BagWriter {
    fn drop(&mut self) {
        if let Some(w) = self.inner.take() {
            // Unfinished: discard the partial file; the target is left as it was.
            drop(w);
            let _ = std::fs::remove_file(&self.tmp);
        }
        if let Some(d) = self.dir.take() {
            let _ = std::fs::remove_dir_all(&d.tmp_dir);
        }
    }
}

fn bag_err(path: &Path, message: String) -> Error {
    Error::Bag {
        path: path.to_path_buf(),
        message,
    }
}
