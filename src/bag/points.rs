//! Control points from a bag: the joint and reference topics through the [`crate::pairing`]
//! pairer, with the pairing report and the bag's damage.

use super::file::{BagReader, Damage, ScanReport};
use super::topic::TopicCheck;
use crate::error::Result;
use crate::pairing::{
    joints_from_msg, JointRejection, JointSample, Outcome, Pairer, PairingConfig, PairingReport,
    ReferenceSample,
};
use crate::ros::msgs::{JointState, PointStamped};

/// Topics to pair.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PairingTopics {
    /// sensor_msgs/msg/JointState topic (default `/joint_states`).
    pub joints: String,
    /// geometry_msgs/msg/PointStamped topic (default `/reference_point`).
    pub reference: String,
}

impl Default for PairingTopics {
    fn default() -> Self {
        PairingTopics {
            joints: crate::sim::JOINT_TOPIC.to_string(),
            reference: crate::sim::REFERENCE_TOPIC.to_string(),
        }
    }
}

/// The result of pairing a bag.
#[derive(Debug, Clone)]
pub struct BagPairing {
    /// Every reference's outcome, in stamp order.
    pub outcomes: Vec<Outcome>,
    /// Counts (joint samples refused by the decoder are included).
    pub report: PairingReport,
    /// What the read found (damage, message counts).
    pub scan: ScanReport,
}

/// How far (ns) a message may come behind the newest stamp and still be paired exactly as
/// if the whole recording had been sorted by stamp first.
pub const REORDER_NS: i64 = 10_000_000_000;

/// One sample waiting in the stamp-order buffer.
enum Waiting {
    Joint(JointSample),
    Reference(ReferenceSample),
}

/// A waiting sample ordered by (stamp, joints before references, arrival).
struct Queued {
    key: (i64, u8, u64),
    sample: Waiting,
}

impl PartialEq for Queued {
    fn eq(&self, o: &Self) -> bool {
        self.key == o.key
    }
}
impl Eq for Queued {}
impl PartialOrd for Queued {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Queued {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        // Reversed: the heap's top is the earliest.
        o.key.cmp(&self.key)
    }
}

/// The offline pairer of a recording read as a stream: samples pass through a buffer that
/// puts them in stamp order (joints before references on equal stamps, as
/// [`crate::pairing::pair_all`] feeds them) over the last [`REORDER_NS`], then through a
/// [`Pairer`] whose history is bounded. For a recording whose samples are never more than
/// that out of stamp order the outcomes equal `pair_all`'s on the whole recording; memory
/// is that buffer, the pairing window and the outcomes.
pub struct StreamPairing {
    pairer: Pairer,
    queue: std::collections::BinaryHeap<Queued>,
    arrivals: u64,
    newest: i64,
    released: i64,
    /// Samples that came later than the buffer holds (judged as they came).
    pub late: u64,
    outcomes: Vec<Outcome>,
}

impl StreamPairing {
    /// A pairer for `cfg` (its `history` and `max_samples` are replaced by the stream's).
    pub fn new(cfg: &PairingConfig) -> Result<Self> {
        cfg.validate()?;
        let pairer = Pairer::new(PairingConfig {
            history: (REORDER_NS as f64 * 1e-9).max(4.0 * cfg.window),
            max_samples: usize::MAX,
            ..cfg.clone()
        })?;
        Ok(StreamPairing {
            pairer,
            queue: std::collections::BinaryHeap::new(),
            arrivals: 0,
            newest: i64::MIN,
            released: i64::MIN,
            late: 0,
            outcomes: Vec::new(),
        })
    }

    fn push(&mut self, stamp: i64, kind: u8, sample: Waiting) {
        self.arrivals += 1;
        if stamp < self.released {
            self.late += 1;
        }
        self.queue.push(Queued {
            key: (stamp, kind, self.arrivals),
            sample,
        });
        self.newest = self.newest.max(stamp);
        let until = self.newest.saturating_sub(REORDER_NS);
        while self.queue.peek().is_some_and(|q| q.key.0 < until) {
            self.release_one();
        }
    }

    fn release_one(&mut self) {
        let Some(q) = self.queue.pop() else { return };
        self.released = self.released.max(q.key.0);
        match q.sample {
            // Equal or earlier stamps are refused as out of order and counted.
            Waiting::Joint(s) => {
                let _ = self.pairer.push_joints(s.stamp_ns, s.joints);
            }
            Waiting::Reference(r) => self.pairer.push_reference(r),
        }
        self.outcomes.extend(self.pairer.drain());
    }

    /// Feeds a joint sample.
    pub fn push_joints(&mut self, sample: JointSample) {
        self.push(sample.stamp_ns, 0, Waiting::Joint(sample));
    }

    /// Feeds a reference sample.
    pub fn push_reference(&mut self, r: ReferenceSample) {
        self.push(r.stamp_ns, 1, Waiting::Reference(r));
    }

    /// Every outcome in reference stamp order, and the counts.
    pub fn finish(mut self) -> (Vec<Outcome>, PairingReport) {
        while !self.queue.is_empty() {
            self.release_one();
        }
        self.pairer.finish();
        self.outcomes.extend(self.pairer.drain());
        self.outcomes.sort_by_key(|o| match o {
            Outcome::Paired(pp) => pp.stamp_ns,
            Outcome::Rejected { reference, .. } => reference.stamp_ns,
        });
        (self.outcomes, self.pairer.report().clone())
    }
}

/// Reads both topics of `bag` and pairs them, streaming (see [`StreamPairing`]). Stamps are
/// the messages' header stamps; a zero header stamp (an unstamped publisher) is replaced by
/// the log time and reported. Errors if a topic is missing or carries another type.
pub fn pair_bag(
    bag: &BagReader,
    topics: &PairingTopics,
    cfg: &PairingConfig,
) -> Result<BagPairing> {
    cfg.validate()?;
    if topics.joints == topics.reference {
        return Err(crate::error::Error::Invalid(format!(
            "the joint and reference topics are both {}",
            topics.joints
        )));
    }
    let mut jt = TopicCheck::<JointState>::new(&topics.joints);
    let mut rt = TopicCheck::<PointStamped>::new(&topics.reference);
    let mut pairing = StreamPairing::new(cfg)?;
    let mut refused = [0u64; 3];
    let mut unstamped = 0u64;
    let mut scan = bag.scan(|m| {
        // A publisher that leaves its header stamps at zero: the receive time stands in.
        let log_ns = i64::try_from(m.log_time_ns).unwrap_or(i64::MAX);
        let mut stamp_or_log = |t: i64| {
            if t == 0 {
                unstamped += 1;
                log_ns
            } else {
                t
            }
        };
        if jt.accept(bag, &m)? {
            rt.note(&m);
            // Fast path (allocation-free); serde for anything else, which also says what
            // is wrong with a bad message.
            if let Some((stamp, q)) = crate::ros::cdr_fast::joint_state_joints(m.data) {
                jt.count_decoded();
                pairing.push_joints(JointSample {
                    stamp_ns: stamp_or_log(stamp.to_nanos()),
                    joints: q,
                });
                return Ok(());
            }
            let Some(js) = jt.decode_accepted(&m) else {
                return Ok(());
            };
            match joints_from_msg(&js) {
                Ok(q) => pairing.push_joints(JointSample {
                    stamp_ns: stamp_or_log(js.header.stamp.to_nanos()),
                    joints: q,
                }),
                Err(r) => {
                    let i = JointRejection::ALL
                        .iter()
                        .position(|x| *x == r)
                        .unwrap_or(0);
                    refused[i] += 1;
                }
            }
        } else if let Some(ps) = rt.decode(bag, &m)? {
            let mut r = ReferenceSample::from_msg(&ps);
            r.stamp_ns = stamp_or_log(r.stamp_ns);
            pairing.push_reference(r);
        }
        Ok(())
    })?;
    if unstamped > 0 {
        scan.damage.push(Damage(format!(
            "{unstamped} messages have a zero header stamp; their log (receive) time is used"
        )));
    }
    if pairing.late > 0 {
        scan.damage.push(Damage(format!(
            "{} messages came more than {} s behind the newest stamp; they are judged in \
             the order they came",
            pairing.late,
            REORDER_NS / 1_000_000_000
        )));
    }
    jt.finish(bag, &mut scan)?;
    rt.finish(bag, &mut scan)?;
    let (outcomes, mut report) = pairing.finish();
    for (r, n) in report.joint_rejected.iter_mut().zip(refused) {
        *r += n;
    }
    Ok(BagPairing {
        outcomes,
        report,
        scan,
    })
}
