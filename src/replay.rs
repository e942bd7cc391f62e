//! Replay: every JointState of a bag through the arm model, as `/probe/position`
//! PointStamped messages with the same stamps and log times, into a new bag (or only a
//! summary). Messages are admitted by [`crate::ingest`] as the node and `armcmm points`
//! admit them ([`AdmitOptions::offline`] by default: a zero stamp becomes the log time).

use crate::bag::{BagReader, BagWriter, Qos, ScanReport, TopicCheck};
use crate::error::Result;
use crate::ingest::{Admission, AdmitOptions, Counts};
use crate::model::batch::{self, JointColumns, Positions};
use crate::params::Params;
use crate::ros::msgs::{JointState, PointStamped, Time};
use nalgebra::Vector3;

/// zstd level of replay output: 1, the fastest (the positions of a session are few MB).
pub const REPLAY_ZSTD_LEVEL: u32 = 1;

/// Default output topic.
pub const PROBE_TOPIC: &str = crate::defaults::PROBE_TOPIC;

/// What a replay did.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplaySummary {
    /// JointState messages turned into positions.
    pub positions: u64,
    /// JointState messages refused by admission, by reason.
    pub refused: Counts,
    /// First and last stamp (ns) of the positions.
    pub stamp_span: Option<(i64, i64)>,
    /// Bounding box of the probe positions (m).
    pub min: Vector3<f64>,
    pub max: Vector3<f64>,
    /// The input read.
    pub scan: ScanReport,
}

/// Runs the JointState messages of `joint_topic` through `params`; with `output`, writes
/// each position on `output.1` (frame `frame`) with the input's stamp and log time.
/// Admission by [`AdmitOptions::offline`]; see [`replay_with`].
pub fn replay(
    bag: &BagReader,
    params: &Params,
    joint_topic: &str,
    frame: &str,
    output: Option<(&mut BagWriter, &str)>,
) -> Result<ReplaySummary> {
    replay_with(
        bag,
        params,
        joint_topic,
        frame,
        &AdmitOptions::offline(),
        output,
    )
}

/// Poses per batch of the model ([`crate::model::batch`]) and per hand-off to the writing
/// thread.
const BATCH: usize = 1024;
/// Batches that may wait for the writing thread (about 2 MB). Four made the two-core
/// pipeline stall: the writing thread, which has half the work, waited for batches in
/// bursts while the reading and the main thread ran; with 16 to 64 a replay took
/// 0.61-0.75 s instead of 0.80-1.02 s (2 M messages, alternated runs).
const WRITE_QUEUE: usize = 32;

/// Admitted joint readings waiting for the model: stamps, log times (ns) and joints.
#[derive(Default)]
struct Pending {
    stamps: Vec<Time>,
    logs: Vec<i64>,
    joints: JointColumns,
}

/// Encoded messages on their way to the writing thread: log times (ns) and the CDR
/// payloads one after the other, `ends[i]` the end of payload `i`.
struct Encoded {
    logs: Vec<i64>,
    bytes: Vec<u8>,
    ends: Vec<usize>,
}

/// As [`replay`], with the admission rules `admit` (the log time as the receive time).
///
/// Three threads: the bag reader's (decompression), this one (decode, admission, the batch
/// model, encoding) and, with an output, a writing thread (the MCAP writer and its
/// compression) fed in batches of 1,024 messages.
pub fn replay_with(
    bag: &BagReader,
    params: &Params,
    joint_topic: &str,
    frame: &str,
    admit: &AdmitOptions,
    output: Option<(&mut BagWriter, &str)>,
) -> Result<ReplaySummary> {
    let mut admission = Admission::new(admit)?;
    let output = match output {
        Some((w, t)) => {
            let id = w.add_topic::<PointStamped>(t, &Qos::reliable(10))?;
            Some((w, id))
        }
        None => None,
    };
    let mut check = TopicCheck::<JointState>::new(joint_topic);
    let mut s = ReplaySummary {
        positions: 0,
        refused: Counts::default(),
        stamp_span: None,
        min: Vector3::repeat(f64::INFINITY),
        max: Vector3::repeat(f64::NEG_INFINITY),
        scan: ScanReport::default(),
    };
    let writing = output.is_some();
    std::thread::scope(|scope| {
        let (tx, rx) = std::sync::mpsc::sync_channel::<Encoded>(WRITE_QUEUE);
        let writer = output.map(|(w, id)| {
            scope.spawn(move || -> Result<()> {
                for e in rx {
                    let mut at = 0;
                    for (log, &end) in e.logs.iter().zip(&e.ends) {
                        w.write_cdr(id, *log, *log, &e.bytes[at..end])?;
                        at = end;
                    }
                }
                Ok(())
            })
        });
        let mut pending = Pending::default();
        let mut pos = Positions::new();
        let mut flush = |pending: &mut Pending, s: &mut ReplaySummary| -> Result<()> {
            if pending.stamps.is_empty() {
                return Ok(());
            }
            batch::positions(params, &pending.joints, &mut pos);
            let n = pending.stamps.len();
            let mut e = Encoded {
                logs: std::mem::take(&mut pending.logs),
                bytes: Vec::with_capacity(if writing { n * 64 } else { 0 }),
                ends: Vec::with_capacity(if writing { n } else { 0 }),
            };
            for (i, stamp) in pending.stamps.iter().enumerate() {
                let p = Vector3::from(pos.get(i));
                let t = stamp.to_nanos();
                s.stamp_span = Some(match s.stamp_span {
                    None => (t, t),
                    Some((a, b)) => (a.min(t), b.max(t)),
                });
                s.min = s.min.inf(&p);
                s.max = s.max.sup(&p);
                if writing {
                    crate::ros::cdr_fast::encode_point_stamped(
                        &mut e.bytes,
                        *stamp,
                        frame,
                        pos.get(i),
                    );
                    e.ends.push(e.bytes.len());
                }
            }
            s.positions += n as u64;
            pending.stamps.clear();
            pending.joints.clear();
            if writing && tx.send(e).is_err() {
                // The writing thread stopped: its error is reported below.
                return Err(crate::error::Error::Invalid(
                    "the output writer stopped".into(),
                ));
            }
            Ok(())
        };
        let scanned = bag.scan(|m| {
            if !check.accept(bag, &m)? {
                return Ok(());
            }
            let now = Time::from_nanos(i64::try_from(m.log_time_ns).unwrap_or(i64::MAX))
                .unwrap_or_default();
            // Fast path (allocation-free, little endian); serde for anything else, which
            // also says what is wrong with a bad message. Both give the same verdict.
            let verdict = match admission.joint_state_cdr(m.data, now) {
                Some(v) => {
                    check.count_decoded();
                    v
                }
                None => {
                    let Some(js) = check.decode_accepted(&m) else {
                        return Ok(());
                    };
                    admission.joint_state(&js, now)
                }
            };
            match verdict {
                Ok(r) => {
                    pending.stamps.push(r.stamp);
                    pending
                        .logs
                        .push(i64::try_from(m.log_time_ns).unwrap_or(i64::MAX));
                    pending.joints.push(&r.joints);
                    if pending.stamps.len() == BATCH {
                        flush(&mut pending, &mut s)?;
                    }
                }
                Err(e) => s.refused.add(e.reason),
            }
            Ok(())
        });
        let done = scanned.and_then(|scan| flush(&mut pending, &mut s).map(|()| scan));
        drop(flush);
        drop(tx);
        let wrote = match writer {
            Some(h) => h.join().unwrap_or_else(|_| {
                Err(crate::error::Error::Invalid(
                    "the output writer panicked".into(),
                ))
            }),
            None => Ok(()),
        };
        // A writer error explains a stopped scan: it comes first.
        wrote?;
        let mut scan = done?;
        check.finish(bag, &mut scan)?;
        s.scan = scan;
        Ok(s)
    })
}
