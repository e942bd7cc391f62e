//! The typed-topic layer: a topic's channels checked once against a message type (type
//! name, `cdr` encoding, `ros2msg` fields), its messages decoded, failures counted.

use super::file::{bag_err, BagMessage, BagReader, ChannelInfo, Damage, ScanReport};
use super::schema::root_fields;
use super::{MESSAGE_ENCODING, SCHEMA_ENCODING};
use crate::error::Result;
use crate::ros::msgs::{decode_cdr, RosMessage};
use std::collections::{BTreeMap, BTreeSet};
use std::marker::PhantomData;

/// Typed decoding of one topic during a [`BagReader::scan`]: checks each channel of the
/// topic once against `T` (type name, `cdr` encoding, `ros2msg` fields), decodes its
/// messages, and counts those that do not decode.
pub struct TopicCheck<T> {
    topic: String,
    checked: BTreeSet<(u16, u16)>,
    seen_topics: BTreeMap<String, String>,
    /// Messages of the topic decoded.
    pub decoded: u64,
    /// Messages of the topic that failed to decode.
    pub failed: u64,
    first_failure: Option<String>,
    _t: PhantomData<fn() -> T>,
}

impl<T: RosMessage> TopicCheck<T> {
    /// A check for `topic`.
    pub fn new(topic: &str) -> Self {
        TopicCheck {
            topic: topic.to_string(),
            checked: BTreeSet::new(),
            seen_topics: BTreeMap::new(),
            decoded: 0,
            failed: 0,
            first_failure: None,
            _t: PhantomData,
        }
    }

    /// The topic.
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// Notes a message of another topic handled elsewhere (for the error listing the
    /// topics there are).
    pub fn note(&mut self, m: &BagMessage<'_>) {
        if m.channel.topic != self.topic && !self.seen_topics.contains_key(&m.channel.topic) {
            self.seen_topics
                .insert(m.channel.topic.clone(), m.channel.schema_name.clone());
        }
    }

    /// `Ok(false)` for a message of another topic, `Ok(true)` for one of this topic whose
    /// channel carries `T` (checked once per channel), `Err` if it does not.
    pub fn accept(&mut self, bag: &BagReader, m: &BagMessage<'_>) -> Result<bool> {
        let ch = m.channel;
        if ch.topic != self.topic {
            if !self.seen_topics.contains_key(&ch.topic) {
                self.seen_topics
                    .insert(ch.topic.clone(), ch.schema_name.clone());
            }
            return Ok(false);
        }
        if !self.checked.contains(&(ch.part, ch.id)) {
            check_channel::<T>(ch).map_err(|msg| bag_err(bag.path(), msg))?;
            self.checked.insert((ch.part, ch.id));
        }
        Ok(true)
    }

    /// Decodes an accepted message with serde, counting a failure.
    pub fn decode_accepted(&mut self, m: &BagMessage<'_>) -> Option<T> {
        match decode_cdr::<T>(m.data) {
            Ok(v) => {
                self.decoded += 1;
                Some(v)
            }
            Err(e) => {
                self.failed += 1;
                if self.first_failure.is_none() {
                    self.first_failure = Some(format!(
                        "message {} at log time {} ns: {e}",
                        m.sequence, m.log_time_ns
                    ));
                }
                None
            }
        }
    }

    /// Counts an accepted message decoded by another decoder (a fast path).
    pub fn count_decoded(&mut self) {
        self.decoded += 1;
    }

    /// `Ok(None)` for a message of another topic; `Ok(Some(msg))` decoded; `Err` if the
    /// topic's channel does not carry `T`. A message that fails to decode is counted and
    /// gives `Ok(None)`.
    pub fn decode(&mut self, bag: &BagReader, m: &BagMessage<'_>) -> Result<Option<T>> {
        if !self.accept(bag, m)? {
            return Ok(None);
        }
        Ok(self.decode_accepted(m))
    }

    /// After the scan: an error if the topic was never seen (naming the topics there
    /// are); decode failures are added to the report's damage.
    pub fn finish(&self, bag: &BagReader, report: &mut ScanReport) -> Result<()> {
        if self.failed > 0 {
            report.damage.push(Damage(format!(
                "topic {}: {} messages could not be decoded as {} and are skipped (first: {})",
                self.topic,
                self.failed,
                T::TYPE_NAME,
                self.first_failure.as_deref().unwrap_or("")
            )));
            log::warn!(
                "{}: {}",
                bag.path().display(),
                report.damage[report.damage.len() - 1]
            );
        }
        if self.checked.is_empty() {
            let topics = if self.seen_topics.is_empty() {
                "none".to_string()
            } else {
                self.seen_topics
                    .iter()
                    .map(|(t, ty)| format!("{t} ({ty})"))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            return Err(bag_err(
                bag.path(),
                format!(
                    "no messages on topic {} (expected {}); topics with messages: {topics}",
                    self.topic,
                    T::TYPE_NAME
                ),
            ));
        }
        Ok(())
    }
}

/// Checks that a channel carries `T`: the schema name, `cdr` encoding and (for `ros2msg`)
/// the root message's fields. The error text names the topic, what was expected and what
/// was found.
pub fn check_channel<T: RosMessage>(ch: &ChannelInfo) -> std::result::Result<(), String> {
    if ch.schema_name != T::TYPE_NAME {
        return Err(format!(
            "topic {} has type `{}`, expected `{}`",
            ch.topic,
            ch.schema_name,
            T::TYPE_NAME
        ));
    }
    if ch.message_encoding != MESSAGE_ENCODING {
        return Err(format!(
            "topic {} has message encoding `{}`, expected `{MESSAGE_ENCODING}`",
            ch.topic, ch.message_encoding
        ));
    }
    if ch.schema_encoding == SCHEMA_ENCODING {
        let text = String::from_utf8_lossy(&ch.schema_data);
        let found = root_fields(&text);
        let want = root_fields(&T::definition());
        if found != want {
            return Err(format!(
                "topic {}: its schema `{}` has fields [{}], expected [{}]",
                ch.topic,
                ch.schema_name,
                found.join("; "),
                want.join("; ")
            ));
        }
    }
    Ok(())
}
